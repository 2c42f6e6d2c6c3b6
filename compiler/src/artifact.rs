//! The compiler's side of artifacts: the pieces of a [`safespec_runtime::artifact::Artifact`]
//! derived from a checked model — variable ranges, the spec reference, the sound action table
//! and the discrete shield table. The CLI assembles them; the runtime reads them back.

use crate::ensemble::actions::{covered_by_at_least, proven_safe_intervals_over, ActionSettings};
use crate::ensemble::Ensemble;
use crate::expr::Interval;
use crate::mdp::Mdp;
use rayon::prelude::*;
use safespec_lang::model::{Action, Domain, Model, Verdict};
use safespec_runtime::artifact::{sha256_hex, ActionTable, Range, Shield, ShieldRow, SpecRef, Variables};
use safespec_runtime::query::cell_bounds;

/// Why an artifact piece cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompileError {
    /// The action table needs an interval simulator and exactly one action variable.
    #[error("{0}")]
    NoTable(String),
    /// A setting is out of range.
    #[error("{0}")]
    Setting(String),
}

/// How the action table is cut and proven.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableSettings {
    /// Cells per state axis (one state variable), default 256.
    pub cells: u32,
    /// At most this many cells in all (several state variables share it), default 16 384.
    pub max_cells: usize,
    /// Per-cell interval proof settings (default: relative tolerance 1e-6, 20 000 evaluations).
    pub actions: ActionSettings,
}

impl Default for TableSettings {
    fn default() -> Self {
        TableSettings {
            cells: 256,
            max_cells: 16_384,
            actions: ActionSettings { rel_tolerance: 1e-6, max_evaluations: 20_000, ..ActionSettings::default() },
        }
    }
}

/// The reference to the spec: name, kind and the SHA-256 of its canonical (formatted) text, so
/// that reformatting does not invalidate an artifact but any change of content does.
pub fn spec_ref(model: &Model, src: &str) -> SpecRef {
    let canonical = safespec_lang::format_source(src).unwrap_or_else(|_| src.to_string());
    let kind = if model.kind == safespec_lang::model::ModelKind::Discrete { "discrete" } else { "continuous" };
    SpecRef { name: model.name.clone(), kind: kind.into(), canonical_sha256: sha256_hex(canonical.as_bytes()) }
}

/// Declared ranges of the state variables (integers and enums by their index range) and of the
/// continuous action variables.
pub fn variables(model: &Model) -> Variables {
    #[expect(clippy::cast_precision_loss, reason = "declared integer bounds are small")]
    let states = model
        .states
        .iter()
        .map(|s| {
            let (lo, hi) = match &s.domain {
                Domain::Real { lo, hi } => (*lo, *hi),
                Domain::Int { lo, hi } => (*lo as f64, *hi as f64),
                Domain::Bool => (0.0, 1.0),
                Domain::Enum(i) => (0.0, model.enums.get(*i).map_or(0.0, |e| e.variants.len().saturating_sub(1) as f64)),
            };
            Range { name: s.name.clone(), lo, hi }
        })
        .collect();
    let actions = model
        .actions
        .iter()
        .filter_map(|a| match a {
            Action::Var { name, lo, hi, .. } => Some(Range { name: name.clone(), lo: *lo, hi: *hi }),
            Action::Label { .. } => None,
        })
        .collect();
    Variables { states, actions }
}

/// A box as named ranges.
pub fn ranges(names: &[String], b: &[Interval]) -> Vec<Range> {
    names.iter().zip(b).map(|(n, i)| Range { name: n.clone(), lo: i.lo, hi: i.hi }).collect()
}

/// The sound safe-action table of a continuous spec with one action variable: every cell's
/// intervals are proven by interval arithmetic for the whole closed cell and, under the `all`
/// and `sound` verdicts, for the whole plausible box (under `fraction`, for enough instances).
pub fn action_table(ens: &Ensemble<'_>, vars: &Variables, settings: &TableSettings) -> Result<ActionTable, CompileError> {
    let isim = ens.sim.interval().ok_or_else(|| {
        CompileError::NoTable("this simulator has no interval form (physics scene): give the artifact a classifier (`--classifier`)".into())
    })?;
    let [action] = vars.actions.as_slice() else {
        return Err(CompileError::NoTable(format!(
            "an action table needs exactly one action variable (the spec has {}): give the artifact a classifier (`--classifier`)",
            vars.actions.len()
        )));
    };
    if settings.cells == 0 || settings.max_cells == 0 {
        return Err(CompileError::Setting("the table needs at least one cell".into()));
    }
    let d = vars.states.len();
    let (per_axis, total) = table_shape(settings, d);
    let cells_per_axis = vec![per_axis; d];
    if total > settings.max_cells.max(settings.cells as usize) {
        return Err(CompileError::Setting(format!("{total} cells exceed the limit of {}", settings.max_cells)));
    }
    let range = Interval::new(action.lo, action.hi);
    let over_box = !matches!(ens.verdict, Verdict::Fraction(_));
    let cells: Vec<Vec<[f64; 2]>> = (0..total)
        .into_par_iter()
        .map(|idx| {
            let cell = cell_box(vars, per_axis, idx);
            let iv = if over_box {
                proven_safe_intervals_over(isim, &cell, range, &ens.bounds, settings.actions)
            } else {
                let sets: Vec<Vec<Interval>> = ens
                    .instances
                    .iter()
                    .map(|p| {
                        let b: Vec<Interval> = p.iter().map(|v| Interval::point(*v)).collect();
                        proven_safe_intervals_over(isim, &cell, range, &b, settings.actions)
                    })
                    .collect();
                let n = sets.len();
                let Verdict::Fraction(f) = ens.verdict else { return Vec::new() };
                #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small counts")]
                let k = ((f * n as f64 - 1e-9).ceil().max(1.0) as usize).min(n);
                if n == 0 {
                    Vec::new()
                } else {
                    covered_by_at_least(&sets, k)
                }
            };
            iv.iter().map(|i| [i.lo, i.hi]).collect()
        })
        .collect();
    let verdict = match ens.verdict {
        Verdict::All => "all".to_string(),
        Verdict::Sound => "sound".to_string(),
        Verdict::Fraction(f) => format!("fraction >= {f}"),
    };
    Ok(ActionTable { verdict, over_box, cells_per_axis, cells })
}

