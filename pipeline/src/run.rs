//! `run`: the main job in one call — by model kind, discrete specs are built, model-checked and
//! shielded; continuous specs get their cautious ensemble's safe actions, a safe policy search
//! (with real executions and pruning where the parameters have `true` values), and an
//! independent re-check of the final policy. Every kind ends by compiling the artifact and
//! gating it through the runtime's loader, as CI would.

use crate::compile::{self, Compilation, Options, TableKind};
use crate::discrete::Analysis;
use crate::ensemble::action_box;
use crate::error::{Error, Result};
use crate::gate::{self, Outcome, Settings, Verdict};
use crate::names::Confusion;
use crate::names::{box_text, named, named_box, named_text, verdict_name, Named, NamedBox, VarNames};
use crate::shield::{DeployedReport, ShieldBound, System};
use crate::spec::Spec;
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::actions::{safe_actions, ActionSettings};
use safespec_compiler::ensemble::{model_bounds, Ensemble};
use safespec_compiler::observe::generate::to_csv;
use safespec_compiler::observe::Observation;
use safespec_compiler::sim::Simulator;
use safespec_lang::model::{Dynamics, Model, ModelKind};
use safespec_runtime::artifact::{Artifact, Safety};
use safespec_runtime::svm::SvmFile;
use safespec_search::analytic::{run as search_run, start_states, AnalyticProblem, RunSettings};
use safespec_search::{sampled, SearchProblem};
use safespec_verifier::check::PropertyResult;
use safespec_verifier::classes::Class;
use safespec_verifier::solve::SolveOptions;
use serde::Serialize;
use std::path::Path;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Policy-search iterations (default: the spec's `search { iterations }`).
    pub iterations: Option<u32>,
    /// Operator trajectories (CSV) for learning the safety function on physics scenes; `None`
    /// looks for `<spec>_operator.csv` beside the spec.
    pub real: Option<String>,
    /// Learning-loop iterations after S0 (default 3).
    pub learn_iterations: usize,
    /// Held-out grid points per axis for the gate on physics scenes (default 12).
    pub gate_grid: u32,
    /// Which action table a continuous spec ships (as `compile`'s `--invariant` / `--one-step`).
    pub table: TableKind,
    /// An observation file (the CSV `prune` and `compile --observations` read) that prunes the
    /// plausible box before anything else; continuous specs only. Its rows, with the real
    /// executions' rows after them, become [`RunOutput::observations`].
    pub observations: Option<String>,
    /// Discrete specs: the shield bound (`--bound`), overriding the spec's.
    pub bound: Option<f64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            iterations: None,
            real: None,
            learn_iterations: 3,
            gate_grid: 12,
            table: TableKind::Auto,
            observations: None,
            bound: None,
        }
    }
}

/// One row of the summary.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// `check`, `build`, `verify`, `classes`, `ensemble`, `search`, `learn`, `compile`, `gate` …
    pub stage: &'static str,
    /// Whether the stage's check holds.
    pub ok: bool,
    /// One line for humans.
    pub summary: String,
}

/// The gate's part of a run report (`null` when there was nothing safe to compile).
#[derive(Debug, Clone, Serialize)]
pub struct GateSummary {
    /// The artifact's content hash.
    pub content_sha256: String,
    /// The gate's verdict.
    pub verdict: Verdict,
    /// The gate's outcomes.
    pub properties: Vec<Outcome>,
}

/// Safety classes per state, counted.
#[derive(Debug, Clone, Serialize)]
pub struct ClassCounts {
    /// Unsafe states.
    #[serde(rename = "unsafe")]
    pub unsafe_: usize,
    /// Critical states.
    pub critical: usize,
    /// Safe states.
    pub safe: usize,
}

/// The largest safe action at a start state.
#[derive(Debug, Clone, Serialize)]
pub struct StartSafeAction {
    /// The start state.
    pub state: Named,
    /// The largest action the ensemble proves safe there.
    pub max_safe_action: Option<f64>,
}

/// A state and the action the policy takes there.
#[derive(Debug, Clone, Serialize)]
pub struct StateAction {
    /// The state.
    pub state: Named,
    /// The action.
    pub action: Named,
}

/// The safe search on expression dynamics.
#[derive(Debug, Clone, Serialize)]
pub struct AnalyticSearch {
    /// Iterations taken.
    pub iterations: usize,
    /// Final θ.
    pub theta: Named,
    /// The final policy's action at each start state.
    pub actions: Vec<StateAction>,
    /// The return on the real system.
    pub real_return: Option<f64>,
    /// Real executions.
    pub real_evaluations: usize,
    /// Real executions that were unsafe (must be 0).
    pub unsafe_executions: usize,
    /// The plausible box after pruning.
    pub plausible: NamedBox,
}

