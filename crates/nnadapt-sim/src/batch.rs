//! Many runs in parallel (rayon). Each worker owns its data; the models are
//! shared. Results are in input order and do not depend on the thread count.

use rayon::prelude::*;

use crate::closed_loop::{run, RunResult};
use crate::error::SimError;
use crate::experiment::Experiment;

/// Runs every experiment on all cores; one result per experiment, in order (`Err` only when
/// no thread pool can be started). Consecutive runs of one structure go four at a time in
/// SIMD lanes ([`crate::pack`]), with the same results; how the batch is cut depends on the
/// experiments only, never on the threads.
pub fn run_many(exps: &[Experiment], record_trace: bool) -> Result<Vec<Result<RunResult, SimError>>, String> {
    run_many_with(exps, record_trace, None, crate::pack::LANES)
}

/// As [`run_many`], on a pool of `threads` workers (all cores when `None`).
pub fn run_many_with_threads(exps: &[Experiment], record_trace: bool, threads: Option<usize>) -> Result<Vec<Result<RunResult, SimError>>, String> {
    run_many_with(exps, record_trace, threads, crate::pack::LANES)
}

/// As [`run_many`], on `threads` workers (all cores when `None`), with `lanes` 1 (every run
/// alone, the scalar path) or 4 (packs where runs fit): the same results either way.
pub fn run_many_with(exps: &[Experiment], record_trace: bool, threads: Option<usize>, lanes: usize) -> Result<Vec<Result<RunResult, SimError>>, String> {
    if lanes != 1 && lanes != crate::pack::LANES {
        return Err(format!("lanes: expected 1 or {}, got {lanes}", crate::pack::LANES));
    }
    if threads == Some(0) {
        return Err("threads: expected an integer >= 1, got 0".to_string());
    }
    // rayon's 0 is its default: all cores, or RAYON_NUM_THREADS.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .stack_size(WORKER_STACK)
        .build()
        .map_err(|e| e.to_string())?;
    Ok(pool.install(|| in_units(exps, record_trace, lanes)))
}

/// The workers' stack. Unoptimised, the packed loop keeps every four-lane temporary in its
/// frame and needs more than the 2 MiB a thread gets by default (an optimised build needs far
/// less: 4 MiB was enough on x86-64); only the pages a worker touches are committed.
pub const WORKER_STACK: usize = 16 << 20;

/// The batch on the current pool, cut into runs alone (`lanes` 1) or packs where runs fit.
fn in_units(exps: &[Experiment], record_trace: bool, lanes: usize) -> Vec<Result<RunResult, SimError>> {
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
