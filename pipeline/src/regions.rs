//! Declared class regions (`safe NAME: pred`, `critical NAME: pred`) checked against the
//! derived classes: every state of a `safe` region must be derived safe (so no derived-unsafe
//! state lies in it), every state of a `critical` region derived critical or unsafe.
//!
//! A violated region is a property violation with a witness: the first violating state (in
//! state order), its derived class, and the action and successor that make it so. Membership
//! and the witness step are replayed by the reference evaluator ([`safespec_lang::eval`]) on
//! the spec's own guarded commands, independently of the compiled MDP.
//!
//! Discrete specs are judged on the reachable states (the states the model has); a region's
//! states that are not reachable from the initial states are not in the model and are not
//! counted.
//!
//! Continuous specs are judged on the invariance grid ([`crate::invariance::classes`]), whose
//! classes are proofs for every plausible parameter in one direction only: a `safe` cell is
//! proven safe, the others are merely not proven safe. So a `safe` region holds only when
//! every grid cell that may meet it (interval arithmetic over the cell) is proven safe; it is
//! violated when a point of it satisfies an unsafe predicate (the reference evaluator says
//! so), and otherwise unknown — never "holds" unproven. A `critical` region is violated when a
//! point of it lies in a proven-safe cell, holds when no cell that may meet it is proven safe,
//! and is unknown when such a cell only may meet it.

use crate::error::{Error, Result};
use crate::spec::Spec;
use safespec_compiler::expr::interval::{self as ival, IVal, IntervalEnv};
use safespec_compiler::expr::{Interval, StateRef};
use safespec_compiler::invariance::Kernel;
use safespec_compiler::mdp::{Mdp, VarKind};
use safespec_lang::ast::RegionClass;
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Domain, Expr, Model, Region, Value};
use safespec_verifier::classes::{Class, Classification};
use serde::Serialize;
use std::collections::BTreeMap;

/// Tolerance when a replayed probability is compared with the MDP's.
const REPLAY_TOLERANCE: f64 = 1e-9;

/// One declared region, judged.
#[derive(Debug, Clone, Serialize)]
pub struct RegionCheck {
    /// The region's name.
    pub name: String,
    /// The class it claims (`safe` or `critical`).
    pub declared: RegionClass,
    /// Holds (`true`), violated (`false`) or undecided (`null`, never "holds").
    pub holds: Option<bool>,
    /// States (discrete) or grid cells (continuous) of the model in the region.
    pub states: usize,
    /// Of them, those whose derived class agrees with the claim.
    pub agreeing: usize,
    /// The first state that disagrees, when the claim is violated (or undecided).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub witness: Option<RegionWitness>,
    /// How it was decided.
    pub note: String,
}

/// A state of a region whose derived class contradicts the claim.
#[derive(Debug, Clone, Serialize)]
pub struct RegionWitness {
    /// The state.
    pub state: BTreeMap<String, serde_json::Value>,
    /// Its derived class.
    pub derived: Class,
    /// Why it has that class, in words.
    pub reason: String,
    /// The action that makes it so, if one does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action: Option<String>,
    /// The successor that makes it so, if one does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub successor: Option<BTreeMap<String, serde_json::Value>>,
    /// The successor's derived class.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub successor_class: Option<Class>,
    /// The probability that matters: of entering unsafe-class states by the action (critical,
    /// safe), or of reaching the successor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub probability: Option<f64>,
    /// Whether the reference evaluator reproduced the witness on the spec (region membership,
    /// the action's guard and the successor's probability; or the unsafe predicate).
    pub replayed: bool,
}

/// Whether a derived class satisfies a claim.
pub fn agrees(declared: RegionClass, derived: Class) -> bool {
    match declared {
        RegionClass::Safe => derived == Class::Safe,
        RegionClass::Critical => derived != Class::Safe,
    }
}

/// All hold (`Some(true)`), one is violated (`Some(false)`), else undecided; `Some(true)` for
/// no regions.
pub fn overall(checks: &[RegionCheck]) -> Option<bool> {
    if checks.iter().any(|c| c.holds == Some(false)) {
        Some(false)
    } else if checks.iter().all(|c| c.holds == Some(true)) {
        Some(true)
    } else {
        None
    }
}

