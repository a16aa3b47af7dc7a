//! `nnadapt._core.Scenario`: parse, override, resolve, check.

use pyo3::prelude::*;

use nnadapt_sim::scenario;
use nnadapt_sim::Scenario;

use crate::errors::{config_err, guard, scenario_err};

/// A parsed scenario (schema checked; invariants are checked by `check` and `simulate`).
#[pyclass(name = "Scenario", module = "nnadapt._core", frozen)]
#[derive(Clone)]
pub struct PyScenario {
    pub inner: Scenario,
}

#[pymethods]
impl PyScenario {
    /// Parses TOML text; `overrides` are `key.path=value` strings applied first.
    #[staticmethod]
    #[pyo3(signature = (text, overrides, default_name))]
    fn from_toml(text: &str, overrides: Vec<String>, default_name: &str) -> PyResult<Self> {
        guard(|| {
        Scenario::from_toml(text, &overrides, default_name).map(|inner| Self { inner }).map_err(scenario_err)
        })
    }

    /// Parses JSON text against the same schema.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        guard(|| {
        scenario::from_json_str(text).map(|inner| Self { inner }).map_err(scenario_err)
        })
    }

    fn with_overrides(&self, overrides: Vec<String>) -> PyResult<Self> {
        guard(|| {
        self.inner.with_overrides(&overrides).map(|inner| Self { inner }).map_err(scenario_err)
        })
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

    /// Number of joints (reads the plant's file; raises ScenarioError).
    #[getter]
    fn nq(&self) -> PyResult<usize> {
        guard(|| self.inner.nq().map_err(scenario_err))
    }

    /// The resolved scenario (every default filled in) as TOML.
    fn to_toml(&self) -> PyResult<String> {
        guard(|| self.inner.to_toml().map_err(scenario_err))
    }

    /// The resolved scenario as JSON.
    fn resolved_json(&self) -> PyResult<String> {
        guard(|| self.inner.resolve().map(|r| r.to_json()).map_err(scenario_err))
    }

    /// The scenario as given (defaults not filled in) as TOML (for pickling: TOML holds nan and inf).
    fn given_toml(&self) -> String {
        self.inner.given_toml()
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
        guard(|| {
        self.inner.build().map(|_| ()).map_err(config_err)
        })
    }

    fn __repr__(&self) -> String {
        match self.inner.nq() {
            Ok(n) => format!("Scenario(name={:?}, nq={n})", self.inner.name),
            Err(_) => format!("Scenario(name={:?})", self.inner.name),
        }
    }
}
