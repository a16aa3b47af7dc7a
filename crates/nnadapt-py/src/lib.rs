//! Thin PyO3 bindings: convert inputs, call one core function with the GIL
//! released, convert outputs. Exceptions are defined in `nnadapt.exceptions`.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use nnadapt_core::StepStatus;
use nnadapt_sim::scenario;
use nnadapt_sim::{ConfigError, RunResult, Scenario, SimError, Stepper};

mod python_controller;

mod exc {
    pyo3::import_exception!(nnadapt.exceptions, ScenarioError);
    pyo3::import_exception!(nnadapt.exceptions, ConfigError);
    pyo3::import_exception!(nnadapt.exceptions, SimulationDiverged);
    pyo3::import_exception!(nnadapt.exceptions, StepError);
    pyo3::import_exception!(nnadapt.exceptions, InternalError);
}
use exc::{ConfigError as PyConfigError, InternalError, ScenarioError, SimulationDiverged, StepError};

/// A panic (a bug) becomes `nnadapt.InternalError`, never pyo3's
/// `PanicException` (which `except Exception` does not catch).
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let what = p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_default();
            Err(InternalError::new_err(format!("internal error (a bug; please report it): {what}")))
        }
    }
}

fn scenario_err(e: ConfigError) -> PyErr {
    ScenarioError::new_err((e.to_string(), e.path, e.message))
}

fn config_err(e: ConfigError) -> PyErr {
    PyConfigError::new_err((e.to_string(), e.path, e.message))
}

/// Ctrl-C and SIGTERM request that the core's runs stop (the core polls once
/// per control period while the GIL is released); Python's own handlers
/// still run after ours, so KeyboardInterrupt (or the CLI's SIGTERM handler)
/// follows once the call returns. Registered on the first run.
fn watch_signals() {
    #[cfg(unix)]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            for sig in [libc::SIGINT, libc::SIGTERM] {
                // A signal this process ignores (inherited, e.g. Dask workers started with SIGINT
                // ignored so that Ctrl-C reaches only the driver) stays ignored.
                // SAFETY: sigaction with a null new action only reads the current one.
                let mut old: libc::sigaction = unsafe { std::mem::zeroed() };
                if unsafe { libc::sigaction(sig, std::ptr::null(), &mut old) } == 0 && old.sa_sigaction == libc::SIG_IGN {
                    continue;
                }
                // SAFETY: the action is one atomic store, which is async-signal-safe.
                let _ = unsafe { signal_hook_registry::register(sig, nnadapt_sim::cancel::request) };
            }
        });
    }
    nnadapt_sim::cancel::clear();
}

