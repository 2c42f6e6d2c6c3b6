//! Robust verification of interval MDPs ([`safespec_compiler::mdp::interval`]): every
//! state–action pair has, per successor, a probability interval, and *nature* picks the
//! distribution inside the intervals at every step (the uncoupled, interval-MDP semantics).
//!
//! The scheduler optimises in its direction (`Pmax` / `Pmin`); nature is adversarial to the
//! property's bound (it maximises for `P <= b`, minimises for `P >= b`). The inner problem —
//! the extreme of `Σ p_t v_t` over `{lower ≤ p ≤ upper, Σ p = 1}` — is solved greedily: start
//! from the lower ends, sort the successors by value (best for nature first) and hand out the
//! remaining mass in that order up to each upper end ([`inner`], O(n log n)).
//!
//! Sound bounds:
//! - the **lower** bound is robust value iteration from below (Gauss–Seidel, every update
//!   rounded down, so every iterate is a proven lower bound of the least fixpoint, which is
//!   the reachability value for any combination of directions);
//! - the **upper** bound comes from the plain verifier ([`crate::solve::reach`], with its end
//!   components, interval iteration and policy iteration) on a plain MDP derived from the
//!   interval model: nature's distributions become choices (the vertices of each polytope,
//!   [`vertices`]) when nature and scheduler optimise in the same direction or the
//!   scheduler's choices are fixed to the robust iteration's, and nature is fixed to its
//!   greedy distributions when it plays against a maximising scheduler. Each derived model's
//!   value bounds the robust value from the right side (see [`robust_reach`]);
//! - step-bounded objectives are `k` robust steps, rounded down for the lower and up for
//!   the upper bound.
//!
//! The status follows the plain verifier: exact when the bounds are the same number,
//! converged when they met within ε, unknown otherwise (only `[lower, upper]` is known).
//! Probabilities of a vertex are floating-point numbers: as in the plain verifier, bounds are
//! those of the model with these floating-point probabilities.

use crate::graph::Preds;
use crate::solve::{self, Method, Quantity, Reach, SolveOptions};
use safespec_compiler::mdp::interval::Intervals;
use safespec_compiler::mdp::{Mdp, OptDir};
use serde::Serialize;

/// Most successors with a proper interval (`lower < upper`) whose vertices are enumerated
/// exactly (`k!` orders); beyond it the upper ends are dropped, a sound superset polytope
/// with `k` vertices.
pub const MAX_FREE_SUCCESSORS: usize = 6;

/// An interval MDP: the structure and one box's intervals.
#[derive(Debug, Clone, Copy)]
pub struct IntervalModel<'a> {
    /// States, choices, successors (its `prob` entries are not read).
    pub mdp: &'a Mdp,
    /// Per-transition probability intervals.
    pub intervals: &'a Intervals,
}

/// The greedy solution of the inner problem for one choice: the distribution and the
/// bounds of its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Inner {
    /// Probability per transition of the choice (in transition order).
    pub dist: Vec<f64>,
    /// A proven lower bound of the extreme value.
    pub lower: f64,
    /// A proven upper bound of the extreme value.
    pub upper: f64,
}

/// The extreme (`nature = Max`: maximum, `Min`: minimum) of `Σ p_j v_j` over the
/// distributions `p` with `lower_j ≤ p_j ≤ upper_j`, `Σ p_j = 1`, values `v_j` in `[0, 1]`,
/// by the greedy rule; `order` is scratch space. The bounds account for the rounding of the
/// distribution and of the sum.
pub fn inner(lower: &[f64], upper: &[f64], values: &[f64], nature: OptDir, order: &mut Vec<usize>) -> Inner {
    let mut dist = Vec::new();
    let (lo, hi) = inner_into(lower, upper, values, nature, order, &mut dist);
    Inner { dist, lower: lo, upper: hi }
}

