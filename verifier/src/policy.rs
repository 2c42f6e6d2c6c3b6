//! Policy checks: the model a policy induces, its worst-case `Pmax(F unsafe)`, and — on
//! violation — the most probable path from an initial state to an unsafe one, which is then
//! replayed independently on the induced model to confirm its probability.
//!
//! A policy is a table from states to an action or a distribution over actions. States the table
//! does not mention keep all their choices (the worst case over them is taken) and are counted.

use crate::graph::Preds;
use crate::solve::{self, Quantity, Reach, SolveOptions};
use safespec_compiler::mdp::{Mdp, MdpError, OptDir, VarKind};
use serde::Serialize;
use std::collections::{BinaryHeap, HashMap};
use thiserror::Error;

/// What a policy does in one state.
#[derive(Debug, Clone, PartialEq)]
pub enum Choice {
    /// Always this action.
    Action(String),
    /// This distribution over actions (weights sum to 1).
    Dist(Vec<(String, f64)>),
}

/// A policy table keyed by state index of an [`Mdp`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PolicyTable {
    /// `(state index, choice)`.
    pub entries: HashMap<usize, Choice>,
}

/// Why a policy cannot be applied.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PolicyError {
    /// The file is not a policy.
    #[error("policy entry {entry}: {message}")]
    Format {
        /// 1-based entry number.
        entry: usize,
        /// What is wrong.
        message: String,
    },
    /// A CSV policy row that cannot be read.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The policy picks an action the state does not enable.
    #[error("policy picks `{action}` in state {state}, where it is not enabled (enabled: {enabled})")]
    NotEnabled {
        /// The state, shown.
        state: String,
        /// The action.
        action: String,
        /// The enabled actions.
        enabled: String,
    },
    /// The induced model breaks an MDP invariant (a bug in the induction, never the policy's
    /// fault).
    #[error("internal error: the induced model is malformed: {0}")]
    Malformed(#[from] MdpError),
}

/// Parse a JSON policy: `[{"state": {"x": 1, "b": true, "e": "name"}, "action": "a"}, …]`
/// where `action` may also be `{"a": 0.3, "b": 0.7}`. States not reachable in `mdp` are ignored.
pub fn parse_json(text: &str, mdp: &Mdp) -> Result<(PolicyTable, usize), PolicyError> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| PolicyError::Format { entry: 0, message: format!("not JSON: {e}") })?;
    let arr = v.as_array().ok_or(PolicyError::Format { entry: 0, message: "expected a JSON array of entries".into() })?;
    let index = mdp.code_index();
    let mut table = PolicyTable::default();
    let mut unreachable = 0;
    for (k, e) in arr.iter().enumerate() {
        let entry = k + 1;
        let err = |message: String| PolicyError::Format { entry, message };
        let state = e.get("state").and_then(|s| s.as_object()).ok_or_else(|| err("missing `state` object".into()))?;
        let mut values = Vec::with_capacity(mdp.layout.vars.len());
        for slot in &mdp.layout.vars {
            let val = state.get(&slot.name).ok_or_else(|| err(format!("state lacks variable `{}`", slot.name)))?;
            let stored = match (&slot.kind, val) {
                (VarKind::Int, serde_json::Value::Number(n)) => {
                    n.as_i64().ok_or_else(|| err(format!("`{}` must be an integer", slot.name)))?
                }
                (VarKind::Bool, serde_json::Value::Bool(b)) => i64::from(*b),
                (VarKind::Enum(names), serde_json::Value::String(s)) => names
                    .iter()
                    .position(|n| n == s)
                    .and_then(|p| i64::try_from(p).ok())
                    .ok_or_else(|| err(format!("`{s}` is not a value of `{}`", slot.name)))?,
                _ => return Err(err(format!("`{}` has a value of the wrong type", slot.name))),
            };
            values.push(stored);
        }
        let code = mdp.layout.encode(&values).ok_or_else(|| err("a value lies outside its range".into()))?;
        let choice = match e.get("action") {
            Some(serde_json::Value::String(a)) => Choice::Action(a.clone()),
            Some(serde_json::Value::Object(m)) => {
                let mut d = Vec::new();
                for (a, p) in m {
                    let p = p
                        .as_f64()
                        .filter(|p| p.is_finite() && *p >= 0.0)
                        .ok_or_else(|| err(format!("weight of `{a}` must be a number ≥ 0")))?;
                    d.push((a.clone(), p));
                }
                let sum: f64 = d.iter().map(|x| x.1).sum();
                if (sum - 1.0).abs() > 1e-9 {
                    return Err(err(format!("action weights sum to {sum}, not 1")));
                }
                Choice::Dist(d)
            }
            _ => return Err(err("`action` must be an action name or an object of weights".into())),
        };
        match index.get(code.as_slice()) {
            Some(&s) => {
                table.entries.insert(s, choice);
            }
            None => unreachable += 1,
        }
    }
    Ok((table, unreachable))
}

