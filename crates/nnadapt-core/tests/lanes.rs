//! Lanes (four, and eight below) give each lane the scalar path's bits, also where a lane takes a rare branch: the
//! sines past the kernel's range (each trajectory's scalar call, libm), RBF factors that underflow
//! far from every centre (renormalised lane by lane), weights outside the ball with a floor (the
//! bisection, lane by lane), exp past its range, and non-finite lanes. Each case mixes such a lane
//! with ordinary ones, so that a branch taken for one lane must leave the others as they were.
//! Any two NaNs count as the same bits (`key` below). CI runs this file in an optimised build too.

mod common;

use common::paper_bank;
use nalgebra::{Const, Dyn};
use nnadapt_core::control::projection::{ball_lower_put_back, ball_lower_put_back_from, ball_put_back, ball_put_back_from, box_put_back, box_put_back_from};
use nnadapt_core::fastmath::{exp, sin_cos4, Elementary};
use nnadapt_core::real::{F64x4, Real};

fn x4(v: [f64; 4]) -> F64x4 {
    F64x4::from_fn(|k| v[k])
}

/// Lane k of every element of `v`.
fn lane(v: &[F64x4], k: usize) -> Vec<f64> {
    v.iter().map(|x| x.lane(k)).collect()
}

/// A value's bits, every NaN counted as one. Rust leaves a NaN result's sign and payload
/// unspecified, and x86 returns the first of several NaN operands in the order the compiler chose:
/// exp(NaN) meets both NaN and −NaN in one fused `−k·ln2 + x`, so two compilations of the same code
/// (a pack's and a slice's, in an optimised build) may return NaNs of either sign.
fn key(x: f64) -> u64 {
    if x.is_nan() { f64::NAN.to_bits() } else { x.to_bits() }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|&x| key(x)).collect()
}

/// Network `net`'s activations for one run alone (the scalar path).
fn alone(bank: &nnadapt_core::nn::RbfBank, run: &[f64], net: usize) -> Vec<f64> {
    let mut ws = bank.make_workspace();
    bank.eval_factors(run, &mut ws);
    let mut out = vec![0.0; bank.size(net)];
    bank.eval_net(net, &ws, &mut out);
    out
}

/// Packs lane k of element j from `runs[k][j]`.
fn pack(runs: &[Vec<f64>; 4]) -> Vec<F64x4> {
    (0..runs[0].len()).map(|j| F64x4::from_fn(|k| runs[k][j])).collect()
}

#[test]
fn exp_in_lanes_is_the_scalar_paths_exp_past_its_range_and_on_non_finite_lanes() {
    let xs = [0.3, -708.5, 709.7, f64::NAN, -1e300, f64::INFINITY, f64::NEG_INFINITY, -0.0, 1e-310, -707.9, 708.9, 2.5];
    for w in xs.windows(4) {
        let mut z = [x4([w[0], w[1], w[2], w[3]])];
        F64x4::exp_in_place(&mut z);
        // The scalar path's own call: the run-time AVX2 choice over a slice, as the RBF bank makes it.
        let mut want = [w[0], w[1], w[2], w[3]];
        <f64 as Elementary>::exp_in_place(&mut want);
        for k in 0..4 {
            assert_eq!(key(z[0].lane(k)), key(want[k]), "exp({})", w[k]);
            assert_eq!(key(want[k]), key(exp(w[k])), "exp({}) one at a time", w[k]);
        }
    }
}

