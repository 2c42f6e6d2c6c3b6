//! `verify --prism MODEL --prop '…' --props FILE`: PRISM properties checked on the model.
//!
//! Each property's state formulas become labels of the imported spec
//! ([`safespec_prism::import_with`]), so the built MDP has their state sets by name; its step
//! bounds and thresholds become constants of the spec, evaluated by the checker with the
//! model's constants and `--const` values. Then each property is one objective of the
//! verifier: `F` / `U` (step-bounded or not) are reachability, `G φ` is `1 − P(F ¬φ)` with
//! max and min swapped (bounds complemented with outward rounding), `R [F φ]` is the expected
//! reward to reach φ.
//!
//! Semantics as PRISM and Storm read them: on an MDP, `P=?` needs `Pmax` or `Pmin`; a
//! threshold without a direction quantifies over all schedulers (`P<=b`, `P<b`: `Pmax`;
//! `P>=b`, `P>b`: `Pmin`). With several initial states a query reports the extreme over them
//! in its own direction (largest for max, smallest for min) and a threshold is decided
//! against the worst initial state (largest value for `<`/`<=`, smallest for `>`/`>=`): it
//! holds only if it holds in every initial state. A threshold is decided from the sound
//! bounds alone; when they straddle it, it is undecided.

use crate::error::{Error, Result};
use crate::import::Translation;
use safespec_compiler::mdp::{Mdp, Objective, OptDir, Relation};
use safespec_lang::model::{Model, Value};
use safespec_prism::props::{self, Comparison, Direction, Operator, Path, Property, Query, RewardRef, StateFormula};
use safespec_prism::{ExtraNames, Extras, ImportError, PrismError};
use safespec_verifier::check;
use safespec_verifier::graph::Preds;
use safespec_verifier::rounding;
use safespec_verifier::solve::{Quantity, SolveOptions};
use serde::Serialize;
use std::fmt::Write as _;

/// One properties text: a `--props` file or a `--prop` string.
#[derive(Debug, Clone)]
pub struct PropsSource {
    /// Its name in messages: the file path, or `--prop N`.
    pub name: String,
    /// The text.
    pub text: String,
}

/// A property with the indices of its state formulas and constants in the import's extras.
#[derive(Debug, Clone)]
struct Item {
    origin: usize,
    prop: Property,
    /// Indices into the extras' state formulas: (stay, target-or-invariant).
    stay: Option<usize>,
    target: usize,
    /// Indices into the extras' values: the step bound, the threshold.
    steps: Option<usize>,
    threshold: Option<usize>,
}

/// The model translated with the properties' labels and constants, ready to check and build.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The translation (its spec has a label per state formula).
    pub translation: Translation,
    names: ExtraNames,
    items: Vec<Item>,
    sources: Vec<PropsSource>,
}

/// The error of `e` located in `source`.
fn located(source: &PropsSource, e: &PrismError) -> Error {
    let (line, column) = e.line_col(&source.text);
    Error::Property { file: source.name.clone(), line, column, message: e.message.clone() }
}

/// The error `code: message` at `loc` of properties text `origin`.
fn at(sources: &[PropsSource], origin: usize, loc: (usize, usize), code: &str, message: String) -> Error {
    let e = PrismError { message: format!("safespec::{code}: {message}"), start: loc.0, end: loc.1 };
    match sources.get(origin) {
        Some(s) => located(s, &e),
        None => Error::input(e.message),
    }
}

