//! Defaults derived from the arm, for chain plants (the paper's numbers are
//! for its two-link arm and stay that arm's defaults): gains from a stated
//! closed-loop natural frequency ω and damping ratio ζ scaled by the
//! joint-space inertia, and the paper's controller's weight bounds and
//! initial weights from the range of M⁻¹ over the initial pose and the
//! reference (docs/arms.md, "Defaults derived from the arm").

use crate::plant::RigidModel;

/// The closed-loop natural frequency of the derived gains \[rad/s\].
pub const OMEGA: f64 = 20.0;
/// The closed-loop damping ratio of the derived gains.
pub const ZETA: f64 = 1.0;

/// The arm's inertia as the derived defaults see it, one entry per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmScale {
    /// M_ii at the initial pose.
    pub m_diag: Vec<f64>,
    /// (M⁻¹)_ii at the initial pose, and its least and greatest value over the poses.
    pub minv0: Vec<f64>,
    pub minv_min: Vec<f64>,
    pub minv_max: Vec<f64>,
    /// The largest drift at rest that f_i must learn over the poses \[rad/s²\]: in the per-joint model
    /// q̈_i = f_i + g_ii u_i (g_ii = (M⁻¹)_ii) it is f_i = −(M⁻¹g)_i at u = 0 and f_i = −(M⁻¹)_ii g_i
    /// while u = g holds the pose (the coupling Σ_{j≠i} (M⁻¹)_ij u_j is part of f_i); the larger of the two.
    pub drift_max: Vec<f64>,
}

impl ArmScale {
    /// From the model at `poses` (the initial pose first); `None` where M is not positive definite.
    pub fn of(model: &RigidModel, poses: &[Vec<f64>]) -> Option<Self> {
        let n = model.nq();
        let mut d = model.make_data();
        let (mut m, mut g) = (vec![0.0; n * n], vec![0.0; n]);
        let mut s = Self { m_diag: vec![0.0; n], minv0: vec![0.0; n], minv_min: vec![f64::INFINITY; n], minv_max: vec![0.0; n], drift_max: vec![0.0; n] };
        for (k, q) in poses.iter().enumerate() {
            model.mass_matrix(&mut d, q, &mut m);
            model.gravity(&mut d, q, &mut g);
            let mm = nalgebra::DMatrix::from_row_slice(n, n, &m);
            let inv = mm.clone().cholesky()?.inverse();
            let drift = &inv * nalgebra::DVector::from_column_slice(&g);
            for i in 0..n {
                if k == 0 {
                    s.m_diag[i] = mm[(i, i)];
                    s.minv0[i] = inv[(i, i)];
                }
                s.minv_min[i] = s.minv_min[i].min(inv[(i, i)]);
                s.minv_max[i] = s.minv_max[i].max(inv[(i, i)]);
                s.drift_max[i] = s.drift_max[i].max(drift[i].abs()).max((inv[(i, i)] * g[i]).abs());
            }
        }
        s.m_diag.iter().chain(&s.minv_max).all(|x| x.is_finite() && *x > 0.0).then_some(s)
    }

    /// [k_p, k_d] = [ω², 2ζω] per joint: gains on the acceleration (computed torque, the paper's law, whose ĝ absorbs M).
    pub fn accel_gains(&self) -> Vec<[f64; 2]> {
        vec![[OMEGA * OMEGA, 2.0 * ZETA * OMEGA]; self.m_diag.len()]
    }

    /// [k_p, k_d] = [ω² M_ii, 2ζω M_ii] per joint: gains on the torque (PD).
    pub fn torque_gains(&self) -> Vec<[f64; 2]> {
        self.m_diag.iter().map(|m| [OMEGA * OMEGA * m, 2.0 * ZETA * OMEGA * m]).collect()
    }
}
