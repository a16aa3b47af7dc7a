//! The MuJoCo engine's loop (`sim.engine = "mujoco"`), in Rust: MuJoCo's C API
//! called through the shared library the `mujoco` Python package ships and has
//! loaded (`libmujoco.so.X`: opened only if already loaded, and its version
//! checked, so that it is the library the model and data were made with). The
//! Python package compiles the model, makes it the rigid arm of eq. (1) and
//! sets the initial state; this loop then runs every control period and plant
//! step without returning to Python, except to apply an event (a payload) to
//! the model.
//!
//! Only MuJoCo's API is used, never its structs' layout: `mj_step`,
//! `mj_getState` / `mj_setState` (q, q̇, time and the applied generalised
//! force, by the state-signature bits the package reports, which differ
//! between MuJoCo versions), `mj_stateSize`, `mj_versionString` and the
//! hooks `mju_user_warning` and `mjcb_time`.
//!
//! It is the simulator's loop for a plant someone else integrates
//! ([`crate::closed_loop::run_external`]), so it is the native sampled loop
//! step for step: the controller once per period on the sensors' measurement,
//! its command through the actuators' model and the torque limit, held over
//! the period; the unmodelled torques evaluated at the start of each MuJoCo
//! step and held over it; each event at the start of the plant step the native
//! loop applies it at; trace and metrics recorded as the native loop records them.
//!
//! MuJoCo resets its state when q, q̇ or q̈ become NaN, infinite or huge (a
//! warning, then `mj_resetData`, which sets its time to 0; unless the model
//! sets `mjDSBL_AUTORESET`, where NaN is caught as not finite and huge values
//! go on): the loop starts MuJoCo's clock at 1 s + 4 dt, so a reset shows as
//! the clock not advancing by the step, and the run stops there as diverged.
//! A MuJoCo *fatal* error (`mju_error`, e.g. its arena exhausted) ends the
//! process, as it does in any C program (the Python bindings' recovery works
//! only around their own calls). MuJoCo's warnings on the run's thread are
//! caught during a run (its default prints them and writes `MUJOCO_LOG.TXT`
//! into the working directory), returned with the result (Python shows them
//! as `RuntimeWarning`s), and the last is quoted in a divergence message
//! (its "DOF" numbered as MuJoCo numbers them, from 0). MuJoCo's profiling
//! timer `mjcb_time`, which the Python package sets to read the clock, is
//! cleared during runs (put back after the last): it only fills
//! `mjData.timer`, which no run reads, and its clock reads cost 27 % of a Panda
//! run (docs/performance.md, "MuJoCo's timers").

use std::cell::RefCell;
use std::ffi::c_void;
use std::sync::Mutex;

use libloading::Library;

use crate::closed_loop::{ExternalPlant, RunResult};
use crate::error::SimError;
use crate::external::External;

type Step = unsafe extern "C" fn(*const c_void, *mut c_void);
type GetState = unsafe extern "C" fn(*const c_void, *const c_void, *mut f64, i32);
type SetState = unsafe extern "C" fn(*const c_void, *mut c_void, *const f64, i32);
type StateSize = unsafe extern "C" fn(*const c_void, i32) -> i32;
type VersionString = unsafe extern "C" fn() -> *const std::ffi::c_char;
type Warning = unsafe extern "C" fn(*const std::ffi::c_char);
type Time = unsafe extern "C" fn() -> f64;

thread_local! {
    /// MuJoCo's warnings on this thread during its run (None: no run in progress here).
    static CAUGHT: RefCell<Option<Vec<String>>> = const { RefCell::new(None) };
}
/// Runs in progress (every thread) and the warning and timer hooks they replaced, put back when the last ends.
static HOOK: Mutex<(usize, Option<Warning>, Option<Time>)> = Mutex::new((0, None, None));

