//! The controller step on the paper's configuration: time per call and
//! allocations (counted by a global allocator), for u and the weight rates
//! alone (`FixedController::compute`, the definition), the digital
//! step with the weight update (`FixedController::step`, the embedded form)
//! and the run-time-sized `control::step`. Printed by benches/e2e.py.
//! `cargo run --release -p nnadapt-core --example step_timing`
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nnadapt_core::control::{self, fixed::FixedController};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

/// Inputs of one step: q, q̇, q_r, q̇_r, q̈_r along a 40-s tracking motion (made before timing).
type Input = [[f64; 2]; 5];

/// ns per step (the best of 5 rounds of n/5 steps, against a shared machine's
/// noise) and allocations over all `n` steps of `step` cycling through `inputs`.
fn time(inputs: &[Input], n: usize, mut step: impl FnMut(&Input)) -> (f64, usize) {
    for x in inputs.iter().take(10_000) {
        step(x);
    }
    let a0 = ALLOCS.load(Ordering::Relaxed);
    let mut best = f64::INFINITY;
    for round in 0..5 {
        let t0 = std::time::Instant::now();
        for k in round * n / 5..(round + 1) * n / 5 {
            step(&inputs[k % inputs.len()]);
        }
        best = best.min(t0.elapsed().as_secs_f64() / (n / 5) as f64 * 1e9);
    }
    (best, ALLOCS.load(Ordering::Relaxed) - a0)
}

fn main() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3b.toml")).unwrap();
    let exp = nnadapt_core::scenario::Scenario::from_toml(&text, &[], "3b").unwrap().build().unwrap();
    let m = &exp.controller;
    let inputs: Vec<Input> = (0..40_000)
        .map(|k| {
            let (s, c) = (k as f64 * 1e-3).sin_cos();
            [[0.5 * s, -0.5 * c], [0.5 * c, 0.5 * s], [s, c], [c, -s], [-s, -c]]
        })
        .collect();
    let n = 2_000_000;
    let mut fc = FixedController::<2, 27, 9>::new(m).unwrap();
    // The "controller step": u and the weight rates (FixedController::compute).
    let (ns_rates, allocs_rates) = time(&inputs, n, |x| assert!(fc.compute(&x[0], &x[1], &x[2], &x[3], &x[4]).is_ok()));
    let mut fc = FixedController::<2, 27, 9>::new(m).unwrap();
    let (ns, allocs) = time(&inputs, n, |x| assert!(fc.step(&x[0], &x[1], &x[2], &x[3], &x[4], 1e-3).is_ok()));
    let mut d = m.make_data();
    let (ns_dyn, allocs_dyn) = time(&inputs, n, |x| assert!(control::step(m, &mut d, &x[0], &x[1], &x[2], &x[3], &x[4], 1e-3).is_ok()));
    println!(
        "controller step, u and weight rates (paper's 2-joint configuration, 72 weights): {ns_rates:.0} ns, {allocs_rates} allocations in {n} calls (target ≤ 100 ns, 0 allocations) {}",
        if ns_rates <= 100.0 && allocs_rates == 0 { "met" } else if allocs_rates == 0 { "time MISSED" } else { "MISSED" }
    );
    println!("  with the Euler update and put-back of the weights (FixedController::step): {ns:.0} ns per step, {allocs} allocations");
    println!("  run-time-sized control::step on the same inputs: {ns_dyn:.0} ns per step, {allocs_dyn} allocations");
}
