//! criterion benchmarks of the hot paths, on the paper's configuration (3a/3b),
//! and every controller kind's step and whole run.
//! Run: `cargo bench -p nnadapt-sim --bench core`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nnadapt_core::control::{self, Controller, RefSample};
use nnadapt_core::plant::Plant;
use nnadapt_sim::closed_loop::ClosedLoop;
use nnadapt_sim::{with_controller, with_setup, AnyController, Experiment, Scenario};

const KINDS: [&str; 5] = ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn"];
// operational_space is a task-space baseline for chains; its figures are in chain_timing (docs/performance.md).

fn paper(id: &str, kind: &str, sets: &[&str]) -> Experiment {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let mut sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    if kind != "nn_adaptive" {
        sets.insert(0, format!("controller={{kind = \"{kind}\"}}"));
    }
    Scenario::from_toml(&text, &sets, id).unwrap().build().unwrap()
}

/// `sample()` + `advance()` of one closed loop, restarted every `every` periods to stay on the run's trajectory.
fn bench_loop(c: &mut Criterion, name: &str, exp: &Experiment, every: usize) {
    with_setup!(exp, |setup| {
        let mut lp = ClosedLoop::new(setup);
        let mut n = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                if n == every {
                    lp = ClosedLoop::new(setup);
                    n = 0;
                }
                lp.sample().unwrap();
                lp.advance().unwrap();
                n += 1;
            })
        });
    });
}

fn benches(c: &mut Criterion) {
    let exp = paper("3b", "nn_adaptive", &[]);
    let AnyController::NnAdaptive(nn) = &exp.controller else { unreachable!() };
    let x = [0.3, -0.2, 0.5, -1.1];

    // All four networks of the two-link design (2 × 27 + 2 × 9 basis functions).
    let bank = nn.bank();
    let mut ws = bank.make_workspace();
    let mut phi = vec![0.0; 27];
    c.bench_function("rbf/paper_bank_all_four_networks", |b| {
        b.iter(|| {
            bank.eval_factors(black_box(&x), &mut ws);
            for k in 0..bank.len() {
                bank.eval_net(k, &ws, &mut phi[..bank.size(k)]);
            }
            black_box(phi[0])
        })
    });

    // The real-time step of every controller kind (u, rate, Euler update, put-back).
    for kind in KINDS {
        let exp = paper("3b", kind, &[]);
        with_controller!(&exp.controller, |ctl| {
            let mut d = ctl.make_data();
            let mut state = vec![0.0; ctl.state_len()];
            let mut rate = state.clone();
            ctl.initial_state(&mut state);
            let mut u = [0.0; 2];
            let r = RefSample { q: &[0.1, 0.2], qd: &[0.0, 0.1], qdd: &[0.0, 0.0] };
            c.bench_function(&format!("controller/step_{kind}"), |b| {
                b.iter(|| black_box(control::step(ctl, &mut d, 0.0, black_box(&[0.3, -0.2]), black_box(&[0.5, -1.1]), r, &mut state, &mut rate, 1e-3, &mut u)))
            });
        });
    }

    let nnadapt_sim::experiment::AnyPlant::TwoLink(plant, _) = &exp.plant else { unreachable!("3b is the two-link arm") };
    let mut pdata = plant.make_data();
    let mut qdd = [0.0; 2];
    c.bench_function("plant/two_link_forward_dynamics_3b_terms", |b| {
        b.iter(|| plant.forward_dynamics(&mut pdata, 0.1, black_box(&[0.3, -0.2]), black_box(&[0.5, -1.1]), &[1.0, 2.0], &mut qdd))
    });

    bench_loop(c, "loop/continuous_rk4_step_3a", &paper("3a", "nn_adaptive", &[]), 30_000);
    let samp = paper("3a", "nn_adaptive", &["sim.loop=\"sampled\"", "sim.control_period=0.005"]);
    bench_loop(c, "loop/sampled_period_5ms_5_substeps_3a", &samp, 6_000);

    // Whole 40-s runs of 3a without a trace: every controller, and the sampled loop.
    let mut g = c.benchmark_group("run");
    g.sample_size(10);
    for kind in KINDS {
        let exp = paper("3a", kind, &[]);
        g.bench_function(format!("3a_40s_{kind}"), |b| b.iter(|| nnadapt_sim::run(&exp, false).unwrap()));
    }
    g.bench_function("3a_40s_sampled_5ms", |b| b.iter(|| nnadapt_sim::run(&samp, false).unwrap()));
    g.finish();
}

/// RNEA, CRBA and ABA on the bundled Panda; one control period of the Panda scenario (4 kHz) per controller.
fn chain_benches(c: &mut Criterion) {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/panda/friction.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let sc = Scenario::from_toml(&text, &[], "friction").unwrap();
    let nnadapt_core::plant::RigidModel::Chain(panda) = sc.rigid_model().unwrap() else { unreachable!("a chain") };
    let mut d = panda.make_data();
    let (q, qd, a) = ([0.1, -0.7, 0.2, -2.1, 0.3, 1.4, 0.6], [0.5, -0.3, 0.2, 0.4, -0.6, 0.3, 0.1], [1.0, -2.0, 0.5, 0.3, -1.0, 2.0, 0.7]);
    let mut out = [0.0; 7];
    let mut m = [0.0; 49];
    c.bench_function("chain/panda_rnea", |b| b.iter(|| panda.rnea(&mut d, black_box(&q), &qd, Some(&a), true, &mut out)));
    c.bench_function("chain/panda_crba", |b| b.iter(|| panda.crba(&mut d, black_box(&q), &mut m)));
    c.bench_function("chain/panda_aba", |b| b.iter(|| panda.aba(&mut d, black_box(&q), &qd, &a, &mut out)));
    let hand = panda.frame_index("panda_hand").unwrap();
    let mut jac = [0.0; 42];
    c.bench_function("chain/panda_frame_jacobian", |b| b.iter(|| black_box(panda.frame_jacobian(&mut d, black_box(&q), hand, nnadapt_core::plant::FrameAxes::WorldAligned, &mut jac))));
    c.bench_function("chain/panda_frame_acceleration_bias", |b| b.iter(|| panda.frame_acceleration_bias(&mut d, black_box(&q), &qd, hand, nnadapt_core::plant::FrameAxes::WorldAligned)));
    for kind in ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn"] {
        let sets = if kind == "nn_adaptive" { vec![] } else { vec![format!("controller={{kind = \"{kind}\"}}")] };
        let exp = Scenario::from_toml(&text, &sets, "friction").unwrap().build().unwrap();
        bench_loop(c, &format!("loop/panda_sampled_4khz_{kind}"), &exp, 4000);
    }
}

criterion_group! {
    name = core;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = benches, chain_benches
}
criterion_main!(core);
