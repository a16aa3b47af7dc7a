//! A built, validated experiment: what a run needs, shared read-only
//! across the runs of a batch.

use nnadapt_core::control::Controller;
use nnadapt_core::plant::Plant;
use nnadapt_core::reference::Reference;

use crate::actuators::ActuatorModel;
use crate::sensors::SensorModel;

/// How controller and plant are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopKind {
    /// Plant state and adaptive state integrated together by RK4 at step
    /// `dt`; u evaluated in every RK4 stage (the paper's continuous-time loop).
    Continuous,
    /// A digital controller at `control_period` with zero-order hold; the
    /// plant integrated by RK4 in substeps of `dt`; the adaptive state
    /// advanced by one Euler step per control period ([`nnadapt_core::control::step`]).
    Sampled,
}

/// Timing of a run. Built (validated) from the scenario's `[sim]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    pub horizon: f64,
    pub dt: f64,
    pub loop_kind: LoopKind,
    /// Control period; equals `dt` for the continuous loop.
    pub control_period: f64,
    /// Record every k-th control sample in the trace (metrics use every sample).
    pub trace_every: usize,
    /// Length of the final window for the `*_last5` metrics \[s\].
    pub metrics_window: f64,
    /// |e_i| threshold of `settle_time` and `recovery_time` \[rad\].
    pub threshold: f64,
    /// MuJoCo integrates the plant (from Python); [`crate::run`] refuses it.
    pub external_engine: bool,
    /// Per joint: |u_i| is clipped at this (∞: no limit) before the plant sees it.
    pub torque_limit: Vec<f64>,
    /// Per joint: the position range (−∞, ∞ where none) and the speed limit (∞), for the metrics.
    pub position_limits: Vec<(f64, f64)>,
    pub velocity_limit: Vec<f64>,
    /// Sampled loop: what the controller measures ([`crate::sensors`]); exact q and q̇ when `None`.
    pub sensors: Option<SensorModel>,
    /// Sampled loop: delay, lag and noise of the applied torque ([`crate::actuators`]); none when `None`.
    pub actuators: Option<ActuatorModel>,
}

impl SimSettings {
    /// Clips u at the torque limits in place; writes whether each joint's command was beyond its limit.
    #[inline(always)]
    pub fn saturate(&self, u: &mut [f64], saturated: &mut [bool]) {
        for ((ui, &lim), sat) in u.iter_mut().zip(&self.torque_limit).zip(saturated.iter_mut()) {
            *sat = ui.abs() > lim;
            *ui = clip(*ui, lim);
        }
    }

    /// Plant substeps per control period.
    pub fn substeps(&self) -> usize {
        (self.control_period / self.dt).round() as usize
    }
    /// Number of control periods in the horizon.
    pub fn nperiods(&self) -> usize {
        (self.horizon / self.control_period - 1e-9).ceil() as usize
    }
}

/// `x.clamp(-lim, lim)` for lim ≥ 0 (NaN stays NaN), as selects without clamp's assertion:
/// the loop over a pack's torques vectorises.
#[inline(always)]
fn clip(x: f64, lim: f64) -> f64 {
    if x > lim {
        lim
    } else if x < -lim {
        -lim
    } else {
        x
    }
}

pub use crate::event::Event;

#[cfg(test)]
mod tests {
    #[test]
    fn clip_is_clamp_bit_for_bit() {
        let xs = [0.0, -0.0, 1.0, -1.0, 2.5, -2.5, 1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 5e-324, -5e-324];
        let lims = [0.0, 1.0, 2.5, 1e-300, 1e300, f64::INFINITY];
        for &x in &xs {
            for &l in &lims {
                assert_eq!(super::clip(x, l).to_bits(), x.clamp(-l, l).to_bits(), "{x} at {l}");
            }
        }
    }
}

pub use crate::registry::{AnyController, AnyPlant};
use crate::with_controller;

impl AnyPlant {
    pub fn nq(&self) -> usize {
        crate::with_plant!(self, |p, _ev| nnadapt_core::plant::Plant::nq(p))
    }
    /// The joints' names (trace columns use 1…nq; these label plots and reports).
    pub fn joint_names(&self) -> Vec<String> {
        crate::with_plant!(self, |p, _ev| nnadapt_core::plant::Plant::joint_names(p))
    }
}

