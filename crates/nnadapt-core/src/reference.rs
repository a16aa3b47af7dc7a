//! Desired trajectories q_r(t) with exact q̇_r and q̈_r.

use crate::error::ConfigError;

/// A reference trajectory; every variant gives q_r, q̇_r, q̈_r in closed form.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// q_r = value (regulation), q̇_r = q̈_r = 0.
    Constant { value: Vec<f64> },
    /// q_ri(t) = offset_i + Σ_k amplitude_ik · sin(frequency_ik · t + phase_ik).
    Sines { offset: Vec<f64>, amplitude: Vec<Vec<f64>>, frequency: Vec<Vec<f64>>, phase: Vec<Vec<f64>> },
}

impl Reference {
    pub fn validate(&self, nq: usize) -> Result<(), ConfigError> {
        let finite = |name: &str, v: &[f64]| -> Result<(), ConfigError> {
            match v.iter().find(|x| !x.is_finite()) {
                Some(x) => Err(ConfigError::new(name, format!("expected finite values, got {x}"))),
                None => Ok(()),
            }
        };
        match self {
            Reference::Constant { value } => {
                if value.len() != nq {
                    return Err(ConfigError::size("value", nq, value.len()));
                }
                finite("value", value)
            }
            Reference::Sines { offset, amplitude, frequency, phase } => {
                if offset.len() != nq {
                    return Err(ConfigError::size("offset", nq, offset.len()));
                }
                finite("offset", offset)?;
                for (name, m) in [("amplitude", amplitude), ("frequency", frequency), ("phase", phase)] {
                    if m.len() != nq {
                        return Err(ConfigError::size(name, nq, m.len()));
                    }
                    for (i, row) in m.iter().enumerate() {
                        if row.len() != amplitude[i].len() {
                            return Err(ConfigError::size(format!("{name}[{i}]"), amplitude[i].len(), row.len()));
                        }
                        finite(&format!("{name}[{i}]"), row)?;
                    }
                }
                Ok(())
            }
        }
    }

    /// Writes q_r, q̇_r, q̈_r at time t.
    #[inline]
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        match self {
            Reference::Constant { value } => {
                q.copy_from_slice(value);
                qd.fill(0.0);
                qdd.fill(0.0);
            }
            Reference::Sines { offset, amplitude, frequency, phase } => {
                for i in 0..q.len() {
                    let (mut p, mut v, mut a) = (offset[i], 0.0, 0.0);
                    for k in 0..amplitude[i].len() {
                        let (amp, w) = (amplitude[i][k], frequency[i][k]);
                        let (s, c) = (w * t + phase[i][k]).sin_cos();
                        p += amp * s;
                        v += amp * w * c;
                        a -= amp * w * w * s;
                    }
                    q[i] = p;
                    qd[i] = v;
                    qdd[i] = a;
                }
            }
        }
    }
}
