//! A Python object as a controller in the core's loop (`kind = "python"`, or
//! `nnadapt.simulate(sc, controller=obj)`): the protocol of
//! `nnadapt.ControllerProtocol` — `nq`, `state_len`, `initial_state()`,
//! `compute(t, q, qd, q_ref, qd_ref, qdd_ref, state) -> (u, rate)`, optional
//! `put_back(state) -> state`. Each `compute` takes the GIL; the input arrays
//! are made once per run and refilled in place (a law that keeps one must copy it).

use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use nnadapt_core::control::RefSample;
use nnadapt_core::{ConfigError, StepStatus};
use nnadapt_sim::foreign::{ForeignInstance, ForeignLaw, PythonConfig};

/// The user's object and its sizes.
#[derive(Debug)]
pub struct PyLaw {
    obj: Py<PyAny>,
    nq: usize,
    state_len: usize,
    has_put_back: bool,
}

fn bad(key: &str, m: impl Into<String>) -> ConfigError {
    ConfigError::new(key, m.into())
}

/// An exception as one line: `TypeName: message`.
fn describe(py: Python<'_>, e: &PyErr) -> String {
    let name = e.get_type(py).name().map(|n| n.to_string()).unwrap_or_else(|_| "Exception".into());
    format!("{name}: {}", e.value(py))
}

/// Copies `n` floats from `v` into `out`: a contiguous float64 array directly (the fast path),
/// anything else (list, tuple, other dtypes) through numpy.asarray.
fn copy_floats(py: Python<'_>, v: &Bound<'_, PyAny>, out: &mut [f64], what: &str) -> Result<(), String> {
    if let Ok(a) = v.cast::<PyArray1<f64>>() {
        if let Ok(r) = a.try_readonly() {
            if let Ok(s) = r.as_slice() {
                if s.len() == out.len() {
                    out.copy_from_slice(s);
                    return Ok(());
                }
            }
        }
    }
    out.copy_from_slice(&floats(py, v, out.len(), what)?);
    Ok(())
}

/// A 1-D float array of `n` values from whatever `v` is (numpy array, list, tuple).
fn floats(py: Python<'_>, v: &Bound<'_, PyAny>, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let np = py.import("numpy").map_err(|e| describe(py, &e))?;
    let a = np.call_method1("asarray", (v, "float64")).map_err(|e| format!("{what}: {}", describe(py, &e)))?;
    let a = a.call_method0("ravel").map_err(|e| describe(py, &e))?;
    let a: PyReadonlyArray1<'_, f64> = a.extract().map_err(|e| format!("{what}: {}", describe(py, &PyErr::from(e))))?;
    let s = a.as_slice().map_err(|e| format!("{what}: {e}"))?;
    if s.len() != n {
        return Err(format!("{what}: expected {n} values, got {}", s.len()));
    }
    Ok(s.to_vec())
}

impl PyLaw {
    /// Checks the object against the protocol for `nq` joints.
    pub fn new(py: Python<'_>, obj: Py<PyAny>, nq: usize) -> Result<Self, ConfigError> {
        let o = obj.bind(py);
        let int_attr = |name: &str| -> Result<usize, ConfigError> {
            let v = o.getattr(name).map_err(|_| bad(name, format!("the controller object has no attribute `{name}` (see nnadapt.ControllerProtocol)")))?;
            v.extract::<usize>().map_err(|_| bad(name, format!("expected an integer >= 0, got {}", v.repr().map(|r| r.to_string()).unwrap_or_default())))
        };
        let got = int_attr("nq")?;
        if got != nq {
            return Err(bad("nq", format!("the controller object has nq = {got}, the plant {nq} joints")));
        }
        let state_len = int_attr("state_len")?;
        for m in ["initial_state", "compute"] {
            if !o.getattr(m).map(|f| f.is_callable()).unwrap_or(false) {
                return Err(bad(m, format!("the controller object has no method `{m}` (see nnadapt.ControllerProtocol)")));
            }
        }
        let has_put_back = o.getattr("put_back").map(|f| f.is_callable()).unwrap_or(false);
        // The initial state, checked once here (Foreign::new checks it is finite).
        let init = o.call_method0("initial_state").map_err(|e| bad("initial_state", describe(py, &e)))?;
        floats(py, &init, state_len, "initial_state()").map_err(|m| bad("initial_state", m))?;
        Ok(Self { obj, nq, state_len, has_put_back })
    }
}