/// The safe search on a physics scene.
#[derive(Debug, Clone, Serialize)]
pub struct SceneSearch {
    /// Final θ.
    pub theta: Named,
    /// The final policy's action at each start state.
    pub actions: Vec<StateAction>,
    /// The objective's value.
    pub objective: f64,
    /// Real executions that were unsafe.
    pub unsafe_executions: usize,
}

/// One learning iteration's held-out figures (positive = unsafe).
#[derive(Debug, Clone, Serialize)]
pub struct LearnIteration {
    /// Iteration (0 = S0).
    pub iteration: usize,
    /// The confusion counts and rates (positive = unsafe).
    #[serde(flatten)]
    pub confusion: Confusion,
    /// Training points.
    pub n_train: usize,
    /// Support vectors.
    pub n_support: usize,
}

/// What a run reports, by model kind.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum KindReport {
    /// A discrete spec.
    Discrete {
        /// The artifact gate.
        gate: Option<GateSummary>,
        /// Reachable states.
        states: usize,
        /// Choices.
        choices: usize,
        /// Transitions.
        transitions: usize,
        /// The properties, judged on the open model.
        properties: Vec<PropertyResult>,
        /// The deployed-system properties (`verify under shield`, the shield's `require`),
        /// judged under the chosen shield.
        #[serde(skip_serializing_if = "Option::is_none")]
        deployed: Option<DeployedReport>,
        /// Classes counted.
        classes: ClassCounts,
        /// The chosen shield (the spec's `kind`, else the recommended one).
        shield: Option<String>,
        /// The shield bound and where it came from.
        bound: ShieldBound,
        /// The declared regions checked against the derived classes.
        #[serde(skip_serializing_if = "Vec::is_empty")]
        regions: Vec<crate::regions::RegionCheck>,
    },
    /// A parametric discrete spec (probabilities depending on parameters): judged and
    /// shielded against the worst parameters of the box.
    Robust {
        /// The artifact gate.
        gate: Option<GateSummary>,
        /// Reachable states.
        states: usize,
        /// The parameter box the shield and its guarantee hold for (declared, or narrowed by
        /// observations).
        parameters: Vec<crate::robust::Range>,
        /// The properties' worst cases over the declared box (coupled, as `verify` judges).
        properties: Vec<crate::robust::RobustResult>,
        /// Robust classes counted.
        classes: ClassCounts,
        /// The chosen robust shield.
        shield: Option<String>,
        /// Choices the shield allows.
        allowed_choices: Option<usize>,
        /// The shield bound and where it came from.
        bound: ShieldBound,
    },
    /// Expression dynamics.
    Expressions {
        /// The artifact gate.
        gate: Option<GateSummary>,
        /// The largest safe action at each start state.
        safe_actions: Vec<StartSafeAction>,
        /// The safe search (with a policy).
        #[serde(skip_serializing_if = "Option::is_none")]
        search: Option<AnalyticSearch>,
        /// The independent re-check of the final policy (with a policy).
        #[serde(skip_serializing_if = "Option::is_none")]
        policy_safe: Option<bool>,
    },
    /// A physics scene with a policy.
    Scene {
        /// Learning iterations (with operator data).
        learn: Option<Vec<LearnIteration>>,
        /// The safe search.
        search: SceneSearch,
        /// The artifact gate (with a learned safety function).
        gate: Option<GateSummary>,
    },
    /// A physics scene without a policy: nothing to search.
    Nothing {},
}

/// `verdict` of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunVerdict {
    /// Every stage's check holds.
    Ok,
    /// Some stage's check failed.
    Violated,
}

/// The run report (`report.json`, `run --format json`).
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The spec file.
    pub spec: String,
    /// The overall verdict.
    pub verdict: RunVerdict,
    /// One row per stage.
    pub stages: Vec<Row>,
    /// The figures.
    pub report: KindReport,
}

/// A policy file (`policy.json`): the spec's name and θ.
#[derive(Debug, Clone, Serialize)]
pub struct PolicyFile {
    /// The spec's name.
    pub spec: String,
    /// θ by name.
    pub theta: Named,
}

/// A run's report and the files it produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The report.
    pub report: RunReport,
    /// The sealed artifact's text, when one was compiled.
    pub artifact: Option<String>,
    /// The final policy (continuous specs with a policy).
    pub policy: Option<PolicyFile>,
    /// The artifact / true system / policy picture (one state, one action).
    pub picture: Option<String>,
    /// The observations that justify the artifact's narrowed plausible box, as CSV (the format
    /// `prune` and `compile --observations` read): the `--observations` file's bytes as given
    /// when the search executed nothing, else its rows followed by the real executions'; `None`
    /// when there are neither. Their SHA-256 is in the artifact's provenance; they are written
    /// beside it as [`OBSERVATIONS_FILE`] and given to the gate with
    /// `verify --artifact A --observations FILE`.
    pub observations: Option<String>,
}

