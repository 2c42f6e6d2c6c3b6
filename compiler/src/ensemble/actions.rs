//! Safe action sets for continuous actions.
//!
//! For one action variable and a simulator with an interval view, the safe set is a union of
//! closed intervals found by branch-and-bound over the action range: an interval is kept only
//! when interval arithmetic *proves* it safe. Under the cautious verdicts (`all`, `sound`) the
//! proof covers every parameter value in the plausible box — not just the sampled instances —
//! so a reported interval never contains an action that is unsafe for any plausible parameter.
//! Under `fraction >= s` (which by design tolerates unsafe instances) each instance's set is
//! proven separately and the actions covered by at least ⌈s·n⌉ of them are kept. Pieces
//! narrower than the tolerance that cannot be proven are dropped (cautious). For several action
//! variables, or simulators without an interval view, the set is *sampled*: grid points judged
//! one by one, reported as points, never as intervals.

use super::{Ensemble, EnsembleError};
use crate::expr::{widest_relative, Interval};
use crate::sim::{BoxSafety, IntervalSimulator, Simulator};
use rayon::prelude::*;
use safespec_lang::model::Verdict;

/// How a safe action set was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Bisection with interval proofs over the action range.
    Intervals,
    /// Judged at grid points only.
    Sampled,
}

/// Tuning of the safe-action search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionSettings {
    /// Smallest action interval worth splitting, relative to the action range.
    pub rel_tolerance: f64,
    /// At most this many interval evaluations per safe-set computation (per instance in
    /// `all` / `fraction` mode); what is left undecided then is dropped (cautious).
    pub max_evaluations: usize,
    /// Grid points for sampled sets: per axis for one action, in total for several.
    pub samples: usize,
}

impl Default for ActionSettings {
    fn default() -> Self {
        ActionSettings { rel_tolerance: 1e-9, max_evaluations: 200_000, samples: 4096 }
    }
}

/// The safe actions of one state.
#[derive(Debug, Clone, PartialEq)]
pub struct SafeActions {
    /// How the set was computed.
    pub method: Method,
    /// Which verdict rule labelled it.
    pub verdict: Verdict,
    /// True when the intervals are proven for every parameter in the plausible box (`all`,
    /// `sound`); false when proven per instance (`fraction`) or only sampled.
    pub over_box: bool,
    /// For [`Method::Intervals`]: disjoint sorted closed intervals of safe actions.
    pub intervals: Option<Vec<Interval>>,
    /// For [`Method::Sampled`]: the safe grid points.
    pub samples: Vec<Vec<f64>>,
}

impl SafeActions {
    /// The largest safe action (one action variable only).
    pub fn max_safe(&self) -> Option<f64> {
        match &self.intervals {
            Some(iv) => iv.last().map(|i| i.hi),
            None => self
                .samples
                .iter()
                .filter_map(|s| s.first().copied())
                .reduce(f64::max)
                .filter(|_| self.samples.iter().all(|s| s.len() == 1)),
        }
    }

    /// The safe action nearest to `target` (Euclidean), if any action is safe.
    pub fn nearest(&self, target: &[f64]) -> Option<Vec<f64>> {
        if let (Some(iv), [t]) = (&self.intervals, target) {
            return iv.iter().map(|i| t.clamp(i.lo, i.hi)).min_by(|a, b| (a - t).abs().total_cmp(&(b - t).abs())).map(|v| vec![v]);
        }
        let dist = |s: &[f64]| s.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
        self.samples.iter().min_by(|a, b| dist(a).total_cmp(&dist(b))).cloned()
    }

    /// True when no action is safe.
    pub fn is_empty(&self) -> bool {
        self.intervals.as_ref().map_or(self.samples.is_empty(), Vec::is_empty)
    }
}

/// Merge sorted-or-not closed intervals into disjoint sorted ones.
pub fn merge(mut v: Vec<Interval>) -> Vec<Interval> {
    v.sort_by(|a, b| a.lo.total_cmp(&b.lo));
    let mut out: Vec<Interval> = Vec::with_capacity(v.len());
    for i in v {
        match out.last_mut() {
            Some(last) if i.lo <= last.hi => last.hi = last.hi.max(i.hi),
            _ => out.push(i),
        }
    }
    out
}

