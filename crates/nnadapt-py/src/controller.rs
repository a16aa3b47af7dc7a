//! `nnadapt._core.Controller`: any controller kind stepped in the user's own loop.

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use nnadapt_core::StepStatus;
use nnadapt_sim::Stepper;

use crate::errors::*;
use crate::scenario::PyScenario;

/// A controller for the caller's own loop: `step` computes u at the current
/// adaptive state and advances the state by dt, as the sampled-data loop and
/// the C ABI do (the same code). Not shared between threads at once.
#[pyclass(name = "Controller", module = "nnadapt._core")]
pub struct PyController {
    inner: Stepper,
}

pub fn vec_arg<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>, n: usize) -> PyResult<&'a [f64]> {
    let s = a.as_slice().map_err(|_| PyValueError::new_err(format!("{name}: expected a contiguous float64 array")))?;
    if s.len() != n {
        return Err(PyValueError::new_err(format!("{name}: expected {n} values, got {}", s.len())));
    }
    Ok(s)
}

#[pymethods]
impl PyController {
    /// Builds the scenario's controller (raises ConfigError).
    #[staticmethod]
    fn from_scenario(sc: &PyScenario) -> PyResult<Self> {
        guard(|| {
        Stepper::from_scenario(&sc.inner).map(|inner| Self { inner }).map_err(config_err)
        })
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    #[getter]
    fn nq(&self) -> usize {
        self.inner.nq()
    }

    #[getter]
    fn state_len(&self) -> usize {
        self.inner.state_len()
    }

    /// u (nq) at (t, q, q̇, q_r, q̇_r, q̈_r); then the state advanced by dt. Raises StepError.
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        q: PyReadonlyArray1<'py, f64>,
        qd: PyReadonlyArray1<'py, f64>,
        q_ref: PyReadonlyArray1<'py, f64>,
        qd_ref: PyReadonlyArray1<'py, f64>,
        qdd_ref: PyReadonlyArray1<'py, f64>,
        dt: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
        let n = self.inner.nq();
        let (q, qd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?);
        let (r, rd, rdd) = (vec_arg("q_ref", &q_ref, n)?, vec_arg("qd_ref", &qd_ref, n)?, vec_arg("qdd_ref", &qdd_ref, n)?);
        if !(t.is_finite() && dt.is_finite() && dt >= 0.0) {
            return Err(StepError::new_err((format!("t = {t} and dt = {dt}: expected finite values, dt >= 0"), "non_finite_input")));
        }
        let mut tau = vec![0.0; n];
        match self.inner.step(t, q, qd, r, rd, rdd, dt, &mut tau) {
            StepStatus::Ok => Ok(PyArray1::from_vec(py, tau)),
            status => {
                let (code, what) = match status {
                    StepStatus::NonFiniteInput => ("non_finite_input", "an input is NaN or infinite"),
                    StepStatus::GHatNotPositive => ("controller", "the control law is undefined here (an estimate g_hat_i <= 0)"),
                    _ => ("non_finite_result", "the torque or the state's rate came out NaN or infinite"),
                };
                Err(StepError::new_err((format!("step at t = {t}: {what}; the state was not advanced"), code)))
            }
        }
        })
    }

    /// Back to the initial adaptive state.
    fn reset(&mut self) {
        self.inner.reset()
    }

    /// A copy of the adaptive state (weights, estimates).
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.state())
    }

    /// Sets the adaptive state (projected onto the controller's constraint set). Raises ValueError.
    fn set_state(&mut self, x: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let s = x.as_slice().map_err(|_| PyValueError::new_err("state: expected a contiguous float64 array"))?;
        self.inner.set_state(s).map_err(|e| PyValueError::new_err(e.to_string()))
    }
}
