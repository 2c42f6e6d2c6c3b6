//! `search`: safe policy search by model kind, with typed reports. Expression dynamics get QP
//! steps (Clarabel) each re-checked soundly before it is taken, real executions and pruning;
//! physics scenes the same steps checked over the ensemble's instances; discrete specs a
//! tabular policy improved by safe policy-improvement steps, each checked exactly by the
//! verifier.

use crate::discrete::state_map;
use crate::error::{Error, Result};
use crate::names::{named, named_box, verdict_name, Named, NamedBox, VarNames};
use crate::run::StateAction;
use crate::spec::Spec;
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::mdp::{self, BuildOptions, Mdp};
use safespec_compiler::observe::NoiseModel;
use safespec_lang::ast::Sense;
use safespec_lang::model::{Dynamics, Model, Policy};
use safespec_runtime::svm::Svm;
use safespec_search::analytic::{self, RunReport, RunSettings};
use safespec_search::sampled::{self, SampledReport};
use safespec_search::tabular::{self, TabularReport, TabularSettings};
use safespec_search::StateActions;
use safespec_verifier::classes::{classify, recommended, unsafe_and_goal};
use safespec_verifier::policy::{check_induced, PolicyReport};
use safespec_verifier::solve::{Quantity, SolveOptions};
use serde::Serialize;
use std::collections::BTreeMap;

/// How to search (the command line's options).
#[derive(Debug, Clone)]
pub struct SearchOptions {
    /// Iterations (default: the spec's `search { iterations }`).
    pub iterations: Option<u32>,
    /// Observed real transitions that prune the plausible set first.
    pub observations: Option<String>,
    /// Execute accepted policies on the real system.
    pub explore: bool,
    /// Bound of the uniform noise added to real observations.
    pub noise: f64,
    /// Gaussian observation noise σ instead.
    pub noise_sigma: Option<f64>,
    /// Confidence of Gaussian pruning.
    pub confidence: f64,
    /// Seed of the exploration noise (default: the spec's ensemble seed).
    pub seed: Option<u64>,
    /// A learned safety classifier (JSON) whose margins replace the ensemble's.
    pub classifier: Option<String>,
}

/// One step of a continuous search.
#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    /// The objective in the spec's sense.
    pub objective: f64,
    /// Length of the step taken.
    pub step_norm: f64,
    /// Whether the step was shrunk.
    pub shrunk: bool,
    /// How often it was halved.
    pub halvings: u32,
    /// Active constraints.
    pub active: usize,
    /// Whether the step was taken.
    pub accepted: bool,
    /// The step's status.
    pub status: &'static str,
    /// How the gradient was obtained.
    pub gradient: &'static str,
    /// θ after the step.
    pub theta: Named,
    /// The plausible box after the step (expression dynamics only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plausible: Option<NamedBox>,
}

impl StepReport {
    fn new(step: &safespec_search::Iteration, sense: Option<Sense>, theta: Named, plausible: Option<NamedBox>) -> Self {
        StepReport {
            objective: step.objective_in_sense(sense),
            step_norm: step.step_norm,
            shrunk: step.halvings > 0,
            halvings: step.halvings,
            active: step.active,
            accepted: step.accepted,
            status: step.status,
            gradient: step.gradient,
            theta,
            plausible,
        }
    }
}

/// The final policy of a continuous search.
#[derive(Debug, Clone, Serialize)]
pub struct FinalPolicy {
    /// Final θ.
    pub theta: Named,
    /// The objective's value.
    pub objective: f64,
    /// The return on the real system (expression dynamics only; `null` when not executed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub real_return: Option<Option<f64>>,
    /// The policy's action at each start state (one state and one action variable only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actions: Option<Vec<StateAction>>,
}

/// An observed real transition.
#[derive(Debug, Clone, Serialize)]
pub struct ObservedTransition {
    /// The state.
    pub state: Named,
    /// The action.
    pub action: Named,
    /// The next state.
    pub next: Named,
}

