//! A scenario fuzzer on stable Rust (no cargo-fuzz): seeded, deterministic
//! inputs from the generator in `tests/fuzz.rs` (one copy, included below),
//! each checked against the front end's contract with panics caught. A
//! failing input is written to `target/fuzz-crashes/` and the exit status is 1.
//!
//! `cargo run --release -p nnadapt-sim --example fuzz_scenario -- [--execs N] [--seed S] [--from I] [--threads T] [--replay INPUT_SEED]`
//! (`--from I`: start at input I; inputs taking over 1 s are reported as SLOW)
//! (or `scripts/fuzz.sh`). Input i of seed S depends on (S, i) only, so the
//! counts do not depend on the thread count, and `--replay` reruns one input.

#[path = "../tests/fuzz.rs"]
mod fuzz;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use fuzz::harness::{generate, input_seed, install_panic_hook, run_one, Outcome};

/// Inputs written to target/fuzz-crashes/ at most (the count is printed regardless).
const MAX_SAVED: usize = 20;
/// An input that takes longer is reported (the time box is meant to keep each well below).
const SLOW_S: f64 = 1.0;

fn arg<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    let i = args.iter().position(|a| a == name)?;
    let v = args.get(i + 1).unwrap_or_else(|| usage(&format!("{name} needs a value")));
    let v = v.strip_prefix("0x").map_or_else(|| v.parse().ok(), |hex| u64::from_str_radix(hex, 16).ok().and_then(|x| x.to_string().parse().ok()));
    Some(v.unwrap_or_else(|| usage(&format!("{name}: not a number"))))
}

fn usage(msg: &str) -> ! {
    eprintln!("fuzz_scenario: {msg}\nusage: fuzz_scenario [--execs N] [--seed S] [--from I] [--threads T] [--replay INPUT_SEED]");
    std::process::exit(2)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(a) = args.iter().find(|a| a.starts_with("--") && !["--execs", "--seed", "--threads", "--replay", "--from"].contains(&a.as_str())) {
        usage(&format!("unknown option {a}"));
    }
    install_panic_hook();
    if let Some(s) = arg::<u64>(&args, "--replay") {
        let input = generate(s);
        println!("{}", input.describe());
        let r = run_one(&input);
        println!("{r:?}");
        std::process::exit(i32::from(r.is_err()));
    }
    let execs: u64 = arg(&args, "--execs").unwrap_or(1_000_000);
    let seed: u64 = arg(&args, "--seed").unwrap_or(1);
    let threads: u64 = arg(&args, "--threads").unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get() as u64));
    let crash_dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../target/fuzz-crashes"));

    let first: u64 = arg(&args, "--from").unwrap_or(0);
    let next = AtomicU64::new(first);
    let counts: Vec<AtomicU64> = Outcome::ALL.iter().map(|_| AtomicU64::new(0)).collect();
    let kinds = Mutex::new(std::collections::BTreeMap::<&str, u64>::new());
    let failures = Mutex::new(Vec::<(u64, String)>::new());
    let t0 = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= first + execs {
                    break;
                }
                let s = input_seed(seed, i);
                let input = generate(s);
                let t = Instant::now();
                let result = run_one(&input);
                if t.elapsed().as_secs_f64() > SLOW_S {
                    eprintln!("SLOW: input {i}, input seed {s:#x}: {:.1} s ({result:?})", t.elapsed().as_secs_f64());
                }
                match result {
                    Ok(rep) => {
                        counts[Outcome::ALL.iter().position(|&o| o == rep.outcome).unwrap()].fetch_add(1, Ordering::Relaxed);
                        if let (Some(k), Outcome::RunOk | Outcome::SimError) = (rep.kind, rep.outcome) {
                            *kinds.lock().unwrap().entry(k).or_insert(0) += 1;
                        }
                    }
                    Err(msg) => {
                        let mut f = failures.lock().unwrap();
                        eprintln!("FAIL: input {i}, input seed {s:#x}: {}", msg.lines().next().unwrap_or(""));
                        if f.len() < MAX_SAVED {
                            let _ = std::fs::create_dir_all(crash_dir);
                            let path = crash_dir.join(format!("seed{seed}-input{i}.txt"));
                            let body = format!("seed {seed}, input {i}, input seed {s:#x} (replay: scripts/fuzz.sh --replay {s:#x})\n{msg}\n\n{}", input.describe());
                            if std::fs::write(&path, body).is_ok() {
                                eprintln!("      written to {}", path.display());
                            }
                        }
                        f.push((i, msg));
                    }
                }
                if i > 0 && i % 100_000 == 0 {
                    eprintln!("  {i} inputs, {:.0} s", t0.elapsed().as_secs_f64());
                }
            });
        }
    });
    let secs = t0.elapsed().as_secs_f64();
    let failures = failures.into_inner().unwrap();
    println!("seed {seed}: {execs} executions in {secs:.1} s ({:.0} exec/s, {threads} threads)", execs as f64 / secs);
    for (o, c) in Outcome::ALL.iter().zip(&counts) {
        println!("  {:<12} {}", format!("{o:?}"), c.load(Ordering::Relaxed));
    }
    println!("  runs by controller: {:?}", kinds.into_inner().unwrap());
    println!("  failures (panics or broken contract): {}", failures.len());
    if !failures.is_empty() {
        std::process::exit(1);
    }
}
