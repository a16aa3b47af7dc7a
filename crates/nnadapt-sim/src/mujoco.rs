//! The MuJoCo engine's loop (`sim.engine = "mujoco"`), in Rust: MuJoCo's C API
//! called through the shared library the `mujoco` Python package ships
//! (`libmujoco.so.X`, loaded with `libloading`; the process has it loaded
//! already, so this is the same library and the model and data the package
//! made are valid here). The Python package compiles the model, makes it the
//! rigid arm of eq. (1) and sets the initial state; this loop then runs every
//! control period and plant step without returning to Python, except to apply
//! an event (a payload) to the model.
//!
//! Only functions of MuJoCo's API are used, never its structs' layout:
//! `mj_step`, `mj_getState` / `mj_setState` (q, q̇ and the applied
//! generalised force, by the state-signature bits the package reports, which
//! differ between MuJoCo versions) and `mj_stateSize`.
//!
//! The loop is the one the native sampled loop runs, step for step: the
//! controller once per period on the sensors' measurement, its command through
//! the actuators' model and the torque limit, held over the period; the
//! unmodelled torques evaluated at the start of each MuJoCo step and held over
//! it; each event at the start of the plant step the native loop applies it
//! at. The measurements and torques are then replayed
//! ([`crate::closed_loop::replay`]) for the same trace and metrics.

use std::ffi::c_void;

use libloading::Library;

use crate::closed_loop::{ExternalPlant, RunResult};
use crate::error::SimError;
use crate::external::External;

type Step = unsafe extern "C" fn(*const c_void, *mut c_void);
type GetState = unsafe extern "C" fn(*const c_void, *const c_void, *mut f64, i32);
type SetState = unsafe extern "C" fn(*const c_void, *mut c_void, *const f64, i32);
type StateSize = unsafe extern "C" fn(*const c_void, i32) -> i32;

/// MuJoCo's entry points (valid while `_lib` lives).
pub struct MujocoLib {
    step: Step,
    get_state: GetState,
    set_state: SetState,
    state_size: StateSize,
    _lib: Library,
}

impl MujocoLib {
    /// Opens MuJoCo's shared library at `path`.
    ///
    /// # Safety
    /// `path` must be the MuJoCo library the caller's model and data come from (the one the
    /// `mujoco` package loaded): loading it runs its initialisers.
    pub unsafe fn open(path: &str) -> Result<Self, String> {
        // SAFETY: as the caller promises.
        let lib = unsafe { Library::new(path) }.map_err(|e| format!("{path}: could not be loaded: {e}"))?;
        let missing = |name: &str| format!("{path} has no function {name}: not a MuJoCo library of version 3 or later");
        // SAFETY: the types are those of mujoco.h (3.x, 4.x).
        unsafe {
            Ok(Self {
                step: *lib.get::<Step>(b"mj_step").map_err(|_| missing("mj_step"))?,
                get_state: *lib.get::<GetState>(b"mj_getState").map_err(|_| missing("mj_getState"))?,
                set_state: *lib.get::<SetState>(b"mj_setState").map_err(|_| missing("mj_setState"))?,
                state_size: *lib.get::<StateSize>(b"mj_stateSize").map_err(|_| missing("mj_stateSize"))?,
                _lib: lib,
            })
        }
    }
}

/// The state-signature bits of q, q̇ and the applied generalised force (`mjSTATE_QPOS`,
/// `mjSTATE_QVEL`, `mjSTATE_QFRC_APPLIED` of the loaded version).
#[derive(Debug, Clone, Copy)]
pub struct Signature {
    pub qpos: i32,
    pub qvel: i32,
    pub qfrc_applied: i32,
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
    pub unsafe fn new(lib: &'l MujocoLib, m: *const c_void, d: *mut c_void, sig: Signature, qadr: Vec<usize>, vadr: Vec<usize>, two_link: bool) -> Result<Self, String> {
        // SAFETY: as the caller promises.
        let (nq, nv, nf) = unsafe { ((lib.state_size)(m, sig.qpos), (lib.state_size)(m, sig.qvel), (lib.state_size)(m, sig.qfrc_applied)) };
        let (nq, nv, nf) = (nq.max(0) as usize, nv.max(0) as usize, nf.max(0) as usize);
        if nf != nv || qadr.len() != vadr.len() || qadr.iter().any(|&a| a >= nq) || vadr.iter().any(|&a| a >= nv) {
            return Err(format!("MuJoCo's state sizes (nq = {nq}, nv = {nv}, applied forces {nf}) do not fit the arm's joints (qpos {qadr:?}, qvel {vadr:?})"));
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

    /// One MuJoCo step with the joint torques `tau` applied (zero on every other dof).
    fn step(&mut self, tau: &[f64]) {
        self.qfrc.fill(0.0);
        for (i, &v) in self.vadr.iter().enumerate() {
            self.qfrc[v] = tau[i];
        }
        if self.two_link {
            // τ_θ = T⁻ᵀ τ_q = (τ1 + τ2, τ2)
            self.qfrc[self.vadr[0]] += tau[1];
        }
        // SAFETY: m, d valid (new); qfrc holds nv values.
        unsafe {
            (self.lib.set_state)(self.m, self.d, self.qfrc.as_ptr(), self.sig.qfrc_applied);
            (self.lib.step)(self.m, self.d);
        }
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
            self.arm.step(&self.tau);
        }
        Ok(())
    }
}

impl External {
    /// Runs the experiment with `arm` as the plant (set to the initial state by the caller) and
    /// returns its trace and metrics. `event(i)` applies event i of [`External::events`] to the
    /// model, at the start of the plant step [`External::event_steps`] gives.
    pub fn run_mujoco(&self, arm: &mut MujocoArm<'_>, event: impl FnMut(usize) -> Result<(), SimError>, trace: bool) -> Result<RunResult, SimError> {
        let (_, sub, nperiods, dt) = self.timing();
        let nq = self.exp.plant.nq();
        let terms = crate::with_plant!(&self.exp.plant, |p, _ev| &p.terms[..]);
        let mut engine = Engine { arm, terms, event_steps: self.event_steps(), next: 0, event, sub, dt, nperiods, q: vec![0.0; nq], qd: vec![0.0; nq], unmodelled: vec![0.0; nq], tau: vec![0.0; nq] };
        crate::closed_loop::run_external(&self.exp, &mut engine, trace)
    }
}
