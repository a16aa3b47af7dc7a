//! One whole run, repeated, for profilers (perf, callgrind) and quick timing:
//! `cargo run --release -p nnadapt-sim --example profile_run [ID] [KIND] [sampled] [horizon=S]`
//! (ID a paper experiment, 3a by default; KIND a controller kind, the
//! experiment's own by default). Prints the best of 5 runs.

use nnadapt_sim::Scenario;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let id = args.iter().find(|a| a.len() == 2).cloned().unwrap_or_else(|| "3a".into());
    let mut sets: Vec<String> = args.iter().filter_map(|a| a.strip_prefix("horizon=").map(|h| format!("sim.horizon={h}"))).collect();
    if let Some(kind) = args.iter().find(|a| a.contains('_') || *a == "pd") {
        sets.insert(0, format!("controller={{kind = \"{kind}\"}}"));
    }
    if args.iter().any(|a| a == "sampled") {
        sets.extend(["sim.loop=\"sampled\"".to_string(), "sim.control_period=0.005".to_string()]);
    }
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let exp = Scenario::from_toml(&text, &sets, &id).unwrap().build().unwrap();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = std::time::Instant::now();
        let r = nnadapt_sim::run(&exp, args.iter().any(|a| a == "trace")).unwrap();
        best = best.min(t0.elapsed().as_secs_f64());
        std::hint::black_box(r);
    }
    println!("{id} {sets:?}: best of 5 runs {:.1} ms", best * 1e3);
}