/// MuJoCo's warning hook during runs: a warning of a thread in a run is kept for it (MuJoCo's default
/// prints it and appends it to `MUJOCO_LOG.TXT` in the working directory); another thread's goes to
/// the hook it replaced, or to stderr as MuJoCo prints it. Never unwinds.
unsafe extern "C" fn on_warning(msg: *const std::ffi::c_char) {
    if msg.is_null() {
        return;
    }
    // SAFETY: MuJoCo passes a NUL-terminated message.
    let text = unsafe { std::ffi::CStr::from_ptr(msg) }.to_string_lossy();
    // MuJoCo's clock is offset in a run (see `Engine`): its "Time = …" would mislead.
    let kept = text.split(" Time =").next().unwrap_or_default().trim().to_string();
    let mine = CAUGHT.with(|c| c.try_borrow_mut().ok().and_then(|mut c| c.as_mut().map(|v| v.push(kept))).is_some());
    if !mine {
        match HOOK.lock().ok().and_then(|h| h.1) {
            // SAFETY: the hook that was installed before ours, called as MuJoCo would.
            Some(previous) => unsafe { previous(msg) },
            None => {
                use std::io::Write;
                let _ = writeln!(std::io::stderr(), "WARNING: {text}");
            }
        }
    }
}

/// MuJoCo's entry points (valid while `_lib` lives).
pub struct MujocoLib {
    step: Step,
    get_state: GetState,
    set_state: SetState,
    state_size: StateSize,
    version: VersionString,
    /// `mju_user_warning`, MuJoCo's warning hook, and `mjcb_time`, its timer (globals of the library).
    user_warning: *mut Option<Warning>,
    timer: *mut Option<Time>,
    _lib: Library,
}

/// MuJoCo's warnings on this thread caught while this lives ([`on_warning`]), and its timer off.
struct CatchWarnings<'l> {
    lib: &'l MujocoLib,
}

impl<'l> CatchWarnings<'l> {
    fn new(lib: &'l MujocoLib) -> Self {
        CAUGHT.with(|c| *c.borrow_mut() = Some(Vec::new()));
        let mut h = HOOK.lock().unwrap_or_else(|e| e.into_inner());
        if h.0 == 0 {
            // SAFETY: the hooks are pointer-sized globals of the library, written under HOOK's lock
            // (C or Python code that writes them too does so without it: a race only if they do so during a run).
            unsafe {
                h.1 = *lib.user_warning;
                *lib.user_warning = Some(on_warning);
                h.2 = (*lib.timer).take();
            }
        }
        h.0 += 1;
        Self { lib }
    }

    /// The last warning of this thread's run.
    fn last() -> Option<String> {
        CAUGHT.with(|c| c.borrow().as_ref().and_then(|v| v.last().cloned()))
    }

    /// This thread's warnings; ends the catch.
    fn finish(self) -> Vec<String> {
        CAUGHT.with(|c| c.borrow_mut().take()).unwrap_or_default()
    }
}

impl Drop for CatchWarnings<'_> {
    fn drop(&mut self) {
        CAUGHT.with(|c| *c.borrow_mut() = None);
        let mut h = HOOK.lock().unwrap_or_else(|e| e.into_inner());
        h.0 -= 1;
        // SAFETY: as in `new`. Put back only if nobody replaced ours meanwhile.
        unsafe {
            if h.0 == 0 && (*self.lib.user_warning).map(|f| f as *const () as usize) == Some(on_warning as *const () as usize) {
                *self.lib.user_warning = h.1.take();
            }
            if h.0 == 0 && (*self.lib.timer).is_none() {
                *self.lib.timer = h.2.take();
            }
        }
    }
}

