//! `compile`: the artifact a robot runtime loads — the spec's hash, the plausible parameter
//! set, the safety function (sound action table, NP-SVM classifier or discrete shield), the
//! policy parameters and provenance — content-hashed and versioned.

use crate::discrete::Analysis;
use crate::ensemble::plausible;
use crate::error::{Error, Result};
use crate::gate::plausible::OBSERVATIONS_ROLE;
use crate::names::{box_text, VarNames};
use crate::shield::ShieldBound;
use crate::simulator::simulator_for;
use crate::spec::Spec;
use safespec_compiler::artifact::{self as build, TableSettings};
use safespec_compiler::invariance::InvarianceSettings;
use safespec_lang::model::{Model, ModelKind, Policy as PolicyDecl};
use safespec_runtime::artifact::{sha256_hex, Artifact, DataRef, Policy, PolicyRow, Provenance, Safety, TablePolicy};
use safespec_runtime::svm::{Svm, SvmFile};
use safespec_verifier::policy::{Choice, PolicyTable};
use safespec_verifier::solve::SolveOptions;
use serde_json::Value;

/// A sealed artifact: the value, its canonical JSON text and a one-line summary.
#[derive(Debug, Clone)]
pub struct Compiled {
    /// The artifact.
    pub artifact: Artifact,
    /// Its sealed JSON text (what is written and hashed).
    pub text: String,
    /// What it holds, in one line.
    pub summary: String,
    /// Discrete specs: the bound the shield was chosen for, and where it came from.
    pub bound: Option<ShieldBound>,
}

/// What `compile` produced.
#[derive(Debug, Clone)]
pub enum Compilation {
    /// An artifact.
    Sealed(Box<Compiled>),
    /// A discrete spec where no shield meets the bound (or the chosen one fails a `require`
    /// of the shield block): nothing safe to ship.
    NoShield {
        /// The bound, with where it came from.
        bound: ShieldBound,
        /// Why nothing ships, in one sentence.
        reason: String,
    },
    /// A continuous spec whose invariant set is empty at this resolution (the default table,
    /// or `--invariant`): no state is proven to stay safe forever, so there is nothing safe to
    /// ship.
    NoInvariantSet {
        /// The finest grid's interval cells per axis.
        cells_per_axis: Vec<usize>,
    },
}

/// What to build an artifact from, besides the spec.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Observation file narrowing the plausible set.
    pub observations: Option<String>,
    /// Observations already in memory (`run`'s real executions, written beside the artifact
    /// under this file name): recorded in the provenance as role `observations` with the
    /// SHA-256 of these bytes, so that `verify --artifact A --observations FILE` can re-prune
    /// them. The box itself comes from `plausible`.
    pub observations_data: Option<crate::gate::Observations>,
    /// Already narrowed plausible box (e.g. by `run`'s real executions); wins over
    /// `observations` for the box, while the file is still recorded.
    pub plausible: Option<Vec<safespec_compiler::expr::Interval>>,
    /// NP-SVM model file to ship as the safety function.
    pub classifier: Option<String>,
    /// An NP-SVM model already in memory (wins over `classifier`; e.g. just learned by `run`).
    pub classifier_model: Option<SvmFile>,
    /// Policy file (`{"theta": {...}}`).
    pub policy_file: Option<String>,
    /// Policy parameters (wins over `policy_file`).
    pub theta: Option<Vec<f64>>,
    /// Action-table cells per state axis.
    pub cells: u32,
    /// `cells` was asked for (`--cells`), not a default: an invariant table whose refined grid
    /// would exceed the limit is then refused (`safespec::E0530`) instead of coarsened.
    pub cells_given: bool,
    /// At most this many action-table cells in all; 0 means
    /// [`crate::limits::DEFAULT_MAX_TABLE_CELLS`].
    pub max_cells: usize,
    /// Which action table a continuous spec without a classifier ships.
    pub table: TableKind,
    /// Discrete specs: the shield bound (`--bound`), overriding the spec's.
    pub bound: Option<f64>,
}

