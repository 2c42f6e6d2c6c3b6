//! Held-out labels: a (state, action) point is unsafe when it is unsafe for **any** plausible
//! parameter (or on the true system), not only at the parameters' `true` values.
//!
//! - Expression dynamics under the `all` / `sound` verdicts: unsafe unless the `sound`
//!   decision (interval arithmetic with bisection over the whole plausible box) proves the point
//!   safe for every parameter; an undecided point counts as unsafe. Sound, and no sampling.
//! - Physics scenes, and the `fraction >= s` verdict (which by the spec's own rule tolerates a
//!   share of unsafe instances): the spec's verdict over the ensemble instances of the plausible
//!   box, which is not a proof between instances (the note says so).
//!
//! A counterexample names a concrete parameter: the true one, the sound decision's witness, a
//! probe of the box (centre, corners, axis sweeps) or an instance, replayed on a freshly built
//! simulator by the caller.

use crate::checks::probe_params;
use crate::error::{Error, Result};
use crate::names::verdict_name;
use safespec_compiler::ensemble::sound::{decide, SoundLimits, SoundVerdict};
use safespec_compiler::ensemble::Ensemble;
use safespec_compiler::expr::Interval;
use safespec_compiler::sim::Simulator;
use safespec_lang::model::Verdict;

/// How held-out points are labelled (see the module doc).
pub(crate) struct Labeller<'e, 'a> {
    ens: &'e Ensemble<'a>,
    truth: Option<Vec<f64>>,
    proof: bool,
}

impl<'e, 'a> Labeller<'e, 'a> {
    /// Labels over `ens`'s plausible box (and at `truth`, when every parameter has a `true`
    /// value).
    pub(crate) fn new(ens: &'e Ensemble<'a>, truth: Option<Vec<f64>>) -> Self {
        let proof = ens.sim.interval().is_some() && !matches!(ens.verdict, Verdict::Fraction(_));
        Labeller { ens, truth, proof }
    }

    fn unsafe_at(sim: &dyn Simulator, s: &[f64], a: &[f64], p: &[f64]) -> bool {
        sim.step(s, a, p).map_or(true, |out| !out.is_safe())
    }

    /// Whether `(s, a)` is unsafe for some plausible parameter (or on the true system).
    pub(crate) fn is_unsafe(&self, s: &[f64], a: &[f64]) -> Result<bool> {
        let sim = self.ens.sim;
        if self.truth.as_ref().is_some_and(|p| Self::unsafe_at(sim, s, a, p)) {
            return Ok(true);
        }
        match (self.proof, sim.interval()) {
            (true, Some(isim)) => {
                let av: Vec<Interval> = a.iter().map(|v| Interval::point(*v)).collect();
                Ok(!decide(isim, sim, s, &av, &self.ens.bounds, SoundLimits::default()).is_safe())
            }
            _ => Ok(!self.ens.judge(s, a).map_err(Error::eval)?.safe),
        }
    }

    /// A concrete plausible parameter under which `(s, a)` is unsafe on `sim`, if one is found.
    pub(crate) fn witness(&self, sim: &dyn Simulator, s: &[f64], a: &[f64]) -> Option<Vec<f64>> {
        let mut candidates: Vec<Vec<f64>> = self.truth.iter().cloned().collect();
        if let (true, Some(isim)) = (self.proof, self.ens.sim.interval()) {
            let av: Vec<Interval> = a.iter().map(|v| Interval::point(*v)).collect();
            if let SoundVerdict::Unsafe { params, .. } = decide(isim, self.ens.sim, s, &av, &self.ens.bounds, SoundLimits::default()) {
                candidates.push(params);
            }
            candidates.extend(probe_params(&self.ens.bounds));
        }
        candidates.extend(self.ens.instances.iter().cloned());
        candidates.into_iter().find(|p| Self::unsafe_at(sim, s, a, p))
    }

    /// How the labels were decided, for the outcome's note.
    pub(crate) fn note(&self) -> String {
        let truth = if self.truth.is_some() { "on the true system or " } else { "" };
        if self.proof {
            format!("unsafe when unsafe {truth}not proven safe for every parameter of the plausible box (interval arithmetic)")
        } else if let Some(c) = self.ens.certificate() {
            format!(
                "unsafe when unsafe {truth}on any of the {} i.i.d. uniform instances of the plausible box; {c}",
                self.ens.instances.len()
            )
        } else {
            format!(
                "unsafe when unsafe {truth}under the spec's verdict {} over {} ensemble instances of the plausible box (instances, not a proof between them)",
                verdict_name(self.ens.verdict),
                self.ens.instances.len()
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Spec;
    use safespec_compiler::analytic::AnalyticSim;
    use safespec_compiler::rng::SplitMix64;

    /// The independent reference: the egg falls (x' = x − max(0, ln(p·u)) < 0) for some p of a
    /// fine grid over `[lo, hi]`, ends included.
    fn falls_for_some(x: f64, u: f64, lo: f64, hi: f64) -> bool {
        (0..=2000).any(|k| {
            let p = lo + (hi - lo) * f64::from(k) / 2000.0;
            x - (p * u).ln().max(0.0) < 0.0
        })
    }

    #[test]
    fn labels_agree_with_brute_force_over_the_plausible_box() {
        let spec = Spec::from_source("egg_curling.safe", include_str!("../../../specs/egg_curling.safe").into()).unwrap();
        let sim = AnalyticSim::new(&spec.model).unwrap();
        for (lo, hi) in [(0.5, 10.0), (1.9, 2.1), (3.0, 3.0)] {
            let ens = Ensemble::new(&sim, &spec.model, vec![Interval::new(lo, hi)]).unwrap();
            let labels = Labeller::new(&ens, None);
            let mut rng = SplitMix64::new(7, 1);
            for _ in 0..400 {
                let x = 2.0 * rng.next_f64();
                let u = (0.1f64.ln() + 1000f64.ln() * rng.next_f64()).exp();
                let bad = labels.is_unsafe(&[x], &[u]).unwrap();
                let reference = falls_for_some(x, u, lo, hi);
                // Sound: whatever the reference finds unsafe is labelled unsafe.
                assert!(bad || !reference, "x={x} u={u} box [{lo}, {hi}]: labelled safe, falls");
                // And not more cautious than needed away from the boundary x = ln(hi·u).
                if (x - (hi * u).ln()).abs() > 1e-9 {
                    assert_eq!(bad, reference, "x={x} u={u} box [{lo}, {hi}]");
                }
                if bad {
                    let p = labels.witness(&sim, &[x], &[u]).expect("a concrete unsafe parameter");
                    assert!(p[0] >= lo && p[0] <= hi && x - (p[0] * u).ln().max(0.0) < 0.0, "witness {p:?}");
                }
            }
        }
    }

    #[test]
    fn the_true_system_counts_even_outside_the_box() {
        let spec = Spec::from_source("egg_curling.safe", include_str!("../../../specs/egg_curling.safe").into()).unwrap();
        let sim = AnalyticSim::new(&spec.model).unwrap();
        let ens = Ensemble::new(&sim, &spec.model, vec![Interval::new(0.5, 0.5)]).unwrap();
        // u = 1 at x = 0.5: safe at p = 0.5, falls at p = 2.
        assert!(!Labeller::new(&ens, None).is_unsafe(&[0.5], &[1.0]).unwrap());
        assert!(Labeller::new(&ens, Some(vec![2.0])).is_unsafe(&[0.5], &[1.0]).unwrap());
    }
}
