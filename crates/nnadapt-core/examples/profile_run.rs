//! Profiling target: the 3a run, 30 times. `cargo run --release --example profile_run`
use nnadapt_core::scenario::Scenario;
fn main() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3a.toml")).unwrap();
    let exp = Scenario::from_toml(&text, &[], "3a").unwrap().build().unwrap();
    let t0 = std::time::Instant::now();
    for _ in 0..30 {
        std::hint::black_box(nnadapt_core::sim::run(&exp, true).unwrap());
    }
    println!("3a run: {:.2} ms", t0.elapsed().as_secs_f64() / 30.0 * 1e3);
}
