//! Profiling target: many controller steps and a whole 3a run.
//! `cargo run --release --example profile_step`
use nnadapt_core::scenario::Scenario;
fn main() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3a.toml")).unwrap();
    let exp = Scenario::from_toml(&text, &[], "3a").unwrap().build().unwrap();
    let m = &exp.controller;
    let mut d = m.make_data();
    let t0 = std::time::Instant::now();
    let n = 5_000_000;
    for k in 0..n {
        let x = (k % 1000) as f64 * 1e-3;
        let _ = nnadapt_core::control::step(m, &mut d, &[x, -x], &[0.5, -1.1], &[0.1, 0.2], &[0.0, 0.1], &[0.0, 0.0], 1e-3);
    }
    println!("step: {:.1} ns", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
    let t0 = std::time::Instant::now();
    for _ in 0..20 {
        nnadapt_core::sim::run(&exp, true).unwrap();
    }
    println!("3a run: {:.2} ms", t0.elapsed().as_secs_f64() / 20.0 * 1e3);
}
