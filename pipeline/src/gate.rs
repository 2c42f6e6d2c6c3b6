//! The CI gate (`verify SPEC --artifact A`): checks a compiled artifact against its spec.
//! (a) its safety function has no false negatives on held-out states labelled by the
//! true-parameter simulator (or a labelled CSV); (b) its policy stays safe from the start states
//! under every plausible parameter (an interval proof, else a replayed counterexample);
//! (c) for discrete specs, the spec's properties and the artifact's shield re-verified on the
//! model it induces. The outcome is a typed [`GateReport`]; holds / violated / unknown are kept
//! apart from input errors.
//!
//! The gate trusts nothing in the artifact that the spec determines (the content hash is public,
//! so anyone can re-seal an edited file): name, kind and variables ([`Error::ArtifactMismatch`]),
//! the plausible box and the observations that justify it ([`plausible`],
//! [`Error::PlausibleUnjustified`]), an action table's shape and every one of its cells
//! ([`table`], re-proved with compile's prover), a shield's labels and rows (`shield`). The
//! held-out labels count a point unsafe when any plausible parameter makes it unsafe
//! (`labels`), and falsification runs by default ([`DEFAULT_FALSIFY`]).

pub mod invariant;
mod labels;
pub mod plausible;
mod policy;
mod robust;
mod shield;
pub mod table;

use crate::checks;
use crate::discrete::{build_mdp, properties};
use crate::error::{Error, Result};
use crate::names::{named, verdict_name, Named, NamedBox, VarNames};
use crate::shield::{BoundSource, System};
use crate::simulator::simulator_for;
use crate::spec::Spec;
use safespec_compiler::artifact as build;
use safespec_compiler::ensemble::Ensemble;
use safespec_compiler::mdp::{Mdp, PropertyIr};
use safespec_lang::ast::Cmp;
use safespec_lang::model::{ModelKind, Policy as PolicyDecl, PropertyKind};
use safespec_learn::data::Labelled;
use safespec_runtime::artifact::{Artifact, Safety};
use safespec_runtime::query::Runtime;
use safespec_verifier::check::PropertyResult;
use safespec_verifier::classes::unsafe_and_goal;
use safespec_verifier::policy::{check_induced, PathStep};
use safespec_verifier::solve::{Quantity, SolveOptions};
use serde::Serialize;

/// Held-out grid points per axis when neither the property nor the settings say.
pub const DEFAULT_GRID: u32 = 20;
/// At most this many held-out grid points in all.
pub const MAX_GRID_POINTS: usize = 1_000_000;
/// Falsification budget (points the ensemble judges) when none is given.
pub const DEFAULT_FALSIFY: usize = 256;

/// An observation file given to the gate to justify a narrowed plausible box.
#[derive(Debug, Clone)]
pub struct Observations {
    /// Its name, for messages.
    pub file: String,
    /// Its exact bytes (their SHA-256 must be the one in the artifact's provenance).
    pub bytes: Vec<u8>,
}

/// What the checks need besides the spec and the artifact.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Labelled held-out CSV (instead of the simulator-labelled grid).
    pub heldout: Option<String>,
    /// Held-out grid points per axis (default: the property's `grid`, else [`DEFAULT_GRID`]).
    pub heldout_grid: Option<u32>,
    /// Relative precision of the discrete solver (default 1e-6).
    pub epsilon: f64,
    /// Falsification budget (ensemble judgements, continuous specs); 0 = none. Default
    /// [`DEFAULT_FALSIFY`].
    pub falsify: usize,
    /// The observations that justify a plausible box narrower than the declared one.
    pub observations: Option<Observations>,
    /// Discrete specs: the shield bound to hold the artifact's shield to (`run --bound`);
    /// default the spec's (shield block, else `Pmax(F unsafe) <= b`, else δ).
    pub bound: Option<f64>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings { heldout: None, heldout_grid: None, epsilon: 1e-6, falsify: DEFAULT_FALSIFY, observations: None, bound: None }
    }
}

/// What a gate outcome checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OutcomeKind {
    /// Held-out false negatives of the safety function.
    Heldout,
    /// The policy from every start state under every plausible parameter.
    PolicySafe,
    /// A discrete property of the spec.
    Probability,
    /// The artifact's shield on the model it induces.
    Shield,
    /// Active search for counterexamples to the safety function.
    Falsify,
    /// Every cell of a sound action table, re-proved.
    Table,
    /// The closure of an invariant action table, re-proved.
    Invariant,
    /// A declared `safe` / `critical` region against the classes re-derived from the spec.
    Region,
}