/// After a run returns: a signal that arrived meanwhile is raised now
/// (Python's handler: KeyboardInterrupt; else KeyboardInterrupt ourselves).
fn raise_if_cancelled(py: Python<'_>) -> PyResult<()> {
    if nnadapt_sim::cancel::requested() {
        nnadapt_sim::cancel::clear();
        py.check_signals()?;
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted by a signal"));
    }
    Ok(())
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

type PyRun<'py> = (String, Option<Bound<'py, PyAny>>, Vec<String>, Bound<'py, PyArray1<f64>>);

fn to_py<'py>(py: Python<'py>, r: RunResult) -> PyResult<PyRun<'py>> {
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
fn simulate<'py>(py: Python<'py>, sc: &PyScenario, trace: bool, initial_state: Option<Vec<f64>>, controller: Option<Py<PyAny>>) -> PyResult<PyRun<'py>> {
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
        guard(|| {
    let mut exps = Vec::with_capacity(scenarios.len());
    for (i, s) in scenarios.iter().enumerate() {
        exps.push(s.inner.build().map_err(|e| config_err(ConfigError::new(e.path, format!("{} (scenario {i}, {:?})", e.message, s.inner.name))))?);
    }
    watch_signals();
    let results = py.detach(|| nnadapt_sim::batch::run_many_with_threads(&exps, trace, threads));
    raise_if_cancelled(py)?;
    let results = results.map_err(|e| PyConfigError::new_err((e.clone(), "threads".to_string(), e)))?;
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

/// A controller for the caller's own loop: `step` computes u at the current
/// adaptive state and advances the state by dt, as the sampled-data loop and
/// the C ABI do (the same code). Not shared between threads at once.
#[pyclass(name = "Controller", module = "nnadapt._core")]
struct PyController {
    inner: Stepper,
}

fn vec_arg<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>, n: usize) -> PyResult<&'a [f64]> {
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

/// A rigid arm's dynamics, numpy in and out: the scenario's `[plant]` at t = 0, without
/// its unmodelled terms. Not shared between threads at once.
#[pyclass(name = "Plant", module = "nnadapt._core")]
struct PyPlant {
    model: nnadapt_core::control::Nominal,
    data: Option<nnadapt_core::plant::ChainData>,
}

impl PyPlant {
    fn nq_(&self) -> usize {
        self.model.nq()
    }
    fn chain(&mut self) -> Option<(&nnadapt_core::plant::ChainModel, &mut nnadapt_core::plant::ChainData)> {
        match (&self.model, &mut self.data) {
            (nnadapt_core::control::Nominal::Chain(m), Some(d)) => Some((m, d)),
            _ => None,
        }
    }
    fn arm(&self) -> nnadapt_core::plant::TwoLinkArm {
        match &self.model {
            nnadapt_core::control::Nominal::TwoLink(a) => *a,
            _ => unreachable!("chain handled first"),
        }
    }
}

#[pymethods]
impl PyPlant {
    /// The plant of a scenario (raises ScenarioError naming the file and element).
    #[staticmethod]
    fn from_scenario(sc: &PyScenario) -> PyResult<Self> {
        guard(|| {
            let model = sc.inner.rigid_model().map_err(scenario_err)?;
            let data = match &model {
                nnadapt_core::control::Nominal::Chain(m) => Some(m.make_data()),
                _ => None,
            };
            if let nnadapt_core::control::Nominal::TwoLink(a) = &model {
                a.validate().map_err(|e| scenario_err(e.within("plant")))?;
            }
            Ok(Self { model, data })
        })
    }

    #[getter]
    fn nq(&self) -> usize {
        self.nq_()
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        match &self.model {
            nnadapt_core::control::Nominal::Chain(m) => m.joint_names.clone(),
            _ => vec!["q1".into(), "q2".into()],
        }
    }

    /// M(q), nq × nq.
    fn mass_matrix<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.nq_();
        let q = vec_arg("q", &q, n)?;
        let mut m = vec![0.0; n * n];
        match self.chain() {
            Some((c, d)) => c.crba(d, q, &mut m),
            None => self.arm().mass_matrix(q, &mut m),
        }
        Ok(PyArray1::from_vec(py, m).reshape([n, n])?.into_any())
    }

    /// c(q, q̇) + g(q).
    fn bias<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.nq_();
        let (q, qd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?);
        let mut out = vec![0.0; n];
        match self.chain() {
            Some((c, d)) => c.rnea(d, q, qd, None, true, &mut out),
            None => self.arm().bias(q, qd, &mut out),
        }
        Ok(PyArray1::from_vec(py, out))
    }

    /// g(q).
    fn gravity<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.nq_();
        let q = vec_arg("q", &q, n)?;
        let mut out = vec![0.0; n];
        match self.chain() {
            Some((c, d)) => c.gravity(d, q, &mut out),
            None => self.arm().gravity_torques(q, &mut out),
        }
        Ok(PyArray1::from_vec(py, out))
    }

    /// M(q) q̈ + c(q, q̇) + g(q) (RNEA).
    fn inverse_dynamics<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>, qdd: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.nq_();
        let (q, qd, qdd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("qdd", &qdd, n)?);
        let mut out = vec![0.0; n];
        match self.chain() {
            Some((c, d)) => c.rnea(d, q, qd, Some(qdd), true, &mut out),
            None => {
                let nominal = nnadapt_core::control::Nominal::TwoLink(self.arm());
                nominal.inverse_dynamics(&mut nominal.make_data(), q, qd, qdd, &mut out)
            }
        }
        Ok(PyArray1::from_vec(py, out))
    }

    /// q̈ = M⁻¹(τ − c − g) (ABA for chains). Raises ValueError if M is not positive definite.
    fn forward_dynamics<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>, tau: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        use nnadapt_core::plant::Plant;
        let n = self.nq_();
        let (q, qd, tau) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("tau", &tau, n)?);
        let mut out = vec![0.0; n];
        let ok = match self.chain() {
            Some((c, d)) => c.aba(d, q, qd, tau, &mut out),
            None => {
                let p = nnadapt_core::plant::TwoLinkPlant::build(self.arm(), vec![]).map_err(config_err)?;
                p.forward_dynamics(&mut p.make_data(), 0.0, q, qd, tau, &mut out)
            }
        };
        if !ok {
            return Err(PyValueError::new_err("forward dynamics failed: M(q) is not positive definite or the result is not finite"));
        }
        Ok(PyArray1::from_vec(py, out))
    }

    /// Chains: Y (nq × 10 nq) with Y π = RNEA(q, q̇, q̈), π = `params()` (Pinocchio's order).
    fn regressor<'py>(&mut self, py: Python<'py>, q: PyReadonlyArray1<'py, f64>, qd: PyReadonlyArray1<'py, f64>, qdd: PyReadonlyArray1<'py, f64>) -> PyResult<Bound<'py, PyAny>> {
        let n = self.nq_();
        let (q, qd, qdd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?, vec_arg("qdd", &qdd, n)?);
        let (c, d) = self.chain().ok_or_else(|| PyValueError::new_err("regressor: the two-link arm's is the 5-parameter one of Slotine-Li; this is for chains"))?;
        let mut y = vec![0.0; n * 10 * n];
        c.regressor(d, q, qd, qd, qdd, true, &mut y);
        Ok(PyArray1::from_vec(py, y).reshape([n, 10 * n])?.into_any())
    }

    /// Chains: the ten inertial parameters of every body (after merging fixed links), 10 nq.
    fn params<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (c, d) = self.chain().ok_or_else(|| PyValueError::new_err("params: for chains"))?;
        let mut p = vec![0.0; 10 * c.nq()];
        c.params(d, &mut p);
        Ok(PyArray1::from_vec(py, p))
    }

    /// Kinetic plus potential energy.
    fn energy(&mut self, q: PyReadonlyArray1<'_, f64>, qd: PyReadonlyArray1<'_, f64>) -> PyResult<f64> {
        use nnadapt_core::plant::Plant;
        let n = self.nq_();
        let (q, qd) = (vec_arg("q", &q, n)?, vec_arg("qd", &qd, n)?);
        Ok(match self.chain() {
            Some((c, d)) => c.energy(d, q, qd),
            None => {
                let p = nnadapt_core::plant::TwoLinkPlant::build(self.arm(), vec![]).map_err(config_err)?;
                p.energy(&mut p.make_data(), q, qd)
            }
        })
    }
}

