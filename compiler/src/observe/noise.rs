//! Observation-noise models for pruning, and the statistical tests behind them.
//!
//! * [`NoiseModel::Bounded`] — every observed next-state variable is within `b` of the truth
//!   (the spec's `observation_noise b`). A parameter is dropped only when some observation misses
//!   its prediction by more than `b`: deterministic, the true parameter is never lost.
//! * [`NoiseModel::Gaussian`] — independent `N(0, σ²)` noise on every observed next-state
//!   variable. No finite tolerance is certain, so pruning is stated at a *confidence* `1 − δ`:
//!   with probability ≥ `1 − δ` the true parameter survives **every** pruning of the run
//!   (whatever the order and the adaptively chosen actions of the observations). Two families of
//!   tests are applied, each with half of `δ`, union-bounded (Bonferroni) over at most
//!   `max_observations` observations and the `state_dims` next-state variables:
//!   1. *per observation*: drop θ if `|y_i − f_i(θ)| > k·σ` for one observation and variable;
//!   2. *mean residual*: drop θ if `|Σ_{i≤n} (y_i − f_i(θ))| > k·σ·√n` for one variable, over
//!      the first `n` observations (every prefix length `n` is one test of the union bound).
//!
//!   Both are exact, not asymptotic: at the true θ* the residual `y_i − f_i(θ*)` *is* the noise
//!   `ε_i`, which is `N(0, σ²)` and independent of everything observed before it, so
//!   `Σ_{i≤n} ε_i ~ N(0, nσ²)` for each fixed `n` even when the actions were chosen from earlier
//!   observations. With `2·N·d` events of probability `δ/(2Nd)` each, `k = Φ⁻¹(1 − δ/(4Nd))`.
//!   The mean test is what makes many noisy observations useful: its width shrinks like `1/√n`,
//!   while the per-observation test alone only intersects `±kσ` bands.

use thiserror::Error;

/// A Gaussian observation-noise model with a stated confidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianNoise {
    /// Standard deviation σ > 0 of the noise on each observed next-state variable.
    pub sigma: f64,
    /// Probability `1 − δ` (in (0, 1)) that the true parameters survive the whole run.
    pub confidence: f64,
    /// Union-bound size: at most this many observations are used in the run.
    pub max_observations: usize,
    /// Next-state variables per observation.
    pub state_dims: usize,
}

/// How observations deviate from the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoiseModel {
    /// Noise bounded by this value (uniform or worse, but never beyond it).
    Bounded(f64),
    /// Independent Gaussian noise, pruning at a confidence level.
    Gaussian(GaussianNoise),
}

/// A noise model that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum NoiseError {
    /// σ not finite or ≤ 0, confidence outside (0, 1), or no observations budgeted.
    #[error("invalid Gaussian noise model: {0}")]
    Invalid(String),
}

impl GaussianNoise {
    /// Check the fields.
    pub fn validate(&self) -> Result<(), NoiseError> {
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(NoiseError::Invalid(format!("σ must be a finite number > 0, got {}", self.sigma)));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(NoiseError::Invalid(format!("the confidence must lie strictly between 0 and 1, got {}", self.confidence)));
        }
        Ok(())
    }

    /// The multiplier k of σ shared by both test families (see the module doc).
    pub fn k(&self) -> f64 {
        let delta = 1.0 - self.confidence;
        #[expect(clippy::cast_precision_loss, reason = "small counts")]
        let events = 2.0 * self.max_observations.max(1) as f64 * self.state_dims.max(1) as f64;
        // Two-sided: each event has probability δ/events, split over both tails.
        normal_quantile_upper(delta / (2.0 * events))
    }

    /// The per-observation tolerance k·σ.
    pub fn single_tolerance(&self) -> f64 {
        self.k() * self.sigma
    }

    /// The bound on `|Σ residuals|` over `n` observations, k·σ·√n.
    pub fn sum_tolerance(&self, n: usize) -> f64 {
        #[expect(clippy::cast_precision_loss, reason = "small counts")]
        let n = n as f64;
        self.k() * self.sigma * n.sqrt()
    }
}

impl NoiseModel {
    /// The tolerance of one observation (the bound, or k·σ).
    pub fn single_tolerance(&self) -> f64 {
        match self {
            NoiseModel::Bounded(b) => *b,
            NoiseModel::Gaussian(g) => g.single_tolerance(),
        }
    }
}

