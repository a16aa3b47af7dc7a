//! Closed-loop properties: sampled-data → continuous convergence, the sign
//! of the adaptation laws, events, and how a failing run stops.

use nnadapt_sim::Scenario;
use nnadapt_sim::{run, Trace};

fn paper(id: &str, sets: &[&str]) -> Scenario {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml(&text, &sets, id).unwrap()
}

fn col(t: &Trace, name: &str) -> Vec<f64> {
    t.column(name).unwrap()
}

/// The sampled-data loop (ZOH torque, Euler weights) converges to the
/// continuous-time loop as the control period h shrinks; ZOH makes the error O(h).
#[test]
fn sampled_loop_converges_to_continuous() {
    let base = ["sim.horizon=10.0"];
    let cont = run(&paper("3b", &base).build().unwrap(), true).unwrap().trace.unwrap();
    let (cq1, cq2) = (col(&cont, "q1"), col(&cont, "q2"));
    let mut errs = vec![];
    for h in [0.008, 0.004, 0.002, 0.001] {
        let sets = ["sim.horizon=10.0", "sim.loop=\"sampled\"", &format!("sim.control_period={h}")];
        let tr = run(&paper("3b", &sets).build().unwrap(), true).unwrap().trace.unwrap();
        let stride = (h / 1e-3_f64).round() as usize;
        let (q1, q2) = (col(&tr, "q1"), col(&tr, "q2"));
        let err = (0..q1.len())
            .map(|k| (q1[k] - cq1[k * stride]).abs().max((q2[k] - cq2[k * stride]).abs()))
            .fold(0.0, f64::max);
        errs.push(err);
    }
    // First order: halving h roughly halves the gap (allow 0.7 for the higher-order terms).
    for w in errs.windows(2) {
        assert!(w[1] < 0.7 * w[0], "no first-order convergence: {errs:?}");
    }
    assert!(errs[3] < 5e-3, "gap at h = dt is {} rad ({errs:?})", errs[3]);
}

/// Flipping both adaptation laws (V̇ no longer cancels the parameter terms)
/// must make 3b clearly worse: the last-5-s RMS error of joint 1 grows by > 1.5×.
/// (Measured: 0.42 rad with the laws of docs/method.md §4, 0.90 rad flipped.)
#[test]
fn flipped_adaptation_sign_is_clearly_worse() {
    let good = run(&paper("3b", &[]).build().unwrap(), false).unwrap().metrics;
    let bad = run(&paper("3b", &["controller.law_sign=-1"]).build().unwrap(), false).unwrap().metrics;
    assert!(bad.rms_e_last5[0] > 1.5 * good.rms_e_last5[0], "{:?} vs {:?}", bad.rms_e_last5, good.rms_e_last5);
    assert!(bad.rms_e[0] > good.rms_e[0]);
}

/// The continuous loop at dt = 1 ms is converged: halving dt changes the
/// trajectory by < 1e-8 rad on the smooth nominal plant (3a), and by < 1e-5 rad
/// with Coulomb friction (3b), whose sign switch drops RK4's order near q̇ = 0.
#[test]
fn continuous_loop_converged_in_dt() {
    for (id, tol) in [("3a", 1e-8), ("3b", 1e-5)] {
        let a = run(&paper(id, &["sim.horizon=10.0"]).build().unwrap(), true).unwrap().trace.unwrap();
        let b = run(&paper(id, &["sim.horizon=10.0", "sim.dt=0.0005"]).build().unwrap(), true).unwrap().trace.unwrap();
        let (qa, qb) = (col(&a, "q1"), col(&b, "q1"));
        let gap = (0..qa.len()).map(|k| (qa[k] - qb[2 * k]).abs()).fold(0.0, f64::max);
        assert!(gap < tol, "{id}: dt-halving gap {gap:e}");
    }
}

/// The payload change acts at the first step boundary at or after its time,
/// and only on the plant: before it the runs are identical, after it they differ.
#[test]
fn payload_event_changes_plant_at_its_time() {
    let with = run(&paper("2c", &["sim.horizon=16.0"]).build().unwrap(), true).unwrap().trace.unwrap();
    let without = run(&paper("2b", &["sim.horizon=16.0"]).build().unwrap(), true).unwrap().trace.unwrap();
    let (a, b) = (col(&with, "q2"), col(&without, "q2"));
    let k_event = 15_000; // t = 15 s at dt = 1 ms
    assert!((0..=k_event).all(|k| a[k] == b[k]), "the runs differ before the event");
    assert!(a[k_event + 1] != b[k_event + 1], "the event did not act at t = 15 s");
}

/// A loop that cannot hold (huge initial speed, tiny bounds) stops with an error naming time and signal.
#[test]
fn divergence_stops_with_time_and_signal() {
    let sc = paper("2a", &["initial.qd=[1e200, 0.0]"]);
    let err = run(&sc.build().unwrap(), false).unwrap_err();
    assert!(err.signal.starts_with('q') || err.signal.starts_with('u'), "{err}");
    assert!(err.time >= 0.0 && err.time < 1.0, "{err}");
    assert!(err.to_string().starts_with("simulation stopped at t = "), "{err}");
}

