//! Many runs in parallel (rayon). Each worker owns its data; the models are
//! shared. Results are in input order and do not depend on the thread count.

use std::sync::OnceLock;

use rayon::prelude::*;

use crate::closed_loop::{run, RunResult};
use crate::error::SimError;
use crate::experiment::Experiment;

/// Runs every experiment on all cores; one result per experiment, in order (`Err` only when
/// no thread pool can be started). Consecutive runs of one structure go [`crate::pack::lanes`]
/// at a time (4, or 8 with AVX-512) in SIMD lanes ([`crate::pack`]), with the same results; how
/// the batch is cut depends on the experiments and that lane count only, never on the threads.
pub fn run_many(exps: &[Experiment], record_trace: bool) -> Result<Vec<Result<RunResult, SimError>>, String> {
    run_many_with(exps, record_trace, None, crate::pack::lanes())
}

/// As [`run_many`], on a pool of `threads` workers (all cores when `None`).
pub fn run_many_with_threads(exps: &[Experiment], record_trace: bool, threads: Option<usize>) -> Result<Vec<Result<RunResult, SimError>>, String> {
    run_many_with(exps, record_trace, threads, crate::pack::lanes())
}

/// As [`run_many`], on `threads` workers (all cores when `None`), with `lanes` 1 (every run
/// alone, the scalar path), 4 or 8 (packs of that many where runs fit; 8 only where
/// [`crate::pack::lane_counts`] offers it, else `Err`): the same results every way.
pub fn run_many_with(exps: &[Experiment], record_trace: bool, threads: Option<usize>, lanes: usize) -> Result<Vec<Result<RunResult, SimError>>, String> {
    if lanes != 1 && !crate::pack::lane_counts().contains(&lanes) {
        let built = if crate::pack::lane_counts().contains(&8) {
            "1, 4 or 8".to_string()
        } else if cfg!(feature = "lanes8") {
            format!("1 or 4 (packs of 8, built here with the lanes8 feature, run only on a CPU with AVX-512 and Ice Lake's extensions; this one lacks {})", nnadapt_core::cpu::missing_avx512().join(", "))
        } else {
            "1 or 4 (packs of 8 need a build with the lanes8 feature, on a CPU with AVX-512; scripts/setup.sh picks it there)".to_string()
        };
        return Err(format!("lanes: expected {built}, got {lanes}"));
    }
    match threads {
        Some(0) => Err("threads: expected an integer >= 1, got 0".to_string()),
        Some(n) => Ok(pool(n)?.install(|| in_units(exps, record_trace, lanes))),
        None => {
            // One all-cores pool for the process, as rayon's global one, but with our stack.
            static ALL_CORES: OnceLock<Result<rayon::ThreadPool, String>> = OnceLock::new();
            let all = ALL_CORES.get_or_init(|| pool(0)).as_ref().map_err(Clone::clone)?;
            Ok(all.install(|| in_units(exps, record_trace, lanes)))
        }
    }
}

/// The workers' stack. Unoptimised, the packed loop keeps every lane temporary in its frame and
/// needs more than a thread's default 2 MiB (4 MiB was enough for 4 lanes on x86-64; 16 is
/// headroom, and runs the debug tests' packs of 8 on an AVX-512 CPU); an optimised build fits the default.
pub const WORKER_STACK: usize = 16 << 20;

/// A pool of `n` workers (rayon's 0: all cores, or RAYON_NUM_THREADS) with [`WORKER_STACK`].
fn pool(n: usize) -> Result<rayon::ThreadPool, String> {
    rayon::ThreadPoolBuilder::new().num_threads(n).stack_size(WORKER_STACK).build().map_err(|e| format!("thread pool: {e}"))
}

/// The batch on the current pool, cut into runs alone (`lanes` 1) or packs where runs fit.
fn in_units(exps: &[Experiment], record_trace: bool, lanes: usize) -> Vec<Result<RunResult, SimError>> {
    let units = if lanes == 1 { (0..exps.len()).map(|i| i..i + 1).collect() } else { crate::pack::plan(exps, record_trace, lanes) };
    let done: Vec<Vec<Result<RunResult, SimError>>> = units
        .par_iter()
        .map(|r| {
            let one_by_one = || exps[r.clone()].iter().map(|e| run(e, record_trace)).collect();
            if r.len() == 1 {
                return one_by_one();
            }
            // None: the runs cannot share a pack after all, or it stopped for no run's reason
            // (Ctrl-C, or a failure no lane's run gives): each run alone, for its own result.
            crate::pack::run_pack(&exps[r.clone()]).unwrap_or_else(one_by_one)
        })
        .collect();
    done.into_iter().flatten().collect()
}
