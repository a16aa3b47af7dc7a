//! `nnadapt._core.Plant`: a scenario's rigid model and its algorithms (RigidModel).

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use nnadapt_core::plant::{FrameAxes, RigidData, RigidModel};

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

    fn frame(&self, name: &str) -> PyResult<usize> {
        self.model.frame_index(name).ok_or_else(|| PyValueError::new_err(format!("no frame is named '{name}' (frames: {})", self.model.frame_names().join(", "))))
    }
}

fn axes(reference: &str) -> PyResult<FrameAxes> {
    match reference {
        "world_aligned" => Ok(FrameAxes::WorldAligned),
        "local" => Ok(FrameAxes::Local),
        other => Err(PyValueError::new_err(format!("reference: expected \"world_aligned\" or \"local\", got {other:?}"))),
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

    /// Every frame (a chain's links; the two-link arm's base, link1, link2).
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.model.frame_names()
    }

    /// Each frame's parent frame index (None for the root): the links' tree.
    #[getter]
    fn frame_parents(&self) -> Vec<Option<usize>> {
        self.model.frame_parents()
    }

    /// The frame's world pose at q, a 4 × 4 homogeneous transform.
    fn frame_pose<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, frame: &str) -> PyResult<Bound<'py, PyAny>> {
        let (f, n) = (self.frame(frame)?, self.n());
        let (rot, pos) = self.model.frame_pose(&mut self.data, vec_arg("q", &q, n)?, f);
        let mut t = vec![0.0; 16];
        for r in 0..3 {
            for c in 0..3 {
                t[4 * r + c] = rot[(r, c)];
            }
            t[4 * r + 3] = pos[r];
        }
        t[15] = 1.0;
        Ok(PyArray1::from_vec(py, t).reshape([4, 4])?.into_any())
    }

    /// The frame's Jacobian (6 × nq, linear rows first) in `reference` axes.
    fn frame_jacobian<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, frame: &str, reference: &str) -> PyResult<Bound<'py, PyAny>> {
        let (f, ax, n) = (self.frame(frame)?, axes(reference)?, self.n());
        let mut j = vec![0.0; 6 * n];
        self.model.frame_jacobian(&mut self.data, vec_arg("q", &q, n)?, f, ax, &mut j);
        Ok(PyArray1::from_vec(py, j).reshape([6, n])?.into_any())
    }

    /// J̇q̇: the frame's classical acceleration (linear, angular) at q̈ = 0.
    fn frame_acceleration_bias<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>, frame: &str, reference: &str) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (f, ax, n) = (self.frame(frame)?, axes(reference)?, self.n());
        let a = self.model.frame_acceleration_bias(&mut self.data, vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, f, ax);
        Ok(PyArray1::from_vec(py, a.to_vec()))
    }
}
