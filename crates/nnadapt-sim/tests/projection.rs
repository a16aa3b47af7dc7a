//! Projection invariants (eqs. 10, 11, 13) for every reading, on random
//! weights and rates: after any step the bounds hold exactly, and the
//! projected rate never points out of the set.

use nnadapt_core::control::projection::*;
use nnadapt_core::control::{step, Controller, RefSample};
use nnadapt_sim::{AnyController, Scenario};
use proptest::prelude::*;

const F_MAX: f64 = 20.0;
const G_MIN: f64 = 0.5;
const G_MAX: f64 = 2.5;

fn config() -> ProptestConfig {
    ProptestConfig { cases: 300, rng_seed: proptest::test_runner::RngSeed::Fixed(3), ..ProptestConfig::default() }
}

proptest! {
    #![proptest_config(config())]

    /// On the sphere, the projected rate is tangent or inward; inside, unchanged.
    #[test]
    fn ball_rate_never_outward(dir in prop::collection::vec(-1.0..1.0f64, 9), y in prop::collection::vec(-10.0..10.0f64, 9)) {
        let n = norm(&dir).max(1e-9);
        let theta: Vec<f64> = dir.iter().map(|d| d / n * F_MAX).collect();
        let mut yp = y.clone();
        ball_rate(&theta, &mut yp, F_MAX);
        let radial: f64 = theta.iter().zip(&yp).map(|(a, b)| a * b).sum();
        prop_assert!(radial <= 1e-9 * F_MAX * norm(&y).max(1.0));
        let inside: Vec<f64> = theta.iter().map(|t| 0.5 * t).collect();
        let mut yi = y.clone();
        ball_rate(&inside, &mut yi, F_MAX);
        prop_assert_eq!(yi, y);
    }

    /// The exact put-back onto {θ ≥ g_m, |θ| ≤ g_M} lands in the set and is
    /// the nearest point of it (checked against random feasible points).
    #[test]
    fn ball_lower_put_back_is_the_projection(x in prop::collection::vec(-3.0..3.0f64, 9), z in prop::collection::vec(0.0..1.0f64, 9)) {
        let mut p = x.clone();
        ball_lower_put_back(&mut p, G_MIN, G_MAX);
        prop_assert!(p.iter().all(|&t| t >= G_MIN));
        prop_assert!(norm(&p) <= G_MAX * (1.0 + 1e-12));
        // A feasible point: start at g_m and scale the excess into the ball.
        let mut f: Vec<f64> = z.iter().map(|t| G_MIN + t).collect();
        ball_lower_put_back(&mut f, G_MIN, G_MAX);
        let d = |a: &[f64]| a.iter().zip(&x).map(|(u, v)| (u - v).powi(2)).sum::<f64>().sqrt();
        prop_assert!(d(&p) <= d(&f) + 1e-9, "projection {} farther than feasible point {}", d(&p), d(&f));
    }

    /// A whole controller, every reading: random states and references, many
    /// Euler steps with large dt; the Theorem-1 bounds hold after every step.
    #[test]
    fn controller_bounds_hold_for_every_reading(
        states in prop::collection::vec(prop::array::uniform4(-4.0..4.0f64), 30),
        reading in 0usize..3,
        dt in 0.01..5.0f64,
    ) {
        let projection = ["per_joint", "stacked", "box"][reading];
        let sc = Scenario::from_toml(
            &format!("[controller]\nprojection = \"{projection}\"\ngamma_f = 50.0\ngamma_g = 5.0\n"), &[], "p").unwrap();
        let exp = sc.build().unwrap();
        let AnyController::NnAdaptive(m) = &exp.controller else { unreachable!() };
        let mut d = m.make_data();
        let mut state = vec![0.0; m.state_len()];
        let mut rate = state.clone();
        m.initial_state(&mut state);
        let mut u = [0.0; 2];
        for x in &states {
            let (q, qd) = ([x[0], x[1]], [x[2], x[3]]);
            let r = RefSample { q: &[x[3], -x[0]], qd: &[0.0, 0.0], qdd: &[x[1], x[2]] };
            let status = step(m, &mut d, 0.0, &q, &qd, r, &mut state, &mut rate, dt, &mut u);
            prop_assert!(status.is_ok());
            let (tf, tg) = state.split_at(m.nf());
            prop_assert!(m.bounds_hold(tf, tg, 1e-12), "{} violated", projection);
            // ĝ_i ≥ g_m follows for normalised networks (a partition of unity).
            prop_assert!(d.out.g_hat.iter().all(|&g| g >= G_MIN * (1.0 - 1e-12)));
        }
    }
}

#[test]
fn lower_bound_only_lets_elements_grow() {
    let theta = [G_MIN, 1.0, G_MIN];
    let mut y = [-1.0, -1.0, 2.0];
    lower_rate(&theta, &mut y, G_MIN);
    assert_eq!(y, [0.0, -1.0, 2.0]);
}

/// The same rules on longer vectors (four at a time and a tail), element by element: every
/// (θ at a bound, inside, past it) × (y < 0, 0, > 0) pair, at each position.
#[test]
fn rate_clipping_is_element_by_element_at_every_length() {
    let thetas = [G_MIN, 1.0, 0.5 * G_MIN, -F_MAX, F_MAX, 2.0 * F_MAX, 0.0];
    let ys = [-1.0, 0.0, 2.0, -0.0];
    for len in 0..14 {
        for shift in 0..5 {
            let theta: Vec<f64> = (0..len).map(|k| thetas[(k + shift) % thetas.len()]).collect();
            let y0: Vec<f64> = (0..len).map(|k| ys[(3 * k + shift) % ys.len()]).collect();
            let mut y = y0.clone();
            lower_rate(&theta, &mut y, G_MIN);
            for k in 0..len {
                let want = if theta[k] <= G_MIN && y0[k] < 0.0 { 0.0 } else { y0[k] };
                assert_eq!(y[k].to_bits(), want.to_bits(), "lower, len {len}, k {k}");
            }
            let mut y = y0.clone();
            box_rate(&theta, &mut y, -F_MAX, F_MAX);
            for k in 0..len {
                let out = (theta[k] <= -F_MAX && y0[k] < 0.0) || (theta[k] >= F_MAX && y0[k] > 0.0);
                let want = if out { 0.0 } else { y0[k] };
                assert_eq!(y[k].to_bits(), want.to_bits(), "box, len {len}, k {k}");
            }
        }
    }
}

#[test]
fn box_rate_stops_outward_motion_only() {
    let theta = [-F_MAX, F_MAX, 0.0];
    let mut y = [-1.0, 1.0, 5.0];
    box_rate(&theta, &mut y, -F_MAX, F_MAX);
    assert_eq!(y, [0.0, 0.0, 5.0]);
    let mut y = [1.0, -1.0, 5.0];
    box_rate(&theta, &mut y, -F_MAX, F_MAX);
    assert_eq!(y, [1.0, -1.0, 5.0]);
}
