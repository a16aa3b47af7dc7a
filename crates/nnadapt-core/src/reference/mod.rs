//! Desired trajectories q_r(t) with exact q̇_r and q̈_r: constants, sines,
//! piecewise polynomials (what sampled, planned and task-space references
//! become, `spline.rs`) and sequences of them (`sequence.rs`).

mod sequence;
mod sines;
mod spline;

pub use sequence::Sequence;
pub use sines::Sines;
pub use spline::Spline;

use crate::error::ConfigError;

/// A reference trajectory; every variant gives q_r, q̇_r, q̈_r in closed form.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// q_r = value (regulation), q̇_r = q̈_r = 0.
    Constant { value: Vec<f64> },
    /// q_ri(t) = offset_i + Σ_k amplitude_ik · sin(frequency_ik · t + phase_ik).
    Sines(Sines),
    /// A piecewise polynomial through samples (a file, a planned motion, inverse kinematics).
    Spline(Spline),
    /// References one after another, blended where they jump.
    Sequence(Sequence),
}

pub(crate) fn finite(name: &str, v: &[f64]) -> Result<(), ConfigError> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(ConfigError::new(name, format!("expected finite values, got {}", crate::error::num(*x)))),
        None => Ok(()),
    }
}

impl Reference {
    pub fn validate(&self, nq: usize) -> Result<(), ConfigError> {
        match self {
            Reference::Constant { value } => {
                if value.len() != nq {
                    return Err(ConfigError::size("value", nq, value.len()));
                }
                finite("value", value)
            }
            Reference::Sines(s) => {
                if s.offset.len() == nq {
                    Ok(())
                } else {
                    Err(ConfigError::size("offset", nq, s.offset.len()))
                }
            }
            Reference::Spline(s) if s.nq() != nq => Err(ConfigError::size("q", nq, s.nq())),
            Reference::Spline(_) => Ok(()),
            Reference::Sequence(s) => s.validate(nq),
        }
    }

    /// Writes q_r, q̇_r, q̈_r at time t.
    #[inline(always)]
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        match self {
            Reference::Constant { value } => {
                q.copy_from_slice(value);
                qd.fill(0.0);
                qdd.fill(0.0);
            }
            Reference::Sines(s) => s.eval(t, q, qd, qdd),
            Reference::Spline(s) => s.eval(t, q, qd, qdd),
            Reference::Sequence(s) => s.eval(t, q, qd, qdd),
        }
    }
}