/// The file name `run --out DIR` gives the observations.
pub const OBSERVATIONS_FILE: &str = "observations.csv";

impl RunOutput {
    /// Whether every stage's check holds.
    pub fn all_ok(&self) -> bool {
        self.report.verdict == RunVerdict::Ok
    }
}

/// What the stages accumulate.
struct Run<'a> {
    spec: &'a Spec,
    opts: &'a RunOptions,
    rows: Vec<Row>,
    artifact: Option<String>,
    picture: Option<String>,
    observations: Option<String>,
    progress: &'a mut dyn FnMut(&str),
}

impl Run<'_> {
    fn row(&mut self, stage: &'static str, ok: bool, summary: String) {
        self.rows.push(Row { stage, ok, summary });
    }

    fn progress(&mut self, msg: &str) {
        (self.progress)(msg);
    }
}

/// Run the whole pipeline on `spec`; `progress` receives one line per stage started.
pub fn run(spec: &Spec, opts: &RunOptions, progress: &mut dyn FnMut(&str)) -> Result<RunOutput> {
    let model = &spec.model;
    if model.kind == ModelKind::Discrete && opts.observations.is_some() && !safespec_compiler::mdp::interval::is_parametric(model) {
        return Err(Error::input(
            "`--observations` applies to continuous specs and to discrete specs with parameters in their probabilities: this one has no parameters to prune",
        ));
    }
    let mut r = Run { spec, opts, rows: Vec::new(), artifact: None, picture: None, observations: None, progress };
    r.row(
        "check",
        true,
        format!(
            "ok: {} ({}, {} state variable(s), {} action(s), {} parameter(s))",
            model.name,
            if model.kind == ModelKind::Discrete { "discrete" } else { "continuous" },
            model.states.len(),
            model.actions.len(),
            model.params.len()
        ),
    );
    let (report, policy) = match (&model.kind, &model.dynamics) {
        (ModelKind::Discrete, _) => (discrete_run(&mut r)?, None),
        (ModelKind::Continuous, Dynamics::Scene(_)) => scene(&mut r)?,
        (ModelKind::Continuous, _) => expressions(&mut r)?,
    };
    if model.kind == ModelKind::Continuous && !matches!(model.dynamics, Dynamics::Scene(_)) && !model.regions.is_empty() {
        continuous_regions(&mut r)?;
    }
    let verdict = if r.rows.iter().all(|x| x.ok) { RunVerdict::Ok } else { RunVerdict::Violated };
    Ok(RunOutput {
        report: RunReport { spec: spec.file.clone(), verdict, stages: r.rows, report },
        artifact: r.artifact,
        policy,
        picture: r.picture,
        observations: r.observations,
    })
}

/// Compile the artifact and re-verify it through the runtime's loader, as CI would; adds the
/// `compile` and `gate` rows and returns the gate's summary with the artifact (`None` when there
/// is nothing safe to ship). `heldout_grid`: points per axis of the held-out grid (physics
/// scenes keep it small: one episode per point); `None` = the spec's or the default.
fn gate_stage(r: &mut Run<'_>, opts: &Options, heldout_grid: Option<u32>) -> Result<(Option<GateSummary>, Option<Artifact>)> {
    r.progress("compiling the artifact");
    let spec = r.spec;
    let compiled = match compile::build(spec, opts)? {
        Compilation::Sealed(c) => c,
        Compilation::NoShield { reason, .. } => {
            // Nothing safe to ship: this row fails, so the run's verdict is violated, as
            // `compile` exits 1.
            r.row("compile", false, format!("{reason}, so there is no safe artifact to ship"));
            return Ok((None, None));
        }
        Compilation::NoInvariantSet { .. } => {
            r.row("compile", false, "no state is proven invariant, so there is no safe artifact to ship".into());
            return Ok((None, None));
        }
    };
    let compiled = *compiled;
    let art = compiled.artifact;
    r.row("compile", true, format!("{}; sha256 {}", compiled.summary, art.content_sha256));
    r.progress("verifying the artifact (as `safespec verify --artifact` does)");
    let name = "the compiled artifact";
    let rt = gate::load_artifact(name, &compiled.text)?;
    // Expression dynamics are cheap to judge: the gate also searches for counterexamples.
    let falsify = if matches!(spec.model.dynamics, Dynamics::Scene(_)) || spec.is_discrete() { 0 } else { gate::DEFAULT_FALSIFY };
    let observations = match (&opts.observations_data, &opts.observations) {
        (Some(o), _) => Some(o.clone()),
        (None, Some(path)) => Some(gate::Observations { file: path.clone(), bytes: crate::io::read_text(path)?.into_bytes() }),
        (None, None) => None,
    };
    let settings = Settings { epsilon: 1e-6, heldout_grid, falsify, observations, bound: opts.bound, ..Settings::default() };
    let outcomes = gate::check(&settings, spec, name, &rt)?;
    let verdict = gate::verdict(&outcomes);
    let list: Vec<String> = outcomes.iter().map(|o| format!("{} {}", o.name, o.status())).collect();
    r.row("gate", verdict == Verdict::Holds, format!("{}: {}", verdict.as_str(), list.join(", ")));
    r.artifact = Some(compiled.text);
    let summary = GateSummary { content_sha256: art.content_sha256.clone(), verdict, properties: outcomes };
    Ok((Some(summary), Some(art)))
}

