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
pub use terms::Term;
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
}

/// Solves A x = b for symmetric positive definite A (n × n, row-major),
/// overwriting b with x (and, for n > 2, A with its Cholesky factor).
/// False if A is not positive definite.
#[inline(always)]
pub fn cholesky_solve_in_place(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    if n == 2 {
        // nalgebra's fixed-size Cholesky (measured faster than the closed-form
        // 2 × 2 inverse: 9.3 vs 14.4 ns; docs/performance.md).
        let m = nalgebra::Matrix2::new(a[0], a[1], a[2], a[3]);
        let Some(ch) = m.cholesky() else { return false };
        let x = ch.solve(&nalgebra::Vector2::new(b[0], b[1]));
        b[0] = x[0];
        b[1] = x[1];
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
