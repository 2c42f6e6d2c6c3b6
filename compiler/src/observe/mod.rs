//! Observed real transitions (seed 6.1) and the parameter pruning they drive.
//!
//! [`parse`] reads observation files (CSV with a header naming the state columns, the action
//! columns and the next-state columns, e.g. `x,u,x_next`; or JSON: an array of objects with the
//! same keys, optionally wrapped as `{"observations": [...]}`) with errors located at
//! `file:line`. [`mod@prune`] narrows the plausible parameter box by each observation; [`noise`] holds
//! the noise models (bounded, or Gaussian at a stated confidence) it prunes under.

pub mod generate;
pub mod noise;
pub mod parse;
pub mod prune;

pub use noise::{GaussianNoise, NoiseModel};
pub use parse::{parse_observations, ObserveError};
pub use prune::{prune, prune_with, PruneError, PruneMethod, Pruned};

/// One observed transition.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// The state before, in model order.
    pub state: Vec<f64>,
    /// The action taken, in model order.
    pub action: Vec<f64>,
    /// The state observed after, in model order.
    pub next: Vec<f64>,
    /// 1-based line in the source file where it was written.
    pub line: usize,
}

/// The column name of state variable `name` in the next state.
pub fn next_column(name: &str) -> String {
    format!("{name}_next")
}