/// [`inner`] into a reused buffer: the distribution is left in `dist`, the bounds returned.
fn inner_into(lower: &[f64], upper: &[f64], values: &[f64], nature: OptDir, order: &mut Vec<usize>, dist: &mut Vec<f64>) -> (f64, f64) {
    let k = lower.len().min(upper.len()).min(values.len());
    dist.clear();
    dist.extend(lower.iter().take(k).copied());
    let mut rest = 1.0 - dist.iter().sum::<f64>();
    let mut adjusted = false;
    if rest > 0.0 {
        order.clear();
        order.extend(0..k);
        let v = |j: usize| values.get(j).copied().unwrap_or(0.0);
        match nature {
            OptDir::Max => order.sort_by(|&a, &b| v(b).total_cmp(&v(a)).then(a.cmp(&b))),
            OptDir::Min => order.sort_by(|&a, &b| v(a).total_cmp(&v(b)).then(a.cmp(&b))),
        }
        for &j in order.iter() {
            if rest <= 0.0 {
                break;
            }
            let (Some(p), Some(&hi)) = (dist.get_mut(j), upper.get(j)) else { continue };
            let add = (hi - *p).max(0.0).min(rest);
            if add > 0.0 {
                *p += add;
                rest -= add;
                adjusted = true;
            }
        }
    }
    let (lo, hi) = crate::rounding::enclose(0.0, dist.iter().zip(values).map(|(&p, &v)| (p, v)));
    let vmax = values.iter().take(k).copied().fold(0.0f64, f64::max);
    let mass: f64 = dist.iter().sum();
    let mut err = (1.0 - mass).abs();
    if adjusted {
        err += 4.0 * (k as f64 + 1.0) * f64::EPSILON;
    }
    let slack = err * vmax;
    let (lower_v, upper_v) =
        if slack == 0.0 { (lo, hi) } else { (crate::rounding::next_down(lo - slack), crate::rounding::next_up(hi + slack)) };
    (lower_v.clamp(0.0, 1.0), upper_v.clamp(0.0, 1.0))
}

/// The distinct vertices of the polytope `{lower ≤ p ≤ upper, Σ p = 1}` (one distribution
/// per vertex, in transition order), found as the greedy fill of every order of the
/// successors with a proper interval. With more than [`MAX_FREE_SUCCESSORS`] of them, the
/// vertices of the larger polytope `{p ≥ lower, Σ p = 1}` instead (all spare mass to one
/// successor): every distribution of the true polytope is a mix of those, so a maximum over
/// them is still an upper bound.
pub fn vertices(lower: &[f64], upper: &[f64]) -> Vec<Vec<f64>> {
    let k = lower.len().min(upper.len());
    let base: Vec<f64> = lower.iter().take(k).copied().collect();
    let rest = 1.0 - base.iter().sum::<f64>();
    let free: Vec<usize> = (0..k).filter(|&j| upper.get(j).zip(lower.get(j)).is_some_and(|(h, l)| h > l)).collect();
    if rest <= 0.0 || free.is_empty() {
        return vec![base];
    }
    let mut out: Vec<Vec<f64>> = Vec::new();
    if free.len() > MAX_FREE_SUCCESSORS {
        for &j in &free {
            let mut p = base.clone();
            if let Some(x) = p.get_mut(j) {
                *x += rest;
            }
            out.push(p);
        }
        return out;
    }
    let mut perm = free.clone();
    loop {
        let mut p = base.clone();
        let mut r = rest;
        for &j in &perm {
            let (Some(x), Some(&hi)) = (p.get_mut(j), upper.get(j)) else { continue };
            let add = (hi - *x).max(0.0).min(r);
            *x += add;
            r -= add;
        }
        if !out.contains(&p) {
            out.push(p);
        }
        if !next_permutation(&mut perm) {
            break;
        }
    }
    out
}

/// Step `v` to its next lexicographic permutation; `false` after the last.
fn next_permutation(v: &mut [usize]) -> bool {
    let n = v.len();
    if n < 2 {
        return false;
    }
    let Some(i) = (0..n - 1).rev().find(|&i| v.get(i) < v.get(i + 1)) else { return false };
    let Some(j) = (i + 1..n).rev().find(|&j| v.get(i) < v.get(j)) else { return false };
    v.swap(i, j);
    if let Some(tail) = v.get_mut(i + 1..) {
        tail.reverse();
    }
    true
}

/// Bounds per state of a robust objective, with the scheduler's choices of the robust
/// iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustSolution {
    /// Proven lower bound per state.
    pub lower: Vec<f64>,
    /// Proven upper bound per state.
    pub upper: Vec<f64>,
    /// Per state, the scheduler's choice of the last robust sweep.
    pub policy: Vec<u32>,
    /// Relative precision asked for.
    pub epsilon: f64,
    /// Robust sweeps performed.
    pub sweeps: u64,
    /// What decided the upper bound.
    pub method: Method,
}

impl RobustSolution {
    /// The quantity at state `s`.
    pub fn at(&self, s: usize) -> Quantity {
        let lo = self.lower.get(s).copied().unwrap_or(0.0);
        let hi = self.upper.get(s).copied().unwrap_or(1.0);
        Quantity::from_bounds(lo, hi.max(lo), self.epsilon, self.method)
    }