impl OutcomeKind {
    /// The kind as printed (`heldout`, `policy_safe`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            OutcomeKind::Heldout => "heldout",
            OutcomeKind::PolicySafe => "policy_safe",
            OutcomeKind::Probability => "probability",
            OutcomeKind::Shield => "shield",
            OutcomeKind::Falsify => "falsify",
            OutcomeKind::Table => "table",
            OutcomeKind::Invariant => "invariant",
            OutcomeKind::Region => "region",
        }
    }
}

/// The figures of an outcome, by kind (flattened into the outcome's JSON object).
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Figures {
    /// Nothing was measured (no data, no policy).
    None {},
    /// Confusion counts (positive = unsafe).
    Heldout {
        /// Unsafe points the artifact calls safe.
        #[serde(rename = "fn")]
        false_negatives: usize,
        /// Safe points the artifact calls unsafe.
        #[serde(rename = "fp")]
        false_positives: usize,
        /// Unsafe points called unsafe.
        #[serde(rename = "tp")]
        true_positives: usize,
        /// Safe points called safe.
        #[serde(rename = "tn")]
        true_negatives: usize,
        /// (TP + TN) / all, undefined without points.
        accuracy: Option<f64>,
        /// TP / (TP + FP), undefined without positives.
        precision: Option<f64>,
    },
    /// A discrete property's quantity: status, proven bounds, method and (unless unknown) value.
    Probability {
        /// The formula.
        formula: String,
        /// The quantity at the initial state, flattened; absent when not checked.
        #[serde(flatten)]
        quantity: Option<Quantity>,
    },
    /// The shield's worst case.
    Shield {
        /// The shield's name.
        shield: String,
        /// The bound it is held to.
        bound: f64,
        /// Where the bound came from (`shield block`, `verify property`, `delta fallback`,
        /// `--bound`).
        bound_source: BoundSource,
        /// Worst-case `Pmax(F unsafe)` under the shield.
        pmax_unsafe: Quantity,
    },
    /// Falsification counts.
    Falsify {
        /// Points judged.
        judged: usize,
        /// Counterexamples found.
        found: usize,
    },
    /// An action table's cells, re-proved.
    Table {
        /// Cells in the table.
        cells: usize,
        /// Safe action intervals the table lists.
        intervals: usize,
        /// Of those, the ones re-proved.
        reproved: usize,
        /// Of those, the ones not re-proved (must be 0).
        unproven: usize,
    },
    /// The policy parameters checked (and, for physics scenes, the instances).
    Policy {
        /// θ by name.
        theta: Named,
        /// Ensemble instances (physics scenes only).
        #[serde(skip_serializing_if = "Option::is_none")]
        instances: Option<usize>,
    },
}

/// One step of a policy rollout.
#[derive(Debug, Clone, Serialize)]
pub struct RolloutStep {
    /// The state.
    pub state: Named,
    /// The action the policy took.
    pub action: Named,
}

/// A counterexample, replayed before it is reported.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Counterexample {
    /// A state of a declared region whose re-derived class contradicts the claim, with the
    /// action and successor that make it so, replayed by the reference evaluator.
    Region(crate::regions::RegionWitness),
    /// A held-out point the artifact calls safe that is unsafe for some plausible parameter.
    Heldout {
        /// The state.
        state: Named,
        /// The action.
        action: Named,
        /// Always `safe`.
        artifact_says: &'static str,
        /// Always `unsafe`.
        true_outcome: &'static str,
        /// A plausible parameter under which the point is unsafe, when one was found (else the
        /// point was only not proven safe over the plausible box).
        params: Option<Named>,
        /// The outcome replayed at `params` on a freshly built simulator (the violation's
        /// name), if it could run.
        replayed: Option<String>,
    },
    /// An action-table interval the gate could not re-prove.
    Cell {
        /// The cell's index (one-step tables: row-major, first state variable slowest;
        /// invariant tables: the element's index, first state variable fastest).
        cell: usize,
        /// The cell's closed state box.
        state: NamedBox,
        /// The interval the artifact lists.
        action: NamedBox,
        /// What the gate proves safe in that cell.
        proven: Vec<[f64; 2]>,
    },
    /// A point the artifact calls safe that the cautious ensemble calls unsafe.
    Falsified {
        /// The state.
        state: Named,
        /// The action.
        action: Named,
        /// Always `safe`.
        artifact_says: &'static str,
        /// Instances that judged it safe.
        ensemble_safe_instances: usize,
        /// Instances in all.
        ensemble_instances: usize,
        /// Whether a second, independent judgement agreed.
        replays: bool,
    },
    /// An unsafe policy rollout under a plausible parameter.
    Rollout {
        /// The parameter.
        params: Named,
        /// The steps up to the unsafe state.
        steps: Vec<RolloutStep>,
        /// Whether a replay (a fresh simulator) reproduced it.
        replays: bool,
    },
    /// The most probable path to an unsafe state under the shield.
    Path {
        /// The path.
        path: Vec<PathStep>,
        /// Its probability.
        probability: Option<f64>,
        /// Its probability when replayed on the model.
        replayed_probability: Option<f64>,
    },
}

