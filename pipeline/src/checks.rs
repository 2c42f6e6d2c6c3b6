//! Checks of a compiled artifact (loaded by the runtime) against the compiler's simulators:
//! held-out confusion counts of its safety function, an active search for counterexamples to it
//! (falsification against the cautious ensemble), and unsafe policy rollouts. Outcomes are data;
//! the CLI turns them into reports and exit codes.

use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::{Ensemble, Judgement};
use safespec_compiler::expr::Interval;
use safespec_compiler::rng::SplitMix64;
use safespec_compiler::sim::Simulator;
use safespec_runtime::query::{QueryError, Runtime, SafeSet};
use safespec_search::analytic::AnalyticProblem;

/// Why a check could not be carried out (as opposed to finding a violation).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckError {
    /// The runtime refused a query (shape mismatch between artifact and spec).
    #[error("artifact query: {0}")]
    Query(String),
    /// A simulator or ensemble evaluation failed.
    #[error("simulation: {0}")]
    Sim(String),
}

impl From<QueryError> for CheckError {
    fn from(e: QueryError) -> Self {
        CheckError::Query(e.to_string())
    }
}

/// Confusion counts of a safety function on labelled points (positive = unsafe).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Confusion {
    /// Unsafe points called unsafe.
    pub tp: usize,
    /// Safe points called safe.
    pub tn: usize,
    /// Safe points called unsafe.
    pub fp: usize,
    /// Unsafe points called safe: the count that must be zero.
    pub fn_: usize,
    /// The first false negative, features in state-then-action order.
    pub first_fn: Option<Vec<f64>>,
}

impl Confusion {
    /// (TP + TN) / all, if there are points.
    #[expect(clippy::cast_precision_loss, reason = "counts")]
    pub fn accuracy(&self) -> Option<f64> {
        let n = self.tp + self.tn + self.fp + self.fn_;
        (n > 0).then(|| (self.tp + self.tn) as f64 / n as f64)
    }

    /// TP / (TP + FP), if anything was called unsafe.
    #[expect(clippy::cast_precision_loss, reason = "counts")]
    pub fn precision(&self) -> Option<f64> {
        (self.tp + self.fp > 0).then(|| self.tp as f64 / (self.tp + self.fp) as f64)
    }
}

/// Count how the artifact's safety function labels `points` (`n_state` state values, then the
/// actions) against `is_unsafe`.
pub fn confusion(rt: &Runtime, points: &[Vec<f64>], is_unsafe: &[bool], n_state: usize) -> Result<Confusion, CheckError> {
    let mut c = Confusion::default();
    for (x, bad) in points.iter().zip(is_unsafe) {
        let (s, a) = x.split_at(n_state.min(x.len()));
        match (*bad, rt.is_safe(s, a)?) {
            (true, true) => {
                c.fn_ += 1;
                if c.first_fn.is_none() {
                    c.first_fn = Some(x.clone());
                }
            }
            (true, false) => c.tp += 1,
            (false, true) => c.tn += 1,
            (false, false) => c.fp += 1,
        }
    }
    Ok(c)
}

/// A regular grid with `n` points per axis over `ranges` (ends included), at most
/// `max_points` in all (fewer per axis when the product would exceed it).
pub fn grid_points(ranges: &[(f64, f64)], n: u32, max_points: usize) -> Vec<Vec<f64>> {
    let d = u32::try_from(ranges.len().max(1)).unwrap_or(u32::MAX);
    // The largest k with k^d ≤ max_points (the float root only estimates it).
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small positive counts")]
    let mut cap = ((max_points as f64).powf(1.0 / f64::from(d)).floor() as u32).saturating_add(1);
    while cap > 2 && (cap as usize).checked_pow(d).is_none_or(|v| v > max_points) {
        cap -= 1;
    }
    let per = n.clamp(2, cap);
    let mut pts: Vec<Vec<f64>> = vec![Vec::new()];
    for (lo, hi) in ranges {
        let mut next = Vec::with_capacity(pts.len() * per as usize);
        for p in &pts {
            for k in 0..per {
                let mut q = p.clone();
                q.push(if k + 1 == per { *hi } else { lo + (hi - lo) * f64::from(k) / f64::from(per - 1) });
                next.push(q);
            }
        }
        pts = next;
    }
    pts
}

/// What falsification found.
#[derive(Debug, Clone, PartialEq)]
pub struct Falsified {
    /// Points the artifact calls safe that the ensemble judged.
    pub judged: usize,
    /// Of those, the ones the ensemble calls unsafe.
    pub found: usize,
    /// The first counterexample (features), its judgement, and whether a second judgement
    /// agreed (replay).
    pub first: Option<(Vec<f64>, Judgement, bool)>,
}

/// Candidates drawn per falsification judgement.
pub const FALSIFY_POOL: usize = 4;