    /// The extreme over the initial states (`max`: the largest value, else the smallest),
    /// as [`crate::solve::Solution::over_initial`].
    pub fn over_initial(&self, mdp: &Mdp, max: bool) -> Quantity {
        let mut it = mdp.initial.iter().map(|&s| self.at(s as usize));
        let Some(first) = it.next() else { return self.at(0) };
        let (lower, upper) =
            it.fold(
                (first.lower, first.upper),
                |(lo, hi), b| {
                    if max {
                        (lo.max(b.lower), hi.max(b.upper))
                    } else {
                        (lo.min(b.lower), hi.min(b.upper))
                    }
                },
            );
        Quantity::from_bounds(lower, upper, self.epsilon, self.method)
    }
}

/// Statistics and knobs of robust value iteration.
#[derive(Debug, Clone, Copy)]
pub struct RobustOptions {
    /// The plain solver's options (ε, budgets) for the derived plain models.
    pub solve: SolveOptions,
    /// Most robust sweeps of the lower iteration.
    pub max_sweeps: u64,
}

impl Default for RobustOptions {
    fn default() -> Self {
        RobustOptions { solve: SolveOptions::default(), max_sweeps: 100_000 }
    }
}

/// The values and choices of `k` robust steps (`steps = Some(k)`, rounded down for
/// `up = false`, else up) or of robust iteration from below until it settles (`None`,
/// rounded down), Gauss–Seidel.
#[expect(
    clippy::indexing_slicing,
    reason = "per-state vectors have one entry per state; transitions index the interval arrays (same length as succ)"
)]
#[expect(clippy::too_many_arguments, reason = "the iteration's mode (steps, rounding, warm start, budget) in one private kernel")]
fn iterate(
    m: &IntervalModel<'_>,
    q: &Reach<'_>,
    nature: OptDir,
    steps: Option<u32>,
    up: bool,
    start: Option<Vec<f64>>,
    budget: u64,
    opts: &RobustOptions,
) -> (Vec<f64>, Vec<u32>, u64) {
    let mdp = m.mdp;
    let n = mdp.num_states();
    let fixed = |s: usize| q.target[s] || q.stay.is_some_and(|st| !st[s]);
    // Both iterations start from the target's indicator (an unbounded one only goes up; it
    // may continue from earlier proven lower bounds, `start`).
    let mut x: Vec<f64> = start.unwrap_or_else(|| (0..n).map(|s| if q.target[s] { 1.0 } else { 0.0 }).collect());
    let mut policy = vec![0u32; n];
    let mut order = Vec::new();
    let mut vals: Vec<f64> = Vec::new();
    let mut dist: Vec<f64> = Vec::new();
    let better = |a: f64, b: f64| match q.opt {
        OptDir::Max => a > b,
        OptDir::Min => a < b,
    };
    let budget = steps.map_or(budget, u64::from);
    let mut sweeps = 0;
    let mut next = x.clone();
    while sweeps < budget {
        sweeps += 1;
        let mut change = 0.0f64;
        // Backwards: states are numbered in exploration order from the initial states, so
        // successors mostly come later and a backward Gauss–Seidel sweep carries values
        // from the targets towards the start in one pass (any order is sound).
        for s in (0..n).rev() {
            if fixed(s) {
                continue;
            }
            let src = if steps.is_some() { &x } else { &next };
            let mut best: Option<(f64, u32)> = None;
            for c in mdp.choices(s) {
                let tr = mdp.transitions(c);
                vals.clear();
                vals.extend(mdp.succ[tr.clone()].iter().map(|&t| src[t as usize]));
                let (lo, hi) = inner_into(&m.intervals.lower[tr.clone()], &m.intervals.upper[tr], &vals, nature, &mut order, &mut dist);
                let v = if up { hi } else { lo };
                // Choice numbers fit `u32` (the MDP's offsets are `u32`).
                if best.is_none_or(|(b, _)| better(v, b)) {
                    best = Some((v, c as u32));
                }
            }
            let (v, c) = best.unwrap_or((0.0, 0));
            policy[s] = c;
            // From below, a sweep never lowers a bound (the maximum of two proven lower
            // bounds is one).
            let v = if steps.is_some() { v } else { v.max(next[s]) };
            change = change.max((v - next[s]).abs());
            next[s] = v;
        }
        if steps.is_some() {
            std::mem::swap(&mut x, &mut next);
            next.clone_from(&x);
        } else if change <= opts.solve.epsilon * 1e-2 {
            // The bounds come from the derived plain models; the iteration only has to point
            // the scheduler and nature the right way.
            break;
        }
    }
    let out = if steps.is_some() { x } else { next };
    (out, policy, sweeps)
}

