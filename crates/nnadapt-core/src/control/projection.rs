//! Projection of the adaptation laws onto the weight constraint sets
//! (eqs. 10, 11, 13; Sastry & Bodson), and the exact put-back onto the set
//! after an integration step (docs/method.md §4).
//!
//! Every function works on one group of weights (a slice): one joint's
//! weights for the per-joint reading, all joints' for the stacked reading.

/// Which reading of |Θ| in eqs. (10), (11) is used (docs/method.md §4, §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum ProjectionKind {
    /// |θ_fi| ≤ f_M and |θ_gi| ≤ g_M per joint (Euclidean norm), element-wise θ_g ≥ g_m.
    #[default]
    PerJoint,
    /// The Frobenius norm of all joints' weights stacked together, element-wise θ_g ≥ g_m.
    Stacked,
    /// Element-wise boxes: |θ_f,k| ≤ f_M and g_m ≤ θ_g,k ≤ g_M.
    Box,
}

use crate::real::{Mask, Real};

/// Relative slack with which a weight vector counts as on the sphere
/// (the put-back rescales onto it up to rounding).
const ON_SPHERE: f64 = 1e-12;

/// Σ a_k b_k in two lanes (a single running sum waits on the add latency).
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut d = [0.0; 2];
    let (ca, cb) = (a.chunks_exact(2), b.chunks_exact(2));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        d[0] += x[0] * y[0];
        d[1] += x[1] * y[1];
    }
    if let (Some(x), Some(y)) = (ra.first(), rb.first()) {
        d[0] += x * y;
    }
    d[0] + d[1]
}

/// Ball |θ| ≤ r: on the sphere, remove the outward radial part of the rate y.
#[inline]
pub fn ball_rate(theta: &[f64], y: &mut [f64], r: f64) {
    ball_rate_with(theta, y, dot(theta, theta), dot(theta, y), r)
}

/// [`ball_rate`] with |θ|² = `n2` and θ·y = `ty` already known; any [`Real`] (lanes,
/// each with its own test).
#[inline(always)]
pub fn ball_rate_with<R: Real>(theta: &[R], y: &mut [R], n2: R, ty: R, r: f64) {
    let out = n2.ge(R::splat(r * r * (1.0 - ON_SPHERE))) & ty.gt(R::splat(0.0));
    if out.any() {
        let c = ty / n2;
        for (yk, tk) in y.iter_mut().zip(theta) {
            *yk = R::select(out, *yk - c * *tk, *yk);
            R::element_done();
        }
    }
}

/// Element-wise lower bound θ_k ≥ lo (eq. 13): an element at the bound may only grow.
#[inline(always)]
pub fn lower_rate<R: Real>(theta: &[R], y: &mut [R], lo: f64) {
    clip_rate(theta, y, |t, yk| t.le(R::splat(lo)) & yk.lt(R::splat(0.0)));
}

/// Element-wise box lo ≤ θ_k ≤ hi: an element at a bound may not move outward.
#[inline(always)]
pub fn box_rate<R: Real>(theta: &[R], y: &mut [R], lo: f64, hi: f64) {
    let z = R::splat(0.0);
    clip_rate(theta, y, |t, yk| (t.le(R::splat(lo)) & yk.lt(z)) | (t.ge(R::splat(hi)) & yk.gt(z)));
}

/// y_k ← 0 where clip(θ_k, y_k). A select, not a branch. Lanes: element by element, one blend
/// each. One trajectory: four at a time, each four read before any is written (the compiler
/// cannot tell y, the rates, from θ, the state, apart, and element by element it would not
/// vectorise); in lanes that form ran packs of four 10 % slower (docs/performance.md, "Factors in fours").
#[inline(always)]
fn clip_rate<R: Real>(theta: &[R], y: &mut [R], clip: impl Fn(R, R) -> R::Mask) {
    let z = R::splat(0.0);
    if R::LANES > 1 {
        for (yk, tk) in y.iter_mut().zip(theta) {
            *yk = R::select(clip(*tk, *yk), z, *yk);
            R::element_done();
        }
        return;
    }
    let ((y4, y1), (t4, t1)) = (y.as_chunks_mut::<4>(), theta.as_chunks::<4>());
    for (y, t) in y4.iter_mut().zip(t4) {
        let c = [clip(t[0], y[0]), clip(t[1], y[1]), clip(t[2], y[2]), clip(t[3], y[3])];
        *y = [R::select(c[0], z, y[0]), R::select(c[1], z, y[1]), R::select(c[2], z, y[2]), R::select(c[3], z, y[3])];
        R::element_done();
    }
    for (yk, tk) in y1.iter_mut().zip(t1) {
        *yk = R::select(clip(*tk, *yk), z, *yk);
    }
}

