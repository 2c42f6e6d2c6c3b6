//! Discrete analysis, written once: build the explicit MDP, lower and check the properties,
//! derive the safety classes and the shields, pick the recommended shield, and check a policy.
//! `verify`, `classes`, `compile`, `run` and the gate all call [`Analysis::new`].

use crate::error::{Error, Result};
use crate::regions::{self, RegionCheck};
use crate::shield::{self, BoundSource, DeployedReport, ShieldBound, System};
use crate::spec::Spec;
use safespec_compiler::mdp::{self, BuildOptions, Mdp, Objective, OptDir, PropertyIr, VarKind};
use safespec_lang::model::ShieldKind;
use safespec_verifier::check::{self, PropertyResult};
use safespec_verifier::classes::{self, Class, Classification, ShieldReport};
use safespec_verifier::exact::{self, ExactError, ExactOptions};
use safespec_verifier::graph::Preds;
use safespec_verifier::policy::{self, PolicyReport};
use safespec_verifier::solve::{Quantity, SolveOptions};
use serde::Serialize;
use std::collections::BTreeMap;

/// Build the explicit MDP of a discrete spec; a failure names the spec's line and column.
/// A limit reached is [`Error::StateLimit`]; the limits are [`BuildOptions::default`] (the
/// process-wide ones the CLI sets from `--max-states` / `--max-memory`).
pub fn build_mdp(spec: &Spec) -> Result<Mdp> {
    if mdp::interval::is_parametric(&spec.model) {
        return Err(Error::Parametric {
            file: spec.file.clone(),
            message: "its transition probabilities depend on parameters (or are intervals): this command does not take parametric discrete specs yet\n  help: `safespec verify SPEC` gives the worst case over the parameter box, `safespec classes SPEC` the classes and shields against the worst parameters, `safespec regions SPEC --property NAME` splits the box, `compile` and `run` ship a robust shield".into(),
        });
    }
    mdp::build(&spec.model, &BuildOptions::default()).map_err(|source| match source {
        mdp::BuildError::TooManyStates { .. } => Error::StateLimit { file: spec.file.clone(), source: Box::new(source) },
        source => {
            Error::Build { file: spec.file.clone(), line_col: source.span().map(|sp| spec.line_col(sp.start)), source: Box::new(source) }
        }
    })
}

/// Lower the spec's properties onto its MDP.
pub fn properties(spec: &Spec, m: &Mdp) -> Result<Vec<PropertyIr>> {
    mdp::lower_properties(&spec.model, m).map_err(|e| Error::input(format!("{}: {e}", spec.file)))
}

/// The property as written in the spec (its source text without the `name:` prefix, runs of
/// white space collapsed), so reports name the spec's own labels (`Pmax(F unsafe) <= 0.1`);
/// `None` when the span does not lie in the source (a property built elsewhere).
pub fn written_formula(spec: &Spec, p: &PropertyIr) -> Option<String> {
    let text = spec.source.get(p.span.start..p.span.end)?;
    let text = match text.strip_prefix(p.name.as_str()).map(str::trim_start) {
        Some(rest) if rest.starts_with(':') => rest.get(1..)?,
        _ => text,
    };
    let words: Vec<&str> = text.split_whitespace().collect();
    (!words.is_empty()).then(|| words.join(" "))
}

/// Check the spec's lowered properties on its MDP ([`check::check_properties`]), each
/// result's formula as written in the spec ([`written_formula`]) where it can be found.
pub fn check_properties(spec: &Spec, m: &Mdp, props: &[PropertyIr], opts: &SolveOptions) -> Vec<PropertyResult> {
    let mut results = check::check_properties(m, props, opts);
    for (r, p) in results.iter_mut().zip(props) {
        if matches!(p.kind, mdp::PropertyKindIr::Bounded { .. }) {
            if let Some(f) = written_formula(spec, p) {
                r.formula = f;
            }
        }
    }
    results
}

