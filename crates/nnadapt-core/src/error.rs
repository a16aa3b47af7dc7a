//! Error types. Configuration mistakes are caught once, at build time
//! ([`ConfigError`]); the real-time step only returns a [`StepStatus`] code
//! and never formats strings.

use std::fmt;

/// A setting that is invalid. `path` is the scenario key path
/// (`controller.g_min`), `message` what was expected and what was found.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub path: String,
    pub message: String,
}

impl ConfigError {
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self { path: path.into(), message: message.into() }
    }

    /// A wrong number of entries (one per joint, per input, ...).
    pub fn size(path: impl Into<String>, expected: usize, got: usize) -> Self {
        Self::new(path, format!("expected {expected} entries, got {got}"))
    }

    /// The same error seen from one level up (`prefix.path`).
    pub fn within(mut self, prefix: &str) -> Self {
        self.path = if self.path.is_empty() { prefix.to_string() } else { format!("{prefix}.{}", self.path) };
        self
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.path, self.message)
        }
    }
}

impl std::error::Error for ConfigError {}

/// A number as messages print it: `1e308`, not 309 digits; `0.001`, `2.5`, `inf`.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Outcome of one controller step, cheap enough for a real-time loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
#[must_use]
pub enum StepStatus {
    Ok = 0,
    /// An input (state or reference) is NaN or infinite.
    NonFiniteInput = 1,
    /// An estimated g_ii = θ_giᵀψ_i is not positive: the control law (8) is undefined.
    GHatNotPositive = 2,
    /// The torque came out NaN or infinite.
    NonFiniteTorque = 3,
    /// The adaptive state's rate (or the step length) is NaN or infinite: the state was not advanced.
    NonFiniteState = 4,
    /// A controller written outside nnadapt (Python, a plugin) reported an error.
    External = 5,
}

impl StepStatus {
    pub fn is_ok(self) -> bool {
        self == StepStatus::Ok
    }
}

