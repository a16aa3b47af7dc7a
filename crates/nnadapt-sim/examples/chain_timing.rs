//! Chain dynamics and the closed loop on a Panda: ns per RNEA, CRBA, ABA
//! call; ABA on random serial chains of 2 … 32 bodies (linear in n); one
//! sampled-loop control period of the Panda scenario for every controller,
//! with allocations counted by a global allocator. Printed by benches/arms.py.
//! `cargo run --release -p nnadapt-sim --example chain_timing`
use std::hint::black_box;

use nnadapt_core::control::Controller;
use nnadapt_core::plant::{ChainDescription, ChainModel, ChainOptions, FrameAxes, JointKind, LinkDescription, Plant};
use nnadapt_sim::closed_loop::ClosedLoop;
use nnadapt_sim::experiment::Setup;
use nnadapt_sim::{with_setup, Scenario};

#[path = "common/counting.rs"]
mod counting;
#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

/// Best of 5 rounds of n/5 calls: ns per call, and allocations over all calls. (`f`, a closure
/// in a multiversioned caller, is compiled with that caller's instruction set.)
#[inline(always)]
fn time(n: usize, mut f: impl FnMut(usize)) -> (f64, usize) {
    for k in 0..n / 10 {
        f(k);
    }
    let a0 = counting::allocs();
    let mut best = f64::INFINITY;
    for round in 0..5 {
        let t0 = std::time::Instant::now();
        for k in round * n / 5..(round + 1) * n / 5 {
            f(k);
        }
        best = best.min(t0.elapsed().as_secs_f64() / (n / 5) as f64 * 1e9);
    }
    (best, counting::allocs() - a0)
}

fn serial_chain(n: usize) -> ChainDescription {
    let mut links = vec![LinkDescription { name: "base".into(), parent: String::new(), joint: String::new(), kind: JointKind::Fixed, axis: [0.0, 0.0, 1.0], xyz: [0.0; 3], rpy: [0.0; 3], mass: 0.0, com: [0.0; 3], inertia: [0.0; 6], ..Default::default() }];
    for k in 0..n {
        let axis = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]][k % 3];
        links.push(LinkDescription {
            name: format!("l{k}"),
            parent: links[k].name.clone(),
            joint: format!("j{k}"),
            kind: JointKind::Revolute,
            axis,
            xyz: [0.0, 0.0, 0.2],
            rpy: [0.1, 0.0, 0.0],
            mass: 1.0,
            com: [0.0, 0.0, 0.1],
            inertia: [0.01, 0.0, 0.0, 0.01, 0.0, 0.005],
            ..Default::default()
        });
    }
    ChainDescription { links }
}

/// One control period (`sample` + `advance`), restarted every 4000 periods (1 s at 4 kHz) to stay on
/// the scenario's trajectory: ns per period and allocations (the restarts included).
fn period_ns(exp: &nnadapt_sim::Experiment) -> (f64, usize) {
    with_setup!(exp, |s| periods_ns(s))
}

/// [`period_ns`] for one plant and controller, compiled the way a run's loop is
/// (`closed_loop::run_setup`'s AVX2/FMA copy, chosen at run time), so the period is timed as
/// runs execute it: in a baseline-compiled loop each fused multiply-add would be a call.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn periods_ns<P: Plant, C: Controller>(s: Setup<'_, P, C>) -> (f64, usize) {
    let mut lp = ClosedLoop::new(s);
    let mut k = 0usize;
    time(200_000, |_| {
        if k == 4000 {
            lp = ClosedLoop::new(s);
            k = 0;
        }
        lp.sample().unwrap();
        lp.advance().unwrap();
        k += 1;
    })
}