impl MujocoLib {
    /// Opens MuJoCo's shared library at `path`, which must be loaded already and be `version`
    /// (what `mujoco.mj_versionString()` says): another copy would have other globals.
    ///
    /// # Safety
    /// `path` must be a MuJoCo library (its functions are called with mujoco.h's types).
    pub unsafe fn open(path: &str, version: &str) -> Result<Self, String> {
        #[cfg(unix)]
        // SAFETY: RTLD_NOLOAD opens nothing new: it finds the library if the process has it.
        let lib: Library = unsafe { libloading::os::unix::Library::open(Some(path), libc::RTLD_NOLOAD | libc::RTLD_LAZY) }
            .map_err(|e| format!("{path} is not the MuJoCo library this process loaded (is LD_LIBRARY_PATH pointing at another copy?): {e}"))?
            .into();
        #[cfg(windows)]
        let lib: Library = libloading::os::windows::Library::open_already_loaded(path)
            .map_err(|e| format!("{path} is not the MuJoCo library this process loaded: {e}"))?
            .into();
        #[cfg(not(any(unix, windows)))]
        // SAFETY: as the caller promises.
        let lib = unsafe { Library::new(path) }.map_err(|e| format!("{path}: could not be loaded: {e}"))?;
        let missing = |name: &str| format!("{path} has no {name}: not a MuJoCo library of version 3.2 to 4.0");
        // SAFETY: the types are those of mujoco.h (3.x, 4.x).
        let api = unsafe {
            Self {
                step: *lib.get::<Step>(b"mj_step").map_err(|_| missing("mj_step"))?,
                get_state: *lib.get::<GetState>(b"mj_getState").map_err(|_| missing("mj_getState"))?,
                set_state: *lib.get::<SetState>(b"mj_setState").map_err(|_| missing("mj_setState"))?,
                state_size: *lib.get::<StateSize>(b"mj_stateSize").map_err(|_| missing("mj_stateSize"))?,
                version: *lib.get::<VersionString>(b"mj_versionString").map_err(|_| missing("mj_versionString"))?,
                user_warning: *lib.get::<*mut Option<Warning>>(b"mju_user_warning").map_err(|_| missing("mju_user_warning"))?,
                timer: *lib.get::<*mut Option<Time>>(b"mjcb_time").map_err(|_| missing("mjcb_time"))?,
                _lib: lib,
            }
        };
        // SAFETY: mj_versionString returns a static NUL-terminated string.
        let have = unsafe { std::ffi::CStr::from_ptr((api.version)()) }.to_string_lossy().into_owned();
        if have != version {
            return Err(format!("{path} is MuJoCo {have}, the mujoco package is {version}"));
        }
        Ok(api)
    }
}

/// The state-signature bits of q, q̇, the applied generalised force and the time (`mjSTATE_QPOS`,
/// `mjSTATE_QVEL`, `mjSTATE_QFRC_APPLIED`, `mjSTATE_TIME` of the loaded version).
#[derive(Debug, Clone, Copy)]
pub struct Signature {
    pub qpos: i32,
    pub qvel: i32,
    pub qfrc_applied: i32,
    pub time: i32,
}

/// A MuJoCo model and data of the scenario's arm, and the map between its joints and nnadapt's.
pub struct MujocoArm<'l> {
    lib: &'l MujocoLib,
    m: *const c_void,
    d: *mut c_void,
    sig: Signature,
    /// Per nnadapt joint, its index into MuJoCo's qpos and into qvel (= qfrc_applied).
    qadr: Vec<usize>,
    vadr: Vec<usize>,
    /// The paper's two-link arm in absolute angles, MuJoCo's model in relative ones (θ = (q1, q2 − q1)).
    two_link: bool,
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    qfrc: Vec<f64>,
}

