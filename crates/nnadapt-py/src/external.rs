//! `nnadapt._core.External`: nnadapt_sim::external and nnadapt_sim::mujoco for the MuJoCo engine.

use pyo3::prelude::*;

use nnadapt_sim::closed_loop::Io;
use nnadapt_sim::external::{External, ExternalEvent};
use nnadapt_sim::mujoco::{MujocoArm, MujocoLib, Signature};
use nnadapt_sim::SimError;

use crate::errors::*;
use crate::run::{to_py, PyRun};
use crate::scenario::PyScenario;

/// A built scenario seen by an external engine: the reference, the events and the
/// timing, the MuJoCo engine's loop (`run_mujoco`), and the replay of a recorded
/// run's measurements into the simulator's trace and metrics.
#[pyclass(name = "External", module = "nnadapt._core")]
pub struct PyExternal {
    inner: External,
    /// The actuators' state for `actuate` (the loops make their own).
    io: Io,
    /// The torque limits' flags of the last `actuate`.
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
    /// shared library the `mujoco` package loaded and `version` its `mj_versionString()`, `model`
    /// and `data` its MjModel and MjData (held for the call; the event callback changes them in
    /// place), `sig` the (mjSTATE_QPOS, mjSTATE_QVEL, mjSTATE_QFRC_APPLIED, mjSTATE_TIME) bits,
    /// `qadr` / `vadr` each joint's index into qpos / qvel, `event(i)` a callable applying event i
    /// of `events()` to the model.
    #[allow(clippy::too_many_arguments)]
    fn run_mujoco<'py>(
        &self,
        py: Python<'py>,
        lib: String,
        version: String,
        model: Bound<'py, PyAny>,
        data: Bound<'py, PyAny>,
        sig: (i32, i32, i32, i32),
        qadr: Vec<usize>,
        vadr: Vec<usize>,
        two_link: bool,
        event: Py<PyAny>,
        trace: bool,
    ) -> PyResult<PyRun<'py>> {
        guard(|| {
            let address = |o: &Bound<'py, PyAny>, what: &str| -> PyResult<usize> {
                let a: usize = o.getattr("_address").and_then(|a| a.extract()).map_err(|_| {
                    pyo3::exceptions::PyTypeError::new_err(format!("{what}: expected a mujoco.{what} (with _address)"))
                })?;
                if a == 0 {
                    return Err(pyo3::exceptions::PyValueError::new_err(format!("{what}: a null MuJoCo object")));
                }
                Ok(a)
            };
            let (m, d) = (address(&model, "MjModel")?, address(&data, "MjData")?);
            let mut raised: Option<PyErr> = None;
            watch_signals();
            let res = py.detach(|| -> Result<_, Result<SimError, String>> {
                // SAFETY: a MuJoCo library (the package's, checked loaded and of its version).
                let lib = unsafe { MujocoLib::open(&lib, &version) }.map_err(Err)?;
                let sig = Signature { qpos: sig.0, qvel: sig.1, qfrc_applied: sig.2, time: sig.3 };
                // SAFETY: the MjModel / MjData objects are alive (held by this call) and of that library.
                let nq = self.inner.exp.plant.nq();
                let mut arm = unsafe { MujocoArm::new(&lib, m as *const _, d as *mut _, sig, qadr, vadr, two_link, nq) }.map_err(Err)?;
                let apply = |i: usize| {
                    Python::attach(|py| event.call1(py, (i,)).map(drop)).map_err(|e| {
                        raised = Some(e);
                        SimError { time: f64::NAN, signal: "events".into(), reason: "could not be applied".into() }
                    })
                };
                let (res, warnings) = self.inner.run_mujoco(&mut arm, apply, trace);
                Ok((res.map_err(Ok)?, warnings))
            });
            raise_if_cancelled(py)?;
            if let Some(e) = raised {
                return Err(e);
            }
            let res = match res {
                Ok((run, warnings)) => {
                    for w in warnings {
                        let msg = std::ffi::CString::new(format!("MuJoCo: {w}")).unwrap_or_default();
                        PyErr::warn(py, &py.get_type::<pyo3::exceptions::PyRuntimeWarning>(), &msg, 1)?;
                    }
                    Ok(run)
                }
                Err(e) => Err(e),
            };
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
            watch_signals();
            let res = py.detach(|| self.inner.replay(&q, &qd, &u, trace));
            raise_if_cancelled(py)?;
            to_py(py, res.map_err(|e| sim_err(e, None))?)
        })
    }
}
