//! The problem ([`AnalyticProblem`]): the compiled policy, dynamics, reward and margin programs,
//! the start states and the plausible set, and rollouts over any [`Scalar`] (plain values, or
//! dual numbers for exact θ-gradients).

use super::{eval_err, policy_horizon, quadrature_nodes, RealNoise, ThetaDual, TRUNCATION};
use crate::{SearchError, StateActions};
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::expr::scalar::Scalar;
use safespec_compiler::expr::{Interval, Layout, Program};
use safespec_compiler::policy::{start_states, PolicyPrograms};
use safespec_compiler::rng::SplitMix64;
use safespec_lang::ast::Sense;
use safespec_lang::model::{Model, ObjectiveKind, Policy};

/// The compiled pieces of the problem: the simulator's dynamics, reward and margin programs
/// (their inputs are a prefix of the policy layout, which only appends θ) and the policy.
pub(super) struct Compiled<'m> {
    pub(super) layout: Layout,
    pub(super) next: &'m [Program],
    pub(super) reward: Option<&'m Program>,
    pub(super) margin: &'m Program,
    pub(super) policy: PolicyPrograms,
    pub(super) scratch: usize,
}

/// The egg-curling-style problem for one plausible set.
pub struct AnalyticProblem<'m> {
    pub(super) sim: &'m AnalyticSim,
    pub(super) compiled: Compiled<'m>,
    pub(super) starts: Vec<Vec<f64>>,
    pub(super) horizon: usize,
    pub(super) discount: f64,
    pub(super) sense: Sense,
    pub(super) instances: Vec<Vec<f64>>,
    pub(super) bounds: Vec<Interval>,
    /// Gaussian exploration σ per action variable (0 = deterministic), from `noise u = σ`.
    pub(super) explore: Vec<f64>,
    /// The model, when it asks for `policy safe horizon inf`: every policy the search accepts
    /// must then keep its start states in the closed loop's invariant set, not only be safe
    /// over the rollout's horizon.
    pub(super) forever: Option<Box<Model>>,
}

impl<'m> Compiled<'m> {
    fn new(model: &Model, sim: &'m AnalyticSim) -> Result<Compiled<'m>, SearchError> {
        let policy = PolicyPrograms::new(model)?;
        let margin = sim.margin_program().ok_or_else(|| {
            SearchError::Unsupported("the unsafe predicates have no signed margin (use comparisons joined by `|`, `&`, `!`)".into())
        })?;
        let next = sim.next_programs();
        let reward = sim.reward_program();
        let scratch =
            next.iter().chain(reward).chain(std::iter::once(margin)).map(Program::scratch_len).max().unwrap_or(0).max(policy.scratch);
        Ok(Compiled { layout: policy.layout, next, reward, margin, policy, scratch })
    }
}

impl<'m> AnalyticProblem<'m> {
    /// Build the problem for `model` simulated by `sim` (compiled from the same model) over the
    /// plausible box `bounds` with ensemble `instances`.
    pub fn new(
        model: &Model,
        sim: &'m AnalyticSim,
        bounds: Vec<Interval>,
        instances: Vec<Vec<f64>>,
    ) -> Result<AnalyticProblem<'m>, SearchError> {
        let compiled = Compiled::new(model, sim)?;
        let (horizon, discount) = match model.objective.as_ref().map(|o| &o.kind) {
            Some(ObjectiveKind::Return { horizon, discount }) => (*horizon as usize, *discount),
            _ => (policy_horizon(model), 1.0),
        };
        let sense = model.objective.as_ref().map(|o| o.sense).unwrap_or(Sense::Maximize);
        let mut explore = vec![0.0; model.actions.len()];
        if let Some(Policy::Expr { noise, .. }) = &model.policy {
            for (i, sigma) in noise {
                if !(sigma.is_finite() && *sigma >= 0.0) {
                    return Err(SearchError::Unsupported(format!("exploration noise σ = {sigma} must be finite and ≥ 0")));
                }
                if let Some(slot) = explore.get_mut(*i) {
                    *slot = *sigma;
                }
            }
        }
        let mut problem = AnalyticProblem {
            sim,
            compiled,
            starts: start_states(model)?,
            horizon: horizon.max(1),
            discount,
            sense,
            instances: Vec::new(),
            bounds: Vec::new(),
            explore,
            forever: model
                .properties
                .iter()
                .any(|p| p.kind == safespec_lang::model::PropertyKind::PolicySafeForever)
                .then(|| Box::new(model.clone())),
        };
        problem.set_plausible(bounds, instances);
        Ok(problem)
    }

    /// Steps of a rollout: the objective's horizon, else the `policy safe` property's (≥ 1).
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Replace the plausible box and its instances (after pruning); an empty instance list
    /// stands for the box's midpoint.
    pub fn set_plausible(&mut self, bounds: Vec<Interval>, instances: Vec<Vec<f64>>) {
        self.instances = if instances.is_empty() { vec![bounds.iter().map(Interval::mid).collect()] } else { instances };
        self.bounds = bounds;
    }