/// The model's stored values of MDP state `s` as checked-model values (by variable name).
fn state_values(model: &Model, m: &Mdp, s: usize) -> Vec<Value> {
    let raw = m.values(s);
    model
        .states
        .iter()
        .map(|var| {
            let i = m.layout.vars.iter().position(|v| v.name == var.name);
            let v = i.and_then(|i| raw.get(i)).copied().unwrap_or(0);
            match (&var.domain, i.and_then(|i| m.layout.vars.get(i)).map(|v| &v.kind)) {
                (Domain::Bool, _) | (_, Some(VarKind::Bool)) => Value::Bool(v != 0),
                (Domain::Enum(e), _) => Value::Enum(*e, usize::try_from(v).unwrap_or(usize::MAX)),
                _ => Value::Int(v),
            }
        })
        .collect()
}

/// Whether `e` holds in `state`; an evaluation error is located in the spec.
fn holds_at(spec: &Spec, what: &str, e: &Expr, state: &[Value]) -> Result<bool> {
    match eval(e, &Env { state, ..Env::default() }) {
        Ok(Value::Bool(b)) => Ok(b),
        Ok(_) => Err(Error::input(format!("{}: {what} is not a predicate", spec.file))),
        Err(err) => {
            let (line, col) = spec.line_col(err.span.start);
            Err(Error::input(format!("{}:{line}:{col}: evaluating {what}: {err}", spec.file)))
        }
    }
}

/// Check every declared region of a discrete spec against the classification `c` of its MDP
/// `m`.
pub fn check_discrete(spec: &Spec, m: &Mdp, c: &Classification) -> Result<Vec<RegionCheck>> {
    let model = &spec.model;
    if model.regions.is_empty() {
        return Ok(Vec::new());
    }
    let values: Vec<Vec<Value>> = (0..m.num_states()).map(|s| state_values(model, m, s)).collect();
    let mut out = Vec::new();
    for r in &model.regions {
        let what = format!("the declared {} region `{}`", r.class.keyword(), r.name);
        let (mut states, mut agreeing, mut first_bad) = (0usize, 0usize, None);
        for (s, vals) in values.iter().enumerate() {
            if !holds_at(spec, &what, &r.expr, vals)? {
                continue;
            }
            states += 1;
            let k = c.classes.get(s).copied().unwrap_or(Class::Unsafe);
            if agrees(r.class, k) {
                agreeing += 1;
            } else if first_bad.is_none() {
                first_bad = Some(s);
            }
        }
        let witness = match first_bad {
            Some(s) => Some(witness(spec, m, c, &values, r, s)?),
            None => None,
        };
        let claim = match r.class {
            RegionClass::Safe => "derived safe",
            RegionClass::Critical => "derived critical or unsafe",
        };
        let note = if states == 0 {
            "no reachable state is in the region (holds vacuously)".to_string()
        } else if witness.is_none() {
            format!("all {states} reachable state(s) of the region are {claim}")
        } else {
            format!("{agreeing} of {states} reachable state(s) of the region are {claim}")
        };
        out.push(RegionCheck { name: r.name.clone(), declared: r.class, holds: Some(witness.is_none()), states, agreeing, witness, note });
    }
    Ok(out)
}

/// Whether `e` may be true (`.0`) and may be false (`.1`) somewhere in `cell`; both when
/// interval evaluation cannot decide.
pub(crate) fn may(e: &Expr, cell: &[Interval]) -> (bool, bool) {
    let env = IntervalEnv { state: cell, ..IntervalEnv::default() };
    match ival::eval(e, &env, StateRef::Current) {
        Ok(IVal::Bool(b)) => (b.may_true, b.may_false),
        _ => (true, true),
    }
}

/// The class a continuous cell letter stands for.
fn cell_class(letter: char) -> Class {
    match letter {
        's' => Class::Safe,
        'c' => Class::Critical,
        _ => Class::Unsafe,
    }
}