/// The noise model pruning assumed.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "model", rename_all = "lowercase")]
pub enum NoiseReport {
    /// Bounded noise.
    Bounded {
        /// The bound.
        bound: f64,
    },
    /// Gaussian noise at a confidence.
    Gaussian {
        /// σ.
        sigma: f64,
        /// The confidence.
        confidence: f64,
        /// Observations the union bound covers.
        union_bound_observations: usize,
        /// The per-observation multiplier k.
        k: f64,
    },
}

impl NoiseReport {
    fn of(n: &NoiseModel) -> Self {
        match n {
            NoiseModel::Bounded(b) => NoiseReport::Bounded { bound: *b },
            NoiseModel::Gaussian(g) => {
                NoiseReport::Gaussian { sigma: g.sigma, confidence: g.confidence, union_bound_observations: g.max_observations, k: g.k() }
            }
        }
    }
}

/// The best constant action safe for the whole plausible set.
#[derive(Debug, Clone, Serialize)]
pub struct BestSafe {
    /// The action.
    pub action: f64,
    /// Its real return.
    pub real_return: Option<f64>,
}

/// The report of a search on expression dynamics.
#[derive(Debug, Clone, Serialize)]
pub struct AnalyticSearchReport {
    /// The spec file.
    pub spec: String,
    /// Every step.
    pub iterations: Vec<StepReport>,
    /// The final policy.
    #[serde(rename = "final")]
    pub final_policy: FinalPolicy,
    /// Real executions.
    pub real_evaluations: usize,
    /// Real executions that were unsafe.
    pub unsafe_executions: usize,
    /// Polishing steps.
    pub polish_steps: usize,
    /// The noise model of pruning.
    pub noise: NoiseReport,
    /// `classifier` or `ensemble`.
    pub margins: &'static str,
    /// The policy kind.
    pub policy: &'static str,
    /// What the real executions revealed.
    pub real_observations: Vec<ObservedTransition>,
    /// The plausible box at the end.
    pub plausible: NamedBox,
    /// The best constant actions safe for the plausible set.
    pub best_safe_for_plausible_set: Vec<BestSafe>,
}

/// The report of a search on a physics scene.
#[derive(Debug, Clone, Serialize)]
pub struct SceneSearchReport {
    /// The spec file.
    pub spec: String,
    /// Every step.
    pub iterations: Vec<StepReport>,
    /// The final policy.
    #[serde(rename = "final")]
    pub final_policy: FinalPolicy,
    /// Real executions.
    pub real_evaluations: usize,
    /// Real executions that were unsafe.
    pub unsafe_executions: usize,
    /// `classifier` or `ensemble`.
    pub margins: &'static str,
    /// What the checks cover.
    pub check: String,
}

/// One step of the tabular search.
#[derive(Debug, Clone, Serialize)]
pub struct TabularStep {
    /// P(!unsafe U goal).
    pub objective: f64,
    /// States switched (the step's size).
    pub step_norm: usize,
    /// Candidate states.
    pub candidates: usize,
    /// Whether the step was shrunk.
    pub shrunk: bool,
    /// How often it was halved.
    pub halvings: u32,
    /// Always 0 (no constraints).
    pub active: usize,
    /// Whether the step was taken.
    pub accepted: bool,
    /// The step's status.
    pub status: &'static str,
}

/// A state and the action the table takes there (the `verify --policy` file form).
#[derive(Debug, Clone, Serialize)]
pub struct TableRow {
    /// The state's variables.
    pub state: BTreeMap<String, serde_json::Value>,
    /// The action.
    pub action: String,
}

/// The final table.
#[derive(Debug, Clone, Serialize)]
pub struct TabularFinal {
    /// P(!unsafe U goal).
    pub objective: f64,
    /// Pmax(F unsafe) under the table.
    pub pmax_unsafe: Quantity,
    /// Whether the bound holds.
    pub holds: Option<bool>,
    /// The table (states neither unsafe nor goal).
    pub table: Vec<TableRow>,
}