impl ForeignLaw for PyLaw {
    fn nq(&self) -> usize {
        self.nq
    }
    fn state_len(&self) -> usize {
        self.state_len
    }
    fn initial_state(&self, state: &mut [f64]) {
        Python::attach(|py| {
            let v = self.obj.bind(py).call_method0("initial_state").ok().and_then(|v| floats(py, &v, self.state_len, "").ok());
            match v {
                Some(v) => state.copy_from_slice(&v),
                None => state.fill(f64::NAN),
            }
        })
    }
    fn put_back(&self, state: &mut [f64]) {
        if !self.has_put_back || state.is_empty() {
            return;
        }
        Python::attach(|py| {
            let arr = PyArray1::from_slice(py, state);
            let back = self.obj.bind(py).call_method1("put_back", (arr,)).ok().and_then(|v| floats(py, &v, state.len(), "").ok());
            match back {
                Some(v) => state.copy_from_slice(&v),
                None => state.fill(f64::NAN),
            }
        })
    }
    fn instance(&self) -> Box<dyn ForeignInstance> {
        Python::attach(|py| {
            let n = self.nq;
            let arrays = [n, n, n, n, n, self.state_len].map(|k| PyArray1::<f64>::zeros(py, k, false).unbind());
            Box::new(PyInstance { obj: self.obj.clone_ref(py), arrays, error: None }) as Box<dyn ForeignInstance>
        })
    }
}

/// One run's arrays (q, qd, q_ref, qd_ref, qdd_ref, state) and its last error.
struct PyInstance {
    obj: Py<PyAny>,
    arrays: [Py<PyArray1<f64>>; 6],
    error: Option<String>,
}

impl PyInstance {
    fn call(&mut self, py: Python<'_>, t: f64, inputs: [&[f64]; 6], u: &mut [f64], rate: &mut [f64]) -> Result<(), String> {
        for (a, x) in self.arrays.iter().zip(inputs) {
            let a = a.bind(py);
            // SAFETY: the array is ours, contiguous, of len x.len(), and no other reference writes it now.
            unsafe { a.as_slice_mut() }.map_err(|e| e.to_string())?.copy_from_slice(x);
        }
        let [a0, a1, a2, a3, a4, a5] = &self.arrays;
        let args = PyTuple::new(py, [t.into_pyobject(py).map_err(|e| e.to_string())?.into_any(), a0.bind(py).clone().into_any(), a1.bind(py).clone().into_any(), a2.bind(py).clone().into_any(), a3.bind(py).clone().into_any(), a4.bind(py).clone().into_any(), a5.bind(py).clone().into_any()])
            .map_err(|e| describe(py, &e))?;
        let out = self.obj.bind(py).call_method1("compute", args).map_err(|e| describe(py, &e))?;
        let (uo, ro): (Bound<'_, PyAny>, Bound<'_, PyAny>) = out.extract().map_err(|_| "compute must return (u, rate)".to_string())?;
        copy_floats(py, &uo, u, "u")?;
        copy_floats(py, &ro, rate, "rate")?;
        Ok(())
    }
}

impl ForeignInstance for PyInstance {
    fn compute(&mut self, t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        let res = Python::attach(|py| self.call(py, t, [q, qd, r.q, r.qd, r.qdd, state], u, rate));
        match res {
            Ok(()) => StepStatus::Ok,
            Err(m) => {
                self.error = Some(m);
                StepStatus::External
            }
        }
    }
    fn message(&self) -> Option<String> {
        self.error.clone()
    }
}

/// `kind = "python"`: imports `package.module:Class`, calls it with `options` as keyword arguments.
pub fn factory(c: &PythonConfig, nq: usize) -> Result<Arc<dyn ForeignLaw>, ConfigError> {
    Python::attach(|py| {
        let (module, attr) = c.object.split_once(':').ok_or_else(|| bad("object", format!("expected \"package.module:Class\", got {:?}", c.object)))?;
        let m = py.import(module).map_err(|e| bad("object", format!("could not import {module:?}: {}", describe(py, &e))))?;
        let mut target = m.into_any();
        for part in attr.split('.') {
            target = target.getattr(part).map_err(|_| bad("object", format!("{module:?} has no attribute {attr:?}")))?;
        }
        let json = serde_json::to_string(&c.options).map_err(|e| bad("options", e.to_string()))?;
        let kwargs = py.import("json").and_then(|j| j.call_method1("loads", (json,))).map_err(|e| bad("options", describe(py, &e)))?;
        let kwargs = kwargs.cast_into::<PyDict>().map_err(|_| bad("options", "expected a table"))?;
        let obj = target.call((), Some(&kwargs)).map_err(|e| bad("object", format!("{}(**options) failed: {}", c.object, describe(py, &e))))?;
        Ok(Arc::new(PyLaw::new(py, obj.unbind(), nq)?) as Arc<dyn ForeignLaw>)
    })
}