fn main() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/panda/");
    let text = std::fs::read_to_string(format!("{root}friction.toml")).unwrap();
    let sc = Scenario::from_toml(&text, &[], "friction").unwrap();
    let nnadapt_core::plant::RigidModel::Chain(panda) = sc.rigid_model().unwrap() else { unreachable!() };
    let mut d = panda.make_data();
    let n = panda.nq();
    // States along a sweep of the workspace (made before timing).
    let states: Vec<[Vec<f64>; 3]> = (0..1000)
        .map(|k| {
            let s = k as f64 * 0.01;
            [(0..n).map(|i| (s + i as f64).sin()).collect(), (0..n).map(|i| (2.0 * s + i as f64).cos()).collect(), (0..n).map(|i| (3.0 * s - i as f64).sin()).collect()]
        })
        .collect();
    let mut out = vec![0.0; n];
    let mut m = vec![0.0; n * n];
    let calls = 2_000_000;
    let (rnea, a1) = time(calls, |k| {
        let [q, qd, qdd] = &states[k % 1000];
        panda.rnea(&mut d, black_box(q), qd, Some(qdd), true, &mut out);
    });
    let (crba, a2) = time(calls, |k| panda.crba(&mut d, black_box(&states[k % 1000][0]), &mut m));
    let (aba, a3) = time(calls, |k| {
        let [q, qd, tau] = &states[k % 1000];
        black_box(panda.aba(&mut d, black_box(q), qd, tau, &mut out));
    });
    println!("panda_rnea_ns {rnea:.1} allocs {a1}");
    println!("panda_crba_ns {crba:.1} allocs {a2}");
    println!("panda_aba_ns {aba:.1} allocs {a3}");
    // Frame kinematics of the hand (docs/method.md §9.1).
    let hand = panda.frame_index("panda_hand").unwrap();
    let mut jac = vec![0.0; 6 * n];
    let (fk, a4) = time(calls, |k| {
        panda.forward_kinematics(&mut d, black_box(&states[k % 1000][0]));
        black_box(panda.frame_pose(&d, hand));
    });
    let (jn, a5) = time(calls, |k| {
        black_box(panda.frame_jacobian(&mut d, black_box(&states[k % 1000][0]), hand, FrameAxes::WorldAligned, &mut jac));
    });
    let (jd, a6) = time(calls, |k| {
        let [q, qd, _] = &states[k % 1000];
        black_box(panda.frame_acceleration_bias(&mut d, black_box(q), qd, hand, FrameAxes::WorldAligned));
    });
    println!("panda_frame_pose_ns {fk:.1} allocs {a4}");
    println!("panda_frame_jacobian_ns {jn:.1} allocs {a5}");
    println!("panda_frame_acceleration_bias_ns {jd:.1} allocs {a6}");
    for links in [2usize, 4, 8, 16, 32] {
        let c = ChainModel::build(&serial_chain(links), &ChainOptions { gravity: [0.0, 0.0, -9.81], ..Default::default() }).unwrap();
        let mut d = c.make_data();
        let (q, tau) = (vec![0.3; links], vec![0.1; links]);
        let mut qdd = vec![0.0; links];
        let (ns, _) = time(1_000_000, |_| {
            black_box(c.aba(&mut d, black_box(&q), &q, &tau, &mut qdd));
        });
        println!("chain_aba_ns n={links} {ns:.1} per_body {:.1}", ns / links as f64);
    }
    // One control period of the Panda scenario (4 kHz sampled loop, 1 RK4 substep), per controller.
    for kind in ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn"] {
        let sets = if kind == "nn_adaptive" { vec![] } else { vec![format!("controller={{kind = \"{kind}\"}}")] };
        let exp = Scenario::from_toml(&text, &sets, "friction").unwrap().build().unwrap();
        let (ns, allocs) = period_ns(&exp);
        // The restarts allocate (a new loop each second); count only steady-state periods.
        println!("panda_period_ns {kind} {ns:.0} allocs_incl_restarts {allocs}");
    }
    // The cartesian reference (scenarios/panda/circle.toml): the build (its inverse kinematics at 1 ms)
    // spread over the run's control periods, and then one control period per controller.
    let circle = std::fs::read_to_string(format!("{root}circle.toml")).unwrap();
    for kind in ["nn_adaptive", "computed_torque", "operational_space"] {
        let sets = if kind == "nn_adaptive" { vec![] } else { vec![format!("controller={{kind = \"{kind}\"}}")] };
        let sc = Scenario::from_toml(&circle, &sets, "circle").unwrap();
        let t0 = std::time::Instant::now();
        let exp = sc.build().unwrap();
        let build = t0.elapsed().as_secs_f64();
        let periods = exp.sim.nperiods() as f64;
        if kind == "nn_adaptive" {
            println!("panda_circle_build_ns_per_period {:.0} (the scenario's build with its inverse kinematics, {build:.3} s, over its {periods} control periods)", build / periods * 1e9);
        }
        let (ns, _) = period_ns(&exp);
        println!("panda_circle_period_ns {kind} {ns:.0}");
    }
}
