//! criterion benchmarks of the hot paths, on the paper's configuration (3a/3b).
//! Run: `cargo bench -p nnadapt-core --bench core`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nnadapt_core::plant::forward_dynamics;
use nnadapt_core::scenario::Scenario;
use nnadapt_core::sim::{ClosedLoop, Experiment};

fn paper(id: &str, sets: &[&str]) -> Experiment {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml(&text, &sets, id).unwrap().build().unwrap()
}

fn benches(c: &mut Criterion) {
    let exp = paper("3b", &[]);
    let ctrl = &exp.controller;
    let x = [0.3, -0.2, 0.5, -1.1];

    // All four networks of the two-link design (2 × 27 + 2 × 9 basis functions).
    let bank = ctrl.bank();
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
    c.bench_function("rbf/one_f_network_27", |b| {
        b.iter(|| {
            bank.eval_factors(black_box(&x), &mut ws);
            bank.eval_net(0, &ws, &mut phi);
            black_box(phi[0])
        })
    });

    let mut d = ctrl.make_data();
    c.bench_function("controller/step_paper_2_joints", |b| {
        b.iter(|| {
            let s = nnadapt_core::control::step(
                ctrl,
                &mut d,
                black_box(&[0.3, -0.2]),
                black_box(&[0.5, -1.1]),
                &[0.1, 0.2],
                &[0.0, 0.1],
                &[0.0, 0.0],
                1e-3,
            );
            black_box(s)
        })
    });

    let mut fc = nnadapt_core::control::fixed::FixedController::<2, 27, 9>::new(ctrl).unwrap();
    c.bench_function("controller/fixed_compute_paper_2_joints", |b| {
        b.iter(|| black_box(fc.compute(black_box(&[0.3, -0.2]), black_box(&[0.5, -1.1]), &[0.1, 0.2], &[0.0, 0.1], &[0.0, 0.0])))
    });
    c.bench_function("controller/fixed_step_paper_2_joints", |b| {
        b.iter(|| black_box(fc.step(black_box(&[0.3, -0.2]), black_box(&[0.5, -1.1]), &[0.1, 0.2], &[0.0, 0.1], &[0.0, 0.0], 1e-3)))
    });

    let mut pdata = exp.plant.make_data();
    let mut qdd = [0.0; 2];
    c.bench_function("plant/two_link_forward_dynamics_3b_terms", |b| {
        b.iter(|| forward_dynamics(&exp.plant, &mut pdata, 0.1, black_box(&[0.3, -0.2]), black_box(&[0.5, -1.1]), &[1.0, 2.0], &mut qdd))
    });

    let cont = paper("3a", &[]);
    let mut lp = ClosedLoop::new(&cont);
    let mut n = 0;
    c.bench_function("loop/continuous_rk4_step_3a", |b| {
        b.iter(|| {
            if n == 30_000 {
                lp = ClosedLoop::new(&cont); // stay on the paper's trajectory
                n = 0;
            }
            lp.sample().unwrap();
            lp.advance().unwrap();
            n += 1;
        })
    });

    // Whole 40-s runs of 3a without a trace: both storage paths, and the sampled loop.
    let samp = paper("3a", &["sim.loop=\"sampled\"", "sim.control_period=0.005"]);
    let mut g = c.benchmark_group("run");
    g.sample_size(10);
    g.bench_function("3a_40s_fixed_size_path", |b| b.iter(|| nnadapt_core::sim::run(&cont, false).unwrap()));
    g.bench_function("3a_40s_dynamic_path", |b| b.iter(|| nnadapt_core::sim::run_dynamic(&cont, false).unwrap()));
    g.bench_function("3a_40s_sampled_5ms", |b| b.iter(|| nnadapt_core::sim::run(&samp, false).unwrap()));
    g.finish();

    let mut lp = ClosedLoop::new(&samp);
    let mut n = 0;
    c.bench_function("loop/sampled_period_5ms_5_substeps_3a", |b| {
        b.iter(|| {
            if n == 6_000 {
                lp = ClosedLoop::new(&samp);
                n = 0;
            }
            lp.sample().unwrap();
            lp.advance().unwrap();
            n += 1;
        })
    });
}

criterion_group! {
    name = core;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = benches
}
criterion_main!(core);
