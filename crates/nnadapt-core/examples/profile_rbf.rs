//! Profiling target for the RBF bank alone: `cargo run --release --example profile_rbf`.
use nnadapt_core::scenario::Scenario;
use std::hint::black_box;
fn main() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper/3a.toml")).unwrap();
    let exp = Scenario::from_toml(&text, &[], "3a").unwrap().build().unwrap();
    let bank = exp.controller.bank();
    let mut ws = bank.make_workspace();
    let mut out = vec![0.0; 27];
    let n = 10_000_000;
    let t0 = std::time::Instant::now();
    for k in 0..n {
        let x = (k % 1000) as f64 * 1e-3;
        bank.eval_factors(black_box(&[x, -x, 0.5, 0.2]), &mut ws);
    }
    println!("eval_factors: {:.1} ns", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        for k in 0..4 {
            bank.eval_net(k, black_box(&ws), &mut out);
        }
    }
    println!("4 x eval_net: {:.1} ns", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
    let t0 = std::time::Instant::now();
    let mut s = 0.0;
    for k in 0..n {
        let x = -((k % 1000) as f64) * 1e-3;
        for j in 0..12 {
            s += nnadapt_core::nn::fastexp::exp(black_box(x - j as f64));
        }
    }
    println!("12 fastexp: {:.1} ns {s}", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
}
