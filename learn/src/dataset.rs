//! The training set of seed Algorithm 1 (Table 1): `X_real` (visited states — safe by
//! definition), `X_sim_safe` and `X_sim_unsafe` (ensemble-labelled perturbations of visited
//! states, e.g. from [`safespec_compiler::ensemble::perturb::label`]), pruned so that no simulated point lies
//! within the exclusion radius `r` of a real point (real data has priority; a simulated point
//! that coincides with a real one is always dropped). Distances are Euclidean on standardised
//! features `(x − offset) / scale`, the same standardisation the classifier uses.

use super::data::Labelled;
use super::error::LearnError;
use serde::Serialize;

/// Sizes after each step, for the learner's report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Sizes {
    /// Real (visited) points.
    pub real: usize,
    /// Simulated safe points before pruning.
    pub sim_safe: usize,
    /// Simulated unsafe points before pruning.
    pub sim_unsafe: usize,
    /// Simulated safe points dropped for being within `r` of a real point.
    pub pruned_safe: usize,
    /// Simulated unsafe points dropped for being within `r` of a real point.
    pub pruned_unsafe: usize,
    /// Points in the final training set.
    pub total: usize,
}

/// A training set with its sizes.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingSet {
    /// Real points first (label safe), then the kept simulated points in input order.
    pub data: Labelled,
    /// Sizes after each step.
    pub sizes: Sizes,
}

/// Build `T = X_real × {safe} ∪ X_sim_safe × {safe} ∪ X_sim_unsafe × {unsafe}` with pruning.
/// `sim` holds `(features, unsafe)`; `scale` is the per-feature standardisation scale.
pub fn build(
    features: Vec<String>,
    real: &[Vec<f64>],
    sim: &[(Vec<f64>, bool)],
    scale: &[f64],
    radius: f64,
) -> Result<TrainingSet, LearnError> {
    let d = features.len();
    if scale.len() != d || !scale.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(LearnError::Setting(format!("need {d} finite positive scales, got {scale:?}")));
    }
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(LearnError::Setting(format!("exclusion radius {radius} must be finite and ≥ 0")));
    }
    let inv: Vec<f64> = scale.iter().map(|s| 1.0 / s).collect();
    let std = |x: &[f64]| -> Vec<f64> { x.iter().zip(&inv).map(|(v, i)| v * i).collect() };
    let real_z: Vec<Vec<f64>> = real.iter().map(|x| std(x)).collect();
    let r2 = radius * radius;
    let near_real = |x: &[f64]| {
        let z = std(x);
        real_z.iter().any(|q| {
            let dist2: f64 = q.iter().zip(&z).map(|(a, b)| (a - b) * (a - b)).sum();
            dist2 < r2 || dist2 == 0.0
        })
    };
    let mut sizes = Sizes { real: real.len(), ..Sizes::default() };
    let mut data = Labelled { features, ..Labelled::default() };
    for x in real {
        data.x.push(x.clone());
        data.unsafe_.push(false);
    }
    for (x, u) in sim {
        if *u {
            sizes.sim_unsafe += 1;
        } else {
            sizes.sim_safe += 1;
        }
        if x.len() == d && near_real(x) {
            if *u {
                sizes.pruned_unsafe += 1;
            } else {
                sizes.pruned_safe += 1;
            }
            continue;
        }
        data.x.push(x.clone());
        data.unsafe_.push(*u);
    }
    data.validate()?;
    sizes.total = data.len();
    Ok(TrainingSet { data, sizes })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use safespec_compiler::rng::SplitMix64;

    proptest! {
        /// Against a brute-force reference: kept = exactly the simulated points at standardised
        /// distance ≥ r (and > 0) from every real point; real points are all kept, as safe.
        #[test]
        fn pruning_matches_brute_force(
            real in prop::collection::vec(prop::collection::vec(-3.0f64..3.0, 2), 0..8),
            sim in prop::collection::vec((prop::collection::vec(-3.0f64..3.0, 2), any::<bool>()), 0..40),
            r in 0.0f64..2.0, s0 in 0.5f64..3.0,
        ) {
            let scale = [s0, 1.0];
            let t = build(vec!["a".into(), "b".into()], &real, &sim, &scale, r).unwrap();
            let far = |x: &[f64]| real.iter().all(|q| {
                let d = (((q[0] - x[0]) / s0).powi(2) + (q[1] - x[1]).powi(2)).sqrt();
                d >= r && d > 0.0
            });
            let kept: Vec<&(Vec<f64>, bool)> = sim.iter().filter(|(x, _)| far(x)).collect();
            prop_assert_eq!(t.sizes.total, real.len() + kept.len());
            prop_assert_eq!(&t.data.x[..real.len()], &real[..]);
            prop_assert!(t.data.unsafe_[..real.len()].iter().all(|u| !u));
            for (i, (x, u)) in kept.iter().enumerate() {
                prop_assert_eq!(&t.data.x[real.len() + i], x);
                prop_assert_eq!(t.data.unsafe_[real.len() + i], *u);
            }
            prop_assert_eq!(t.sizes.sim_safe + t.sizes.sim_unsafe, sim.len());
            prop_assert_eq!(t.sizes.pruned_safe + t.sizes.pruned_unsafe, sim.len() - kept.len());
        }
    }

    #[test]
    fn real_point_wins_over_a_coinciding_unsafe_simulation_and_the_set_trains() {
        let real = vec![vec![0.0, 0.0]];
        let mut sim = vec![(vec![0.0, 0.0], true)];
        let mut rng = SplitMix64::unmixed(4);
        for _ in 0..200 {
            let x = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0;
            let y = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0;
            sim.push((vec![x, y], x + y > 1.0));
        }
        let t = build(vec!["x".into(), "y".into()], &real, &sim, &[1.0, 1.0], 0.0).unwrap();
        assert_eq!(t.sizes.pruned_unsafe, 1);
        let trained = crate::train(&t.data, &crate::TrainConfig::default()).unwrap();
        assert!(trained.model.is_safe(&[-1.5, -1.5]));
        assert!(t.data.x.iter().zip(&t.data.unsafe_).all(|(x, u)| !u || !trained.model.is_safe(x)));
        assert!(build(vec!["x".into()], &real, &sim, &[1.0, 1.0], 0.0).is_err());
        assert!(build(vec!["x".into(), "y".into()], &real, &sim, &[1.0, 1.0], f64::NAN).is_err());
    }
}
