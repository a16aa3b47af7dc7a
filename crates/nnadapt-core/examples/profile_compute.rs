//! Profiling target for control::compute alone (callgrind-friendly).
use nnadapt_core::scenario::Scenario;
fn main() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3a.toml")).unwrap();
    let exp = Scenario::from_toml(&text, &[], "3a").unwrap().build().unwrap();
    let m = &exp.controller;
    let mut d = m.make_data();
    let n: usize = std::env::args().nth(1).map_or(100_000, |s| s.parse().unwrap());
    let t0 = std::time::Instant::now();
    for k in 0..n {
        let x = (k % 1000) as f64 * 1e-3;
        let c = &mut d;
        let _ = nnadapt_core::control::compute(m, &mut c.ws, &c.theta_f, &c.theta_g, &[x, -x], &[0.5, -1.1], &[0.1, 0.2], &[0.0, 0.1], &[0.0, 0.0], &mut c.out);
    }
    println!("compute: {:.1} ns", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
}
