//! The control law (8) of one joint (docs/method.md §3):
//! u_i = (−f̂_i + q̈_ri + k_p e_i1 + k_d e_i2) / ĝ_ii, f̂_i = θ_fiᵀφ_i, ĝ_ii = θ_giᵀψ_i,
//! with s_i = b_iᵀP_i e_i, the error signal of the adaptation laws (update.rs).

use crate::error::StepStatus;
use crate::real::{Mask, Real};

/// One joint's constants: [k_p, k_d, p21, p22, −sign·γ1, −sign·γ2] (gains of
/// (8), the second row of P_i, the signed learning rates), in one array so
/// that the law reads them without indirection.
pub(super) type LawConsts = [f64; 6];

/// The constants of joint i from its gains K_i, its P_i (12) and the learning rates.
pub(super) fn consts([kp, kd]: [f64; 2], p: [[f64; 2]; 2], law_sign: f64, gamma_f: f64, gamma_g: f64) -> LawConsts {
    // s_i = p21 e1 + p22 e2: the second row of P_i, as b = [0, 1]ᵀ.
    [kp, kd, p[1][0], p[1][1], -law_sign * gamma_f, -law_sign * gamma_g]
}

/// One joint's torque (8), its s_i, and the factors of its unconstrained rates.
#[derive(Debug, Clone, Copy)]
pub(super) struct JointLaw<R = f64> {
    pub u: R,
    pub s: R,
    /// θ̇_f = cf·φ, θ̇_g = cg·ψ before projection (update.rs).
    pub cf: R,
    pub cg: R,
}

/// A joint's law from its network outputs and tracking error (e1 = q_r − q,
/// e2 = q̇_r − q̇); on failure the status and the torque value to report. In lanes, a
/// failure of any lane fails the call (the caller reruns its trajectories one by one).
#[inline(always)]
pub(super) fn joint_law<R: Real>(&[kp, kd, p21, p22, kf, kg]: &LawConsts, f_hat: R, g_hat: R, e1: R, e2: R, qdd_ref: R) -> Result<JointLaw<R>, (StepStatus, R)> {
    let c = R::splat;
    if !g_hat.gt(c(0.0)).all() {
        return Err((StepStatus::GHatNotPositive, c(f64::NAN)));
    }
    let u = (-f_hat + qdd_ref + c(kp) * e1 + c(kd) * e2) / g_hat; // (8)
    if !u.is_finite().all() {
        return Err((StepStatus::NonFiniteTorque, u));
    }
    let s = c(p21) * e1 + c(p22) * e2; // bᵀPe
    let (cf, cg) = super::update::rate_factors(kf, kg, s, u);
    Ok(JointLaw { u, s, cf, cg })
}