/// Parse a CSV policy: a header naming every state variable and an `action` column, optionally
/// a `probability` column; one row per state (or, with `probability`, one row per action of a
/// state's distribution, weights summing to 1). Values as in specs: integers, `true`/`false`,
/// enum variant names. States not reachable in `mdp` are ignored and counted.
pub fn parse_csv(text: &str, mdp: &Mdp) -> Result<(PolicyTable, usize), PolicyError> {
    let table = safespec_compiler::table::read(text).map_err(|e| PolicyError::Csv { line: e.line, message: e.message })?;
    let Some(table) = table else {
        return Err(PolicyError::Csv { line: 1, message: "empty policy file (expected a header row)".into() });
    };
    let hline = table.header.line;
    let herr = |message: String| PolicyError::Csv { line: hline, message };
    let cols: Vec<&str> = table.header.cells.iter().map(String::as_str).collect();
    let find = |name: &str| cols.iter().position(|c| *c == name);
    let action_col = find("action").ok_or_else(|| herr("the header has no `action` column".into()))?;
    let prob_col = find("probability");
    let mut var_cols = Vec::with_capacity(mdp.layout.vars.len());
    for slot in &mdp.layout.vars {
        var_cols.push(find(&slot.name).ok_or_else(|| herr(format!("the header has no column for state variable `{}`", slot.name)))?);
    }
    if let Some(extra) = cols.iter().enumerate().find(|(i, _)| *i != action_col && Some(*i) != prob_col && !var_cols.contains(i)) {
        return Err(herr(format!("unknown column `{}`", extra.1)));
    }
    let index = mdp.code_index();
    // Per state: its code, the line it started on and its distribution so far.
    type Rows = Vec<(Vec<u64>, usize, Vec<(String, f64)>)>;
    let mut dists: Rows = Vec::new();
    let mut seen: HashMap<Vec<u64>, usize> = HashMap::new();
    for row in &table.rows {
        let line = row.line;
        let err = |message: String| PolicyError::Csv { line, message };
        let fields: Vec<&str> = row.cells.iter().map(String::as_str).collect();
        if fields.len() != cols.len() {
            return Err(err(format!("{} fields, the header has {}", fields.len(), cols.len())));
        }
        let field = |i: usize| fields.get(i).copied().unwrap_or("");
        let mut values = Vec::with_capacity(var_cols.len());
        for (slot, &col) in mdp.layout.vars.iter().zip(&var_cols) {
            let f = field(col);
            let stored = match &slot.kind {
                VarKind::Int => f.parse::<i64>().map_err(|_| err(format!("`{}` must be an integer, got `{f}`", slot.name)))?,
                VarKind::Bool => match f {
                    "true" => 1,
                    "false" => 0,
                    _ => return Err(err(format!("`{}` must be true or false, got `{f}`", slot.name))),
                },
                VarKind::Enum(names) => names
                    .iter()
                    .position(|n| n == f)
                    .and_then(|p| i64::try_from(p).ok())
                    .ok_or_else(|| err(format!("`{f}` is not a value of `{}`", slot.name)))?,
            };
            values.push(stored);
        }
        let code = mdp.layout.encode(&values).ok_or_else(|| err("a value lies outside its range".into()))?;
        let action = field(action_col);
        if action.is_empty() {
            return Err(err("empty action".into()));
        }
        let weight = match prob_col {
            None => 1.0,
            Some(c) => {
                let f = field(c);
                f.parse::<f64>()
                    .ok()
                    .filter(|p| p.is_finite() && *p >= 0.0 && *p <= 1.0)
                    .ok_or_else(|| err(format!("probability must be a number in [0, 1], got `{f}`")))?
            }
        };
        match seen.get(&code) {
            Some(&k) if prob_col.is_some() => {
                if let Some(d) = dists.get_mut(k) {
                    d.2.push((action.to_string(), weight));
                }
            }
            Some(&k) => {
                let first = dists.get(k).map_or(0, |d| d.1);
                return Err(err(format!("state given twice (first on line {first})")));
            }
            None => {
                seen.insert(code.clone(), dists.len());
                dists.push((code, line, vec![(action.to_string(), weight)]));
            }
        }
    }
    let mut table = PolicyTable::default();
    let mut unreachable = 0;
    for (code, line, d) in dists {
        let choice = if prob_col.is_none() {
            Choice::Action(d.into_iter().next().map(|x| x.0).unwrap_or_default())
        } else {
            let sum: f64 = d.iter().map(|x| x.1).sum();
            if (sum - 1.0).abs() > 1e-9 {
                return Err(PolicyError::Csv { line, message: format!("probabilities of this state sum to {sum}, not 1") });
            }
            Choice::Dist(d)
        };
        match index.get(code.as_slice()) {
            Some(&s) => {
                table.entries.insert(s, choice);
            }
            None => unreachable += 1,
        }
    }
    Ok((table, unreachable))
}

