//! The C ABI of nnadapt: a controller of any kind behind an opaque handle,
//! after MuJoCo's and OpEn's: plain calls, status codes, no allocation, lock,
//! I/O or panic in the step. The header `include/nnadapt.h` is generated from
//! this file by cbindgen (see build.rs) and committed.
//!
//! `nnadapt_controller_step` runs [`nnadapt_sim::Stepper::step`], the code of
//! the simulator's sampled-data loop, so a C loop around the same plant
//! reproduces `sim.loop = "sampled"` to rounding.
#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use nnadapt_sim::Stepper;
use nnadapt_core::StepStatus;

/// Success.
pub const NNADAPT_OK: c_int = 0;
/// A required pointer argument is NULL.
pub const NNADAPT_ERR_NULL: c_int = 1;
/// A length argument does not match (see nnadapt_controller_state_len).
pub const NNADAPT_ERR_LENGTH: c_int = 2;
/// An input (t, q, qd, a reference value, dt, a state value) is NaN or infinite, or dt < 0.
pub const NNADAPT_ERR_NONFINITE_INPUT: c_int = 3;
/// The torque or the state's rate came out NaN or infinite; the state was not advanced.
pub const NNADAPT_ERR_NONFINITE_RESULT: c_int = 4;
/// The control law is undefined at this state (nn_adaptive: an estimate g_hat_i <= 0); the state was not advanced.
pub const NNADAPT_ERR_CONTROLLER: c_int = 5;
/// The scenario text is invalid (the message says which key and why).
pub const NNADAPT_ERR_CONFIG: c_int = 6;
/// An earlier call panicked inside this handle; free it and make a new one.
pub const NNADAPT_ERR_POISONED: c_int = 7;
/// A bug: a panic was caught at the boundary. For a handle it is then poisoned.
pub const NNADAPT_ERR_PANIC: c_int = 255;

/// An opaque controller: its model, buffers and adaptive state. One per
/// control loop; it may move between threads, never be used by two at once.
pub struct nnadapt_controller {
    stepper: Stepper,
    poisoned: bool,
}

/// Copies `msg` into `err` (capacity `err_len`), truncated at a character
/// boundary and always NUL-terminated; nothing if `err` is NULL or `err_len` is 0.
unsafe fn write_err(err: *mut c_char, err_len: usize, msg: &str) {
    if err.is_null() || err_len == 0 {
        return;
    }
    let mut n = msg.len().min(err_len - 1);
    while !msg.is_char_boundary(n) {
        n -= 1;
    }
    // SAFETY: the caller gives err_len writable bytes at err; n + 1 <= err_len.
    unsafe {
        std::ptr::copy_nonoverlapping(msg.as_ptr(), err.cast::<u8>(), n);
        *err.add(n) = 0;
    }
}

fn status_code(s: StepStatus) -> c_int {
    match s {
        StepStatus::Ok => NNADAPT_OK,
        StepStatus::NonFiniteInput => NNADAPT_ERR_NONFINITE_INPUT,
        StepStatus::NonFiniteTorque | StepStatus::NonFiniteState => NNADAPT_ERR_NONFINITE_RESULT,
        StepStatus::External => NNADAPT_ERR_CONTROLLER,
        StepStatus::GHatNotPositive => NNADAPT_ERR_CONTROLLER,
    }
}

/// Runs `f` on the handle unless it is NULL or poisoned; a panic poisons it.
unsafe fn with_handle(c: *mut nnadapt_controller, f: impl FnOnce(&mut nnadapt_controller) -> c_int) -> c_int {
    // SAFETY: a non-NULL handle comes from nnadapt_controller_from_toml and is not shared.
    let Some(h) = (unsafe { c.as_mut() }) else { return NNADAPT_ERR_NULL };
    if h.poisoned {
        return NNADAPT_ERR_POISONED;
    }
    match catch_unwind(AssertUnwindSafe(|| f(h))) {
        Ok(code) => code,
        Err(_) => {
            h.poisoned = true;
            NNADAPT_ERR_PANIC
        }
    }
}

