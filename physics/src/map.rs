//! The ground-truth safety map of a one-state, one-action physics spec: every (state, action)
//! cell of a grid simulated for every ensemble instance (or for the true parameter values),
//! with the combined verdict, the reason of an unsafe verdict and the margins; rendered as CSV
//! or JSON (the SVG picture is `safespec_pipeline::svg::safety_map`).

use crate::batch::par_map;
use crate::instances;
use crate::scene::{Error, StepDescentSim};
use safespec_lang::model::{Action, Domain, Model, Verdict};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Which parameter values a map uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Every instance of the spec's ensemble, combined with its verdict rule.
    Ensemble,
    /// The parameters' `true` values only.
    True,
}

/// One cell of the map.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// The combined verdict.
    pub safe: bool,
    /// For an unsafe cell: the most frequent reason among the unsafe instances.
    pub reason: Option<String>,
    /// Fraction of instances that were safe.
    pub safe_fraction: f64,
    /// Smallest fragile-part clearance over the instances, m.
    pub clearance: f64,
    /// Largest |pitch| over the instances, rad.
    pub max_pitch: f64,
    /// Largest final position error over the instances, m.
    pub position_error: f64,
}

/// A computed map: `cells[i][j]` is state value `i`, action value `j`.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    /// The state variable's name.
    pub state: String,
    /// The action variable's name.
    pub action: String,
    /// The state grid.
    pub state_values: Vec<f64>,
    /// The action grid.
    pub action_values: Vec<f64>,
    /// Cells, one row per state value.
    pub cells: Vec<Vec<Cell>>,
    /// How many parameter instances each cell ran.
    pub instances: usize,
    /// What the map shows, e.g. `step_descent: ensemble of 24 instances, verdict fraction >= 0.7`.
    pub title: String,
    /// Each cell's scenario certificate (ε, β, N) when the spec declares `verdict scenario …`
    /// and the map runs the ensemble; `None` otherwise.
    pub certificate: Option<safespec_lang::model::Certificate>,
}

fn axis(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![lo + (hi - lo) / 2.0],
        _ => (0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).collect(),
    }
}

/// A map axis: a variable's name and range.
type Axis = (String, f64, f64);

/// The single real state variable and the single continuous action of a model, with ranges.
fn axes(model: &Model) -> Result<(Axis, Axis), Error> {
    let [state] = model.states.as_slice() else {
        return Err(Error::Unsupported(format!("a map needs exactly one state variable; `{}` has {}", model.name, model.states.len())));
    };
    let Domain::Real { lo: slo, hi: shi } = state.domain else {
        return Err(Error::Unsupported(format!("a map needs a real state variable; `{}` is not real", state.name)));
    };
    let vars: Vec<&Action> = model.actions.iter().filter(|a| matches!(a, Action::Var { .. })).collect();
    let [Action::Var { name, lo, hi, .. }] = vars.as_slice() else {
        return Err(Error::Unsupported(format!("a map needs exactly one continuous action; `{}` has {}", model.name, vars.len())));
    };
    Ok(((state.name.clone(), slo, shi), (name.clone(), *lo, *hi)))
}

/// Compute the map of `model` on an `n_state` × `n_action` grid (parallel over cells on the
/// current rayon pool; the result does not depend on the pool size).
pub fn compute(model: &Model, n_state: usize, n_action: usize, mode: Mode) -> Result<Map, Error> {
    compute_rows(model, n_state, n_action, mode, 0..n_state)
}

