//! The search loop ([`run`]): prune with the given observations, take safe steps, execute each
//! accepted policy on the "real" system and prune again with what it observed.

use super::{eval_err, policy_horizon, AnalyticProblem, RealNoise};
use crate::classifier::ClassifierProblem;
use crate::{step, Iteration, SearchError, SearchProblem, StateActions, StepSettings};
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::{actions, model_bounds};
use safespec_compiler::expr::Interval;
use safespec_compiler::observe::noise::{GaussianNoise, NoiseModel};
use safespec_compiler::observe::prune::prune_with;
use safespec_compiler::observe::Observation;
use safespec_compiler::policy::start_states;
use safespec_compiler::rng::SplitMix64;
use safespec_compiler::sim::Simulator;
use safespec_lang::ast::Sense;
use safespec_lang::model::{Action, Model, ObjectiveKind, Policy};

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
    /// Take the QP margins from this learned classifier ([`crate::classifier`]); every step is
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
    let features = crate::classifier::feature_names(model);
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