#[test]
fn sines_in_lanes_are_the_scalar_calls_when_one_lane_is_past_the_kernel() {
    // The kernel covers |x| ≤ 1e5; past it, or non-finite, the trajectory's own scalar call (libm).
    let odd = [1e5 + 1.0, -3e7, f64::NAN, f64::INFINITY, 0.7];
    for (i, &bad) in odd.iter().enumerate() {
        for lane_bad in 0..4 {
            let run = |k: usize, j: usize| if k == lane_bad && j == i % 3 { bad } else { 0.1 + 0.37 * (k as f64) - 1.3 * (j as f64) };
            let x3: [F64x4; 3] = std::array::from_fn(|j| F64x4::from_fn(|k| run(k, j)));
            let (s, c) = F64x4::sin_cos3(x3);
            for m in [1, 2, 4] {
                // The angles past m are 0, as the callers pass them.
                let x4v: [F64x4; 4] = std::array::from_fn(|j| F64x4::from_fn(|k| if j < m { run(k, j % 3) * (1.0 + j as f64) } else { 0.0 }));
                let s4 = F64x4::sin4(x4v, m);
                for k in 0..4 {
                    let want = sin_cos4(std::array::from_fn(|j| x4v[j].lane(k))).0;
                    assert_eq!(bits(&(0..m).map(|j| s4[j].lane(k)).collect::<Vec<_>>()), bits(&want[..m]), "sin4, lane {k}, m {m}, {bad}");
                }
            }
            for k in 0..4 {
                let (ws, wc) = sin_cos4([run(k, 0), run(k, 1), run(k, 2), 0.0]);
                for j in 0..3 {
                    assert_eq!(key(s[j].lane(k)), key(ws[j]), "sin, lane {k}, angle {j}, {bad}");
                    assert_eq!(key(c[j].lane(k)), key(wc[j]), "cos, lane {k}, angle {j}, {bad}");
                }
            }
        }
    }
}

#[test]
fn rbf_activations_in_lanes_are_each_lanes_own_also_far_from_every_centre() {
    // Far, without normalisation: a factor's sum at most 1e-280 (its lane renormalised alone).
    // q1 = 200 and qd1 = -900 underflow to 0; q1 = 78 sums to ≈ 6e-286 (far, not 0) and q1 = 77
    // to ≈ 1.7e-278 (just not far): the position axis has 1/(2σ²) = 0.114 and centres at 0, ±2π/3.
    // Far, normalised (one exponential per factor): w = exp(−|x|/σ) below 1e-260, |q| > 1,254 or
    // |qd| > 2,508 (σ = 2π/3, 4π/3); 1,200 and 2,400 are just not. Lane 2 of the first pack is NaN.
    let packs: [[Vec<f64>; 4]; 3] = [
        [vec![0.4, -1.1, 2.0, -0.5], vec![200.0, -0.3, -900.0, 1.0], vec![f64::NAN, 0.2, 0.1, 0.0], vec![-3.0, 3.1, -6.0, 6.2]],
        [vec![78.0, 0.5, 0.3, -0.2], vec![77.0, 0.5, 0.3, -0.2], vec![0.1, 0.2, 0.3, 0.4], vec![-78.0, -77.0, 1.0, 1.0]],
        [vec![1300.0, 0.5, 0.3, -0.2], vec![1200.0, -1300.0, 2400.0, -0.2], vec![0.1, 0.2, -3000.0, 0.4], vec![-1e6, 1e6, 1.0, 1e9]],
    ];
    for (runs, normalized) in packs.iter().flat_map(|p| [(p, true), (p, false)]) {
        let bank = paper_bank(normalized);
        let x = pack(&runs);
        let mut ws4 = bank.make_workspace_r::<F64x4>();
        let mut ws4_dyn = bank.make_workspace_r::<F64x4>();
        bank.eval_factors_sized::<Const<3>, F64x4>(&x, &mut ws4);
        bank.eval_factors_sized::<Dyn, F64x4>(&x, &mut ws4_dyn);
        for net in 0..bank.len() {
            let out4 = bank.net_values(net, &ws4).to_vec();
            let out4_dyn = bank.net_values(net, &ws4_dyn).to_vec();
            assert_eq!(out4.len(), bank.size(net));
            for (k, run) in runs.iter().enumerate() {
                let want = alone(&bank, run, net);
                assert_eq!(bits(&lane(&out4, k)), bits(&want), "net {net}, lane {k}, normalized {normalized}");
                assert_eq!(bits(&lane(&out4_dyn, k)), bits(&want), "net {net}, lane {k}, normalized {normalized} (Dyn)");
            }
            if normalized {
                // The far lanes are still partitions of unity.
                for k in (0..4).filter(|&k| !runs[k].iter().any(|x| x.is_nan())) {
                    let s: f64 = lane(&out4, k).iter().sum();
                    assert!((s - 1.0).abs() < 1e-12, "lane {k} sums to {s}");
                }
            }
        }
    }
}

