//! Many runs in parallel (rayon). Each worker owns its data; the models are
//! shared. Results are in input order and do not depend on the thread count.

use rayon::prelude::*;

use crate::closed_loop::{run, RunResult};
use crate::error::SimError;
use crate::experiment::Experiment;

/// Runs every experiment on the global rayon pool; one result per experiment, in order.
/// Consecutive runs of one structure go four at a time in SIMD lanes ([`crate::pack`]),
/// with the same results; how the batch is cut depends on the experiments only, never on
/// the threads.
pub fn run_many(exps: &[Experiment], record_trace: bool) -> Vec<Result<RunResult, SimError>> {
    run_many_in_lanes(exps, record_trace, crate::pack::LANES)
}

/// [`run_many`] with `lanes` = 1 (every run alone, the scalar path) or 4 (packs where they fit):
/// the same results either way; for benchmarks and checks.
pub fn run_many_in_lanes(exps: &[Experiment], record_trace: bool, lanes: usize) -> Vec<Result<RunResult, SimError>> {
    assert!(lanes == 1 || lanes == crate::pack::LANES, "lanes: expected 1 or {}, got {lanes}", crate::pack::LANES);
    let units = if lanes == 1 { (0..exps.len()).map(|i| i..i + 1).collect() } else { crate::pack::plan(exps, record_trace) };
    let done: Vec<Vec<Result<RunResult, SimError>>> = units
        .par_iter()
        .map(|r| {
            let one_by_one = || exps[r.clone()].iter().map(|e| run(e, record_trace)).collect();
            if r.len() == 1 {
                return one_by_one();
            }
            match crate::pack::run_pack(&exps[r.clone()]) {
                Some(results) => results.into_iter().map(Ok).collect(),
                // A lane failed: each run alone, for its own result or error.
                None => one_by_one(),
            }
        })
        .collect();
    done.into_iter().flatten().collect()
}

/// As [`run_many`], on a pool of `threads` workers (all cores when `None`).
pub fn run_many_with_threads(exps: &[Experiment], record_trace: bool, threads: Option<usize>) -> Result<Vec<Result<RunResult, SimError>>, String> {
    run_many_with(exps, record_trace, threads, crate::pack::LANES)
}

/// [`run_many_in_lanes`] on `threads` workers (all cores when `None`); `lanes` is 1 or 4.
pub fn run_many_with(exps: &[Experiment], record_trace: bool, threads: Option<usize>, lanes: usize) -> Result<Vec<Result<RunResult, SimError>>, String> {
    if lanes != 1 && lanes != crate::pack::LANES {
        return Err(format!("lanes: expected 1 or {}, got {lanes}", crate::pack::LANES));
    }
    match threads {
        None => Ok(run_many_in_lanes(exps, record_trace, lanes)),
        Some(0) => Err("threads: expected an integer >= 1, got 0".to_string()),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| e.to_string())?;
            Ok(pool.install(|| run_many_in_lanes(exps, record_trace, lanes)))
        }
    }
}
