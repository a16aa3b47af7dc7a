//! The classic baselines against what control theory says they must do, and
//! the loop's order of convergence for every controller kind.

use nnadapt_core::plant::TwoLinkArm;
use nnadapt_sim::{run, Scenario, Trace};

const KINDS: [&str; 5] = ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn"];

/// Paper experiment `id` with the controller table replaced by `controller` (a TOML inline table) unless empty.
fn scenario(id: &str, controller: &str, sets: &[&str]) -> Scenario {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let mut all: Vec<String> = Vec::new();
    if !controller.is_empty() {
        all.push(format!("controller={controller}"));
    }
    all.extend(sets.iter().map(|s| s.to_string()));
    Scenario::from_toml(&text, &all, id).unwrap()
}

fn trace(sc: &Scenario) -> Trace {
    run(&sc.build().unwrap(), true).unwrap().trace.unwrap()
}

fn col(t: &Trace, name: &str) -> Vec<f64> {
    t.column(name).unwrap()
}

/// Computed torque with the exact model on the nominal plant (3a) makes each
/// joint's error obey ë + K_d ė + K_p e = 0. With K = [16, 8] the double root
/// is −4, so e(t) = (e0 + (ė0 + 4 e0) t) e^{−4t}: e0 = q_r(0) − q(0), ė0 = q̇_r(0) − q̇(0)
/// (3a: q(0) = [0.5, −0.5], q̇(0) = [2, 1], q_r(0) = [0, 2], q̇_r(0) = [3, 0]).
/// Tolerance 1e-9 rad: RK4 at 1 ms on this smooth loop is far more accurate.
#[test]
fn computed_torque_error_follows_its_closed_form() {
    let tr = trace(&scenario("3a", "{kind = \"computed_torque\"}", &["sim.horizon=5.0"]));
    let t = col(&tr, "t");
    for (i, (e0, ed0)) in [(0.0 - 0.5, 3.0 - 2.0), (2.0 + 0.5, 0.0 - 1.0)].into_iter().enumerate() {
        let (q, qr) = (col(&tr, &format!("q{}", i + 1)), col(&tr, &format!("q_ref{}", i + 1)));
        let worst = (0..t.len())
            .map(|k| ((qr[k] - q[k]) - (e0 + (ed0 + 4.0 * e0) * t[k]) * (-4.0 * t[k]).exp()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "joint {}: |e − closed form| up to {worst:e}", i + 1);
    }
}

/// PD without gravity compensation on regulation (2a, q_r = 0, arm upright):
/// the arm settles where the torque balances gravity, K_p(0 − q_i) = g_i(q_i)
/// with g_1 = −(m1+m2) g l1 sin q1 = −19.62 sin q1 and g_2 = −9.81 sin q2.
/// As 16 < 19.62, joint 1 cannot hold the upright position: it settles at the
/// non-zero root of 16 q = 19.62 sin q; joint 2 (16 > 9.81) returns to 0.
/// With compensation by the exact model the arm settles at q_r.
#[test]
fn pd_settles_where_the_closed_form_says() {
    // Newton on h(q) = 16 q − 19.62 sin q from q = 1.
    let mut q1 = 1.0_f64;
    for _ in 0..50 {
        q1 -= (16.0 * q1 - 19.62 * q1.sin()) / (16.0 - 19.62 * q1.cos());
    }
    let m = |sc: &Scenario| {
        let tr = trace(sc);
        let n = tr.nrow() - 1;
        [col(&tr, "q1")[n], col(&tr, "q2")[n], col(&tr, "qd1")[n].abs().max(col(&tr, "qd2")[n].abs())]
    };
    let [a, b, v] = m(&scenario("2a", "{kind = \"pd\"}", &["sim.horizon=40.0"]));
    assert!(v < 1e-9, "not at rest: |q̇| = {v:e}");
    assert!((a.abs() - q1).abs() < 1e-9 && b.abs() < 1e-9, "q = [{a}, {b}], closed form [±{q1}, 0]");
    let [a, b, _] = m(&scenario("2a", "{kind = \"pd\", gravity_compensation = true}", &["sim.horizon=40.0"]));
    assert!(a.abs() < 1e-9 && b.abs() < 1e-9, "with compensation q = [{a}, {b}], expected [0, 0]");
}

/// Slotine–Li on the nominal plant with a wrong nominal payload (m2 = 2 kg
/// believed, 1 kg true): V = ½ sᵀM(q)s + ½ p̃ᵀΓ⁻¹p̃ has V̇ = −sᵀK_D s ≤ 0, so
/// V never increases beyond the integration error, and what it loses is
/// exactly ∫ sᵀK_D s dt (trapezoid rule on the 1-ms trace: error O(dt²)).
#[test]
fn slotine_li_lyapunov_function_never_increases() {
    let sc = scenario("3a", "{kind = \"slotine_li\", gamma = 2.0, model = {m2 = 2.0}}", &["sim.horizon=20.0"]);
    let tr = trace(&sc);
    let arm = TwoLinkArm::default();
    let p = arm.base_params();
    let (lambda, gamma) = (5.0, 2.0);
    let c = |n: &str| col(&tr, n);
    let (q1, q2, qd1, qd2) = (c("q1"), c("q2"), c("qd1"), c("qd2"));
    let (r1, r2, rd1, rd2) = (c("q_ref1"), c("q_ref2"), c("qd_ref1"), c("qd_ref2"));
    let ph: Vec<Vec<f64>> = (1..=5).map(|k| c(&format!("p_hat{k}"))).collect();
    let s_of = |k: usize| [rd1[k] - qd1[k] + lambda * (r1[k] - q1[k]), rd2[k] - qd2[k] + lambda * (r2[k] - q2[k])];
    let v: Vec<f64> = (0..q1.len())
        .map(|k| {
            let s = s_of(k);
            let mut m = [0.0; 4];
            arm.mass_matrix(&[q1[k], q2[k]], &mut m);
            let kin = 0.5 * (s[0] * (m[0] * s[0] + m[1] * s[1]) + s[1] * (m[2] * s[0] + m[3] * s[1]));
            kin + 0.5 * (0..5).map(|j| (p[j] - ph[j][k]).powi(2) / gamma).sum::<f64>()
        })
        .collect();
    let rise = v.windows(2).map(|w| w[1] - w[0]).fold(f64::NEG_INFINITY, f64::max);
    assert!(rise < 1e-9 * v[0], "V rose by {rise:e} in one step (V(0) = {})", v[0]);
    let kd = 20.0;
    let dissipation: f64 = (1..q1.len())
        .map(|k| {
            let (a, b) = (s_of(k - 1), s_of(k));
            0.5 * 1e-3 * kd * (a[0] * a[0] + a[1] * a[1] + b[0] * b[0] + b[1] * b[1])
        })
        .sum();
    let lost = v[0] - v[v.len() - 1];
    assert!(lost > 0.5 * v[0], "V fell only from {} to {}", v[0], v[v.len() - 1]);
    // The trapezoid error ≈ dt²/12 ∫|f''| with f = K_D sᵀs decaying at ≈ 2·K_D/M ≈ 40/s:
    // ≈ 1e-6/12 · 1600 · 80 ≈ 0.011 (measured 0.011); allow 3× that.
    assert!((lost - dissipation).abs() < 3e-4 * v[0], "V lost {lost}, ∫ sᵀK_D s dt = {dissipation}");
    for (j, est) in ph.iter().enumerate() {
        let worst = est.iter().map(|x| (x - p[j]).abs()).fold(0.0, f64::max);
        // Bounded: V ≥ ½|p̃|²/γ, so |p̃_j| ≤ √(2γV(0)).
        assert!(worst <= (2.0 * gamma * v[0]).sqrt() + 1e-9, "p̂{} strayed {worst} from {}", j + 1, p[j]);
    }
}

/// Lewis' NN controller on 3c (friction, disturbances, payload 1 → 3 kg at
/// 20 s): its theorem guarantees uniformly ultimately bounded errors and
/// weights (the e-modification keeps ‖Ŵ‖ ~ ‖σ̂‖/κ), not convergence. Bounds:
/// the run's values with a margin (measured with the defaults: max |e| over
/// the last 5 s ≈ [0.54, 0.45] rad — the payload is not compensated at
/// κ = 0.1 —, max ‖Ŵ‖ ≈ 25, max ‖V̂‖ ≈ 4.1); a smaller κ tracks better.
#[test]
fn lewis_nn_stays_bounded_on_3c() {
    let m = |ctl: &str| run(&scenario("3c", ctl, &[]).build().unwrap(), false).unwrap().metrics;
    let d = m("{kind = \"lewis_nn\"}");
    assert!(d.max_abs_e_last5.iter().all(|e| *e < 1.0), "{:?}", d.max_abs_e_last5);
    assert!(d.max_abs_e.iter().all(|e| *e < 3.0), "{:?}", d.max_abs_e);
    let (w, v) = (d.get("max_w_norm").unwrap()[0], d.get("max_v_norm").unwrap()[0]);
    assert!(w < 50.0 && v < 10.0, "‖Ŵ‖ ≤ {w}, ‖V̂‖ ≤ {v}");
    // Less leakage, more learning: the error falls (measured RMS last 5 s 0.13 → 0.10 rad on joint 1 at κ = 0.001).
    let small = m("{kind = \"lewis_nn\", kappa = 0.001}");
    assert!(small.rms_e_last5[0] < d.rms_e_last5[0], "{:?} vs {:?}", small.rms_e_last5, d.rms_e_last5);
}

/// The continuous loop is RK4 for every controller: on the smooth nominal
/// plant (3a, no Coulomb friction) the gap between dt and dt/2 shrinks ~16×
/// per halving. We require > 10× (the asymptotic 16 less higher-order terms)
/// at dt = 2, 1, 0.5 ms (the NN controllers' fast weight dynamics need dt ≤ 2 ms
/// to be in the asymptotic range).
/// The paper's controller starts θ_g off its lower bound (θ_g(0) = 0.7), as
/// an active projection is not smooth and drops RK4's order.
#[test]
fn continuous_loop_is_fourth_order_for_every_controller() {
    for kind in KINDS {
        let ctl = if kind == "nn_adaptive" { "{theta_g0 = 0.7}".to_string() } else { format!("{{kind = \"{kind}\"}}") };
        let q = |dt: f64| {
            let tr = trace(&scenario("3a", &ctl, &["sim.horizon=2.0", &format!("sim.dt={dt}")]));
            let stride = (0.002 / dt).round() as usize;
            let (a, b) = (col(&tr, "q1"), col(&tr, "q2"));
            (0..=1000).map(|k| [a[k * stride], b[k * stride]]).collect::<Vec<_>>()
        };
        let (q1, q2, q3) = (q(0.002), q(0.001), q(0.0005));
        let gap = |x: &[[f64; 2]], y: &[[f64; 2]]| x.iter().zip(y).map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs())).fold(0.0, f64::max);
        let (g1, g2) = (gap(&q1, &q2), gap(&q2, &q3));
        assert!(g1 > 10.0 * g2, "{kind}: gaps {g1:e} then {g2:e}: ratio {:.1}, expected ~16", g1 / g2);
    }
}

