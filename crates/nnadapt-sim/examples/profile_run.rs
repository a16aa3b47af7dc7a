//! Profiling target: one paper experiment (3a by default), 30 times, on
//! `sim::run` (the fixed-size path for the paper's shape) or, with the
//! argument `dynamic`, on `sim::run_dynamic`; prints the best time.
//! `sampled` runs the sampled-data loop at a 5-ms control period instead.
//! A number sets the horizon in seconds (for callgrind, e.g. 1.5).
//! `cargo run --release --example profile_run [dynamic] [sampled] [2a|…|3c] [horizon]`
use nnadapt_core::scenario::Scenario;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dynamic = args.iter().any(|a| a == "dynamic");
    let sampled = args.iter().any(|a| a == "sampled");
    let horizon = args.iter().find_map(|a| a.parse::<f64>().ok());
    let id = args.iter().find(|a| *a != "dynamic" && *a != "sampled" && a.parse::<f64>().is_err()).map_or("3a", |s| s.as_str());
    let text = std::fs::read_to_string(format!("{}/../../scenarios/paper/{id}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let mut sets: Vec<String> = if sampled { vec!["sim.loop=\"sampled\"".into(), "sim.control_period=0.005".into()] } else { vec![] };
    if let Some(h) = horizon {
        sets.push(format!("sim.horizon={h}"));
    }
    let exp = Scenario::from_toml(&text, &sets, id).unwrap().build().unwrap();
    let run = if dynamic { nnadapt_core::sim::run_dynamic } else { nnadapt_core::sim::run };
    let mut best = f64::INFINITY;
    for _ in 0..30 {
        let t0 = std::time::Instant::now();
        std::hint::black_box(run(&exp, true).unwrap());
        best = best.min(t0.elapsed().as_secs_f64());
    }
    let path = if dynamic { "run_dynamic" } else { "run" };
    println!("{id}{} ({path}): best of 30 {:.2} ms", if sampled { " sampled 5 ms" } else { "" }, best * 1e3);
}