/// The outcome of one property.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// Property name.
    pub name: String,
    /// What it checks.
    pub kind: OutcomeKind,
    /// Holds, violated, or undecided (`None`, never "safe").
    pub holds: Option<bool>,
    /// Figures (counts, rates, probability bounds).
    #[serde(flatten)]
    pub figures: Figures,
    /// A replayed counterexample, where one exists.
    pub counterexample: Option<Counterexample>,
    /// How it was decided.
    pub note: String,
    /// Discrete properties: the system it was judged on (`open model`, `under shield`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub system: Option<System>,
}

impl Outcome {
    fn new(name: &str, kind: OutcomeKind) -> Outcome {
        Outcome { name: name.into(), kind, holds: None, figures: Figures::None {}, counterexample: None, note: String::new(), system: None }
    }

    /// `holds`, `VIOLATED` or `unknown`, as the summaries print it.
    pub fn status(&self) -> &'static str {
        match self.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        }
    }
}

/// The gate's overall verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every property holds.
    Holds,
    /// Some property is violated.
    Violated,
    /// None is violated, but some is undecided.
    Unknown,
}

impl Verdict {
    /// `holds`, `violated` or `unknown`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Violated => "violated",
            Verdict::Unknown => "unknown",
        }
    }
}

/// `holds` when every property holds, `violated` when one is violated, else `unknown`.
pub fn verdict(outcomes: &[Outcome]) -> Verdict {
    if outcomes.iter().any(|o| o.holds == Some(false)) {
        Verdict::Violated
    } else if outcomes.iter().all(|o| o.holds == Some(true)) {
        Verdict::Holds
    } else {
        Verdict::Unknown
    }
}

/// What `verify --artifact` reports.
#[derive(Debug, Clone, Serialize)]
pub struct GateReport {
    /// The spec's name.
    pub spec: String,
    /// The artifact's path.
    pub artifact: String,
    /// The artifact's content hash.
    pub content_sha256: String,
    /// The overall verdict.
    pub verdict: Verdict,
    /// One outcome per property.
    pub properties: Vec<Outcome>,
}

/// Load the artifact text from `path` through the runtime's loader (integrity checks).
pub fn load_artifact(path: &str, text: &str) -> Result<Runtime> {
    Runtime::from_json(text).map_err(|e| Error::Artifact { path: path.into(), code: e.code(), message: e.to_string(), help: e.help() })
}

/// Gate the artifact at `path` (text `text`) against `spec`.
pub fn gate(spec: &Spec, path: &str, text: &str, settings: &Settings) -> Result<GateReport> {
    let rt = load_artifact(path, text)?;
    let art = rt.artifact();
    let want = build::spec_ref(&spec.model, &spec.source);
    if art.spec.canonical_sha256 != want.canonical_sha256 {
        return Err(Error::input(format!(
            "{path}: compiled from a different spec (spec `{}` hash {}, {} hashes to {})\n  help: recompile with `safespec compile {}`",
            art.spec.name, art.spec.canonical_sha256, spec.file, want.canonical_sha256, spec.file
        )));
    }
    let properties = check(settings, spec, path, &rt)?;
    Ok(GateReport {
        spec: spec.model.name.clone(),
        artifact: path.into(),
        content_sha256: art.content_sha256.clone(),
        verdict: verdict(&properties),
        properties,
    })
}