/// Builds a controller from a whole scenario file's text: its [controller]
/// table, and the [plant] for the defaults of a nominal model. On success
/// *out is the new handle; on failure *out is NULL and the message is written
/// into err (truncated to err_len - 1 bytes, always NUL-terminated; err may be
/// NULL). Allocates; not real-time safe.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_from_toml(scenario_toml: *const c_char, out: *mut *mut nnadapt_controller, err: *mut c_char, err_len: usize) -> c_int {
    let result = catch_unwind(AssertUnwindSafe(|| {
        if out.is_null() {
            return Err((NNADAPT_ERR_NULL, "out is NULL".to_string()));
        }
        // SAFETY: out is a valid pointer to a handle pointer (checked non-NULL).
        unsafe { *out = std::ptr::null_mut() };
        if scenario_toml.is_null() {
            return Err((NNADAPT_ERR_NULL, "scenario_toml is NULL".to_string()));
        }
        // SAFETY: the caller passes a NUL-terminated string.
        let text = unsafe { CStr::from_ptr(scenario_toml) }.to_str().map_err(|e| (NNADAPT_ERR_CONFIG, format!("the scenario is not UTF-8: {e}")))?;
        let stepper = Stepper::from_toml(text).map_err(|e| (NNADAPT_ERR_CONFIG, e.to_string()))?;
        Ok(Box::into_raw(Box::new(nnadapt_controller { stepper, poisoned: false })))
    }));
    match result {
        Ok(Ok(handle)) => {
            // SAFETY: out checked non-NULL above.
            unsafe { *out = handle };
            write_err(err, err_len, "");
            NNADAPT_OK
        }
        Ok(Err((code, msg))) => {
            write_err(err, err_len, &msg);
            code
        }
        Err(_) => {
            write_err(err, err_len, "internal error (a panic was caught); please report it");
            NNADAPT_ERR_PANIC
        }
    }
}

/// Number of joints; 0 for a NULL handle. Real-time safe.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_nq(c: *const nnadapt_controller) -> usize {
    // SAFETY: a non-NULL handle is valid.
    unsafe { c.as_ref() }.map_or(0, |h| h.stepper.nq())
}

/// Length of the adaptive state (weights, estimates); 0 for a NULL handle or a controller without one. Real-time safe.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_state_len(c: *const nnadapt_controller) -> usize {
    // SAFETY: a non-NULL handle is valid.
    unsafe { c.as_ref() }.map_or(0, |h| h.stepper.state_len())
}

/// The controller's kind as in its scenario (nnadapt_sim::registry: "nn_adaptive", "pd", ...); "" for NULL. Static storage.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_kind(c: *const nnadapt_controller) -> *const c_char {
    // SAFETY: a non-NULL handle is valid.
    unsafe { c.as_ref() }.map_or(c"", |h| h.stepper.kind_c())
    .as_ptr()
}

/// One control period: computes u at the current adaptive state from the
/// measured q, qd and the reference q_ref, qd_ref, qdd_ref (each nq values),
/// writes it to tau (nq values), then advances the state by dt (explicit
/// Euler, put back on its constraint set), as the simulator's sampled-data
/// loop does. On any error neither tau nor the state changes (a loop can
/// keep sending the last good torque). tau must not overlap an input.
/// Real-time safe: no allocation, lock, I/O or panic.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_step(
    c: *mut nnadapt_controller,
    t: f64,
    q: *const f64,
    qd: *const f64,
    q_ref: *const f64,
    qd_ref: *const f64,
    qdd_ref: *const f64,
    dt: f64,
    tau: *mut f64,
) -> c_int {
    unsafe {
        with_handle(c, |h| {
            if q.is_null() || qd.is_null() || q_ref.is_null() || qd_ref.is_null() || qdd_ref.is_null() || tau.is_null() {
                return NNADAPT_ERR_NULL;
            }
            if !(t.is_finite() && dt.is_finite() && dt >= 0.0) {
                return NNADAPT_ERR_NONFINITE_INPUT;
            }
            let n = h.stepper.nq();
            // SAFETY: the caller gives nq readable values at each input and nq writable at tau.
            let s = |p: *const f64| std::slice::from_raw_parts(p, n);
            let tau = std::slice::from_raw_parts_mut(tau, n);
            status_code(h.stepper.step(t, s(q), s(qd), s(q_ref), s(qd_ref), s(qdd_ref), dt, tau))
        })
    }
}

/// Back to the initial adaptive state. Real-time safe.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_reset(c: *mut nnadapt_controller) -> c_int {
    unsafe {
        with_handle(c, |h| {
            h.stepper.reset();
            NNADAPT_OK
        })
    }
}

