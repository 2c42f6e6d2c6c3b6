//! Safe policy search for specs with expression dynamics (e.g. egg curling).
//!
//! * Policy: the spec's `policy { theta …; u = expr }`, actions clipped to their ranges. With
//!   `noise u = σ` the policy is Gaussian around that mean, truncated at ±[`TRUNCATION`]·σ: the
//!   objective is its expectation by a 16-node stratified quadrature of the truncated normal
//!   (common random numbers across steps), differentiated *pathwise* (u = μ_θ(x) + σε, dual
//!   numbers through μ) — exact for the quadrature, with none of a likelihood-ratio estimate's
//!   variance; margins are linearised at both ends of the band and the mean, and the sound
//!   check covers every action in the band; the real system draws truncated-normal actions.
//! * Objective: a closed form over θ, or the return of rollouts from the declared start states
//!   averaged over the plausible ensemble instances (a uniform prior over the plausible set).
//!   Gradients are exact, by forward-mode dual numbers through the compiled policy, dynamics and
//!   reward programs.
//! * Linearised margins: one per (start state, instance, step): the signed margin of the unsafe
//!   predicates on the state reached, with its θ-gradient.
//! * True check: *sound* over the whole plausible box, not just the instances — interval
//!   arithmetic through the rollout (policy, dynamics, unsafe predicates), bisecting the
//!   parameter box when undecided; undecided at the end counts as unsafe.
//! * The loop ([`run`]) executes each accepted policy on the "real" system (the parameters'
//!   `true` values), records the transitions as observations, and prunes the plausible box with
//!   them, so later steps may be bolder — never bolder than the box allows.

use super::classifier::{ClassifierProblem, PolicyStates};
pub use safespec_compiler::policy::start_states;
use safespec_compiler::policy::{PolicyPrograms, MAX_THETA};
use super::qp::Linearised;
use super::{step, Iteration, SearchError, SearchProblem, StateActions, StepSettings};
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::rng::SplitMix64;
use safespec_compiler::ensemble::{actions, model_bounds};
use safespec_compiler::expr::interval::{self, IVal, IntervalEnv};
use safespec_compiler::expr::scalar::{Dual, Scalar};
use safespec_compiler::expr::{Interval, Layout, Program, StateRef};
use safespec_compiler::observe::noise::{GaussianNoise, NoiseModel};
use safespec_compiler::observe::prune::prune_with;
use safespec_compiler::observe::Observation;
use safespec_compiler::sim::{BoxSafety, IntervalSimulator, Simulator};
use safespec_lang::ast::Sense;
use safespec_lang::model::{Action, Model, ObjectiveKind, Policy};

type D = Dual<MAX_THETA>;

/// The compiled pieces of the problem: the simulator's dynamics, reward and margin programs
/// (their inputs are a prefix of the policy layout, which only appends θ) and the policy.
struct Compiled<'m> {
    layout: Layout,
    next: &'m [Program],
    reward: Option<&'m Program>,
    margin: &'m Program,
    policy: PolicyPrograms,
    scratch: usize,
}

/// The egg-curling-style problem for one plausible set.
pub struct AnalyticProblem<'m> {
    sim: &'m AnalyticSim,
    c: Compiled<'m>,
    starts: Vec<Vec<f64>>,
    horizon: usize,
    discount: f64,
    sense: Sense,
    instances: Vec<Vec<f64>>,
    bounds: Vec<Interval>,
    /// Gaussian exploration σ per action variable (0 = deterministic), from `noise u = σ`.
    explore: Vec<f64>,
}

/// A Gaussian policy's noise is truncated at ±`TRUNCATION`·σ: the safety check covers every
/// action in that band (a band of actions, not a point, goes into the interval proof), and the
/// real system draws from the truncated distribution.
pub const TRUNCATION: f64 = 3.0;

/// Stratified quadrature nodes of the standard normal truncated at ±[`TRUNCATION`]: the
/// midpoints in probability of `NODES` equally likely bins.
const NODES: usize = 16;

/// Φ(−[`TRUNCATION`]).
const TAIL: f64 = 0.001_349_898_031_630_094_6;