/// A discrete spec's MDP, properties, unsafe and goal sets, the shield bound and the
/// classification: what every discrete command starts from.
pub struct Analysis {
    /// The explicit MDP.
    pub mdp: Mdp,
    /// The lowered properties.
    pub properties: Vec<PropertyIr>,
    /// States labelled unsafe.
    pub unsafe_set: Vec<bool>,
    /// States labelled goal, if any.
    pub goal: Option<Vec<bool>>,
    /// The shield bound on the worst-case `Pmax(F unsafe)`: `--bound`, else the shield
    /// block's, else the spec's `Pmax(F unsafe) <= b`, else δ.
    pub bound: f64,
    /// Where [`Analysis::bound`] came from.
    pub bound_source: BoundSource,
    /// The shield kind the spec's `shield` block asks for, if any.
    pub kind: Option<ShieldKind>,
    /// Classes per state and the candidate shields (with kind `best`, the constrained-optimal
    /// policy's support is among them, named `best`).
    pub classification: Classification,
}

impl Analysis {
    /// Build, lower and classify `spec` (discrete) with the shield bound `bound` (`--bound`)
    /// if given.
    pub fn new(spec: &Spec, bound: Option<f64>, opts: &SolveOptions) -> Result<Analysis> {
        let m = build_mdp(spec)?;
        let props = properties(spec, &m)?;
        Analysis::on(spec, m, props, bound, opts)
    }

    /// [`Analysis::new`] on an MDP already built from `spec`, with its lowered properties.
    pub fn on(spec: &Spec, m: Mdp, props: Vec<PropertyIr>, bound: Option<f64>, opts: &SolveOptions) -> Result<Analysis> {
        let (unsafe_set, goal) = classes::unsafe_and_goal(&m);
        let b = shield::bound_of(spec, &props, &unsafe_set, bound);
        let mut classification = classes::classify(&m, &unsafe_set, goal.as_deref(), spec.model.delta, b.value, opts);
        let kind = spec.model.shield.as_ref().and_then(|s| s.kind);
        if kind == Some(ShieldKind::Best) {
            let (report, allowed) = crate::constrained::best_allowed(spec, &m, b.value, b.source.as_str())?;
            if let Some(allowed) = allowed {
                let reach = report.chosen.as_ref().map_or(0.0, |a| a.recheck.reach.lower);
                let rule = format!(
                    "the actions of the constrained-optimal policy (occupancy LP: maximise P(!unsafe U goal) s.t. P(F unsafe) <= {}; its re-checked reach >= {reach:.6})",
                    b.value
                );
                let goal_set = goal.as_deref();
                let support = classes::evaluate(&m, "best", rule, allowed.clone(), &unsafe_set, goal_set, b.value, opts);
                let best = if support.meets_bound {
                    support
                } else {
                    purified(&m, &allowed, &unsafe_set, goal_set, b.value, opts).unwrap_or(support)
                };
                classification.shields.push(best);
            }
        }
        Ok(Analysis { mdp: m, properties: props, unsafe_set, goal, bound: b.value, bound_source: b.source, kind, classification })
    }

    /// The bound with its source.
    pub fn shield_bound(&self) -> ShieldBound {
        ShieldBound { value: self.bound, source: self.bound_source }
    }

    /// The shield the spec asks for (its `shield { kind: … }`, else the recommended one: the
    /// one meeting the bound with the best reach-avoid value, then the most allowed choices);
    /// `None` when no such shield meets the bound.
    pub fn recommended(&self) -> Option<&ShieldReport> {
        shield::choose(&self.classification, self.kind)
    }

    /// How many states are in class `k`.
    pub fn count(&self, k: Class) -> usize {
        self.classification.classes.iter().filter(|x| **x == k).count()
    }
}

/// Most deterministic choices of the constrained-optimal policy's support tried: where the
/// policy randomises, a shield allowing every action it mixes may exceed the bound (the bound
/// holds for the mix, not for each action); one action per such state can meet it.
const MAX_PURIFICATIONS: usize = 64;

