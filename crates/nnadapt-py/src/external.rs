//! `nnadapt._core.External`: nnadapt_sim::external for the MuJoCo engine's Python loop.

use pyo3::prelude::*;

use nnadapt_sim::closed_loop::Io;
use nnadapt_sim::external::{External, ExternalEvent};

use crate::errors::*;
use crate::run::{to_py, PyRun};
use crate::scenario::PyScenario;

/// What a loop around an external engine (MuJoCo) needs of a built scenario:
/// the reference, the unmodelled torques, the events, the timing, and the
/// replay that turns its measurements into the simulator's trace and metrics.
#[pyclass(name = "External", module = "nnadapt._core")]
pub struct PyExternal {
    inner: External,
    /// The sensors' and actuators' state of the run in progress (`measure`, `actuate`).
    io: Io,
    /// The torque limits' flags of the last `actuate` (the replay records its own).
    sat: Vec<bool>,
}

#[pymethods]
impl PyExternal {
    /// Built from a scenario, the controller starting from `initial_state` if given.
    #[staticmethod]
    #[pyo3(signature = (sc, initial_state = None))]
    fn from_scenario(sc: &PyScenario, initial_state: Option<Vec<f64>>) -> PyResult<Self> {
        guard(|| {
            let exp = sc.inner.build().map_err(config_err)?;
            let inner = External::new(exp, initial_state).map_err(|e| PyConfigError::new_err((e.to_string(), "initial_state".to_string(), e.to_string())))?;
            let (io, sat) = (inner.io(), vec![false; inner.exp.plant.nq()]);
            Ok(Self { inner, io, sat })
        })
    }

    /// For each event (in the order of `events()`), the plant step k · substeps + j at whose start it applies.
    fn event_steps(&self) -> Vec<usize> {
        self.inner.event_steps()
    }

    /// (control period, plant substeps per period, number of periods, dt).
    fn timing(&self) -> (f64, usize, usize, f64) {
        self.inner.timing()
    }

    /// What the controller sees of the plant's (q, q̇) at the next control sample (`[sensors]`).
    fn measure(&mut self, q: Vec<f64>, qd: Vec<f64>) -> (Vec<f64>, Vec<f64>) {
        let (a, b) = self.io.measure(&q, &qd);
        (a.to_vec(), b.to_vec())
    }

    /// The controller's command of the next control period → the torque the plant gets
    /// (`[actuators]`: delay, lag, noise, then the torque limit).
    fn actuate(&mut self, mut u: Vec<f64>) -> Vec<f64> {
        self.io.actuate(&self.inner.exp.sim, &mut u, &mut self.sat);
        u
    }

    /// (q0, qd0).
    fn initial(&self) -> (Vec<f64>, Vec<f64>) {
        self.inner.initial()
    }

    /// q_r, q̇_r, q̈_r at t.
    fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        self.inner.reference(t)
    }

    /// τ_c + τ_d at (t, q, q̇): the scenario's unmodelled torques.
    fn unmodelled(&self, t: f64, q: Vec<f64>, qd: Vec<f64>) -> Vec<f64> {
        self.inner.unmodelled(t, &q, &qd)
    }

    /// The events, sorted: (t, what, values) (nnadapt_sim::external::ExternalEvent).
    fn events(&self) -> Vec<ExternalEvent> {
        self.inner.events()
    }

    /// The trace and metrics of the measured run (nnadapt_sim::closed_loop::replay).
    fn replay<'py>(&self, py: Python<'py>, q: Vec<f64>, qd: Vec<f64>, u: Vec<f64>, trace: bool) -> PyResult<PyRun<'py>> {
        guard(|| {
            let res = py.detach(|| self.inner.replay(&q, &qd, &u, trace));
            to_py(py, res.map_err(|e| sim_err(e, None))?)
        })
    }
}
