//! A run that stops says when, which signal and why.

use std::fmt;

pub use nnadapt_core::ConfigError;

/// A run that stopped: the simulated time, the signal at fault (`q2`, `u1`,
/// `g_hat1`, `q_ref1`), and why.
#[derive(Debug, Clone, PartialEq)]
pub struct SimError {
    pub time: f64,
    pub signal: String,
    pub reason: String,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "simulation stopped at t = {:.6} s: {} {}", self.time, self.signal, self.reason)
    }
}

impl std::error::Error for SimError {}

/// Either error, for functions that build and then run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Config(#[from] ConfigError),
    #[error("{0}")]
    Sim(#[from] SimError),
}
