//! Safe policy search for specs with expression dynamics (e.g. egg curling).
//!
//! * Policy: the spec's `policy { theta …; u = expr }`, actions clipped to their ranges. With
//!   `noise u = σ` the policy is Gaussian around that mean, truncated at ±[`TRUNCATION`]·σ: the
//!   objective is its expectation by a 16-node stratified quadrature of the truncated normal
//!   (common random numbers across steps), differentiated *pathwise* (u = μ_θ(x) + σε, dual
//!   numbers through μ) — exact for the quadrature, with none of a likelihood-ratio estimate's
//!   variance; margins are linearised at both ends of the band and the mean, and the sound
//!   check covers every action in the band; the real system draws truncated-normal actions.
//! * Objective: a closed form over θ, or the return of rollouts from the declared start states
//!   averaged over the plausible ensemble instances (a uniform prior over the plausible set).
//!   Gradients are exact, by forward-mode dual numbers through the compiled policy, dynamics and
//!   reward programs.
//! * Linearised margins: one per (start state, instance, step): the signed margin of the unsafe
//!   predicates on the state reached, with its θ-gradient.
//! * True check: *sound* over the whole plausible box, not just the instances — interval
//!   arithmetic through the rollout (policy, dynamics, unsafe predicates), bisecting the
//!   parameter box when undecided; undecided at the end counts as unsafe.
//! * The loop ([`run()`]) executes each accepted policy on the "real" system (the parameters'
//!   `true` values), records the transitions as observations, and prunes the plausible box with
//!   them, so later steps may be bolder — never bolder than the box allows.

//!
//! Layout: [`problem`] (the compiled problem and its rollouts), `objective` (objective,
//! linearised margins and the true check), `sound` (the interval proof), [`mod@run`] (the loop
//! with real executions and pruning).

mod objective;
pub mod problem;
pub mod run;
mod sound;

#[cfg(test)]
mod tests;

pub use problem::AnalyticProblem;
pub use run::{run, RunIteration, RunReport, RunSettings};
pub use safespec_compiler::policy::start_states;
pub use sound::Forever;

use crate::SearchError;
use safespec_compiler::expr::scalar::Dual;
use safespec_compiler::policy::MAX_THETA;
use safespec_compiler::rng::SplitMix64;
use safespec_lang::model::Model;

/// Dual numbers carrying one derivative per policy parameter θ.
type ThetaDual = Dual<MAX_THETA>;

/// A Gaussian policy's noise is truncated at ±`TRUNCATION`·σ: the safety check covers every
/// action in that band (a band of actions, not a point, goes into the interval proof), and the
/// real system draws from the truncated distribution.
pub const TRUNCATION: f64 = 3.0;

/// Stratified quadrature nodes of the standard normal truncated at ±[`TRUNCATION`]: the
/// midpoints in probability of `NODES` equally likely bins.
const NODES: usize = 16;

/// Φ(−[`TRUNCATION`]).
const TAIL: f64 = 0.001_349_898_031_630_094_6;

fn quadrature_nodes() -> Vec<f64> {
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    let m = NODES as f64;
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    (0..NODES).map(|j| safespec_compiler::observe::noise::normal_quantile(TAIL + (j as f64 + 0.5) / m * (1.0 - 2.0 * TAIL))).collect()
}

/// A search error from an evaluation failure.
fn eval_err(e: impl std::fmt::Display) -> SearchError {
    SearchError::Eval(e.to_string())
}

/// Steps of a rollout without a `return` objective: the `policy safe` property's horizon (default 1).
fn policy_horizon(model: &Model) -> usize {
    model
        .properties
        .iter()
        .find_map(|p| match p.kind {
            safespec_lang::model::PropertyKind::PolicySafe { horizon: Some(h) } => Some(h as usize),
            _ => None,
        })
        .unwrap_or(1)
}

/// The noise the real system adds to what is observed.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RealNoise {
    /// Uniform in [−b, b].
    Uniform(f64),
    /// `N(0, σ²)`.
    Gaussian(f64),
}

impl RealNoise {
    fn draw(self, rng: &mut SplitMix64) -> f64 {
        match self {
            RealNoise::Uniform(b) => b * (2.0 * rng.next_f64() - 1.0),
            RealNoise::Gaussian(s) => {
                // Box–Muller; 1 − U ∈ (0, 1] keeps the logarithm finite.
                let u1 = 1.0 - rng.next_f64();
                let u2 = rng.next_f64();
                s * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
        }
    }
}