/// Which action table a continuous spec ships when no classifier is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TableKind {
    /// The invariant table (safe forever) where the spec allows it — expression dynamics, so
    /// that successors can be enclosed by interval arithmetic. A physics scene has no interval
    /// form and gets neither table: it needs a classifier. An empty invariant set ships nothing
    /// rather than falling back silently.
    #[default]
    Auto,
    /// The one-step table (`--one-step`): every listed action keeps the *next* state safe for
    /// every plausible parameter; nothing is said about the steps after it.
    OneStep,
    /// The invariant table (`--invariant`), or an input error when the spec has no expression
    /// dynamics: every listed action keeps the state, for every plausible parameter, in a
    /// proven controlled-invariant set.
    Invariant,
}

impl TableKind {
    /// Whether `model` gets the invariant table (`classifier`: a classifier ships instead).
    #[must_use]
    pub fn invariant_for(self, model: &Model, classifier: bool) -> bool {
        match self {
            TableKind::Invariant => true,
            TableKind::OneStep => false,
            TableKind::Auto => !classifier && !matches!(model.dynamics, safespec_lang::model::Dynamics::Scene(_)),
        }
    }
}

/// Build and seal the artifact of `spec`: [`Compilation::NoShield`] when a discrete spec has no
/// shield meeting its bound.
pub fn build(spec: &Spec, opts: &Options) -> Result<Compilation> {
    let (file, src, model) = (spec.file.as_str(), spec.source.as_str(), &spec.model);
    let mut data = Vec::new();
    let mut shield_bound = None;
    let (mut art, summary) = match model.kind {
        ModelKind::Discrete => {
            let parametric = safespec_compiler::mdp::interval::is_parametric(model);
            if opts.classifier.is_some() || (!parametric && (opts.observations.is_some() || opts.observations_data.is_some())) {
                return Err(Error::input("`--classifier` and `--observations` apply to continuous specs (and `--observations` to discrete specs with parameters in their probabilities) only"));
            }
            let made = if parametric {
                robust_discrete(spec, opts, &mut data)?
            } else {
                discrete(spec, opts.bound, opts.policy_file.as_deref(), &mut data)?
            };
            match made {
                Ok((art, summary, b)) => {
                    shield_bound = Some(b);
                    (art, summary)
                }
                Err((bound, reason)) => return Ok(Compilation::NoShield { bound, reason }),
            }
        }
        ModelKind::Continuous => match continuous(file, model, opts, &mut data)? {
            Ok(x) => x,
            Err(cells_per_axis) => return Ok(Compilation::NoInvariantSet { cells_per_axis }),
        },
    };
    art.spec = build::spec_ref(model, src);
    // A discrete spec's policy (a table) travels inside its shield; θ is for continuous specs.
    if model.kind == ModelKind::Continuous {
        art.policy = policy(file, model, opts, &mut data)?;
    }
    art.provenance = Provenance { tool: format!("safespec {}", env!("CARGO_PKG_VERSION")), seed: model.ensemble.seed, data };
    let text = art.seal().map_err(|e| Error::input(format!("{}: {e}", e.code())))?;
    Ok(Compilation::Sealed(Box::new(Compiled { artifact: art, text, summary, bound: shield_bound })))
}

fn empty(vars: safespec_runtime::artifact::Variables, safety: Safety, plausible: Vec<safespec_runtime::artifact::Range>) -> Artifact {
    Artifact {
        format: String::new(),
        schema_version: 0,
        spec: safespec_runtime::artifact::SpecRef { name: String::new(), kind: String::new(), canonical_sha256: String::new() },
        variables: vars,
        plausible,
        safety,
        policy: None,
        provenance: Provenance { tool: String::new(), seed: 0, data: Vec::new() },
        content_sha256: String::new(),
    }
}

fn file_ref(role: &str, path: &str) -> Result<(DataRef, String)> {
    let text = crate::io::read_text(path)?;
    Ok((DataRef { role: role.into(), file: path.into(), sha256: sha256_hex(text.as_bytes()) }, text))
}