/// The best shield among the purifications of `allowed` (one action kept in each state where
/// it allows several), evaluated soundly; `None` when there are too many or none meets `bound`.
fn purified(
    m: &Mdp,
    allowed: &[bool],
    unsafe_set: &[bool],
    goal: Option<&[bool]>,
    bound: f64,
    opts: &SolveOptions,
) -> Option<ShieldReport> {
    let mixed: Vec<Vec<usize>> = (0..m.num_states())
        .map(|s| m.choices(s).filter(|c| allowed.get(*c).copied().unwrap_or(false)).collect::<Vec<_>>())
        .filter(|cs| cs.len() > 1)
        .collect();
    let total = mixed.iter().try_fold(1usize, |acc, cs| acc.checked_mul(cs.len()).filter(|t| *t <= MAX_PURIFICATIONS))?;
    let mut best: Option<ShieldReport> = None;
    for k in 0..total {
        let mut keep = allowed.to_vec();
        let mut rest = k;
        for cs in &mixed {
            let pick = cs.get(rest % cs.len()).copied();
            rest /= cs.len().max(1);
            for c in cs {
                if let Some(flag) = keep.get_mut(*c) {
                    *flag = Some(*c) == pick;
                }
            }
        }
        let rule = format!(
            "the actions of the constrained-optimal policy, one per state where it randomises (purification {} of {total}), whose verified worst case meets the bound",
            k + 1
        );
        let r = classes::evaluate(m, "best", rule, keep, unsafe_set, goal, bound, opts);
        let value = |r: &ShieldReport| r.best_reach_avoid.map_or(0.0, |q| q.lower);
        if r.meets_bound && best.as_ref().is_none_or(|b| value(&r) > value(b)) {
            best = Some(r);
        }
    }
    best
}

/// `verify SPEC` on a discrete spec: the properties (and a policy's check, if asked).
#[derive(Debug, Serialize)]
pub struct VerifyReport {
    /// The spec's name.
    pub spec: String,
    /// Reachable states.
    pub states: usize,
    /// Choices (state, action pairs).
    pub choices: usize,
    /// Transitions.
    pub transitions: usize,
    /// States without a choice (given self-loops).
    pub deadlocks: usize,
    /// The system [`VerifyReport::properties`] are judged on: always `open model`.
    pub system: System,
    /// One result per property of `verify { … }`, judged on the open model.
    pub properties: Vec<PropertyResult>,
    /// The properties of the deployed system (`verify under shield { … }` and the shield
    /// block's `require`), when the spec has any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deployed: Option<DeployedReport>,
    /// All hold (`true`), one is violated (`false`), else undecided (`null`).
    pub holds: Option<bool>,
    /// The policy's check, with `--policy`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy: Option<PolicyReport>,
    /// With `--policy`: the bound the policy was held to, and where it came from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_bound: Option<ShieldBound>,
    /// The spec's declared regions checked against the derived classes.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<RegionCheck>,
}

/// A policy to check against a discrete spec.
pub enum PolicyInput<'a> {
    /// The worst case over every policy the recommended shield allows.
    Shield,
    /// A policy table (JSON or CSV text) read from `path`.
    Table {
        /// Where it was read from (for messages).
        path: &'a str,
        /// Its text.
        text: &'a str,
    },
}

/// The report of `verify` and `verify --exact`: the model's figures, the open and deployed
/// results and the policy check (with the bound it was held to), and one verdict over all.
fn verify_report(
    spec: &Spec,
    m: &Mdp,
    results: Vec<PropertyResult>,
    deployed: Option<DeployedReport>,
    policy: Option<(PolicyReport, ShieldBound)>,
    regions: Vec<RegionCheck>,
) -> VerifyReport {
    let deployed_verdicts = deployed.iter().flat_map(|d| d.properties.iter().map(|r| r.holds));
    let region_verdicts = regions.iter().map(|r| r.holds);
    let holds = overall(
        results.iter().map(|r| r.holds).chain(deployed_verdicts).chain(policy.as_ref().map(|(r, _)| r.holds)).chain(region_verdicts),
    );
    let (policy, policy_bound) = policy.map_or((None, None), |(r, b)| (Some(r), Some(b)));
    VerifyReport {
        spec: spec.model.name.clone(),
        states: m.num_states(),
        choices: m.num_choices(),
        transitions: m.num_transitions(),
        deadlocks: m.deadlocks,
        system: System::Open,
        properties: results,
        deployed,
        holds,
        policy,
        policy_bound,
        regions,
    }
}

