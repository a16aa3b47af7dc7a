//! Controllers written outside this crate, in the same closed loop: a Python
//! object (`kind = "python"`, built by the Python package through
//! [`set_python_factory`]) or a compiled plugin (`kind = "plugin"`, a shared
//! library with the C interface of `include/nnadapt_plugin.h`, see
//! `crate::plugin`). Both are a [`ForeignLaw`] behind [`Foreign`].

use std::sync::{Arc, OnceLock};

use nnadapt_core::control::{Controller, ControllerKind, RefSample};
use nnadapt_core::plant::RigidModel;
use nnadapt_core::{ConfigError, StepStatus};
use serde::{Deserialize, Serialize};

/// A control law u = κ(t, q, q̇, q_r, q̇_r, q̈_r; x_c), ẋ_c = ρ(…) implemented
/// elsewhere. Shared by the runs of a batch; each loop gets its own
/// [`ForeignInstance`].
pub trait ForeignLaw: Send + Sync + std::fmt::Debug {
    fn nq(&self) -> usize;
    fn state_len(&self) -> usize;
    fn initial_state(&self, state: &mut [f64]);
    /// Puts the state back onto its constraint set after a step (optional).
    fn put_back(&self, _state: &mut [f64]) {}
    /// A fresh per-loop instance (a plugin handle; a reference to the Python object).
    fn instance(&self) -> Box<dyn ForeignInstance>;
}

/// One loop's instance of a [`ForeignLaw`].
pub trait ForeignInstance: Send + Sync {
    /// Writes u (nq) and the state's rate (state_len) without changing the state.
    #[allow(clippy::too_many_arguments)]
    fn compute(&mut self, t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus;
    /// Why the last `compute` failed, in the law's words.
    fn message(&self) -> Option<String> {
        None
    }
}

/// A foreign law as a [`Controller`].
#[derive(Debug, Clone)]
pub struct Foreign {
    law: Arc<dyn ForeignLaw>,
}

/// A loop's instance of the law.
pub struct ForeignData(Box<dyn ForeignInstance>);

impl Foreign {
    /// Wraps a law; checks that it has `nq` joints and gives a finite initial state.
    pub fn new(law: Arc<dyn ForeignLaw>, nq: usize) -> Result<Self, ConfigError> {
        if law.nq() != nq {
            return Err(ConfigError::new("nq", format!("the controller has {} joints, the plant {nq}", law.nq())));
        }
        let mut s = vec![0.0; law.state_len()];
        law.initial_state(&mut s);
        if let Some(i) = s.iter().position(|x| !x.is_finite()) {
            return Err(ConfigError::new("initial_state", format!("element {i} is {} (expected finite values)", s[i])));
        }
        Ok(Self { law })
    }
}

impl Controller for Foreign {
    type Data = ForeignData;
    fn nq(&self) -> usize {
        self.law.nq()
    }
    fn state_len(&self) -> usize {
        self.law.state_len()
    }
    fn make_data(&self) -> ForeignData {
        ForeignData(self.law.instance())
    }
    fn initial_state(&self, state: &mut [f64]) {
        self.law.initial_state(state)
    }
    fn compute(&self, d: &mut ForeignData, t: f64, q: &[f64], qd: &[f64], r: RefSample<'_>, state: &[f64], u: &mut [f64], rate: &mut [f64]) -> StepStatus {
        match d.0.compute(t, q, qd, r, state, u, rate) {
            StepStatus::Ok if !(u.iter().chain(rate.iter()).all(|x| x.is_finite())) => StepStatus::NonFiniteTorque,
            s => s,
        }
    }
    fn put_back(&self, state: &mut [f64]) {
        self.law.put_back(state)
    }
    fn explain(&self, d: &ForeignData, status: StepStatus) -> Option<(String, String)> {
        let m = d.0.message()?;
        Some(("u".into(), format!("the controller's compute failed ({status:?}): {m}")))
    }
}

/// `[controller]` with `kind = "python"`: an object with `nq`, `state_len`,
/// `initial_state()`, `compute(t, q, qd, q_ref, qd_ref, qdd_ref, state) -> (u, rate)`
/// and optionally `put_back(state)`, made by calling `object` (`"package.module:Class"`)
/// with the keyword arguments `options`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PythonConfig {
    pub object: String,
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub options: toml::Table,
}

/// Builds a Python controller for `nq` joints; set by the Python package when it is imported.
pub type PythonFactory = fn(&PythonConfig, usize) -> Result<Arc<dyn ForeignLaw>, ConfigError>;

static PYTHON_FACTORY: OnceLock<PythonFactory> = OnceLock::new();

/// Installs the builder of `kind = "python"` controllers (once; later calls are ignored).
pub fn set_python_factory(f: PythonFactory) {
    let _ = PYTHON_FACTORY.set(f);
}

impl ControllerKind for PythonConfig {
    type Controller = Foreign;
    fn resolve(&mut self, _nq: usize, _plant: &RigidModel, _scale: Option<&nnadapt_core::control::derived::ArmScale>) {}
    fn build(&self, nq: usize, _plant: &RigidModel) -> Result<Foreign, ConfigError> {
        if !self.object.contains(':') {
            return Err(ConfigError::new("object", format!("expected \"package.module:Class\", got {:?}", self.object)));
        }
        let factory = PYTHON_FACTORY.get().ok_or_else(|| {
            ConfigError::new("kind", "a \"python\" controller runs only from the nnadapt Python package (nnadapt.simulate, the nnadapt command)")
        })?;
        Foreign::new(factory(self, nq)?, nq)
    }
}