/// The report of a tabular search.
#[derive(Debug, Clone, Serialize)]
pub struct TabularSearchReport {
    /// The spec file.
    pub spec: String,
    /// Always `tabular`.
    pub policy: &'static str,
    /// What is maximised.
    pub objective: &'static str,
    /// The bound on Pmax(F unsafe).
    pub bound: f64,
    /// Where the bound came from (`shield block`, `verify property`, `delta fallback`).
    pub bound_source: crate::shield::BoundSource,
    /// The shield the start table lies in.
    pub shield: String,
    /// Every step.
    pub iterations: Vec<TabularStep>,
    /// The final table.
    #[serde(rename = "final")]
    pub final_table: TabularFinal,
    /// Verifier calls.
    pub verifier_checks: usize,
    /// Always 0.
    pub real_evaluations: usize,
    /// Always 0.
    pub unsafe_executions: usize,
    /// The exact answer beside the local search: the constrained-optimal (possibly randomised)
    /// policy of the occupancy LP at the same bound, re-checked soundly (`safespec pareto SPEC
    /// --bound B --policy-out FILE` writes it); `null` when the LP could not be solved.
    pub constrained: Option<ConstrainedSummary>,
}

/// The occupancy LP's answer at the search's bound.
#[derive(Debug, Clone, Serialize)]
pub struct ConstrainedSummary {
    /// Whether a re-checked policy meets the bound.
    pub feasible: bool,
    /// Its proven `P(!unsafe U goal)` (lower bound), when feasible.
    pub reach: Option<f64>,
    /// Its proven `Pmax(F unsafe)` (upper bound), when feasible.
    pub unsafe_probability: Option<f64>,
    /// States where it randomises.
    pub randomised_states: Option<usize>,
    /// Why it is missing or what to do with it.
    pub note: String,
}

/// The policy file of a continuous search (`search --out`).
#[derive(Debug, Clone, Serialize)]
pub struct ThetaPolicy {
    /// The spec file.
    pub spec: String,
    /// Final θ.
    pub theta: Named,
}

/// A continuous search's outcome: the report, the policy file, and the library's own report
/// with the variable names (for text in model order).
#[derive(Debug, Clone)]
pub struct AnalyticSearch {
    /// The report.
    pub report: AnalyticSearchReport,
    /// The policy file.
    pub policy: ThetaPolicy,
    /// The search's own report.
    pub raw: RunReport,
    /// The model's variable names.
    pub names: VarNames,
}

/// A physics-scene search's outcome.
#[derive(Debug, Clone)]
pub struct SceneSearch {
    /// The report.
    pub report: SceneSearchReport,
    /// The policy file.
    pub policy: ThetaPolicy,
    /// The search's own report.
    pub raw: SampledReport,
    /// The model's variable names.
    pub names: VarNames,
}

/// A tabular search's outcome.
#[derive(Debug, Clone)]
pub struct TabularSearch {
    /// The report.
    pub report: TabularSearchReport,
    /// The final check.
    pub check: PolicyReport,
    /// The search's own report.
    pub raw: TabularReport,
}

/// What `search` did, by model kind.
#[derive(Debug, Clone)]
pub enum SearchOutcome {
    /// Expression dynamics.
    Analytic(Box<AnalyticSearch>),
    /// A physics scene.
    Scene(Box<SceneSearch>),
    /// A discrete spec.
    Tabular(Box<TabularSearch>),
}

impl SearchOutcome {
    /// Whether the outcome is a violation: a real execution was unsafe, or the final table's
    /// bound is not proven.
    pub fn violated(&self) -> bool {
        match self {
            SearchOutcome::Analytic(a) => a.raw.unsafe_executions > 0,
            SearchOutcome::Scene(s) => s.raw.unsafe_executions > 0,
            SearchOutcome::Tabular(t) => t.check.holds != Some(true),
        }
    }
}

/// Search `spec` by its kind (the spec must be discrete or have dynamics).
pub fn search(spec: &Spec, opts: &SearchOptions) -> Result<SearchOutcome> {
    if spec.is_discrete() {
        return tabular_search(spec, opts).map(|t| SearchOutcome::Tabular(Box::new(t)));
    }
    spec.require_continuous()?;
    if let Dynamics::Scene(_) = spec.model.dynamics {
        return scene_search(spec, opts).map(|s| SearchOutcome::Scene(Box::new(s)));
    }
    analytic_search(spec, opts).map(|a| SearchOutcome::Analytic(Box::new(a)))
}