/// Model-check a discrete spec's properties, and `policy` if given. The open properties are
/// judged on the open model; the deployed ones on the model restricted to the spec's shield
/// (and, with a policy table, to the policy too).
pub fn verify(spec: &Spec, policy: Option<PolicyInput<'_>>, opts: &SolveOptions) -> Result<VerifyReport> {
    let m = build_mdp(spec)?;
    let props = properties(spec, &m)?;
    let mut results = check_properties(spec, &m, &props, opts);
    let deployed_props = shield::deployed_properties(spec, &m)?;
    let needs_shield = !deployed_props.is_empty() || matches!(policy, Some(PolicyInput::Shield)) || !spec.model.regions.is_empty();
    let analysis = if needs_shield { Some(Analysis::on(spec, m.clone(), props.clone(), None, opts)?) } else { None };
    let (unsafe_set, _) = classes::unsafe_and_goal(&m);
    let bound = analysis.as_ref().map_or_else(|| shield::bound_of(spec, &props, &unsafe_set, None), Analysis::shield_bound);
    let mut table = None;
    let policy = match policy {
        None => None,
        Some(which) => {
            let (r, induced) = check_policy(spec, which, &m, analysis.as_ref(), bound, opts, &mut table)?;
            check::check_policy_safe(&mut results, &props, &induced, &unsafe_set, spec.model.delta, opts);
            Some(r)
        }
    };
    let deployed = match &analysis {
        Some(a) if !deployed_props.is_empty() => {
            let table = table.as_ref().map(|(p, t)| (p.as_str(), t));
            Some(deployed_report(spec, &m, a, &deployed_props, table, opts)?)
        }
        _ => None,
    };
    let policy = policy.map(|r| (r, bound));
    let regions = match &analysis {
        Some(a) => regions::check_discrete(spec, &m, &a.classification)?,
        None => Vec::new(),
    };
    Ok(verify_report(spec, &m, results, deployed, policy, regions))
}

/// The deployed properties `props` judged under the shield `a` chooses (and `table`'s policy).
fn deployed_report(
    spec: &Spec,
    m: &Mdp,
    a: &Analysis,
    props: &[PropertyIr],
    table: Option<(&str, &policy::PolicyTable)>,
    opts: &SolveOptions,
) -> Result<DeployedReport> {
    let bound = a.shield_bound();
    let chosen = a.recommended();
    let (system, properties) = match chosen {
        Some(best) => {
            let (d, system) = shield::deployed_model(spec, m, &best.allowed, table)?;
            (system, shield::check_deployed(spec, &d, props, opts))
        }
        None => (System::UnderShield, shield::unjudged(props, spec, &bound)),
    };
    Ok(DeployedReport {
        system,
        shield: chosen.map(|s| s.name.clone()),
        kind: shield::kind_name(a.kind),
        bound,
        required: shield::required_names(spec),
        properties,
    })
}

/// Check a policy table or the spec's shield against `bound`; returns the report and the
/// induced model, and leaves a parsed table (with its path) in `table`.
fn check_policy(
    spec: &Spec,
    which: PolicyInput<'_>,
    m: &Mdp,
    analysis: Option<&Analysis>,
    bound: ShieldBound,
    opts: &SolveOptions,
    table: &mut Option<(String, policy::PolicyTable)>,
) -> Result<(PolicyReport, Mdp)> {
    let (unsafe_set, _) = classes::unsafe_and_goal(m);
    match which {
        PolicyInput::Shield => {
            let Some(best) = analysis.and_then(Analysis::recommended) else {
                return Err(Error::input(format!(
                    "{}: no shield meets the bound {}; there is no shield policy to check",
                    spec.file,
                    bound.describe()
                )));
            };
            let (sub, stranded) = m.restrict(&best.allowed);
            Ok((policy::check_induced(&sub, stranded, &unsafe_set, bound.value, opts), sub))
        }
        PolicyInput::Table { path, text } => {
            let (parsed, _) = policy::parse(text, m).map_err(|e| Error::input(format!("{path}: {e}")))?;
            let (induced, open) = policy::induce(m, &parsed).map_err(|e| Error::input(format!("{path}: {e}")))?;
            *table = Some((path.to_string(), parsed));
            Ok((policy::check_induced(&induced, open, &unsafe_set, bound.value, opts), induced))
        }
    }
}

/// One state of the `classes` report.
#[derive(Debug, Serialize)]
pub struct StateRow {
    /// The state's variables.
    pub state: BTreeMap<String, serde_json::Value>,
    /// Its class.
    pub class: Class,
    /// `Pmin(F unsafe)` from it.
    pub pmin_unsafe: Quantity,
    /// Actions whose one-step risk is at most δ.
    pub safe_actions: Vec<String>,
    /// Actions the recommended shield allows.
    pub shield_actions: Vec<String>,
}