/// The sampled-data loop (ZOH torque, Euler state update) converges to the
/// continuous loop at first order in the control period, for every controller.
#[test]
fn sampled_loop_converges_at_first_order_for_every_controller() {
    for kind in KINDS {
        let ctl = if kind == "nn_adaptive" { String::new() } else { format!("{{kind = \"{kind}\"}}") };
        let cont = trace(&scenario("3a", &ctl, &["sim.horizon=4.0", "sim.dt=0.0005"]));
        let gap = |h: f64| {
            let sets = ["sim.horizon=4.0", "sim.dt=0.0005", "sim.loop=\"sampled\"", &format!("sim.control_period={h}")];
            let tr = trace(&scenario("3a", &ctl, &sets));
            let stride = (h / 5e-4_f64).round() as usize;
            let (a, ca) = (col(&tr, "q1"), col(&cont, "q1"));
            (0..a.len()).map(|k| (a[k] - ca[k * stride]).abs()).fold(0.0, f64::max)
        };
        // (Slotine–Li's K_D = 20 loop is unstable when sampled at 8 ms and not yet
        // asymptotic at 4 ms: periods of 2, 1 and 0.5 ms.)
        let (g4, g2, g1) = (gap(0.002), gap(0.001), gap(0.0005));
        for (a, b) in [(g4, g2), (g2, g1)] {
            let ratio = a / b;
            assert!((1.5..3.0).contains(&ratio), "{kind}: gaps {g4:e}, {g2:e}, {g1:e} are not first order (ratio {ratio:.2})");
        }
    }
}
