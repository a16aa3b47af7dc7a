//! Sums of sinusoids with exact derivatives (docs/method.md §3).

use super::finite;
use crate::error::ConfigError;

/// Sums of sinusoids, grouped by frequency so that each distinct frequency
/// costs one sin_cos per evaluation (the phases are applied by rotation).
#[derive(Debug, Clone, PartialEq)]
pub struct Sines {
    pub(super) offset: Vec<f64>,
    /// (ω, [(joint, amplitude, cos φ, sin φ)]) per distinct frequency ω.
    by_freq: Vec<(f64, Vec<(usize, f64, f64, f64)>)>,
}

impl Sines {
    /// Checks the shapes for `nq` joints and finiteness, then groups the terms.
    pub fn new(nq: usize, offset: Vec<f64>, amplitude: &[Vec<f64>], frequency: &[Vec<f64>], phase: &[Vec<f64>]) -> Result<Self, ConfigError> {
        if offset.len() != nq {
            return Err(ConfigError::size("offset", nq, offset.len()));
        }
        finite("offset", &offset)?;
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
        let mut by_freq: Vec<(f64, Vec<(usize, f64, f64, f64)>)> = Vec::new();
        for i in 0..nq {
            for k in 0..amplitude[i].len() {
                let w = frequency[i][k];
                let (s, c) = phase[i][k].sin_cos();
                let term = (i, amplitude[i][k], c, s);
                match by_freq.iter_mut().find(|(f, _)| *f == w) {
                    Some((_, list)) => list.push(term),
                    None => by_freq.push((w, vec![term])),
                }
            }
        }
        Ok(Self { offset, by_freq })
    }
}

impl Sines {
    /// Writes q_r, q̇_r, q̈_r at time t.
    #[inline(always)]
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        q.copy_from_slice(&self.offset);
        qd.fill(0.0);
        qdd.fill(0.0);
        // Four frequencies per vectorised sin_cos.
        for group in self.by_freq.chunks(4) {
            let mut wt = [0.0; 4];
            for (x, (w, _)) in wt.iter_mut().zip(group) {
                *x = w * t;
            }
            let (sn, cs) = crate::fastmath::sin_cos4(wt);
            for (j, (w, terms)) in group.iter().enumerate() {
                let (sw, cw) = (sn[j], cs[j]);
                for &(i, a, cp, sp) in terms {
                    let sn = sw * cp + cw * sp; // sin(ωt + φ)
                    let cs = cw * cp - sw * sp; // cos(ωt + φ)
                    q[i] += a * sn;
                    qd[i] += a * w * cs;
                    qdd[i] -= a * w * w * sn;
                }
            }
        }
    }
}