/// Plain (un-normalised) Gaussians: ĝ_i(0) = 0.5·Σψ ≈ 2.4 > 16/19.62, so by
/// docs/method.md §2 the loop cannot balance the arm; the run shows large regulation errors.
#[test]
fn plain_gaussians_cannot_balance_the_arm() {
    // The run completes (measured: max |e| over the last 5 s ≈ [1.9, 1.1] rad).
    let r = run(&paper("2a", &["controller.rbf.normalized=false"]).build().unwrap(), false).unwrap();
    assert!(r.metrics.max_abs_e_last5[0] > 0.5, "{:?}", r.metrics.max_abs_e_last5);
}

/// Batches give the same bits whatever the thread count, and repeated runs too.
#[test]
fn batches_are_bit_identical_across_thread_counts() {
    let exps: Vec<_> = ["2a", "2b", "3b", "3c"].iter().map(|id| paper(id, &["sim.horizon=5.0"]).build().unwrap()).collect();
    let one = nnadapt_sim::batch::run_many_with_threads(&exps, true, Some(1)).unwrap();
    let two = nnadapt_sim::batch::run_many_with_threads(&exps, true, Some(2)).unwrap();
    let again = nnadapt_sim::batch::run_many_with_threads(&exps, true, Some(2)).unwrap();
    for ((a, b), c) in one.iter().zip(&two).zip(&again) {
        let (a, b, c) = (a.as_ref().unwrap(), b.as_ref().unwrap(), c.as_ref().unwrap());
        assert_eq!(a.trace, b.trace);
        assert_eq!(b.trace, c.trace);
        assert_eq!(a.metrics, b.metrics);
    }
}

/// What a run learned can start the next: the second run begins at the first's final
/// weights (its first |θ| sample equals the first run's last), and a wrong length is refused.
#[test]
fn a_run_starts_from_a_saved_state() {
    let exp = paper("3b", &["sim.horizon=5.0"]).build().unwrap();
    let first = run(&exp, true).unwrap();
    let mut next = exp.clone();
    next.set_initial_state(first.final_state.clone()).unwrap();
    let second = run(&next, true).unwrap();
    let (a, b) = (first.trace.unwrap(), second.trace.unwrap());
    let (fa, fb) = (col(&a, "theta_f_norm1"), col(&b, "theta_f_norm1"));
    assert_eq!(fb[0], fa[fa.len() - 1]);
    assert_ne!(fb[0], fa[0]);
    let err = next.set_initial_state(vec![0.0; 3]).unwrap_err();
    assert_eq!(err.to_string(), "state: expected 72 values, got 3");
}

/// The passive arm (no torque, no friction) conserves ½q̇ᵀMq̇ + V under the
/// simulator's RK4 at h = 1e-4 s over 10 s: relative drift < 1e-8 (RK4's
/// energy error is O(h⁴) per unit time; measured ≈ 1e-11).
#[test]
fn passive_arm_conserves_energy_under_rk4() {
    use nnadapt_core::plant::{Plant, TwoLinkArm, TwoLinkPlant};
    let plant = TwoLinkPlant::build(TwoLinkArm::default(), vec![]).unwrap();
    let mut data = plant.make_data();
    let mut x = [0.5, -0.5, 2.0, 1.0];
    let e0 = plant.energy(&mut data, &x[..2], &x[2..]);
    let mut rk = nnadapt_sim::rk4::Rk4::new(4);
    let mut drift: f64 = 0.0;
    for k in 0..100_000 {
        rk.step(&mut x, k as f64 * 1e-4, 1e-4, false, |t, x, dx| {
            let (q, qd) = x.split_at(2);
            let (dq, dqd) = dx.split_at_mut(2);
            dq.copy_from_slice(qd);
            if plant.forward_dynamics(&mut data, t, q, qd, &[0.0, 0.0], dqd) { Ok(()) } else { Err(()) }
        })
        .unwrap();
        drift = drift.max(((plant.energy(&mut data, &x[..2], &x[2..]) - e0) / e0).abs());
    }
    assert!(drift < 1e-8, "relative energy drift {drift:e}");
}

/// A reference that is not finite is named as such, not as the state (q̈_r = −a ω² sin ωt overflows here).
#[test]
fn a_non_finite_reference_is_named() {
    let sc = nnadapt_sim::Scenario::from_toml(
        "[reference]\nkind = \"sines\"\namplitude = [[1e300], [0.0]]\nfrequency = [[1e10], [1.0]]\n[sim]\nhorizon = 1.0",
        &[],
        "r",
    )
    .unwrap();
    let err = run(&sc.build().unwrap(), false).unwrap_err();
    assert_eq!(err.signal, "qd_ref1", "{err}");
    assert!(err.reason.contains("the reference is not defined here"), "{err}");
}
