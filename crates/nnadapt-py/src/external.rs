//! `nnadapt._core.External`: nnadapt_sim::external and nnadapt_sim::mujoco for the MuJoCo engine.

use pyo3::prelude::*;

use nnadapt_sim::closed_loop::Io;
use nnadapt_sim::external::{External, ExternalEvent};
use nnadapt_sim::mujoco::{MujocoArm, MujocoLib, Signature};
use nnadapt_sim::SimError;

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

    /// The events, sorted: (t, what, values) (nnadapt_sim::external::ExternalEvent).
    fn events(&self) -> Vec<ExternalEvent> {
        self.inner.events()
    }

    /// The whole run with MuJoCo as the plant, its loop in Rust (nnadapt_sim::mujoco): `lib` the
    /// shared library the `mujoco` package loaded, `model` and `data` the addresses of its MjModel
    /// and MjData (`_address`; kept alive and unused by others during the call), `sig` the
    /// (mjSTATE_QPOS, mjSTATE_QVEL, mjSTATE_QFRC_APPLIED) bits, `qadr` / `vadr` each joint's index
    /// into qpos / qvel, `event(i)` a callable applying event i of `events()` to the model.
    #[allow(clippy::too_many_arguments)]
    fn run_mujoco<'py>(
        &self,
        py: Python<'py>,
        lib: String,
        model: usize,
        data: usize,
        sig: (i32, i32, i32),
        qadr: Vec<usize>,
        vadr: Vec<usize>,
        two_link: bool,
        event: Py<PyAny>,
        trace: bool,
    ) -> PyResult<PyRun<'py>> {
        guard(|| {
            let mut raised: Option<PyErr> = None;
            let res = py.detach(|| -> Result<_, Result<SimError, String>> {
                // SAFETY: the package loaded this library and made the model and data with it.
                let lib = unsafe { MujocoLib::open(&lib) }.map_err(Err)?;
                let sig = Signature { qpos: sig.0, qvel: sig.1, qfrc_applied: sig.2 };
                // SAFETY: live MjModel / MjData of that library (the caller's promise).
                let mut arm = unsafe { MujocoArm::new(&lib, model as *const _, data as *mut _, sig, qadr, vadr, two_link) }.map_err(Err)?;
                let apply = |i: usize| {
                    Python::attach(|py| event.call1(py, (i,)).map(drop)).map_err(|e| {
                        raised = Some(e);
                        SimError { time: f64::NAN, signal: "events".into(), reason: "could not be applied".into() }
                    })
                };
                self.inner.run_mujoco(&mut arm, apply, trace).map_err(Ok)
            });
            if let Some(e) = raised {
                return Err(e);
            }
            match res {
                Ok(run) => to_py(py, run),
                Err(Ok(e)) => Err(sim_err(e, None)),
                Err(Err(msg)) => Err(PyConfigError::new_err((format!("sim.engine: {msg}"), "sim.engine".to_string(), msg))),
            }
        })
    }

    /// The trace and metrics of the measured run (nnadapt_sim::closed_loop::replay).
    fn replay<'py>(&self, py: Python<'py>, q: Vec<f64>, qd: Vec<f64>, u: Vec<f64>, trace: bool) -> PyResult<PyRun<'py>> {
        guard(|| {
            let res = py.detach(|| self.inner.replay(&q, &qd, &u, trace));
            to_py(py, res.map_err(|e| sim_err(e, None))?)
        })
    }
}