/// Eight lanes (AVX-512's packs) take the factors one at a time, a single trajectory four at a
/// time: the same bits per lane, also on far, NaN and huge inputs.
#[test]
fn rbf_activations_in_eight_lanes_are_each_lanes_own() {
    use nnadapt_core::real::F64x8;
    let runs: [Vec<f64>; 8] = [
        vec![0.4, -1.1, 2.0, -0.5],
        vec![200.0, -0.3, -900.0, 1.0],
        vec![f64::NAN, 0.2, 0.1, 0.0],
        vec![-3.0, 3.1, -6.0, 6.2],
        vec![1300.0, 0.5, 0.3, -0.2],
        vec![1200.0, -1300.0, 2400.0, -0.2],
        vec![0.1, 0.2, -3000.0, 0.4],
        vec![-1e6, 1e6, 1.0, 1e9],
    ];
    for normalized in [true, false] {
        let bank = paper_bank(normalized);
        let x: Vec<F64x8> = (0..4).map(|j| F64x8::from_fn(|k| runs[k][j])).collect();
        let mut ws = bank.make_workspace_r::<F64x8>();
        let mut ws_dyn = bank.make_workspace_r::<F64x8>();
        bank.eval_factors_sized::<Const<3>, F64x8>(&x, &mut ws);
        bank.eval_factors_sized::<Dyn, F64x8>(&x, &mut ws_dyn);
        for net in 0..bank.len() {
            for (k, run) in runs.iter().enumerate() {
                let want = bits(&alone(&bank, run, net));
                for (ws, sized) in [(&ws, "Const<3>"), (&ws_dyn, "Dyn")] {
                    let got: Vec<f64> = bank.net_values(net, ws).iter().map(|v| v.lane(k)).collect();
                    assert_eq!(bits(&got), want, "net {net}, lane {k}, normalized {normalized}, {sized}");
                }
            }
        }
    }
}

/// Factors that differ in their middle, width and ratios, in quads of four, three and one (a
/// single trajectory forms each quad's four side by side, lanes one factor at a time), in packs
/// of 4 and 8: each lane against its run alone, near, past the axes, non-finite and far.
#[test]
fn rbf_factors_of_unlike_axes_in_lanes_are_each_lanes_own() {
    use nnadapt_core::nn::{Axis, RbfBank};
    use nnadapt_core::real::F64x8;
    let three = |k: usize| (k, Axis { min: -1.0 - 0.1 * k as f64, max: 1.5 + 0.2 * k as f64, centres: 3, width: 0.4 + 0.05 * k as f64 });
    let five = (7, Axis { min: 0.0, max: 2.0, centres: 5, width: 0.3 });
    let one = (8, Axis { min: -1.0, max: 1.0, centres: 1, width: 0.5 });
    let inputs = vec![three(0), three(1), three(2), three(3), five, three(4), three(5), three(6), one];
    let nets: Vec<Vec<(usize, Axis)>> = inputs.iter().map(|i| vec![i.clone()]).collect();
    let bank = RbfBank::build(&nets, true).unwrap();
    assert_eq!(bank.n_exponentials(), 9, "every factor on the one-exponential path");
    let mut runs: Vec<Vec<f64>> = vec![
        vec![0.3, -0.4, 1.2, 0.1, -0.9, 1.7, 0.2, 1.1, 0.4],
        vec![-2.0, 3.0, 0.25, -1.05, 9.0, -7.5, 0.0, -3.0, 6.0],
        vec![0.3, f64::NAN, 1.2, f64::INFINITY, -0.9, 1.7, f64::NEG_INFINITY, 1.1, f64::NAN],
    ];
    // Each factor far in turn (w < 1e-260), the others near.
    for k in 0..9 {
        let mut x = runs[0].clone();
        x[k] = if k % 2 == 0 { 4000.0 } else { -4000.0 };
        runs.push(x);
    }
    let check = |lane_of: &dyn Fn(usize, usize) -> f64, first: usize, lanes: usize, what: &str| {
        for k in 0..lanes {
            let run = &runs[(first + k) % runs.len()];
            for net in 0..bank.len() {
                let got: Vec<f64> = (0..bank.size(net)).map(|i| lane_of(net * 1000 + i, k)).collect();
                assert_eq!(bits(&got), bits(&alone(&bank, run, net)), "{what}: factor {net}, run {}", (first + k) % runs.len());
            }
        }
    };
    for first in [0, 4, 8] {
        let x: Vec<F64x4> = (0..9).map(|j| F64x4::from_fn(|k| runs[(first + k) % runs.len()][j])).collect();
        let mut ws = bank.make_workspace_r::<F64x4>();
        bank.eval_factors_sized::<Dyn, F64x4>(&x, &mut ws);
        check(&|ni, k| bank.net_values(ni / 1000, &ws)[ni % 1000].lane(k), first, 4, "4 lanes");
    }
    for first in [0, 8] {
        let x: Vec<F64x8> = (0..9).map(|j| F64x8::from_fn(|k| runs[(first + k) % runs.len()][j])).collect();
        let mut ws = bank.make_workspace_r::<F64x8>();
        bank.eval_factors_sized::<Dyn, F64x8>(&x, &mut ws);
        check(&|ni, k| bank.net_values(ni / 1000, &ws)[ni % 1000].lane(k), first, 8, "8 lanes");
    }
}

