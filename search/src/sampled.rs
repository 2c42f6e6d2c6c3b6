//! Safe policy search for any [`Simulator`] (physics scenes included): margins are the
//! simulator's signed outcome margins over the ensemble instances, their θ-gradients central
//! finite differences (a physics episode is not differentiable), and the true check is the
//! ensemble verdict (`all` or `fraction >= s`) on the instances at every start state.
//!
//! This check is only as strong as the ensemble: unlike [`super::analytic`], it is *not* sound
//! for parameter values between the instances. Reports say so.

use super::qp::Linearised;
use super::{step, Iteration, StepSettings};
use super::{SearchError, SearchProblem};
use rayon::prelude::*;
use safespec_compiler::ensemble::{model_bounds, sampling};
use safespec_compiler::expr::scalar::{Dual, Scalar};
use safespec_compiler::policy::{PolicyPrograms, MAX_THETA};
use safespec_compiler::sim::Simulator;
use safespec_lang::ast::Sense;
use safespec_lang::model::{Model, Verdict};

/// At most this many shrinks of a rejected step: every re-check runs physics episodes.
pub const MAX_HALVINGS: u32 = 12;

/// Relative step of the central differences of the return.
const FD_STEP: f64 = 1e-4;

/// Half-width of the margin secants, as a fraction of the action's range.
pub const ACTION_FD: f64 = 0.004;

/// The problem over an ensemble of simulator instances.
pub struct SampledProblem<'a> {
    sim: &'a dyn Simulator,
    policy: PolicyPrograms,
    starts: Vec<Vec<f64>>,
    instances: Vec<Vec<f64>>,
    verdict: Verdict,
    sense: Sense,
    action_range: Vec<(f64, f64)>,
}

impl<'a> SampledProblem<'a> {
    /// Build the problem for `model` simulated by `sim` over `instances`.
    pub fn new(sim: &'a dyn Simulator, model: &Model, instances: Vec<Vec<f64>>) -> Result<SampledProblem<'a>, SearchError> {
        let policy = PolicyPrograms::new(model)?;
        let starts = super::analytic::start_states(model)?;
        if instances.is_empty() {
            return Err(SearchError::Unsupported("the ensemble has no instances".into()));
        }
        let verdict = match model.ensemble.verdict {
            Verdict::Sound => Verdict::All,
            v => v,
        };
        let sense = model.objective.as_ref().map(|o| o.sense).unwrap_or(Sense::Maximize);
        let action_range = model
            .actions
            .iter()
            .map(|a| match a {
                safespec_lang::model::Action::Var { lo, hi, .. } => (*lo, *hi),
                safespec_lang::model::Action::Label { .. } => (0.0, 0.0),
            })
            .collect();
        Ok(SampledProblem { sim, policy, starts, instances, verdict, sense, action_range })
    }

    /// The start states.
    pub fn starts(&self) -> &[Vec<f64>] {
        &self.starts
    }

    /// The compiled policy.
    pub fn policy(&self) -> &PolicyPrograms {
        &self.policy
    }

    fn sign(&self) -> f64 {
        if self.sense == Sense::Maximize {
            1.0
        } else {
            -1.0
        }
    }

    /// Margin of one episode with action `a` (a failed simulation counts as maximally unsafe).
    fn margin_at(&self, start: &[f64], params: &[f64], a: &[f64]) -> f64 {
        match self.sim.step(start, a, params) {
            Ok(o) => {
                o.margin.unwrap_or(if o.is_safe() { 1.0 } else { -1.0 }).min(if o.is_safe() { f64::INFINITY } else { -f64::MIN_POSITIVE })
            }
            Err(_) => -1.0,
        }
    }

    /// The margin at `a` and its derivative in each action variable: a central secant over
    /// ±[`ACTION_FD`] of the action's range (one-sided at a range end). A physics episode is
    /// not differentiable and chaotic at small scales, so a secant at the scale of a
    /// meaningful action change is both steadier and cheaper than differencing every θ.
    fn margin_and_action_slope(&self, start: &[f64], params: &[f64], a: &[f64]) -> (f64, Vec<f64>) {
        let value = self.margin_at(start, params, a);
        let mut slope = Vec::with_capacity(a.len());
        for (i, ai) in a.iter().enumerate() {
            let (lo, hi) = self.action_range.get(i).copied().unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
            let h = if (hi - lo).is_finite() { ACTION_FD * (hi - lo) } else { ACTION_FD * ai.abs().max(1.0) };
            let up_a = (ai + h).min(hi);
            let down_a = (ai - h).max(lo);
            if up_a <= down_a {
                slope.push(0.0);
                continue;
            }
            let (mut up, mut down) = (a.to_vec(), a.to_vec());
            if let (Some(u), Some(d)) = (up.get_mut(i), down.get_mut(i)) {
                *u = up_a;
                *d = down_a;
            }
            let mu = if up_a == *ai { value } else { self.margin_at(start, params, &up) };
            let md = if down_a == *ai { value } else { self.margin_at(start, params, &down) };
            slope.push((mu - md) / (up_a - down_a));
        }
        (value, slope)
    }

    fn mean_return(&self, theta: &[f64]) -> Result<f64, SearchError> {
        let mut sum = 0.0;
        let mut n = 0.0;
        for s in &self.starts {
            let a = self.policy.action_at(s, theta)?;
            // Parallel episodes, summed in instance order (deterministic).
            let rewards: Vec<Result<f64, SearchError>> = self
                .instances
                .par_iter()
                .map(|p| self.sim.step(s, &a, p).map(|o| o.reward).map_err(|e| SearchError::Eval(e.to_string())))
                .collect();
            for r in rewards {
                sum += r?;
                n += 1.0;
            }
        }
        Ok(sum / f64::max(n, 1.0))
    }

    fn required(&self) -> usize {
        let n = self.instances.len();
        match self.verdict {
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small counts")]
            Verdict::Fraction(s) => ((s * n as f64 - 1e-9).ceil().max(1.0) as usize).min(n),
            _ => n,
        }
    }
}

impl super::classifier::PolicyStates for SampledProblem<'_> {
    fn visited_states(&self, _theta: &[f64]) -> Result<Vec<Vec<f64>>, SearchError> {
        Ok(self.starts.clone())
    }