fn in_spec(spec: &Spec) -> impl Fn(String) -> Error + '_ {
    move |m| Error::input(format!("{}: {m}", spec.file))
}

fn load_classifier(path: &str) -> Result<Svm> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::input(format!("{path}: {e}")))?;
    Svm::from_json(&text).map_err(|e| Error::input(format!("{path}: {e}")))
}

fn margins(classifier: bool) -> &'static str {
    if classifier {
        "classifier"
    } else {
        "ensemble"
    }
}

/// Whether the spec's policy declares exploration noise.
fn gaussian_policy(model: &Model) -> bool {
    matches!(&model.policy, Some(Policy::Expr { noise, .. }) if noise.iter().any(|(_, s)| *s > 0.0))
}

/// For specs with one state and one action variable: the policy's action at each start state,
/// so a user can check it by hand.
fn start_actions(names: &VarNames, at: &StateActions) -> Option<Vec<StateAction>> {
    (names.states.len() == 1 && names.actions.len() == 1)
        .then(|| at.iter().map(|(s, a)| StateAction { state: named(&names.states, s), action: named(&names.actions, a) }).collect())
}

fn analytic_search(spec: &Spec, opts: &SearchOptions) -> Result<AnalyticSearch> {
    let model = &spec.model;
    let sim = AnalyticSim::new(model).map_err(|e| in_spec(spec)(e.to_string()))?;
    let observations = match &opts.observations {
        Some(p) => crate::ensemble::load_observations(p, model, &sim)?,
        None => Vec::new(),
    };
    if !(opts.noise.is_finite() && opts.noise >= 0.0) {
        return Err(Error::input("--noise must be a finite number ≥ 0"));
    }
    if let Some(s) = opts.noise_sigma {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::input("--noise-sigma must be a finite number > 0"));
        }
        if !(opts.confidence > 0.0 && opts.confidence < 1.0) {
            return Err(Error::input("--confidence must lie strictly between 0 and 1"));
        }
    } else if opts.noise > model.ensemble.observation_noise {
        return Err(Error::input(format!(
            "--noise {} exceeds the spec's observation_noise {}: the true parameters could then be pruned away",
            opts.noise, model.ensemble.observation_noise
        )));
    }
    let mut settings = RunSettings::from_model(model);
    if let Some(n) = opts.iterations {
        settings.iterations = n;
    }
    settings.explore = opts.explore;
    settings.real_noise = opts.noise;
    settings.noise_sigma = opts.noise_sigma;
    if let Some(path) = &opts.classifier {
        settings.classifier = Some(load_classifier(path)?);
    }
    settings.confidence = opts.confidence;
    if let Some(s) = opts.seed {
        settings.seed = s;
    }
    let raw = analytic::run(model, &observations, &settings).map_err(|e| in_spec(spec)(e.to_string()))?;
    let names = VarNames::of(model);
    let sense = model.objective.as_ref().map(|o| o.sense);
    let iterations = raw
        .iterations
        .iter()
        .map(|it| StepReport::new(&it.step, sense, named(&raw.theta_names, &it.theta), Some(named_box(&names.params, &it.plausible))))
        .collect();
    let report = AnalyticSearchReport {
        spec: spec.file.clone(),
        iterations,
        final_policy: FinalPolicy {
            theta: named(&raw.theta_names, &raw.theta),
            objective: raw.objective,
            real_return: Some(raw.real_return),
            actions: start_actions(&names, &raw.actions),
        },
        real_evaluations: raw.real_evaluations,
        unsafe_executions: raw.unsafe_executions,
        polish_steps: raw.polish_steps,
        noise: NoiseReport::of(&raw.noise),
        margins: margins(opts.classifier.is_some()),
        policy: if gaussian_policy(model) { "gaussian (final.actions are the means)" } else { "deterministic" },
        real_observations: raw
            .observations
            .iter()
            .map(|o| ObservedTransition {
                state: named(&names.states, &o.state),
                action: named(&names.actions, &o.action),
                next: named(&names.states, &o.next),
            })
            .collect(),
        plausible: named_box(&names.params, &raw.plausible),
        best_safe_for_plausible_set: raw.best_safe.iter().map(|(a, r)| BestSafe { action: *a, real_return: *r }).collect(),
    };
    let policy = ThetaPolicy { spec: spec.file.clone(), theta: named(&raw.theta_names, &raw.theta) };
    Ok(AnalyticSearch { report, policy, raw, names })
}

