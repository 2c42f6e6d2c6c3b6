//! One module per subcommand; each is a thin shell over library calls.

pub mod args;
pub mod cautious;
pub mod check;
pub mod classes;
pub mod classifier;
pub mod compile;
pub mod fmt;
pub mod format;
pub mod import;
pub mod io;
pub mod keygen;
pub mod learn;
pub mod limits;
pub mod lsp;
pub mod map;
pub mod pareto;
pub mod prune;
pub mod run;
pub mod safe_actions;
pub mod sample_observations;
pub mod search;
pub mod simulate;
pub mod table;
pub mod train;
pub mod verify;
pub mod verify_artifact;
