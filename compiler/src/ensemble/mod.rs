//! The cautious-simulator ensemble: parameter instances from the spec's sampling, combined by
//! the spec's verdict — `all` (safe only if every instance is safe), `fraction >= s`, or
//! `sound` (proven for every parameter value in the plausible box) — plus perturbation
//! labelling and safe action sets.
//!
//! Everything talks to the [`Simulator`] trait; the interval-based parts (the `sound` verdict,
//! sound action intervals) additionally need [`Simulator::interval`].

pub mod actions;
pub mod perturb;
pub mod sampling;
pub mod sound;

use crate::expr::Interval;
use crate::sim::{Outcome, SimError, Simulator};
use rayon::prelude::*;
use safespec_lang::model::{Certificate, Model, Scenario, Verdict};
use sound::{SoundLimits, SoundVerdict};

pub use sampling::SamplingError;

/// Why an ensemble operation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnsembleError {
    /// Instances could not be generated.
    #[error(transparent)]
    Sampling(#[from] SamplingError),
    /// The `sound` verdict needs interval evaluation, which this simulator does not offer.
    #[error("verdict `sound` needs expression dynamics (interval evaluation); this simulator has none")]
    SoundUnavailable,
    /// A vector had the wrong length.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// A simulator with its plausible parameter box, instances and verdict rule.
pub struct Ensemble<'a> {
    /// The simulator.
    pub sim: &'a dyn Simulator,
    /// The plausible parameter box (the spec's ranges, or narrowed by observations).
    pub bounds: Vec<Interval>,
    /// Instances (parameter vectors) sampled inside `bounds`.
    pub instances: Vec<Vec<f64>>,
    /// How instance verdicts combine.
    pub verdict: Verdict,
    /// Limits of the sound verdict's bisection.
    pub limits: SoundLimits,
    /// The spec's scenario certificate, when it declares one (then `instances` are i.i.d.
    /// uniform draws and `verdict` is `all`).
    pub scenario: Option<Scenario>,
}

impl Ensemble<'_> {
    /// The certificate an approval on all current `instances` carries, when the spec declares
    /// a scenario verdict.
    pub fn certificate(&self) -> Option<Certificate> {
        self.scenario.map(|s| s.certificate(self.instances.len()))
    }
}

/// The ensemble's judgement of one (state, action).
#[derive(Debug, Clone, PartialEq)]
pub struct Judgement {
    /// The verdict.
    pub safe: bool,
    /// Which rule produced it.
    pub mode: Verdict,
    /// Instances that simulated safely.
    pub safe_instances: usize,
    /// Instances in the ensemble.
    pub instances: usize,
    /// For `sound`: the decision with its witness.
    pub sound: Option<SoundVerdict>,
}

/// The box of a model's declared parameter ranges.
pub fn model_bounds(model: &Model) -> Vec<Interval> {
    model.params.iter().map(|p| Interval::new(p.lo, p.hi)).collect()
}

/// Whether `safe` out of `n` instances pass `verdict` (`sound` is decided elsewhere; here it
/// behaves like `all`).
pub fn combine(verdict: Verdict, safe: usize, n: usize) -> bool {
    match verdict {
        Verdict::All | Verdict::Sound => safe == n,
        #[expect(clippy::cast_precision_loss, reason = "instance counts are small")]
        Verdict::Fraction(s) => n > 0 && (safe as f64) >= s * n as f64,
    }
}

impl<'a> Ensemble<'a> {
    /// The ensemble the spec declares, over `bounds` (the declared ranges, or a pruned box).
    pub fn new(sim: &'a dyn Simulator, model: &Model, bounds: Vec<Interval>) -> Result<Self, EnsembleError> {
        let instances = sampling::model_instances(&model.ensemble, &bounds)?;
        Ok(Ensemble {
            sim,
            bounds,
            instances,
            verdict: model.ensemble.verdict,
            limits: SoundLimits::default(),
            scenario: model.ensemble.scenario,
        })
    }

    /// Every instance's outcome (in instance order; computed in parallel).
    pub fn outcomes(&self, state: &[f64], action: &[f64]) -> Vec<Result<Outcome, SimError>> {
        self.instances.par_iter().map(|p| self.sim.step(state, action, p)).collect()
    }

    /// Judge one (state, action). A simulation error counts as unsafe (cautious).
    pub fn judge(&self, state: &[f64], action: &[f64]) -> Result<Judgement, EnsembleError> {
        let outcomes = self.outcomes(state, action);
        if let Some(Err(e @ SimError::Dimension { .. })) = outcomes.first() {
            return Err(e.clone().into());
        }
        let safe_instances = outcomes.iter().filter(|o| o.as_ref().is_ok_and(Outcome::is_safe)).count();
        let n = outcomes.len();
        let mut j =
            Judgement { safe: combine(self.verdict, safe_instances, n), mode: self.verdict, safe_instances, instances: n, sound: None };
        if self.verdict == Verdict::Sound {
            let isim = self.sim.interval().ok_or(EnsembleError::SoundUnavailable)?;
            let a: Vec<Interval> = action.iter().map(|v| Interval::point(*v)).collect();
            let v = sound::decide(isim, self.sim, state, &a, &self.bounds, self.limits);
            j.safe = v.is_safe() && j.safe;
            j.sound = Some(v);
        }
        Ok(j)
    }
}