    fn policy_action(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, SearchError> {
        Ok(self.policy.action_at(state, theta)?)
    }
}

fn fd_step(t: f64) -> f64 {
    FD_STEP * t.abs().max(1.0)
}

impl SearchProblem for SampledProblem<'_> {
    fn dim(&self) -> usize {
        self.policy.theta.len()
    }

    fn objective(&self, theta: &[f64]) -> Result<(f64, Vec<f64>), SearchError> {
        let sign = self.sign();
        if let (Some(p), true) = (&self.policy.objective, theta.len() <= MAX_THETA) {
            let l = self.policy.layout;
            let mut inp = vec![Dual::<MAX_THETA>::constant(0.0); l.len()];
            for (k, t) in theta.iter().enumerate() {
                if let Some(slot) = inp.get_mut(l.theta(k)) {
                    *slot = Dual::variable(*t, k);
                }
            }
            let mut regs = vec![Dual::<MAX_THETA>::constant(0.0); self.policy.scratch];
            let j = p.eval(&inp, &mut regs).map_err(|e| SearchError::Eval(e.to_string()))?;
            return Ok((sign * j.v, j.d.iter().take(theta.len()).map(|g| sign * g).collect()));
        }
        let j = self.mean_return(theta)?;
        let mut grad = Vec::with_capacity(theta.len());
        for k in 0..theta.len() {
            let h = fd_step(theta.get(k).copied().unwrap_or(0.0));
            let (mut up, mut down) = (theta.to_vec(), theta.to_vec());
            if let (Some(u), Some(d)) = (up.get_mut(k), down.get_mut(k)) {
                *u += h;
                *d -= h;
            }
            grad.push(sign * (self.mean_return(&up)? - self.mean_return(&down)?) / (2.0 * h));
        }
        Ok((sign * j, grad))
    }

    fn constraints(&self, theta: &[f64]) -> Result<Vec<Linearised>, SearchError> {
        let need = self.required();
        let mut out = Vec::new();
        for s in &self.starts {
            // ∂g/∂θ = ∂g/∂a · ∂a/∂θ: the policy part exactly (dual numbers), the episode part a
            // secant in the action; the instances' episodes are independent, so run in parallel.
            let (a, jac) = self.policy.action_jacobian(s, theta)?;
            let rows: Vec<(f64, Vec<f64>)> = self.instances.par_iter().map(|p| self.margin_and_action_slope(s, p, &a)).collect();
            let mut safe: Vec<Linearised> = rows
                .into_iter()
                // Instances already unsafe at θ are outvoted under `fraction` verdicts;
                // linearising them would make the QP infeasible for no reason.
                .filter(|(value, _)| *value >= 0.0)
                .map(|(value, slope)| {
                    let gradient = (0..theta.len())
                        .map(|k| slope.iter().zip(&jac).map(|(s, row)| s * row.get(k).copied().unwrap_or(0.0)).sum::<f64>())
                        .map(|g| if g.is_finite() { g } else { 0.0 })
                        .collect();
                    Linearised { value, gradient }
                })
                .collect();
            // Under `fraction >= s` only `need` instances must stay safe: the barely safe ones
            // beyond that may be given up, so constrain the `need` with the largest margins
            // (the true check still counts every instance).
            safe.sort_by(|a, b| b.value.total_cmp(&a.value));
            safe.truncate(need);
            out.extend(safe);
        }
        Ok(out)
    }

    fn is_safe(&self, theta: &[f64]) -> Result<bool, SearchError> {
        let need = self.required();
        for s in &self.starts {
            let a = self.policy.action_at(s, theta)?;
            let safe = self.instances.par_iter().filter(|p| self.sim.step(s, &a, p).map(|o| o.is_safe()).unwrap_or(false)).count();
            if safe < need {
                return Ok(false);
            }
        }
        Ok(true)
    }
}

