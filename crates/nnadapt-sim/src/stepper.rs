//! A controller for a user's own loop (a robot driver, the C ABI, Python):
//! the controller, its data and its adaptive state in one object, stepped
//! by [`control::step`] — the code the simulator's sampled-data loop runs.

use nnadapt_core::control::{self, Controller, RefSample};
use nnadapt_core::{ConfigError, StepStatus};

use crate::experiment::Experiment;
pub use crate::experiment::StateError;
use crate::scenario::Scenario;
use crate::with_controller;

/// One controller of any kind, ready to step. Made once (allocates); [`Stepper::step`] does not.
pub struct Stepper {
    inner: Box<dyn Steps>,
    kind: &'static std::ffi::CStr,
}

/// What a [`Stepper`] needs of a concrete controller, object-safe.
trait Steps: Send + Sync {
    fn nq(&self) -> usize;
    #[allow(clippy::too_many_arguments)]
    fn step(&mut self, t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, dt: f64, tau: &mut [f64]) -> StepStatus;
    fn reset(&mut self);
    fn state(&self) -> &[f64];
    fn set_state(&mut self, s: &[f64]);
}

struct Bound<C: Controller> {
    c: C,
    d: C::Data,
    state: Vec<f64>,
    rate: Vec<f64>,
    /// u of the step in progress; copied to the caller's `tau` only on success.
    u: Vec<f64>,
}

impl<C: Controller + 'static> Steps for Bound<C>
where
    C::Data: Sync,
{
    fn nq(&self) -> usize {
        self.c.nq()
    }
    fn step(&mut self, t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, dt: f64, tau: &mut [f64]) -> StepStatus {
        let status = control::step(&self.c, &mut self.d, t, q, qd, r, &mut self.state, &mut self.rate, dt, &mut self.u);
        if status == StepStatus::Ok {
            tau.copy_from_slice(&self.u);
        }
        status
    }
    fn reset(&mut self) {
        self.c.initial_state(&mut self.state);
    }
    fn state(&self) -> &[f64] {
        &self.state
    }
    fn set_state(&mut self, s: &[f64]) {
        self.state.copy_from_slice(s);
        self.c.put_back(&mut self.state);
    }
}

fn bind<C: Controller + 'static>(c: C) -> Box<dyn Steps>
where
    C::Data: Sync,
{
    let mut state = vec![0.0; c.state_len()];
    c.initial_state(&mut state);
    Box::new(Bound { d: c.make_data(), rate: vec![0.0; state.len()], u: vec![0.0; c.nq()], state, c })
}


impl Stepper {
    /// The experiment's controller, from the experiment's initial state (the rest of the experiment is dropped).
    pub fn from_experiment(exp: Experiment) -> Self {
        let kind = exp.controller.kind_c();
        let initial = exp.initial_state().map(<[f64]>::to_vec);
        let mut inner = with_controller!(exp.controller, |c| bind(c));
        if let Some(s) = initial {
            // Checked by Experiment::set_initial_state.
            inner.set_state(&s);
        }
        Self { inner, kind }
    }

    /// From a whole scenario: its `[controller]`, and the plant for a nominal model's defaults.
    pub fn from_scenario(sc: &Scenario) -> Result<Self, ConfigError> {
        Ok(Self::from_experiment(sc.build()?))
    }

    /// From a scenario file's text.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        Self::from_scenario(&Scenario::from_toml(text, &[], "controller")?)
    }

    pub fn kind(&self) -> &'static str {
        self.kind.to_str().unwrap_or_default()
    }

    /// [`Stepper::kind`] as a C string (static storage).
    pub fn kind_c(&self) -> &'static std::ffi::CStr {
        self.kind
    }

    pub fn nq(&self) -> usize {
        self.inner.nq()
    }

    pub fn state_len(&self) -> usize {
        self.inner.state().len()
    }

    /// u at the current state into `tau` (nq), then the state advanced by
    /// `dt` (Euler, put back on its set). On failure neither `tau` nor the
    /// state changes. Every slice has nq values; callers check.
    /// Real-time safe: no allocation, lock or I/O.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step(&mut self, t: f64, q: &[f64], qd: &[f64], q_ref: &[f64], qd_ref: &[f64], qdd_ref: &[f64], dt: f64, tau: &mut [f64]) -> StepStatus {
        self.inner.step(t, q, qd, RefSample { q: q_ref, qd: qd_ref, qdd: qdd_ref }, dt, tau)
    }

    /// Back to the initial adaptive state.
    pub fn reset(&mut self) {
        self.inner.reset()
    }

    /// The adaptive state (weights, estimates), `state_len` values.
    pub fn state(&self) -> &[f64] {
        self.inner.state()
    }

    /// Sets the adaptive state (e.g. what a simulation learned), projected
    /// onto the controller's constraint set.
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), StateError> {
        if s.len() != self.state_len() {
            return Err(StateError::Length { expected: self.state_len(), got: s.len() });
        }
        if let Some(index) = s.iter().position(|x| !x.is_finite()) {
            return Err(StateError::NonFinite { index });
        }
        self.inner.set_state(s);
        Ok(())
    }
}