/// `classes SPEC`: the safety classes per state and the shields with their guarantees.
#[derive(Debug, Serialize)]
pub struct ClassesReport {
    /// The spec's name.
    pub spec: String,
    /// Reachable states.
    pub states: usize,
    /// The negligible-effect threshold δ.
    pub delta: f64,
    /// The shield bound.
    pub bound: f64,
    /// Where the bound came from (`--bound`, `shield block`, `verify property`, `delta fallback`).
    pub bound_source: BoundSource,
    /// The shield kind the spec asks for (`recommended` when it names none).
    pub shield_kind: &'static str,
    /// States per class.
    pub summary: BTreeMap<&'static str, usize>,
    /// The unshielded model's figures.
    pub unshielded: ShieldReport,
    /// The candidate shields.
    pub shields: Vec<ShieldReport>,
    /// The chosen shield's name (the spec's `kind`, else the recommended one), if it meets the
    /// bound.
    pub recommended_shield: Option<String>,
    /// The spec's declared regions checked against the derived classes.
    pub regions: Vec<RegionCheck>,
    /// Per state.
    pub per_state: Vec<StateRow>,
}

/// A state's variables as JSON values (integers, booleans, enum labels).
pub fn state_map(m: &Mdp, s: usize) -> BTreeMap<String, serde_json::Value> {
    let vals = m.values(s);
    m.layout
        .vars
        .iter()
        .enumerate()
        .zip(vals)
        .map(|((i, slot), v)| {
            let j = match slot.kind {
                VarKind::Int => serde_json::Value::from(v),
                VarKind::Bool => serde_json::Value::Bool(v != 0),
                VarKind::Enum(_) => serde_json::Value::String(m.layout.show_value(i, v)),
            };
            (slot.name.clone(), j)
        })
        .collect()
}

fn actions(m: &Mdp, s: usize, allowed: impl Fn(usize) -> bool) -> Vec<String> {
    let mut v: Vec<String> = m.choices(s).filter(|&c| allowed(c)).map(|c| m.action_name(c).to_string()).collect();
    v.dedup();
    v
}

/// The safety classes and shields of a discrete spec, with the shield bound `bound` if given.
pub fn classes(spec: &Spec, bound: Option<f64>) -> Result<ClassesReport> {
    if !spec.is_discrete() {
        return Err(Error::input(format!("{}: classes are not yet supported for continuous specs", spec.file)));
    }
    let a = Analysis::new(spec, bound, &SolveOptions::default())?;
    let c = &a.classification;
    let m = &a.mdp;
    let recommended = a.recommended();
    let mut summary = BTreeMap::new();
    for k in &c.classes {
        *summary.entry(class_name(*k)).or_insert(0) += 1;
    }
    let delta = spec.model.delta;
    let per_state: Vec<StateRow> = (0..m.num_states())
        .map(|s| StateRow {
            state: state_map(m, s),
            class: c.classes.get(s).copied().unwrap_or(Class::Unsafe),
            pmin_unsafe: c.pmin.at(s),
            safe_actions: actions(m, s, |ch| c.one_step_risk.get(ch).copied().unwrap_or(1.0) <= delta),
            shield_actions: recommended.map_or_else(Vec::new, |r| actions(m, s, |ch| r.allowed.get(ch).copied().unwrap_or(false))),
        })
        .collect();
    Ok(ClassesReport {
        spec: spec.model.name.clone(),
        states: m.num_states(),
        delta,
        bound: a.bound,
        bound_source: a.bound_source,
        shield_kind: shield::kind_name(a.kind),
        summary,
        unshielded: c.unshielded.clone(),
        shields: c.shields.clone(),
        recommended_shield: recommended.map(|r| r.name.clone()),
        regions: regions::check_discrete(spec, m, c)?,
        per_state,
    })
}

/// A class's name as reported.
pub fn class_name(k: Class) -> &'static str {
    match k {
        Class::Unsafe => "unsafe",
        Class::Critical => "critical",
        Class::Safe => "safe",
    }
}

