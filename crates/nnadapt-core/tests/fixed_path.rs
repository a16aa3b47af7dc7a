//! The fixed-size storage path (`control::fixed`, the fixed-size continuous
//! loop behind `sim::run`) does the dynamic path's arithmetic operation for
//! operation, so the two must agree to the last bit: traces, metrics, errors.

use nnadapt_core::control::{self, fixed::FixedController};
use nnadapt_core::scenario::Scenario;
use nnadapt_core::sim::{run, run_dynamic, Experiment};

fn paper(id: &str, sets: &[&str]) -> Experiment {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml(&text, &sets, id).unwrap().build().unwrap()
}

fn assert_same_run(exp: &Experiment, what: &str) {
    let a = run(exp, true).unwrap();
    let b = run_dynamic(exp, true).unwrap();
    let (ta, tb) = (a.trace.unwrap(), b.trace.unwrap());
    assert_eq!(ta.columns, tb.columns);
    assert_eq!(ta.data.len(), tb.data.len(), "{what}");
    let worst = ta.data.iter().zip(&tb.data).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
    assert_eq!(worst, 0, "{what}: {worst} trace values differ between the fixed and dynamic paths");
    assert_eq!(a.metrics, b.metrics, "{what}");
}

/// Every paper experiment (horizon cut to 6 s, so the payload event of 2c
/// and 3c at 4 s is inside) under every projection reading.
#[test]
fn paper_experiments_are_bit_identical_on_both_paths() {
    for id in ["2a", "2b", "2c", "3a", "3b", "3c"] {
        for projection in ["per_joint", "stacked", "box"] {
            let exp = paper(id, &["sim.horizon=6.0", &format!("controller.projection=\"{projection}\"")]);
            assert_eq!(exp.controller.uniform_sizes(), Some((2, 27, 9)));
            assert_same_run(&exp, &format!("{id}/{projection}"));
        }
    }
}

/// Other instantiated shapes: two inputs per f network, other centre counts,
/// plain Gaussians, and weights pushed onto their bounds.
#[test]
fn other_shapes_are_bit_identical_on_both_paths() {
    let cases: [&[&str]; 4] = [
        &["controller.rbf.position.centres=2", "controller.rbf.velocity.centres=2"],
        &["controller.f_inputs=[[\"q1\", \"qd1\"], [\"q2\", \"qd2\"]]", "controller.g_inputs=[[\"q1\", \"q2\"], [\"q1\", \"q2\"]]"],
        &["controller.rbf.normalized=false"],
        &["controller.gamma_f=50.0", "controller.gamma_g=5.0", "controller.f_max=2.0"],
    ];
    for sets in cases {
        let mut all = vec!["sim.horizon=3.0"];
        all.extend_from_slice(sets);
        let exp = paper("3b", &all);
        match (run(&exp, true), run_dynamic(&exp, true)) {
            (Ok(_), Ok(_)) => assert_same_run(&exp, &format!("{sets:?}")),
            (Err(a), Err(b)) => assert_eq!(a, b, "{sets:?}"),
            (a, b) => panic!("{sets:?}: one path failed, the other did not: {:?} / {:?}", a.err(), b.err()),
        }
    }
}

/// The fixed-size path evaluates uniform grids (every input with the same
/// number of centres, the paper's networks) with its own kernel, anything
/// else of an instantiated shape through the bank: both match the dynamic path.
#[test]
fn grid_kernel_and_bank_fallback_are_both_bit_identical() {
    use nnadapt_core::control::fixed::Scratch;
    let grid = paper("3b", &["sim.horizon=3.0"]);
    assert!(Scratch::<2>::new(&grid.controller).uses_grid());
    // f_i over (q_i, q̇_i) with 3 × 9 centres: the paper's sizes (27, 9), not a uniform grid.
    let mixed = paper("3b", &["sim.horizon=3.0", "controller.f_inputs=[[\"q1\", \"qd1\"], [\"q2\", \"qd2\"]]", "controller.rbf.velocity.centres=9"]);
    assert_eq!(mixed.controller.uniform_sizes(), Some((2, 27, 9)));
    assert!(!Scratch::<2>::new(&mixed.controller).uses_grid());
    assert_same_run(&grid, "grid kernel");
    assert_same_run(&mixed, "bank fallback");
}

/// A failing run stops at the same time with the same message on both paths.
#[test]
fn failures_are_identical_on_both_paths() {
    let exp = paper("2a", &["initial.qd=[1e200, 0.0]"]);
    assert_eq!(run(&exp, false).unwrap_err(), run_dynamic(&exp, false).unwrap_err());
}

/// The fixed-size digital controller equals `control::step` bit for bit,
/// under every projection reading, with the weights driven onto their bounds.
#[test]
fn fixed_controller_step_equals_dynamic_step() {
    for projection in ["per_joint", "stacked", "box"] {
        let exp = paper("3b", &[&format!("controller.projection=\"{projection}\""), "controller.gamma_f=200.0", "controller.gamma_g=20.0", "controller.f_max=3.0"]);
        let m = &exp.controller;
        let mut d = m.make_data();
        let mut fc = FixedController::<2, 27, 9>::new(m).unwrap();
        for k in 0..20_000 {
            let t = k as f64 * 1e-3;
            let (s, c) = (0.7 * t).sin_cos();
            let (q, qd) = ([1.5 * s, -1.2 * c], [2.0 * c, 1.5 * s]);
            let (qr, qdr, qddr) = ([s, c], [c, -s], [-s, -c]);
            let a = control::step(m, &mut d, &q, &qd, &qr, &qdr, &qddr, 1e-3);
            let b = fc.step(&q, &qd, &qr, &qdr, &qddr, 1e-3);
            assert_eq!(a, b);
            assert_eq!(d.out.tau.as_slice(), fc.out.tau.as_slice(), "{projection}, step {k}");
            assert_eq!(d.theta_f.as_slice(), fc.theta.f.as_flattened(), "{projection}, step {k}");
            assert_eq!(d.theta_g.as_slice(), fc.theta.g.as_flattened(), "{projection}, step {k}");
        }
        // The bound f_max = 3 was reached, so the projections were exercised.
        let norm = control::projection::norm;
        let reached = match projection {
            "per_joint" => norm(&d.theta_f[..27]).max(norm(&d.theta_f[27..])) > 0.999 * 3.0,
            "stacked" => norm(&d.theta_f) > 0.999 * 3.0,
            _ => d.theta_f.iter().any(|t| t.abs() >= 0.999 * 3.0),
        };
        assert!(reached, "{projection}: the weights never reached f_max");
    }
}

#[test]
fn fixed_controller_refuses_another_shape() {
    let exp = paper("3b", &[]);
    let err = FixedController::<2, 9, 9>::new(&exp.controller).unwrap_err();
    assert!(err.to_string().contains("(2, 27, 9)"), "{err}");
}