/// The continuous artifact, or `Err(cells per axis)` when the invariant table's set is empty.
fn continuous(file: &str, model: &Model, opts: &Options, data: &mut Vec<DataRef>) -> Result<Result<(Artifact, String), Vec<usize>>> {
    let classifier = opts.classifier.is_some() || opts.classifier_model.is_some();
    let invariant = opts.table.invariant_for(model, classifier);
    if invariant && classifier {
        return Err(Error::input("`--invariant` ships an invariant action table; it cannot ship a classifier (`--classifier`) too"));
    }
    if !classifier {
        // The table's size against its limit before anything is read, built or allocated.
        let settings = TableSettings { cells: opts.cells, ..TableSettings::default() };
        let limit = if opts.max_cells == 0 { crate::limits::DEFAULT_MAX_TABLE_CELLS } else { opts.max_cells };
        let (per_axis, total) = build::table_shape(&settings, model.states.len());
        let d = model.states.len();
        if invariant && opts.cells_given {
            crate::limits::invariant_cells(opts.cells, per_axis, invariant_cells(per_axis, d), limit)?;
        }
        let cells = if invariant { invariant_cells(invariant_per_axis(per_axis, limit, d), d) } else { total as u128 };
        crate::limits::table_cells(cells, limit)?;
    }
    let sim = simulator_for(model)?;
    let ens = match &opts.plausible {
        Some(b) => safespec_compiler::ensemble::Ensemble::new(sim.as_ref(), model, b.clone()).map_err(Error::eval)?,
        None => plausible(sim.as_ref(), model, opts.observations.as_deref())?.0,
    };
    if let Some(obs) = &opts.observations {
        data.push(file_ref(OBSERVATIONS_ROLE, obs)?.0);
    }
    if let Some(obs) = &opts.observations_data {
        data.push(DataRef { role: OBSERVATIONS_ROLE.into(), file: obs.file.clone(), sha256: sha256_hex(&obs.bytes) });
    }
    let vars = build::variables(model);
    let params = VarNames::of(model).params;
    let plausible = build::ranges(&params, &ens.bounds);
    let loaded = match (&opts.classifier_model, &opts.classifier) {
        (Some(f), _) => Some(("the learned model".to_string(), Svm::from_file(f.clone()).map_err(Error::eval)?)),
        (None, Some(path)) => {
            let (r, text) = file_ref("classifier", path)?;
            data.push(r);
            Some((path.clone(), Svm::from_json(&text).map_err(|e| Error::input(format!("{path}: {e}")))?))
        }
        (None, None) => None,
    };
    let (safety, what) = match loaded {
        Some((path, svm)) => {
            let want: Vec<&str> = vars.states.iter().chain(&vars.actions).map(|r| r.name.as_str()).collect();
            let got: Vec<&str> = svm.file().features.iter().map(String::as_str).collect();
            if want != got {
                return Err(Error::input(format!(
                    "{path}: the classifier's features are ({}), the spec's state and action variables are ({})",
                    got.join(", "),
                    want.join(", ")
                )));
            }
            (
                Safety::Classifier { model: Box::new(svm.file().clone()) },
                format!("NP-SVM classifier with {} centres", svm.file().centres.len()),
            )
        }
        None if invariant => {
            let settings = TableSettings { cells: opts.cells, ..TableSettings::default() };
            let limit = if opts.max_cells == 0 { crate::limits::DEFAULT_MAX_TABLE_CELLS } else { opts.max_cells };
            let per_axis = invariant_per_axis(build::table_shape(&settings, model.states.len()).0, limit, model.states.len()) as usize;
            let isettings =
                InvarianceSettings { cells_per_axis: Some(per_axis), refinements: INVARIANT_REFINEMENTS, ..InvarianceSettings::default() };
            let isim = sim.interval().ok_or_else(|| {
                Error::input(format!(
                    "{file}: `--invariant` needs expression dynamics (interval evaluation); this spec's simulator has none"
                ))
            })?;
            let (kernel, rechecked) = crate::invariance::kernel(file, model, isim, &ens.bounds, &isettings)?;
            if kernel.stats.invariant_cells == 0 {
                return Ok(Err(kernel.stats.cells_per_axis.clone()));
            }
            let table = kernel.action_table(isim).map_err(|e| Error::input(format!("{file}: {e}")))?;
            let what = format!(
                "sound invariant action table, {} elements ({} in the set, {:.1} % of the state box; closure re-proved for {rechecked}), proven for the whole plausible box",
                table.elements.len(),
                table.elements.iter().filter(|c| !c.is_empty()).count(),
                100.0 * kernel.stats.invariant_fraction
            );
            (Safety::Invariant(table), what)
        }
        None => {
            let settings = TableSettings { cells: opts.cells, ..TableSettings::default() };
            let table = build::action_table(&ens, &vars, &settings).map_err(|e| Error::input(format!("{file}: {e}")))?;
            let nonempty = table.cells.iter().filter(|c| !c.is_empty()).count();
            let what = format!(
                "sound one-step action table, {} cells ({} with a safe action), verdict {}",
                table.cells.len(),
                nonempty,
                table.verdict
            );
            (Safety::Table(table), what)
        }
    };
    Ok(Ok((empty(vars, safety, plausible), format!("{what}; plausible {}", box_text(&params, &ens.bounds)))))
}