fn quadrature_nodes() -> Vec<f64> {
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    let m = NODES as f64;
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    (0..NODES).map(|j| safespec_compiler::observe::noise::normal_quantile(TAIL + (j as f64 + 0.5) / m * (1.0 - 2.0 * TAIL))).collect()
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

fn eval_err(e: impl std::fmt::Display) -> SearchError {
    SearchError::Eval(e.to_string())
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
        let c = Compiled::new(model, sim)?;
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
            c,
            starts: start_states(model)?,
            horizon: horizon.max(1),
            discount,
            sense,
            instances: Vec::new(),
            bounds: Vec::new(),
            explore,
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
    fn margin_offsets(&self) -> Vec<f64> {
        if self.is_stochastic() {
            vec![-TRUNCATION, 0.0, TRUNCATION]
        } else {
            vec![0.0]
        }
    }

    /// Offsets (in σ) of the objective's quadrature: the stratified nodes of the truncated
    /// normal for a Gaussian policy (the same node at every step of a rollout: common random
    /// numbers), the mean alone otherwise.
    fn objective_offsets(&self) -> Vec<f64> {
        if self.is_stochastic() {
            quadrature_nodes()
        } else {
            vec![0.0]
        }
    }

    /// Roll out from `start` with parameters `params` and every action at mean + `offset`·σ
    /// (clipped); returns (return, margins per step).
    fn rollout<S: Scalar>(&self, start: &[f64], params: &[f64], theta: &[S], offset: f64) -> Result<(S, Vec<S>), SearchError> {
        let l = self.c.layout;
        let mut inp = vec![S::constant(0.0); l.len()];
        let mut regs = vec![S::constant(0.0); self.c.scratch.max(l.len())];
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
            for a in &self.c.policy.actions {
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
            for p in self.c.next {
                next.push(p.eval(&inp, &mut regs).map_err(eval_err)?);
            }
            for (k, s) in next.iter().enumerate() {
                if let Some(slot) = inp.get_mut(l.next(k)) {
                    *slot = *s;
                }
            }
            margins.push(self.c.margin.eval(&inp, &mut regs).map_err(eval_err)?);
            if let Some(r) = self.c.reward {
                let rv = r.eval(&inp, &mut regs).map_err(eval_err)?;
                ret = ret + rv * S::constant(weight);
            }
            weight *= self.discount;
            state = next;
        }
        Ok((ret, margins))
    }

    fn seeded(theta: &[f64]) -> Vec<D> {
        theta.iter().enumerate().map(|(k, t)| D::variable(*t, k)).collect()
    }

    /// The (clipped) action the policy takes in `state`.
    pub fn action_at(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, SearchError> {
        Ok(self.c.policy.action_at(state, theta)?)
    }

    /// A Gaussian policy's action in `state`: mean + σ·ε per action, ε standard normal
    /// truncated at ±[`TRUNCATION`] (by rejection), clipped to the range; the mean for a
    /// deterministic policy.
    pub fn sample_action(&self, state: &[f64], theta: &[f64], rng: &mut SplitMix64) -> Result<Vec<f64>, SearchError> {
        let mut a = self.action_at(state, theta)?;
        for p in &self.c.policy.actions {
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
            let mean = self.c.policy.action_mean(p, state, theta)?;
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

    /// Interval evaluation of the policy over a state box.
    fn policy_box(&self, state: &[Interval], theta: &[f64]) -> Option<Vec<Interval>> {
        let th: Vec<Interval> = theta.iter().map(|t| Interval::point(*t)).collect();
        let env = IntervalEnv { state, next: &[], action: &[], param: &[], theta: &th };
        let mut a = vec![Interval::point(0.0); self.c.layout.actions];
        for p in &self.c.policy.actions {
            let IVal::Num(u) = interval::eval(&p.expr, &env, StateRef::Current).ok()? else { return None };
            // A Gaussian policy may take any action in the truncated band around its mean.
            let band = TRUNCATION * self.explore.get(p.action).copied().unwrap_or(0.0);
            let u = Interval::new(u.lo - band, u.hi + band);
            let clipped = Interval::new(u.lo.clamp(p.lo, p.hi), u.hi.clamp(p.lo, p.hi));
            if let Some(slot) = a.get_mut(p.action) {
                *slot = clipped;
            }
        }
        Some(a)
    }

    /// Sound check of the rollout from `start` for every parameter in `params`.
    fn box_safe(&self, isim: &dyn IntervalSimulator, start: &[f64], params: &[Interval], theta: &[f64]) -> BoxSafety {
        let mut x: Vec<Interval> = start.iter().map(|v| Interval::point(*v)).collect();
        for _ in 0..self.horizon {
            let Some(u) = self.policy_box(&x, theta) else { return BoxSafety::Unknown };
            match isim.classify(&x, &u, params) {
                BoxSafety::Safe => {}
                other => return other,
            }
            let Some(n) = isim.next_box(&x, &u, params) else { return BoxSafety::Unknown };
            x = n;
        }
        BoxSafety::Safe
    }

    fn sound_safe(&self, isim: &dyn IntervalSimulator, start: &[f64], theta: &[f64]) -> bool {
        let widths: Vec<f64> = self.bounds.iter().map(Interval::width).collect();
        let mut stack = vec![self.bounds.clone()];
        let mut budget = 4096usize;
        while let Some(b) = stack.pop() {
            if budget == 0 {
                return false;
            }
            budget -= 1;
            match self.box_safe(isim, start, &b, theta) {
                BoxSafety::Safe => {}
                BoxSafety::Unsafe => return false,
                BoxSafety::Unknown => {
                    // Split the widest side (relative to the original box); too small = unsafe.
                    let Some((k, rel)) = b
                        .iter()
                        .zip(&widths)
                        .enumerate()
                        .map(|(k, (i, w))| (k, if *w > 0.0 { i.width() / w } else { 0.0 }))
                        .max_by(|a, c| a.1.total_cmp(&c.1))
                    else {
                        return false;
                    };
                    if rel < 1e-6 {
                        return false;
                    }
                    let Some(side) = b.get(k) else { return false };
                    let (l, r) = side.split();
                    let mut lb = b.clone();
                    let mut rb = b.clone();
                    if let (Some(x), Some(y)) = (lb.get_mut(k), rb.get_mut(k)) {
                        *x = l;
                        *y = r;
                    }
                    stack.push(rb);
                    stack.push(lb);
                }
            }
        }
        true
    }
}

impl PolicyStates for AnalyticProblem<'_> {
    fn visited_states(&self, theta: &[f64]) -> Result<Vec<Vec<f64>>, SearchError> {
        let mut out: Vec<Vec<f64>> = Vec::new();
        for s in &self.starts {
            out.push(s.clone());
            if self.horizon < 2 {
                continue;
            }
            for p in &self.instances {
                let mut x = s.clone();
                for _ in 1..self.horizon {
                    let a = self.action_at(&x, theta)?;
                    let o = self.sim.step(&x, &a, p).map_err(eval_err)?;
                    if !o.is_safe() {
                        break;
                    }
                    x = o.next;
                    if !out.contains(&x) {
                        out.push(x.clone());
                    }
                }
            }
        }
        Ok(out)
    }

    fn policy_action(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, SearchError> {
        self.action_at(state, theta)
    }

    fn policy_band(&self, state: &[f64], theta: &[f64]) -> Result<Vec<Vec<f64>>, SearchError> {
        let mean = self.action_at(state, theta)?;
        if !self.is_stochastic() {
            return Ok(vec![mean]);
        }
        let mut out = vec![mean.clone()];
        for side in [-TRUNCATION, TRUNCATION] {
            let mut a = mean.clone();
            for p in &self.c.policy.actions {
                let sigma = self.explore.get(p.action).copied().unwrap_or(0.0);
                let v = (self.c.policy.action_mean(p, state, theta)? + side * sigma).clamp(p.lo, p.hi);
                if let Some(slot) = a.get_mut(p.action) {
                    *slot = v;
                }
            }
            out.push(a);
        }
        Ok(out)
    }
}

fn policy_horizon(model: &Model) -> usize {
    model
        .properties
        .iter()
        .find_map(|p| match p.kind {
            safespec_lang::model::PropertyKind::PolicySafe { horizon: Some(h) } => Some(h as usize),
            _ => None,
        })
        .unwrap_or(1)
}

impl SearchProblem for AnalyticProblem<'_> {
    fn dim(&self) -> usize {
        self.c.layout.thetas
    }

    fn objective(&self, theta: &[f64]) -> Result<(f64, Vec<f64>), SearchError> {
        let n = theta.len();
        let th = Self::seeded(theta);
        let j: D = if let Some(p) = &self.c.policy.objective {
            let l = self.c.layout;
            let mut inp = vec![D::constant(0.0); l.len()];
            for (k, t) in th.iter().enumerate() {
                if let Some(slot) = inp.get_mut(l.theta(k)) {
                    *slot = *t;
                }
            }
            let mut regs = vec![D::constant(0.0); self.c.scratch.max(l.len())];
            p.eval(&inp, &mut regs).map_err(eval_err)?
        } else {
            let mut sum = D::constant(0.0);
            let mut count = 0.0;
            let offsets = self.objective_offsets();
            for s in &self.starts {
                for p in &self.instances {
                    for o in &offsets {
                        let (r, _) = self.rollout(s, p, &th, *o)?;
                        sum = sum + r;
                        count += 1.0;
                    }
                }
            }
            sum / D::constant(count.max(1.0))
        };
        let sign = if self.sense == Sense::Maximize { 1.0 } else { -1.0 };
        let grad = j.d.iter().take(n).map(|g| sign * g).collect();
        Ok((sign * j.v, grad))
    }

    fn constraints(&self, theta: &[f64]) -> Result<Vec<Linearised>, SearchError> {
        let n = theta.len();
        let th = Self::seeded(theta);
        let mut out = Vec::new();
        let offsets = self.margin_offsets();
        for s in &self.starts {
            for p in &self.instances {
                for o in &offsets {
                    let (_, margins) = self.rollout(s, p, &th, *o)?;
                    for m in margins {
                        out.push(Linearised { value: m.v, gradient: m.d.iter().take(n).copied().collect() });
                    }
                }
            }
        }
        Ok(out)
    }

    fn is_safe(&self, theta: &[f64]) -> Result<bool, SearchError> {
        // Fast rejection on the instances, then the sound check over the whole box.
        let offsets = self.margin_offsets();
        for s in &self.starts {
            for p in &self.instances {
                for o in &offsets {
                    match self.rollout::<f64>(s, p, theta, *o) {
                        Ok((_, margins)) if margins.iter().all(|m| *m >= 0.0) => {}
                        _ => return Ok(false),
                    }
                }
            }
        }
        for s in &self.starts {
            if !self.sound_safe(self.sim, s, theta) {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

/// Settings of a whole search run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    /// Iterations (QP steps attempted).
    pub iterations: u32,
    /// One step's settings.
    pub step: StepSettings,
    /// Execute accepted policies on the real system and learn from what happens.
    pub explore: bool,
    /// Bound of the uniform noise on real observations (≤ the spec's observation noise).
    pub real_noise: f64,
    /// Gaussian observation noise σ: when set, the real system's observations get `N(0, σ²)`
    /// noise (instead of `real_noise`) and pruning uses the Gaussian tests of
    /// [`safespec_compiler::observe::noise`] at `confidence`, union-bounded over every observation of the
    /// run (the given ones plus one per start state, step and iteration).
    pub noise_sigma: Option<f64>,
    /// Confidence 1 − δ of Gaussian pruning. Default: 0.999.
    pub confidence: f64,
    /// Take the QP margins from this learned classifier ([`super::classifier`]); every step is
    /// still re-checked by the sound interval proof as well.
    pub classifier: Option<safespec_runtime::svm::Svm>,
    /// Seed for the real system's noise.
    pub seed: u64,
}

impl RunSettings {
    /// The spec's `search { … }` settings.
    pub fn from_model(model: &Model) -> RunSettings {
        let s = &model.search;
        RunSettings {
            iterations: s.iterations,
            step: StepSettings { trust_region: s.trust_region, regularization: s.regularization, margin: s.margin, max_halvings: 30 },
            explore: true,
            real_noise: 0.0,
            noise_sigma: None,
            confidence: 0.999,
            classifier: None,
            seed: model.ensemble.seed,
        }
    }
}

/// One iteration of a run, with what the real system did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunIteration {
    /// The step.
    pub step: Iteration,
    /// θ after the iteration.
    pub theta: Vec<f64>,
    /// The plausible box used for the step.
    pub plausible: Vec<Interval>,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// θ names in order.
    pub theta_names: Vec<String>,
    /// Per iteration.
    pub iterations: Vec<RunIteration>,
    /// Final θ.
    pub theta: Vec<f64>,
    /// Final objective (J under the final plausible set; the spec's sense).
    pub objective: f64,
    /// The final policy's actions at the start states.
    pub actions: StateActions,
    /// Episodes executed on the real system.
    pub real_evaluations: usize,
    /// Of those, episodes that ended unsafe (must be 0).
    pub unsafe_executions: usize,
    /// The final policy's return on the real system, averaged over the start states.
    pub real_return: Option<f64>,
    /// The final plausible box.
    pub plausible: Vec<Interval>,
    /// For one action and horizon 1: the largest action proven safe for the whole final
    /// plausible box at each start state, and its real return (the reference optimum).
    pub best_safe: Vec<(f64, Option<f64>)>,
    /// Observations gathered from the real system.
    pub observations: Vec<Observation>,
    /// Steps taken after the last execution against the final plausible set (not executed).
    pub polish_steps: usize,
    /// The noise model pruning assumed.
    pub noise: NoiseModel,
}

/// The noise the real system adds to what is observed.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RealNoise {
    /// Uniform in [−b, b].
    Uniform(f64),
    /// `N(0, σ²)`.
    Gaussian(f64),
}

impl RealNoise {
    fn draw(self, rng: &mut SplitMix64) -> f64 {
        match self {
            RealNoise::Uniform(b) => b * (2.0 * rng.next_f64() - 1.0),
            RealNoise::Gaussian(s) => {
                // Box–Muller; 1 − U ∈ (0, 1] keeps the logarithm finite.
                let u1 = 1.0 - rng.next_f64();
                let u2 = rng.next_f64();
                s * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            }
        }
    }
}

/// Execute `theta` on the real system (true parameters) from each start; returns
/// (unsafe episodes, mean return, observed transitions).
fn execute(
    sim: &AnalyticSim,
    problem: &AnalyticProblem<'_>,
    truth: &[f64],
    theta: &[f64],
    noise: RealNoise,
    stochastic: bool,
    rng: &mut SplitMix64,
) -> Result<(usize, f64, Vec<Observation>), SearchError> {
    let mut unsafe_n = 0;
    let mut total = 0.0;
    let mut obs = Vec::new();
    for s in &problem.starts {
        let mut x = s.clone();
        let mut weight = 1.0;
        for _ in 0..problem.horizon {
            let a = if stochastic { problem.sample_action(&x, theta, rng)? } else { problem.action_at(&x, theta)? };
            let o = sim.step(&x, &a, truth).map_err(eval_err)?;
            total += weight * o.reward;
            weight *= problem.discount;
            let seen: Vec<f64> = o.next.iter().map(|v| v + noise.draw(rng)).collect();
            obs.push(Observation { state: x.clone(), action: a, next: seen, line: 0 });
            if !o.is_safe() {
                unsafe_n += 1;
                break;
            }
            x = o.next;
        }
    }
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    let mean = total / problem.starts.len().max(1) as f64;
    Ok((unsafe_n, mean, obs))
}

/// The whole search: prune with `observations`, then iterate safe steps, executing each policy
/// on the real system when `settings.explore` and the parameters have true values.
pub fn run(model: &Model, observations: &[Observation], settings: &RunSettings) -> Result<RunReport, SearchError> {
    let sim = AnalyticSim::new(model).map_err(|e| SearchError::Unsupported(e.to_string()))?;
    let Some(Policy::Expr { theta: theta0, .. }) = &model.policy else {
        return Err(SearchError::Unsupported("the spec declares no parameterised policy".into()));
    };
    let theta_names: Vec<String> = theta0.iter().map(|(n, _)| n.clone()).collect();
    let mut theta: Vec<f64> = theta0.iter().map(|(_, v)| *v).collect();
    let truth: Option<Vec<f64>> = model.params.iter().map(|p| p.true_value).collect();
    let mut obs: Vec<Observation> = observations.to_vec();
    let declared = model_bounds(model);
    let starts_n = start_states(model)?.len();
    let horizon = match model.objective.as_ref().map(|o| &o.kind) {
        Some(ObjectiveKind::Return { horizon, .. }) => *horizon as usize,
        _ => policy_horizon(model),
    }
    .max(1);
    let budgeted = observations.len() + settings.iterations as usize * starts_n * horizon;
    let noise_model = match settings.noise_sigma {
        Some(sigma) => NoiseModel::Gaussian(GaussianNoise {
            sigma,
            confidence: settings.confidence,
            max_observations: budgeted,
            state_dims: model.states.len(),
        }),
        None => NoiseModel::Bounded(model.ensemble.observation_noise),
    };
    let real_noise = settings.noise_sigma.map_or(RealNoise::Uniform(settings.real_noise), RealNoise::Gaussian);
    let plausible =
        |obs: &[Observation]| prune_with(&sim, model, &declared, obs, &noise_model).map_err(|e| SearchError::Eval(e.to_string()));
    let mut pr = plausible(&obs)?;
    let mut rng = SplitMix64::new(settings.seed, 0x5EA4C);
    let mut report_iters = Vec::new();
    let (mut real_evals, mut unsafe_execs) = (0usize, 0usize);
    let mut gathered = Vec::new();
    let mut polish = 0usize;
    let mut problem = AnalyticProblem::new(model, &sim, pr.bounds.clone(), pr.instances.clone())?;
    if !problem.is_safe(&theta)? {
        return Err(SearchError::UnsafeStart(format!("θ = {theta:?} under the plausible box {:?}", pr.bounds)));
    }
    let explore = settings.explore && truth.is_some();
    let features = super::classifier::feature_names(model);
    let one_step = |problem: &AnalyticProblem<'_>, theta: &[f64]| match &settings.classifier {
        Some(svm) => step(&ClassifierProblem::new(problem, problem, svm, &features, true)?, theta, &settings.step),
        None => step(problem, theta, &settings.step),
    };
    if let Some(svm) = &settings.classifier {
        if !ClassifierProblem::new(&problem, &problem, svm, &features, true)?.is_safe(&theta)? {
            return Err(SearchError::UnsafeStart(format!("θ = {theta:?}: the classifier does not call the initial policy safe")));
        }
    }
    for _ in 0..settings.iterations {
        let (next, it) = one_step(&problem, &theta)?;
        theta = next;
        report_iters.push(RunIteration { step: it, theta: theta.clone(), plausible: pr.bounds.clone() });
        if let (true, Some(t)) = (explore, truth.as_ref()) {
            let (u, _, new_obs) = execute(&sim, &problem, t, &theta, real_noise, true, &mut rng)?;
            real_evals += problem.starts.len();
            unsafe_execs += u;
            obs.extend(new_obs.iter().cloned());
            gathered.extend(new_obs);
            pr = plausible(&obs)?;
            problem.set_plausible(pr.bounds.clone(), pr.instances.clone());
        }
    }
    if explore {
        // The last execution may have narrowed the plausible set after the last step: polish
        // the policy against the final set (steps are still re-checked; none is executed).
        for _ in 0..settings.iterations {
            let (next, it) = one_step(&problem, &theta)?;
            let done = !it.accepted || it.step_norm < 1e-12;
            theta = next;
            polish += 1;
            if done {
                break;
            }
        }
    }
    let (objective, _) = problem.objective(&theta)?;
    let objective = if problem.sense == Sense::Maximize { objective } else { -objective };
    let actions = problem.start_actions(&theta)?;
    let real_return = match truth.as_ref() {
        Some(t) => {
            let mut r2 = SplitMix64::new(settings.seed, 0xF1AA1);
            Some(execute(&sim, &problem, t, &theta, RealNoise::Uniform(0.0), false, &mut r2)?.1)
        }
        None => None,
    };
    let mut best_safe = Vec::new();
    if let ([Action::Var { lo, hi, .. }], 1) = (model.actions.as_slice(), problem.horizon) {
        for s in &problem.starts {
            let iv = actions::proven_safe_intervals(&sim, &sim, s, Interval::new(*lo, *hi), &pr.bounds, actions::ActionSettings::default());
            let best = iv.iter().map(|i| i.hi).fold(f64::NEG_INFINITY, f64::max);
            if best.is_finite() {
                let ret = truth.as_ref().and_then(|t| sim.step(s, &[best], t).ok()).map(|o| o.reward);
                best_safe.push((best, ret));
            }
        }
    }
    Ok(RunReport {
        theta_names,
        iterations: report_iters,
        theta,
        objective,
        actions,
        real_evaluations: real_evals,
        unsafe_executions: unsafe_execs,
        real_return,
        plausible: pr.bounds,
        best_safe,
        observations: gathered,
        polish_steps: polish,
        noise: noise_model,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn egg(extra_policy: &str) -> Model {
        let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/egg_curling.safe")).unwrap();
        let src = src.replace("  u = exp(th0 + th1 * x)\n", &format!("  u = exp(th0 + th1 * x)\n{extra_policy}"));
        let c = safespec_lang::check_source(&src);
        c.model.unwrap_or_else(|| panic!("{:?}", c.diagnostics))
    }

    #[test]
    fn quadrature_nodes_are_symmetric_and_inside_the_band() {
        let n = quadrature_nodes();
        assert_eq!(n.len(), NODES);
        for (a, b) in n.iter().zip(n.iter().rev()) {
            assert!((a + b).abs() < 1e-8, "{a} {b}");
        }
        assert!(n.iter().all(|e| e.abs() < TRUNCATION));
        // Variance of the truncated normal at ±3: 1 − 2·3·φ(3)/(1 − 2Φ(−3)) ≈ 0.9733 (the
        // probability midpoints of 16 bins under-weight the tails a little: ≈ 0.91).
        #[expect(clippy::cast_precision_loss, reason = "small counts")]
        let var = n.iter().map(|e| e * e).sum::<f64>() / NODES as f64;
        assert!((var - 0.9733).abs() < 0.08, "{var}");
    }

    #[test]
    fn gaussian_policy_keeps_the_whole_band_safe() {
        // Without exploration the declared box (p ≤ 10) allows u ≤ e/10; the Gaussian policy's
        // mean must stay 3σ below it, and the search should get there.
        let model = egg("  noise u = 0.02\n");
        let mut s = RunSettings::from_model(&model);
        s.explore = false;
        let r = run(&model, &[], &s).unwrap();
        let u = r.actions[0].1[0];
        let limit = std::f64::consts::E / 10.0 - TRUNCATION * 0.02;
        assert!(u <= limit + 1e-9, "mean {u} leaves the band unsafe (limit {limit})");
        assert!(u >= limit - 1e-3, "mean {u} far below the limit {limit}");
    }

    #[test]
    fn gaussian_policy_executions_never_fall() {
        let model = egg("  noise u = 0.03\n");
        for seed in 0..4 {
            let mut s = RunSettings::from_model(&model);
            s.seed = seed;
            let r = run(&model, &[], &s).unwrap();
            assert_eq!(r.unsafe_executions, 0, "seed {seed}");
            assert!(r.real_evaluations > 0);
            // The real limit is e/2 (p = 2); every sampled push stayed below it.
            assert!(r.observations.iter().all(|o| o.action[0] <= std::f64::consts::E / 2.0), "seed {seed}");
        }
    }
}
