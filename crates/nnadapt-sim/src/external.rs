//! What a loop around an external engine (MuJoCo: [`crate::mujoco`]) needs
//! of a built experiment: the reference, the events and the timing, and the
//! replay that turns a recorded run's measurements into the simulator's own
//! trace and metrics ([`crate::closed_loop::replay`]).

use nnadapt_core::plant::chain::spatial::RigidInertia;
use nnadapt_core::plant::ChainParam;

use crate::closed_loop::{self, RunResult};
use crate::error::SimError;
use crate::experiment::{AnyPlant, Experiment, StateError};

/// An event as an external engine applies it: two-link, (t, "m2", [value]);
/// chains, (t, the body's link name, its ten inertial parameters afterwards).
pub type ExternalEvent = (f64, String, Vec<f64>);

/// A built experiment seen by an external engine.
pub struct External {
    pub exp: Experiment,
}

impl External {
    /// The controller starting from `initial_state` if given.
    pub fn new(mut exp: Experiment, initial_state: Option<Vec<f64>>) -> Result<Self, StateError> {
        if let Some(s) = initial_state {
            exp.set_initial_state(s)?;
        }
        Ok(Self { exp })
    }

    /// For each event (in the order of [`External::events`]), the plant step k · substeps + j at whose start it applies.
    pub fn event_steps(&self) -> Vec<usize> {
        closed_loop::event_steps(&self.exp)
    }

    /// (control period, plant substeps per period, number of periods, dt).
    pub fn timing(&self) -> (f64, usize, usize, f64) {
        let s = &self.exp.sim;
        (s.control_period, s.substeps(), s.nperiods(), s.dt)
    }

    /// The sensors and actuators of a run from its first sample, as the native sampled loop has them
    /// ([`closed_loop::Io`]), for a caller that actuates by itself (the loops make their own).
    pub fn io(&self) -> closed_loop::Io {
        closed_loop::Io::new(&self.exp.sim, self.exp.plant.nq())
    }

    /// (q0, qd0).
    pub fn initial(&self) -> (Vec<f64>, Vec<f64>) {
        (self.exp.q0.clone(), self.exp.qd0.clone())
    }

    /// q_r, q̇_r, q̈_r at t.
    pub fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = self.exp.plant.nq();
        let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.exp.reference.eval(t, &mut q, &mut qd, &mut qdd);
        (q, qd, qdd)
    }

    /// The events, sorted by time.
    pub fn events(&self) -> Vec<ExternalEvent> {
        match &self.exp.plant {
            AnyPlant::TwoLink(_, ev) => ev.iter().map(|e| (e.t, format!("{:?}", e.param).to_lowercase(), vec![e.value])).collect(),
            AnyPlant::Chain(p, ev) => ev
                .iter()
                .map(|e| {
                    let ChainParam::Payload { body, com } = e.param;
                    let total = p.model.inertia[body].add(&RigidInertia::point(e.value, &com.into()));
                    (e.t, p.model.link_names[body].clone(), total.params().to_vec())
                })
                .collect(),
        }
    }

    /// The trace and metrics of the measured run.
    pub fn replay(&self, q: &[f64], qd: &[f64], u: &[f64], trace: bool) -> Result<RunResult, SimError> {
        closed_loop::replay(&self.exp, q, qd, u, trace)
    }
}
