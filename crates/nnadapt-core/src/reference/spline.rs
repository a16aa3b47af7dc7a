//! Piecewise polynomial references on shared knots (docs/method.md §9.2):
//! the C² cubic spline through sampled positions (not-a-knot ends, as
//! MATLAB's and SciPy's), and the quintic Hermite interpolant of positions,
//! velocities and accelerations (C², exact at the knots). Before the first
//! and after the last knot the end position holds with q̇ = q̈ = 0.

use super::finite;
use crate::error::ConfigError;

/// q_r, q̇_r, q̈_r from one polynomial of degree ≤ 5 per joint and interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline {
    nq: usize,
    knots: Vec<f64>,
    /// `coef[k * nq + i]`: joint i on [t_k, t_{k+1}], in τ = t − t_k, lowest degree first.
    coef: Vec<[f64; 6]>,
}

impl Spline {
    /// The C² cubic spline through `q[k]` (one row of nq per knot) at times `t`.
    pub fn cubic(t: &[f64], q: &[Vec<f64>]) -> Result<Self, ConfigError> {
        Self::cubic_with(t, q, not_a_knot_second_derivatives)
    }

    /// The C² cubic spline through `q[k]` at times `t` that starts and ends at rest (clamped:
    /// q̇ = 0 at the first and last knot), so holding the end values outside is C¹.
    pub fn cubic_rest_to_rest(t: &[f64], q: &[Vec<f64>]) -> Result<Self, ConfigError> {
        Self::cubic_with(t, q, clamped_second_derivatives)
    }

    /// The cubic pieces from the knots' second derivatives that `ends` solves for (intervals h, values y).
    fn cubic_with(t: &[f64], q: &[Vec<f64>], ends: fn(&[f64], &[f64]) -> Vec<f64>) -> Result<Self, ConfigError> {
        let nq = check_rows(t, q, "q")?;
        let m = t.len() - 1;
        let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let mut coef = vec![[0.0; 6]; m.max(1) * nq];
        let mut y = vec![0.0; t.len()];
        for i in 0..nq {
            for (k, row) in q.iter().enumerate() {
                y[k] = row[i];
            }
            if m == 0 {
                coef[i] = [y[0], 0.0, 0.0, 0.0, 0.0, 0.0];
                continue;
            }
            let s = ends(&h, &y);
            for k in 0..m {
                let (hk, a, b) = (h[k], s[k], s[k + 1]);
                let slope = (y[k + 1] - y[k]) / hk - hk * (2.0 * a + b) / 6.0;
                coef[k * nq + i] = [y[k], slope, a / 2.0, (b - a) / (6.0 * hk), 0.0, 0.0];
            }
        }
        Ok(Self { nq, knots: t.to_vec(), coef })
    }

    /// The quintic Hermite interpolant of positions, velocities and accelerations (rows per knot).
    pub fn quintic(t: &[f64], q: &[Vec<f64>], qd: &[Vec<f64>], qdd: &[Vec<f64>]) -> Result<Self, ConfigError> {
        let nq = check_rows(t, q, "q")?;
        for (name, rows) in [("qd", qd), ("qdd", qdd)] {
            if check_rows(t, rows, name)? != nq {
                return Err(ConfigError::size(format!("{name}[0]"), nq, rows[0].len()));
            }
        }
        let m = t.len() - 1;
        let mut coef = vec![[0.0; 6]; m.max(1) * nq];
        for k in 0..m {
            let h = t[k + 1] - t[k];
            for i in 0..nq {
                coef[k * nq + i] = hermite5(h, [q[k][i], qd[k][i], qdd[k][i]], [q[k + 1][i], qd[k + 1][i], qdd[k + 1][i]]);
            }
        }
        if m == 0 {
            for i in 0..nq {
                coef[i] = [q[0][i], 0.0, 0.0, 0.0, 0.0, 0.0];
            }
        }
        Ok(Self { nq, knots: t.to_vec(), coef })
    }

    pub fn nq(&self) -> usize {
        self.nq
    }

