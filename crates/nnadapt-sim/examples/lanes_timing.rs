//! Wall time of N runs through the batch, in lanes of 1, 4 and 8 (with `--features lanes8`, on a CPU with AVX-512), alternated:
//! `cargo run --release --example lanes_timing -- N threads [lanes] [panda [continuous]]`.
//! The runs are 3c's Monte Carlo draws, or with `panda` those of the Panda's payload scenario
//! (2 s; its sampled loop at 4 kHz, or the continuous loop).
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map_or(100, |s| s.parse().unwrap());
    let threads: usize = args.get(2).map_or(1, |s| s.parse().unwrap());
    let panda = args.iter().any(|a| a == "panda");
    let file = if panda { "panda/payload.toml" } else { "paper/3c.toml" };
    let text = std::fs::read_to_string(format!("{}/../../scenarios/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let exps: Vec<_> = (0..n)
        .map(|k| {
            let u = |j: usize| (((k * 7 + j * 13) % 17) as f64) / 16.0;
            let mut sets = if panda {
                vec![
                    "sim.horizon=2.0".to_string(),
                    format!("events.0.t={}", 0.5 + u(1)),
                    format!("events.0.mass={}", 1.0 + 3.0 * u(0)),
                    format!("uncertainty.0.coeff=[{}, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2]", 0.2 + u(2)),
                    format!("initial.q=[{}, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]", 0.1 * (u(6) - 0.5)),
                ]
            } else {
                vec![
                    format!("events.0.value={}", 2.0 + 2.0 * u(0)),
                    format!("events.0.t={}", 15.0 + 10.0 * u(1)),
                    format!("uncertainty.0.coeff=[{}, {}]", 2.0 * (0.5 + u(2)), 1.2 * (0.5 + u(3))),
                    format!("initial.q=[{}, {}]", 0.5 + 0.2 * (u(6) - 0.5), -0.5 + 0.2 * (u(7) - 0.5)),
                ]
            };
            if panda && args.iter().any(|a| a == "continuous") {
                sets.push("sim.loop=\"continuous\"".into());
            }
            // FAIL_EVERY=n: every n-th run diverges after its payload change (a payload of 1e12 kg).
            if let Some(n) = std::env::var("FAIL_EVERY").ok().and_then(|v| v.parse::<usize>().ok()) {
                if !panda && k % n == n - 1 {
                    sets.extend(["events.0.value=1e12".to_string(), "sim.check_plausibility=false".to_string()]);
                }
            }
            if std::env::var("NO_TERMS").is_ok() {
                sets.retain(|s| !s.starts_with("uncertainty"));
                sets.push("uncertainty=[]".into());
            }
            nnadapt_sim::Scenario::from_toml(&text, &sets, "x").unwrap().build().unwrap()
        })
        .collect();
    let only: Option<usize> = args.get(3).and_then(|s| s.parse().ok());
    if only == Some(8) && !nnadapt_sim::pack::lane_counts().contains(&8) {
        eprintln!("lanes 8: not here (a build with --features lanes8 on a CPU with AVX-512; missing: {})", nnadapt_core::cpu::missing_avx512().join(", "));
    }
    for round in 0..2 {
        for lanes in [1, 4, 8].into_iter().filter(|l| (*l == 1 || nnadapt_sim::pack::lane_counts().contains(l)) && only.is_none_or(|o| o == *l)) {
            let t0 = Instant::now();
            let r = nnadapt_sim::batch::run_many_with(&exps, false, Some(threads), lanes).unwrap();
            let dt = t0.elapsed().as_secs_f64();
            assert!(std::env::var("FAIL_EVERY").is_ok() || r.iter().all(|x| x.is_ok()));
            println!("round {round} lanes {lanes}: {n} runs on {threads} threads in {dt:.3} s ({:.2} ms/run)", 1e3 * dt / n as f64);
        }
    }
}
