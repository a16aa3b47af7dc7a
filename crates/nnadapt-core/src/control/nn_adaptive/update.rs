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
use nalgebra::{Const, Dim, Dyn};

use super::{joint_range, NnAdaptive, ProjectionKind};
use crate::error::StepStatus;
use crate::real::Real;

/// The factors of the unconstrained rates: θ̇_f = cf·φ, θ̇_g = cg·ψ, with the
/// signed learning rates kf = −sign·γ1, kg = −sign·γ2.
#[inline(always)]
pub(super) fn rate_factors<R: Real>(kf: f64, kg: f64, s: R, u: R) -> (R, R) {
    (R::splat(kf) * s, R::splat(kg) * s * u)
}

/// Projection (10), (11), (13) of the rates for the chosen reading, with the
/// per-joint |θ_fi|², |θ_gi|², θ_fi·θ̇_fi, θ_gi·θ̇_gi that `compute` found
/// on its way; joint i < `nq` has its weights at `ranges(i)` = (f range, g range).
#[inline(always)]
pub(super) fn project_rates<R: Real>(
    m: &NnAdaptive,
    nq: usize,
    ranges: impl Fn(usize) -> (Range<usize>, Range<usize>),
    [nf2, ng2, tyf, tyg]: [&[R]; 4],
    theta_f: &[R],
    theta_g: &[R],
    yf: &mut [R],
    yg: &mut [R],
) {
    use projection::*;
    match m.projection {
        ProjectionKind::Box => {
            box_rate(theta_f, yf, -m.f_max, m.f_max);
            box_rate(theta_g, yg, m.g_min, m.g_max);
        }
        ProjectionKind::PerJoint => {
            for i in 0..nq {
                let (fr, gr) = ranges(i);
                ball_rate_with(&theta_f[fr.clone()], &mut yf[fr], nf2[i], tyf[i], m.f_max);
                ball_rate_with(&theta_g[gr.clone()], &mut yg[gr], ng2[i], tyg[i], m.g_max);
            }
            // The lower bound (13) last: it is what keeps ĝ > 0.
            lower_rate(theta_g, yg, m.g_min);
        }
        ProjectionKind::Stacked => {
            let sum = |v: &[R]| v.iter().fold(R::splat(-0.0), |a, b| a + *b);
            ball_rate_with(theta_f, yf, sum(nf2), sum(tyf), m.f_max);
            ball_rate_with(theta_g, yg, sum(ng2), sum(tyg), m.g_max);
            lower_rate(theta_g, yg, m.g_min);
        }
    }
}

/// An Euler step θ + dt·y to take before the put-back (`None`: the put-back alone).
pub(super) type EulerStep<'a, R = f64> = Option<(&'a [R], f64)>;

impl NnAdaptive {
    /// Puts weights back onto the constraint set of (10), (11), (13) after an integration step.
    #[inline(always)]
    pub fn put_back(&self, theta_f: &mut [f64], theta_g: &mut [f64]) {
        self.put_back_from(theta_f, theta_g, None, None)
    }

    /// [`Self::put_back`] of several trajectories' weights in lanes (the same bits per lane).
    #[inline(always)]
    pub fn put_back_r<R: Real>(&self, theta_f: &mut [R], theta_g: &mut [R]) {
        self.put_back_with::<Dyn, Dyn, R>(self.nq, theta_f, theta_g, None, None)
    }

