//! Batch evaluation: many independent episodes in parallel over a rayon pool. Results come
//! back in input order, so a batch is as deterministic as its episodes.

use rayon::prelude::*;
use safespec_compiler::sim::{Outcome, SimError, Simulator};

/// One (state, action, parameter instance) to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// State values, in model order.
    pub state: Vec<f64>,
    /// Action values, in model order.
    pub action: Vec<f64>,
    /// Parameter values, in model order.
    pub params: Vec<f64>,
}

/// Simulate every job on the current rayon pool (all cores unless the caller installed a
/// smaller pool); `out[i]` is the result of `jobs[i]`.
pub fn step_batch(sim: &dyn Simulator, jobs: &[Job]) -> Vec<Result<Outcome, SimError>> {
    jobs.par_iter().map(|j| sim.step(&j.state, &j.action, &j.params)).collect()
}

/// Map `f` over `items` in parallel, keeping the order.
pub fn par_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
    items.par_iter().map(f).collect()
}

/// Why a worker pool could not be started.
#[derive(Debug, thiserror::Error)]
pub enum ThreadsError {
    /// Zero threads were asked for.
    #[error("the number of threads must be at least 1")]
    Zero,
    /// The operating system refused the threads.
    #[error("cannot start {threads} threads: {source}")]
    Start {
        /// How many were asked for.
        threads: usize,
        /// Rayon's error.
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
}

/// Run `f` on a rayon pool of `threads` workers (`None`: the global pool, all cores).
pub fn with_threads<R: Send>(threads: Option<usize>, f: impl FnOnce() -> R + Send) -> Result<R, ThreadsError> {
    match threads {
        None => Ok(f()),
        Some(0) => Err(ThreadsError::Zero),
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map(|pool| pool.install(f))
            .map_err(|source| ThreadsError::Start { threads: t, source }),
    }
}
