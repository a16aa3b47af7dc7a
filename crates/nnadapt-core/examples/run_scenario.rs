//! Runs scenario files and prints their metrics: `cargo run --release --example run_scenario -- FILE... [--set k=v]`.
use nnadapt_core::scenario::Scenario;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut files = vec![];
    let mut sets = vec![];
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--set" {
            sets.push(it.next().expect("--set needs key=value").clone());
        } else {
            files.push(a.clone());
        }
    }
    for f in files {
        let text = std::fs::read_to_string(&f).expect("readable file");
        let stem = std::path::Path::new(&f).file_stem().unwrap().to_string_lossy().to_string();
        let sc = match Scenario::from_toml(&text, &sets, &stem) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{f}: {e}");
                std::process::exit(2)
            }
        };
        let exp = match sc.build() {
            Ok(e) => e,
            Err(e) => {
                eprintln!("{f}: {e}");
                std::process::exit(2)
            }
        };
        let t0 = std::time::Instant::now();
        match nnadapt_core::sim::run(&exp, true) {
            Ok(r) => println!("{}: {:.1} ms\n{}", sc.name, t0.elapsed().as_secs_f64() * 1e3, serde_json::to_string(&r.metrics).unwrap()),
            Err(e) => println!("{}: {e}", sc.name),
        }
    }
}