/// `with_setup!(exp, |s| body)`: `body` with `s` bound to the run's
/// [`Setup`], concretely typed for the experiment's plant and controller.
#[macro_export]
macro_rules! with_setup {
    ($exp:expr, |$s:ident| $body:expr) => {{
        let exp: &$crate::Experiment = $exp;
        $crate::with_plant!(&exp.plant, |p, ev| $crate::with_controller!(&exp.controller, |c| {
            let $s = exp.setup(p, ev, c);
            $body
        }))
    }};
}

/// Everything a run needs, validated.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub name: String,
    pub plant: AnyPlant,
    pub controller: AnyController,
    pub reference: Reference,
    pub q0: Vec<f64>,
    pub qd0: Vec<f64>,
    pub sim: SimSettings,
    /// The frame the task-space metrics follow, if any.
    pub task: Option<crate::task_space::TaskFrame>,
    /// The adaptive state to start from (`--initial-state`); the controller's own when `None`.
    /// Private: [`Experiment::set_initial_state`] checks it.
    pub(crate) initial_state: Option<Vec<f64>>,
}

impl Experiment {
    /// The checked initial state, if one was set.
    pub fn initial_state(&self) -> Option<&[f64]> {
        self.initial_state.as_deref()
    }

    /// Length of the controller's adaptive state.
    pub fn state_len(&self) -> usize {
        with_controller!(&self.controller, |c| nnadapt_core::control::Controller::state_len(c))
    }

    /// Starts the controller from `state` (e.g. what an earlier run learned):
    /// `state_len` finite values, put back on the controller's constraint set when the run starts.
    pub fn set_initial_state(&mut self, state: Vec<f64>) -> Result<(), StateError> {
        if state.len() != self.state_len() {
            return Err(StateError::Length { expected: self.state_len(), got: state.len() });
        }
        if let Some(index) = state.iter().position(|x| !x.is_finite()) {
            return Err(StateError::NonFinite { index });
        }
        self.initial_state = Some(state);
        Ok(())
    }

    /// The run's fixed parts for plant `p` and controller `c` (this experiment's, concretely typed;
    /// see [`with_setup!`](crate::with_setup)).
    pub fn setup<'a, P: Plant, C: Controller>(
        &'a self, plant: &'a P, events: &'a [Event<P::Param>], c: &'a C,
    ) -> Setup<'a, P, C> {
        Setup {
            plant,
            events,
            controller: c,
            reference: &self.reference,
            q0: &self.q0,
            qd0: &self.qd0,
            sim: &self.sim,
            task: self.task.as_ref(),
            initial_state: self.initial_state.as_deref(),
        }
    }
}

/// The fixed parts of one run: the models, the reference, the timing.
pub struct Setup<'a, P: Plant, C: Controller> {
    pub plant: &'a P,
    /// Sorted by time.
    pub events: &'a [Event<P::Param>],
    pub controller: &'a C,
    pub reference: &'a Reference,
    pub q0: &'a [f64],
    pub qd0: &'a [f64],
    pub sim: &'a SimSettings,
    pub task: Option<&'a crate::task_space::TaskFrame>,
    /// The adaptive state to start from instead of the controller's own;
    /// set through [`Experiment::set_initial_state`], which checks it.
    pub(crate) initial_state: Option<&'a [f64]>,
}

impl<P: Plant, C: Controller> Clone for Setup<'_, P, C> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<P: Plant, C: Controller> Copy for Setup<'_, P, C> {}

/// Why a state could not be set.
#[derive(Debug, Clone, PartialEq)]
pub enum StateError {
    Length { expected: usize, got: usize },
    NonFinite { index: usize },
}

impl std::fmt::Display for StateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StateError::Length { expected, got } => write!(f, "state: expected {expected} values, got {got}"),
            StateError::NonFinite { index } => write!(f, "state[{index}] is not finite"),
        }
    }
}

impl std::error::Error for StateError {}
