//! RBF grids: the separable evaluation equals the direct sum.

mod common;

use common::paper_bank;
use nnadapt_core::nn::{Axis, RbfBank};
use proptest::prelude::*;
use std::f64::consts::PI;

#[test]
fn paper_grid_sizes_and_shared_factors() {
    let b = paper_bank(true);
    assert_eq!((b.size(0), b.size(1), b.size(2), b.size(3)), (27, 27, 9, 9));
    // q1, q2 shared by all four networks, plus qd1 and qd2: 4 factors, one exponential
    // each when normalised, 3 each (one per centre) otherwise.
    assert_eq!(b.n_exponentials(), 4);
    assert_eq!(paper_bank(false).n_exponentials(), 12);
}

#[test]
fn centres_are_subdomain_midpoints() {
    let a = Axis { min: -PI, max: PI, centres: 3, width: 1.0 };
    for (j, c) in [-2.0 * PI / 3.0, 0.0, 2.0 * PI / 3.0].iter().enumerate() {
        assert!((a.centre(j) - c).abs() < 1e-15);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, rng_seed: proptest::test_runner::RngSeed::Fixed(11), ..ProptestConfig::default() })]

    #[test]
    fn separable_equals_direct(x in prop::array::uniform4(-8.0..8.0f64), normalized: bool) {
        let b = paper_bank(normalized);
        let mut ws = b.make_workspace();
        b.eval_factors(&x, &mut ws);
        for k in 0..b.len() {
            let mut out = vec![0.0; b.size(k)];
            b.eval_net(k, &ws, &mut out);
            let direct = b.eval_net_direct(k, &x);
            for (a, d) in out.iter().zip(&direct) {
                prop_assert!((a - d).abs() <= 1e-13 * d.abs().max(1e-300) + 1e-300, "net {}: {} vs {}", k, a, d);
            }
            if normalized {
                let s: f64 = out.iter().sum();
                prop_assert!((s - 1.0).abs() < 1e-14);
            }
        }
    }

    /// The one-exponential path of normalised factors (any centre count, odd or even,
    /// narrow or wide Gaussians, inside and far outside the axis) against one exponential
    /// per basis function; and where q_0 would underflow, the path with one per centre.
    #[test]
    fn normalised_grids_of_any_size_match_direct(x in prop::array::uniform3(-30.0..30.0f64), n0 in 1usize..8, n1 in 1usize..8, w in 0.05..3.0f64) {
        let nets = vec![vec![
            (2, Axis { min: -1.0, max: 2.0, centres: n0, width: w }),
            (0, Axis { min: -3.0, max: 3.0, centres: n1, width: 2.0 * w }),
        ]];
        let b = RbfBank::build(&nets, true).unwrap();
        let mut ws = b.make_workspace();
        b.eval_factors(&x, &mut ws);
        let mut out = vec![0.0; b.size(0)];
        b.eval_net(0, &ws, &mut out);
        let direct = b.eval_net_direct(0, &x);
        let s: f64 = out.iter().sum();
        prop_assert!((s - 1.0).abs() < 1e-14, "sum {}", s);
        // The values agree to rounding times the largest exponent (exp's condition number).
        let e = |x: f64, mid: f64, half: f64, w: f64| ((x - mid).abs() + half).powi(2) / (2.0 * w * w);
        let e_max = e(x[2], 0.5, 1.5, w) + e(x[0], 0.0, 3.0, 2.0 * w);
        for (a, d) in out.iter().zip(&direct) {
            let tol = 1e-15 * (4.0 + e_max);
            // Below 1e-280 a value may flush to zero (it is 1e-280 of the sum of one).
            prop_assert!((a - d).abs() <= tol * d + 1e-280, "{:e} vs {:e}", a, d);
        }
    }

    #[test]
    fn irregular_grids_match_too(x in prop::array::uniform3(-3.0..3.0f64), n0 in 1usize..5, n1 in 1usize..5, w in 0.2..3.0f64) {
        let nets = vec![vec![
            (2, Axis { min: -1.0, max: 2.0, centres: n0, width: w }),
            (0, Axis { min: -3.0, max: 3.0, centres: n1, width: 2.0 * w }),
            (1, Axis { min: 0.0, max: 1.0, centres: 2, width: 0.5 }),
        ]];
        let b = RbfBank::build(&nets, false).unwrap();
        let mut ws = b.make_workspace();
        b.eval_factors(&x, &mut ws);
        let mut out = vec![0.0; b.size(0)];
        b.eval_net(0, &ws, &mut out);
        for (a, d) in out.iter().zip(b.eval_net_direct(0, &x)) {
            prop_assert!((a - d).abs() <= 1e-13 * d.abs() + 1e-300);
        }
    }
}

#[test]
fn invalid_width_rejected() {
    let nets = vec![vec![(0, Axis { min: 0.0, max: 1.0, centres: 3, width: 0.0 })]];
    assert_eq!(RbfBank::build(&nets, true).unwrap_err().to_string(), "width: expected a finite width > 0, got 0");
}

/// Far from every centre all factors underflow; normalised values still come
/// out finite, summing to one, with the nearest centre dominating.
#[test]
fn normalised_far_from_centres_is_finite() {
    let nets = vec![vec![(0, Axis { min: -1.0, max: 1.0, centres: 3, width: 0.1 })]];
    let b = RbfBank::build(&nets, true).unwrap();
    let mut ws = b.make_workspace();
    b.eval_factors(&[50.0], &mut ws);
    let mut out = vec![0.0; 3];
    b.eval_net(0, &ws, &mut out);
    assert!(out.iter().all(|v| v.is_finite()), "{out:?}");
    assert!((out.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!(out[2] > 0.999, "{out:?}");
}

/// Gaussians so narrow that q_0 = exp(−a·h²·((n−1)/2)²) underflows take one exponential
/// per centre and the far path; both give partitions of unity with the nearest centre on top.
#[test]
fn very_narrow_normalised_gaussians_use_the_path_with_one_exponential_per_centre() {
    let nets = vec![vec![(0, Axis { min: -1.0, max: 1.0, centres: 3, width: 0.01 })]];
    let b = RbfBank::build(&nets, true).unwrap();
    assert_eq!(b.n_exponentials(), 3);
    let mut ws = b.make_workspace();
    for (x, top) in [(50.0, 2), (-0.3, 1), (-0.4, 0), (0.0, 1)] {
        b.eval_factors(&[x], &mut ws);
        let mut out = vec![0.0; 3];
        b.eval_net(0, &ws, &mut out);
        assert!((out.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{x}: {out:?}");
        assert!(out[top] > 0.999, "{x}: {out:?}");
    }
}

/// A non-finite input gives NaN values on the one-exponential path, as the path with one
/// exponential per centre gives (there 0/0; plain Gaussians take their limit 0 at ±∞).
#[test]
fn non_finite_inputs_give_nan_when_normalised() {
    for normalized in [true, false] {
        let b = paper_bank(normalized);
        let mut ws = b.make_workspace();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY].into_iter().filter(|b| normalized || b.is_nan()) {
            b.eval_factors(&[bad, 0.1, 0.2, 0.3], &mut ws);
            let mut out = vec![0.0; b.size(0)];
            b.eval_net(0, &ws, &mut out);
            assert!(out.iter().all(|v| v.is_nan()), "{bad}, normalized {normalized}: {out:?}");
        }
    }
}
