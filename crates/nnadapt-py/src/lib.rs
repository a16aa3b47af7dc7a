//! Thin PyO3 bindings: convert inputs, call one core function with the GIL
//! released, convert outputs. Exceptions are defined in `nnadapt.exceptions`.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;

use nnadapt_sim::scenario;
use nnadapt_sim::{ConfigError, RunResult, Scenario, SimError};

mod exc {
    pyo3::import_exception!(nnadapt.exceptions, ScenarioError);
    pyo3::import_exception!(nnadapt.exceptions, ConfigError);
    pyo3::import_exception!(nnadapt.exceptions, SimulationDiverged);
}
use exc::{ConfigError as PyConfigError, ScenarioError, SimulationDiverged};

fn scenario_err(e: ConfigError) -> PyErr {
    ScenarioError::new_err((e.to_string(), e.path, e.message))
}

fn config_err(e: ConfigError) -> PyErr {
    PyConfigError::new_err((e.to_string(), e.path, e.message))
}

fn sim_err(e: SimError, index: Option<usize>) -> PyErr {
    SimulationDiverged::new_err((e.to_string(), e.time, e.signal, e.reason, index))
}

/// A parsed scenario (schema checked; invariants are checked by `check` and `simulate`).
#[pyclass(name = "Scenario", module = "nnadapt._core", frozen)]
#[derive(Clone)]
struct PyScenario {
    inner: Scenario,
}

#[pymethods]
impl PyScenario {
    /// Parses TOML text; `overrides` are `key.path=value` strings applied first.
    #[staticmethod]
    #[pyo3(signature = (text, overrides, default_name))]
    fn from_toml(text: &str, overrides: Vec<String>, default_name: &str) -> PyResult<Self> {
        Scenario::from_toml(text, &overrides, default_name).map(|inner| Self { inner }).map_err(scenario_err)
    }

    /// Parses JSON text against the same schema.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        scenario::from_json_str(text).map(|inner| Self { inner }).map_err(scenario_err)
    }

    fn with_overrides(&self, overrides: Vec<String>) -> PyResult<Self> {
        self.inner.with_overrides(&overrides).map(|inner| Self { inner }).map_err(scenario_err)
    }

    fn with_name(&self, name: &str) -> Self {
        let mut inner = self.inner.clone();
        inner.name = name.to_string();
        Self { inner }
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn nq(&self) -> usize {
        self.inner.nq()
    }

    /// The resolved scenario (every default filled in) as TOML.
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// The resolved scenario as JSON.
    fn resolved_json(&self) -> String {
        self.inner.resolve().to_json()
    }

    /// The scenario as given (defaults not filled in) as JSON.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// The controller's kind (`nn_adaptive`, `pd`, ...).
    #[getter]
    fn controller_kind(&self) -> &'static str {
        self.inner.controller.tag()
    }

    /// Checks every invariant (raises ConfigError); runs nothing.
    fn check(&self) -> PyResult<()> {
        self.inner.build().map(|_| ()).map_err(config_err)
    }

    fn __repr__(&self) -> String {
        format!("Scenario(name={:?}, nq={})", self.inner.name, self.inner.nq())
    }
}

type PyRun<'py> = (String, Option<Bound<'py, PyAny>>, Vec<String>);

fn to_py<'py>(py: Python<'py>, r: RunResult) -> PyResult<PyRun<'py>> {
    let metrics = r.metrics.to_json();
    match r.trace {
        Some(tr) => {
            let (nrow, ncol) = (tr.nrow(), tr.ncol());
            let arr = PyArray1::from_vec(py, tr.data).reshape([nrow, ncol])?;
            Ok((metrics, Some(arr.into_any()), tr.columns))
        }
        None => Ok((metrics, None, Vec::new())),
    }
}

/// Builds and runs one scenario with the GIL released.
/// Returns (metrics as JSON, trace array (nrow × ncol) or None, column names).
#[pyfunction]
#[pyo3(signature = (sc, trace = true))]
fn simulate<'py>(py: Python<'py>, sc: &PyScenario, trace: bool) -> PyResult<PyRun<'py>> {
    let exp = sc.inner.build().map_err(config_err)?;
    let res = py.detach(|| nnadapt_sim::run(&exp, trace)).map_err(|e| sim_err(e, None))?;
    to_py(py, res)
}

/// Builds every scenario, then runs them in parallel (rayon) with the GIL
/// released. Returns, per scenario, (metrics JSON, trace, columns) or a
/// SimulationDiverged instance (not raised) for a failed run.
#[pyfunction]
#[pyo3(signature = (scenarios, trace = false, threads = None))]
fn simulate_many<'py>(
    py: Python<'py>,
    scenarios: Vec<PyRef<'py, PyScenario>>,
    trace: bool,
    threads: Option<usize>,
) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let mut exps = Vec::with_capacity(scenarios.len());
    for (i, s) in scenarios.iter().enumerate() {
        exps.push(s.inner.build().map_err(|e| config_err(ConfigError::new(e.path, format!("{} (scenario {i}, {:?})", e.message, s.inner.name))))?);
    }
    let results = py.detach(|| nnadapt_sim::batch::run_many_with_threads(&exps, trace, threads)).map_err(|e| PyConfigError::new_err((e.clone(), "threads".to_string(), e)))?;
    let mut out = Vec::with_capacity(results.len());
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Ok(res) => out.push(to_py(py, res)?.into_pyobject(py)?.into_any()),
            Err(e) => out.push(sim_err(e, Some(i)).into_value(py).into_bound(py).into_any()),
        }
    }
    Ok(out)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_many, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