/// What the spec determines must be what the artifact states: its name, kind and variables
/// (names and declared ranges, in order; a discrete artifact has no action variables). The
/// content hash is public, so anyone can re-seal an edited artifact: these fields are
/// re-derived from the spec instead of being trusted.
fn derived_fields_match(spec: &Spec, path: &str, art: &Artifact) -> Result<()> {
    let want = build::spec_ref(&spec.model, &spec.source);
    let mismatch = |what: String| Err(Error::ArtifactMismatch { path: path.into(), what });
    if art.spec.name != want.name || art.spec.kind != want.kind {
        return mismatch(format!("it names spec `{}` ({}), the spec is `{}` ({})", art.spec.name, art.spec.kind, want.name, want.kind));
    }
    let mut vars = build::variables(&spec.model);
    if spec.is_discrete() {
        vars.actions.clear();
    }
    if art.variables != vars {
        let show = |v: &safespec_runtime::artifact::Variables| {
            v.states.iter().chain(&v.actions).map(|r| format!("{} in [{}, {}]", r.name, r.lo, r.hi)).collect::<Vec<_>>().join(", ")
        };
        return mismatch(format!("its variables are ({}), the spec declares ({})", show(&art.variables), show(&vars)));
    }
    // The policy's parameters are the spec's θ, by name and in order (compile ships a policy
    // exactly when the spec declares a parametric one).
    let theta: Option<Vec<String>> = match &spec.model.policy {
        Some(PolicyDecl::Expr { theta, .. }) => Some(theta.iter().map(|(n, _)| n.clone()).collect()),
        _ => None,
    };
    let shipped = art.policy.as_ref().map(|p| p.theta_names.clone());
    if shipped != theta {
        let show = |t: &Option<Vec<String>>| t.as_ref().map_or("no policy".to_string(), |t| format!("θ ({})", t.join(", ")));
        return mismatch(format!("it ships {}, the spec declares {}", show(&shipped), show(&theta)));
    }
    Ok(())
}

/// Every check of a loaded artifact (named `path` in messages) against its spec, the fields the
/// spec determines first (the spec hash is the caller's check).
pub fn check(settings: &Settings, spec: &Spec, path: &str, rt: &Runtime) -> Result<Vec<Outcome>> {
    derived_fields_match(spec, path, rt.artifact())?;
    match spec.model.kind {
        ModelKind::Discrete if safespec_compiler::mdp::interval::is_parametric(&spec.model) => {
            robust::discrete(settings, spec, path, rt.artifact())
        }
        ModelKind::Discrete => discrete(settings, spec, path, rt.artifact()),
        ModelKind::Continuous => continuous(settings, spec, path, rt),
    }
}