/// A plain MDP derived from the interval model: per state, the choices `choices(s)` (all of
/// them, or the scheduler's one), each as every vertex of its polytope (`fixed = None`) or
/// as one given distribution per choice (`fixed = Some(dists)`, indexed by choice).
#[expect(clippy::indexing_slicing, reason = "choices and transitions come from the MDP; dists has one entry per choice")]
fn derived(m: &IntervalModel<'_>, only: Option<&[u32]>, fixed: Option<&[Vec<f64>]>) -> Mdp {
    let mdp = m.mdp;
    let mut out = mdp.without_choices();
    for s in 0..mdp.num_states() {
        out.choice_start.push(out.choice_action.len() as u32);
        let chosen: Vec<usize> = match only {
            Some(p) => vec![p[s] as usize],
            None => mdp.choices(s).collect(),
        };
        for c in chosen {
            let tr = mdp.transitions(c);
            let dists = match fixed {
                Some(d) => vec![d[c].clone()],
                None => vertices(&m.intervals.lower[tr.clone()], &m.intervals.upper[tr.clone()]),
            };
            for d in dists {
                for (&t, &p) in mdp.succ[tr.clone()].iter().zip(&d) {
                    if p > 0.0 {
                        out.succ.push(t);
                        out.prob.push(p);
                    }
                }
                // At most `MAX_FREE_SUCCESSORS!` vertices per choice: counts stay far below
                // 2^32 for the models this is used on (validated below).
                out.trans_start.push(out.succ.len() as u32);
                out.choice_action.push(mdp.choice_action[c]);
            }
        }
    }
    out.choice_start.push(out.choice_action.len() as u32);
    out
}

/// Robust reachability `stay U target` (`F<=k` with `steps`): the scheduler optimises in
/// `q.opt`, nature in `nature`. Bounds (see the module docs), with `σ*` the robust
/// iteration's scheduler and `ν*` nature's greedy distributions at its values:
/// - same direction: the derived model with every vertex as a choice is solved by the
///   plain verifier in that direction, both bounds;
/// - scheduler `Min`, nature `Max`: upper — the scheduler fixed to `σ*`, every vertex a
///   choice, maximised (`σ*` is one candidate of the minimum); lower — nature fixed to `ν*`,
///   minimised over schedulers (`min_σ P(σ, ν*) ≤ min_σ max_ν P(σ, ν)`);
/// - scheduler `Max`, nature `Min`: upper — nature fixed to `ν*`, maximised; lower — the
///   scheduler fixed to `σ*`, every vertex a choice, minimised.
///
/// The lower bound is also at least the robust iteration from below.
#[expect(clippy::indexing_slicing, reason = "per-state vectors have one entry per state; transitions index the interval arrays")]
pub fn robust_reach(m: &IntervalModel<'_>, q: &Reach<'_>, nature: OptDir, steps: Option<u32>, opts: &RobustOptions) -> RobustSolution {
    let mdp = m.mdp;
    let eps = opts.solve.epsilon;
    if let Some(k) = steps {
        let (lower, policy, sweeps) = iterate(m, q, nature, Some(k), false, None, 0, opts);
        let (upper, _, _) = iterate(m, q, nature, Some(k), true, None, 0, opts);
        return RobustSolution { lower, upper, policy, epsilon: eps, sweeps, method: Method::StepIteration };
    }
    // Rounds: robust iteration (warm-started), then the derived plain models; a round whose
    // bounds have not met at the initial states gets four times the sweeps, up to the budget.
    let mut budget = INITIAL_SWEEPS.min(opts.max_sweeps);
    let mut sweeps = 0;
    let mut start = None;
    loop {
        let (iterated, policy, done) = iterate(m, q, nature, None, false, start.take(), budget, opts);
        sweeps += done;
        let (lower, upper, method) = bound_round(m, q, nature, iterated.clone(), &policy, opts);
        let met = mdp.initial.iter().all(|&s| {
            let (l, h) = (lower[s as usize], upper[s as usize]);
            h - l <= eps * (h + l) || h - l <= 1e-15
        });
        if met || done < budget || sweeps >= opts.max_sweeps {
            return finish(q, lower, upper, policy, eps, sweeps, method);
        }
        start = Some(iterated);
        budget = (budget * 4).min(opts.max_sweeps - sweeps);
    }
}

/// Sweeps of the first round of robust iteration.
const INITIAL_SWEEPS: u64 = 1000;