/// Points covered by at least `k` of the interval sets (closed intervals, `k ≥ 1`).
pub fn covered_by_at_least(sets: &[Vec<Interval>], k: usize) -> Vec<Interval> {
    let mut events: Vec<(f64, i32)> = Vec::new();
    for s in sets {
        for i in s {
            events.push((i.lo, 1));
            events.push((i.hi, -1));
        }
    }
    // Starts before ends at the same coordinate: closed intervals touching at a point overlap.
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
    let k = i64::try_from(k.max(1)).unwrap_or(i64::MAX);
    let mut count = 0i64;
    let mut start = None;
    let mut out = Vec::new();
    for (x, d) in events {
        count += i64::from(d);
        if d > 0 && count == k && start.is_none() {
            start = Some(x);
        }
        if d < 0 && count == k - 1 {
            if let Some(s) = start.take() {
                out.push(Interval { lo: s, hi: x });
            }
        }
    }
    merge(out)
}

/// The proven-safe part of `range` for `state` and every parameter in `params`. (`_sim`, the
/// point simulator, is kept for signature stability; the proof needs only `isim`.)
///
/// A branch-and-bound over action sub-intervals, each carrying the parameter sub-boxes not yet
/// proven safe for it (a sub-interval inherits its parent's list: what is safe for a wider
/// action interval stays safe). A parameter box is split only when the action interval is
/// proven safe at the box's midpoint (so the box's width is what blocks the proof); an
/// interval proven unsafe there is dead. An action interval is kept when its list empties, dropped
/// when some box is proven unsafe for all of it or when it is narrower than the tolerance.
pub fn proven_safe_intervals(
    isim: &dyn IntervalSimulator,
    _sim: &dyn Simulator,
    state: &[f64],
    range: Interval,
    params: &[Interval],
    settings: ActionSettings,
) -> Vec<Interval> {
    let s: Vec<Interval> = state.iter().map(|v| Interval::point(*v)).collect();
    proven_safe_intervals_over(isim, &s, range, params, settings)
}

/// [`proven_safe_intervals`] over a whole box of states: the intervals returned are proven safe
/// for every state in `state`, every action in them and every parameter in `params`. Used for
/// the action tables of compiled artifacts, whose cells must hold for every state they cover.
pub fn proven_safe_intervals_over(
    isim: &dyn IntervalSimulator,
    s: &[Interval],
    range: Interval,
    params: &[Interval],
    settings: ActionSettings,
) -> Vec<Interval> {
    let range_w = range.width().max(f64::MIN_POSITIVE);
    let tol = settings.rel_tolerance * range_w;
    let w0: Vec<f64> = params.iter().map(Interval::width).collect();
    let rel_p = |b: &[Interval]| widest_relative(b, &w0);
    let mut out = Vec::new();
    let mut stack: Vec<(Interval, Vec<Vec<Interval>>)> = vec![(range, vec![params.to_vec()])];
    let mut spent = 0usize;
    while let Some((a, ps)) = stack.pop() {
        // Parameter splits allowed for this action interval before splitting the interval itself.
        let mut splits_left = 16 + 2 * ps.len();
        let mut todo = ps;
        let mut unknown = Vec::new();
        let mut dead = false;
        while let Some(b) = todo.pop() {
            spent += 1;
            if spent > settings.max_evaluations {
                return merge(out);
            }
            match isim.classify(s, &[a], &b) {
                BoxSafety::Safe => {}
                BoxSafety::Unsafe => {
                    dead = true;
                    break;
                }
                BoxSafety::Unknown => {
                    // Is the parameter box's width to blame? Look at its midpoint alone: if the
                    // whole action interval is unsafe there, the interval is dead; if it is safe
                    // there, splitting the parameter box can help; otherwise the action interval
                    // itself must be split.
                    let mid: Vec<Interval> = b.iter().map(|x| Interval::point(x.mid())).collect();
                    spent += 1;
                    match isim.classify(s, &[a], &mid) {
                        BoxSafety::Unsafe => {
                            dead = true;
                            break;
                        }
                        BoxSafety::Safe => match rel_p(&b) {
                            Some((i, rp)) if rp > MIN_REL_PARAM && splits_left > 0 => {
                                splits_left -= 1;
                                let Some((l, r)) = b.get(i).map(Interval::split) else { continue };
                                let mut left = b.clone();
                                let mut right = b;
                                if let (Some(x), Some(y)) = (left.get_mut(i), right.get_mut(i)) {
                                    *x = l;
                                    *y = r;
                                }
                                todo.push(right);
                                todo.push(left);
                            }
                            _ => unknown.push(b),
                        },
                        BoxSafety::Unknown => unknown.push(b),
                    }
                }
            }
        }
        if dead {
            continue;
        }
        if unknown.is_empty() {
            out.push(a);
        } else if a.width() > tol {
            let (l, r) = a.split();
            stack.push((r, unknown.clone()));
            stack.push((l, unknown));
        }
    }
    merge(out)
}

