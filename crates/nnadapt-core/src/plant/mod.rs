//! Plants: rigid arms M(q) q̈ + c(q, q̇) + g(q) + τ_c + τ_d = u (eq. 1).
//!
//! A plant is a model (everything fixed for a run) and a data object: the
//! buffers forward dynamics writes *and* the parameters a timed event may
//! change (a payload), so an event changes the data, never the shared model.

pub mod chain;
pub mod rigid;
pub mod terms;
pub mod two_link;
mod two_link_kinematics;

use crate::error::ConfigError;
pub use chain::{ChainData, ChainDescription, ChainModel, ChainOptions, ChainParam, ChainPlant, FrameAxes, JointKind, JointLimits, LinkDescription};
pub use rigid::{RigidData, RigidModel};
pub use terms::{Term, TermKind, TermLanes};
pub use two_link::{TwoLinkArm, TwoLinkParam, TwoLinkPlant};

/// A rigid arm with unmodelled torques, integrated by the simulator.
/// Every method writes into caller buffers and allocates nothing.
pub trait Plant: Send + Sync {
    /// Buffers and event-changed parameters; one per simulation.
    type Data: Send;
    /// The parameters a timed event may change.
    type Param: Copy + PartialEq + core::fmt::Debug + Send + Sync;

    /// Number of joints.
    fn nq(&self) -> usize;
    /// The same plant without its unmodelled terms (friction, disturbances): the rigid arm,
    /// smooth in (q, q̇), which the step check linearises.
    fn rigid(&self) -> Self
    where
        Self: Sized;
    /// The joints' names, in the order of q (`q1`…`qn` unless the model names them).
    fn joint_names(&self) -> Vec<String> {
        (1..=self.nq()).map(|i| format!("q{i}")).collect()
    }
    /// Data at the model's parameters.
    fn make_data(&self) -> Self::Data;
    /// Sets parameter `p` to `value` in `d` (an event), checked like the model's.
    fn set_param(&self, d: &mut Self::Data, p: Self::Param, value: f64) -> Result<(), ConfigError>;
    /// (nq × nq, row-major) inertia M(q).
    fn mass_matrix(&self, d: &mut Self::Data, q: &[f64], m: &mut [f64]);
    /// (nq) Coriolis, centrifugal and gravity torques c(q, q̇) + g(q).
    fn bias(&self, d: &mut Self::Data, q: &[f64], qd: &[f64], out: &mut [f64]);
    /// (nq) gravity torques g(q).
    fn gravity(&self, d: &mut Self::Data, q: &[f64], out: &mut [f64]);
    /// q̈ = M⁻¹(u − c − g − τ_c − τ_d) into `qdd` (nq); false if M(q) is not
    /// positive definite (a broken model).
    #[allow(clippy::too_many_arguments)]
    fn forward_dynamics(&self, d: &mut Self::Data, t: f64, q: &[f64], qd: &[f64], u: &[f64], qdd: &mut [f64]) -> bool;
    /// Kinetic plus potential energy of the rigid arm (unmodelled terms ignored).
    fn energy(&self, d: &mut Self::Data, q: &[f64], qd: &[f64]) -> f64;
    /// Which trajectory of a pack (nnadapt-sim's `pack`) an event on `p` belongs to; 0 for one arm.
    fn lane_of(&self, _p: Self::Param) -> usize {
        0
    }
    /// A pack's lane `to` follows lane `from` from now on (arm, terms, events): a failed run
    /// masked so that the others go on. Nothing for one arm.
    fn copy_lane(&self, _d: &mut Self::Data, _from: usize, _to: usize) {}
}

/// x = A⁻¹ b for a symmetric positive definite 2 × 2 A (row-major) by Cholesky
/// (A = L Lᵀ, then L y = b, Lᵀ x = y), lane by lane; `None` when A is not positive
/// definite in some lane. The operations, in order, of nalgebra's fixed-size
/// `Cholesky::solve` (the same bits; `cholesky2_is_nalgebras_bit_for_bit`).
#[inline(always)]
pub fn cholesky2_solve<R: crate::real::Real>(a: [R; 4], b: [R; 2]) -> Option<[R; 2]> {
    use crate::real::Mask;
    let l00 = a[0].sqrt();
    let l10 = a[2] / l00;
    let d1 = -l10 * l10 + a[3];
    let ok = a[0].gt(R::splat(0.0)) & d1.gt(R::splat(0.0));
    if !ok.all() {
        return None;
    }
    let l11 = d1.sqrt();
    let y0 = b[0] / l00;
    let y1 = (-y0 * l10 + b[1]) / l11;
    let x1 = y1 / l11;
    // nalgebra's dot product starts from +0: the same sign of a zero.
    let x0 = (y0 - (R::splat(0.0) + l10 * x1)) / l00;
    Some([x0, x1])
}

/// Solves A x = b for symmetric positive definite A (n × n, row-major),
/// overwriting b with x (and, for n > 2, A with its Cholesky factor).
/// False if A is not positive definite.
#[inline(always)]
pub fn cholesky_solve_in_place(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    if n == 2 {
        // Cholesky in closed form (measured faster than the closed-form
        // 2 × 2 inverse: 9.3 vs 14.4 ns; docs/performance.md).
        let Some(x) = cholesky2_solve([a[0], a[1], a[2], a[3]], [b[0], b[1]]) else { return false };
        b[..2].copy_from_slice(&x);
        return true;
    }
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > 0.0) {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in (j + 1)..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    true
}

#[cfg(test)]
mod tests {
    /// `cholesky2_solve` gives nalgebra's bits (and its verdict) on SPD, near-singular and
    /// indefinite matrices.
    #[test]
    fn cholesky2_is_nalgebras_bit_for_bit() {
        let mut rnd = crate::test_rng::uniform(0x00c4_0e5c_1ead_beef);
        for trial in 0..200_000 {
            let (p, q, r) = (rnd(), rnd(), rnd());
            let scale = [1e-3, 1.0, 1e3][trial % 3];
            // Gram matrices (SPD), with some made singular or indefinite.
            let mut a = [scale * (p * p + q * q), scale * p * r, scale * p * r, scale * (r * r + 0.1 * q * q)];
            match trial % 7 {
                0 => a[3] = a[1] * a[2] / a[0],
                1 => a[0] = -a[0],
                2 => a[3] = 0.0,
                _ => {}
            }
            // Signed zeros too, where the order of the last subtraction shows.
            let b = match trial % 5 {
                0 => [-0.0, 0.0],
                1 => [-0.0, -0.0],
                2 => [0.0, -0.0],
                _ => [rnd(), rnd()],
            };
            let ours = super::cholesky2_solve(a, b);
            let theirs = nalgebra::Matrix2::new(a[0], a[1], a[2], a[3]).cholesky().map(|ch| ch.solve(&nalgebra::Vector2::new(b[0], b[1])));
            match (ours, theirs) {
                (Some(x), Some(y)) => assert_eq!((x[0].to_bits(), x[1].to_bits()), (y[0].to_bits(), y[1].to_bits()), "{a:?} {b:?}"),
                (None, None) => {}
                (x, y) => panic!("{a:?}: ours {x:?}, nalgebra {y:?}"),
            }
        }
    }
}