    /// Whether the policy is Gaussian (some action has exploration noise).
    pub fn is_stochastic(&self) -> bool {
        self.explore.iter().any(|s| *s > 0.0)
    }

    /// Offsets (in σ) at which the safety margins are taken: the mean, and for a Gaussian
    /// policy both ends of the truncated band.
    pub(super) fn margin_offsets(&self) -> Vec<f64> {
        if self.is_stochastic() {
            vec![-TRUNCATION, 0.0, TRUNCATION]
        } else {
            vec![0.0]
        }
    }

    /// Offsets (in σ) of the objective's quadrature: the stratified nodes of the truncated
    /// normal for a Gaussian policy (the same node at every step of a rollout: common random
    /// numbers), the mean alone otherwise.
    pub(super) fn objective_offsets(&self) -> Vec<f64> {
        if self.is_stochastic() {
            quadrature_nodes()
        } else {
            vec![0.0]
        }
    }

    /// Roll out from `start` with parameters `params` and every action at mean + `offset`·σ
    /// (clipped); returns (return, margins per step).
    pub(super) fn rollout<S: Scalar>(&self, start: &[f64], params: &[f64], theta: &[S], offset: f64) -> Result<(S, Vec<S>), SearchError> {
        let l = self.compiled.layout;
        let mut inp = vec![S::constant(0.0); l.len()];
        let mut regs = vec![S::constant(0.0); self.compiled.scratch.max(l.len())];
        for (k, t) in theta.iter().enumerate() {
            if let Some(slot) = inp.get_mut(l.theta(k)) {
                *slot = *t;
            }
        }
        for (k, p) in params.iter().enumerate() {
            if let Some(slot) = inp.get_mut(l.param(k)) {
                *slot = S::constant(*p);
            }
        }
        let mut state: Vec<S> = start.iter().map(|v| S::constant(*v)).collect();
        let mut ret = S::constant(0.0);
        let mut weight = 1.0;
        let mut margins = Vec::with_capacity(self.horizon);
        for _ in 0..self.horizon {
            for (k, s) in state.iter().enumerate() {
                if let Some(slot) = inp.get_mut(l.state(k)) {
                    *slot = *s;
                }
            }
            for a in &self.compiled.policy.actions {
                let sigma = self.explore.get(a.action).copied().unwrap_or(0.0);
                let u = a.program.eval(&inp, &mut regs).map_err(eval_err)? + S::constant(offset * sigma);
                // Clipping to the declared range: the derivative is zero where clipped.
                let u = if u.value() < a.lo {
                    S::constant(a.lo)
                } else if u.value() > a.hi {
                    S::constant(a.hi)
                } else {
                    u
                };
                if let Some(slot) = inp.get_mut(l.action(a.action)) {
                    *slot = u;
                }
            }
            let mut next = Vec::with_capacity(state.len());
            for p in self.compiled.next {
                next.push(p.eval(&inp, &mut regs).map_err(eval_err)?);
            }
            for (k, s) in next.iter().enumerate() {
                if let Some(slot) = inp.get_mut(l.next(k)) {
                    *slot = *s;
                }
            }
            margins.push(self.compiled.margin.eval(&inp, &mut regs).map_err(eval_err)?);
            if let Some(r) = self.compiled.reward {
                let rv = r.eval(&inp, &mut regs).map_err(eval_err)?;
                ret = ret + rv * S::constant(weight);
            }
            weight *= self.discount;
            state = next;
        }
        Ok((ret, margins))
    }

    pub(super) fn seeded(theta: &[f64]) -> Vec<ThetaDual> {
        theta.iter().enumerate().map(|(k, t)| ThetaDual::variable(*t, k)).collect()
    }

    /// The (clipped) action the policy takes in `state`.
    pub fn action_at(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, SearchError> {
        Ok(self.compiled.policy.action_at(state, theta)?)
    }

    /// A Gaussian policy's action in `state`: mean + σ·ε per action, ε standard normal
    /// truncated at ±[`TRUNCATION`] (by rejection), clipped to the range; the mean for a
    /// deterministic policy.
    pub fn sample_action(&self, state: &[f64], theta: &[f64], rng: &mut SplitMix64) -> Result<Vec<f64>, SearchError> {
        let mut a = self.action_at(state, theta)?;
        for p in &self.compiled.policy.actions {
            let sigma = self.explore.get(p.action).copied().unwrap_or(0.0);
            if sigma <= 0.0 {
                continue;
            }
            let eps = loop {
                let e = RealNoise::Gaussian(1.0).draw(rng);
                if e.abs() <= TRUNCATION {
                    break e;
                }
            };
            let mean = self.compiled.policy.action_mean(p, state, theta)?;
            if let Some(slot) = a.get_mut(p.action) {
                *slot = (mean + sigma * eps).clamp(p.lo, p.hi);
            }
        }
        Ok(a)
    }

    /// The actions the policy takes at the start states (for reports).
    pub fn start_actions(&self, theta: &[f64]) -> Result<StateActions, SearchError> {
        self.starts.iter().map(|s| Ok((s.clone(), self.action_at(s, theta)?))).collect()
    }
}