/// The one-exponential path on other grids: an even centre count, a single centre, five narrow
/// centres, near and far (past w = 1e-260) lanes in one pack, bit for bit against each run alone.
#[test]
fn rbf_one_exponential_path_in_lanes_on_even_single_and_narrow_grids() {
    use nnadapt_core::nn::{Axis, RbfBank};
    let nets = vec![
        vec![(0, Axis { min: -1.0, max: 1.0, centres: 2, width: 0.4 }), (1, Axis { min: -2.0, max: 2.0, centres: 1, width: 0.5 })],
        vec![(2, Axis { min: 0.0, max: 1.0, centres: 5, width: 0.02 }), (0, Axis { min: -1.0, max: 1.0, centres: 2, width: 0.4 })],
    ];
    let bank = RbfBank::build(&nets, true).unwrap();
    assert_eq!(bank.n_exponentials(), 3, "every factor on the one-exponential path");
    // Far (w < 1e-260) for the narrow factor where |x − 0.5| > 598.7/(2ah) = 1.197 (a = 1250,
    // h = 0.2); for the even one where |x| > 598.7/6.25 = 95.8 (a = 3.125, h = 1). Lanes 1 and 3
    // are far on both, lanes 0 and 2 on neither; lane 2 is NaN on the single centre's input.
    let runs: [Vec<f64>; 4] = [vec![0.1, 0.0, 0.45], vec![200.0, 3.0, 1.9], vec![-0.3, f64::NAN, 0.2], vec![-150.0, 1e9, -0.8]];
    let x = pack(&runs);
    let mut ws4 = bank.make_workspace_r::<F64x4>();
    bank.eval_factors_sized::<Dyn, F64x4>(&x, &mut ws4);
    for net in 0..bank.len() {
        let out4 = bank.net_values(net, &ws4).to_vec();
        for (k, run) in runs.iter().enumerate() {
            let want = alone(&bank, run, net);
            assert_eq!(bits(&lane(&out4, k)), bits(&want), "net {net}, lane {k}");
            let s: f64 = want.iter().sum();
            assert!(if run.iter().any(|v| v.is_nan()) && net == 0 { s.is_nan() } else { (s - 1.0).abs() < 1e-14 }, "net {net}, lane {k}: {s}");
        }
    }
}