fn discrete(settings: &Settings, spec: &Spec, path: &str, art: &Artifact) -> Result<Vec<Outcome>> {
    let m = build_mdp(spec)?;
    let Safety::Shield(shield) = &art.safety else {
        return Err(Error::ArtifactMismatch { path: path.into(), what: "a discrete spec's artifact must carry a shield".into() });
    };
    shield::shield_matches(path, &m, shield)?;
    if shield.robust.is_some() || !art.plausible.is_empty() {
        return Err(Error::ArtifactMismatch {
            path: path.into(),
            what: "it records a parameter box or a robust mode, the spec's probabilities do not depend on parameters".into(),
        });
    }
    let props = properties(spec, &m)?;
    let opts = SolveOptions { epsilon: settings.epsilon, ..SolveOptions::default() };
    let probability = |r: PropertyResult, system: System| {
        let mut o = Outcome::new(&r.name, OutcomeKind::Probability);
        o.holds = r.holds;
        o.figures = Figures::Probability { formula: r.formula, quantity: r.quantity };
        o.note = r.note.unwrap_or_default();
        o.system = Some(system);
        o
    };
    let mut out: Vec<Outcome> =
        crate::discrete::check_properties(spec, &m, &props, &opts).into_iter().map(|r| probability(r, System::Open)).collect();
    let keep = build::shield_choices(&m, shield);
    let (restricted, open) = m.restrict(&keep);
    let (unsafe_set, _) = unsafe_and_goal(&m);
    // The bound comes from the spec (its shield block, else its `Pmax(F unsafe) <= b`, else δ)
    // or the caller, never from the artifact, whose recorded bound an editor could raise.
    let bound = crate::shield::bound_of(spec, &props, &unsafe_set, settings.bound);
    // The policy the artifact carries, if any: on the chain shield + policy induce.
    let with_policy = match &shield.policy {
        Some(p) => Some(shield::policy_table(path, &m, shield, p)?),
        None => None,
    };
    let induced =
        match &with_policy {
            Some(t) => Some(safespec_verifier::policy::induce(&restricted, t).map_err(|e| Error::ArtifactMismatch {
                path: path.into(),
                what: format!("the artifact's policy leaves its shield: {e}"),
            })?),
            None => None,
        };
    // Properties of the deployed robot: the shield's requirements under the shield, the other
    // deployed properties on the deployed system (with the policy when the artifact has one).
    let deployed = crate::shield::deployed_properties(spec, &m)?;
    let required = crate::shield::required_names(spec);
    let (deployed_model, deployed_system) = match &induced {
        Some((d, _)) => (d, System::UnderShieldPolicy),
        None => (&restricted, System::UnderShield),
    };
    for p in &deployed {
        let is_required = required.contains(&p.name);
        let (on, system) = if is_required { (&restricted, System::UnderShield) } else { (deployed_model, deployed_system) };
        for r in crate::shield::check_deployed(spec, on, std::slice::from_ref(p), &opts) {
            let mut o = probability(r, system);
            let what = if is_required { "a requirement of the shield block" } else { "verify under shield" };
            let with = if system == System::UnderShieldPolicy { " and policy" } else { "" };
            o.note = format!(
                "{what}, judged under the artifact's shield `{}`{with}{}",
                shield.name,
                if o.note.is_empty() { String::new() } else { format!("; {}", o.note) }
            );
            out.push(o);
        }
    }
    let rep = check_induced(&restricted, open, &unsafe_set, bound.value, &opts);
    let mut o = Outcome::new("artifact_shield", OutcomeKind::Shield);
    o.holds = rep.holds;
    o.figures =
        Figures::Shield { shield: shield.name.clone(), bound: bound.value, bound_source: bound.source, pmax_unsafe: rep.pmax_unsafe };
    o.counterexample = rep.counterexample.map(|path| Counterexample::Path {
        path,
        probability: rep.counterexample_probability,
        replayed_probability: rep.replayed_probability,
    });
    o.note =
        format!("worst case over every policy the artifact's shield allows ({open} states keep all actions), bound {}", bound.describe());
    o.system = Some(System::UnderShield);
    out.push(o);
    if let Some((chain, left_open)) = &induced {
        let rep = check_induced(chain, *left_open, &unsafe_set, bound.value, &opts);
        let mut o = Outcome::new("artifact_policy", OutcomeKind::Shield);
        o.holds = rep.holds;
        o.figures = Figures::Shield {
            shield: format!("{} + policy", shield.name),
            bound: bound.value,
            bound_source: bound.source,
            pmax_unsafe: rep.pmax_unsafe,
        };
        o.counterexample = rep.counterexample.map(|path| Counterexample::Path {
            path,
            probability: rep.counterexample_probability,
            replayed_probability: rep.replayed_probability,
        });
        o.note = format!(
            "the chain the artifact's policy induces under its shield ({left_open} states left to the shield), bound {}",
            bound.describe()
        );
        o.system = Some(System::UnderShieldPolicy);
        out.push(o);
    }
    out.extend(region_outcomes(spec, &m, &props, settings.bound, &opts)?);
    Ok(out)
}

/// The spec's declared regions against the classes the gate re-derives from the spec (never
/// from the artifact).
fn region_outcomes(spec: &Spec, m: &Mdp, props: &[PropertyIr], bound: Option<f64>, opts: &SolveOptions) -> Result<Vec<Outcome>> {
    if spec.model.regions.is_empty() {
        return Ok(Vec::new());
    }
    let a = crate::discrete::Analysis::on(spec, m.clone(), props.to_vec(), bound, opts)?;
    let checks = crate::regions::check_discrete(spec, m, &a.classification)?;
    let mut out = region_outcomes_of(checks, "classes re-derived from the spec");
    for o in &mut out {
        o.system = Some(System::Open);
    }
    Ok(out)
}

/// Cells per state axis of the invariance grid the gate judges a continuous spec's declared
/// regions on (before refinement).
const GATE_REGION_CELLS: usize = 64;