/// Check every declared region of a continuous spec against the invariance kernel `k` (see
/// the module doc for what holds, fails and stays unknown).
pub fn check_continuous(spec: &Spec, k: &Kernel) -> Result<Vec<RegionCheck>> {
    let model = &spec.model;
    if model.regions.is_empty() {
        return Ok(Vec::new());
    }
    let g = &k.grid;
    let cells: Vec<(usize, Vec<Interval>)> = g.cell_indices().into_iter().map(|i| (i, g.cell_box(&g.coords(i)))).collect();
    let point_of = |b: &[Interval]| -> Vec<Value> { b.iter().map(|iv| Value::Real(iv.mid())).collect() };
    let show = |p: &[Value]| -> BTreeMap<String, serde_json::Value> {
        model.states.iter().zip(p).map(|(s, v)| (s.name.clone(), serde_json::Value::from(v.as_f64().unwrap_or(f64::NAN)))).collect()
    };
    let mut out = Vec::new();
    for r in &model.regions {
        let what = format!("the declared {} region `{}`", r.class.keyword(), r.name);
        let (mut states, mut agreeing) = (0usize, 0usize);
        let (mut violation, mut doubt): (Option<RegionWitness>, Option<RegionWitness>) = (None, None);
        for (i, cell) in &cells {
            let (may_true, may_false) = may(&r.expr, cell);
            if !may_true {
                continue;
            }
            states += 1;
            let derived = cell_class(crate::invariance::letter(k, *i));
            if agrees(r.class, derived) {
                agreeing += 1;
                continue;
            }
            let mid = point_of(cell);
            let mid_in = holds_at(spec, &what, &r.expr, &mid)?;
            let witness = |reason: String, replayed: bool| RegionWitness {
                state: show(&mid),
                derived,
                reason,
                action: None,
                successor: None,
                successor_class: None,
                probability: None,
                replayed,
            };
            let cell_text = cell.iter().map(|iv| format!("[{}, {}]", iv.lo, iv.hi)).collect::<Vec<_>>().join(" × ");
            match r.class {
                RegionClass::Safe => {
                    let mut labelled = None;
                    if mid_in {
                        for u in model.unsafe_preds.iter().filter(|u| !u.expr.mentions_param()) {
                            if holds_at(spec, "an unsafe predicate", &u.expr, &mid)? {
                                labelled = Some(u.name.clone());
                                break;
                            }
                        }
                    }
                    match labelled {
                        Some(name) if violation.is_none() => {
                            violation = Some(witness(format!("it satisfies the unsafe predicate `{name}`"), true));
                        }
                        // The first undecided cell, preferring one whose centre is in the region.
                        _ if doubt.as_ref().is_none_or(|d| !d.replayed && mid_in) => {
                            let reason = format!(
                                "its grid cell {cell_text} is not proven safe (derived {}); the point is the cell's centre{}",
                                class_word(derived),
                                if mid_in { "" } else { ", outside the region" }
                            );
                            doubt = Some(witness(reason, mid_in));
                        }
                        _ => {}
                    }
                }
                RegionClass::Critical => {
                    if (mid_in || !may_false) && violation.is_none() {
                        let reason = format!("its grid cell {cell_text} is proven safe: every action keeps it in the invariant set for every plausible parameter");
                        violation = Some(witness(reason, mid_in));
                    } else if doubt.is_none() {
                        let reason = format!("its grid cell {cell_text} is proven safe and may meet the region (its centre does not)");
                        doubt = Some(witness(reason, false));
                    }
                }
            }
        }
        let claim = match r.class {
            RegionClass::Safe => "proven safe",
            RegionClass::Critical => "derived critical or unsafe (not proven safe)",
        };
        let (holds, witness) = match (violation, doubt) {
            (Some(w), _) => (Some(false), Some(w)),
            (None, Some(w)) => (None, Some(w)),
            (None, None) => (Some(true), None),
        };
        let note = match holds {
            _ if states == 0 => "no grid cell meets the region (holds vacuously)".to_string(),
            Some(true) => format!("all {states} grid cell(s) meeting the region are {claim}"),
            Some(false) => format!("{agreeing} of {states} grid cell(s) meeting the region are {claim}"),
            None => format!("unknown: {agreeing} of {states} grid cell(s) meeting the region are {claim}, the rest undecided"),
        };
        out.push(RegionCheck { name: r.name.clone(), declared: r.class, holds, states, agreeing, witness, note });
    }
    Ok(out)
}

