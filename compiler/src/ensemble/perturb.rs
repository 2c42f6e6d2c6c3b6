//! Local perturbations of a real state, labelled by the ensemble (seed Algorithm 1, line 9):
//! the simulated data of the safety-function learner come only from a small neighbourhood of
//! states actually visited, because far simulations are less trustworthy.

use super::{Ensemble, EnsembleError};
use crate::expr::Interval;
use crate::rng::SplitMix64;

/// A perturbed state with the ensemble's verdict for the given action.
#[derive(Debug, Clone, PartialEq)]
pub struct Labelled {
    /// The perturbed state.
    pub state: Vec<f64>,
    /// The ensemble's verdict.
    pub safe: bool,
    /// Instances that simulated safely.
    pub safe_instances: usize,
}

/// `count` states uniform in `state ± radius` (per variable), clamped to the state `domain`;
/// deterministic for `seed`.
pub fn perturb(state: &[f64], radius: &[f64], domain: &[Interval], count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = SplitMix64::new(seed, 0x9E27);
    (0..count)
        .map(|_| {
            state
                .iter()
                .enumerate()
                .map(|(i, x)| {
                    let r = radius.get(i).copied().unwrap_or(0.0);
                    let v = x + r * (2.0 * rng.next_f64() - 1.0);
                    domain.get(i).map_or(v, |d| v.clamp(d.lo, d.hi))
                })
                .collect()
        })
        .collect()
}

/// Perturb `state` and label each perturbed state by the ensemble's verdict for `action`.
pub fn label(
    ens: &Ensemble<'_>,
    state: &[f64],
    action: &[f64],
    radius: &[f64],
    domain: &[Interval],
    count: usize,
    seed: u64,
) -> Result<Vec<Labelled>, EnsembleError> {
    perturb(state, radius, domain, count, seed)
        .into_iter()
        .map(|s| {
            let j = ens.judge(&s, action)?;
            Ok(Labelled { state: s, safe: j.safe, safe_instances: j.safe_instances })
        })
        .collect()
}
