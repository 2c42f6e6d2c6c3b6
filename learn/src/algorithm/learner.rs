//! The learning problem ([`Learner`]): the spec, its simulator, the cautious ensemble, the
//! "real" system at the parameters' `true` values, the verdicts of both, the held-out grid and
//! the objective a candidate policy is ranked by.

use super::{feature_box, feature_names, DriveMode, LoopError};
use crate::Labelled;
use rayon::prelude::*;
use safespec_compiler::ensemble::{model_bounds, Ensemble};
use safespec_compiler::policy::PolicyPrograms;
use safespec_compiler::sim::Simulator;
use safespec_lang::ast::Sense;
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Dynamics, Model, ObjectiveKind};

/// The learning problem: the spec, its simulator, the cautious ensemble and the "real" system.
pub struct Learner<'a> {
    /// The spec.
    pub(super) model: &'a Model,
    /// Its simulator.
    pub(super) sim: &'a dyn Simulator,
    /// The cautious ensemble that labels simulated points.
    pub(super) ensemble: Ensemble<'a>,
    /// The parameters' `true` values: the "real" system.
    pub(super) truth: Vec<f64>,
    /// Planning instances (objective estimates, rollout predictions).
    pub(super) nominal: Vec<Vec<f64>>,
    /// The compiled parameterised policy.
    pub(super) policy: PolicyPrograms,
    /// Feature names: states, then actions.
    pub(super) features: Vec<String>,
    /// Feature box lower corner.
    pub(super) lo: Vec<f64>,
    /// Feature box upper corner.
    pub(super) hi: Vec<f64>,
    /// Number of state features (the leading ones).
    pub(super) n_state: usize,
    /// How a policy is driven.
    pub(super) mode: DriveMode,
    /// Start states of drives and objective rollouts.
    pub(super) starts: Vec<Vec<f64>>,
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
        let ensemble = Ensemble::new(sim, model, model_bounds(model))?;
        if ensemble.instances.is_empty() {
            return Err(LoopError::Unsupported("the ensemble has no instances".into()));
        }
        // Planning instances (objective estimates, rollout predictions): up to 8 spread over the ensemble.
        let step = ensemble.instances.len().div_ceil(8).max(1);
        let nominal: Vec<Vec<f64>> = ensemble.instances.iter().step_by(step).cloned().collect();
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
        Ok(Learner { model, sim, ensemble, truth, nominal, policy, features: feature_names(model), lo, hi, n_state, mode, starts })
    }

    /// Feature names (states, then actions).
    pub fn features(&self) -> &[String] {
        &self.features
    }

    /// The feature box.
    pub fn feature_box(&self) -> (&[f64], &[f64]) {
        (&self.lo, &self.hi)
    }

    pub(super) fn split<'x>(&self, f: &'x [f64]) -> (&'x [f64], &'x [f64]) {
        f.split_at_checked(self.n_state).unwrap_or((f, &[]))
    }

    pub(super) fn join(state: &[f64], action: &[f64]) -> Vec<f64> {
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
        Ok(self.ensemble.judge(s, a)?.safe)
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

    pub(super) fn action(&self, state: &[f64], theta: &[f64]) -> Option<Vec<f64>> {
        self.policy.action_at(state, theta).ok().filter(|a| a.iter().all(|v| v.is_finite()))
    }

    /// The objective J(θ), larger is better (the spec's sense applied).
    pub(super) fn objective(&self, theta: &[f64]) -> f64 {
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
}
