//! Runs in SIMD lanes (`nnadapt_sim::pack`) give, lane by lane, the bits of the same runs
//! alone: metrics and final weights, with per-run payloads, event times, friction,
//! initial states and saved weights; a failing lane leaves the others' results and gets its
//! own error; batches stay bit-identical across thread counts. Packs of 4, and of 8 with the
//! `lanes8` feature (which `scripts/test.sh` turns on for these tests) on a CPU with AVX-512,
//! the only one its 8-lane loop is compiled for (`pack::lane_counts`).

use nnadapt_sim::batch::{run_many_with, run_many_with_threads};
use nnadapt_sim::{run, Experiment, Scenario};

fn paper(id: &str, sets: &[String]) -> Scenario {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    Scenario::from_toml(&text, sets, id).unwrap()
}

/// 3c with run k's own payload, change time, friction and x(0) (the Monte Carlo's draws,
/// from a fixed formula).
fn monte_carlo(n: usize, horizon: f64, extra: &[String]) -> Vec<Experiment> {
    (0..n)
        .map(|k| {
            let u = |j: usize| (((k * 7 + j * 13) % 17) as f64) / 16.0; // in [0, 1]
            let mut sets = vec![
                format!("sim.horizon={horizon}"),
                format!("events.0.value={}", 2.0 + 2.0 * u(0)),
                format!("events.0.t={}", 0.3 * horizon + 0.4 * horizon * u(1)),
                format!("uncertainty.0.coeff=[{}, {}]", 2.0 * (0.5 + u(2)), 1.2 * (0.5 + u(3))),
                format!("uncertainty.2.coeff=[{}, {}]", 0.2 * (0.5 + u(4)), 0.1 * (0.5 + u(5))),
                format!("initial.q=[{}, {}]", 0.5 + 0.2 * (u(6) - 0.5), -0.5 + 0.2 * (u(7) - 0.5)),
                format!("initial.qd=[{}, {}]", 2.0 + 0.4 * (u(8) - 0.5), 1.0),
            ];
            sets.extend(extra.iter().cloned());
            paper("3c", &sets).build().unwrap()
        })
        .collect()
}