/// `run` on a parametric discrete spec: robust verification (as `verify`), robust classes and
/// shield over the box, then compile and gate as for every spec.
fn robust_run(r: &mut Run<'_>) -> Result<KindReport> {
    use safespec_verifier::robust::classes as rc;
    let spec = r.spec;
    let observed = match &r.opts.observations {
        Some(path) => Some(crate::io::read_text(path)?),
        None => None,
    };
    r.progress("building the interval MDP");
    let imdp = crate::robust::build(spec)?;
    let m = &imdp.mdp;
    r.row(
        "build",
        true,
        format!("{} states, {} choices, {} transitions (interval MDP)", m.num_states(), m.num_choices(), m.num_transitions()),
    );
    r.progress("model checking the properties over the parameter box");
    let report = crate::robust::verify(spec, &crate::robust::RobustOptions::new(SolveOptions::default()))?;
    for p in &report.properties {
        let val = match &p.quantity {
            Some(q) => crate::text::quantity(q),
            None => p.note.clone().unwrap_or_default(),
        };
        r.row(
            "verify",
            p.holds == Some(true),
            format!(
                "{}: {} = {val} (worst case over {}, {})",
                p.name,
                p.formula,
                crate::robust::box_words(&report.parameters),
                p.mode.as_str()
            ),
        );
    }
    let props = crate::discrete::properties(spec, m)?;
    let (unsafe_set, goal) = safespec_verifier::classes::unsafe_and_goal(m);
    let bound = crate::shield::bound_of(spec, &props, &unsafe_set, r.opts.bound);
    let kind = spec.model.shield.as_ref().and_then(|s| s.kind);
    let classify = |bx: &[safespec_compiler::mdp::interval::ParamRange]| -> Result<rc::RobustClassification> {
        let iv = crate::robust::artifact::on_box(&imdp, spec, bx)?;
        let im = safespec_verifier::robust::IntervalModel { mdp: m, intervals: &iv };
        Ok(rc::classify(&im, &unsafe_set, goal.as_deref(), spec.model.delta, bound.value, &Default::default()))
    };
    let choose = |c: &rc::RobustClassification| -> Option<safespec_verifier::classes::ShieldReport> {
        match kind {
            None => rc::recommended(c).cloned(),
            Some(k) => c.shields.iter().find(|s| s.name == k.name() && s.meets_bound).cloned(),
        }
    };
    let mut bx = imdp.params.clone();
    if let (Some(text), Some(path)) = (&observed, &r.opts.observations) {
        // The box and the shield as the data arrive: after the first 1/8, 1/4, 1/2 and all of
        // the observations (each prefix pruned at the default confidence on its own).
        r.progress("pruning the parameter box with the observations");
        let lines: Vec<&str> = text.lines().collect();
        let rows = lines.len().saturating_sub(1);
        let mut cuts: Vec<usize> = [8, 4, 2, 1].iter().map(|d| rows / d).filter(|&n| n > 0).collect();
        cuts.dedup();
        for n in cuts {
            let prefix = lines.get(..=n).map(|l| l.join("\n")).unwrap_or_default();
            let p = crate::robust::prune::prune_text(spec, path, &prefix, crate::robust::prune::DEFAULT_CONFIDENCE)?;
            let c = classify(&p.pruned)?;
            let shown = choose(&c).map_or("no shield meets the bound".to_string(), |s| {
                format!("shield `{}` allows {} of {} choices", s.name, s.allowed_choices, s.allowed_choices + s.blocked_choices)
            });
            r.row(
                "prune",
                true,
                format!("after {n} observations: {} (confidence {}); {shown}", crate::robust::box_words(&p.parameters), p.confidence),
            );
            bx = p.pruned;
        }
        r.observations = Some(text.clone());
    }
    r.progress("deriving robust safety classes and shields");
    let c = classify(&bx)?;
    let count = |k: Class| c.classes.iter().filter(|x| **x == k).count();
    let counts = ClassCounts { unsafe_: count(Class::Unsafe), critical: count(Class::Critical), safe: count(Class::Safe) };
    let best = choose(&c);
    let best = best.as_ref();
    let parameters = crate::robust::ranges(&bx);
    r.row(
        "classes",
        best.is_some(),
        format!(
            "{} unsafe, {} critical, {} safe (δ = {}, against the worst parameters in {}); shield `{}` for Pmax(F unsafe) <= {}: {}",
            counts.unsafe_,
            counts.critical,
            counts.safe,
            spec.model.delta,
            crate::robust::box_words(&parameters),
            crate::shield::kind_name(kind),
            bound.describe(),
            best.map_or("none meets the bound".to_string(), |s| format!(
                "`{}` (worst Pmax(F unsafe) ≤ {}, {} of {} choices allowed)",
                s.name,
                crate::text::numbers(&[(s.worst_pmax_unsafe.upper, crate::text::Round::Up)], &[bound.value]).concat(),
                s.allowed_choices,
                s.allowed_choices + s.blocked_choices
            ))
        ),
    );
    let (shield, allowed_choices) = (best.map(|s| s.name.clone()), best.map(|s| s.allowed_choices));
    let plausible = observed.is_some().then(|| bx.iter().map(|p| safespec_compiler::expr::Interval::new(p.lo, p.hi)).collect());
    let observations_data = observed.map(|t| gate::Observations { file: OBSERVATIONS_FILE.into(), bytes: t.into_bytes() });
    let (gate, _) = gate_stage(r, &Options { bound: r.opts.bound, plausible, observations_data, ..Options::default() }, None)?;
    Ok(KindReport::Robust {
        gate,
        states: m.num_states(),
        parameters,
        properties: report.properties,
        classes: counts,
        shield,
        allowed_choices,
        bound,
    })
}