impl<'l> MujocoArm<'l> {
    /// # Safety
    /// `m` and `d` must be a live `mjModel*` and `mjData*` of `lib`, used by nothing else while
    /// the arm lives (the caller keeps them alive and holds off other users).
    pub unsafe fn new(lib: &'l MujocoLib, m: *const c_void, d: *mut c_void, sig: Signature, qadr: Vec<usize>, vadr: Vec<usize>, two_link: bool, joints: usize) -> Result<Self, String> {
        if m.is_null() || d.is_null() {
            return Err("no MuJoCo model or data".into());
        }
        if qadr.len() != joints {
            return Err(format!("MuJoCo's arm has {} joints, the scenario's {joints}", qadr.len()));
        }
        // SAFETY: m is a live model (the caller's promise).
        let (nq, nv, nf, nt) = unsafe { ((lib.state_size)(m, sig.qpos), (lib.state_size)(m, sig.qvel), (lib.state_size)(m, sig.qfrc_applied), (lib.state_size)(m, sig.time)) };
        let (nq, nv, nf) = (nq.max(0) as usize, nv.max(0) as usize, nf.max(0) as usize);
        if nf != nv || nt != 1 || qadr.len() != vadr.len() || qadr.iter().any(|&a| a >= nq) || vadr.iter().any(|&a| a >= nv) {
            return Err(format!("MuJoCo's state sizes (nq = {nq}, nv = {nv}, applied forces {nf}, time {nt}) do not fit the arm's joints (qpos {qadr:?}, qvel {vadr:?})"));
        }
        if two_link && qadr.len() != 2 {
            return Err("the two-link arm needs two joints".into());
        }
        Ok(Self { lib, m, d, sig, qadr, vadr, two_link, qpos: vec![0.0; nq], qvel: vec![0.0; nv], qfrc: vec![0.0; nv] })
    }

    /// The arm's (q, q̇) in nnadapt's joints (absolute angles on the two-link arm).
    fn state(&mut self, q: &mut [f64], qd: &mut [f64]) {
        // SAFETY: m, d valid (new); the buffers hold mj_stateSize values.
        unsafe {
            (self.lib.get_state)(self.m, self.d, self.qpos.as_mut_ptr(), self.sig.qpos);
            (self.lib.get_state)(self.m, self.d, self.qvel.as_mut_ptr(), self.sig.qvel);
        }
        for (i, (&a, &v)) in self.qadr.iter().zip(&self.vadr).enumerate() {
            q[i] = self.qpos[a];
            qd[i] = self.qvel[v];
        }
        if self.two_link {
            // q = (θ1, θ1 + θ2)
            q[1] += q[0];
            qd[1] += qd[0];
        }
    }

    /// Sets MuJoCo's clock (nothing in the rigid arm depends on it).
    fn set_time(&mut self, t: f64) {
        // SAFETY: m, d valid (new); one value for the time.
        unsafe { (self.lib.set_state)(self.m, self.d, &t, self.sig.time) };
    }

    /// One MuJoCo step with the joint torques `tau` applied (zero on every other dof); returns how far
    /// MuJoCo's clock advanced (less than the step where MuJoCo reset the state on the way).
    fn step(&mut self, tau: &[f64]) -> f64 {
        self.qfrc.fill(0.0);
        for (i, &v) in self.vadr.iter().enumerate() {
            self.qfrc[v] = tau[i];
        }
        if self.two_link {
            // τ_θ = T⁻ᵀ τ_q = (τ1 + τ2, τ2)
            self.qfrc[self.vadr[0]] += tau[1];
        }
        let (mut before, mut after) = (0.0, 0.0);
        // SAFETY: m, d valid (new); qfrc holds nv values, the time one.
        unsafe {
            (self.lib.get_state)(self.m, self.d, &mut before, self.sig.time);
            (self.lib.set_state)(self.m, self.d, self.qfrc.as_ptr(), self.sig.qfrc_applied);
            (self.lib.step)(self.m, self.d);
            (self.lib.get_state)(self.m, self.d, &mut after, self.sig.time);
        }
        after - before
    }
}

/// The arm as the external loop's plant ([`ExternalPlant`]): events and unmodelled torques at the
/// start of each MuJoCo step, the torque held over the period's `sub` steps.
struct Engine<'a, 'l, F> {
    arm: &'a mut MujocoArm<'l>,
    terms: &'a [nnadapt_core::plant::terms::Term],
    event_steps: Vec<usize>,
    next: usize,
    event: F,
    sub: usize,
    dt: f64,
    nperiods: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    unmodelled: Vec<f64>,
    tau: Vec<f64>,
}

