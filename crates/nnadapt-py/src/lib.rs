//! Thin PyO3 bindings: convert inputs, call one core function with the GIL
//! released, convert outputs. Exceptions are defined in `nnadapt.exceptions`.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

mod controller;
mod errors;
mod external;
mod plant;
mod python_controller;
mod run;
mod scenario;

use controller::PyController;
use errors::*;
use external::PyExternal;
use plant::PyPlant;
use run::{pack_lane_counts, pack_lanes, simulate, simulate_many};
use scenario::PyScenario;

/// A URDF document without the elements that say nothing about dynamics (what the loader parses).
#[pyfunction]
fn urdf_dynamics_only(text: &str) -> PyResult<String> {
    nnadapt_sim::urdf::without_ignored(text).map_err(PyValueError::new_err)
}

/// A bundled model's text (`name`: panda, ur5, two_link; `format`: urdf or mjcf), or None.
#[pyfunction]
fn bundled_model(name: &str, format: &str) -> Option<&'static str> {
    nnadapt_sim::chain_load::bundled(name, format)
}

/// Panics on purpose: exists only so that the test of the panic mapping has a panic to map.
#[pyfunction]
fn _panic_for_test() -> PyResult<()> {
    guard(|| panic!("the test of the panic mapping"))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PyController>()?;
    m.add_class::<PyPlant>()?;
    m.add_class::<PyExternal>()?;
    m.add_function(wrap_pyfunction!(bundled_model, m)?)?;
    m.add_function(wrap_pyfunction!(urdf_dynamics_only, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_many, m)?)?;
    m.add_function(wrap_pyfunction!(pack_lanes, m)?)?;
    m.add_function(wrap_pyfunction!(pack_lane_counts, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("CONTROLLER_KINDS", nnadapt_sim::scenario::ControllerConfig::BUILT_IN.to_vec())?;
    m.add("ALL_CONTROLLER_KINDS", nnadapt_sim::scenario::ControllerConfig::KINDS.to_vec())?;
    nnadapt_sim::foreign::set_python_factory(python_controller::factory);
    Ok(())
}