    /// X_c ← Π(X_c + dt·Ẋ_c) (`Controller::advance`): the Euler step written group by group
    /// in the put-back's own pass, one pass over the weights instead of three (the same bits);
    /// compiled for the baseline instruction set and for AVX2, as `compute` is.
    #[inline(always)]
    pub(super) fn advance(&self, state: &mut [f64], rate: &[f64], dt: f64) -> StepStatus {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::cpu::has_avx2_fma() {
                // SAFETY: the CPU has the features `advance_avx2` is compiled for.
                return unsafe { self.advance_avx2(state, rate, dt) };
            }
        }
        self.advance_sized(state, rate, dt)
    }

    /// [`Self::advance_sized`] compiled for AVX2 (the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn advance_avx2(&self, state: &mut [f64], rate: &[f64], dt: f64) -> StepStatus {
        self.advance_sized(state, rate, dt)
    }

    #[inline(always)]
    fn advance_sized(&self, state: &mut [f64], rate: &[f64], dt: f64) -> StepStatus {
        if rate.len() != state.len() || state.len() != self.nf() + self.ng() {
            // Not a caller's case (both are `state_len` long), but no panic: the plain path.
            if !crate::control::finite_step(state, rate, dt) {
                return StepStatus::NonFiniteState;
            }
            crate::control::euler_then_put_back(self, state, rate, dt);
            return StepStatus::Ok;
        }
        match (self.paper_sizes() && self.projection == ProjectionKind::PerJoint, self.nq) {
            (true, 2) => self.advance_with::<Const<27>, Const<9>, Const<2>>(state, rate, dt),
            (true, _) => self.advance_with::<Const<27>, Const<9>, Dyn>(state, rate, dt),
            _ => self.advance_with::<Dyn, Dyn, Dyn>(state, rate, dt),
        }
    }

    /// [`Self::advance`] with F, G weights per joint and N joints where they are known (the
    /// per-joint groups then have constant bounds, as in `compute`).
    #[inline(always)]
    fn advance_with<F: Dim, G: Dim, N: Dim>(&self, state: &mut [f64], rate: &[f64], dt: f64) -> StepStatus {
        let nq = N::try_to_usize().unwrap_or(self.nq);
        let (nf, ng) = (F::try_to_usize().map_or(self.nf(), |f| f * nq), G::try_to_usize().map_or(self.ng(), |g| g * nq));
        let (state, rate) = (&mut state[..nf + ng], &rate[..nf + ng]);
        if !crate::control::finite_step(state, rate, dt) {
            return StepStatus::NonFiniteState;
        }
        let (f, g) = state.split_at_mut(nf);
        let (yf, yg) = rate.split_at(nf);
        self.put_back_with::<F, G, f64>(nq, f, g, Some((yf, dt)), Some((yg, dt)));
        StepStatus::Ok
    }

    #[inline(always)]
    fn put_back_from(&self, theta_f: &mut [f64], theta_g: &mut [f64], yf: EulerStep<'_>, yg: EulerStep<'_>) {
        self.put_back_with::<Dyn, Dyn, f64>(self.nq, theta_f, theta_g, yf, yg)
    }

    /// The put-back of θ + dt·y, with the norm groups at `joint_range::<F>`, `joint_range::<G>`
    /// (fixed sizes only for the per-joint reading, whose groups are the joints).
    #[inline(always)]
    fn put_back_with<F: Dim, G: Dim, R: Real>(&self, nq: usize, theta_f: &mut [R], theta_g: &mut [R], yf: EulerStep<'_, R>, yg: EulerStep<'_, R>) {
        // With fixed sizes the groups are the `nq` joints (the per-joint reading only).
        let groups = |g: &[Range<usize>], fixed: bool| if fixed { nq } else { g.len() };
        use projection::*;
        match self.projection {
            ProjectionKind::Box => {
                box_put_back_from(theta_f, -self.f_max, self.f_max, new_value(yf, 0..theta_f.len()));
                box_put_back_from(theta_g, self.g_min, self.g_max, new_value(yg, 0..theta_g.len()));
            }
            _ => {
                for i in 0..groups(&self.f_groups, F::try_to_usize().is_some()) {
                    let r = joint_range::<F>(i, &self.f_groups);
                    ball_put_back_from(&mut theta_f[r.clone()], self.f_max, new_value(yf, r));
                }
                for i in 0..groups(&self.g_groups, G::try_to_usize().is_some()) {
                    let r = joint_range::<G>(i, &self.g_groups);
                    ball_lower_put_back_from(&mut theta_g[r.clone()], self.g_min, self.g_max, new_value(yg, r));
                }
            }
        }
    }
}

/// θ_k ↦ θ_k + dt·y_k over the group at `r` (θ_k itself without a step).
#[inline(always)]
fn new_value<R: Real>(step: EulerStep<'_, R>, r: Range<usize>) -> impl Fn(usize, R) -> R + '_ {
    let step = step.map(|(y, dt)| (&y[r], dt));
    move |k, t| match step {
        Some((y, dt)) => t + R::splat(dt) * y[k],
        None => t,
    }
}