#[test]
fn put_backs_in_lanes_are_each_lanes_own_inside_outside_and_on_non_finite_lanes() {
    // Inside, outside the ball (the bisection for the stacked ball with a floor), below the floor
    // only, and a NaN lane.
    let runs: [Vec<f64>; 4] = [
        vec![0.3, 0.2, 0.5, 0.1, 0.9],
        vec![3.0, -1.0, 2.5, 0.01, 4.0],
        vec![-0.2, 0.1, 0.02, 0.3, 0.0],
        vec![0.5, f64::NAN, 0.1, 0.2, 0.3],
    ];
    let step = |j: usize, t: F64x4| t + F64x4::splat(0.01 * j as f64);
    let step1 = |j: usize, t: f64| t + 0.01 * j as f64;
    type Lanes = fn(&mut [F64x4], &dyn Fn(usize, F64x4) -> F64x4);
    type One = fn(&mut [f64]);
    let cases: [(&str, Lanes, One); 3] = [
        ("ball", |t, f| ball_put_back_from(t, 2.0, f), |t| ball_put_back(t, 2.0)),
        ("ball with floor", |t, f| ball_lower_put_back_from(t, 0.05, 2.0, f), |t| ball_lower_put_back(t, 0.05, 2.0)),
        ("box", |t, f| box_put_back_from(t, 0.05, 2.0, f), |t| box_put_back(t, 0.05, 2.0)),
    ];
    for (name, in_lanes, alone) in cases {
        let mut theta = pack(&runs);
        in_lanes(&mut theta, &step);
        for (k, run) in runs.iter().enumerate() {
            let mut want: Vec<f64> = run.iter().enumerate().map(|(j, &t)| step1(j, t)).collect();
            alone(&mut want);
            assert_eq!(bits(&lane(&theta, k)), bits(&want), "{name}, lane {k}");
        }
        // The NaN weight: the floor's max(NaN, lo) = lo makes it lo on both paths; the others keep it.
        assert_eq!(theta[1].lane(3).is_nan(), name != "ball with floor", "{name}: the NaN weight");
    }
}

/// Eight lanes (AVX-512's) go through the four-lane kernels two groups at a time: each lane still
/// gets its scalar call's bits, also where a lane of either group is past the kernel's range.
#[test]
fn eight_lanes_are_each_lanes_own_in_both_groups_of_four() {
    use nnadapt_core::real::F64x8;
    let xs = [0.3, -708.5, 709.7, f64::NAN, -1e300, f64::INFINITY, -0.0, 2.5];
    let mut z = [F64x8::from_fn(|k| xs[k])];
    F64x8::exp_in_place(&mut z);
    // The scalar path's own call over a slice, as the RBF bank makes it.
    let mut want = xs;
    <f64 as Elementary>::exp_in_place(&mut want);
    for k in 0..8 {
        assert_eq!(key(z[0].lane(k)), key(want[k]), "exp({})", xs[k]);
    }
    for lane_bad in [None, Some(1), Some(6)] {
        let run = |k: usize, j: usize| if Some(k) == lane_bad && j == 1 { 3e7 } else { 0.1 + 0.37 * (k as f64) - 1.3 * (j as f64) };
        let x3: [F64x8; 3] = std::array::from_fn(|j| F64x8::from_fn(|k| run(k, j)));
        let (s, c) = F64x8::sin_cos3(x3);
        let x4v: [F64x8; 4] = std::array::from_fn(|j| F64x8::from_fn(|k| run(k, j % 3) * (1.0 + j as f64)));
        let (s4, c4) = F64x8::sin_cos4_of(x4v, 4);
        // sin4 with m = 3: the angle past m is 0, as the callers pass it.
        let x3z: [F64x8; 4] = std::array::from_fn(|j| if j < 3 { x4v[j] } else { F64x8::splat(0.0) });
        let s4m = F64x8::sin4(x3z, 3);
        for k in 0..8 {
            let (ws, wc) = sin_cos4([run(k, 0), run(k, 1), run(k, 2), 0.0]);
            let (ws4, wc4) = sin_cos4(std::array::from_fn(|j| x4v[j].lane(k)));
            let ws3 = sin_cos4(std::array::from_fn(|j| x3z[j].lane(k))).0;
            for j in 0..3 {
                assert_eq!((key(s[j].lane(k)), key(c[j].lane(k))), (key(ws[j]), key(wc[j])), "sin_cos3, lane {k}, angle {j}, bad {lane_bad:?}");
                assert_eq!(key(s4m[j].lane(k)), key(ws3[j]), "sin4, lane {k}, angle {j}, bad {lane_bad:?}");
            }
            for j in 0..4 {
                assert_eq!((key(s4[j].lane(k)), key(c4[j].lane(k))), (key(ws4[j]), key(wc4[j])), "sin_cos4_of, lane {k}, angle {j}, bad {lane_bad:?}");
            }
        }
    }
}