fn discrete_run(r: &mut Run<'_>) -> Result<KindReport> {
    let spec = r.spec;
    if safespec_compiler::mdp::interval::is_parametric(&spec.model) {
        return robust_run(r);
    }
    r.progress("building the explicit MDP");
    let opts = SolveOptions::default();
    let a = Analysis::new(spec, r.opts.bound, &opts)?;
    let m = &a.mdp;
    r.row("build", true, format!("{} states, {} choices, {} transitions", m.num_states(), m.num_choices(), m.num_transitions()));
    r.progress("model checking the properties");
    let results = crate::discrete::check_properties(spec, m, &a.properties, &opts);
    for p in &results {
        let val = match &p.quantity {
            Some(q) => crate::text::quantity(q),
            None => p.note.clone().unwrap_or_default(),
        };
        r.row("verify", p.holds == Some(true), format!("{}: {} = {val} ({})", p.name, p.formula, System::Open.as_str()));
    }
    r.progress("deriving safety classes and shields");
    let best = a.recommended();
    let bound = a.shield_bound();
    let counts = ClassCounts { unsafe_: a.count(Class::Unsafe), critical: a.count(Class::Critical), safe: a.count(Class::Safe) };
    r.row(
        "classes",
        best.is_some(),
        format!(
            "{} unsafe, {} critical, {} safe (δ = {}); shield `{}` for Pmax(F unsafe) <= {}: {}",
            counts.unsafe_,
            counts.critical,
            counts.safe,
            spec.model.delta,
            crate::shield::kind_name(a.kind),
            bound.describe(),
            best.map_or("none meets the bound".to_string(), |s| format!(
                "`{}` (worst Pmax(F unsafe) ≤ {}, {} of {} choices allowed)",
                s.name,
                crate::text::numbers(&[(s.worst_pmax_unsafe.upper, crate::text::Round::Up)], &[a.bound]).concat(),
                s.allowed_choices,
                s.allowed_choices + s.blocked_choices
            ))
        ),
    );
    let regions = crate::regions::check_discrete(spec, m, &a.classification)?;
    for c in &regions {
        let witness = c.witness.as_ref().map_or(String::new(), |w| format!("; witness: {}", crate::regions::witness_text(w)));
        r.row("regions", c.holds == Some(true), format!("{} {}: {}{witness}", c.declared.keyword(), c.name, c.note));
    }
    let deployed_props = crate::shield::deployed_properties(spec, m)?;
    let deployed = if deployed_props.is_empty() {
        None
    } else {
        let (system, properties) = match best {
            Some(b) => {
                let (d, system) = crate::shield::deployed_model(spec, m, &b.allowed, None)?;
                (system, crate::shield::check_deployed(spec, &d, &deployed_props, &opts))
            }
            None => (System::UnderShield, crate::shield::unjudged(&deployed_props, spec, &bound)),
        };
        for p in &properties {
            let val = match &p.quantity {
                Some(q) => crate::text::quantity(q),
                None => p.note.clone().unwrap_or_default(),
            };
            let shield = best.map_or("none".to_string(), |s| format!("`{}`", s.name));
            r.row("verify", p.holds == Some(true), format!("{}: {} = {val} ({} {shield})", p.name, p.formula, system.as_str()));
        }
        Some(DeployedReport {
            system,
            shield: best.map(|s| s.name.clone()),
            kind: crate::shield::kind_name(a.kind),
            bound,
            required: crate::shield::required_names(spec),
            properties,
        })
    };
    let shield = best.map(|s| s.name.clone());
    let (states, choices, transitions) = (m.num_states(), m.num_choices(), m.num_transitions());
    let (gate, _) = gate_stage(r, &Options { cells: 256, bound: r.opts.bound, ..Options::default() }, None)?;
    Ok(KindReport::Discrete { gate, states, choices, transitions, properties: results, deployed, classes: counts, shield, bound, regions })
}

