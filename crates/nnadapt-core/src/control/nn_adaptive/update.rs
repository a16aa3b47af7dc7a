//! The adaptation laws (10), (11), (13) (docs/method.md §4).
//!
//! Unconstrained, per joint i:
//!   θ̇_fi = −γ1 s_i φ_i            (the first case of 10)
//!   θ̇_gi = −γ2 s_i u_i ψ_i        (the first case of 11)
//! with s_i = b_iᵀP_i e_i. Projection keeps the weights in their sets:
//!   (10) |θ_f| ≤ f_M: on the sphere with the rate pointing out, the rate's
//!        outward part is removed: θ̇ ← θ̇ − (θ·θ̇/|θ|²) θ;
//!   (11) the same for |θ_g| ≤ g_M;
//!   (13) θ_g,k ≥ g_m element-wise: at the bound a negative rate is zeroed.
//! Which |·| (per joint, stacked, box) is `projection` (docs/method.md §7).
//! After each integration step the weights are put back onto the set exactly
//! ([`NnAdaptive::put_back`]), since a finite step can leave it.

use std::ops::Range;

use super::super::projection;
use super::NnAdaptive;

/// The factors of the unconstrained rates: θ̇_f = cf·φ, θ̇_g = cg·ψ, with the
/// signed learning rates kf = −sign·γ1, kg = −sign·γ2.
#[inline(always)]
pub(super) fn rate_factors(kf: f64, kg: f64, s: f64, u: f64) -> (f64, f64) {
    (kf * s, kg * s * u)
}

/// Projection (10), (11), (13) of the rates for the chosen reading, with the
/// per-joint |θ_fi|², |θ_gi|², θ_fi·θ̇_fi, θ_gi·θ̇_gi that `compute` found
/// on its way; joint i's weights at `ranges(i)` = (f range, g range).
#[inline(always)]
pub(super) fn project_rates(
    m: &NnAdaptive,
    ranges: impl Fn(usize) -> (Range<usize>, Range<usize>),
    [nf2, ng2, tyf, tyg]: [&[f64]; 4],
    theta_f: &[f64],
    theta_g: &[f64],
    yf: &mut [f64],
    yg: &mut [f64],
) {
    use projection::*;
    match m.projection {
        ProjectionKind::Box => {
            box_rate(theta_f, yf, -m.f_max, m.f_max);
            box_rate(theta_g, yg, m.g_min, m.g_max);
        }
        ProjectionKind::PerJoint => {
            for i in 0..m.nq {
                let (fr, gr) = ranges(i);
                ball_rate_with(&theta_f[fr.clone()], &mut yf[fr], nf2[i], tyf[i], m.f_max);
                ball_rate_with(&theta_g[gr.clone()], &mut yg[gr], ng2[i], tyg[i], m.g_max);
            }
            // The lower bound (13) last: it is what keeps ĝ > 0.
            lower_rate(theta_g, yg, m.g_min);
        }
        ProjectionKind::Stacked => {
            let sum = |v: &[f64]| v.iter().sum::<f64>();
            ball_rate_with(theta_f, yf, sum(nf2), sum(tyf), m.f_max);
            ball_rate_with(theta_g, yg, sum(ng2), sum(tyg), m.g_max);
            lower_rate(theta_g, yg, m.g_min);
        }
    }
}

impl NnAdaptive {
    /// Puts weights back onto the constraint set of (10), (11), (13) after an integration step.
    #[inline(always)]
    pub fn put_back(&self, theta_f: &mut [f64], theta_g: &mut [f64]) {
        use projection::*;
        match self.projection {
            ProjectionKind::Box => {
                box_put_back(theta_f, -self.f_max, self.f_max);
                box_put_back(theta_g, self.g_min, self.g_max);
            }
            _ => {
                for r in &self.f_groups {
                    ball_put_back(&mut theta_f[r.clone()], self.f_max);
                }
                for r in &self.g_groups {
                    ball_lower_put_back(&mut theta_g[r.clone()], self.g_min, self.g_max);
                }
            }
        }
    }
}
