//! Naming vectors for reports: `{name: value}` maps and `{name: [lo, hi]}` boxes (serialised as
//! JSON objects with sorted keys), and their one-line text forms.

use safespec_compiler::expr::Interval;
use safespec_lang::model::{Model, Verdict};
use std::collections::BTreeMap;

/// `{name: value}` for parallel name and value lists.
pub type Named = BTreeMap<String, f64>;

/// `{name: [lo, hi]}` for a box.
pub type NamedBox = BTreeMap<String, [f64; 2]>;

/// `{name: value}` for parallel name and value lists.
pub fn named(names: &[String], values: &[f64]) -> Named {
    names.iter().zip(values).map(|(n, v)| (n.clone(), *v)).collect()
}

/// `{name: [lo, hi]}` for a box.
pub fn named_box(names: &[String], b: &[Interval]) -> NamedBox {
    names.iter().zip(b).map(|(n, i)| (n.clone(), [i.lo, i.hi])).collect()
}

/// `name=value, …` for humans.
pub fn named_text(names: &[String], values: &[f64]) -> String {
    names.iter().zip(values).map(|(n, v)| format!("{n}={v}")).collect::<Vec<_>>().join(", ")
}

/// `name in [lo, hi], …` for humans: each interval with the digits that tell its ends apart,
/// rounded outwards (see [`crate::text::numbers`]), so the printed box contains the real one.
pub fn box_text(names: &[String], b: &[Interval]) -> String {
    if names.is_empty() {
        return "(no parameters)".into();
    }
    names.iter().zip(b).map(|(n, i)| format!("{n} in {}", interval_text(*i))).collect::<Vec<_>>().join(", ")
}

/// `[lo, hi]`, rounded outwards with the digits that tell the ends apart.
pub fn interval_text(i: Interval) -> String {
    use crate::text::{numbers, Round};
    match numbers(&[(i.lo, Round::Down), (i.hi, Round::Up)], &[]).as_slice() {
        [lo, hi] => format!("[{lo}, {hi}]"),
        _ => format!("[{}, {}]", i.lo, i.hi),
    }
}

/// [`box_text`] at full precision, for messages that compare boxes to the last bit.
pub fn box_text_exact(names: &[String], b: &[Interval]) -> String {
    if names.is_empty() {
        return "(no parameters)".into();
    }
    names.iter().zip(b).map(|(n, i)| format!("{n} in [{}, {}]", i.lo, i.hi)).collect::<Vec<_>>().join(", ")
}

/// The verdict rule as printed: `all`, `fraction >= S`, `sound`.
pub fn verdict_name(v: Verdict) -> String {
    match v {
        Verdict::All => "all".into(),
        Verdict::Fraction(s) => format!("fraction >= {s}"),
        Verdict::Sound => "sound".into(),
    }
}

/// The names of a model's variables, in model order.
#[derive(Debug, Clone, Default)]
pub struct VarNames {
    /// State variables.
    pub states: Vec<String>,
    /// Action variables (or labels).
    pub actions: Vec<String>,
    /// Parameters.
    pub params: Vec<String>,
}

impl VarNames {
    /// The model's state, action and parameter names.
    pub fn of(model: &Model) -> VarNames {
        VarNames {
            states: model.states.iter().map(|s| s.name.clone()).collect(),
            actions: model.actions.iter().map(|a| a.name().to_string()).collect(),
            params: model.params.iter().map(|p| p.name.clone()).collect(),
        }
    }
}

/// Confusion counts and rates of a safety function on labelled points (positive = unsafe),
/// as every learning and evaluation report prints them.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Confusion {
    /// Unsafe points called safe (must be 0).
    #[serde(rename = "fn")]
    pub false_negatives: usize,
    /// Safe points called unsafe.
    #[serde(rename = "fp")]
    pub false_positives: usize,
    /// Unsafe points called unsafe.
    #[serde(rename = "tp")]
    pub true_positives: usize,
    /// Safe points called safe.
    #[serde(rename = "tn")]
    pub true_negatives: usize,
    /// (TP + TN) / all.
    pub accuracy: f64,
    /// TP / (TP + FP), `null` when nothing was called unsafe.
    pub precision: Option<f64>,
}

impl From<&safespec_learn::Evaluation> for Confusion {
    fn from(e: &safespec_learn::Evaluation) -> Self {
        Confusion {
            false_negatives: e.fn_,
            false_positives: e.fp,
            true_positives: e.tp,
            true_negatives: e.tn,
            accuracy: e.accuracy,
            precision: e.precision,
        }
    }
}