/// Copies the adaptive state into out; len must equal nnadapt_controller_state_len (out may be NULL when it is 0).
/// Reads the handle only. Real-time safe.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_get_state(c: *const nnadapt_controller, out: *mut f64, len: usize) -> c_int {
    // SAFETY: a non-NULL handle is valid; nothing below can panic (lengths are checked).
    let Some(h) = (unsafe { c.as_ref() }) else { return NNADAPT_ERR_NULL };
    if h.poisoned {
        return NNADAPT_ERR_POISONED;
    }
    let s = h.stepper.state();
    if len != s.len() {
        return NNADAPT_ERR_LENGTH;
    }
    if s.is_empty() {
        return NNADAPT_OK;
    }
    if out.is_null() {
        return NNADAPT_ERR_NULL;
    }
    // SAFETY: the caller gives len writable values at out.
    unsafe { std::slice::from_raw_parts_mut(out, len) }.copy_from_slice(s);
    NNADAPT_OK
}

/// Sets the adaptive state (e.g. what a simulation learned) from len values,
/// projected onto the controller's constraint set; len must equal
/// nnadapt_controller_state_len. Non-finite values are refused. Real-time safe.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_set_state(c: *mut nnadapt_controller, input: *const f64, len: usize) -> c_int {
    unsafe {
        with_handle(c, |h| {
            if len != h.stepper.state_len() {
                return NNADAPT_ERR_LENGTH;
            }
            if len == 0 {
                return NNADAPT_OK;
            }
            if input.is_null() {
                return NNADAPT_ERR_NULL;
            }
            // SAFETY: the caller gives len readable values at input.
            match h.stepper.set_state(std::slice::from_raw_parts(input, len)) {
                Ok(()) => NNADAPT_OK,
                Err(_) => NNADAPT_ERR_NONFINITE_INPUT,
            }
        })
    }
}

/// Frees a handle (NULL is ignored). Not real-time safe.
#[no_mangle]
pub unsafe extern "C" fn nnadapt_controller_free(c: *mut nnadapt_controller) {
    if !c.is_null() {
        // SAFETY: the handle came from Box::into_raw in nnadapt_controller_from_toml.
        drop(unsafe { Box::from_raw(c) });
    }
}

/// A static, NUL-terminated description of a status code.
#[no_mangle]
pub extern "C" fn nnadapt_status_message(status: c_int) -> *const c_char {
    match status {
        NNADAPT_OK => c"ok",
        NNADAPT_ERR_NULL => c"a required pointer argument is NULL",
        NNADAPT_ERR_LENGTH => c"a length does not match the controller's (see nnadapt_controller_state_len)",
        NNADAPT_ERR_NONFINITE_INPUT => c"an input is NaN or infinite (or dt < 0)",
        NNADAPT_ERR_NONFINITE_RESULT => c"the torque or the state's rate came out NaN or infinite; the state was not advanced",
        NNADAPT_ERR_CONTROLLER => c"the control law is undefined at this state (nn_adaptive: an estimate g_hat_i <= 0); the state was not advanced",
        NNADAPT_ERR_CONFIG => c"the scenario is invalid (see the message written into err)",
        NNADAPT_ERR_POISONED => c"an earlier call panicked inside this handle; free it and make a new one",
        NNADAPT_ERR_PANIC => c"internal error: a panic was caught at the C boundary (please report it)",
        _ => c"unknown status code",
    }
    .as_ptr()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A panic inside a call is caught at the boundary: that call reports
    /// NNADAPT_ERR_PANIC and the handle is poisoned for every later call.
    #[test]
    fn a_panic_poisons_the_handle() {
        let mut c: *mut nnadapt_controller = std::ptr::null_mut();
        let text = c"[controller]\nkind = \"pd\"\n";
        assert_eq!(unsafe { nnadapt_controller_from_toml(text.as_ptr(), &mut c, std::ptr::null_mut(), 0) }, NNADAPT_OK);
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {})); // keep the test's output quiet
        let code = unsafe { with_handle(c, |_| panic!("a bug")) };
        std::panic::set_hook(hook);
        assert_eq!(code, NNADAPT_ERR_PANIC);
        assert_eq!(unsafe { nnadapt_controller_reset(c) }, NNADAPT_ERR_POISONED);
        let (z, mut tau) = ([0.0; 2], [0.0; 2]);
        let p = z.as_ptr();
        assert_eq!(unsafe { nnadapt_controller_step(c, 0.0, p, p, p, p, p, 1e-3, tau.as_mut_ptr()) }, NNADAPT_ERR_POISONED);
        unsafe { nnadapt_controller_free(c) };
    }
}