/// The state of MDP state `s` as JSON.
fn shown(m: &Mdp, s: usize) -> BTreeMap<String, serde_json::Value> {
    crate::discrete::state_map(m, s)
}

/// Why `s` has its class, with the action and successor that make it so, replayed.
fn witness(spec: &Spec, m: &Mdp, c: &Classification, values: &[Vec<Value>], r: &Region, s: usize) -> Result<RegionWitness> {
    let model = &spec.model;
    let delta = model.delta;
    let class_of = |t: usize| c.classes.get(t).copied().unwrap_or(Class::Unsafe);
    let vals = values.get(s).cloned().unwrap_or_default();
    let in_region = holds_at(spec, "the region", &r.expr, &vals)?;
    let derived = class_of(s);
    // `+ 0.0` turns the empty sum's `-0` into `0`.
    let risk = |ch: usize| c.one_step_risk.get(ch).copied().unwrap_or(1.0) + 0.0;
    // The choice with the largest one-step risk (first on ties).
    let riskiest = m.choices(s).fold(None, |best: Option<usize>, ch| match best {
        Some(b) if risk(b) >= risk(ch) => Some(b),
        _ => Some(ch),
    });
    let mut w = RegionWitness {
        state: shown(m, s),
        derived,
        reason: String::new(),
        action: None,
        successor: None,
        successor_class: None,
        probability: None,
        replayed: false,
    };
    match derived {
        Class::Unsafe => {
            let mut labelled = None;
            for u in &model.unsafe_preds {
                if holds_at(spec, "an unsafe predicate", &u.expr, &vals)? {
                    labelled = Some(u.name.clone());
                    break;
                }
            }
            if let Some(name) = labelled {
                w.reason = format!("it satisfies the unsafe predicate `{name}`");
                w.replayed = in_region;
            } else {
                let pmin = c.pmin.upper.get(s).copied().unwrap_or(1.0);
                // Whatever the agent does, unsafe is near-certain: show the first action and
                // its successor most likely to end unsafe.
                let step = m.choices(s).next().and_then(|ch| {
                    let t = m.dist(ch).fold(None, |best: Option<(usize, f64)>, (t, p)| match best {
                        Some((b, _)) if c.pmin.upper.get(b) >= c.pmin.upper.get(t) => best,
                        _ => Some((t, p)),
                    })?;
                    Some((ch, t))
                });
                w.reason = format!("Pmin(F unsafe) = {pmin} >= 1 - delta whatever the agent does");
                w.replayed = in_region;
                if let Some((ch, (t, p))) = step {
                    w.action = Some(m.action_name(ch).to_string());
                    w.successor = Some(shown(m, t));
                    w.successor_class = Some(class_of(t));
                    w.probability = Some(p);
                    w.replayed = in_region && replay(spec, m, values, s, ch, t, p)?;
                }
            }
        }
        Class::Critical => {
            let Some(ch) = riskiest else { return Ok(w) };
            let p = risk(ch);
            let t = m.dist(ch).filter(|(t, _)| class_of(*t) == Class::Unsafe).fold(None, |best: Option<(usize, f64)>, (t, q)| match best {
                Some((_, bq)) if bq >= q => best,
                _ => Some((t, q)),
            });
            w.reason = format!("action `{}` enters unsafe-class states with probability {p} > delta = {delta}", m.action_name(ch));
            w.action = Some(m.action_name(ch).to_string());
            w.probability = Some(p);
            w.replayed = in_region;
            if let Some((t, q)) = t {
                w.successor = Some(shown(m, t));
                w.successor_class = Some(class_of(t));
                w.replayed = in_region && replay(spec, m, values, s, ch, t, q)?;
            }
        }
        Class::Safe => {
            w.replayed = in_region;
            match riskiest {
                Some(ch) => {
                    let p = risk(ch);
                    w.reason = format!(
                        "every action enters unsafe-class states with probability <= delta = {delta} (the largest: `{}`, {p})",
                        m.action_name(ch)
                    );
                    w.action = Some(m.action_name(ch).to_string());
                    w.probability = Some(p);
                }
                None => w.reason = "the state has no action".into(),
            }
        }
    }
    Ok(w)
}