/// One outcome per judged region; `how` says where the classes came from.
fn region_outcomes_of(checks: Vec<crate::regions::RegionCheck>, how: &str) -> Vec<Outcome> {
    checks
        .into_iter()
        .map(|c| {
            let mut o = Outcome::new(&c.name, OutcomeKind::Region);
            o.holds = c.holds;
            o.note = format!("declared {}: {} ({how})", c.declared.keyword(), c.note);
            o.counterexample = c.witness.map(Counterexample::Region);
            o
        })
        .collect()
}

fn continuous(settings: &Settings, spec: &Spec, path: &str, rt: &Runtime) -> Result<Vec<Outcome>> {
    let model = &spec.model;
    let art = rt.artifact();
    let sim = simulator_for(model)?;
    let justified = plausible::plausible(spec, sim.as_ref(), path, art, settings.observations.as_ref())?;
    let mut ens = Ensemble::new(sim.as_ref(), model, justified.bounds.clone()).map_err(Error::eval)?;
    if let Some(instances) = &justified.instances {
        ens.instances.clone_from(instances);
    }
    let mut out = Vec::new();
    if let Safety::Table(t) = &art.safety {
        let mut o = table::table_cells(spec, path, art, t, &ens)?;
        o.note = format!("{}; plausible box: {}", o.note, justified.note);
        out.push(o);
    }
    if let Safety::Invariant(t) = &art.safety {
        let mut o = invariant::invariant_closure(spec, path, t, &ens)?;
        o.note = format!("{}; plausible box: {}", o.note, justified.note);
        out.push(o);
    }
    let mut asked: Vec<(String, &PropertyKind)> = model
        .properties
        .iter()
        .filter(|p| matches!(p.kind, PropertyKind::Heldout { .. } | PropertyKind::PolicySafe { .. } | PropertyKind::PolicySafeForever))
        .map(|p| (p.name.clone(), &p.kind))
        .collect();
    let default_heldout = PropertyKind::Heldout { cmp: Cmp::Eq, bound: 0.0, grid: None };
    let default_policy = PropertyKind::PolicySafe { horizon: None };
    if asked.is_empty() {
        asked.push(("no_false_negatives".into(), &default_heldout));
        if art.policy.is_some() {
            asked.push(("policy_safe".into(), &default_policy));
        }
    }
    let labeller = labels::Labeller::new(&ens, true_params(spec));
    for (name, kind) in asked {
        out.push(match kind {
            PropertyKind::Heldout { cmp, bound, grid } => {
                heldout(settings, spec, &labeller, rt, &name, HeldoutRule { cmp: *cmp, bound: *bound, grid: *grid })?
            }
            PropertyKind::PolicySafeForever => policy::policy_forever(spec, rt, &name)?,
            _ => policy::policy_safe(spec, rt, &ens, &name)?,
        });
    }
    if settings.falsify > 0 {
        out.push(falsify(spec, rt, &ens, settings.falsify)?);
    }
    if !model.regions.is_empty() && !matches!(model.dynamics, safespec_lang::model::Dynamics::Scene(_)) {
        // On the invariance grid over the spec's whole plausible box: a region proven there
        // stays proven in any pruned box, so ignoring the observations is only conservative.
        // A coarser grid than `classes`' default (a coarser grid proves less, never more).
        let grid = safespec_compiler::invariance::InvarianceSettings {
            cells_per_axis: Some(GATE_REGION_CELLS),
            ..safespec_compiler::invariance::InvarianceSettings::default()
        };
        let c = crate::invariance::classes(spec, None, &grid)?;
        let how =
            format!("invariant classes re-derived from the spec over its declared plausible box, as `classes --cells {GATE_REGION_CELLS}`");
        out.extend(region_outcomes_of(c.report.regions, &how));
    }
    Ok(out)
}

/// Falsification (see [`checks::falsify`]) as a property: holds when the ensemble finds no
/// counterexample among `budget` points the artifact calls safe (deterministic: the draws are
/// seeded by the artifact's provenance seed).
fn falsify(spec: &Spec, rt: &Runtime, ens: &Ensemble<'_>, budget: usize) -> Result<Outcome> {
    let model = &spec.model;
    let mut o = Outcome::new("falsification", OutcomeKind::Falsify);
    let art = rt.artifact();
    let f = checks::falsify(rt, ens, budget, art.provenance.seed).map_err(Error::eval)?;
    let names = VarNames::of(model);
    if let Some((x, j, replays)) = &f.first {
        let (s, a) = x.split_at(names.states.len().min(x.len()));
        o.counterexample = Some(Counterexample::Falsified {
            state: named(&names.states, s),
            action: named(&names.actions, a),
            artifact_says: "safe",
            ensemble_safe_instances: j.safe_instances,
            ensemble_instances: j.instances,
            replays: *replays,
        });
    }
    o.figures = Figures::Falsify { judged: f.judged, found: f.found };
    o.holds = Some(f.found == 0);
    o.note = format!(
        "{} points the artifact calls safe judged by the ensemble ({} instances, verdict {})",
        f.judged,
        ens.instances.len(),
        verdict_name(ens.verdict)
    );
    Ok(o)
}