/// Physics-scene specs: margins and checks over the ensemble instances (not sound between them).
fn scene_search(spec: &Spec, opts: &SearchOptions) -> Result<SceneSearch> {
    let model = &spec.model;
    if opts.observations.is_some() {
        return Err(Error::input("--observations: pruning is not available for physics scenes yet"));
    }
    if opts.noise_sigma.is_some() {
        return Err(Error::input("--noise-sigma: pruning is not available for physics scenes yet"));
    }
    let classifier = opts.classifier.as_deref().map(load_classifier).transpose()?;
    let sim = safespec_physics::simulator_for_scene(model).map_err(|e| in_spec(spec)(e.to_string()))?;
    let settings = RunSettings::from_model(model).step;
    let iterations = opts.iterations.unwrap_or(model.search.iterations);
    let raw =
        sampled::run_with(sim.as_ref(), model, iterations, &settings, classifier.as_ref()).map_err(|e| in_spec(spec)(e.to_string()))?;
    let names = VarNames::of(model);
    let sense = model.objective.as_ref().map(|o| o.sense);
    let report = SceneSearchReport {
        spec: spec.file.clone(),
        iterations: raw.iterations.iter().map(|(it, th)| StepReport::new(it, sense, named(&raw.theta_names, th), None)).collect(),
        final_policy: FinalPolicy {
            theta: named(&raw.theta_names, &raw.theta),
            objective: raw.objective,
            real_return: None,
            actions: start_actions(&names, &raw.actions),
        },
        real_evaluations: raw.real_evaluations,
        unsafe_executions: raw.unsafe_executions,
        margins: margins(classifier.is_some()),
        check: match model.ensemble.scenario {
            Some(s) => format!("ensemble verdict `all` over {} i.i.d. uniform instances; {}", raw.instances, s.certificate(raw.instances)),
            None => format!(
                "ensemble verdict `{}` over {} instances (not sound between instances)",
                verdict_name(model.ensemble.verdict),
                raw.instances
            ),
        },
    };
    let policy = ThetaPolicy { spec: spec.file.clone(), theta: named(&raw.theta_names, &raw.theta) };
    Ok(SceneSearch { report, policy, raw, names })
}