    /// The first and last knot \[s\].
    pub fn span(&self) -> (f64, f64) {
        (self.knots[0], self.knots[self.knots.len() - 1])
    }

    /// Writes q_r, q̇_r, q̈_r at time t.
    #[inline]
    pub fn eval(&self, t: f64, q: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        let last = self.knots.len() - 1;
        let (k, tau, hold) = if last == 0 || t <= self.knots[0] {
            (0, 0.0, true)
        } else if t >= self.knots[last] {
            (last - 1, self.knots[last] - self.knots[last - 1], true)
        } else {
            let k = self.knots.partition_point(|&x| x <= t) - 1;
            (k, t - self.knots[k], false)
        };
        let row = &self.coef[k * self.nq..(k + 1) * self.nq];
        for (i, c) in row.iter().enumerate() {
            q[i] = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))));
            if hold {
                qd[i] = 0.0;
                qdd[i] = 0.0;
            } else {
                qd[i] = c[1] + tau * (2.0 * c[2] + tau * (3.0 * c[3] + tau * (4.0 * c[4] + tau * 5.0 * c[5])));
                qdd[i] = 2.0 * c[2] + tau * (6.0 * c[3] + tau * (12.0 * c[4] + tau * 20.0 * c[5]));
            }
        }
    }
}

/// The quintic on [0, h] with value, slope and curvature `a` at 0 and `b` at h.
pub(crate) fn hermite5(h: f64, a: [f64; 3], b: [f64; 3]) -> [f64; 6] {
    let ([p0, v0, a0], [p1, v1, a1]) = (a, b);
    let (h2, h3) = (h * h, h * h * h);
    let dp = p1 - p0;
    [
        p0,
        v0,
        a0 / 2.0,
        (20.0 * dp - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h2) / (2.0 * h3),
        (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h2) / (2.0 * h3 * h),
        (12.0 * dp - 6.0 * (v1 + v0) * h - (a0 - a1) * h2) / (2.0 * h3 * h2),
    ]
}

/// Knot times increasing and finite, one row of nq finite values per knot; returns nq.
fn check_rows(t: &[f64], rows: &[Vec<f64>], name: &str) -> Result<usize, ConfigError> {
    if t.is_empty() {
        return Err(ConfigError::new("t", "expected at least one sample"));
    }
    finite("t", t)?;
    if let Some(k) = t.windows(2).position(|w| !(w[1] > w[0])) {
        return Err(ConfigError::new(format!("t[{}]", k + 1), format!("expected times that increase, got {} after {}", t[k + 1], t[k])));
    }
    if rows.len() != t.len() {
        return Err(ConfigError::size(name, t.len(), rows.len()));
    }
    let nq = rows[0].len();
    for (k, r) in rows.iter().enumerate() {
        if r.len() != nq {
            return Err(ConfigError::size(format!("{name}[{k}]"), nq, r.len()));
        }
        finite(&format!("{name}[{k}]"), r)?;
    }
    Ok(nq)
}