/// Search for points the artifact calls safe that the cautious ensemble calls unsafe: a seeded
/// pool over states × actions (for one action, drawn inside the artifact's safe set and at its
/// interval ends), of which half the budget goes to the points nearest the artifact's boundary
/// and half to the rest in draw order.
pub fn falsify(rt: &Runtime, ens: &Ensemble<'_>, budget: usize, seed: u64) -> Result<Falsified, CheckError> {
    let vars = &rt.artifact().variables;
    let ranges: Vec<(f64, f64)> = vars.states.iter().chain(&vars.actions).map(|r| (r.lo, r.hi)).collect();
    let ds = vars.states.len();
    let mut rng = SplitMix64::new(seed, 0x5AFE);
    let action_ranges = ranges.get(ds..).unwrap_or_default();
    let mut called_safe: Vec<(f64, usize, Vec<f64>)> = Vec::new();
    for draw in 0..budget.saturating_mul(FALSIFY_POOL) {
        let mut x: Vec<f64> = ranges.iter().map(|(lo, hi)| lo + (hi - lo) * rng.next_f64()).collect();
        if let ([_], Some(s)) = (vars.actions.as_slice(), x.get(..ds)) {
            if let Ok(SafeSet::Intervals(iv)) = rt.safe_actions(s) {
                #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "index below len")]
                let pick = iv.get(((rng.next_f64() * iv.len() as f64) as usize).min(iv.len().saturating_sub(1)));
                if let (Some([lo, hi]), Some(u)) = (pick, x.get_mut(ds)) {
                    let t = rng.next_f64();
                    *u = if t < 0.25 {
                        *lo
                    } else if t < 0.5 {
                        *hi
                    } else {
                        lo + (hi - lo) * rng.next_f64()
                    };
                }
            }
        }
        let (s, a) = x.split_at(ds);
        if rt.is_safe(s, a)? {
            called_safe.push((boundary_distance(rt, s, a, action_ranges), draw, x));
        }
    }
    called_safe.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
    let split = (budget / 2).min(called_safe.len());
    let mut rest = called_safe.split_off(split);
    rest.sort_by_key(|p| p.1);
    let picks: Vec<Vec<f64>> = called_safe.into_iter().chain(rest).take(budget).map(|p| p.2).collect();
    let mut out = Falsified { judged: picks.len(), found: 0, first: None };
    for x in picks {
        let (s, a) = x.split_at(ds);
        let j = ens.judge(s, a).map_err(|e| CheckError::Sim(e.to_string()))?;
        if !j.safe {
            out.found += 1;
            if out.first.is_none() {
                let again = ens.judge(s, a).map_err(|e| CheckError::Sim(e.to_string()))?;
                out.first = Some((x.clone(), j, !again.safe));
            }
        }
    }
    Ok(out)
}

/// How close a safe-called point is to the artifact's boundary: a classifier's margin below its
/// threshold, or for an action table the distance (relative to the range) to the nearest end of
/// the safe set along the action axis.
pub fn boundary_distance(rt: &Runtime, s: &[f64], a: &[f64], action_ranges: &[(f64, f64)]) -> f64 {
    if let Some(m) = rt.classifier_margin(s, a) {
        return m;
    }
    let ([u], [(lo, hi)]) = (a, action_ranges) else { return 0.0 };
    let w = (hi - lo).max(f64::MIN_POSITIVE);
    match rt.safe_actions(s) {
        Ok(SafeSet::Intervals(iv)) => iv.iter().flat_map(|i| [i[0], i[1]]).map(|e| (e - u).abs() / w).fold(f64::INFINITY, f64::min),
        _ => 0.0,
    }
}

/// Parameters to probe for a policy counterexample: the box's centre, its corners (first ten
/// axes) and a 65-point sweep along each axis through the centre.
pub fn probe_params(bounds: &[Interval]) -> Vec<Vec<f64>> {
    let mid: Vec<f64> = bounds.iter().map(Interval::mid).collect();
    let mut out = vec![mid.clone()];
    let d = bounds.len().min(10);
    for mask in 0..(1usize << d) {
        out.push(bounds.iter().enumerate().map(|(i, b)| if i < d && (mask >> i) & 1 == 1 { b.hi } else { b.lo }).collect());
    }
    for (i, b) in bounds.iter().enumerate() {
        for k in 0..=64 {
            let mut p = mid.clone();
            if let Some(x) = p.get_mut(i) {
                *x = b.lo + b.width() * f64::from(k) / 64.0;
            }
            out.push(p);
        }
    }
    out
}

/// A rollout: `(state, action)` per step.
pub type Trace = Vec<(Vec<f64>, Vec<f64>)>;

/// Roll the policy `theta` out from `s0` under parameters `p` for `horizon` steps; `Some(trace)`
/// when a step ends unsafe (the trace ends with that step).
pub fn unsafe_rollout(
    sim: &AnalyticSim,
    problem: &AnalyticProblem<'_>,
    s0: &[f64],
    p: &[f64],
    theta: &[f64],
    horizon: usize,
) -> Result<Option<Trace>, CheckError> {
    let mut s = s0.to_vec();
    let mut trace = Vec::new();
    for _ in 0..horizon {
        let a = problem.action_at(&s, theta).map_err(|e| CheckError::Sim(e.to_string()))?;
        let out = sim.step(&s, &a, p).map_err(|e| CheckError::Sim(e.to_string()))?;
        trace.push((s.clone(), a));
        if !out.is_safe() {
            return Ok(Some(trace));
        }
        s = out.next;
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_points_cover_the_box_and_respect_the_cap() {
        let g = grid_points(&[(0.0, 1.0), (-2.0, 2.0)], 5, 1_000_000);
        assert_eq!(g.len(), 25);
        assert_eq!(g.first().unwrap(), &vec![0.0, -2.0]);
        assert_eq!(g.last().unwrap(), &vec![1.0, 2.0]);
        assert_eq!(grid_points(&[(0.0, 1.0); 3], 100, 1000).len(), 1000);
    }

    #[test]
    fn confusion_rates_are_undefined_without_points() {
        let c = Confusion::default();
        assert_eq!((c.accuracy(), c.precision()), (None, None));
        let c = Confusion { tp: 3, tn: 5, fp: 1, fn_: 1, first_fn: None };
        assert_eq!(c.accuracy(), Some(0.8));
        assert_eq!(c.precision(), Some(0.75));
    }

    #[test]
    fn probes_include_corners_and_centre() {
        let b = [Interval::new(0.5, 10.0)];
        let p = probe_params(&b);
        assert!(p.contains(&vec![0.5]) && p.contains(&vec![10.0]) && p.contains(&vec![5.25]));
    }
}