/// The cells per axis and in all (saturating) of the table [`action_table`] cuts for `d` state
/// variables, computed before anything is allocated (callers check it against their limit):
/// `cells` on one axis; with several, `cells` per axis capped so that they share `max_cells`.
pub fn table_shape(settings: &TableSettings, d: usize) -> (u32, usize) {
    let per_axis = if d <= 1 {
        settings.cells
    } else {
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small positive counts")]
        let per = (settings.max_cells as f64).powf(1.0 / d as f64).floor() as u32;
        per.clamp(1, settings.cells)
    };
    let total = (0..d).try_fold(1usize, |acc, _| acc.checked_mul(per_axis as usize)).unwrap_or(usize::MAX);
    (per_axis, total)
}

/// The closed state box of cell `idx` (row-major, first variable slowest).
pub fn cell_box(vars: &Variables, per_axis: u32, idx: usize) -> Vec<Interval> {
    let mut rest = idx;
    let mut out = vec![Interval::point(0.0); vars.states.len()];
    for (r, slot) in vars.states.iter().zip(out.iter_mut()).rev() {
        let k = rest % per_axis as usize;
        rest /= per_axis as usize;
        let (a, b) = cell_bounds(r.lo, r.hi, per_axis, u32::try_from(k).unwrap_or(0));
        *slot = Interval::new(a, b);
    }
    out
}

/// The shield table of a discrete MDP: for every reachable state, the action labels the robot
/// may pick. A label is allowed only when **every** choice carrying it is allowed (`allowed[c]`),
/// since the runtime cannot tell same-labelled choices apart. A state whose choices are all
/// blocked keeps them all, as [`Mdp::restrict`] does, so the table matches the verified model.
pub fn shield_table(mdp: &Mdp, allowed: &[bool], name: &str, bound: f64, worst_pmax_unsafe: f64) -> Shield {
    let ok = |c: usize| allowed.get(c).copied().unwrap_or(false);
    let mut rows: Vec<ShieldRow> = (0..mdp.num_states())
        .map(|s| {
            let choices = mdp.choices(s);
            let stranded = !choices.clone().any(ok);
            // Deadlock self-loops carry no label (`NO_ACTION`): nothing to allow there.
            let label = |c: usize| mdp.choice_action.get(c).copied().filter(|a| (*a as usize) < mdp.actions.len());
            let mut acts: Vec<u32> = choices
                .clone()
                .filter_map(label)
                .filter(|a| stranded || choices.clone().filter(|c| label(*c) == Some(*a)).all(ok))
                .collect();
            acts.sort_unstable();
            acts.dedup();
            ShieldRow { state: mdp.values(s), allowed: acts }
        })
        .collect();
    rows.sort_by(|a, b| a.state.cmp(&b.state));
    Shield {
        name: name.into(),
        bound,
        bound_source: None,
        worst_pmax_unsafe,
        actions: mdp.actions.clone(),
        states: rows,
        policy: None,
        robust: None,
    }
}

/// The choices a shield table allows in `mdp`: a choice is kept when its state has a row and
/// the row allows its label. This is the model `verify --artifact` re-checks.
pub fn shield_choices(mdp: &Mdp, shield: &Shield) -> Vec<bool> {
    let rows: std::collections::HashMap<&[i64], &[u32]> =
        shield.states.iter().map(|r| (r.state.as_slice(), r.allowed.as_slice())).collect();
    let mut keep = vec![false; mdp.num_choices()];
    for s in 0..mdp.num_states() {
        let values = mdp.values(s);
        let Some(row) = rows.get(values.as_slice()) else { continue };
        for c in mdp.choices(s) {
            let lab = mdp.choice_action.get(c).and_then(|a| mdp.actions.get(*a as usize));
            let idx = lab.and_then(|l| shield.actions.iter().position(|x| x == l)).and_then(|i| u32::try_from(i).ok());
            if let (Some(k), Some(i)) = (keep.get_mut(c), idx) {
                *k = row.contains(&i);
            }
        }
    }
    keep
}
