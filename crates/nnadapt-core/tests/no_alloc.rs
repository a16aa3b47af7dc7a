//! The controller step allocates nothing (STYLE §7), proved with a counting allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    // Per thread: tests run in parallel, and the harness allocates on its own threads.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.with(|c| c.get()) {
        ALLOCS.with(|a| a.set(a.get() + 1));
    }
}

fn allocs() -> usize {
    ALLOCS.with(|a| a.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        System.realloc(p, l, n)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn controller_step_allocates_nothing() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3b.toml")).unwrap();
    for projection in ["per_joint", "stacked", "box"] {
        let sc = nnadapt_core::scenario::Scenario::from_toml(&text, &[format!("controller.projection=\"{projection}\"")], "3b").unwrap();
        let exp = sc.build().unwrap();
        let m = &exp.controller;
        let mut d = m.make_data();
        let (mut q, mut qd) = ([0.5, -0.5], [2.0, 1.0]);
        let mut step = |k: usize, q: &mut [f64; 2], qd: &mut [f64; 2]| {
            let t = k as f64 * 1e-3;
            let r = [t.sin() + (2.0 * t).sin(), t.cos() + (2.0 * t).cos()];
            let s = nnadapt_core::control::step(m, &mut d, q, qd, &r, &[0.0, 0.0], &[0.0, 0.0], 1e-3);
            assert!(s.is_ok());
            // A crude plant stand-in: move towards the reference.
            for i in 0..2 {
                qd[i] += 1e-3 * (r[i] - q[i]);
                q[i] += 1e-3 * qd[i];
            }
        };
        for k in 0..100 {
            step(k, &mut q, &mut qd);
        }
        let before = allocs();
        COUNTING.with(|c| c.set(true));
        for k in 100..10_100 {
            step(k, &mut q, &mut qd);
        }
        COUNTING.with(|c| c.set(false));
        let after = allocs();
        assert_eq!(after - before, 0, "{projection}: {} allocations in 10 000 steps", after - before);
    }
}

/// The counter itself works: a Vec made while counting is seen.
#[test]
fn counter_sees_allocations() {
    let before = allocs();
    COUNTING.with(|c| c.set(true));
    let v: Vec<f64> = std::hint::black_box(vec![1.0; 16]);
    COUNTING.with(|c| c.set(false));
    assert!(allocs() > before);
    drop(v);
}

#[test]
fn models_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<nnadapt_core::control::ControllerModel>();
    check::<nnadapt_core::control::ControllerData>();
    check::<nnadapt_core::sim::Experiment>();
}

#[test]
fn fixed_controller_step_allocates_nothing() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3b.toml")).unwrap();
    let exp = nnadapt_core::scenario::Scenario::from_toml(&text, &[], "3b").unwrap().build().unwrap();
    let mut fc = nnadapt_core::control::fixed::FixedController::<2, 27, 9>::new(&exp.controller).unwrap();
    let mut run = |from: usize, to: usize| {
        for k in from..to {
            let (s, c) = (k as f64 * 1e-3).sin_cos();
            assert!(fc.step(&[0.5 * s, -0.5 * c], &[0.5 * c, 0.5 * s], &[s, c], &[c, -s], &[-s, -c], 1e-3).is_ok());
        }
    };
    run(0, 100);
    let before = allocs();
    COUNTING.with(|c| c.set(true));
    run(100, 10_100);
    COUNTING.with(|c| c.set(false));
    assert_eq!(allocs() - before, 0, "allocations in 10 000 fixed-size steps");
}