/// Parse a policy file: JSON when it starts with `[`, CSV otherwise.
pub fn parse(text: &str, mdp: &Mdp) -> Result<(PolicyTable, usize), PolicyError> {
    if text.trim_start().starts_with('[') {
        parse_json(text, mdp)
    } else {
        parse_csv(text, mdp)
    }
}

fn enabled(mdp: &Mdp, s: usize) -> String {
    let mut v: Vec<&str> = mdp.choices(s).map(|c| mdp.action_name(c)).collect();
    v.dedup();
    v.join(", ")
}

/// The model `policy` induces on `mdp`: chosen actions only, distributions mixed into one
/// choice. Returns it and the number of states the table leaves open (all choices kept). The
/// result is checked by [`Mdp::validate`].
#[expect(clippy::indexing_slicing, reason = "choices of a valid MDP (Mdp::validate) have one action each")]
pub fn induce(mdp: &Mdp, policy: &PolicyTable) -> Result<(Mdp, usize), PolicyError> {
    let mut out = mdp.without_choices();
    let mut open = 0;
    // The induced model has at most the choices and transitions of `mdp` (a mixed
    // distribution has at most the transitions of the choices it mixes), whose counts fit
    // `u32`: the `as u32` conversions below are exact.
    for s in 0..mdp.num_states() {
        out.choice_start.push(out.choice_action.len() as u32);
        let push = |out: &mut Mdp, dist: Vec<(usize, f64)>, action: u32| {
            for (t, p) in dist {
                out.succ.push(t as u32);
                out.prob.push(p);
            }
            out.trans_start.push(out.succ.len() as u32);
            out.choice_action.push(action);
        };
        let of_action = |a: &str| -> Vec<usize> { mdp.choices(s).filter(|&c| mdp.action_name(c) == a).collect() };
        let not_enabled = |a: &str| PolicyError::NotEnabled { state: mdp.show_state(s), action: a.to_string(), enabled: enabled(mdp, s) };
        match policy.entries.get(&s) {
            None => {
                open += 1;
                for c in mdp.choices(s) {
                    push(&mut out, mdp.dist(c).collect(), mdp.choice_action[c]);
                }
            }
            Some(Choice::Action(a)) => {
                let cs = of_action(a);
                if cs.is_empty() {
                    return Err(not_enabled(a));
                }
                // Several commands with the same label stay nondeterministic (worst case).
                for c in cs {
                    push(&mut out, mdp.dist(c).collect(), mdp.choice_action[c]);
                }
            }
            Some(Choice::Dist(d)) => {
                let mut mixed: HashMap<usize, f64> = HashMap::new();
                for (a, w) in d {
                    let cs = of_action(a);
                    let [c] = cs.as_slice() else {
                        return Err(if cs.is_empty() {
                            not_enabled(a)
                        } else {
                            PolicyError::NotEnabled {
                                state: mdp.show_state(s),
                                action: format!("{a} (several commands share it; a distribution needs one)"),
                                enabled: enabled(mdp, s),
                            }
                        });
                    };
                    for (t, p) in mdp.dist(*c) {
                        *mixed.entry(t).or_insert(0.0) += w * p;
                    }
                }
                let mut dist: Vec<(usize, f64)> = mixed.into_iter().filter(|(_, p)| *p > 0.0).collect();
                dist.sort_by_key(|x| x.0);
                // The mixed choice carries the action of the state's first choice (every state
                // has one, Mdp::validate).
                let action = mdp.choice_action[mdp.choices(s).start];
                push(&mut out, dist, action);
            }
        }
    }
    out.choice_start.push(out.choice_action.len() as u32);
    out.validate()?;
    Ok((out, open))
}

