//! Many runs in parallel (rayon). Each worker owns its data; the models are
//! shared. Results are in input order and do not depend on the thread count.

use rayon::prelude::*;

use crate::error::SimError;
use crate::sim::{run, Experiment, RunResult};

/// Runs every experiment; one result per experiment, in order.
pub fn run_many(exps: &[Experiment], record_trace: bool) -> Vec<Result<RunResult, SimError>> {
    exps.par_iter().map(|e| run(e, record_trace)).collect()
}