/// Parameter boxes are not split below this fraction of the plausible box.
const MIN_REL_PARAM: f64 = 1e-7;

fn grid(bounds: &[Interval], total: usize) -> Vec<Vec<f64>> {
    let d = bounds.len().max(1);
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small positive counts")]
    let per = ((total as f64).powf(1.0 / d as f64).floor() as usize).max(2);
    let mut pts: Vec<Vec<f64>> = vec![Vec::new()];
    for b in bounds {
        let mut next = Vec::new();
        for p in &pts {
            for k in 0..per {
                #[expect(clippy::cast_precision_loss, reason = "small counts")]
                let t = k as f64 / (per - 1) as f64;
                let mut q = p.clone();
                q.push(if k + 1 == per { b.hi } else { b.lo + t * (b.hi - b.lo) });
                next.push(q);
            }
        }
        pts = next;
    }
    pts
}

/// The safe actions of `state` over the action box `actions`, as the ensemble judges them.
pub fn safe_actions(
    ens: &Ensemble<'_>,
    state: &[f64],
    actions: &[Interval],
    settings: ActionSettings,
) -> Result<SafeActions, EnsembleError> {
    let verdict = ens.verdict;
    if let (Some(isim), [range]) = (ens.sim.interval(), actions) {
        let over_box = !matches!(verdict, Verdict::Fraction(_));
        let sets: Vec<Vec<Interval>> = if over_box {
            vec![proven_safe_intervals(isim, ens.sim, state, *range, &ens.bounds, settings)]
        } else {
            ens.instances
                .par_iter()
                .map(|p| {
                    let b: Vec<Interval> = p.iter().map(|v| Interval::point(*v)).collect();
                    proven_safe_intervals(isim, ens.sim, state, *range, &b, settings)
                })
                .collect()
        };
        let n = sets.len();
        let k = match verdict {
            Verdict::All | Verdict::Sound => n,
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small counts")]
            Verdict::Fraction(s) => ((s * n as f64 - 1e-9).ceil().max(1.0) as usize).min(n),
        };
        let intervals = if n == 0 { Vec::new() } else { covered_by_at_least(&sets, k) };
        return Ok(SafeActions { method: Method::Intervals, verdict, over_box, intervals: Some(intervals), samples: Vec::new() });
    }
    if verdict == Verdict::Sound && ens.sim.interval().is_none() {
        return Err(EnsembleError::SoundUnavailable);
    }
    let total = if actions.len() == 1 { settings.samples.min(1025) } else { settings.samples };
    let mut samples = Vec::new();
    for a in grid(actions, total) {
        if ens.judge(state, &a)?.safe {
            samples.push(a);
        }
    }
    Ok(SafeActions { method: Method::Sampled, verdict, over_box: false, intervals: None, samples })
}