/// One step of a counterexample path.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathStep {
    /// The state, shown as `x=1, y=2`.
    pub state: String,
    /// The action taken (`null` at the final, unsafe state).
    pub action: Option<String>,
    /// Probability of the transition to the next step (1 at the final state).
    pub probability: f64,
}

/// The most probable path from an initial state to `target` in `mdp` (maximising the product of
/// transition probabilities, over the choices left open), with its probability. `target` has
/// one flag per state.
#[expect(clippy::indexing_slicing, reason = "states (initial ones and successors) < num_states (Mdp::validate); per-state vectors")]
pub fn most_probable_path(mdp: &Mdp, target: &[bool]) -> Option<(Vec<PathStep>, f64)> {
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            // Min-heap on cost, ties by state index for determinism.
            o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
        }
    }
    let n = mdp.num_states();
    let mut cost = vec![f64::INFINITY; n];
    let mut prev: Vec<Option<(usize, usize, f64)>> = vec![None; n];
    let mut heap = BinaryHeap::new();
    debug_assert_eq!(target.len(), n);
    for &s in &mdp.initial {
        let s = s as usize;
        cost[s] = 0.0;
        heap.push(Item(0.0, s));
    }
    while let Some(Item(d, s)) = heap.pop() {
        if d > cost[s] {
            continue;
        }
        if target[s] {
            let mut steps = vec![PathStep { state: mdp.show_state(s), action: None, probability: 1.0 }];
            let mut cur = s;
            while let Some((p, c, pr)) = prev[cur] {
                steps.push(PathStep { state: mdp.show_state(p), action: Some(mdp.action_name(c).to_string()), probability: pr });
                cur = p;
            }
            steps.reverse();
            return Some((steps, (-d).exp()));
        }
        for c in mdp.choices(s) {
            for (t, p) in mdp.dist(c) {
                if p <= 0.0 {
                    continue;
                }
                let nd = d - p.ln();
                if nd < cost[t] {
                    cost[t] = nd;
                    prev[t] = Some((s, c, p));
                    heap.push(Item(nd, t));
                }
            }
        }
    }
    None
}

/// Replay a path on `mdp`: each step's transition must exist with the recorded probability.
/// Returns the product of the probabilities, recomputed from the model, or `None` if a step
/// does not exist.
pub fn replay(mdp: &Mdp, path: &[PathStep]) -> Option<f64> {
    let by_name: HashMap<String, usize> = (0..mdp.num_states()).map(|s| (mdp.show_state(s), s)).collect();
    let first = path.first()?;
    let mut s = *by_name.get(&first.state)?;
    if !mdp.initial.iter().any(|&i| i as usize == s) {
        return None;
    }
    let mut prob = 1.0;
    for w in path.windows(2) {
        let [step, next] = w else { return None };
        let t = *by_name.get(&next.state)?;
        let action = step.action.as_deref()?;
        let p = mdp
            .choices(s)
            .filter(|&c| mdp.action_name(c) == action)
            .filter_map(|c| mdp.dist(c).find(|(u, _)| *u == t).map(|(_, p)| p))
            .find(|p| (p - step.probability).abs() <= 1e-12)?;
        prob *= p;
        s = t;
    }
    Some(prob)
}