/// Refinement levels of an invariant table: the coarse grid is compile's one-step grid
/// (`--cells`), refined once near the set's boundary.
pub const INVARIANT_REFINEMENTS: usize = 1;

/// Coarse cells per axis of an invariant table: compile's one-step count, lowered (never below
/// one cell) so that the refined grid's cells fit `limit`, since the refinement doubles every
/// axis.
fn invariant_per_axis(per_axis: u32, limit: usize, d: usize) -> u32 {
    // Start at the d-th root of the limit (no walk down from a huge `--cells`), then correct
    // the float estimate by exact counts.
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss,
        reason = "a positive root, clamped to u32"
    )]
    let root = ((limit as f64).powf(1.0 / d.max(1) as f64) / f64::from(1u32 << INVARIANT_REFINEMENTS))
        .floor()
        .clamp(1.0, f64::from(u32::MAX)) as u32;
    let mut per = per_axis.clamp(1, root.saturating_add(1));
    while per > 1 && invariant_cells(per, d) > limit as u128 {
        per -= 1;
    }
    per
}

/// Interval cells of the finest grid of an invariant table with `per_axis` coarse cells on each
/// of `d` axes (faces not counted), saturating.
fn invariant_cells(per_axis: u32, d: usize) -> u128 {
    let fine = u128::from(per_axis) << INVARIANT_REFINEMENTS;
    (0..d).fold(1u128, |acc, _| acc.saturating_mul(fine))
}

/// The discrete artifact: the shield the spec asks for (its `kind`, else the recommended
/// one) with the bound it was chosen for, or `Err((bound, reason))` when none meets the bound
/// or the shield fails one of the shield block's `require` properties.
type Discrete = std::result::Result<(Artifact, String, ShieldBound), (ShieldBound, String)>;

