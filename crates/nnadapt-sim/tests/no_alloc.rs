//! The controller step and the closed loop's sample/advance allocate nothing
//! (STYLE §7), for every controller kind, proved with a counting allocator.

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

use nnadapt_core::control::{step, Controller, RefSample};
use nnadapt_sim::closed_loop::ClosedLoop;
use nnadapt_sim::{with_controller, with_setup, Experiment, Scenario};

const KINDS: [&str; 5] = ["nn_adaptive", "pd", "computed_torque", "slotine_li", "lewis_nn"];

fn experiment(kind: &str, sets: &[&str]) -> Experiment {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3b.toml")).unwrap();
    let mut sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    if kind != "nn_adaptive" {
        sets.insert(0, format!("controller={{kind = \"{kind}\"}}"));
    }
    Scenario::from_toml(&text, &sets, "3b").unwrap().build().unwrap()
}

fn count_allocs(f: impl FnOnce()) -> usize {
    let before = allocs();
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    allocs() - before
}

/// 10 000 real-time steps of every controller (and every projection of the paper's) allocate nothing.
#[test]
fn controller_step_allocates_nothing() {
    let mut cases: Vec<(String, Experiment)> = KINDS.iter().map(|k| (k.to_string(), experiment(k, &[]))).collect();
    for p in ["stacked", "box"] {
        cases.push((format!("nn_adaptive/{p}"), experiment("nn_adaptive", &[&format!("controller.projection=\"{p}\"")])));
    }
    for (name, exp) in &cases {
        with_controller!(&exp.controller, |c| {
            let mut d = c.make_data();
            let mut state = vec![0.0; c.state_len()];
            let mut rate = vec![0.0; c.state_len()];
            c.initial_state(&mut state);
            let (mut q, mut qd, mut u) = ([0.5, -0.5], [2.0, 1.0], [0.0; 2]);
            let mut run = |from: usize, to: usize| {
                for k in from..to {
                    let t = k as f64 * 1e-3;
                    let r = [t.sin() + (2.0 * t).sin(), t.cos() + (2.0 * t).cos()];
                    let rs = RefSample { q: &r, qd: &[0.0, 0.0], qdd: &[0.0, 0.0] };
                    assert!(step(c, &mut d, t, &q, &qd, rs, &mut state, &mut rate, 1e-3, &mut u).is_ok(), "{name}");
                    // A crude plant stand-in: move towards the reference.
                    for i in 0..2 {
                        qd[i] += 1e-3 * (r[i] - q[i]);
                        q[i] += 1e-3 * qd[i];
                    }
                }
            };
            run(0, 100);
            let n = count_allocs(|| run(100, 10_100));
            assert_eq!(n, 0, "{name}: {n} allocations in 10 000 steps");
        });
    }
}

/// After construction and 10 periods, 1000 periods of sample and advance allocate nothing.
fn assert_loop_allocates_nothing(exp: &Experiment, label: &str) {
    with_setup!(exp, |setup| {
        let mut lp = ClosedLoop::new(setup);
        for _ in 0..10 {
            lp.sample().unwrap();
            lp.advance().unwrap();
        }
        let n = count_allocs(|| {
            for _ in 0..1000 {
                lp.sample().unwrap();
                lp.advance().unwrap();
            }
        });
        assert_eq!(n, 0, "{label}: {n} allocations in 1000 periods");
    });
}

/// The closed loop, both kinds, every controller: after construction, sample and advance allocate nothing.
#[test]
fn closed_loop_allocates_nothing() {
    for kind in KINDS {
        for sets in [&[][..], &["sim.loop=\"sampled\"", "sim.control_period=0.005"][..]] {
            let exp = experiment(kind, sets);
            assert_loop_allocates_nothing(&exp, &format!("{kind} {sets:?}"));
        }
    }
}

/// The counter itself works: a Vec made while counting is seen.
#[test]
fn counter_sees_allocations() {
    let n = count_allocs(|| drop(std::hint::black_box(vec![1.0; 16])));
    assert!(n > 0);
}

/// Models are shared across threads; data objects move into their worker (STYLE §7, rapier's check).
#[test]
fn models_are_send_and_sync() {
    fn shared<T: Send + Sync>() {}
    fn sent<T: Send>() {}
    shared::<Experiment>();
    shared::<nnadapt_core::control::NnAdaptive>();
    shared::<nnadapt_core::control::LewisNn>();
    sent::<<nnadapt_core::control::NnAdaptive as Controller>::Data>();
    sent::<<nnadapt_core::control::SlotineLi as Controller>::Data>();
}

/// A chain plant too: the Panda scenario's sampled loop with every controller allocates nothing per period.
#[test]
fn panda_closed_loop_allocates_nothing() {
    let text = std::fs::read_to_string(format!("{}/../../scenarios/panda/payload.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    for kind in KINDS {
        // The payload event moved to 0.1 s so that 1000 periods (0.25 s) cross it (a debug build is slow).
        let mut sets = vec!["sim.horizon=0.5".to_string(), "events.0.t=0.1".to_string()];
        if kind != "nn_adaptive" {
            sets.push(format!("controller={{kind = \"{kind}\"}}"));
        }
        let exp = Scenario::from_toml(&text, &sets, "payload").unwrap().build().unwrap();
        assert_loop_allocates_nothing(&exp, &format!("panda {kind}"));
    }
}
