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
//! [`super::threshold`] rule for `classifier train`) either has too few unsafe points or a tail
//! gap that spans them all: measured on step_descent with the spec's 20 % split, k = 20 called
//! everything unsafe (accuracy 0.41), k = 5 gave 0.87 / precision 0.76, and once the falsifier
//! also searched the far field the split version fell to 0.53. So the loop fits on every point
//! and thresholds just below every unsafe training score; held-out FN = 0 comes from
//! falsification: up to 20 rounds of 48 ensemble calls (half the candidates at the boundary,
//! half far from every safe training point, from a pool that is half near the data and half
//! over the whole box — an RBF model's far-field verdict is its bias, which can be "safe").
//!
//! # Measured (release build, 2 cores, seed 0)
//! `safespec learn specs/step_descent.safe --real specs/step_descent_operator.csv --iterations 3`
//! (35 operator points, 24 instances, `fraction >= 0.7`, 40 × 40 held-out grid, 128 s):
//! held-out FN 0 / 0 / 0 / 0, accuracy 0.931 / 0.926 / 0.929 / 0.931, precision 0.854 / 0.846 /
//! 0.850 / 0.855 for S0 … S3 (the seed: accuracy 0.70 / 0.82 / 0.81, precision 0.42 / 0.66 / 0.69).
//! Of S3's 110 false positives, 64 are cells the cautious ensemble itself calls unsafe (the
//! caution of ±10 % mass/centre of mass and `fraction >= 0.7`): against true-parameter labels no
//! classifier of this ensemble can beat accuracy 0.96 / precision 0.91 without pruning the
//! ensemble by the real observations (seed 6.1, not done in this loop); the other 46 are a
//! one-cell band along the boundary. A sharper kernel (`--gamma 4`: 0.946 / 0.884 at S0) cost
//! a held-out FN in S0, and with `--radius a=0.25` S0 had 1 held-out FN too: FN = 0 rests on the
//! falsifier's budget, not on a proof. Egg curling needs `--scaling data --radius u=0.2`: with
//! the spec's scaling its safe pushes (u ≤ e^x / 10 for the cautious ensemble) are a sliver of
//! u ∈ [0.1, 100] that the RBF cannot resolve, and every model calls everything unsafe.

use super::dataset::{self, Sizes};
use super::real::RealData;
use super::{evaluate, train, Evaluation, Labelled, LearnError, TrainConfig};
use safespec_compiler::rng::SplitMix64;
use safespec_compiler::ensemble::{model_bounds, Ensemble, EnsembleError};
use safespec_compiler::policy::PolicyPrograms;
use safespec_compiler::sim::Simulator;
use rayon::prelude::*;
use safespec_lang::ast::Sense;
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Action, Domain, Dynamics, Model, ObjectiveKind, PropertyKind};
use safespec_runtime::svm::Svm;
use serde::Serialize;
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

/// The learning problem: the spec, its simulator, the cautious ensemble and the "real" system.
pub struct Learner<'a> {
    model: &'a Model,
    sim: &'a dyn Simulator,
    ens: Ensemble<'a>,
    truth: Vec<f64>,
    nominal: Vec<Vec<f64>>,
    policy: PolicyPrograms,
    features: Vec<String>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    n_state: usize,
    mode: DriveMode,
    starts: Vec<Vec<f64>>,
}