/// `verify --prism`: reachability of the unsafe label (and reach-avoid of the goal). With
/// several initial states (`init … endinit`) each maximum is the largest value over them and
/// each minimum the smallest.
#[derive(Debug, Serialize)]
pub struct PrismReport {
    /// Reachable states.
    pub states: usize,
    /// Initial states.
    pub initial_states: usize,
    /// Choices.
    pub choices: usize,
    /// Transitions.
    pub transitions: usize,
    /// `Pmax(F unsafe)`.
    pub pmax: Option<Quantity>,
    /// `Pmin(F unsafe)`.
    pub pmin: Option<Quantity>,
    /// `Pmax(!unsafe U goal)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reach_avoid_max: Option<Quantity>,
    /// `Pmin(!unsafe U goal)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reach_avoid_min: Option<Quantity>,
    /// With `--exact`: each quantity's exact value as a fraction (`7/10`), by formula.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub fractions: BTreeMap<String, String>,
}

impl PrismReport {
    /// The computed quantities with their names (the PRISM label is called `unsafe` and the
    /// goal label `goal` in the formulas).
    pub fn quantities(&self) -> Vec<(&'static str, &Quantity)> {
        let named = [
            ("Pmax(F unsafe)", &self.pmax),
            ("Pmin(F unsafe)", &self.pmin),
            ("Pmax(!unsafe U goal)", &self.reach_avoid_max),
            ("Pmin(!unsafe U goal)", &self.reach_avoid_min),
        ];
        named.into_iter().filter_map(|(n, q)| q.as_ref().map(|q| (n, q))).collect()
    }

    /// Whether every computed quantity is known (exact or converged): `verify --prism` exits 1
    /// otherwise.
    pub fn all_known(&self) -> bool {
        self.quantities().iter().all(|(_, q)| q.is_known())
    }
}

/// Solver statistics of one objective (for `--stats`).
#[derive(Debug, Clone)]
pub struct ObjectiveStats {
    /// Max or min.
    pub direction: OptDir,
    /// Wall seconds.
    pub seconds: f64,
    /// States left after graph pre-computation.
    pub maybe_states: usize,
    /// Value-iteration sweeps.
    pub sweeps: u64,
    /// Components solved exactly.
    pub exact_components: usize,
    /// Components left unknown.
    pub unknown_components: usize,
}

/// Check an imported PRISM model's MDP: `Pmax`/`Pmin(F unsafe)` and, with a goal label,
/// reach-avoid. `reach_avoid_only` computes only `Pmax(!unsafe U goal)`.
pub fn check_prism(m: &Mdp, with_goal: bool, reach_avoid_only: bool, opts: &SolveOptions) -> (PrismReport, Vec<ObjectiveStats>) {
    let unsafe_set = m.label("unsafe").map(<[bool]>::to_vec).unwrap_or_default();
    let preds = Preds::new(m);
    let mut stats = Vec::new();
    let mut solve = |opt: OptDir, obj: &Objective| {
        let t = std::time::Instant::now();
        let sol = check::solve_objective(m, &preds, opt, obj, opts);
        stats.push(ObjectiveStats {
            direction: opt,
            seconds: t.elapsed().as_secs_f64(),
            maybe_states: sol.maybe_states,
            sweeps: sol.sweeps,
            exact_components: sol.exact_components,
            unknown_components: sol.unknown_components,
        });
        sol.over_initial(m, opt == OptDir::Max)
    };
    let f = Objective::Reach { stay: None, target: unsafe_set.clone(), steps: None };
    let pmax = (!reach_avoid_only).then(|| solve(OptDir::Max, &f));
    let pmin = (!reach_avoid_only).then(|| solve(OptDir::Min, &f));
    let (mut ra_max, mut ra_min) = (None, None);
    if with_goal {
        let goal = m.label("goal").map(<[bool]>::to_vec).unwrap_or_default();
        let stay: Vec<bool> = unsafe_set.iter().map(|u| !u).collect();
        let ra = Objective::Reach { stay: Some(stay), target: goal, steps: None };
        ra_max = Some(solve(OptDir::Max, &ra));
        if !reach_avoid_only {
            ra_min = Some(solve(OptDir::Min, &ra));
        }
    }
    let report = PrismReport {
        states: m.num_states(),
        initial_states: m.initial.len(),
        choices: m.num_choices(),
        transitions: m.num_transitions(),
        pmax,
        pmin,
        reach_avoid_max: ra_max,
        reach_avoid_min: ra_min,
        fractions: BTreeMap::new(),
    };
    (report, stats)
}