/// Targets at 1 and each upper bound at least its lower bound.
fn finish(
    q: &Reach<'_>,
    mut lower: Vec<f64>,
    mut upper: Vec<f64>,
    policy: Vec<u32>,
    eps: f64,
    sweeps: u64,
    method: Method,
) -> RobustSolution {
    for (s, (l, h)) in lower.iter_mut().zip(upper.iter_mut()).enumerate() {
        if q.target.get(s).copied().unwrap_or(false) {
            *l = 1.0;
            *h = 1.0;
        }
        *h = h.max(*l);
    }
    RobustSolution { lower, upper, policy, epsilon: eps, sweeps, method }
}

/// One round's bounds from the robust iteration's values and scheduler (see
/// [`robust_reach`]).
#[expect(clippy::indexing_slicing, reason = "per-state vectors have one entry per state; transitions index the interval arrays")]
fn bound_round(
    m: &IntervalModel<'_>,
    q: &Reach<'_>,
    nature: OptDir,
    mut lower: Vec<f64>,
    policy: &[u32],
    opts: &RobustOptions,
) -> (Vec<f64>, Vec<f64>, Method) {
    let mdp = m.mdp;
    let n = mdp.num_states();
    // Nature's greedy distributions at the robust lower values (one per choice).
    let greedy = || {
        let mut order = Vec::new();
        (0..mdp.num_choices())
            .map(|c| {
                let tr = mdp.transitions(c);
                let vals: Vec<f64> = mdp.succ[tr.clone()].iter().map(|&t| lower[t as usize]).collect();
                inner(&m.intervals.lower[tr.clone()], &m.intervals.upper[tr], &vals, nature, &mut order).dist
            })
            .collect::<Vec<Vec<f64>>>()
    };
    // Derived plain models, each solved in a direction and giving the upper and/or the lower
    // bound (see the function docs for why each bound is one).
    let solves: Vec<(Mdp, OptDir, bool, bool)> = match (q.opt, nature) {
        (a, b) if a == b => vec![(derived(m, None, None), a, true, true)],
        (OptDir::Min, _) => {
            let nu = greedy();
            vec![(derived(m, Some(policy), None), OptDir::Max, true, false), (derived(m, None, Some(&nu)), OptDir::Min, false, true)]
        }
        _ => {
            let nu = greedy();
            vec![(derived(m, None, Some(&nu)), OptDir::Max, true, false), (derived(m, Some(policy), None), OptDir::Min, false, true)]
        }
    };
    let mut upper = vec![1.0; n];
    let mut method = Method::IntervalIteration;
    let eps = opts.solve.epsilon;
    for (plain, dir, gives_upper, gives_lower) in solves {
        // A lower-only solve is skipped when the robust iteration's proven lower bounds already
        // meet the upper bounds at the initial states (the upper-giving solve comes first).
        let met = mdp.initial.iter().all(|&s| {
            let (l, h) = (lower[s as usize], upper[s as usize]);
            h - l <= eps * (h + l) || h - l <= 1e-15
        });
        if !gives_upper && met {
            continue;
        }
        if plain.validate().is_err() {
            continue;
        }
        let preds = Preds::new(&plain);
        let sol = solve::reach(&plain, &preds, &Reach { stay: q.stay, target: q.target, opt: dir }, &opts.solve);
        for s in 0..n {
            if gives_upper {
                upper[s] = sol.upper[s];
            }
            if gives_lower {
                lower[s] = lower[s].max(sol.lower[s]);
            }
        }
        if gives_upper {
            method = sol.at_initial(&plain).method;
        }
    }
    (lower, upper, method)
}

/// The direction nature takes against a bound: it maximises the value for `value <= b`
/// (and `<`, `==`), minimises it for `value >= b` (and `>`).
pub fn adversarial(rel: safespec_compiler::mdp::Relation) -> OptDir {
    use safespec_compiler::mdp::Relation;
    match rel {
        Relation::Gt | Relation::Ge => OptDir::Min,
        Relation::Lt | Relation::Le | Relation::Eq => OptDir::Max,
    }
}

/// The opposite direction.
pub fn opposite(d: OptDir) -> OptDir {
    match d {
        OptDir::Max => OptDir::Min,
        OptDir::Min => OptDir::Max,
    }
}

/// Which semantics a robust result was computed under.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// One parameter vector for the whole run (parameter-region refinement).
    Coupled,
    /// Each state–action distribution varies independently inside its hull (interval MDP).
    Uncoupled,
}

impl Mode {
    /// The name as written on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Coupled => "coupled",
            Mode::Uncoupled => "uncoupled",
        }
    }
}

pub mod classes;

#[cfg(test)]
mod tests;