/// The rows `range` (state indices of the full `n_state` grid, clamped to it) of the map of
/// [`compute`]: the same cells, computed the same way, so that the rows of disjoint ranges put
/// back together are the full map exactly. `state_values` holds the rows' state values only.
pub fn compute_rows(model: &Model, n_state: usize, n_action: usize, mode: Mode, range: std::ops::Range<usize>) -> Result<Map, Error> {
    let sim = StepDescentSim::from_model(model)?;
    let ((sname, slo, shi), (aname, alo, ahi)) = axes(model)?;
    let (insts, verdict) = match mode {
        Mode::Ensemble => (instances::instances(model)?, model.ensemble.verdict),
        Mode::True => (vec![instances::true_values(model)?], Verdict::All),
    };
    // Reject an unsupported verdict before simulating anything.
    instances::combine(verdict, &[true])?;
    let all_states = axis(slo, shi, n_state);
    let start = range.start.min(n_state);
    let state_values = all_states.get(start..range.end.clamp(start, n_state)).unwrap_or(&[]).to_vec();
    let action_values = axis(alo, ahi, n_action);
    let mut jobs = Vec::with_capacity(state_values.len() * n_action * insts.len());
    for &s in &state_values {
        for &a in &action_values {
            for inst in &insts {
                jobs.push((s, a, inst.as_slice()));
            }
        }
    }
    let results = par_map(&jobs, |&(s, a, inst)| sim.episode(&[s], &[a], inst));
    let mut episodes = Vec::with_capacity(results.len());
    for r in results {
        episodes.push(r?);
    }
    let per_cell = insts.len().max(1);
    let mut rows = Vec::with_capacity(state_values.len());
    let mut chunks = episodes.chunks(per_cell);
    for _ in 0..state_values.len() {
        let mut row = Vec::with_capacity(n_action);
        for _ in 0..action_values.len() {
            let chunk = chunks.next().unwrap_or(&[]);
            let safe: Vec<bool> = chunk.iter().map(|e| e.verdict.is_none()).collect();
            let ok = instances::combine(verdict, &safe)?;
            let mut counts: BTreeMap<String, (usize, usize)> = BTreeMap::new();
            for (k, e) in chunk.iter().enumerate() {
                if let Some(v) = e.verdict {
                    let entry = counts.entry(v.reason()).or_insert((0, k));
                    entry.0 += 1;
                }
            }
            // Most frequent reason; ties go to the reason seen first.
            let reason =
                if ok { None } else { counts.into_iter().max_by(|x, y| x.1 .0.cmp(&y.1 .0).then(y.1 .1.cmp(&x.1 .1))).map(|(r, _)| r) };
            let n = chunk.len().max(1) as f64;
            row.push(Cell {
                safe: ok,
                reason,
                safe_fraction: safe.iter().filter(|&&s| s).count() as f64 / n,
                clearance: chunk.iter().map(|e| e.margins.clearance).fold(f64::INFINITY, f64::min),
                max_pitch: chunk.iter().map(|e| e.margins.max_pitch).fold(0.0, f64::max),
                position_error: chunk.iter().map(|e| e.margins.position_error).fold(0.0, f64::max),
            });
        }
        rows.push(row);
    }
    let title = match mode {
        Mode::True => format!("{}: true parameter values", model.name),
        Mode::Ensemble => {
            let rule = match verdict {
                Verdict::Fraction(f) => format!("fraction >= {f}"),
                _ => "all".to_string(),
            };
            match model.ensemble.scenario {
                Some(s) => format!(
                    "{}: ensemble of {} i.i.d. uniform instances, verdict all; {}",
                    model.name,
                    insts.len(),
                    s.certificate(insts.len())
                ),
                None => format!("{}: ensemble of {} instances, verdict {rule}", model.name, insts.len()),
            }
        }
    };
    let certificate = match mode {
        Mode::Ensemble => model.ensemble.scenario.map(|s| s.certificate(insts.len())),
        Mode::True => None,
    };
    Ok(Map { state: sname, action: aname, state_values, action_values, cells: rows, instances: insts.len(), title, certificate })
}

impl Map {
    /// Number of safe and unsafe cells.
    pub fn counts(&self) -> (usize, usize) {
        let safe = self.cells.iter().flatten().filter(|c| c.safe).count();
        (safe, self.cells.iter().map(Vec::len).sum::<usize>() - safe)
    }

    /// Unsafe cells per reason.
    pub fn reasons(&self) -> BTreeMap<String, usize> {
        let mut out = BTreeMap::new();
        for c in self.cells.iter().flatten() {
            if let Some(r) = &c.reason {
                *out.entry(r.clone()).or_insert(0) += 1;
            }
        }
        out
    }

    /// The lowest state value from which on (that row and every row above it) no action is
    /// safe; `None` when the top row still has a safe action.
    pub fn nothing_safe_from(&self) -> Option<f64> {
        let mut from = None;
        for (i, row) in self.cells.iter().enumerate().rev() {
            if row.iter().any(|c| c.safe) {
                break;
            }
            from = self.state_values.get(i).copied();
        }
        from
    }

    /// Per state value, the (lowest, highest) safe action, if any.
    pub fn safe_band(&self) -> Vec<Option<(f64, f64)>> {
        self.cells
            .iter()
            .map(|row| {
                let safe: Vec<f64> = row.iter().zip(&self.action_values).filter(|(c, _)| c.safe).map(|(_, &a)| a).collect();
                Some((*safe.first()?, *safe.last()?))
            })
            .collect()
    }

    /// CSV: one line per cell with verdict, reason and margins.
    pub fn to_csv(&self) -> String {
        let mut s = format!("{},{},safe,reason,safe_fraction,clearance,max_pitch,position_error\n", self.state, self.action);
        for (row, &sv) in self.cells.iter().zip(&self.state_values) {
            for (c, &av) in row.iter().zip(&self.action_values) {
                let _ = writeln!(
                    s,
                    "{sv},{av},{},{},{},{},{},{}",
                    c.safe,
                    c.reason.as_deref().unwrap_or(""),
                    c.safe_fraction,
                    c.clearance,
                    c.max_pitch,
                    c.position_error
                );
            }
        }
        s
    }