/// The robust shield of a parametric discrete spec over the plausible box (`opts.plausible`,
/// else the box the observations prune the declared one to at
/// [`crate::robust::prune::DEFAULT_CONFIDENCE`], else the declared box), the box and the mode
/// recorded ([`crate::robust::artifact`]), the observations in the provenance.
fn robust_discrete(spec: &Spec, opts: &Options, data: &mut Vec<DataRef>) -> Result<Discrete> {
    use crate::robust::artifact as ra;
    use crate::robust::prune;
    ra::refuse_unsupported(spec, opts.policy_file.is_some())?;
    let declared = safespec_compiler::mdp::interval::declared_box(&spec.model);
    let observed = match (&opts.observations_data, &opts.observations) {
        (Some(o), _) => Some((o.file.clone(), String::from_utf8_lossy(&o.bytes).into_owned())),
        (None, Some(path)) => Some((path.clone(), crate::io::read_text(path)?)),
        (None, None) => None,
    };
    let bx: Vec<_> = match (&opts.plausible, &observed) {
        (Some(b), _) => declared
            .iter()
            .zip(b)
            .map(|(d, i)| safespec_compiler::mdp::interval::ParamRange { name: d.name.clone(), lo: i.lo, hi: i.hi })
            .collect(),
        (None, Some((file, text))) => prune::prune_text(spec, file, text, prune::DEFAULT_CONFIDENCE)?.pruned,
        (None, None) => declared,
    };
    if let Some((file, text)) = &observed {
        data.push(DataRef { role: OBSERVATIONS_ROLE.into(), file: file.clone(), sha256: sha256_hex(text.as_bytes()) });
    }
    Ok(ra::shield(spec, &bx, opts.bound)?.map(|(shield, summary, b)| {
        let mut vars = build::variables(&spec.model);
        vars.actions.clear();
        (empty(vars, Safety::Shield(shield), ra::box_ranges(&bx)), summary, b)
    }))
}

fn discrete(spec: &Spec, bound: Option<f64>, policy_file: Option<&str>, data: &mut Vec<DataRef>) -> Result<Discrete> {
    let opts = SolveOptions::default();
    let a = Analysis::new(spec, bound, &opts)?;
    let b = a.shield_bound();
    let Some(best) = a.recommended() else {
        let kind = crate::shield::kind_name(a.kind);
        return Ok(Err((b, format!("no shield of kind `{kind}` meets Pmax(F unsafe) <= {}", b.describe()))));
    };
    // The shield block's `require`: each must provably hold under the shield.
    let required = crate::shield::required_names(spec);
    if !required.is_empty() {
        let props: Vec<_> = crate::shield::deployed_properties(spec, &a.mdp)?.into_iter().filter(|p| required.contains(&p.name)).collect();
        let (d, _) = crate::shield::deployed_model(spec, &a.mdp, &best.allowed, None)?;
        for r in crate::shield::check_deployed(spec, &d, &props, &opts) {
            if r.holds != Some(true) {
                let value = r.quantity.as_ref().map_or_else(|| r.note.clone().unwrap_or_default(), crate::text::quantity);
                let verdict = if r.holds == Some(false) { "fails" } else { "is not proven" };
                return Ok(Err((
                    b,
                    format!(
                        "the shield `{}` meets the bound {} but its requirement `{}: {}` {verdict} under it ({value})",
                        best.name,
                        b.describe(),
                        r.name,
                        r.formula
                    ),
                )));
            }
        }
    }
    let mut shield = build::shield_table(&a.mdp, &best.allowed, &best.name, b.value, best.worst_pmax_unsafe.upper);
    shield.bound_source = Some(b.source.as_str().to_string());
    let mut summary = format!(
        "shield `{}` over {} states (worst Pmax(F unsafe) ≤ {} ≤ bound {})",
        shield.name,
        shield.states.len(),
        crate::text::numbers(&[(shield.worst_pmax_unsafe, crate::text::Round::Up)], &[b.value]).concat(),
        b.describe()
    );
    if let Some(path) = policy_file {
        let (r, text) = file_ref("policy", path)?;
        data.push(r);
        let (table, _) = safespec_verifier::policy::parse(&text, &a.mdp).map_err(|e| Error::input(format!("{path}: {e}")))?;
        // Allowed by the shield (else E0600), and the chain shield + policy induces meets the bound.
        let (induced, _) = crate::shield::deployed_model(spec, &a.mdp, &best.allowed, Some((path, &table)))?;
        let rep = safespec_verifier::policy::check_induced(&induced, 0, &a.unsafe_set, b.value, &opts);
        if rep.holds != Some(true) {
            return Ok(Err((
                b,
                format!(
                    "the policy {path} under the shield `{}` does not provably meet Pmax(F unsafe) <= {} (worst case {})",
                    best.name,
                    b.describe(),
                    crate::text::quantity(&rep.pmax_unsafe)
                ),
            )));
        }
        let p = table_policy(&a.mdp, &table, &shield.actions);
        summary.push_str(&format!(
            "; policy {path} on {} states (under shield + policy: Pmax(F unsafe) ≤ {:.6})",
            p.rows.len(),
            rep.pmax_unsafe.upper
        ));
        shield.policy = Some(p);
    }
    let mut vars = build::variables(&spec.model);
    vars.actions.clear();
    Ok(Ok((empty(vars, Safety::Shield(shield), Vec::new()), summary, b)))
}