/// An exact-mode refusal as a pipeline error about `file`, the state named by its variables.
fn exact_error(file: &str, m: &Mdp, e: &ExactError) -> Error {
    let message = match e {
        ExactError::NotRational { state, .. } => {
            let at = if *state < m.num_states() { m.layout.show(&m.layout.decode(m.code(*state))) } else { String::new() };
            format!("{e} (state {at})")
        }
        _ => e.to_string(),
    };
    Error::Exact { file: file.to_string(), message }
}

/// `verify --prism --exact`: the objectives of [`check_prism`] with rational arithmetic
/// ([`safespec_verifier::exact`]). Each value is the extreme over the initial states in its
/// own direction (largest for `Pmax`, smallest for `Pmin`); `value` is the nearest double,
/// `lower` / `upper` its neighbouring doubles, `exact` the fraction. A model past the exact
/// mode's limits is an error (`safespec::E0550`), never a guess.
pub fn check_prism_exact(
    file: &str,
    m: &Mdp,
    with_goal: bool,
    reach_avoid_only: bool,
    opts: &ExactOptions,
) -> Result<(PrismReport, Vec<ObjectiveStats>)> {
    let unsafe_set = m.label("unsafe").map(<[bool]>::to_vec).unwrap_or_default();
    let preds = Preds::new(m);
    let mut stats = Vec::new();
    let mut fractions = BTreeMap::new();
    let mut solve = |name: &str, opt: OptDir, stay: Option<&[bool]>, target: &[bool]| -> Result<Quantity> {
        let t = std::time::Instant::now();
        let q = safespec_verifier::solve::Reach { stay, target, opt };
        let sol = exact::reach(m, &preds, &q, opts).map_err(|e| exact_error(file, m, &e))?;
        stats.push(ObjectiveStats {
            direction: opt,
            seconds: t.elapsed().as_secs_f64(),
            maybe_states: sol.maybe_states,
            sweeps: sol.iterations as u64,
            exact_components: 1,
            unknown_components: 0,
        });
        let q = sol.over_initial(m, opt == OptDir::Max);
        fractions.insert(name.to_string(), exact::show(&q));
        Ok(exact::quantity(&q))
    };
    let (mut pmax, mut pmin, mut ra_max, mut ra_min) = (None, None, None, None);
    if !reach_avoid_only {
        pmax = Some(solve("Pmax(F unsafe)", OptDir::Max, None, &unsafe_set)?);
        pmin = Some(solve("Pmin(F unsafe)", OptDir::Min, None, &unsafe_set)?);
    }
    if with_goal {
        let goal = m.label("goal").map(<[bool]>::to_vec).unwrap_or_default();
        let stay: Vec<bool> = unsafe_set.iter().map(|u| !u).collect();
        ra_max = Some(solve("Pmax(!unsafe U goal)", OptDir::Max, Some(&stay), &goal)?);
        if !reach_avoid_only {
            ra_min = Some(solve("Pmin(!unsafe U goal)", OptDir::Min, Some(&stay), &goal)?);
        }
    }
    let report = PrismReport {
        states: m.num_states(),
        initial_states: m.initial.len(),
        choices: m.num_choices(),
        transitions: m.num_transitions(),
        pmax,
        pmin,
        reach_avoid_max: ra_max,
        reach_avoid_min: ra_min,
        fractions,
    };
    Ok((report, stats))
}