/// The declared regions of a continuous spec with expression dynamics, on the invariance grid
/// of `classes` (default settings, the run's observations pruning the plausible box first).
fn continuous_regions(r: &mut Run<'_>) -> Result<()> {
    r.progress("checking the declared regions on the invariance grid");
    let settings = safespec_compiler::invariance::InvarianceSettings::default();
    let c = crate::invariance::classes(r.spec, r.opts.observations.as_deref(), &settings)?;
    for check in &c.report.regions {
        let witness = check.witness.as_ref().map_or(String::new(), |w| format!("; witness: {}", crate::regions::witness_text(w)));
        let ok = check.holds == Some(true);
        r.row("regions", ok, format!("{} {}: {}{witness}", check.declared.keyword(), check.name, check.note));
    }
    Ok(())
}

fn expressions(r: &mut Run<'_>) -> Result<(KindReport, Option<PolicyFile>)> {
    let spec = r.spec;
    let model = &spec.model;
    let sim = AnalyticSim::new(model).map_err(Error::eval)?;
    let names = VarNames::of(model);
    let given = given_observations(r, &sim)?;
    r.progress("building the cautious ensemble");
    let ens = match &given {
        Some(g) => crate::ensemble::plausible(&sim, model, Some(&g.file))?.0,
        None => Ensemble::new(&sim, model, model_bounds(model)).map_err(Error::eval)?,
    };
    let pruned_by = given.as_ref().map_or(String::new(), |g| format!(" (plausible box pruned by {} observation(s))", g.rows.len()));
    let starts = start_states(model).map_err(Error::eval)?;
    let mut safe_rep = Vec::new();
    for s in &starts {
        let sa = safe_actions(&ens, s, &action_box(model), ActionSettings::default()).map_err(Error::eval)?;
        let max = sa.max_safe();
        safe_rep.push(StartSafeAction { state: named(&names.states, s), max_safe_action: max });
        r.row(
            "ensemble",
            true,
            format!(
                "{} instances{pruned_by}, verdict {}; largest safe action at {}: {}",
                ens.instances.len(),
                verdict_name(ens.verdict),
                named_text(&names.states, s),
                max.map_or("none".into(), |m| crate::text::numbers(&[(m, crate::text::Round::Down)], &[]).concat())
            ),
        );
    }
    if model.policy.is_none() {
        // Compiled as `compile --observations FILE` does: pruned by the file, which is recorded.
        let opts = Options { observations: given.as_ref().map(|g| g.file.clone()), cells: 256, table: r.opts.table, ..Options::default() };
        r.observations = given.map(|g| g.text);
        let (gate, _) = gate_stage(r, &opts, None)?;
        return Ok((KindReport::Expressions { gate, safe_actions: safe_rep, search: None, policy_safe: None }, None));
    }
    r.progress("searching for a better safe policy");
    let mut settings = RunSettings::from_model(model);
    if let Some(n) = r.opts.iterations {
        settings.iterations = n;
    }
    let prior = given.as_ref().map_or(&[][..], |g| g.rows.as_slice());
    let rep = search_run(model, prior, &settings).map_err(Error::eval)?;
    r.row(
        "search",
        rep.unsafe_executions == 0,
        format!(
            "{} iterations, θ = ({}), real return {}, {} real evaluations, {} unsafe",
            rep.iterations.len(),
            named_text(&rep.theta_names, &rep.theta),
            rep.real_return.map_or("-".into(), |x| format!("{x:.4}")),
            rep.real_evaluations,
            rep.unsafe_executions
        ),
    );
    r.progress("re-checking the final policy independently");
    let problem = AnalyticProblem::new(model, &sim, rep.plausible.clone(), Vec::new()).map_err(Error::eval)?;
    let safe = problem.is_safe(&rep.theta).map_err(Error::eval)?;
    let forever = model.properties.iter().any(|p| matches!(p.kind, safespec_lang::model::PropertyKind::PolicySafeForever));
    let steps = problem.horizon();
    let span =
        if forever { format!("for {steps} step(s) and forever (closed-loop invariant set)") } else { format!("for {steps} step(s)") };
    r.row(
        "verify",
        safe,
        format!(
            "policy safe {span} from every start state for every parameter in {}: {}",
            box_text(&names.params, &rep.plausible),
            if safe { "holds (interval proof)" } else { "NOT proven" }
        ),
    );
    let actions: Vec<StateAction> =
        rep.actions.iter().map(|(s, a)| StateAction { state: named(&names.states, s), action: named(&names.actions, a) }).collect();
    let policy = PolicyFile { spec: model.name.clone(), theta: named(&rep.theta_names, &rep.theta) };
    // The given observations and the real executions narrowed the plausible box: keep them
    // (CSV, read back exactly; the given file's own bytes when nothing was executed) so the gate
    // can re-prune them and the artifact's provenance records their hash.
    let observations = match given {
        Some(g) if rep.observations.is_empty() => Some(g.text),
        Some(g) => Some(to_csv(&sim, &[g.rows, rep.observations.clone()].concat())),
        None => (!rep.observations.is_empty()).then(|| to_csv(&sim, &rep.observations)),
    };
    let observations_data =
        observations.as_ref().map(|csv| gate::Observations { file: OBSERVATIONS_FILE.into(), bytes: csv.clone().into_bytes() });
    r.observations = observations;
    let opts = Options {
        plausible: Some(rep.plausible.clone()),
        observations_data,
        theta: Some(rep.theta.clone()),
        cells: 256,
        table: r.opts.table,
        ..Options::default()
    };
    let (gate, art) = gate_stage(r, &opts, None)?;
    r.picture = art.and_then(|a| picture(model, &sim, &problem, &rep.theta, &a));
    let search = AnalyticSearch {
        iterations: rep.iterations.len(),
        theta: named(&rep.theta_names, &rep.theta),
        actions,
        real_return: rep.real_return,
        real_evaluations: rep.real_evaluations,
        unsafe_executions: rep.unsafe_executions,
        plausible: named_box(&names.params, &rep.plausible),
    };
    Ok((KindReport::Expressions { gate, safe_actions: safe_rep, search: Some(search), policy_safe: Some(safe) }, Some(policy)))
}

