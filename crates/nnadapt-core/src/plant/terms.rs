//! Unmodelled torques τ_c + τ_d of eq. (1), as composable terms. Each term
//! holds one coefficient per joint; the plant sums them.

use crate::error::ConfigError;

/// One unmodelled torque term, added on the left of eq. (1)
/// (it opposes the actuator torque when positive). Scenario: `[[uncertainty]]`, tagged by `kind` (required).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize), serde(rename = "kind!", rename_all = "snake_case"))]
pub enum Term {
    /// τ_i = coeff_i · q̇_i (viscous friction, part of τ_c) \[N·m·s/rad\].
    Viscous(Coeffs),
    /// τ_i = coeff_i · sign(q̇_i), sign(0) = 0 (Coulomb friction, part of τ_d) \[N·m\].
    Coulomb(Coeffs),
    /// τ_i = amplitude_i · sin(frequency_i · q_i) (the paper's sin terms in τ_c).
    PositionSine(PositionSine),
    /// τ_i = constant_i + amplitude_i · sin(frequency_i · t + phase_i), a
    /// bounded external disturbance (part of τ_d). Vectors left out are zero.
    Disturbance(Disturbance),
}

#[cfg(feature = "serde")]
crate::serialize_tagged!(Term, kind, { Viscous => "viscous", Coulomb => "coulomb", PositionSine => "position_sine", Disturbance => "disturbance" });

/// One coefficient per joint.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields))]
pub struct Coeffs {
    pub coeff: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields))]
pub struct PositionSine {
    pub amplitude: Vec<f64>,
    pub frequency: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(default, deny_unknown_fields))]
pub struct Disturbance {
    pub constant: Vec<f64>,
    pub amplitude: Vec<f64>,
    pub frequency: Vec<f64>,
    pub phase: Vec<f64>,
}

#[inline]
fn sign0(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Calls `f(i, sin(arg(i)))` for i < n, four sines per vectorised call.
#[inline(always)]
fn sines(n: usize, arg: impl Fn(usize) -> f64, mut f: impl FnMut(usize, f64)) {
    for start in (0..n).step_by(4) {
        let m = (n - start).min(4);
        let mut x = [0.0; 4];
        for j in 0..m {
            x[j] = arg(start + j);
        }
        let (s, _) = crate::fastmath::sin_cos4(x);
        for j in 0..m {
            f(start + j, s[j]);
        }
    }
}

impl Term {
    /// Checks lengths and finiteness; a disturbance's empty vectors are filled with zeros.
    pub fn validate(&mut self, nq: usize) -> Result<(), ConfigError> {
        let check = |name: &str, v: &Vec<f64>| -> Result<(), ConfigError> {
            if v.len() != nq {
                return Err(ConfigError::size(name, nq, v.len()));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(ConfigError::new(name, format!("expected finite values, got {}", crate::error::num(*x))));
            }
            Ok(())
        };
        match self {
            Term::Viscous(c) | Term::Coulomb(c) => check("coeff", &c.coeff),
            Term::PositionSine(p) => {
                check("amplitude", &p.amplitude)?;
                check("frequency", &p.frequency)
            }
            Term::Disturbance(d) => {
                for (name, v) in [("constant", &mut d.constant), ("amplitude", &mut d.amplitude), ("frequency", &mut d.frequency), ("phase", &mut d.phase)] {
                    if v.is_empty() {
                        v.resize(nq, 0.0);
                    }
                    check(name, v)?;
                }
                Ok(())
            }
        }
    }

    /// Adds this term's torques at (t, q, q̇) into `out` (nq).
    #[inline(always)]
    pub fn add_into(&self, t: f64, q: &[f64], qd: &[f64], out: &mut [f64]) {
        match self {
            Term::Viscous(Coeffs { coeff }) => {
                for i in 0..out.len() {
                    out[i] += coeff[i] * qd[i];
                }
            }
            Term::Coulomb(Coeffs { coeff }) => {
                for i in 0..out.len() {
                    out[i] += coeff[i] * sign0(qd[i]);
                }
            }
            Term::PositionSine(PositionSine { amplitude, frequency }) => {
                sines(out.len(), |i| frequency[i] * q[i], |i, s| out[i] += amplitude[i] * s);
            }
            Term::Disturbance(Disturbance { constant, amplitude, frequency, phase }) => {
                sines(out.len(), |i| frequency[i] * t + phase[i], |i, s| out[i] += constant[i] + amplitude[i] * s);
            }
        }
    }
}