/// A verifier policy table as the artifact's [`TablePolicy`]: per decided state its values,
/// the action indices into `labels` (sorted) and their probabilities.
fn table_policy(m: &safespec_compiler::mdp::Mdp, table: &PolicyTable, labels: &[String]) -> TablePolicy {
    let index = |a: &str| labels.iter().position(|l| l == a).and_then(|i| u32::try_from(i).ok());
    let mut rows: Vec<PolicyRow> = table
        .entries
        .iter()
        .map(|(s, choice)| {
            let mut weights: Vec<(u32, f64)> = match choice {
                Choice::Action(a) => index(a).map(|i| (i, 1.0)).into_iter().collect(),
                Choice::Dist(d) => d.iter().filter(|(_, w)| *w > 0.0).filter_map(|(a, w)| index(a).map(|i| (i, *w))).collect(),
            };
            weights.sort_by_key(|(i, _)| *i);
            PolicyRow {
                state: m.values(*s),
                actions: weights.iter().map(|(i, _)| *i).collect(),
                probabilities: weights.iter().map(|(_, w)| *w).collect(),
            }
        })
        .collect();
    rows.sort_by(|a, b| a.state.cmp(&b.state));
    TablePolicy { rows }
}

/// The policy parameters: from `--policy` (every θ named, nothing else) or the spec's initial θ.
fn policy(file: &str, model: &Model, opts: &Options, data: &mut Vec<DataRef>) -> Result<Option<Policy>> {
    let Some(PolicyDecl::Expr { theta, .. }) = &model.policy else {
        return match &opts.policy_file {
            Some(_) => Err(Error::input(format!("{file}: the spec declares no parametric policy for `--policy`"))),
            None => Ok(None),
        };
    };
    let theta_names: Vec<String> = theta.iter().map(|(n, _)| n.clone()).collect();
    let mut values: Vec<f64> = theta.iter().map(|(_, v)| *v).collect();
    if let Some(path) = &opts.policy_file {
        let (r, text) = file_ref("policy", path)?;
        data.push(r);
        values = policy_values(path, &text, &theta_names)?;
    }
    if let Some(t) = &opts.theta {
        if t.len() != theta_names.len() {
            return Err(Error::input(format!("{file}: {} policy parameters given, the spec has {}", t.len(), theta_names.len())));
        }
        values.clone_from(t);
    }
    Ok(Some(Policy { theta_names, theta: values }))
}

/// Read `{"theta": {"name": value, ...}}` naming exactly the spec's θ.
pub fn policy_values(path: &str, text: &str, names: &[String]) -> Result<Vec<f64>> {
    let v: Value = serde_json::from_str(text).map_err(|e| Error::input(format!("{path}:{}:{}: not JSON: {e}", e.line(), e.column())))?;
    let Some(obj) = v.get("theta").and_then(Value::as_object) else {
        return Err(Error::input(format!("{path}: expected an object `{{\"theta\": {{\"name\": value, ...}}}}`")));
    };
    if let Some(extra) = obj.keys().find(|k| !names.contains(k)) {
        return Err(Error::input(format!("{path}: `{extra}` is not a policy parameter of the spec (θ: {})", names.join(", "))));
    }
    names
        .iter()
        .map(|n| match obj.get(n).and_then(Value::as_f64) {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(Error::input(format!("{path}: policy parameter `{n}` is missing or not a finite number"))),
        })
        .collect()
}