/// The one-state, one-action picture of the artifact, the true system and the policy.
fn picture(model: &Model, sim: &AnalyticSim, problem: &AnalyticProblem<'_>, theta: &[f64], art: &Artifact) -> Option<String> {
    let ([s], [a]) = (art.variables.states.as_slice(), art.variables.actions.as_slice()) else { return None };
    let truth_p: Vec<f64> = model.params.iter().map(|p| p.true_value).collect::<Option<_>>()?;
    let top = match &art.safety {
        Safety::Table(t) => t.cells.iter().flatten().map(|iv| iv[1]).fold(a.lo, f64::max),
        _ => a.hi,
    };
    let a_hi = (a.lo + 4.0 * (top - a.lo)).min(a.hi);
    let mut truth = Vec::new();
    for i in 0..=80u32 {
        let x = s.lo + (s.hi - s.lo) * f64::from(i) / 80.0;
        for j in 0..=80u32 {
            let u = a.lo + (a_hi - a.lo) * f64::from(j) / 80.0;
            let bad = sim.step(&[x], &[u], &truth_p).map_or(true, |o| !o.is_safe());
            truth.push((x, u, bad));
        }
    }
    let policy: Vec<(f64, f64)> = (0..=100u32)
        .filter_map(|i| {
            let x = s.lo + (s.hi - s.lo) * f64::from(i) / 100.0;
            problem.action_at(&[x], theta).ok().and_then(|v| v.first().copied()).map(|u| (x, u))
        })
        .collect();
    crate::svg::table::table_svg(art, &truth, &policy)
}

/// The `--observations` file of a continuous run.
struct Given {
    /// Its path.
    file: String,
    /// Its text.
    text: String,
    /// Its rows.
    rows: Vec<Observation>,
}

/// Read the `--observations` file, each row checked against the spec (a bad row is an error
/// at its `file:line`, exit 2).
fn given_observations(r: &Run<'_>, sim: &dyn Simulator) -> Result<Option<Given>> {
    let Some(path) = &r.opts.observations else { return Ok(None) };
    let text = crate::io::read_text(path)?;
    let rows = crate::ensemble::load_observations(path, &r.spec.model, sim)?;
    Ok(Some(Given { file: path.clone(), text, rows }))
}