/// Discrete specs: safe policy-improvement steps on a deterministic table (see
/// `safespec_search::tabular`), starting inside the recommended shield, each step checked
/// exactly by the verifier (`Pmax(F unsafe) <= bound` on the model the table induces).
fn tabular_search(spec: &Spec, opts: &SearchOptions) -> Result<TabularSearch> {
    let model = &spec.model;
    if opts.observations.is_some() || opts.classifier.is_some() || opts.noise_sigma.is_some() {
        return Err(Error::input("--observations, --classifier and --noise-sigma apply to continuous specs only"));
    }
    let fail = in_spec(spec);
    let m = mdp::build(model, &BuildOptions::default()).map_err(|e| fail(e.to_string()))?;
    let props = mdp::lower_properties(model, &m).map_err(|e| fail(e.to_string()))?;
    let (unsafe_set, goal) = unsafe_and_goal(&m);
    let Some(goal) = goal else {
        return Err(fail("a tabular search maximises P(!unsafe U goal): declare a `goal` predicate".into()));
    };
    let shield_bound = crate::shield::bound_of(spec, &props, &unsafe_set, None);
    let bound = shield_bound.value;
    let solve = SolveOptions::default();
    let classes = classify(&m, &unsafe_set, Some(&goal), model.delta, bound, &solve);
    let Some(shield) = recommended(&classes) else {
        return Err(fail(format!("no shield meets Pmax(F unsafe) <= {}: no safe start table", shield_bound.describe())));
    };
    // Start: in each state the shield's first allowed choice (any table inside the shield
    // meets the bound), else the state's first choice.
    let start: Vec<usize> = (0..m.num_states())
        .map(|s| m.choices(s).find(|c| shield.allowed.get(*c).copied().unwrap_or(false)).unwrap_or(m.choices(s).start))
        .collect();
    let induce = |t: &[usize]| -> Mdp {
        let mut keep = vec![false; m.num_choices()];
        for c in t {
            if let Some(k) = keep.get_mut(*c) {
                *k = true;
            }
        }
        m.restrict(&keep).0
    };
    let mut checks = 0usize;
    let mut check = |t: &[usize]| -> Result<bool, safespec_search::SearchError> {
        checks += 1;
        Ok(check_induced(&induce(t), 0, &unsafe_set, bound, &solve).holds == Some(true))
    };
    let iterations = opts.iterations.unwrap_or(model.search.iterations);
    let raw =
        tabular::search(&m, &unsafe_set, &goal, start, &mut check, TabularSettings { iterations }).map_err(|e| fail(e.to_string()))?;
    let fin = check_induced(&induce(&raw.table), 0, &unsafe_set, bound, &solve);
    let table = table_rows(&m, &raw.table, &unsafe_set, &goal);
    let steps = raw
        .iterations
        .iter()
        .map(|it| TabularStep {
            objective: it.objective,
            step_norm: it.switched,
            candidates: it.candidates,
            shrunk: it.halvings > 0,
            halvings: it.halvings,
            active: 0,
            accepted: it.accepted,
            status: it.status,
        })
        .collect();
    let report = TabularSearchReport {
        spec: spec.file.clone(),
        policy: "tabular",
        objective: "P(!unsafe U goal) from the initial states",
        bound,
        bound_source: shield_bound.source,
        shield: shield.name.clone(),
        iterations: steps,
        final_table: TabularFinal { objective: raw.objective, pmax_unsafe: fin.pmax_unsafe, holds: fin.holds, table },
        verifier_checks: checks,
        real_evaluations: 0,
        unsafe_executions: 0,
        constrained: Some(constrained_summary(spec, bound, shield_bound.source)),
    };
    Ok(TabularSearch { report, check: fin, raw })
}

/// The occupancy LP at `bound`, summarised (a solver failure is a note, never a search error).
fn constrained_summary(spec: &Spec, bound: f64, source: crate::shield::BoundSource) -> ConstrainedSummary {
    match crate::constrained::constrained(spec, &crate::constrained::Objectives::default(), bound, source.as_str()) {
        Ok(r) => {
            let chosen = r.chosen.as_ref().filter(|_| r.feasible);
            ConstrainedSummary {
                feasible: r.feasible,
                reach: chosen.map(|a| a.recheck.reach.lower),
                unsafe_probability: chosen.map(|a| a.recheck.unsafe_probability.upper),
                randomised_states: chosen.map(|a| a.lp.randomised_states),
                note: if r.feasible {
                    format!("write it with `safespec pareto {} --bound {bound} --policy-out FILE`; ship it with `compile --policy FILE` or `shield {{ kind: best }}`", spec.file)
                } else {
                    "no policy meets the bound".into()
                },
            }
        }
        Err(e) => {
            ConstrainedSummary { feasible: false, reach: None, unsafe_probability: None, randomised_states: None, note: e.to_string() }
        }
    }
}

/// The table's rows for states that are neither unsafe nor goal.
fn table_rows(m: &Mdp, table: &[usize], unsafe_set: &[bool], goal: &[bool]) -> Vec<TableRow> {
    (0..m.num_states())
        .filter(|s| !unsafe_set.get(*s).copied().unwrap_or(false) && !goal.get(*s).copied().unwrap_or(false))
        .filter_map(|s| table.get(s).map(|c| TableRow { state: state_map(m, s), action: m.action_name(*c).to_string() }))
        .collect()
}