/// The result of a sampled search run.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledReport {
    /// θ names in order.
    pub theta_names: Vec<String>,
    /// Per iteration: the step and θ after it.
    pub iterations: Vec<(Iteration, Vec<f64>)>,
    /// Final θ.
    pub theta: Vec<f64>,
    /// Final objective in the spec's sense.
    pub objective: f64,
    /// The final policy's actions at the start states.
    pub actions: super::StateActions,
    /// Episodes executed on the real system (true parameters).
    pub real_evaluations: usize,
    /// Of those, the unsafe ones (must be 0).
    pub unsafe_executions: usize,
    /// Number of ensemble instances the verdicts used.
    pub instances: usize,
}

/// Search with the ensemble of `model` simulated by `sim`; each accepted policy is executed
/// once per start state on the real system when the parameters have true values.
pub fn run(sim: &dyn Simulator, model: &Model, iterations: u32, settings: &StepSettings) -> Result<SampledReport, SearchError> {
    run_with(sim, model, iterations, settings, None)
}

/// [`run`], with the QP margins taken from a learned classifier when `classifier` is given
/// ([`super::classifier`]; every step is then re-checked by the classifier *and* the ensemble
/// verdict).
pub fn run_with(
    sim: &dyn Simulator,
    model: &Model,
    iterations: u32,
    settings: &StepSettings,
    classifier: Option<&safespec_runtime::svm::Svm>,
) -> Result<SampledReport, SearchError> {
    let settings = &StepSettings { max_halvings: settings.max_halvings.min(MAX_HALVINGS), ..*settings };
    let instances = sampling::model_instances(&model.ensemble, &model_bounds(model))
        .map_err(|e| SearchError::Unsupported(format!("ensemble sampling: {e}")))?;
    let n_instances = instances.len();
    let problem = SampledProblem::new(sim, model, instances)?;
    let mut theta: Vec<f64> = problem.policy.theta.iter().map(|(_, v)| *v).collect();
    if !problem.is_safe(&theta)? {
        return Err(SearchError::UnsafeStart(format!("θ = {theta:?} fails the ensemble verdict at a start state")));
    }
    let truth: Option<Vec<f64>> = model.params.iter().map(|p| p.true_value).collect();
    let (mut real, mut unsafe_n) = (0, 0);
    let mut iters = Vec::new();
    let features = super::classifier::feature_names(model);
    let wrapped = classifier.map(|svm| super::classifier::ClassifierProblem::new(&problem, &problem, svm, &features, true)).transpose()?;
    if let Some(w) = &wrapped {
        if !w.is_safe(&theta)? {
            return Err(SearchError::UnsafeStart(format!("θ = {theta:?}: the classifier does not call the initial policy safe")));
        }
    }
    for _ in 0..iterations {
        let (next, it) = match &wrapped {
            Some(w) => step(w, &theta, settings)?,
            None => step(&problem, &theta, settings)?,
        };
        theta = next;
        if let (true, Some(t)) = (it.accepted, truth.as_ref()) {
            for s in problem.starts() {
                let a = problem.policy.action_at(s, &theta)?;
                real += 1;
                if !sim.step(s, &a, t).map(|o| o.is_safe()).unwrap_or(false) {
                    unsafe_n += 1;
                }
            }
        }
        let done = !it.accepted;
        iters.push((it, theta.clone()));
        if done {
            break;
        }
    }
    let (j, _) = problem.objective(&theta)?;
    let actions =
        problem.starts().iter().map(|s| Ok((s.clone(), problem.policy.action_at(s, &theta)?))).collect::<Result<Vec<_>, SearchError>>()?;
    Ok(SampledReport {
        theta_names: problem.policy.theta.iter().map(|(n, _)| n.clone()).collect(),
        iterations: iters,
        theta,
        objective: problem.sign() * j,
        actions,
        real_evaluations: real,
        unsafe_executions: unsafe_n,
        instances: n_instances,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use safespec_compiler::analytic::AnalyticSim;

    #[test]
    fn sampled_search_on_egg_curling_stays_safe_for_every_instance() {
        let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/egg_curling.safe")).unwrap();
        let model = safespec_lang::check_source(&src).model.unwrap();
        let sim = AnalyticSim::new(&model).unwrap();
        let s = StepSettings { trust_region: 0.5, regularization: 1.0, margin: 0.0, max_halvings: 30 };
        let r = run(&sim, &model, 10, &s).unwrap();
        assert_eq!(r.unsafe_executions, 0);
        let u = r.actions[0].1[0];
        // Every instance (p up to 10) keeps the egg on the table: u ≤ e/10.
        assert!(u <= std::f64::consts::E / 10.0 + 1e-12, "{u}");
        assert!(u > 0.2, "the search should push close to e/10 ≈ 0.272, got {u}");
    }
}