/// `verify SPEC --exact`: every reachability property (unbounded or step-bounded) is solved
/// with rational arithmetic and decided exactly (the threshold read as the fraction it was
/// written as: `0.7` is `7/10`); its result carries the fraction in `exact`. Properties the
/// exact mode does not cover (expected rewards) keep the float solver's sound bounds and say
/// so in their note. A model past the exact mode's limits is an error (`safespec::E0550`).
pub fn verify_exact(spec: &Spec, opts: &SolveOptions, exact_opts: &ExactOptions) -> Result<VerifyReport> {
    let m = build_mdp(spec)?;
    let props = properties(spec, &m)?;
    let results = exact_results(spec, &m, &props, opts, exact_opts)?;
    // Deployed properties: exactly too, on the model restricted to the shield (a restriction
    // keeps the model's own probabilities, so they are read as the same fractions). The
    // shield's choices come from the float analysis; its properties are then judged exactly.
    let deployed_props = shield::deployed_properties(spec, &m)?;
    let analysis = if deployed_props.is_empty() && spec.model.regions.is_empty() {
        None
    } else {
        Some(Analysis::on(spec, m.clone(), props.clone(), None, opts)?)
    };
    let deployed = match &analysis {
        Some(a) if !deployed_props.is_empty() => Some(match a.recommended() {
            Some(best) => {
                let (d, system) = shield::deployed_model(spec, &m, &best.allowed, None)?;
                DeployedReport {
                    system,
                    shield: Some(best.name.clone()),
                    kind: shield::kind_name(a.kind),
                    bound: a.shield_bound(),
                    required: shield::required_names(spec),
                    properties: exact_results(spec, &d, &deployed_props, opts, exact_opts)?,
                }
            }
            None => deployed_report(spec, &m, a, &deployed_props, None, opts)?,
        }),
        _ => None,
    };
    // Declared regions: against the classes of the float solver's sound bounds.
    let regions = match &analysis {
        Some(a) => regions::check_discrete(spec, &m, &a.classification)?,
        None => Vec::new(),
    };
    Ok(verify_report(spec, &m, results, deployed, None, regions))
}

/// `props` judged on `m` (the open model, or the model restricted to a shield) in rational
/// arithmetic where the exact mode covers them (reachability, unbounded or step-bounded),
/// else by the float solver with a note saying so.
fn exact_results(
    spec: &Spec,
    m: &Mdp,
    props: &[PropertyIr],
    opts: &SolveOptions,
    exact_opts: &ExactOptions,
) -> Result<Vec<PropertyResult>> {
    let preds = Preds::new(m);
    let mut results = Vec::with_capacity(props.len());
    for p in props {
        let t0 = std::time::Instant::now();
        let mut r = match &p.kind {
            mdp::PropertyKindIr::Bounded { opt, objective, relation, bound } => {
                match exact::solve_objective(m, &preds, *opt, objective, exact_opts) {
                    Some(sol) => {
                        let sol = sol.map_err(|e| exact_error(&spec.file, m, &e))?;
                        let worst_high = matches!(relation, mdp::Relation::Lt | mdp::Relation::Le | mdp::Relation::Eq);
                        let q = sol.over_initial(m, worst_high);
                        PropertyResult {
                            name: p.name.clone(),
                            holds: Some(exact::decide(&q, *relation, *bound)),
                            quantity: Some(exact::quantity(&q)),
                            exact: Some(exact::show(&q)),
                            formula: written_formula(spec, p).unwrap_or_else(|| check::formula(*opt, objective, m, *relation, *bound)),
                            note: None,
                            millis: 0.0,
                        }
                    }
                    None => {
                        let mut r = float_check(spec, m, p, opts);
                        r.note = Some("exact mode does not cover expected rewards yet: sound float bounds".into());
                        r
                    }
                }
            }
            _ => float_check(spec, m, p, opts),
        };
        r.millis = t0.elapsed().as_secs_f64() * 1e3;
        results.push(r);
    }
    Ok(results)
}

/// The verdict over several: violated (`false`) if one is, else undecided (`None`) if one
/// is, else holds.
fn overall(verdicts: impl Iterator<Item = Option<bool>>) -> Option<bool> {
    let mut undecided = false;
    for v in verdicts {
        match v {
            Some(false) => return Some(false),
            None => undecided = true,
            Some(true) => {}
        }
    }
    (!undecided).then_some(true)
}

/// One property checked by the float solver.
fn float_check(spec: &Spec, m: &Mdp, p: &PropertyIr, opts: &SolveOptions) -> PropertyResult {
    let mut r = check_properties(spec, m, std::slice::from_ref(p), opts);
    r.pop().unwrap_or_else(|| PropertyResult {
        name: p.name.clone(),
        holds: None,
        quantity: None,
        exact: None,
        formula: String::new(),
        note: Some("not checked".into()),
        millis: 0.0,
    })
}