impl<F: FnMut(usize) -> Result<(), SimError>> Engine<'_, '_, F> {
    /// Applies the events due at plant step `step`, then reads the state into (q, qd).
    fn at_step(&mut self, step: usize, ts: f64) -> Result<(), SimError> {
        while self.next < self.event_steps.len() && self.event_steps[self.next] <= step {
            (self.event)(self.next)?;
            self.next += 1;
        }
        self.arm.state(&mut self.q, &mut self.qd);
        match self.q.iter().chain(&self.qd).position(|x| !x.is_finite()) {
            Some(i) => {
                let nq = self.q.len();
                let signal = if i < nq { format!("q{}", i + 1) } else { format!("qd{}", i - nq + 1) };
                Err(SimError { time: ts, signal, reason: "is not finite in MuJoCo's state: the closed loop diverged".into() })
            }
            None => Ok(()),
        }
    }
}

impl<F: FnMut(usize) -> Result<(), SimError>> ExternalPlant for Engine<'_, '_, F> {
    fn measure(&mut self, k: usize, t: f64, q: &mut [f64], qd: &mut [f64]) -> Result<(), SimError> {
        self.at_step(k * self.sub, t)?;
        q.copy_from_slice(&self.q);
        qd.copy_from_slice(&self.qd);
        Ok(())
    }

    fn apply(&mut self, k: usize, t: f64, u: &[f64]) -> Result<(), SimError> {
        if k == self.nperiods {
            return Ok(()); // the last sample: no period after it
        }
        for j in 0..self.sub {
            let ts = t + j as f64 * self.dt;
            if j > 0 {
                self.at_step(k * self.sub + j, ts)?;
            }
            // τ = u − (τ_c + τ_d), the unmodelled torques at the step's start
            self.unmodelled.fill(0.0);
            for term in self.terms {
                term.add_into(ts, &self.q, &self.qd, &mut self.unmodelled);
            }
            for ((t, a), b) in self.tau.iter_mut().zip(u).zip(&self.unmodelled) {
                *t = a - b;
            }
            // A reset puts MuJoCo's clock to 0 before the step's integration.
            if !(self.arm.step(&self.tau) > 0.5 * self.dt) {
                let said = CatchWarnings::last().map(|w| format!(" (MuJoCo: {w})")).unwrap_or_default();
                return Err(SimError {
                    time: ts,
                    signal: "q".into(),
                    reason: format!("(or q̇, q̈) became NaN, infinite or huge in MuJoCo, which reset its state{said}: the closed loop diverged"),
                });
            }
        }
        Ok(())
    }
}

impl External {
    /// Runs the experiment with `arm` as the plant (set to the initial state by the caller): its trace
    /// and metrics, and MuJoCo's warnings during the run. `event(i)` applies event i of
    /// [`External::events`] to the model, at the start of the plant step [`External::event_steps`] gives.
    pub fn run_mujoco(&self, arm: &mut MujocoArm<'_>, event: impl FnMut(usize) -> Result<(), SimError>, trace: bool) -> (Result<RunResult, SimError>, Vec<String>) {
        let (_, sub, nperiods, dt) = self.timing();
        let nq = self.exp.plant.nq();
        let terms = crate::with_plant!(&self.exp.plant, |p, _ev| &p.terms[..]);
        // MuJoCo's clock from 1 s + 4 dt, so that a reset (to 0) shows as the clock not advancing by
        // dt, even in the first step.
        arm.set_time(1.0 + 4.0 * dt);
        let caught = CatchWarnings::new(arm.lib);
        let mut engine = Engine { arm, terms, event_steps: self.event_steps(), next: 0, event, sub, dt, nperiods, q: vec![0.0; nq], qd: vec![0.0; nq], unmodelled: vec![0.0; nq], tau: vec![0.0; nq] };
        let res = crate::closed_loop::run_external(&self.exp, &mut engine, trace);
        let warnings = caught.finish();
        (res, warnings)
    }
}