/// `pack::run_pack` on a thread with a batch worker's stack (an unoptimised build's packed
/// loop needs more than a test thread's 2 MiB).
fn run_pack(exps: &[Experiment]) -> Option<Vec<Result<nnadapt_sim::closed_loop::RunResult, nnadapt_sim::SimError>>> {
    std::thread::scope(|s| {
        std::thread::Builder::new().stack_size(nnadapt_sim::batch::WORKER_STACK).spawn_scoped(s, || nnadapt_sim::pack::run_pack(exps)).unwrap().join().unwrap()
    })
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

type Outcome = Result<nnadapt_sim::closed_loop::RunResult, nnadapt_sim::SimError>;

/// Run k's result (or error) in a batch is `a`, its run's alone, bit for bit.
fn assert_is_run_alone(k: usize, a: &Outcome, b: &Outcome) {
    match (a, b) {
        (Ok(a), Ok(b)) => {
            assert_eq!(a.metrics, b.metrics, "run {k}: metrics");
            assert_eq!(bits(&a.final_state), bits(&b.final_state), "run {k}: final weights");
        }
        (Err(a), Err(b)) => assert_eq!(a, b, "run {k}: error"),
        (a, b) => panic!("run {k}: alone {:?}, in the batch {:?}", a.as_ref().map(|r| &r.metrics), b.as_ref().map(|r| &r.metrics)),
    }
}

/// For each lane count here (4, and 8 where `pack::lane_counts` offers it): every run of the batch (packs and
/// a remainder alone) equals its run alone, and every pack ran in lanes to its end, failed
/// runs masked (not run again one by one). The batch fills a pack of every count.
fn assert_batch_is_runs_alone(exps: &[Experiment]) {
    let alone: Vec<Outcome> = exps.iter().map(|e| run(e, false)).collect();
    for &lanes in nnadapt_sim::pack::lane_counts() {
        assert!(exps.len() >= lanes, "{} runs cannot fill a pack of {lanes}", exps.len());
        let plan = nnadapt_sim::pack::plan(exps, false, lanes);
        assert_eq!(plan.iter().filter(|r| r.len() == lanes).count(), exps.len() / lanes, "the batch is packed in {lanes}s");
        for r in plan.iter().filter(|r| r.len() == lanes) {
            let pack = run_pack(&exps[r.clone()]).unwrap_or_else(|| panic!("runs {r:?} ran in {lanes} lanes"));
            for (k, b) in r.clone().zip(&pack) {
                assert_is_run_alone(k, &alone[k], b);
            }
        }
        let batch = run_many_with(exps, false, Some(2), lanes).unwrap();
        for (k, b) in batch.iter().enumerate() {
            assert_is_run_alone(k, &alone[k], b);
        }
    }
}

#[test]
fn lanes_give_each_runs_own_bits() {
    // Past each run's payload change; 9 runs: two packs of four or one of eight, and one alone.
    assert_batch_is_runs_alone(&monte_carlo(9, 6.0, &[]));
}

/// The other readings of the projection, and torque limits that bind (per-lane saturation).
#[test]
fn lanes_agree_under_other_projections_and_torque_limits() {
    for extra in [vec!["controller.projection=\"stacked\"".to_string()], vec!["controller.projection=\"box\"".to_string()], vec!["actuators.torque_limit=[12.0, 6.0]".to_string(), "actuators.check_reference=false".to_string()]] {
        assert_batch_is_runs_alone(&monte_carlo(8, 3.0, &extra));
    }
}

/// A disturbance term too (sines of time, per-run amplitude), beside 3c's friction.
#[test]
fn lanes_agree_with_a_disturbance() {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/3c.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
        + "\n[[uncertainty]]\nkind = \"disturbance\"\nconstant = [0.1, -0.2]\namplitude = [0.5, 0.3]\nfrequency = [1.5, 2.5]\nphase = [0.0, 1.0]\n";
    let exps: Vec<Experiment> = (0..8)
        .map(|k| {
            let sets = vec!["sim.horizon=3.0".to_string(), format!("uncertainty.3.amplitude=[{}, 0.3]", 0.2 + 0.3 * k as f64), format!("initial.q=[{}, -0.5]", 0.4 + 0.05 * k as f64)];
            Scenario::from_toml(&text, &sets, "3c").unwrap().build().unwrap()
        })
        .collect();
    assert_batch_is_runs_alone(&exps);
}

/// A run with a task frame (task-space metrics the pack does not carry) is never packed:
/// it and its neighbours run alone and keep their task metrics.
#[test]
fn a_task_frame_keeps_its_run_out_of_packs() {
    let mut exps = monte_carlo(4, 1.0, &[]);
    exps[1] = paper("3c", &["sim.horizon=1.0".to_string(), "metrics.frame=\"link2\"".to_string()]).build().unwrap();
    assert!(exps[1].task.is_some());
    assert!(nnadapt_sim::pack::lane_counts().iter().all(|&l| nnadapt_sim::pack::plan(&exps, false, l).iter().all(|r| r.len() == 1)));
    assert!(run_pack(&exps).is_none());
    let batch = run_many_with_threads(&exps, false, Some(1)).unwrap();
    assert!(batch[1].as_ref().unwrap().metrics.task.is_some());
}

/// Runs started from saved weights (pushed outside the constraint set, so the put-back acts
/// at t = 0) equal their runs alone.
#[test]
fn lanes_agree_from_saved_weights() {
    let mut exps = monte_carlo(8, 2.0, &[]);
    for (k, e) in exps.iter_mut().enumerate() {
        let n = e.state_len();
        let state: Vec<f64> = (0..n).map(|j| if j < n / 2 { 3.0 * (((j + k) % 5) as f64 - 2.0) } else { 0.4 + 0.05 * k as f64 }).collect();
        e.set_initial_state(state).unwrap();
    }
    assert_batch_is_runs_alone(&exps);
}

/// Diverging runs in a pack: each reports its own error (time, signal), the others their own
/// results.
#[test]
fn a_failing_lane_is_reported_and_the_others_go_on() {
    let mut exps = monte_carlo(8, 2.0, &[]);
    exps[2] = paper("3c", &["sim.horizon=2.0".to_string(), "initial.qd=[1e200, 0.0]".to_string()]).build().unwrap();
    exps[6] = paper("3c", &["sim.horizon=2.0".to_string(), "events.0.t=0.5".to_string(), "events.0.value=1e12".to_string(), "sim.check_plausibility=false".to_string()]).build().unwrap();
    let batch = run_many_with_threads(&exps, false, Some(1)).unwrap();
    assert!(batch[2].is_err() && batch[6].is_err() && batch.iter().filter(|r| r.is_ok()).count() == 6);
    assert_batch_is_runs_alone(&exps);
}

/// Runs that fail at different times, the first lane among them (so the masked lanes follow
/// another): one at its first sample, one inside an RK4 step after its own payload change;
/// the live ones go on to the end.
#[test]
fn lanes_that_fail_at_different_times_are_masked_one_after_another() {
    let mut exps = monte_carlo(8, 3.0, &[]);
    exps[0] = paper("3c", &["sim.horizon=3.0".to_string(), "initial.qd=[1e200, 0.0]".to_string()]).build().unwrap();
    exps[3] = paper("3c", &["sim.horizon=3.0".to_string(), "events.0.t=1.0".to_string(), "events.0.value=1e12".to_string(), "sim.check_plausibility=false".to_string()]).build().unwrap();
    let alone: Vec<_> = exps.iter().map(|e| run(e, false)).collect();
    let (t0, t3) = (alone[0].as_ref().unwrap_err().time, alone[3].as_ref().unwrap_err().time);
    assert!(t0 == 0.0 && t3 > 1.0 && ((t3 / 1e-3) - (t3 / 1e-3).round()).abs() > 0.25, "one fails at t = 0, the other inside a step after 1 s: {t0}, {t3}");
    assert!(alone[1].is_ok() && alone[2].is_ok());
    assert_batch_is_runs_alone(&exps);
}

/// Every run of a pack failing: an error per run, each its run's.
#[test]
fn a_pack_whose_every_run_fails_gives_every_error() {
    let exps: Vec<Experiment> = (0..8).map(|k| paper("3c", &["sim.horizon=2.0".to_string(), format!("initial.qd=[{:e}, 0.0]", 1e200 * (k + 1) as f64)]).build().unwrap()).collect();
    assert!(exps.iter().all(|e| run(e, false).is_err()));
    assert_batch_is_runs_alone(&exps);
}

/// The same bits with one thread, two, and again, in packs of four and (where `lane_counts` offers it) of eight.
#[test]
fn packed_batches_are_bit_identical_across_thread_counts() {
    let exps = monte_carlo(8, 2.0, &[]);
    let counts = [(Some(1), 4), (Some(2), 4), (Some(2), 4), (Some(1), 8), (Some(2), 8)];
    let runs: Vec<_> = counts.into_iter().filter(|(_, l)| nnadapt_sim::pack::lane_counts().contains(l)).map(|(t, l)| run_many_with(&exps, false, t, l).unwrap()).collect();
    for k in 0..exps.len() {
        let m: Vec<_> = runs.iter().map(|r| r[k].as_ref().unwrap()).collect();
        assert!(m.windows(2).all(|w| w[0].metrics == w[1].metrics && bits(&w[0].final_state) == bits(&w[1].final_state)), "run {k}");
    }
}

/// The Panda (a 7-joint chain from its URDF) in lanes: each run its own payload (mass, time),
/// friction and x(0); the articulated-body algorithm on N runs at once gives each its bits.
fn panda(n: usize, extra: &[&str]) -> Vec<Experiment> {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/panda/payload.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    (0..n)
        .map(|k| {
            let u = |j: usize| (((k * 7 + j * 13) % 17) as f64) / 16.0;
            let mut sets = vec![
                // Short: the debug build's articulated-body algorithm is slow, and 0.1 s holds each run's event.
                "sim.horizon=0.1".to_string(),
                format!("events.0.t={}", 0.02 + 0.06 * u(0)),
                format!("events.0.mass={}", 1.0 + 3.0 * u(1)),
                format!("uncertainty.0.coeff=[{}, 0.5, 0.5, 0.5, 0.2, 0.2, {}]", 0.2 + u(2), 0.1 + 0.2 * u(3)),
                format!("initial.q=[{}, -0.785, 0.0, -2.356, {}, 1.571, 0.785]", 0.1 * (u(4) - 0.5), 0.2 * (u(5) - 0.5)),
            ];
            sets.extend(extra.iter().map(|s| s.to_string()));
            Scenario::from_toml(&text, &sets, "panda").unwrap().build().unwrap()
        })
        .collect()
}

#[test]
fn chains_in_lanes_give_each_runs_own_bits() {
    // The continuous loop, and the scenario's own: the sampled loop at 4 kHz.
    assert_batch_is_runs_alone(&panda(9, &["sim.loop=\"continuous\""]));
    // Eight: two packs of four, or one of eight. A run that diverges among them: masked, its
    // error its own.
    let mut exps = panda(8, &[]);
    exps[2] = panda(1, &["initial.qd=[1e200, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"]).remove(0);
    assert!(run(&exps[2], false).is_err());
    assert_batch_is_runs_alone(&exps);
}

/// The sampled loop (a digital controller, the plant in RK4 substeps) on the paper's arm, with
/// a run that diverges: the Euler step and the put-back in lanes, and a failed lane masked.
#[test]
fn the_sampled_loop_in_lanes_gives_each_runs_own_bits() {
    let sampled = ["sim.loop=\"sampled\"".to_string(), "sim.control_period=0.005".to_string()];
    let mut exps = monte_carlo(8, 3.0, &sampled);
    assert_batch_is_runs_alone(&exps);
    let mut sets = vec!["sim.horizon=3.0".to_string(), "initial.qd=[1e200, 0.0]".to_string()];
    sets.extend(sampled.iter().cloned());
    exps[1] = paper("3c", &sets).build().unwrap();
    assert!(run(&exps[1], false).is_err());
    assert_batch_is_runs_alone(&exps);
}

/// The sampled loop with a run failing inside a period's RK4 substeps while another run's
/// payload changes at a substep of that same period: the period run again after the masking
/// gives that run its event at its own time (the event the failed attempt applied is undone).
#[test]
fn a_failed_period_keeps_the_other_runs_substep_events() {
    let sampled = ["sim.loop=\"sampled\"".to_string(), "sim.control_period=0.005".to_string(), "sim.horizon=2.5".to_string()];
    let with = |extra: &[&str]| {
        let mut sets = sampled.to_vec();
        sets.extend(extra.iter().map(|s| s.to_string()));
        paper("3c", &sets).build().unwrap()
    };
    let exps = vec![
        with(&["events.0.t=1.702", "events.0.value=3.0"]),
        with(&["events.0.t=1.0", "events.0.value=1e12", "sim.check_plausibility=false"]),
        with(&["events.0.t=1.5", "events.0.value=2.0"]),
        with(&["events.0.t=2.0", "events.0.value=2.5"]),
        with(&["events.0.t=1.701", "events.0.value=2.2"]),
        with(&["events.0.t=0.9", "events.0.value=3.5"]),
        with(&["events.0.t=1.2", "events.0.value=2.8"]),
        with(&["events.0.t=2.2", "events.0.value=3.1"]),
    ];
    let t = run(&exps[1], false).unwrap_err().time;
    assert!(t > 1.7 && t < 1.705, "run 1 fails in the period of run 0's event (1.700 to 1.705 s): {t}");
    assert_batch_is_runs_alone(&exps);
}

/// Sensors or actuators (each run's own noise stream and delay line) keep a run out of packs.
#[test]
fn sensors_keep_their_runs_out_of_packs() {
    let sets = ["sim.loop=\"sampled\"".to_string(), "sim.control_period=0.005".to_string(), "sensors.position_noise=1e-4".to_string()];
    let exps = monte_carlo(8, 0.5, &sets);
    assert!(exps[0].sim.sensors.is_some());
    assert!(nnadapt_sim::pack::lane_counts().iter().all(|&l| nnadapt_sim::pack::plan(&exps, false, l).iter().all(|r| r.len() == 1)));
}
