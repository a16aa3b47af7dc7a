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
    // The (q1, q2) grid formed once for g_11, g_22 and as the left operand of both f_i:
    // 9 + 27 + 27 product values, not 27 + 27 + 9 + 9 + the two f_i's own (q1, q2) grids.
    assert_eq!(b.n_product_values(), 63);
}

/// Networks that share leading inputs share their products (and identical networks their
/// activations); that changes no bit: every network's activations equal, bit for bit, those of
/// a bank holding that network alone, which forms its own products from scratch (left to right).
#[test]
fn shared_products_change_no_bit() {
    let a = Axis { min: -1.0, max: 1.0, centres: 3, width: 0.6 };
    let b = Axis { min: -2.0, max: 2.0, centres: 2, width: 1.5 };
    let c = Axis { min: 0.0, max: 3.0, centres: 4, width: 0.9 };
    let d = Axis { min: -1.0, max: 1.0, centres: 1, width: 0.5 };
    let (fa, fb, fc, fd) = ((0, a.clone()), (1, b.clone()), (2, c.clone()), (3, d.clone()));
    let nets = vec![
        vec![fa.clone(), fb.clone(), fc.clone()],
        vec![fa.clone(), fb.clone()],
        vec![fb.clone(), fa.clone()],
        vec![fa.clone()],
        vec![fa.clone(), fb.clone(), fc.clone()],
        vec![fa.clone(), fb.clone(), fd.clone()],
        vec![fa.clone(), fb.clone(), fc.clone(), fd.clone()],
        vec![fc.clone()],
        // The same input on another axis is another factor: no sharing with the first net.
        vec![(0, Axis { width: 0.7, ..a.clone() }), fb.clone(), fc.clone()],
    ];
    for normalized in [true, false] {
        let bank = RbfBank::build(&nets, normalized).unwrap();
        // Products: ab, abc, ba, abd, abcd, a'b, a'bc (the duplicates and single inputs none).
        assert_eq!(bank.n_product_values(), 6 + 24 + 6 + 6 + 24 + 6 + 24);
        // Five factors (a, b, c, d, a'), each fit for one exponential when normalised: so is
        // every bank of a subset of them, and the factor values below are the same.
        assert_eq!(bank.n_exponentials(), if normalized { 5 } else { 3 + 2 + 4 + 1 + 3 });
        let mut ws = bank.make_workspace();
        // Inside the axes, past them, and far (where w < 1e-260 on c: one exponential per centre).
        for (x, near) in [([0.3, -0.4, 1.2, 0.1], true), ([-0.9, 1.7, 2.8, -0.6], true), ([5.0, -6.0, 800.0, 2.0], false)] {
            bank.eval_factors(&x, &mut ws);
            for (k, net) in nets.iter().enumerate() {
                let alone = RbfBank::build(std::slice::from_ref(net), normalized).unwrap();
                let mut ws1 = alone.make_workspace();
                alone.eval_factors(&x, &mut ws1);
                let (got, want) = (bank.net_values(k, &ws), alone.net_values(0, &ws1));
                assert_eq!(got.len(), bank.size(k));
                let bits = |v: &[f64]| v.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(got), bits(want), "net {k} at {x:?}, normalized {normalized}");
                let mut out = vec![0.0; bank.size(k)];
                bank.eval_net(k, &ws, &mut out);
                assert_eq!(bits(&out), bits(want));
                // Against one exponential per basis function where the exponents are small
                // (far out the error grows with them: `normalised_grids_of_any_size_match_direct`).
                for (g, d) in got.iter().zip(bank.eval_net_direct(k, &x)).filter(|_| near) {
                    assert!((g - d).abs() <= 1e-13 * d.abs() + 1e-300, "net {k}: {g} vs {d}");
                }
            }
        }
    }
}