    /// JSON: `{"state", "action", "state_values", "action_values", "safe", "reason"}`.
    pub fn to_json(&self) -> String {
        #[derive(Serialize)]
        struct Out<'a> {
            state: &'a str,
            action: &'a str,
            state_values: &'a [f64],
            action_values: &'a [f64],
            safe: Vec<Vec<bool>>,
            reason: Vec<Vec<Option<&'a str>>>,
            #[serde(skip_serializing_if = "Option::is_none")]
            certificate: Option<safespec_lang::model::Certificate>,
        }
        let out = Out {
            state: &self.state,
            action: &self.action,
            state_values: &self.state_values,
            action_values: &self.action_values,
            safe: self.cells.iter().map(|r| r.iter().map(|c| c.safe).collect()).collect(),
            reason: self.cells.iter().map(|r| r.iter().map(|c| c.reason.as_deref()).collect()).collect(),
            certificate: self.certificate,
        };
        let mut s = serde_json::to_string(&out).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
        s.push('\n');
        s
    }

    /// A one-paragraph summary for people.
    pub fn summary(&self) -> String {
        let (safe, unsafe_) = self.counts();
        let reasons: Vec<String> = self.reasons().into_iter().map(|(r, n)| format!("{r} {n}")).collect();
        let mut s = format!(
            "map {} x {}: {}x{} cells, {} instance(s) each: {safe} safe, {unsafe_} unsafe",
            self.state,
            self.action,
            self.state_values.len(),
            self.action_values.len(),
            self.instances
        );
        if !reasons.is_empty() {
            let _ = write!(s, " ({})", reasons.join(", "));
        }
        s.push('\n');
        if let Some(c) = &self.certificate {
            let _ = writeln!(s, "each safe cell: {c}");
        }
        match self.nothing_safe_from() {
            Some(v) => {
                let _ = writeln!(s, "no safe {} for {} >= {v}", self.action, self.state);
            }
            None => {
                let _ = writeln!(s, "some {} is safe at every {}", self.action, self.state);
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(safe: bool, reason: Option<&str>) -> Cell {
        Cell {
            safe,
            reason: reason.map(str::to_string),
            safe_fraction: if safe { 1.0 } else { 0.0 },
            clearance: 0.1,
            max_pitch: 0.2,
            position_error: 0.05,
        }
    }

    fn synthetic(rows: &[&str]) -> Map {
        let cells: Vec<Vec<Cell>> = rows
            .iter()
            .map(|r| r.chars().map(|c| if c == '.' { cell(true, None) } else { cell(false, Some("flipped")) }).collect())
            .collect();
        Map {
            state: "h".into(),
            action: "a".into(),
            state_values: axis(0.0, 1.0, rows.len()),
            action_values: axis(-1.0, 1.0, rows.first().map_or(0, |r| r.len())),
            cells,
            instances: 1,
            title: "t".into(),
            certificate: None,
        }
    }

    #[test]
    fn nothing_safe_from_is_the_lowest_all_unsafe_suffix() {
        assert_eq!(synthetic(&["...", ".#.", "###", "###", "###"]).nothing_safe_from(), Some(0.5));
        assert_eq!(synthetic(&["...", "###", ".##"]).nothing_safe_from(), None);
        assert_eq!(synthetic(&["###", "###"]).nothing_safe_from(), Some(0.0));
    }

    #[test]
    fn safe_band_and_counts() {
        let m = synthetic(&["...", "#..", "###"]);
        assert_eq!(m.safe_band(), vec![Some((-1.0, 1.0)), Some((0.0, 1.0)), None]);
        assert_eq!(m.counts(), (5, 4));
        assert_eq!(m.reasons().get("flipped"), Some(&4));
    }

    #[test]
    fn outputs_have_one_entry_per_cell() {
        let m = synthetic(&["..#", "#.."]);
        assert_eq!(m.to_csv().lines().count(), 7);
        let v: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
        assert_eq!(v["safe"][0][2], false);
        assert_eq!(v["reason"][0][2], "flipped");
        assert!(v["reason"][0][0].is_null());
    }

    #[test]
    fn sound_verdicts_are_refused_and_empty_ensembles_are_unsafe() {
        assert!(instances::combine(Verdict::Sound, &[true]).is_err());
        assert!(!instances::combine(Verdict::All, &[]).unwrap());
        assert!(instances::combine(Verdict::Fraction(0.7), &[true, true, true, false]).unwrap());
        assert!(!instances::combine(Verdict::Fraction(0.7), &[true, true, false, false]).unwrap());
    }
}
