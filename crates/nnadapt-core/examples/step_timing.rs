//! The controller step on the paper's configuration: time per step and
//! allocations (counted by a global allocator). Printed by benches/e2e.py.
//! `cargo run --release -p nnadapt-core --example step_timing`
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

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

fn main() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3b.toml")).unwrap();
    let exp = nnadapt_core::scenario::Scenario::from_toml(&text, &[], "3b").unwrap().build().unwrap();
    let m = &exp.controller;
    let mut d = m.make_data();
    let n = 2_000_000;
    let run = |d: &mut nnadapt_core::control::ControllerData, n: usize| {
        for k in 0..n {
            let t = (k % 40_000) as f64 * 1e-3;
            let (s, c) = t.sin_cos();
            let st = nnadapt_core::control::step(m, d, &[0.5 * s, -0.5 * c], &[0.5 * c, 0.5 * s], &[s, c], &[c, -s], &[-s, -c], 1e-3);
            assert!(st.is_ok());
        }
    };
    run(&mut d, 10_000);
    let a0 = ALLOCS.load(Ordering::Relaxed);
    let t0 = std::time::Instant::now();
    run(&mut d, n);
    let ns = t0.elapsed().as_secs_f64() / n as f64 * 1e9;
    let allocs = ALLOCS.load(Ordering::Relaxed) - a0;
    println!(
        "controller step (paper's 2-joint configuration, 72 weights): {ns:.0} ns per step, {allocs} allocations in {n} steps (target ≤ 100 ns, 0 allocations) {}",
        if ns <= 100.0 && allocs == 0 { "met" } else if allocs == 0 { "time MISSED" } else { "MISSED" }
    );
}