/// Parse the properties and translate the PRISM model `file` with them (constants overridden
/// by `raw_consts`, `NAME=VALUE`, which may also set the properties' constants).
pub fn prepare(file: &str, raw_consts: &[String], sources: Vec<PropsSource>) -> Result<Prepared> {
    let mut extras = Extras::default();
    let mut items = Vec::new();
    for (origin, source) in sources.iter().enumerate() {
        let parsed = props::parse(&source.text).map_err(|e| located(source, &e))?;
        extras.consts.extend(parsed.consts.into_iter().map(|c| (origin, c)));
        extras.labels.extend(parsed.labels.into_iter().map(|l| (origin, l)));
        for prop in parsed.properties {
            let mut push_pred = |f: &StateFormula| {
                extras.preds.push((origin, f.clone()));
                extras.preds.len() - 1
            };
            let (stay, target, bound) = match &prop.path {
                Path::Eventually { bound, target } => (None, push_pred(target), bound),
                Path::Always { bound, invariant } => (None, push_pred(invariant), bound),
                Path::Until { stay, bound, target } => (Some(push_pred(stay)), push_pred(target), bound),
            };
            let mut push_value = |expr: &safespec_lang::ast::Expr, loc| {
                extras.values.push((origin, StateFormula { expr: expr.clone(), loc }));
                extras.values.len() - 1
            };
            let steps = bound.as_ref().map(|b| push_value(&b.steps, b.loc));
            let threshold = match &prop.query {
                Query::Threshold { bound, loc, .. } => Some(push_value(bound, *loc)),
                Query::Value => None,
            };
            items.push(Item { origin, prop, stay, target, steps, threshold });
        }
    }
    if items.is_empty() {
        let names: Vec<&str> = sources.iter().map(|s| s.name.as_str()).collect();
        return Err(Error::input(format!("safespec::E0588: no properties to check in {}", names.join(", "))));
    }
    let consts = crate::import::parse_consts(raw_consts)?;
    let src = crate::io::read_text(file)?;
    let (imported, names) = safespec_prism::import_with(&src, &consts, None, None, &extras).map_err(|e| match e {
        ImportError::Model(e) => {
            let (line, column) = e.line_col(&src);
            Error::Prism { file: file.to_string(), line, column, message: e.message }
        }
        ImportError::Props { origin, error } => match sources.get(origin) {
            Some(s) => located(s, &error),
            None => Error::input(error.message),
        },
    })?;
    Ok(Prepared { translation: Translation::new(file, imported), names, items, sources })
}

/// The result of one property.
#[derive(Debug, Clone, Serialize)]
pub struct PropertyOutcome {
    /// The `"name":` of the property, if it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The property as written (whitespace runs collapsed).
    pub property: String,
    /// Where it was written: `FILE:LINE:COLUMN` (or `--prop N:…`).
    pub at: String,
    /// The computed quantity — the probability or expected reward, the extreme over the
    /// initial states (see the module documentation) — with its status and bounds.
    #[serde(flatten)]
    pub quantity: Quantity,
    /// For a threshold: `true` / `false`, or `null` when the bounds straddle it. Absent for
    /// `=?` queries.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub holds: Option<Option<bool>>,
    /// The number of initial states the extreme is taken over.
    pub initial_states: usize,
    /// Why a threshold is undecided, or that it was decided from the sound bounds although
    /// the value itself is unknown.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

impl PropertyOutcome {
    /// Whether this property is answered: a known quantity for a query, a threshold that holds.
    pub fn ok(&self) -> bool {
        match self.holds {
            Some(h) => h == Some(true),
            None => self.quantity.is_known(),
        }
    }
}

/// The results of `verify --prism --prop/--props`.
#[derive(Debug, Clone, Serialize)]
pub struct PropsReport {
    /// The PRISM model file.
    pub model: String,
    /// Reachable states.
    pub states: usize,
    /// Initial states.
    pub initial_states: usize,
    /// Choices.
    pub choices: usize,
    /// Transitions.
    pub transitions: usize,
    /// One result per property, in the order given.
    pub properties: Vec<PropertyOutcome>,
}

impl PropsReport {
    /// Whether every query is known and every threshold holds (exit 0; else exit 1).
    pub fn all_ok(&self) -> bool {
        self.properties.iter().all(PropertyOutcome::ok)
    }

    /// The report as text: the model's size, then one line per property.
    pub fn text(&self) -> String {
        let mut out = format!("{} states, {} choices, {} transitions\n", self.states, self.choices, self.transitions);
        for p in &self.properties {
            let label = match &p.name {
                Some(n) => format!("\"{n}\": {}", p.property),
                None => p.property.clone(),
            };
            let q = crate::text::quantity(&p.quantity);
            let _ = match p.holds {
                None => writeln!(out, "  {label:<40} {q}"),
                Some(Some(true)) => writeln!(out, "  {label:<40} holds ({q})"),
                Some(Some(false)) => writeln!(out, "  {label:<40} VIOLATED ({q})"),
                Some(None) => {
                    // Full precision: the bounds decide nothing, so show them as proven.
                    let (lo, hi) = (p.quantity.lower, p.quantity.upper);
                    writeln!(out, "  {label:<40} unknown [{lo}, {hi}] (the sound bounds straddle the threshold)")
                }
            };
        }
        out
    }
}

fn value_of(model: &Model, name: &str) -> Option<Value> {
    model.consts.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
}

fn set<'m>(m: &'m Mdp, names: &ExtraNames, i: usize) -> Result<&'m [bool]> {
    let name = names.preds.get(i).ok_or_else(|| Error::input("internal: a property's state formula has no label"))?;
    m.label(name).ok_or_else(|| Error::input(format!("internal: the built model has no label `{name}`")))
}

