//! Safe steps whose margins come from a learned NP-SVM safety classifier (seed 5.3 with the
//! `S` of Algorithm 1) instead of the ensemble.
//!
//! The classifier calls a state-action point safe only if `decision(z) < threshold`, with
//! features `z = [state; action]` ([`feature_names`], the order safespec's learning loop uses).
//! Its margin at a visited state `x` is `g(x, θ) = threshold − decision([x; π_θ(x)])`, positive
//! where safe. The QP linearises `g` in θ by central finite differences through the policy
//! (step `1e-6 · max(1, |θ_k|)`; the states are held fixed at those the current policy visits).
//! For a Gaussian policy the classifier is asked at the mean and at both ends of the truncated
//! band (a classifier need not be monotone in the action, so this is a check at three actions,
//! not a proof over the band; the wrapped sound check still covers the whole band).
//! The true re-check of a candidate evaluates the classifier's exact, non-linearised decision at
//! the states the *candidate* visits (fresh states for horizons above 1), and — when the wrapped
//! problem has one — also its own check (the sound interval proof, or the ensemble verdict), so
//! a classifier can make the search more cautious but never bolder than the ensemble allows.

use super::qp::Linearised;
use super::{SearchError, SearchProblem};
use safespec_runtime::svm::Svm;

/// The classifier features of a model: state variables, then action variables.
pub fn feature_names(model: &safespec_lang::model::Model) -> Vec<String> {
    model.states.iter().map(|s| s.name.clone()).chain(model.actions.iter().map(|a| a.name().to_string())).collect()
}

/// What a problem tells about the states its policy visits.
pub trait PolicyStates {
    /// The states at which the policy acts under θ (start states and, for longer horizons, the
    /// states reached under the plausible instances).
    fn visited_states(&self, theta: &[f64]) -> Result<Vec<Vec<f64>>, SearchError>;
    /// The (clipped) action the policy takes in `state`.
    fn policy_action(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, SearchError>;
    /// The actions at which the classifier is asked in `state`: the policy's action, and for a
    /// Gaussian policy also both ends of its truncated band.
    fn policy_band(&self, state: &[f64], theta: &[f64]) -> Result<Vec<Vec<f64>>, SearchError> {
        Ok(vec![self.policy_action(state, theta)?])
    }
}

/// A problem whose margins come from `svm`.
pub struct ClassifierProblem<'a> {
    inner: &'a dyn SearchProblem,
    states: &'a dyn PolicyStates,
    svm: &'a Svm,
    ensemble_check: bool,
}