/// Replay choice `ch` of state `s` with the reference evaluator: some guarded command of the
/// spec with the choice's action has a guard that holds in `s` and branches that reach `t` with
/// total probability `p` (within [`REPLAY_TOLERANCE`]); when no command is enabled in `s`, the
/// choice is the deadlock's self-loop. (The MDP does not record which command a choice came
/// from, so every command of the action is tried; products of imported models are not
/// replayed.)
fn replay(spec: &Spec, m: &Mdp, values: &[Vec<Value>], s: usize, ch: usize, t: usize, p: f64) -> Result<bool> {
    let model = &spec.model;
    let (Some(cur), Some(target)) = (values.get(s), values.get(t)) else { return Ok(false) };
    let env = Env { state: cur, ..Env::default() };
    let located = |e: safespec_lang::eval::EvalError| {
        let (line, col) = spec.line_col(e.span.start);
        Error::input(format!("{}:{line}:{col}: replaying a witness: {e}", spec.file))
    };
    let mut enabled = false;
    for cmd in &model.commands {
        if !holds_at(spec, "a guard", &cmd.guard, cur)? {
            continue;
        }
        enabled = true;
        let action = cmd.action.and_then(|a| model.actions.get(a)).map_or("", |a| a.name());
        if action != m.action_name(ch) {
            continue;
        }
        let mut total = 0.0;
        for b in &cmd.branches {
            let q = eval(&b.prob, &env).map_err(located)?.as_f64().unwrap_or(f64::NAN);
            let mut next = cur.clone();
            for (var, e) in &b.updates {
                let v = eval(e, &env).map_err(located)?;
                if let Some(slot) = next.get_mut(*var) {
                    *slot = v;
                }
            }
            if next == *target {
                total += q;
            }
        }
        if (total - p).abs() <= REPLAY_TOLERANCE {
            return Ok(true);
        }
    }
    // A deadlock's self-loop (only when no command at all is enabled and no product exists).
    Ok(!enabled && model.products.is_empty() && s == t && (p - 1.0).abs() <= REPLAY_TOLERANCE)
}

/// State grid points per axis when declared `safe` regions are sampled for the learner.
const KNOWN_SAFE_STATES_PER_AXIS: usize = 16;
/// Most states taken per region (evenly among those of the grid in it).
const KNOWN_SAFE_STATES: usize = 64;
/// Action grid points per axis paired with each state.
const KNOWN_SAFE_ACTIONS_PER_AXIS: usize = 5;

/// `n` evenly spaced values from `lo` to `hi` (the midpoint for `n = 1`).
fn even(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n <= 1 {
        return vec![0.5 * (lo + hi)];
    }
    #[expect(clippy::cast_precision_loss, reason = "grid sizes are small")]
    (0..n).map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64).collect()
}

/// Every combination of the axes' values (the first axis slowest).
fn product(axes: &[Vec<f64>]) -> Vec<Vec<f64>> {
    axes.iter().fold(vec![Vec::new()], |acc, vals| {
        acc.iter().flat_map(|p| vals.iter().map(move |v| p.iter().copied().chain(std::iter::once(*v)).collect())).collect()
    })
}