/// Check every prepared property on `m`, the MDP (or, for a `dtmc`, the DTMC) built from the
/// checked `model` of the translation.
pub fn check_all(prepared: &Prepared, model: &Model, m: &Mdp, opts: &SolveOptions) -> Result<PropsReport> {
    let preds = Preds::new(m);
    let dtmc = prepared.translation.is_dtmc();
    let sources = &prepared.sources;
    let mut properties = Vec::new();
    for item in &prepared.items {
        let p = &item.prop;
        let origin = item.origin;
        let source_name = sources.get(origin).map_or("", |s| s.name.as_str());
        let (line, column) = PrismError { message: String::new(), start: p.loc.0, end: p.loc.1 }
            .line_col(sources.get(origin).map_or("", |s| s.text.as_str()));
        // The constants: step bound and threshold.
        let number = |idx: usize, what: &str, loc| -> Result<Value> {
            let name = prepared.names.values.get(idx).map_or("", String::as_str);
            value_of(model, name).ok_or_else(|| at(sources, origin, loc, "E0586", format!("{what} is not a constant expression")))
        };
        let bound_loc = |b: &Option<props::StepBound>| b.as_ref().map_or(p.loc, |b| b.loc);
        let path_bound = match &p.path {
            Path::Eventually { bound, .. } | Path::Always { bound, .. } | Path::Until { bound, .. } => bound,
        };
        let steps = match (item.steps, path_bound) {
            (Some(i), Some(b)) => {
                let loc = bound_loc(path_bound);
                let k = match number(i, "the step bound", loc)? {
                    Value::Int(k) => k,
                    v => return Err(at(sources, origin, loc, "E0586", format!("the step bound must be an integer, got {v:?}"))),
                };
                let k = if b.strict { k - 1 } else { k };
                let k = u32::try_from(k).map_err(|_| {
                    at(sources, origin, loc, "E0586", format!("the step bound must be between 0 and {} steps, got {k}", u32::MAX))
                })?;
                Some(k)
            }
            _ => None,
        };
        let threshold = match (&p.query, item.threshold) {
            (Query::Threshold { cmp, loc, .. }, Some(i)) => {
                let b = match number(i, "the threshold", *loc)? {
                    Value::Int(k) => k as f64,
                    Value::Real(x) => x,
                    v => return Err(at(sources, origin, *loc, "E0586", format!("the threshold must be a number, got {v:?}"))),
                };
                let is_prob = matches!(p.operator, Operator::Prob);
                if !b.is_finite() || (is_prob && !(0.0..=1.0).contains(&b)) {
                    let range = if is_prob { "a probability in [0, 1]" } else { "a finite number" };
                    return Err(at(sources, origin, *loc, "E0586", format!("the threshold must be {range}, got {b}")));
                }
                Some((*cmp, b))
            }
            _ => None,
        };
        // The direction over schedulers, and over initial states.
        let dir = match (p.direction, threshold) {
            (Some(Direction::Max), _) => OptDir::Max,
            (Some(Direction::Min), _) => OptDir::Min,
            (None, _) if dtmc => OptDir::Max,
            (None, Some((cmp, _))) => {
                if cmp.is_upper() {
                    OptDir::Max
                } else {
                    OptDir::Min
                }
            }
            (None, None) => {
                let op = if matches!(p.operator, Operator::Prob) { "P" } else { "R" };
                return Err(at(
                    sources,
                    origin,
                    p.loc,
                    "E0584",
                    format!("`{op}=?` on an MDP: say which extreme over schedulers, `{op}max=?` or `{op}min=?`"),
                ));
            }
        };
        let max_initial = match threshold {
            Some((cmp, _)) => cmp.is_upper(),
            None => dir == OptDir::Max,
        };
        let quantity = match (&p.operator, &p.path) {
            (Operator::Reward(r), Path::Eventually { .. }) => {
                let reward = reward_index(&prepared.names, r.as_ref(), m)
                    .map_err(|(msg, loc)| at(sources, origin, loc.unwrap_or(p.loc), if loc.is_some() { "E0585" } else { "E0584" }, msg))?;
                let target = set(m, &prepared.names, item.target)?.to_vec();
                let sol = check::solve_objective(m, &preds, dir, &Objective::Reward { reward, target }, opts);
                sol.over_initial(m, max_initial)
            }
            (Operator::Prob, Path::Always { .. }) => {
                // P(G φ) = 1 − P(F ¬φ), max and min swapped.
                let target: Vec<bool> = set(m, &prepared.names, item.target)?.iter().map(|x| !x).collect();
                let swapped = if dir == OptDir::Max { OptDir::Min } else { OptDir::Max };
                let sol = check::solve_objective(m, &preds, swapped, &Objective::Reach { stay: None, target, steps }, opts);
                complement(&sol.over_initial(m, !max_initial), opts.epsilon)
            }
            (Operator::Prob, _) => {
                let target = set(m, &prepared.names, item.target)?.to_vec();
                let stay = item.stay.map(|i| set(m, &prepared.names, i).map(<[bool]>::to_vec)).transpose()?;
                let sol = check::solve_objective(m, &preds, dir, &Objective::Reach { stay, target, steps }, opts);
                sol.over_initial(m, max_initial)
            }
            (Operator::Reward(_), _) => {
                return Err(at(sources, origin, p.loc, "E0581", "the R operator takes only `F φ`".to_string()));
            }
        };
        let holds = threshold.map(|(cmp, b)| check::decide(&quantity, relation(cmp), b));
        let note = match holds {
            Some(None) => Some("the sound bounds straddle the threshold: undecided".to_string()),
            Some(Some(_)) if !quantity.is_known() => Some("decided from the sound bounds; the value itself is unknown".to_string()),
            _ => None,
        };
        properties.push(PropertyOutcome {
            name: p.name.clone(),
            property: p.text.clone(),
            at: format!("{source_name}:{line}:{column}"),
            quantity,
            holds,
            initial_states: m.initial.len(),
            note,
        });
    }
    Ok(PropsReport {
        model: prepared.translation.file.clone(),
        states: m.num_states(),
        initial_states: m.initial.len(),
        choices: m.num_choices(),
        transitions: m.num_transitions(),
        properties,
    })
}