/// What a loop around an external engine (MuJoCo) needs of a built scenario:
/// the reference, the unmodelled torques, the events, the timing, and the
/// replay that turns its measurements into the simulator's trace and metrics.
#[pyclass(name = "External", module = "nnadapt._core")]
struct PyExternal {
    exp: nnadapt_sim::Experiment,
}

#[pymethods]
impl PyExternal {
    /// Built from a scenario, the controller starting from `initial_state` if given.
    #[staticmethod]
    #[pyo3(signature = (sc, initial_state = None))]
    fn from_scenario(sc: &PyScenario, initial_state: Option<Vec<f64>>) -> PyResult<Self> {
        guard(|| {
            let mut exp = sc.inner.build().map_err(config_err)?;
            if let Some(state) = initial_state {
                exp.set_initial_state(state).map_err(|e| PyConfigError::new_err((e.to_string(), "initial_state".to_string(), e.to_string())))?;
            }
            Ok(Self { exp })
        })
    }

    /// For each event (in the order of `events()`), the plant step k · substeps + j at whose start it applies.
    fn event_steps(&self) -> Vec<usize> {
        nnadapt_sim::closed_loop::event_steps(&self.exp)
    }

    /// (control period, plant substeps per period, number of periods, dt).
    fn timing(&self) -> (f64, usize, usize, f64) {
        let s = &self.exp.sim;
        (s.control_period, s.substeps(), s.nperiods(), s.dt)
    }

    /// (q0, qd0).
    fn initial(&self) -> (Vec<f64>, Vec<f64>) {
        (self.exp.q0.clone(), self.exp.qd0.clone())
    }

    /// q_r, q̇_r, q̈_r at t.
    fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = self.exp.plant.nq();
        let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        self.exp.reference.eval(t, &mut q, &mut qd, &mut qdd);
        (q, qd, qdd)
    }

    /// τ_c + τ_d at (t, q, q̇): the scenario's unmodelled torques.
    fn unmodelled(&self, t: f64, q: Vec<f64>, qd: Vec<f64>) -> Vec<f64> {
        use nnadapt_sim::experiment::AnyPlant;
        let terms = match &self.exp.plant {
            AnyPlant::TwoLink(p, _) => &p.terms,
            AnyPlant::Chain(p, _) => &p.terms,
        };
        let mut out = vec![0.0; q.len()];
        for term in terms {
            term.add_into(t, &q, &qd, &mut out);
        }
        out
    }

    /// The events, sorted: (t, what, values). Two-link: (t, "m2", [value]) etc.;
    /// chains: (t, link name of the body, the body's ten inertial parameters afterwards).
    fn events(&self) -> Vec<(f64, String, Vec<f64>)> {
        use nnadapt_sim::experiment::AnyPlant;
        match &self.exp.plant {
            AnyPlant::TwoLink(_, ev) => ev.iter().map(|e| (e.t, format!("{:?}", e.param).to_lowercase(), vec![e.value])).collect(),
            AnyPlant::Chain(p, ev) => ev
                .iter()
                .map(|e| {
                    let nnadapt_core::plant::ChainParam::Payload { body, com } = e.param;
                    let total = p.model.inertia[body].add(&nnadapt_core::plant::chain::spatial::RigidInertia::point(e.value, &com.into()));
                    (e.t, p.model.link_names[body].clone(), total.params().to_vec())
                })
                .collect(),
        }
    }

    /// The trace and metrics of the measured run (see nnadapt_sim::closed_loop::replay).
    fn replay<'py>(&self, py: Python<'py>, q: Vec<f64>, qd: Vec<f64>, u: Vec<f64>, trace: bool) -> PyResult<PyRun<'py>> {
        guard(|| {
            let res = py.detach(|| nnadapt_sim::closed_loop::replay(&self.exp, &q, &qd, &u, trace));
            to_py(py, res.map_err(|e| sim_err(e, None))?)
        })
    }
}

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
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("CONTROLLER_KINDS", scenario::ControllerConfig::BUILT_IN.to_vec())?;
    m.add("ALL_CONTROLLER_KINDS", scenario::ControllerConfig::KINDS.to_vec())?;
    nnadapt_sim::foreign::set_python_factory(python_controller::factory);
    Ok(())
}