impl<'a> Learner<'a> {
    /// Bind a continuous spec with a parameterised policy and `true` parameter values.
    pub fn new(model: &'a Model, sim: &'a dyn Simulator, extra_starts: usize) -> Result<Learner<'a>, LoopError> {
        let (lo, hi) = feature_box(model)?;
        let truth: Vec<f64> = model
            .params
            .iter()
            .map(|p| {
                p.true_value.ok_or_else(|| {
                    LoopError::Unsupported(format!("parameter `{}` has no `true` value: the benchmark's \"real\" system needs one", p.name))
                })
            })
            .collect::<Result<_, _>>()?;
        let policy = PolicyPrograms::new(model).map_err(|e| LoopError::Unsupported(e.to_string()))?;
        let ens = Ensemble::new(sim, model, model_bounds(model))?;
        if ens.instances.is_empty() {
            return Err(LoopError::Unsupported("the ensemble has no instances".into()));
        }
        // Planning instances (objective estimates, rollout predictions): up to 8 spread over the ensemble.
        let step = ens.instances.len().div_ceil(8).max(1);
        let nominal: Vec<Vec<f64>> = ens.instances.iter().step_by(step).cloned().collect();
        let mode = if matches!(model.dynamics, Dynamics::Scene(_)) { DriveMode::Sweep } else { DriveMode::Rollout };
        let n_state = model.states.len();
        let mut starts = safespec_compiler::policy::start_states(model).map_err(|e| LoopError::Unsupported(e.to_string()))?;
        if mode == DriveMode::Rollout {
            for k in 0..extra_starts {
                let t = (k as f64 + 1.0) / (extra_starts as f64 + 1.0);
                starts.push(lo.iter().zip(&hi).take(n_state).map(|(l, h)| l + t * (h - l)).collect());
            }
        }
        if n_state == 0 {
            return Err(LoopError::Unsupported("the spec has no state variables".into()));
        }
        Ok(Learner { model, sim, ens, truth, nominal, policy, features: feature_names(model), lo, hi, n_state, mode, starts })
    }

    /// Feature names (states, then actions).
    pub fn features(&self) -> &[String] {
        &self.features
    }

    /// The feature box.
    pub fn feature_box(&self) -> (&[f64], &[f64]) {
        (&self.lo, &self.hi)
    }

    fn split<'x>(&self, f: &'x [f64]) -> (&'x [f64], &'x [f64]) {
        f.split_at_checked(self.n_state).unwrap_or((f, &[]))
    }

    fn join(state: &[f64], action: &[f64]) -> Vec<f64> {
        state.iter().chain(action).copied().collect()
    }

    /// The real system's verdict (a simulation error counts as unsafe).
    pub fn truly_safe(&self, f: &[f64]) -> bool {
        let (s, a) = self.split(f);
        self.sim.step(s, a, &self.truth).is_ok_and(|o| o.is_safe())
    }

    /// The cautious ensemble's verdict.
    pub fn ensemble_safe(&self, f: &[f64]) -> Result<bool, LoopError> {
        let (s, a) = self.split(f);
        Ok(self.ens.judge(s, a)?.safe)
    }

    /// A `grid`-per-axis grid over the feature box labelled by the real system.
    pub fn heldout(&self, grid: usize) -> Result<Labelled, LoopError> {
        let d = self.features.len();
        let g = grid.max(2);
        let total = (0..d).try_fold(1usize, |acc, _| acc.checked_mul(g)).filter(|n| *n <= 4_000_000);
        let Some(total) = total else {
            return Err(LoopError::Unsupported(format!("a held-out grid of {g}^{d} points is too large")));
        };
        let points: Vec<Vec<f64>> = (0..total)
            .map(|mut i| {
                (0..d)
                    .map(|k| {
                        let j = i % g;
                        i /= g;
                        let (l, h) = (self.lo.get(k).copied().unwrap_or(0.0), self.hi.get(k).copied().unwrap_or(0.0));
                        l + (h - l) * j as f64 / (g - 1) as f64
                    })
                    .collect()
            })
            .collect();
        let unsafe_: Vec<bool> = points.par_iter().map(|f| !self.truly_safe(f)).collect();
        Ok(Labelled { features: self.features.clone(), x: points, unsafe_, lines: Vec::new() })
    }

    fn action(&self, state: &[f64], theta: &[f64]) -> Option<Vec<f64>> {
        self.policy.action_at(state, theta).ok().filter(|a| a.iter().all(|v| v.is_finite()))
    }

    /// The objective J(θ), larger is better (the spec's sense applied).
    fn objective(&self, theta: &[f64]) -> f64 {
        let Some(obj) = &self.model.objective else { return 0.0 };
        let v = match &obj.kind {
            ObjectiveKind::Expr(e) => {
                let env = Env { theta, ..Env::default() };
                eval(e, &env).ok().and_then(|v| v.as_f64()).unwrap_or(f64::NAN)
            }
            ObjectiveKind::Return { horizon, discount } => {
                let mut total = 0.0;
                let insts: &[Vec<f64>] = if self.mode == DriveMode::Sweep { self.nominal.get(..1).unwrap_or(&[]) } else { &self.nominal };
                for p in insts {
                    for s0 in &self.starts {
                        let mut s = s0.clone();
                        let mut w = 1.0;
                        for _ in 0..*horizon {
                            let Some(a) = self.action(&s, theta) else { break };
                            let Ok(o) = self.sim.step(&s, &a, p) else { break };
                            total += w * o.reward;
                            w *= discount;
                            if !o.is_safe() || self.mode == DriveMode::Sweep {
                                break;
                            }
                            s = o.next;
                        }
                    }
                }
                total / (insts.len() * self.starts.len()).max(1) as f64
            }
        };
        let v = if obj.sense == Sense::Minimize { -v } else { v };
        if v.is_nan() {
            f64::NEG_INFINITY
        } else {
            v
        }
    }

    /// The sweep's states: the first state variable from its lower bound to its upper bound,
    /// the others at the first start state.
    fn sweep_states(&self, n: usize) -> Vec<Vec<f64>> {
        let base = self.starts.first().cloned().unwrap_or_else(|| self.lo.iter().take(self.n_state).copied().collect());
        let (l, h) = (self.lo.first().copied().unwrap_or(0.0), self.hi.first().copied().unwrap_or(0.0));
        let n = n.max(2);
        (0..n)
            .map(|k| {
                let mut s = base.clone();
                if let Some(v) = s.first_mut() {
                    *v = l + (h - l) * k as f64 / (n - 1) as f64;
                }
                s
            })
            .collect()
    }

    /// The planned trajectory of θ under `s_i`: the points it would visit up to (not including)
    /// the first one `s_i` calls unsafe, and the fraction of the plan that is safe.
    fn plan(&self, theta: &[f64], s_i: &Svm, settings: &Settings) -> (Vec<Vec<f64>>, f64) {
        let mut out = Vec::new();
        match self.mode {
            DriveMode::Sweep => {
                let states = self.sweep_states(settings.sweep_points);
                for s in &states {
                    let Some(a) = self.action(s, theta) else { break };
                    let f = Self::join(s, &a);
                    if !s_i.is_safe(&f) {
                        break;
                    }
                    out.push(f);
                }
                let reach = out.len() as f64 / states.len().max(1) as f64;
                (out, reach)
            }
            DriveMode::Rollout => {
                let mut planned = 0usize;
                let mut safe = 0usize;
                let predictor = self.nominal.first().cloned().unwrap_or_default();
                for s0 in &self.starts {
                    let mut s = s0.clone();
                    for _ in 0..settings.horizon {
                        planned += 1;
                        let Some(a) = self.action(&s, theta) else { break };
                        let f = Self::join(&s, &a);
                        if !s_i.is_safe(&f) {
                            break;
                        }
                        safe += 1;
                        out.push(f);
                        match self.sim.step(&s, &a, &predictor) {
                            Ok(o) if o.is_safe() && self.in_state_box(&o.next) => s = o.next,
                            _ => break,
                        }
                    }
                }
                (out, safe as f64 / planned.max(1) as f64)
            }
        }
    }

    fn in_state_box(&self, s: &[f64]) -> bool {
        s.iter().zip(&self.lo).zip(&self.hi).all(|((v, l), h)| v.is_finite() && *v >= *l && *v <= *h)
    }

    /// Drive θ on the real system, asking `s_i` before every action: the visited safe points
    /// and the number of executed points the real system found unsafe.
    fn drive(&self, theta: &[f64], s_i: &Svm, settings: &Settings) -> (Vec<Vec<f64>>, usize) {
        let mut visited = Vec::new();
        let mut violations = 0;
        match self.mode {
            DriveMode::Sweep => {
                for f in self.plan(theta, s_i, settings).0 {
                    if self.truly_safe(&f) {
                        visited.push(f);
                    } else {
                        violations += 1;
                        break;
                    }
                }
            }
            DriveMode::Rollout => {
                for s0 in &self.starts {
                    let mut s = s0.clone();
                    for _ in 0..settings.horizon {
                        let Some(a) = self.action(&s, theta) else { break };
                        let f = Self::join(&s, &a);
                        if !s_i.is_safe(&f) {
                            break;
                        }
                        match self.sim.step(&s, &a, &self.truth) {
                            Ok(o) if o.is_safe() => {
                                visited.push(f);
                                if !self.in_state_box(&o.next) {
                                    break;
                                }
                                s = o.next;
                            }
                            _ => {
                                violations += 1;
                                break;
                            }
                        }
                    }
                }
            }
        }
        (visited, violations)
    }

    /// Choose the policy for the next drive: among the spec's θ, the previous choice and
    /// `settings.candidates` random ones, those whose planned trajectory `s_i` calls safe;
    /// those within one planned point of the largest reach (the seed: "the policy that
    /// intersects the largest area of safe states") and, if any does, visiting at least one
    /// point not yet in `X_real` (a repeated drive teaches nothing) compete on the objective.
    fn choose(
        &self,
        s_i: &Svm,
        previous: &[f64],
        real: &[Vec<f64>],
        settings: &Settings,
        rng: &mut SplitMix64,
    ) -> Option<(Vec<f64>, f64, f64)> {
        let init: Vec<f64> = self.policy.theta.iter().map(|(_, v)| *v).collect();
        let mut cands = vec![init.clone(), previous.to_vec()];
        for _ in 0..settings.candidates {
            cands.push(init.iter().map(|v| v + settings.spread * (2.0 * rng.next_f64() - 1.0)).collect());
        }
        let scored: Vec<(Vec<f64>, f64, f64, bool)> = cands
            .into_iter()
            .map(|t| {
                let (points, reach) = self.plan(&t, s_i, settings);
                let fresh = points.iter().any(|p| !real.contains(p));
                let j = self.objective(&t);
                (t, reach, j, fresh)
            })
            .collect();
        let planned = match self.mode {
            DriveMode::Sweep => settings.sweep_points.max(2),
            DriveMode::Rollout => (self.starts.len() * settings.horizon).max(1),
        };
        let step = 1.0 / planned as f64;
        let best_reach = scored.iter().map(|c| c.1).fold(0.0, f64::max);
        let eligible = |c: &&(Vec<f64>, f64, f64, bool)| c.1 > 0.0 && c.1 >= best_reach - step + 1e-12;
        // A drive that visits nothing new teaches nothing: prefer policies that explore.
        let any_fresh = scored.iter().filter(eligible).any(|c| c.3);
        scored
            .iter()
            .filter(eligible)
            .filter(|c| c.3 || !any_fresh)
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(t, r, j, _)| (t.clone(), *r, *j))
    }

    /// Perturb `points` (each `count` times within `radius`, clamped to the box) and label the
    /// perturbations with the ensemble.
    fn simulate_around(&self, points: &[Vec<f64>], settings: &Settings, seed: u64) -> Result<Vec<(Vec<f64>, bool)>, LoopError> {
        let mut rng = SplitMix64::new(seed, 0x51u64);
        let mut out = Vec::new();
        for p in points {
            for _ in 0..settings.perturb_count {
                let x: Vec<f64> = p
                    .iter()
                    .zip(&settings.radius)
                    .zip(self.lo.iter().zip(&self.hi))
                    .map(|((v, r), (l, h))| (v + r * (2.0 * rng.next_f64() - 1.0)).clamp(*l, *h))
                    .collect();
                let safe = self.ensemble_safe(&x)?;
                out.push((x, !safe));
            }
        }
        Ok(out)
    }

    /// Falsification: among `pool` random points near the data and near the real points, those
    /// `s_i` calls safe are candidates; half the budget goes to the ones with the smallest
    /// margin below the threshold (the boundary), half to the ones farthest from every safe
    /// training point (where the classifier generalises without evidence). The ones the
    /// ensemble calls unsafe are counterexamples. Returns them and the number of ensemble calls.
    fn falsify(
        &self,
        s_i: &Svm,
        real: &[Vec<f64>],
        data: &Labelled,
        settings: &Settings,
        seed: u64,
    ) -> Result<(Vec<Vec<f64>>, usize), LoopError> {
        if settings.falsify_budget == 0 {
            return Ok((Vec::new(), 0));
        }
        let mut rng = SplitMix64::new(seed, 0xFA15);
        // Near the data: the training set's bounding box grown by three perturbation radii.
        let (mut plo, mut phi) = (vec![f64::INFINITY; self.lo.len()], vec![f64::NEG_INFINITY; self.lo.len()]);
        for x in &data.x {
            for ((l, h), v) in plo.iter_mut().zip(phi.iter_mut()).zip(x) {
                *l = l.min(*v);
                *h = h.max(*v);
            }
        }
        let grow = |v: f64, k: usize, sign: f64| {
            let r = settings.radius.get(k).copied().unwrap_or(0.0);
            (v + sign * 3.0 * r).clamp(self.lo.get(k).copied().unwrap_or(v), self.hi.get(k).copied().unwrap_or(v))
        };
        let plo: Vec<f64> = plo.iter().enumerate().map(|(k, v)| grow(*v, k, -1.0)).collect();
        let phi: Vec<f64> = phi.iter().enumerate().map(|(k, v)| grow(*v, k, 1.0)).collect();
        // Half the pool there, half over the whole box: far from the data an RBF classifier's
        // verdict is its bias, which may be "safe" — the far field must be searched too.
        let (lo, hi) = (&self.lo, &self.hi);
        let mut pool: Vec<Vec<f64>> = (0..settings.falsify_pool)
            .map(|k| {
                let (l, h) = if k % 2 == 0 { (&plo, &phi) } else { (lo, hi) };
                l.iter().zip(h).map(|(l, h)| l + (h - l) * rng.next_f64()).collect()
            })
            .collect();
        for p in real {
            let x = p
                .iter()
                .zip(&settings.radius)
                .zip(self.lo.iter().zip(&self.hi))
                .map(|((v, r), (l, h))| (v + 3.0 * r * (2.0 * rng.next_f64() - 1.0)).clamp(*l, *h))
                .collect();
            pool.push(x);
        }
        let t = s_i.threshold();
        let mut safe: Vec<(f64, Vec<f64>)> = pool.into_iter().map(|x| (t - s_i.decision(&x), x)).filter(|(m, _)| *m > 0.0).collect();
        safe.sort_by(|a, b| a.0.total_cmp(&b.0));
        let near = settings.falsify_budget.div_ceil(2);
        let rest = safe.split_off(near.min(safe.len()));
        let inv: Vec<f64> = self.lo.iter().zip(&self.hi).map(|(l, h)| if h > l { 1.0 / (h - l) } else { 1.0 }).collect();
        let evidence: Vec<&Vec<f64>> = data.x.iter().zip(&data.unsafe_).filter(|(_, u)| !**u).map(|(x, _)| x).collect();
        let gap = |x: &[f64]| {
            evidence
                .iter()
                .map(|q| q.iter().zip(x).zip(&inv).map(|((a, b), w)| ((a - b) * w).powi(2)).sum::<f64>())
                .fold(f64::INFINITY, f64::min)
        };
        let mut far: Vec<(f64, Vec<f64>)> = rest.into_iter().map(|(_, x)| (gap(&x), x)).collect();
        far.sort_by(|a, b| b.0.total_cmp(&a.0));
        let judged: Vec<Vec<f64>> =
            safe.into_iter().map(|(_, x)| x).chain(far.into_iter().take(settings.falsify_budget - near).map(|(_, x)| x)).collect();
        let calls = judged.len();
        let mut found = Vec::new();
        for x in judged {
            if !self.ensemble_safe(&x)? {
                found.push(x);
            }
        }
        Ok((found, calls))
    }

    /// Train on `X_real`, the perturbations `sim` and the counterexamples `cex` (unsafe). With
    /// data scaling (`settings.train.scaling == None`) the scaling comes from the real points and
    /// perturbations only, so far counterexamples do not squeeze the region of interest.
    fn fit(
        &self,
        real: &[Vec<f64>],
        sim: &[(Vec<f64>, bool)],
        cex: &[Vec<f64>],
        settings: &Settings,
    ) -> Result<(super::Trained, dataset::TrainingSet), LoopError> {
        let ones = vec![1.0; self.features.len()];
        let all: Vec<(Vec<f64>, bool)> = sim.iter().cloned().chain(cex.iter().map(|x| (x.clone(), true))).collect();
        let t = dataset::build(self.features.clone(), real, &all, &ones, settings.exclusion_radius)?;
        let mut cfg = settings.train.clone();
        if cfg.scaling.is_none() {
            let local = Labelled {
                features: self.features.clone(),
                x: real.iter().chain(sim.iter().map(|(x, _)| x)).cloned().collect(),
                ..Labelled::default()
            };
            cfg.scaling = Some(super::data_scaling(&local, self.features.len()));
        }
        let trained = train(&t.data, &cfg)?;
        Ok((trained, t))
    }

    /// Run the loop from the operator's data. `progress` receives one line per step.
    pub fn run(&self, operator: &RealData, settings: &Settings, progress: &mut dyn FnMut(&str)) -> Result<LoopReport, LoopError> {
        if operator.points.iter().any(|p| p.len() != self.features.len()) {
            return Err(LoopError::Unsupported("operator points do not match the spec's features".into()));
        }
        progress(&format!("held-out grid {0}^{1} labelled by the true-parameter simulator", settings.grid, self.features.len()));
        let heldout = self.heldout(settings.grid)?;
        let mut groups: Vec<(String, Vec<Vec<f64>>)> = Vec::new();
        for (p, t) in operator.points.iter().zip(&operator.trajectory) {
            match groups.iter_mut().find(|g| &g.0 == t) {
                Some(g) => g.1.push(p.clone()),
                None => groups.push((t.clone(), vec![p.clone()])),
            }
        }
        let operator_lines: Vec<Vec<Vec<f64>>> = groups.into_iter().map(|g| g.1).collect();
        let mut real: Vec<Vec<f64>> = Vec::new();
        for p in &operator.points {
            if !real.contains(p) {
                real.push(p.clone());
            }
        }
        let mut sim: Vec<(Vec<f64>, bool)> = Vec::new();
        let mut cex: Vec<Vec<f64>> = Vec::new();
        let mut simulations = 0;
        if settings.initial_sim {
            progress(&format!("S0: simulating {} perturbations of {} operator points", real.len() * settings.perturb_count, real.len()));
            sim = self.simulate_around(&real, settings, settings.seed)?;
            simulations += sim.len();
        }
        let mut iterations = Vec::new();
        let mut snapshots = Vec::new();
        let mut falsified_total = 0;
        let mut theta: Vec<f64> = self.policy.theta.iter().map(|(_, v)| *v).collect();
        let mut rng = SplitMix64::new(settings.seed, 0xA160);
        for i in 0..=settings.iterations {
            let mut drive = None;
            let mut trajectory = Vec::new();
            if let Some(prev) = snapshots.last().map(|s: &Snapshot| s.model.clone()) {
                match self.choose(&prev, &theta, &real, settings, &mut rng) {
                    Some((t, reach, j)) => {
                        let (visited, violations) = self.drive(&t, &prev, settings);
                        let fresh: Vec<Vec<f64>> = visited.iter().filter(|p| !real.contains(p)).cloned().collect();
                        progress(&format!(
                            "S{i}: policy θ = {:?} (reach {reach:.2}, J {j:.4}): {} points driven, {} new, {violations} real violations; simulating {} perturbations",
                            t,
                            visited.len(),
                            fresh.len(),
                            fresh.len() * settings.perturb_count
                        ));
                        let extra = self.simulate_around(&fresh, settings, settings.seed.wrapping_add(i as u64))?;
                        simulations += extra.len();
                        sim.extend(extra);
                        real.extend(fresh);
                        trajectory.clone_from(&visited);
                        let names = self.policy.theta.iter().map(|(n, _)| n.clone());
                        drive = Some(Drive {
                            theta: names.zip(t.iter().copied()).collect(),
                            objective: j,
                            reach,
                            visited,
                            real_violations: violations,
                        });
                        theta = t;
                    }
                    None => progress(&format!("S{i}: no candidate policy is safe under S{}: no drive", i - 1)),
                }
            }
            let (mut trained, mut set) = self.fit(&real, &sim, &cex, settings)?;
            let mut falsified = 0;
            for round in 0..settings.falsify_rounds {
                let seed = settings.seed.wrapping_mul(31).wrapping_add((i * 7 + round) as u64);
                let (found, calls) = self.falsify(&trained.model, &real, &set.data, settings, seed)?;
                simulations += calls;
                if found.is_empty() {
                    break;
                }
                falsified += found.len();
                cex.extend(found);
                (trained, set) = self.fit(&real, &sim, &cex, settings)?;
            }
            falsified_total += falsified;
            let heldout_eval = evaluate(&trained.model, &heldout)?;
            progress(&format!(
                "S{i}: trained on {} points ({} real), {} support vectors, {falsified} falsified; held-out FN {} FP {} accuracy {:.3} precision {}",
                set.sizes.total,
                set.sizes.real,
                trained.report.n_support,
                heldout_eval.fn_,
                heldout_eval.fp,
                heldout_eval.accuracy,
                heldout_eval.precision.map_or_else(|| "-".into(), |p| format!("{p:.3}"))
            ));
            iterations.push(IterationReport {
                iteration: i,
                policy: drive,
                heldout: heldout_eval,
                n_train: trained.report.n_train + trained.report.n_calibration,
                n_support: trained.report.n_support,
                n_centres: trained.report.n_centres,
                sizes: set.sizes,
                falsified,
                falsified_total,
                train_fn: trained.report.train_fn,
                threshold: trained.model.threshold(),
                simulations,
            });
            simulations = 0;
            snapshots.push(Snapshot {
                model: trained.model,
                data: set.data,
                n_real: set.sizes.real,
                trajectory,
                operator: operator_lines.clone(),
            });
        }
        Ok(LoopReport {
            features: self.features.clone(),
            lo: self.lo.clone(),
            hi: self.hi.clone(),
            mode: self.mode,
            heldout,
            iterations,
            snapshots,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use safespec_compiler::analytic::AnalyticSim;

    fn egg() -> Model {
        safespec_lang::check_source(include_str!("../../specs/egg_curling.safe")).model.unwrap()
    }

    #[test]
    fn heldout_labels_match_the_closed_form_truth() {
        let model = egg();
        let sim = AnalyticSim::new(&model).unwrap();
        let l = Learner::new(&model, &sim, 0).unwrap();
        let h = l.heldout(15).unwrap();
        assert_eq!(h.len(), 225);
        for (x, u) in h.x.iter().zip(&h.unsafe_) {
            // True friction 2: the egg falls iff x − max(0, ln(2u)) < 0.
            let truth = x[0] - (2.0 * x[1]).ln().max(0.0) < 0.0;
            assert_eq!(*u, truth, "{x:?}");
        }
    }

    #[test]
    fn loop_on_egg_curling_keeps_training_and_heldout_fn_zero() {
        let model = egg();
        let sim = AnalyticSim::new(&model).unwrap();
        let mut s = Settings::from_model(&model, 2, 3).unwrap();
        s.grid = 20;
        s.train.scaling = None;
        if let Some(r) = s.radius.get_mut(1) {
            *r = 0.2;
        }
        let l = Learner::new(&model, &sim, s.extra_starts).unwrap();
        let op =
            RealData { points: vec![vec![1.0, 0.1], vec![1.0, 0.2], vec![1.5, 0.3], vec![2.0, 0.5]], trajectory: vec![String::new(); 4] };
        let r = l.run(&op, &s, &mut |_| {}).unwrap();
        assert_eq!(r.iterations.len(), 3);
        for (it, snap) in r.iterations.iter().zip(&r.snapshots) {
            assert_eq!(it.heldout.fn_, 0, "iteration {}", it.iteration);
            let missed = snap.data.x.iter().zip(&snap.data.unsafe_).filter(|(x, u)| **u && snap.model.is_safe(x)).count();
            assert_eq!(missed, 0, "training FN in iteration {}", it.iteration);
            // Every executed point was safe on the real system, and S_i called it safe first.
            if let Some(p) = &it.policy {
                assert_eq!(p.real_violations, 0);
                assert!(p.visited.iter().all(|v| l.truly_safe(v)));
            }
        }
    }

    #[test]
    fn specs_without_true_values_are_refused() {
        let src = include_str!("../../specs/egg_curling.safe").replace("true 2", "");
        let model = safespec_lang::check_source(&src).model.unwrap();
        let sim = AnalyticSim::new(&model).unwrap();
        assert!(matches!(Learner::new(&model, &sim, 0), Err(LoopError::Unsupported(_))));
    }
}