/// The second derivatives at the knots of the not-a-knot cubic spline through y
/// (intervals h): a parabola through 3 points, a line through 2.
fn not_a_knot_second_derivatives(h: &[f64], y: &[f64]) -> Vec<f64> {
    let m = h.len();
    let slope = |k: usize| (y[k + 1] - y[k]) / h[k];
    match m {
        0 | 1 => return vec![0.0; m + 1],
        2 => {
            let c = 2.0 * (slope(1) - slope(0)) / (h[0] + h[1]);
            return vec![c; 3];
        }
        _ => {}
    }
    // Rows k = 1..m−1 of h_{k−1} s_{k−1} + 2 (h_{k−1} + h_k) s_k + h_k s_{k+1} = 6 (slope_k − slope_{k−1}),
    // with s_0 and s_m eliminated by continuity of the third derivative at t_1 and t_{m−1}.
    let n = m - 1;
    let (mut lo, mut di, mut up, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for j in 0..n {
        let k = j + 1;
        lo[j] = h[k - 1];
        di[j] = 2.0 * (h[k - 1] + h[k]);
        up[j] = h[k];
        r[j] = 6.0 * (slope(k) - slope(k - 1));
    }
    let (h0, h1) = (h[0], h[1]);
    di[0] = (h0 + h1) * (h0 + 2.0 * h1) / h1;
    up[0] = (h1 * h1 - h0 * h0) / h1;
    let (ha, hb) = (h[m - 2], h[m - 1]);
    lo[n - 1] = (ha * ha - hb * hb) / ha;
    di[n - 1] = (ha + hb) * (2.0 * ha + hb) / ha;
    // Thomas algorithm.
    for j in 1..n {
        let w = lo[j] / di[j - 1];
        di[j] -= w * up[j - 1];
        r[j] -= w * r[j - 1];
    }
    let mut s = vec![0.0; m + 1];
    s[n] = r[n - 1] / di[n - 1];
    for j in (0..n - 1).rev() {
        s[j + 1] = (r[j] - up[j] * s[j + 2]) / di[j];
    }
    s[0] = ((h0 + h1) * s[1] - h0 * s[2]) / h1;
    s[m] = ((ha + hb) * s[m - 1] - hb * s[m - 2]) / ha;
    s
}

/// The second derivatives at the knots of the cubic spline through y with zero slope at both ends
/// (the tridiagonal system with the clamped end rows, by the Thomas algorithm).
fn clamped_second_derivatives(h: &[f64], y: &[f64]) -> Vec<f64> {
    let m = h.len();
    let slope = |k: usize| (y[k + 1] - y[k]) / h[k];
    let n = m + 1;
    let (mut lo, mut di, mut up, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    di[0] = 2.0 * h[0];
    up[0] = h[0];
    r[0] = 6.0 * slope(0);
    for k in 1..m {
        lo[k] = h[k - 1];
        di[k] = 2.0 * (h[k - 1] + h[k]);
        up[k] = h[k];
        r[k] = 6.0 * (slope(k) - slope(k - 1));
    }
    lo[m] = h[m - 1];
    di[m] = 2.0 * h[m - 1];
    r[m] = -6.0 * slope(m - 1);
    for k in 1..n {
        let w = lo[k] / di[k - 1];
        di[k] -= w * up[k - 1];
        r[k] -= w * r[k - 1];
    }
    let mut s = vec![0.0; n];
    s[n - 1] = r[n - 1] / di[n - 1];
    for k in (0..n - 1).rev() {
        s[k] = (r[k] - up[k] * s[k + 1]) / di[k];
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(s: &Spline, t: f64) -> (f64, f64, f64) {
        let (mut q, mut qd, mut qdd) = ([0.0], [0.0], [0.0]);
        s.eval(t, &mut q, &mut qd, &mut qdd);
        (q[0], qd[0], qdd[0])
    }

    /// Not-a-knot reproduces any cubic exactly, on uneven knots, for 4 to 9 knots.
    #[test]
    fn cubic_spline_reproduces_a_cubic() {
        let f = |t: f64| (1.0 - 2.0 * t + 0.5 * t * t - 0.3 * t * t * t, -2.0 + t - 0.9 * t * t, 1.0 - 1.8 * t);
        for n in 4..10 {
            let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.7 + 0.05 * (k * k) as f64).collect();
            let q: Vec<Vec<f64>> = t.iter().map(|&x| vec![f(x).0]).collect();
            let s = Spline::cubic(&t, &q).unwrap();
            for j in 0..200 {
                let x = t[0] + (t[n - 1] - t[0]) * (j as f64 + 0.5) / 200.0;
                let (a, b) = (at(&s, x), f(x));
                assert!((a.0 - b.0).abs() < 1e-11 && (a.1 - b.1).abs() < 1e-10 && (a.2 - b.2).abs() < 1e-9, "{n} knots at {x}: {a:?} vs {b:?}");
            }
        }
    }

    /// The spline is C² at the knots: value, slope and curvature agree from both sides.
    #[test]
    fn cubic_spline_is_c2() {
        let t: Vec<f64> = (0..12).map(|k| (k as f64).powf(1.3)).collect();
        let q: Vec<Vec<f64>> = t.iter().map(|&x| vec![(x * 0.8).sin() + 0.1 * x]).collect();
        let s = Spline::cubic(&t, &q).unwrap();
        for &k in &t[1..11] {
            let (a, b) = (at(&s, k - 1e-9), at(&s, k + 1e-9));
            assert!((a.0 - b.0).abs() < 1e-8 && (a.1 - b.1).abs() < 1e-7 && (a.2 - b.2).abs() < 1e-6, "at {k}: {a:?} {b:?}");
        }
    }

    /// The quintic matches position, velocity and acceleration at both ends of every interval,
    /// and holds the end values with zero derivatives outside.
    #[test]
    fn quintic_hermite_matches_its_samples() {
        let t = [0.0_f64, 0.3, 1.0, 1.1];
        let q: Vec<Vec<f64>> = t.iter().map(|x| vec![x.sin()]).collect();
        let qd: Vec<Vec<f64>> = t.iter().map(|x| vec![x.cos()]).collect();
        let qdd: Vec<Vec<f64>> = t.iter().map(|x| vec![-x.sin()]).collect();
        let s = Spline::quintic(&t, &q, &qd, &qdd).unwrap();
        for (k, &x) in t.iter().enumerate().take(3) {
            let (a, b) = (at(&s, x + 1e-12), at(&s, t[k + 1] - 1e-12));
            assert!((a.0 - x.sin()).abs() < 1e-11 && (a.1 - x.cos()).abs() < 1e-9 && (a.2 + x.sin()).abs() < 1e-8);
            let y = t[k + 1];
            assert!((b.0 - y.sin()).abs() < 1e-11 && (b.1 - y.cos()).abs() < 1e-9 && (b.2 + y.sin()).abs() < 1e-7, "{b:?}");
        }
        assert_eq!(at(&s, -1.0), (0.0, 0.0, 0.0));
        let end = at(&s, 5.0);
        assert!((end.0 - 1.1_f64.sin()).abs() < 1e-12 && end.1 == 0.0 && end.2 == 0.0);
    }

    /// Rest to rest: the spline passes every point, with q̇ = 0 at both ends, and is C² inside.
    #[test]
    fn rest_to_rest_spline_starts_and_ends_at_rest() {
        let t = [0.0, 0.5, 1.7, 2.0];
        let q = [vec![0.0], vec![1.0], vec![-0.5], vec![0.3]];
        let s = Spline::cubic_rest_to_rest(&t, &q).unwrap();
        for (x, y) in t.iter().zip(&q) {
            assert!((at(&s, *x).0 - y[0]).abs() < 1e-12);
        }
        assert!(at(&s, 1e-12).1.abs() < 1e-9 && at(&s, 2.0 - 1e-12).1.abs() < 1e-9);
        for &k in &t[1..3] {
            let (a, b) = (at(&s, k - 1e-9), at(&s, k + 1e-9));
            assert!((a.1 - b.1).abs() < 1e-7 && (a.2 - b.2).abs() < 1e-6);
        }
        let two = Spline::cubic_rest_to_rest(&[0.0, 1.0], &[vec![0.0], vec![1.0]]).unwrap();
        assert!((at(&two, 0.5).0 - 0.5).abs() < 1e-12 && at(&two, 1e-12).1.abs() < 1e-9);
    }

    #[test]
    fn bad_samples_are_refused_naming_the_row() {
        let e = Spline::cubic(&[0.0, 1.0, 1.0], &[vec![0.0], vec![1.0], vec![2.0]]).unwrap_err();
        assert_eq!(e.path, "t[2]");
        let e = Spline::cubic(&[0.0, 1.0], &[vec![0.0], vec![f64::NAN]]).unwrap_err();
        assert_eq!(e.path, "q[1]");
    }
}