/// Puts θ back into the ball |θ| ≤ r (radial rescale: the Euclidean projection).
#[inline(always)]
pub fn ball_put_back(theta: &mut [f64], r: f64) {
    ball_put_back_from(theta, r, |_, t| t)
}

/// [`ball_put_back`] of θ_k = new(k, θ_k) (an Euler step: θ_k + dt·y_k): written and
/// measured in one pass, the same bits as writing first and then putting back.
#[inline(always)]
pub fn ball_put_back_from<R: Real>(theta: &mut [R], r: f64, new: impl Fn(usize, R) -> R) {
    let n2 = crate::lanes::map_and_norm2(theta, new);
    // Compared squared: the square root only when the weights left the ball
    // (lanes inside it are scaled by exactly 1).
    let out = n2.gt(R::splat(r * r));
    if out.any() {
        let c = R::select(out, R::splat(r) / n2.sqrt(), R::splat(1.0));
        for t in theta.iter_mut() {
            *t *= c;
            R::element_done();
        }
    }
}

/// Euclidean projection onto {θ : θ_k ≥ lo, |θ| ≤ r}. The KKT conditions give
/// θ_k = max(lo, c·x_k) for one c ∈ (0, 1], found by bisection; needs
/// len·lo² < r² (checked at build) so that the set has interior.
#[inline(always)]
pub fn ball_lower_put_back(theta: &mut [f64], lo: f64, r: f64) {
    ball_lower_put_back_from(theta, lo, r, |_, t| t)
}

/// [`ball_lower_put_back`] of θ_k = new(k, θ_k), in one pass as [`ball_put_back_from`].
#[inline(always)]
pub fn ball_lower_put_back_from<R: Real>(theta: &mut [R], lo: f64, r: f64, new: impl Fn(usize, R) -> R) {
    let out = !crate::lanes::map_and_norm2(theta, |k, t| new(k, t).max(R::splat(lo))).le(R::splat(r * r));
    if !out.any() {
        return;
    }
    for k in (0..R::LANES).filter(|&k| out.test(k)) {
        R::with_lane(theta, k, |t| ball_lower_bisect(t, lo, r));
    }
}

#[cold]
#[inline(never)]
fn ball_lower_bisect(theta: &mut [f64], lo: f64, r: f64) {
    let norm2_at = |c: f64, theta: &[f64]| -> f64 { theta.iter().map(|t| (c * t).max(lo).powi(2)).sum() };
    let (mut a, mut b) = (0.0_f64, 1.0_f64);
    for _ in 0..80 {
        let m = 0.5 * (a + b);
        if norm2_at(m, theta) > r * r {
            b = m;
        } else {
            a = m;
        }
    }
    theta.iter_mut().for_each(|t| *t = (a * *t).max(lo));
}

/// Clips θ element-wise onto [lo, hi].
#[inline(always)]
pub fn box_put_back(theta: &mut [f64], lo: f64, hi: f64) {
    box_put_back_from(theta, lo, hi, |_, t| t)
}

/// [`box_put_back`] of θ_k = new(k, θ_k), in one pass.
#[inline(always)]
pub fn box_put_back_from<R: Real>(theta: &mut [R], lo: f64, hi: f64, new: impl Fn(usize, R) -> R) {
    for (k, t) in theta.iter_mut().enumerate() {
        *t = new(k, *t).clamp(lo, hi);
        R::element_done();
    }
}

/// Euclidean norm.
#[inline]
pub fn norm(theta: &[f64]) -> f64 {
    crate::lanes::norm2(theta).sqrt()
}