/// Normalised factors are evaluated four at a time (consecutive factors with as many centres);
/// each of the four is its own computation, so grouping changes no bit. Seven factors of 3
/// centres (a group of four, then three), one of 5 between them and one of 1, against banks
/// that hold one factor each: near the centres, past the axes, non-finite, and far enough for
/// one factor alone to take one exponential per centre.
#[test]
fn factors_in_fours_change_no_bit() {
    let three = |k: usize| (k, Axis { min: -1.0 - 0.1 * k as f64, max: 1.5, centres: 3, width: 0.4 + 0.05 * k as f64 });
    let five = (7, Axis { min: 0.0, max: 2.0, centres: 5, width: 0.3 });
    let one = (8, Axis { min: -1.0, max: 1.0, centres: 1, width: 0.5 });
    let inputs: Vec<(usize, Axis)> = vec![three(0), three(1), three(2), three(3), five.clone(), three(4), three(5), three(6), one];
    let nets: Vec<Vec<(usize, Axis)>> = inputs.iter().map(|i| vec![i.clone()]).collect();
    let bank = RbfBank::build(&nets, true).unwrap();
    assert_eq!(bank.n_exponentials(), 9);
    let mut ws = bank.make_workspace();
    let mut xs = vec![
        [0.3, -0.4, 1.2, 0.1, -0.9, 1.7, 0.2, 1.1, 0.4],
        [-2.0, 3.0, 0.25, -1.05, 9.0, -7.5, 0.0, -3.0, 6.0],
        [0.3, f64::NAN, 1.2, f64::INFINITY, -0.9, 1.7, f64::NEG_INFINITY, 1.1, f64::NAN],
    ];
    // Each factor far in turn (w < 1e-260: past 598.7/(2ah) from the middle), the others near.
    for k in 0..9 {
        let mut x = xs[0];
        x[k] = if k % 2 == 0 { 4000.0 } else { -4000.0 };
        xs.push(x);
    }
    let bits = |v: &[f64]| v.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
    for x in &xs {
        bank.eval_factors(x, &mut ws);
        for (k, net) in nets.iter().enumerate() {
            let alone = RbfBank::build(std::slice::from_ref(net), true).unwrap();
            let mut ws1 = alone.make_workspace();
            alone.eval_factors(x, &mut ws1);
            assert_eq!(bits(bank.net_values(k, &ws)), bits(alone.net_values(0, &ws1)), "factor {k} at {x:?}");
            if x[net[0].0].is_finite() {
                let v = bank.net_values(k, &ws);
                assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-14, "factor {k} at {x:?}: {v:?}");
            }
        }
    }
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

    /// Normalised factors of any centre count (odd or even, up to 63), narrow or wide Gaussians,
    /// inside and far outside the axis, against one exponential per basis function. Most take
    /// the one-exponential path; a bank with a factor unfit for it, one exponential per centre.
    #[test]
    fn normalised_grids_of_any_size_match_direct(x in prop::array::uniform3(-30.0..30.0f64), n0 in 1usize..64, n1 in 1usize..8, w in 0.05..3.0f64) {
        let axes = [
            (2, Axis { min: -1.0, max: 2.0, centres: n0, width: w }),
            (0, Axis { min: -3.0, max: 3.0, centres: n1, width: 2.0 * w }),
        ];
        let b = RbfBank::build(&[axes.to_vec()], true).unwrap();
        let mut ws = b.make_workspace();
        b.eval_factors(&x, &mut ws);
        let mut out = vec![0.0; b.size(0)];
        b.eval_net(0, &ws, &mut out);
        let direct = b.eval_net_direct(0, &x);
        let s: f64 = out.iter().sum();
        prop_assert!((s - 1.0).abs() < 1e-14, "sum {}", s);
        // Each grid value's exponent, smallest and largest: a(x − c)² summed over the axes.
        let (mut e_min, mut e_max) = (0.0, 0.0);
        for (input, a) in &axes {
            let e: Vec<f64> = (0..a.centres).map(|j| (x[*input] - a.centre(j)).powi(2) / (2.0 * a.width * a.width)).collect();
            e_min += e.iter().copied().fold(f64::INFINITY, f64::min);
            e_max += e.iter().copied().fold(0.0, f64::max);
        }
        // Relative: rounding times the largest exponent (exp's condition number) and two
        // roundings per centre of the recurrence. Absolute: values below 1e-280 may flush to 0;
        // one exponential per centre also loses those whose own exponent passes 700.
        let one_exp = b.n_exponentials() == 2;
        let tol = 1e-15 * (4.0 + 2.0 * (n0 + n1) as f64 + e_max);
        let abs = if one_exp { 1e-280 } else { 1e-280 + (e_min - 700.0).exp() };
        for (a, d) in out.iter().zip(&direct) {
            prop_assert!((a - d).abs() <= tol * d + abs, "{:e} vs {:e} (one exponential per factor: {})", a, d, one_exp);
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

/// Gaussians too narrow for the identity (here a·h²·((n−1)/2)² = 2,222 ≥ 644) take one exponential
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

/// Where w = exp(−2ah|x − mid|) would be subnormal, the products w·r_j would lose digits:
/// such inputs take one exponential per centre. Here ah² = 160 (the grid fits the identity) and
/// x = 1.5 makes w = e^−720, while the middle value is e^−560 of the sum: kept to rounding.
#[test]
fn far_inputs_keep_small_values_exact() {
    let h = 2.0 / 3.0;
    let sigma = (h * h / 320.0_f64).sqrt();
    let nets = vec![vec![(0, Axis { min: -1.0, max: 1.0, centres: 3, width: sigma })]];
    let b = RbfBank::build(&nets, true).unwrap();
    assert_eq!(b.n_exponentials(), 1, "the identity's path");
    let mut ws = b.make_workspace();
    for x in [1.5, -1.5, 1.2] {
        b.eval_factors(&[x], &mut ws);
        let mut out = vec![0.0; 3];
        b.eval_net(0, &ws, &mut out);
        let direct = b.eval_net_direct(0, &[x]);
        for (a, d) in out.iter().zip(&direct) {
            assert!(*d == 0.0 || *d > 1e-250, "{x}: {d:e} is a value this test can see");
            assert!((a - d).abs() <= 2e-12 * d, "{x}: {a:e} vs {d:e}");
        }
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
    // A single centre (its normalised value is 1 for every finite input).
    let one = RbfBank::build(&[vec![(0, Axis { min: -1.0, max: 1.0, centres: 1, width: 0.3 })]], true).unwrap();
    assert_eq!(one.n_exponentials(), 1);
    let mut ws = one.make_workspace();
    for (x, nan) in [(0.3, false), (1e300, false), (f64::NAN, true), (f64::INFINITY, true), (f64::NEG_INFINITY, true)] {
        one.eval_factors(&[x], &mut ws);
        let mut out = vec![0.0; 1];
        one.eval_net(0, &ws, &mut out);
        assert!(if nan { out[0].is_nan() } else { out[0] == 1.0 }, "{x}: {out:?}");
    }
}
