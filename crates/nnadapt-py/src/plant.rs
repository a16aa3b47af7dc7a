//! `nnadapt._core.Plant`: a scenario's rigid model and its algorithms (RigidModel).

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use nnadapt_core::plant::{RigidData, RigidModel};

use crate::controller::vec_arg;
use crate::errors::*;
use crate::scenario::PyScenario;

/// A rigid arm's dynamics, numpy in and out: the scenario's `[plant]` at t = 0, without
/// its unmodelled terms. Not shared between threads at once.
#[pyclass(name = "Plant", module = "nnadapt._core")]
pub struct PyPlant {
    model: RigidModel,
    data: RigidData,
}

impl PyPlant {
    fn n(&self) -> usize {
        self.model.nq()
    }
}

#[pymethods]
impl PyPlant {
    /// The plant of a scenario (raises ScenarioError naming the file and element).
    #[staticmethod]
    fn from_scenario(sc: &PyScenario) -> PyResult<Self> {
        guard(|| {
            let model = sc.inner.rigid_model().map_err(scenario_err)?;
            if let RigidModel::TwoLink(a) = &model {
                a.validate().map_err(|e| scenario_err(e.within("plant")))?;
            }
            Ok(Self { data: model.make_data(), model })
        })
    }

    #[getter]
    fn nq(&self) -> usize {
        self.n()
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joint_names()
    }

    /// M(q), nq × nq.
    fn mass_matrix<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.n();
        let mut m = vec![0.0; n * n];
        self.model.mass_matrix(&mut self.data, vec_arg("q", &q, n)?, &mut m);
        Ok(PyArray1::from_vec(py, m).reshape([n, n])?.into_any())
    }

    /// c(q, q̇) + g(q).
    fn bias<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let mut out = vec![0.0; n];
        self.model.bias(&mut self.data, vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    /// g(q).
    fn gravity<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let mut out = vec![0.0; n];
        self.model.gravity(&mut self.data, vec_arg("q", &q, n)?, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    /// M(q) q̈ + c(q, q̇) + g(q) (RNEA).
    fn inverse_dynamics<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>, qdd: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let mut out = vec![0.0; n];
        self.model.inverse_dynamics(&mut self.data, vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("qdd", &qdd, n)?, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    /// q̈ = M⁻¹(τ − c − g) (ABA for chains). Raises ValueError if M is not positive definite.
    fn forward_dynamics<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>, tau: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.n();
        let mut out = vec![0.0; n];
        if !self.model.forward_dynamics(&mut self.data, vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("tau", &tau, n)?, &mut out) {
            return Err(PyValueError::new_err("forward dynamics failed: M(q) is not positive definite or the result is not finite"));
        }
        Ok(PyArray1::from_vec(py, out))
    }

    /// Chains: Y (nq × 10 nq) with Y π = RNEA(q, q̇, q̈), π = `params()` (Pinocchio's order).
    fn regressor<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>, qdd: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyAny>> {
        if !matches!(self.model, RigidModel::Chain(_)) {
            return Err(PyValueError::new_err("regressor: the two-link arm's is the 5-parameter one of Slotine-Li; this is for chains"));
        }
        let n = self.n();
        let qd_ = vec_arg("qd", &qd, n)?;
        let mut y = vec![0.0; n * 10 * n];
        self.model.regressor(&mut self.data, vec_arg("q", &q, n)?, qd_, qd_, vec_arg("qdd", &qdd, n)?, &mut y);
        Ok(PyArray1::from_vec(py, y).reshape([n, 10 * n])?.into_any())
    }

    /// Chains: the ten inertial parameters of every body (after merging fixed links), 10 nq.
    fn params<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if !matches!(self.model, RigidModel::Chain(_)) {
            return Err(PyValueError::new_err("params: for chains"));
        }
        Ok(PyArray1::from_vec(py, self.model.params()))
    }

    /// Kinetic plus potential energy.
    fn energy(&mut self, q: PyReadonlyArray1<'_, f64>, qd: PyReadonlyArray1<'_, f64>) -> PyResult<f64> {
        let n = self.n();
        Ok(self.model.energy(&mut self.data, vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?))
    }
}
