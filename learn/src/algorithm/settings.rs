//! The loop's settings ([`Settings`], from the spec and documented defaults) and the feature
//! space it learns over (names and box from the spec's state and action variables).

use super::LoopError;
use crate::TrainConfig;
use safespec_lang::model::{Action, Domain, Model, ObjectiveKind, PropertyKind};

/// Loop settings. [`Settings::from_model`] gives the spec's values and documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Loop iterations after `S_0` (so `iterations + 1` models are trained and reported).
    pub iterations: usize,
    /// Seed of every random choice (policies, perturbations, falsification, calibration).
    pub seed: u64,
    /// Held-out grid points per feature axis.
    pub grid: usize,
    /// Random candidate policies per iteration (plus the previous choice and the spec's θ).
    pub candidates: usize,
    /// Candidate θ are the spec's θ plus a uniform offset in ±`spread` per component.
    pub spread: f64,
    /// Points of a sweep drive (physics scenes).
    pub sweep_points: usize,
    /// Steps of a rollout drive (expression dynamics).
    pub horizon: usize,
    /// Extra evenly spaced start states of rollout drives (besides the spec's `start`s).
    pub extra_starts: usize,
    /// Perturbations per new real point.
    pub perturb_count: usize,
    /// Perturbation half-width per feature, in the variables' units.
    pub radius: Vec<f64>,
    /// Simulated points closer than this to a real point are dropped (variables' units).
    pub exclusion_radius: f64,
    /// Perturb the operator's points before `S_0` (the seed's optional initial simulation).
    pub initial_sim: bool,
    /// Points the ensemble judges per falsification round.
    pub falsify_budget: usize,
    /// Random points among which the falsifier looks for safe-classified ones.
    pub falsify_pool: usize,
    /// Falsification rounds after each training (each retrains when it finds something).
    pub falsify_rounds: usize,
    /// Classifier settings (the spec's `classifier` block, scaling from the spec's ranges).
    pub train: TrainConfig,
    /// Feature points known safe from the spec's declared `safe` regions (a state derived safe
    /// is safe under every action): training points labelled safe from the start, like
    /// simulated safe points (real data keeps its priority). Empty by default.
    pub known_safe: Vec<Vec<f64>>,
}

/// Margin order statistic of the loop's threshold rule, used only when a calibration split is
/// asked for (`learn --calibration F`): small unsafe samples make k = 20 span them all.
pub const LOOP_MARGIN_K: usize = 5;

/// Default perturbation half-width as a fraction of a variable's range, where the spec gives none.
pub const DEFAULT_RADIUS_FRACTION: f64 = 0.05;

impl Settings {
    /// The spec's settings: perturbation count and state radii from `ensemble`, exclusion radius
    /// and classifier from `classifier`, held-out grid from a `heldout … grid N` property
    /// (default 40); actions (and states without a radius) are perturbed by
    /// [`DEFAULT_RADIUS_FRACTION`] of their range; 20 perturbations if the spec sets none.
    pub fn from_model(model: &Model, iterations: usize, seed: u64) -> Result<Settings, LoopError> {
        let (lo, hi) = feature_box(model)?;
        let n_state = model.states.len();
        let radius = lo
            .iter()
            .zip(&hi)
            .enumerate()
            .map(|(k, (l, h))| {
                let given = if k < n_state { model.ensemble.perturb_radius.get(k).copied().unwrap_or(0.0) } else { 0.0 };
                if given > 0.0 {
                    given
                } else {
                    DEFAULT_RADIUS_FRACTION * (h - l)
                }
            })
            .collect();
        let grid = model
            .properties
            .iter()
            .find_map(|p| match p.kind {
                PropertyKind::Heldout { grid: Some(g), .. } => Some(g as usize),
                _ => None,
            })
            .unwrap_or(40);
        let mut train = TrainConfig::from_settings(&model.classifier, seed);
        // The loop's unsafe points are few and spread (perturbations, far counterexamples): a
        // calibration split's tail gap then spans nearly all unsafe scores and calls everything
        // unsafe (measured on step_descent: accuracy 0.53). So the loop fits on all points, puts
        // the threshold just below every unsafe training score, and relies on falsification
        // (counterexamples become unsafe training points) for held-out FN = 0.
        train.calibration = 0.0;
        train.margin.k = LOOP_MARGIN_K;
        let offset = lo.iter().zip(&hi).map(|(l, h)| 0.5 * (l + h)).collect();
        let scale = lo.iter().zip(&hi).map(|(l, h)| if h > l { 0.5 * (h - l) } else { 1.0 }).collect();
        train.scaling = Some((offset, scale));
        Ok(Settings {
            iterations,
            seed,
            grid,
            candidates: 64,
            spread: 4.0 * model.search.trust_region,
            sweep_points: 15,
            horizon: match model.objective.as_ref().map(|o| &o.kind) {
                Some(ObjectiveKind::Return { horizon, .. }) => (*horizon as usize).max(1),
                _ => 1,
            },
            extra_starts: 4,
            perturb_count: if model.ensemble.perturb_count > 0 { model.ensemble.perturb_count as usize } else { 20 },
            radius,
            exclusion_radius: model.classifier.exclusion_radius,
            initial_sim: true,
            falsify_budget: 48,
            falsify_pool: 4000,
            falsify_rounds: 20,
            train,
            known_safe: Vec::new(),
        })
    }
}

/// The feature names of a model: state variables, then continuous actions.
pub fn feature_names(model: &Model) -> Vec<String> {
    model.states.iter().map(|s| s.name.clone()).chain(model.actions.iter().map(|a| a.name().to_string())).collect()
}

/// The feature box `(lo, hi)` from the spec's ranges; every variable must be bounded and numeric.
pub fn feature_box(model: &Model) -> Result<(Vec<f64>, Vec<f64>), LoopError> {
    let mut lo = Vec::new();
    let mut hi = Vec::new();
    for s in &model.states {
        let (l, h) = match s.domain {
            Domain::Real { lo, hi } => (lo, hi),
            Domain::Int { lo, hi } => (lo as f64, hi as f64),
            _ => return Err(LoopError::Unsupported(format!("state `{}` is not numeric: the safety function needs real features", s.name))),
        };
        lo.push(l);
        hi.push(h);
    }
    for a in &model.actions {
        match a {
            Action::Var { lo: l, hi: h, .. } => {
                lo.push(*l);
                hi.push(*h);
            }
            Action::Label { .. } => {
                return Err(LoopError::Unsupported("the loop needs continuous actions (`action u: real in [lo, hi]`)".into()))
            }
        }
    }
    if lo.iter().zip(&hi).any(|(l, h)| !(l.is_finite() && h.is_finite() && l <= h)) {
        return Err(LoopError::Unsupported("every state and action variable needs a finite range".into()));
    }
    Ok((lo, hi))
}