/// The upper-tail quantile z with P(Z > z) = `p` for a standard normal Z (0 < p < 1), made a
/// little conservative (relative +1e-7, well above the approximation's error of ~1e-9) so a
/// rounding error never narrows a confidence band.
pub fn normal_quantile_upper(p: f64) -> f64 {
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let z = -acklam(p);
    if z > 0.0 {
        z * (1.0 + 1e-7)
    } else {
        z * (1.0 - 1e-7)
    }
}

/// The standard normal quantile Φ⁻¹(p) for 0 < p < 1 (relative error below 1.15e-9; for
/// quadrature nodes, not for confidence bands — use [`normal_quantile_upper`] there).
pub fn normal_quantile(p: f64) -> f64 {
    acklam(p.clamp(1e-300, 1.0 - 1e-16))
}

/// Acklam's rational approximation of the standard normal quantile Φ⁻¹(p) (relative error
/// below 1.15e-9 over (0, 1)).
fn acklam(p: f64) -> f64 {
    const A: [f64; 6] =
        [-3.969683028665376e1, 2.209460984245205e2, -2.759285104469687e2, 1.383_577_518_672_69e2, -3.066479806614716e1, 2.506628277459239];
    const B: [f64; 5] = [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] =
        [-7.784894002430293e-3, -3.223964580411365e-1, -2.400758277161838, -2.549732539343734, 4.374664141464968, 2.938163982698783];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let [a0, a1, a2, a3, a4, a5] = A;
    let [b0, b1, b2, b3, b4] = B;
    let [c0, c1, c2, c3, c4, c5] = C;
    let [d0, d1, d2, d3] = D;
    let tail = |q: f64| (((((c0 * q + c1) * q + c2) * q + c3) * q + c4) * q + c5) / ((((d0 * q + d1) * q + d2) * q + d3) * q + 1.0);
    let lo = 0.02425;
    if p < lo {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - lo {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((a0 * r + a1) * r + a2) * r + a3) * r + a4) * r + a5) * q / (((((b0 * r + b1) * r + b2) * r + b3) * r + b4) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic::AnalyticSim;
    use crate::ensemble::model_bounds;
    use crate::observe::prune::{consistent_gaussian, prune_with};
    use crate::observe::Observation;
    use crate::rng::SplitMix64;
    use crate::sim::Simulator;

    fn egg() -> safespec_lang::model::Model {
        let src = "spec t\nstate x: real in [0, 2] init 1\naction u: real in [0.1, 100]\nparam p: real in [0.5, 10] true 2\n\
                   dynamics {\n  x' = x - max(0, ln(p * u))\n}\nunsafe fallen: x < 0\nreward x'\n\
                   ensemble {\n  p: grid 16\n  verdict all\n  observation_noise 0.01\n  seed 1\n}\n";
        safespec_lang::check_source(src).model.unwrap()
    }

    fn gauss(rng: &mut SplitMix64) -> f64 {
        let u1 = 1.0 - rng.next_f64();
        let u2 = rng.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// `n` observations at random states and pushes (p u > 1 mostly), noise N(0, σ²).
    fn observations(sim: &AnalyticSim, n: usize, sigma: f64, seed: u64) -> Vec<Observation> {
        let mut rng = SplitMix64::new(seed, 3);
        (0..n)
            .map(|i| {
                let x = 1.0 + rng.next_f64();
                let u = 0.6 + 2.0 * rng.next_f64();
                let next = sim.step(&[x], &[u], &[2.0]).unwrap().next[0] + sigma * gauss(&mut rng);
                Observation { state: vec![x], action: vec![u], next: vec![next], line: i + 2 }
            })
            .collect()
    }

    #[test]
    fn true_parameter_survives_at_the_stated_confidence() {
        // Confidence 0.8 over 200 runs of 8 observations: at most 20 % may lose p = 2 (the
        // union bound makes the real rate far smaller); 0.8 keeps the test meaningful and fast.
        let model = egg();
        let sim = AnalyticSim::new(&model).unwrap();
        let g = GaussianNoise { sigma: 0.02, confidence: 0.8, max_observations: 8, state_dims: 1 };
        let mut lost = 0;
        for seed in 0..200 {
            let obs = observations(&sim, 8, 0.02, seed);
            match prune_with(&sim, &model, &model_bounds(&model), &obs, &NoiseModel::Gaussian(g)) {
                Ok(p) if p.bounds[0].lo <= 2.0 && 2.0 <= p.bounds[0].hi => {}
                _ => lost += 1,
            }
        }
        assert!(lost <= 40, "lost the true parameter in {lost} of 200 runs");
    }

    #[test]
    fn box_encloses_every_grid_point_passing_the_point_tests() {
        // Independent reference: the point tests on a fine grid of p; every passing p must lie
        // inside the pruned box (the box narrowing is sound), and the box is not much wider.
        let model = egg();
        let sim = AnalyticSim::new(&model).unwrap();
        for seed in 0..5 {
            let obs = observations(&sim, 12, 0.02, 100 + seed);
            let g = GaussianNoise { sigma: 0.02, confidence: 0.99, max_observations: 12, state_dims: 1 };
            let b = prune_with(&sim, &model, &model_bounds(&model), &obs, &NoiseModel::Gaussian(g)).unwrap().bounds[0];
            let pass: Vec<f64> = (0..=20000)
                .map(|i| 1.5 + f64::from(i) / 20000.0)
                .filter(|p| (1..=obs.len()).all(|n| consistent_gaussian(&sim, &obs[..n], &[*p], &g)))
                .collect();
            let (lo, hi) = (pass[0], pass[pass.len() - 1]);
            assert!(b.lo <= lo && hi <= b.hi, "seed {seed}: box {b:?} misses passing points [{lo}, {hi}]");
            assert!(b.width() <= (hi - lo) + 1e-3, "seed {seed}: box {b:?} much wider than [{lo}, {hi}]");
        }
    }

    #[test]
    fn residual_sum_test_narrows_more_than_per_observation_bands() {
        let model = egg();
        let sim = AnalyticSim::new(&model).unwrap();
        let obs = observations(&sim, 40, 0.02, 7);
        let g = GaussianNoise { sigma: 0.02, confidence: 0.99, max_observations: 40, state_dims: 1 };
        let both = prune_with(&sim, &model, &model_bounds(&model), &obs, &NoiseModel::Gaussian(g)).unwrap().bounds[0];
        let bands = prune_with(&sim, &model, &model_bounds(&model), &obs, &NoiseModel::Bounded(g.single_tolerance())).unwrap().bounds[0];
        assert!(both.width() < 0.7 * bands.width(), "sum test {both:?} vs bands {bands:?}");
        assert!(both.lo <= 2.0 && 2.0 <= both.hi);
    }

    #[test]
    fn invalid_gaussian_model_is_an_error_not_a_panic() {
        let model = egg();
        let sim = AnalyticSim::new(&model).unwrap();
        let g = GaussianNoise { sigma: -1.0, confidence: 0.99, max_observations: 1, state_dims: 1 };
        assert!(prune_with(&sim, &model, &model_bounds(&model), &[], &NoiseModel::Gaussian(g)).is_err());
    }

    #[test]
    fn quantiles_match_tables() {
        for (p, z) in
            [(0.5, 0.0), (0.025, 1.959963984540054), (0.005, 2.5758293035489), (0.0005, 3.2905267314919), (1e-6, 4.753424308822899)]
        {
            let got = normal_quantile_upper(p);
            assert!((got - z).abs() <= 1e-6 * z.max(1.0), "p {p}: {got} vs {z}");
            assert!(got >= z - 1e-12, "must not be below the exact quantile");
        }
    }

    #[test]
    fn k_grows_with_the_union_bound() {
        let g = GaussianNoise { sigma: 0.02, confidence: 0.99, max_observations: 1, state_dims: 1 };
        let g10 = GaussianNoise { max_observations: 10, ..g };
        // δ = 0.01 over 2 events, two-sided: Φ⁻¹(1 − 0.0025) ≈ 2.807.
        assert!((g.k() - 2.807033768).abs() < 1e-5, "{}", g.k());
        assert!(g10.k() > g.k());
        assert!((g10.sum_tolerance(4) - 2.0 * g10.single_tolerance()).abs() < 1e-12);
        assert!(GaussianNoise { sigma: 0.0, ..g }.validate().is_err());
        assert!(GaussianNoise { confidence: 1.0, ..g }.validate().is_err());
    }
}