fn true_params(spec: &Spec) -> Option<Vec<f64>> {
    spec.model.params.iter().map(|p| p.true_value).collect()
}

/// A `heldout fn <cmp> <bound> [grid N]` property.
#[derive(Debug, Clone, Copy)]
struct HeldoutRule {
    cmp: Cmp,
    bound: f64,
    grid: Option<u32>,
}

fn heldout(
    settings: &Settings,
    spec: &Spec,
    labeller: &labels::Labeller<'_, '_>,
    rt: &Runtime,
    name: &str,
    rule: HeldoutRule,
) -> Result<Outcome> {
    let mut o = Outcome::new(name, OutcomeKind::Heldout);
    // The spec's variables (the artifact's are checked equal to them first).
    let vars = build::variables(&spec.model);
    let ds = vars.states.len();
    let names: Vec<String> = vars.states.iter().chain(&vars.actions).map(|r| r.name.clone()).collect();
    let (points, labels): (Vec<Vec<f64>>, Vec<bool>) = match &settings.heldout {
        Some(path) => {
            let text = crate::io::read_text(path)?;
            let data = Labelled::from_csv(&text).map_err(|e| Error::input(format!("{path}: {e}")))?;
            if data.features != names {
                return Err(Error::input(format!(
                    "{path}: columns ({}) must be the spec's state then action variables ({}) and `label`",
                    data.features.join(", "),
                    names.join(", ")
                )));
            }
            if data.x.is_empty() {
                return Err(Error::input(format!("{path}: no held-out rows: an empty set proves nothing")));
            }
            o.note = format!("{} labelled rows from {path}", data.len());
            (data.x, data.unsafe_)
        }
        None => {
            let n = settings.heldout_grid.or(rule.grid).unwrap_or(DEFAULT_GRID).max(2);
            let ranges: Vec<(f64, f64)> = vars.states.iter().chain(&vars.actions).map(|r| (r.lo, r.hi)).collect();
            let points = checks::grid_points(&ranges, n, MAX_GRID_POINTS);
            let labels = points
                .iter()
                .map(|x| {
                    let (s, a) = x.split_at(ds);
                    labeller.is_unsafe(s, a)
                })
                .collect::<Result<Vec<bool>>>()?;
            o.note = format!("grid over the spec's states × actions; {}", labeller.note());
            (points, labels)
        }
    };
    let c = checks::confusion(rt, &points, &labels, ds).map_err(Error::eval)?;
    o.figures = Figures::Heldout {
        false_negatives: c.fn_,
        false_positives: c.fp,
        true_positives: c.tp,
        true_negatives: c.tn,
        accuracy: c.accuracy(),
        precision: c.precision(),
    };
    #[expect(clippy::cast_precision_loss, reason = "counts")]
    let count = c.fn_ as f64;
    o.holds = Some(match rule.cmp {
        Cmp::Eq => count == rule.bound,
        Cmp::Le => count <= rule.bound,
        Cmp::Lt => count < rule.bound,
        Cmp::Ge => count >= rule.bound,
        Cmp::Gt => count > rule.bound,
    });
    if let Some(x) = c.first_fn {
        let (s, a) = x.split_at(ds);
        let (state_names, action_names) = names.split_at(ds);
        let fresh = simulator_for(&spec.model)?;
        let witness = labeller.witness(fresh.as_ref(), s, a);
        let replay = witness.as_ref().and_then(|p| fresh.step(s, a, p).ok()).map(|out| out.violation.unwrap_or_else(|| "safe".into()));
        o.counterexample = Some(Counterexample::Heldout {
            state: named(state_names, s),
            action: named(action_names, a),
            artifact_says: "safe",
            true_outcome: "unsafe",
            params: witness.map(|p| named(&VarNames::of(&spec.model).params, &p)),
            replayed: replay,
        });
    }
    Ok(o)
}
