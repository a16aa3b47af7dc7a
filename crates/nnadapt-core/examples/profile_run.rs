//! Profiling target: the 3a run, 30 times, on `sim::run` (the fixed-size path
//! for this shape) or, with the argument `dynamic`, on `sim::run_dynamic`.
//! `cargo run --release --example profile_run [dynamic]`
use nnadapt_core::scenario::Scenario;
fn main() {
    let dynamic = std::env::args().nth(1).as_deref() == Some("dynamic");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3a.toml")).unwrap();
    let exp = Scenario::from_toml(&text, &[], "3a").unwrap().build().unwrap();
    let run = if dynamic { nnadapt_core::sim::run_dynamic } else { nnadapt_core::sim::run };
    let mut best = f64::INFINITY;
    for _ in 0..30 {
        let t0 = std::time::Instant::now();
        std::hint::black_box(run(&exp, true).unwrap());
        best = best.min(t0.elapsed().as_secs_f64());
    }
    println!("3a run ({}): best of 30 {:.2} ms", if dynamic { "dynamic" } else { "run" }, best * 1e3);
}
