//! References one after another (docs/method.md §9.2): segment k runs on its
//! own clock τ = t − t_k from t_k = Σ_{j<k} duration_j; the last one runs on.
//! Where a segment does not start where the previous ended (in position,
//! velocity or acceleration), a blend δ(τ) is added over its first `blend`
//! seconds: the quintic with δ(0) = x_prev(end) − x_k(0) (x = q, q̇, q̈) and
//! δ = δ' = δ'' = 0 at τ = blend, so q_r stays C² across the boundary.

use super::spline::hermite5;
use super::Reference;
use crate::error::{num, ConfigError};

#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    nq: usize,
    starts: Vec<f64>,
    segments: Vec<Reference>,
    /// Per segment: none, or the blend's length and its quintic per joint.
    blends: Vec<Option<(f64, Vec<[f64; 6]>)>>,
}

/// Jumps smaller than this (in each of q, q̇, q̈) need no blend.
const CONTINUOUS: f64 = 1e-12;

impl Sequence {
    /// `segments`: (duration, reference), the last one's duration ignored; `blend` \[s\] > 0.
    pub fn new(nq: usize, segments: Vec<(f64, Reference)>, blend: f64) -> Result<Self, ConfigError> {
        if segments.is_empty() {
            return Err(ConfigError::new("segments", "expected at least one segment"));
        }
        if !(blend.is_finite() && blend > 0.0) {
            return Err(ConfigError::new("blend", format!("expected a finite time > 0, got {}", num(blend))));
        }
        let n = segments.len();
        let mut starts = vec![0.0; n];
        for (k, (d, r)) in segments.iter().enumerate() {
            r.validate(nq).map_err(|e| e.within(&format!("segments[{k}]")))?;
            if k + 1 < n {
                if !(d.is_finite() && *d > 0.0) {
                    return Err(ConfigError::new(format!("segments[{k}].duration"), format!("expected a finite time > 0 (every segment but the last needs one), got {}", num(*d))));
                }
                starts[k + 1] = starts[k] + d;
            }
        }
        let mut blends = vec![None; n];
        let (mut a, mut b) = ([vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]], [vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]]);
        for k in 1..n {
            let [q, qd, qdd] = &mut a;
            segments[k - 1].1.eval(segments[k - 1].0, q, qd, qdd);
            let [q, qd, qdd] = &mut b;
            segments[k].1.eval(0.0, q, qd, qdd);
            let jump = (0..3).any(|j| (0..nq).any(|i| (a[j][i] - b[j][i]).abs() > CONTINUOUS));
            if jump {
                if k + 1 < n && segments[k].0 < blend {
                    return Err(ConfigError::new(format!("segments[{k}].duration"), format!("is shorter than the blend ({blend} s) that joins it to segment {}", k - 1)));
                }
                let coef = (0..nq).map(|i| hermite5(blend, [a[0][i] - b[0][i], a[1][i] - b[1][i], a[2][i] - b[2][i]], [0.0; 3])).collect();
                blends[k] = Some((blend, coef));
            }
        }
        Ok(Self { nq, starts, segments: segments.into_iter().map(|(_, r)| r).collect(), blends })
    }

    pub fn validate(&self, nq: usize) -> Result<(), ConfigError> {
        if self.nq == nq {
            Ok(())
        } else {
            Err(ConfigError::size("segments", nq, self.nq))
        }
    }

    /// Writes q_r, q̇_r, q̈_r at time t.
    #[inline]
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let k = self.starts.partition_point(|&s| s <= t).max(1) - 1;
        let tau = t - self.starts[k];
        self.segments[k].eval(tau, q, qd, qdd);
        if let Some((len, coef)) = &self.blends[k] {
            if tau < *len {
                for (i, c) in coef.iter().enumerate() {
                    q[i] += c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
                    qd[i] += c[1] + tau * (2.0 * c[2] + tau * (3.0 * c[3] + tau * (4.0 * c[4] + tau * 5.0 * c[5])));
                    qdd[i] += 2.0 * c[2] + tau * (6.0 * c[3] + tau * (12.0 * c[4] + tau * 20.0 * c[5]));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::Sines;
    use super::*;

    fn at(s: &Sequence, t: f64) -> [f64; 3] {
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        s.eval(t, &mut q, &mut qd, &mut qdd);
        [q[0], qd[0], qdd[0]]
    }

    /// A constant, then sines from another value: q_r, q̇_r and q̈_r continuous at the boundary and
    /// at the blend's end, the second segment exact after its blend.
    #[test]
    fn a_jump_is_blended_to_c2() {
        let sines = Sines::new(1, vec![0.5], &[vec![0.3]], &[vec![2.0]], &[vec![0.0]]).unwrap();
        let s = Sequence::new(1, vec![(2.0, Reference::Constant { value: vec![0.0] }), (f64::INFINITY, Reference::Sines(sines.clone()))], 0.4).unwrap();
        for t in [2.0, 2.4] {
            let (a, b) = (at(&s, t - 1e-9), at(&s, t + 1e-9));
            for j in 0..3 {
                assert!((a[j] - b[j]).abs() < 1e-6, "at {t}: {a:?} vs {b:?}");
            }
        }
        assert_eq!(at(&s, 1.0), [0.0, 0.0, 0.0]);
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        sines.eval(1.5, &mut q, &mut qd, &mut qdd);
        assert_eq!(at(&s, 3.5), [q[0], qd[0], qdd[0]]);
    }

    #[test]
    fn a_segment_shorter_than_its_blend_is_refused() {
        let c = |v: f64| Reference::Constant { value: vec![v] };
        let e = Sequence::new(1, vec![(1.0, c(0.0)), (0.1, c(1.0)), (1.0, c(2.0))], 0.5).unwrap_err();
        assert_eq!(e.path, "segments[1].duration");
    }
}
