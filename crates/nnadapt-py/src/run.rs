//! `simulate` and `simulate_many`: build, run with the GIL released, convert back.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

use nnadapt_sim::{ConfigError, RunResult};

use crate::errors::{config_err, guard, raise_if_cancelled, sim_err, watch_signals, PyConfigError};
use crate::python_controller;
use crate::scenario::PyScenario;

pub type PyRun<'py> = (String, Option<Bound<'py, PyAny>>, Vec<String>, Bound<'py, PyArray1<f64>>);

pub fn to_py<'py>(py: Python<'py>, r: RunResult) -> PyResult<PyRun<'py>> {
    let metrics = r.metrics.to_json();
    let state = PyArray1::from_vec(py, r.final_state);
    match r.trace {
        Some(tr) => {
            let (nrow, ncol) = (tr.nrow(), tr.ncol());
            let arr = PyArray1::from_vec(py, tr.data).reshape([nrow, ncol])?;
            Ok((metrics, Some(arr.into_any()), tr.columns, state))
        }
        None => Ok((metrics, None, Vec::new(), state)),
    }
}

/// Builds and runs one scenario with the GIL released, from the controller's
/// own initial state or `initial_state`. Returns (metrics as JSON, trace array
/// (nrow × ncol) or None, column names, final adaptive state).
#[pyfunction]
#[pyo3(signature = (sc, trace = true, initial_state = None, controller = None))]
pub fn simulate<'py>(py: Python<'py>, sc: &PyScenario, trace: bool, initial_state: Option<Vec<f64>>, controller: Option<Py<PyAny>>) -> PyResult<PyRun<'py>> {
        guard(|| {
    let mut exp = sc.inner.build().map_err(config_err)?;
    if let Some(obj) = controller {
        let nq = exp.plant.nq();
        let law = python_controller::PyLaw::new(py, obj, nq).map_err(|e| config_err(e.within("controller")))?;
        let c = nnadapt_sim::foreign::Foreign::new(std::sync::Arc::new(law), nq).map_err(|e| config_err(e.within("controller")))?;
        exp.controller = nnadapt_sim::AnyController::Python(c);
    }
    if let Some(state) = initial_state {
        exp.set_initial_state(state).map_err(|e| PyConfigError::new_err((e.to_string(), "initial_state".to_string(), e.to_string())))?;
    }
    watch_signals();
    let res = py.detach(|| nnadapt_sim::run(&exp, trace));
    raise_if_cancelled(py)?;
    let res = res.map_err(|e| sim_err(e, None))?;
    to_py(py, res)
        })
    }

/// The runs `simulate_many` packs at a time by default on this CPU: 8 with AVX-512 (in a build
/// with the `lanes8` feature), else 4.
#[pyfunction]
pub fn pack_lanes() -> usize {
    nnadapt_sim::pack::lanes()
}

/// The pack sizes this build has on this CPU: [4], or [4, 8] with the `lanes8` feature on a CPU with AVX-512.
#[pyfunction]
pub fn pack_lane_counts() -> Vec<usize> {
    nnadapt_sim::pack::lane_counts().to_vec()
}

/// Builds every scenario, then runs them in parallel (rayon) with the GIL
/// released. Returns, per scenario, (metrics JSON, trace, columns) or a
/// SimulationDiverged instance (not raised) for a failed run.
#[pyfunction]
#[pyo3(signature = (scenarios, trace = false, threads = None, lanes = None))]
pub fn simulate_many<'py>(
    py: Python<'py>,
    scenarios: Vec<PyRef<'py, PyScenario>>,
    trace: bool,
    threads: Option<usize>,
    lanes: Option<usize>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
        guard(|| {
    let mut exps = Vec::with_capacity(scenarios.len());
    for (i, s) in scenarios.iter().enumerate() {
        exps.push(s.inner.build().map_err(|e| config_err(ConfigError::new(e.path, format!("{} (scenario {i}, {:?})", e.message, s.inner.name))))?);
    }
    watch_signals();
    let results = py.detach(|| nnadapt_sim::batch::run_many_with(&exps, trace, threads, lanes.unwrap_or_else(nnadapt_sim::pack::lanes)));
    raise_if_cancelled(py)?;
    let results = results.map_err(|e| match ["lanes", "threads"].into_iter().find(|k| e.starts_with(&format!("{k}:"))) {
        Some(key) => PyConfigError::new_err((e.clone(), key.to_string(), e)),
        None => pyo3::exceptions::PyRuntimeError::new_err(e), // no thread pool could be started
    })?;
    let mut out = Vec::with_capacity(results.len());
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Ok(res) => out.push(to_py(py, res)?.into_pyobject(py)?.into_any()),
            Err(e) => out.push(sim_err(e, Some(i)).into_value(py).into_bound(py).into_any()),
        }
    }
    Ok(out)
        })
    }
