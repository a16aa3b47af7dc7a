//! Many runs in parallel (rayon). Each worker owns its data; the models are
//! shared. Results are in input order and do not depend on the thread count.

use rayon::prelude::*;

use crate::closed_loop::{run, RunResult};
use crate::error::SimError;
use crate::experiment::Experiment;

/// Runs every experiment on the global rayon pool; one result per experiment, in order.
pub fn run_many(exps: &[Experiment], record_trace: bool) -> Vec<Result<RunResult, SimError>> {
    exps.par_iter().map(|e| run(e, record_trace)).collect()
}

/// As [`run_many`], on a pool of `threads` workers (all cores when `None`).
pub fn run_many_with_threads(exps: &[Experiment], record_trace: bool, threads: Option<usize>) -> Result<Vec<Result<RunResult, SimError>>, String> {
    match threads {
        None => Ok(run_many(exps, record_trace)),
        Some(0) => Err("threads: expected an integer >= 1, got 0".to_string()),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().map_err(|e| e.to_string())?;
            Ok(pool.install(|| run_many(exps, record_trace)))
        }
    }
}
