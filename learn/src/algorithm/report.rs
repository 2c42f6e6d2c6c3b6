//! What the loop reports: the policy driven in each iteration, the figures of each trained
//! model, and the data each iteration's picture needs.

use crate::dataset::Sizes;
use crate::{Evaluation, Labelled};
use safespec_runtime::svm::Svm;
use serde::Serialize;

/// How a policy is driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveMode {
    /// Physics scene: sweep the first state variable upwards from its lower bound.
    Sweep,
    /// Expression dynamics: roll out from the start states.
    Rollout,
}

/// The policy chosen in one iteration and what driving it did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Drive {
    /// θ by name, in the spec's order.
    pub theta: Vec<(String, f64)>,
    /// The objective J(θ) in the spec's sense (what was optimised).
    pub objective: f64,
    /// Fraction of the planned trajectory `S_i` called safe (sweeps: of the whole range).
    pub reach: f64,
    /// (state, action) points actually executed on the real system and found safe.
    pub visited: Vec<Vec<f64>>,
    /// Executed points the real system found unsafe (never expected: `S_i` called them safe).
    pub real_violations: usize,
}

/// Figures of one trained model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationReport {
    /// 0 for `S_0`.
    pub iteration: usize,
    /// The policy driven before this model was trained (`None` for `S_0`, or when no candidate
    /// policy was safe under the previous model).
    pub policy: Option<Drive>,
    /// Held-out confusion figures (positive = unsafe).
    pub heldout: Evaluation,
    /// Training points (fit + calibration).
    pub n_train: usize,
    /// Support vectors of the lifted problem.
    pub n_support: usize,
    /// Kernel centres in the model.
    pub n_centres: usize,
    /// Training-set sizes (after the last falsification round).
    pub sizes: Sizes,
    /// Counterexamples found by falsification (states/actions called safe by the classifier
    /// and unsafe by the ensemble), summed over rounds.
    pub falsified: usize,
    /// Training points that are falsification counterexamples, cumulative.
    pub falsified_total: usize,
    /// Unsafe training points classified safe (always 0: checked by training).
    pub train_fn: usize,
    /// The model's threshold.
    pub threshold: f64,
    /// Ensemble simulations run for this iteration (perturbations + falsification).
    pub simulations: usize,
}

/// What the picture of one iteration needs.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The model.
    pub model: Svm,
    /// Its training set: real points first, then simulated ones.
    pub data: Labelled,
    /// How many leading points of `data` are real.
    pub n_real: usize,
    /// The driven trajectory, if any.
    pub trajectory: Vec<Vec<f64>>,
    /// Real trajectories (operator rows grouped by `trajectory`) for drawing lines.
    pub operator: Vec<Vec<Vec<f64>>>,
}

/// The result of the loop.
#[derive(Debug, Clone)]
pub struct LoopReport {
    /// Feature names.
    pub features: Vec<String>,
    /// Feature box lower corner.
    pub lo: Vec<f64>,
    /// Feature box upper corner.
    pub hi: Vec<f64>,
    /// How policies were driven.
    pub mode: DriveMode,
    /// The held-out set (true-parameter labels).
    pub heldout: Labelled,
    /// One entry per model, `S_0` first.
    pub iterations: Vec<IterationReport>,
    /// Pictures' data, parallel to `iterations`.
    pub snapshots: Vec<Snapshot>,
}

impl LoopReport {
    /// The last model.
    pub fn final_model(&self) -> Option<&Svm> {
        self.snapshots.last().map(|s| &s.model)
    }
}
