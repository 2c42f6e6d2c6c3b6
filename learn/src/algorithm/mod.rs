//! Seed Algorithm 1: learning the safety function from real drives plus cautious simulations.
//!
//! 1. `X_real` := the operator's trajectories; optionally perturb them and label the
//!    perturbations with the cautious ensemble (`X_sim_safe`, `X_sim_unsafe`); train `S_0`.
//! 2. For each iteration: pick the best policy that `S_i` calls safe along its trajectory
//!    (sampling-based, as in the seed), drive it on the "real" system (the simulator at the
//!    parameters' `true` values) — checking `S_i` before every action, so nothing `S_i` calls
//!    unsafe is ever executed — add the visited states to `X_real`, perturb them, label the
//!    perturbations with the ensemble, and train `S_{i+1}`.
//! 3. After each training, **falsification**: sample points the classifier calls safe that lie
//!    closest to its boundary, ask the ensemble, add the ones it calls unsafe as unsafe training
//!    points and retrain (a few rounds).
//!
//! Features are the state variables followed by the action variables, standardised from the
//! spec's ranges. Every model is evaluated on a held-out grid over the feature box labelled by
//! the true-parameter simulator, which is never used for training.
//!
//! What a "trajectory" is depends on the simulator. For a physics scene (one call = one whole
//! episode, like the step descent) a drive is the seed's: the first state variable sweeps its
//! range from the lower bound upwards (drop heights 0 … H), the policy chooses the action at
//! each point, and the drive stops before the first point `S_i` calls unsafe. For expression
//! dynamics a drive is a rollout of `horizon` steps from each start state.
//!
//! The seed's line 8 (an intermediate model `S'_i` trained right after adding the real points,
//! before the simulations) is skipped: only the model after line 10 is used and reported.
//!
//! # Threshold and falsification
//! The loop's unsafe points are few and spread out, so a calibration split (the
//! [`crate::threshold`] rule for `classifier train`) either has too few unsafe points or a tail
//! gap that spans them all, and calls nearly everything unsafe. So the loop fits on every point
//! and thresholds just below every unsafe training score; held-out FN = 0 comes from
//! falsification: up to 20 rounds of 48 ensemble calls (half the candidates at the boundary,
//! half far from every safe training point, from a pool that is half near the data and half
//! over the whole box — an RBF model's far-field verdict is its bias, which can be "safe").
//!
//! Measurements (the split's failure, the loop on step descent and egg curling, what a sharper
//! kernel costs): `bench/notes/learn.md`.
//!
//! Layout: [`settings`] (loop settings, feature box), [`report`] (what the loop returns),
//! [`learner`] (the problem and its verdicts), `drive` (planning, driving and choosing a
//! policy), `falsify` (perturbations and counterexamples), `run` (the loop).

mod drive;
mod falsify;
pub mod learner;
pub mod report;
mod run;
pub mod settings;

#[cfg(test)]
mod tests;

pub use learner::Learner;
pub use report::{Drive, DriveMode, IterationReport, LoopReport, Snapshot};
pub use settings::{feature_box, feature_names, Settings, DEFAULT_RADIUS_FRACTION, LOOP_MARGIN_K};

use crate::LearnError;
use safespec_compiler::ensemble::EnsembleError;
use thiserror::Error;

/// Why the loop could not run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LoopError {
    /// The spec lacks something the loop needs.
    #[error("{0}")]
    Unsupported(String),
    /// Training or data assembly failed.
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// The ensemble failed.
    #[error(transparent)]
    Ensemble(#[from] EnsembleError),
}