impl<'a> ClassifierProblem<'a> {
    /// Wrap `inner` (its objective, and its safety check when `ensemble_check`); `features`
    /// are the spec's state then action names, which must be the classifier's features.
    pub fn new(
        inner: &'a dyn SearchProblem,
        states: &'a dyn PolicyStates,
        svm: &'a Svm,
        features: &[String],
        ensemble_check: bool,
    ) -> Result<ClassifierProblem<'a>, SearchError> {
        if svm.file().features != features {
            return Err(SearchError::Unsupported(format!(
                "the classifier's features [{}] are not the spec's state and action variables [{}]",
                svm.file().features.join(", "),
                features.join(", ")
            )));
        }
        Ok(ClassifierProblem { inner, states, svm, ensemble_check })
    }

    /// `threshold − decision` at `state` under θ, one per action of the policy's band (NaN
    /// decisions give −∞: unsafe).
    pub fn margins(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, SearchError> {
        let band = self.states.policy_band(state, theta)?;
        Ok(band
            .into_iter()
            .map(|a| {
                let mut z = state.to_vec();
                z.extend(a);
                let d = self.svm.decision(&z);
                if d.is_finite() {
                    self.svm.threshold() - d
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect())
    }
}

fn fd_step(t: f64) -> f64 {
    1e-6 * t.abs().max(1.0)
}

impl SearchProblem for ClassifierProblem<'_> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    fn objective(&self, theta: &[f64]) -> Result<(f64, Vec<f64>), SearchError> {
        self.inner.objective(theta)
    }

    fn constraints(&self, theta: &[f64]) -> Result<Vec<Linearised>, SearchError> {
        let mut out = Vec::new();
        for x in self.states.visited_states(theta)? {
            let values = self.margins(&x, theta)?;
            if values.iter().any(|v| !v.is_finite()) {
                return Err(SearchError::Eval(format!("the classifier cannot evaluate the state {x:?}")));
            }
            let mut gradients = vec![Vec::with_capacity(theta.len()); values.len()];
            for k in 0..theta.len() {
                let h = fd_step(theta.get(k).copied().unwrap_or(0.0));
                let (mut up, mut down) = (theta.to_vec(), theta.to_vec());
                if let (Some(u), Some(d)) = (up.get_mut(k), down.get_mut(k)) {
                    *u += h;
                    *d -= h;
                }
                let (mu, md) = (self.margins(&x, &up)?, self.margins(&x, &down)?);
                for ((g, a), b) in gradients.iter_mut().zip(&mu).zip(&md) {
                    let v = (a - b) / (2.0 * h);
                    g.push(if v.is_finite() { v } else { 0.0 });
                }
            }
            out.extend(values.into_iter().zip(gradients).map(|(value, gradient)| Linearised { value, gradient }));
        }
        Ok(out)
    }

    fn is_safe(&self, theta: &[f64]) -> Result<bool, SearchError> {
        for x in self.states.visited_states(theta)? {
            for a in self.states.policy_band(&x, theta)? {
                let mut z = x.clone();
                z.extend(a);
                if !self.svm.is_safe(&z) {
                    return Ok(false);
                }
            }
        }
        if self.ensemble_check {
            return self.inner.is_safe(theta);
        }
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic::{run, AnalyticProblem, RunSettings};
    use safespec_compiler::analytic::AnalyticSim;
    use safespec_learn::{train, Labelled, TrainConfig};

    fn egg() -> safespec_lang::model::Model {
        let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/egg_curling.safe")).unwrap();
        safespec_lang::check_source(&src).model.unwrap()
    }

    /// An NP-SVM over (x, u) labelled by the declared ensemble (unsafe when p = 10 pushes the egg
    /// off), on the part of the action range near the safe boundary.
    fn classifier() -> Svm {
        let n = 24;
        let mut data = Labelled { features: vec!["x".into(), "u".into()], ..Labelled::default() };
        for i in 0..=n {
            for k in 0..=n {
                let x = 2.0 * f64::from(i) / f64::from(n);
                let u = 0.1 + 2.9 * f64::from(k) / f64::from(n);
                data.x.push(vec![x, u]);
                data.unsafe_.push(x - f64::max(0.0, (10.0 * u).ln()) < 0.0);
            }
        }
        train(&data, &TrainConfig::default()).unwrap().model
    }

    #[test]
    fn classifier_steps_are_safe_for_the_classifier_and_the_sound_check() {
        let model = egg();
        let svm = classifier();
        let mut s = RunSettings::from_model(&model);
        s.explore = false;
        s.iterations = 8;
        s.classifier = Some(svm.clone());
        let r = run(&model, &[], &s).unwrap();
        let sim = AnalyticSim::new(&model).unwrap();
        let plain = AnalyticProblem::new(&model, &sim, r.plausible.clone(), Vec::new()).unwrap();
        for it in &r.iterations {
            let u = plain.action_at(&[1.0], &it.theta).unwrap()[0];
            assert!(svm.is_safe(&[1.0, u]), "classifier calls the step to u = {u} unsafe");
            assert!(plain.is_safe(&it.theta).unwrap(), "the sound check fails at u = {u}");
        }
        let u = r.actions[0].1[0];
        assert!(u <= std::f64::consts::E / 10.0 + 1e-12, "{u}");
        assert!(r.iterations.iter().any(|i| i.step.accepted), "no step taken");
    }

    #[test]
    fn feature_mismatch_is_reported() {
        let model = egg();
        let sim = AnalyticSim::new(&model).unwrap();
        let p = AnalyticProblem::new(&model, &sim, safespec_compiler::ensemble::model_bounds(&model), Vec::new()).unwrap();
        let svm = classifier();
        let wrong = vec!["u".to_string(), "x".to_string()];
        assert!(matches!(ClassifierProblem::new(&p, &p, &svm, &wrong, true), Err(SearchError::Unsupported(_))));
        assert!(ClassifierProblem::new(&p, &p, &svm, &feature_names(&model), true).is_ok());
    }
}