/// The outcome of checking a policy.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolicyReport {
    /// Worst-case `Pmax(F unsafe)` from the initial states under the policy.
    pub pmax_unsafe: Quantity,
    /// The bound it is compared with.
    pub bound: f64,
    /// `true` holds, `false` violated, `null` undecided.
    pub holds: Option<bool>,
    /// States the table leaves open (all choices kept).
    pub open_states: usize,
    /// On violation: the most probable path to an unsafe state.
    pub counterexample: Option<Vec<PathStep>>,
    /// Its probability.
    pub counterexample_probability: Option<f64>,
    /// The probability recomputed by replaying the path on the induced model.
    pub replayed_probability: Option<f64>,
}

/// Check `policy` against `Pmax(F unsafe) <= bound`.
pub fn check(mdp: &Mdp, policy: &PolicyTable, unsafe_set: &[bool], bound: f64, opts: &SolveOptions) -> Result<PolicyReport, PolicyError> {
    let (induced, open) = induce(mdp, policy)?;
    Ok(check_induced(&induced, open, unsafe_set, bound, opts))
}

/// Check an already induced (or shield-restricted) model against `Pmax(F unsafe) <= bound`.
pub fn check_induced(induced: &Mdp, open: usize, unsafe_set: &[bool], bound: f64, opts: &SolveOptions) -> PolicyReport {
    let induced = induced.clone();
    let preds = Preds::new(&induced);
    let iv = solve::reach(&induced, &preds, &Reach { stay: None, target: unsafe_set, opt: OptDir::Max }, opts).over_initial(&induced, true);
    let holds = if iv.upper <= bound {
        Some(true)
    } else if iv.lower > bound {
        Some(false)
    } else {
        None
    };
    let (counterexample, cp, rp) = if holds == Some(true) {
        (None, None, None)
    } else {
        match most_probable_path(&induced, unsafe_set) {
            Some((path, p)) => {
                let r = replay(&induced, &path);
                (Some(path), Some(p), r)
            }
            None => (None, None, None),
        }
    };
    PolicyReport {
        pmax_unsafe: iv,
        bound,
        holds,
        open_states: open,
        counterexample,
        counterexample_probability: cp,
        replayed_probability: rp,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn build(src: &str) -> Mdp {
        let m = safespec_lang::check_source(src).model.unwrap();
        safespec_compiler::mdp::build(&m, &safespec_compiler::mdp::BuildOptions::default()).unwrap()
    }

    const GRID: &str = "spec g
state x: int in [0, 3] init 0
action safe_step, risky_step
transitions {
  [safe_step] x < 3 -> 0.9: (x' = x + 1) + 0.1: true
  [risky_step] x < 3 -> 0.5: (x' = 3) + 0.5: (x' = x + 1)
  [] x == 3 -> true
}
unsafe crash: x == 3
";

    #[test]
    fn csv_and_json_tables_agree() {
        let m = build(GRID);
        let json = r#"[{"state": {"x": 0}, "action": "risky_step"}, {"state": {"x": 1}, "action": {"safe_step": 0.5, "risky_step": 0.5}}, {"state": {"x": 2}, "action": "safe_step"}]"#;
        let csv = "x,action,probability\n0,risky_step,1\n1,safe_step,0.5\n1,risky_step,0.5\n# comment\n2,safe_step,1\n";
        let (a, _) = parse(json, &m).unwrap();
        let (b, _) = parse(csv, &m).unwrap();
        assert_eq!(a.entries.len(), b.entries.len());
        let plain = "x,action\n0,safe_step\n1,safe_step\n";
        let (c, _) = parse(plain, &m).unwrap();
        assert_eq!(c.entries.get(&0), Some(&Choice::Action("safe_step".into())));
    }

    #[test]
    fn bad_csv_rows_are_located() {
        let m = build(GRID);
        let e = parse_csv("x,action\n0,safe_step\nzero,safe_step\n", &m).unwrap_err();
        assert_eq!(e.to_string(), "line 3: `x` must be an integer, got `zero`");
        let e = parse_csv("x,action\n0,safe_step\n0,risky_step\n", &m).unwrap_err();
        assert_eq!(e.to_string(), "line 3: state given twice (first on line 2)");
        let e = parse_csv("x\n0\n", &m).unwrap_err();
        assert_eq!(e.to_string(), "line 1: the header has no `action` column");
        let e = parse_csv("x,action\n0,safe_step,extra\n", &m).unwrap_err();
        assert_eq!(e.to_string(), "line 2: 3 fields, the header has 2");
        let e = parse_csv("x,action,probability\n0,safe_step,0.5\n", &m).unwrap_err();
        assert!(e.to_string().starts_with("line 2: probabilities of this state sum to 0.5"), "{e}");
    }

    #[test]
    fn a_risky_table_is_violated_with_a_replayable_counterexample() {
        let m = build(GRID);
        let unsafe_set = m.label("unsafe").unwrap().to_vec();
        let text = r#"[{"state": {"x": 0}, "action": "risky_step"}, {"state": {"x": 1}, "action": {"safe_step": 0.5, "risky_step": 0.5}}, {"state": {"x": 2}, "action": "safe_step"}]"#;
        let (table, unreachable) = parse_json(text, &m).unwrap();
        assert_eq!(unreachable, 0);
        let r = check(&m, &table, &unsafe_set, 0.1, &SolveOptions::default()).unwrap();
        // Every path eventually reaches x = 3: the policy is certainly unsafe.
        assert_eq!(r.holds, Some(false));
        assert!((r.pmax_unsafe.value.unwrap() - 1.0).abs() < 1e-9);
        let path = r.counterexample.unwrap();
        // Most probable: risky jump from x = 0 with probability 0.5.
        assert_eq!(path.len(), 2);
        assert!((r.counterexample_probability.unwrap() - 0.5).abs() < 1e-12);
        assert!((r.replayed_probability.unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_tampered_path_does_not_replay() {
        let m = build(GRID);
        let unsafe_set = m.label("unsafe").unwrap().to_vec();
        let (path, _) = most_probable_path(&m, &unsafe_set).unwrap();
        let mut bad = path.clone();
        bad[0].probability = 0.75;
        assert!(replay(&m, &bad).is_none());
        assert!(replay(&m, &path).is_some());
    }

    #[test]
    fn disabled_actions_and_bad_entries_are_errors() {
        let m = build(GRID);
        let (t, _) = parse_json(r#"[{"state": {"x": 3}, "action": "safe_step"}]"#, &m).unwrap();
        assert!(matches!(induce(&m, &t), Err(PolicyError::NotEnabled { .. })));
        assert!(parse_json(r#"[{"state": {"y": 3}, "action": "safe_step"}]"#, &m).is_err());
        assert!(parse_json(r#"[{"state": {"x": 1}, "action": {"safe_step": 0.7}}]"#, &m).is_err());
        assert!(parse_json("{", &m).is_err());
    }

    #[test]
    fn induced_values_match_a_hand_computation() {
        let m = build(GRID);
        let unsafe_set = m.label("unsafe").unwrap().to_vec();
        // Bounded check: from x = 0 under risky_step everywhere, P(F<=1 unsafe) = 0.5.
        let (t, _) = parse_json(r#"[{"state": {"x": 0}, "action": "risky_step"}, {"state": {"x": 1}, "action": "risky_step"}, {"state": {"x": 2}, "action": "risky_step"}]"#, &m).unwrap();
        let (induced, open) = induce(&m, &t).unwrap();
        assert_eq!(open, 1, "only x = 3 is left open");
        let one =
            solve::bounded_reach(&induced, &Reach { stay: None, target: &unsafe_set, opt: OptDir::Max }, 1).over_initial(&induced, true);
        // 0.5 · 1 rounds nowhere: the finite iteration is exact.
        assert_eq!((one.value, one.status), (Some(0.5), solve::Status::Exact));
    }
}
