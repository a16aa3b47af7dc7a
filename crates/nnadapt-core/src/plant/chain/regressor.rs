//! The standard regressor: Y(q, q̇, w, α) π = M(q) α + C(q, q̇) w + g(q),
//! linear in π, the ten inertial parameters of every body (Pinocchio's
//! order, [`RigidInertia::params`](super::spatial::RigidInertia::params)).
//! Y is nq × 10 nq; with w = q̇, α = q̈ it is the regressor of RNEA
//! (`pin.computeJointTorqueRegressor`), with w = q̇_r, α = q̈_r Slotine–Li's.

use super::spatial::{Sv, V3};
use super::{ChainData, ChainModel, ROOT};

/// Column `c` of R(x), the 6 × 10 matrix with I(π) x = R(x) π.
#[inline(always)]
fn r_col(x: &Sv, c: usize) -> Sv {
    let (w, v) = (x.ang, x.lin);
    let z = V3::zeros();
    match c {
        0 => Sv::new(z, v),
        1..=3 => {
            let e = V3::ith(c - 1, 1.0);
            Sv::new(e.cross(&v), -e.cross(&w))
        }
        4 => Sv::new(V3::new(w.x, 0.0, 0.0), z),
        5 => Sv::new(V3::new(w.y, w.x, 0.0), z),
        6 => Sv::new(V3::new(0.0, w.y, 0.0), z),
        7 => Sv::new(V3::new(w.z, 0.0, w.x), z),
        8 => Sv::new(V3::new(0.0, w.z, w.y), z),
        _ => Sv::new(V3::new(0.0, 0.0, w.z), z),
    }
}

impl ChainModel {
    /// Y (nq × 10 nq, row-major) into `y`.
    #[allow(clippy::too_many_arguments)]
    pub fn regressor(&self, d: &mut ChainData, q: &[f64], qd: &[f64], w: &[f64], alpha: &[f64], gravity: bool, y: &mut [f64]) {
        let n = self.nq();
        self.two_velocity_pass(d, q, qd, w, alpha, gravity, |d, i, v, wv, al| {
            let vw = v.cross_motion(&wv);
            for c in 0..10 {
                let half = v.cross_force(&r_col(&wv, c)) + wv.cross_force(&r_col(&v, c)) - r_col(&vw, c);
                d.k[i][c] = r_col(&al, c) + half.scale(0.5);
            }
        });
        y.fill(0.0);
        let cols = 10 * n;
        for j in 0..n {
            let mut f = d.k[j];
            let mut k = j;
            loop {
                let s = self.s(k);
                for c in 0..10 {
                    y[k * cols + 10 * j + c] = s.dot(&f[c]);
                }
                if self.parent[k] == ROOT {
                    break;
                }
                for fc in f.iter_mut() {
                    *fc = d.x[k].force_to_parent(fc);
                }
                k = self.parent[k];
            }
        }
    }

    /// π: the data's inertial parameters, ten per body, into `out` (10 nq).
    pub fn params(&self, d: &ChainData, out: &mut [f64]) {
        for (i, inertia) in d.inertia.iter().enumerate() {
            out[10 * i..10 * i + 10].copy_from_slice(&inertia.params());
        }
    }
}
