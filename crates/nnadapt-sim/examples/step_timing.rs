//! The controller step of every kind on 3b's tracking motion: time per call
//! and allocations (counted by a global allocator), for `Controller::compute`
//! (u and the state's rate) and for `control::step` (with the Euler update
//! and put-back: the real-time form). Printed by benches/e2e.py.
//! `cargo run --release -p nnadapt-sim --example step_timing`

use nnadapt_core::control::{self, Controller, RefSample};
use nnadapt_sim::{with_controller, Scenario};

#[path = "common/counting.rs"]
mod counting;
#[global_allocator]
static GLOBAL: counting::Counting = counting::Counting;

/// Inputs of one step: q, q̇, q_r, q̇_r, q̈_r along a 40-s tracking motion (made before timing).
type Input = [[f64; 2]; 5];

/// ns per step (the best of 5 rounds of n/5 steps, against a shared machine's
/// noise) and allocations over all `n` steps of `step` cycling through `inputs`.
fn time(inputs: &[Input], n: usize, mut step: impl FnMut(&Input)) -> (f64, usize) {
    for x in inputs.iter().take(10_000) {
        step(x);
    }
    let a0 = counting::allocs();
    let mut best = f64::INFINITY;
    for round in 0..5 {
        let t0 = std::time::Instant::now();
        for k in round * n / 5..(round + 1) * n / 5 {
            step(&inputs[k % inputs.len()]);
        }
        best = best.min(t0.elapsed().as_secs_f64() / (n / 5) as f64 * 1e9);
    }
    (best, counting::allocs() - a0)
}

fn main() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3b.toml")).unwrap();
    // The inputs of 40 s of 3b's reference with the state near it.
    let inputs: Vec<Input> = (0..40_000)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let (s1, c1, s2, c2) = (t.sin(), t.cos(), (2.0 * t).sin(), (2.0 * t).cos());
            let qr = [s1 + s2, c1 + c2];
            let qdr = [c1 + 2.0 * c2, -s1 - 2.0 * s2];
            let qddr = [-s1 - 4.0 * s2, -c1 - 4.0 * c2];
            [[qr[0] - 0.05 * c1, qr[1] + 0.04 * s1], [qdr[0] + 0.1 * s2, qdr[1] - 0.1 * c2], qr, qdr, qddr]
        })
        .collect();
    let n = 1_000_000;
    println!("controller step on 3b's motion (best of 5 rounds of {} calls):", n / 5);
    for kind in ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn"] {
        let sets = if kind == "nn_adaptive" { vec![] } else { vec![format!("controller={{kind = \"{kind}\"}}")] };
        let exp = Scenario::from_toml(&text, &sets, "3b").unwrap().build().unwrap();
        with_controller!(&exp.controller, |c| {
            let mut d = c.make_data();
            let mut state = vec![0.0; c.state_len()];
            let mut rate = vec![0.0; c.state_len()];
            c.initial_state(&mut state);
            let mut u = [0.0; 2];
            let (ns_c, a_c) = time(&inputs, n, |x| {
                let r = RefSample { q: &x[2], qd: &x[3], qdd: &x[4] };
                assert!(c.compute(&mut d, 0.0, &x[0], &x[1], r, &state, &mut u, &mut rate).is_ok());
            });
            let (ns_s, a_s) = time(&inputs, n, |x| {
                let r = RefSample { q: &x[2], qd: &x[3], qdd: &x[4] };
                assert!(control::step(c, &mut d, 0.0, &x[0], &x[1], r, &mut state, &mut rate, 1e-3, &mut u).is_ok());
            });
            println!("  {kind:<16} compute {ns_c:6.0} ns, {a_c} allocations; step {ns_s:6.0} ns, {a_s} allocations (state: {} values)", c.state_len());
        });
    }
}