/// Known-safe learner points (state variables, then actions) from a continuous spec's
/// declared `safe` regions: the states of a grid over the state box that lie in a region (at
/// most `KNOWN_SAFE_STATES` per region, evenly chosen), each with every action of a grid over
/// the action box (a state derived safe is safe under every action). Deterministic.
pub fn known_safe_points(spec: &Spec) -> Result<Vec<Vec<f64>>> {
    let model = &spec.model;
    let state_axes: Vec<Vec<f64>> = model
        .states
        .iter()
        .map(|s| match s.domain {
            Domain::Real { lo, hi } => Ok(even(lo, hi, KNOWN_SAFE_STATES_PER_AXIS)),
            _ => Err(Error::input(format!("{}: declared regions feed the learner only in continuous specs", spec.file))),
        })
        .collect::<Result<_>>()?;
    let action_axes: Vec<Vec<f64>> = model
        .actions
        .iter()
        .filter_map(|a| match a {
            safespec_lang::model::Action::Var { lo, hi, .. } => Some(even(*lo, *hi, KNOWN_SAFE_ACTIONS_PER_AXIS)),
            safespec_lang::model::Action::Label { .. } => None,
        })
        .collect();
    let states = product(&state_axes);
    let actions = product(&action_axes);
    let mut out = Vec::new();
    for r in model.regions.iter().filter(|r| r.class == RegionClass::Safe) {
        let what = format!("the declared safe region `{}`", r.name);
        let mut inside = Vec::new();
        for s in &states {
            let vals: Vec<Value> = s.iter().map(|v| Value::Real(*v)).collect();
            if holds_at(spec, &what, &r.expr, &vals)? {
                inside.push(s.clone());
            }
        }
        let step = inside.len().div_ceil(KNOWN_SAFE_STATES).max(1);
        for s in inside.iter().step_by(step) {
            for a in &actions {
                let p: Vec<f64> = s.iter().chain(a).copied().collect();
                if !out.contains(&p) {
                    out.push(p);
                }
            }
        }
    }
    Ok(out)
}

/// A class's name as reported.
fn class_word(k: Class) -> &'static str {
    crate::discrete::class_name(k)
}

/// A state as `x=1, y=true`.
fn state_text(s: &BTreeMap<String, serde_json::Value>) -> String {
    s.iter()
        .map(|(k, v)| match v {
            serde_json::Value::String(t) => format!("{k}={t}"),
            other => format!("{k}={other}"),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The witness in one line: `state x=5 is derived critical: action … (replayed)`.
pub fn witness_text(w: &RegionWitness) -> String {
    let mut s = format!("state {} is derived {}: {}", state_text(&w.state), class_word(w.derived), w.reason);
    if let (Some(a), Some(t)) = (&w.action, &w.successor) {
        let k = w.successor_class.map_or("", class_word);
        s.push_str(&format!("; `{a}` leads to {} ({k})", state_text(t)));
    }
    s.push_str(if w.replayed { " [replayed by the reference evaluator]" } else { " [NOT reproduced by the reference evaluator]" });
    s
}

/// The regions' section of a text report (empty without regions).
pub fn text(checks: &[RegionCheck]) -> String {
    if checks.is_empty() {
        return String::new();
    }
    let mut out = String::from("declared regions:\n");
    for c in checks {
        let status = match c.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        };
        out.push_str(&format!("  {:<8} {:<16} {:<8}  {}\n", c.declared.keyword(), c.name, status, c.note));
        if let Some(w) = &c.witness {
            out.push_str(&format!("    witness: {}\n", witness_text(w)));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_safe_points_lie_in_their_regions_with_every_action() {
        let src = "spec c state x: real in [0, 10] state v: real in [0, 5] action b: real in [0, 3]
            dynamics { x' = x + 0.1 * v  v' = max(0, v - 0.1 * b) } unsafe x > 9.5
            safe parked: x <= 5 & v <= 0.5 critical lost: x >= 9 & v >= 4";
        let spec = Spec::from_source("c.safe", src.to_string()).unwrap();
        let pts = known_safe_points(&spec).unwrap();
        assert!(!pts.is_empty() && pts.len() <= KNOWN_SAFE_STATES * KNOWN_SAFE_ACTIONS_PER_AXIS);
        assert!(pts.iter().all(|p| p.len() == 3 && p[0] <= 5.0 && p[1] <= 0.5));
        let actions: std::collections::BTreeSet<u64> = pts.iter().map(|p| p[2].to_bits()).collect();
        assert_eq!(actions.len(), KNOWN_SAFE_ACTIONS_PER_AXIS);
        assert_eq!(pts, known_safe_points(&spec).unwrap(), "deterministic");
    }
}