fn relation(c: Comparison) -> Relation {
    match c {
        Comparison::Lt => Relation::Lt,
        Comparison::Le => Relation::Le,
        Comparison::Ge => Relation::Ge,
        Comparison::Gt => Relation::Gt,
    }
}

/// The reward structure an `R` operator names, as an index into the MDP's; on error the
/// message and the place of the name (`None`: the operator has no name).
fn reward_index(
    names: &ExtraNames,
    r: Option<&(RewardRef, (usize, usize))>,
    m: &Mdp,
) -> std::result::Result<usize, (String, Option<(usize, usize)>)> {
    let count = names.rewards.len().min(m.rewards.len());
    let listed = || {
        let v: Vec<String> =
            names.rewards.iter().map(|n| n.as_ref().map_or_else(|| "(unnamed)".to_string(), |n| format!("\"{n}\""))).collect();
        if v.is_empty() {
            "the model has none".to_string()
        } else {
            format!("the model has {}", v.join(", "))
        }
    };
    match r {
        None if count > 0 => Ok(0),
        None => Err((format!("the R operator needs a reward structure; {}", listed()), None)),
        Some((RewardRef::Name(n), loc)) => match names.rewards.iter().position(|x| x.as_deref() == Some(n.as_str())) {
            Some(i) if i < count => Ok(i),
            _ => Err((format!("no reward structure \"{n}\"; {}", listed()), Some(*loc))),
        },
        Some((RewardRef::Index(k), loc)) => {
            if *k >= 1 && *k <= count {
                Ok(k - 1)
            } else {
                Err((format!("no reward structure number {k}; {}", listed()), Some(*loc)))
            }
        }
    }
}

/// `1 − q` for a probability `q`: bounds swapped and complemented, each rounded outward
/// ([`rounding::one_minus`]), so the exact complement stays inside.
fn complement(q: &Quantity, epsilon: f64) -> Quantity {
    let (lower, _) = rounding::one_minus(q.upper.clamp(0.0, 1.0));
    let (_, upper) = rounding::one_minus(q.lower.clamp(0.0, 1.0));
    Quantity::from_bounds(lower.max(0.0), upper.min(1.0), epsilon, q.method)
}

#[cfg(test)]
mod tests {
    use super::*;
    use safespec_verifier::solve::{Method, Status};

    #[test]
    fn complements_are_outward_and_keep_exactness() {
        let q = Quantity::from_bounds(0.25, 0.25, 1e-6, Method::Graph);
        let c = complement(&q, 1e-6);
        assert_eq!((c.status, c.lower, c.upper), (Status::Exact, 0.75, 0.75));
        let q = Quantity::from_bounds(0.1, 0.1, 1e-6, Method::Graph);
        let c = complement(&q, 1e-6);
        // 1 − 0.1 is not a float: the complement is two neighbouring floats, converged.
        assert!(c.lower < c.upper && c.status == Status::Converged);
        assert!(1.0 - c.lower >= 0.1 && 1.0 - c.upper <= 0.1);
        let q = Quantity::from_bounds(0.2, 0.6, 1e-6, Method::IntervalIteration);
        let c = complement(&q, 1e-6);
        assert_eq!(c.status, Status::Unknown);
        assert!(c.lower <= 0.4 && c.upper >= 0.8);
    }
}