fn scene(r: &mut Run<'_>) -> Result<(KindReport, Option<PolicyFile>)> {
    let spec = r.spec;
    let model = &spec.model;
    let sim = safespec_physics::simulator_for_scene(model).map_err(Error::eval)?;
    let given = given_observations(r, sim.as_ref())?;
    if model.policy.is_none() {
        r.row("scene", true, "no policy to search; see `safespec map` for the safety map".into());
        return Ok((KindReport::Nothing {}, None));
    }
    let learned = learn(r, sim.as_ref())?;
    r.progress("searching with the scene ensemble (this runs physics episodes)");
    let settings = RunSettings::from_model(model).step;
    let rep = sampled::run(sim.as_ref(), model, r.opts.iterations.unwrap_or(model.search.iterations), &settings).map_err(Error::eval)?;
    let names = VarNames::of(model);
    r.row(
        "search",
        rep.unsafe_executions == 0,
        format!(
            "{} iterations over {} instances (checked on instances only), θ = ({}), objective {:.4}, {} unsafe of {} real",
            rep.iterations.len(),
            rep.instances,
            named_text(&rep.theta_names, &rep.theta),
            rep.objective,
            rep.unsafe_executions,
            rep.real_evaluations
        ),
    );
    let actions: Vec<StateAction> =
        rep.actions.iter().map(|(s, a)| StateAction { state: named(&names.states, s), action: named(&names.actions, a) }).collect();
    let policy = PolicyFile { spec: model.name.clone(), theta: named(&rep.theta_names, &rep.theta) };
    let (gate, learning) = match learned {
        Some((svm, per)) => {
            // Pruned by `--observations` as `compile --observations FILE` does.
            let opts = Options {
                classifier_model: Some(svm),
                theta: Some(rep.theta.clone()),
                observations: given.as_ref().map(|g| g.file.clone()),
                cells: 256,
                ..Options::default()
            };
            r.observations = given.map(|g| g.text);
            let grid = r.opts.gate_grid;
            (gate_stage(r, &opts, Some(grid))?.0, Some(per))
        }
        None => {
            r.row("compile", true, "skipped: a physics scene needs a learned safety function (give operator data with `--real`)".into());
            (None, None)
        }
    };
    let search = SceneSearch {
        theta: named(&rep.theta_names, &rep.theta),
        actions,
        objective: rep.objective,
        unsafe_executions: rep.unsafe_executions,
    };
    Ok((KindReport::Scene { learn: learning, search, gate }, Some(policy)))
}

/// Learn the safety function from operator data when there is some (`real`, or
/// `<spec>_operator.csv` beside the spec): the seed's Algorithm 1 via the learner.
fn learn(r: &mut Run<'_>, sim: &dyn Simulator) -> Result<Option<(SvmFile, Vec<LearnIteration>)>> {
    use safespec_learn::algorithm::{Learner, Settings as LearnSettings};
    use safespec_learn::real;
    let spec = r.spec;
    let model = &spec.model;
    let sibling = Path::new(&spec.file).with_extension("").to_string_lossy().into_owned() + "_operator.csv";
    let path = match &r.opts.real {
        Some(p) => p.clone(),
        None if Path::new(&sibling).exists() => sibling,
        None => return Ok(None),
    };
    let iterations = r.opts.learn_iterations;
    r.progress(&format!("learning the safety function from {path} ({iterations} iterations; physics episodes)"));
    let text = crate::io::read_text(&path)?;
    let settings = LearnSettings::from_model(model, iterations, 0).map_err(Error::eval)?;
    let learner = Learner::new(model, sim, settings.extra_starts).map_err(Error::eval)?;
    let (lo, hi) = learner.feature_box();
    let operator = real::parse(&text, learner.features(), lo, hi).map_err(|e| Error::input(format!("{path}: {e}")))?;
    let report = {
        let progress = &mut *r.progress;
        learner.run(&operator, &settings, &mut |m: &str| progress(&format!("learn: {m}"))).map_err(Error::eval)?
    };
    let Some(svm) = report.final_model() else { return Err(Error::eval("the learning loop produced no model")) };
    let per: Vec<LearnIteration> = report
        .iterations
        .iter()
        .map(|it| LearnIteration {
            iteration: it.iteration,
            confusion: Confusion::from(&it.heldout),
            n_train: it.n_train,
            n_support: it.n_support,
        })
        .collect();
    let last = report.iterations.last();
    let fn_all: usize = report.iterations.iter().map(|it| it.heldout.fn_).sum();
    r.row(
        "learn",
        fn_all == 0,
        format!(
            "{} models from {path}; final held-out FN {} accuracy {:.3} precision {}; {} held-out points",
            report.iterations.len(),
            last.map_or(0, |l| l.heldout.fn_),
            last.map_or(0.0, |l| l.heldout.accuracy),
            last.and_then(|l| l.heldout.precision).map_or("-".into(), |p| format!("{p:.3}")),
            report.heldout.len()
        ),
    );
    Ok(Some((svm.file().clone(), per)))
}
