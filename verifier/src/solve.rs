//! Numerical solution of reachability and expected-reward objectives with sound bounds.
//!
//! After the graph pre-computations, the undecided ("maybe") states are split into strongly
//! connected components and solved one component at a time in topological order (successors
//! first), so each component only sees final bounds of the states it can move to. Within a
//! component, *interval iteration* (Haddad & Monmege 2014; Baier et al. 2017) runs a lower
//! bound up from 0 and an upper bound down from 1 with Gauss–Seidel sweeps; both are proven
//! bounds at every sweep, so stopping when they meet within ε is sound. For `Pmax` the upper
//! bound only converges once maximal end components are collapsed (their states share one
//! value and their internal choices are dropped); for `Pmin` the Prob0 pre-computation already
//! removes every end component from the maybe states, so the fixpoint is unique.
//!
//! Large maximising components whose lower bound creeps (near-flat regions where a careful
//! agent loses almost nothing for ~10^11 steps) get it from *approximate* policy iteration
//! instead: choices switch only for a relative gain above 10^-10, each policy's chain is
//! solved directly, and the last value is certified as a sub-fixpoint before it is used.
//!
//! When the bounds stall (the lower bound has settled but the optimistic upper guess does not
//! verify, as in slow-mixing "hiding" regions and long corridors), a component is solved by
//! policy iteration from the lower bound's choices: each policy's
//! chain is solved directly ([`crate::linear`]: its own strongly connected components in
//! topological order, banded LU per component), then improved until no choice is better. A
//! component whose chain is too large for a direct solve keeps iterating up to the sweep
//! budget and is then reported as unknown with the bounds reached.

use crate::exact_sign;
use crate::graph::{self, Preds};
use crate::linear::{self, Limits, System};
use crate::scc::{mecs, SccScratch};
use crate::sweep::Packed;
use safespec_compiler::mdp::{Mdp, OptDir};
use serde::Serialize;

/// Tuning of the numerical solver. All limits are counts, never wall-clock time, so results
/// are deterministic.
#[derive(Debug, Clone, Copy)]
pub struct SolveOptions {
    /// Relative precision: bounds have converged at a state when `upper - lower <=
    /// epsilon * (upper + lower)`, i.e. the midpoint is within `epsilon` relative of the truth.
    pub epsilon: f64,
    /// Sweeps after which a component is tried again by policy iteration (when the earlier
    /// try was not possible).
    pub stall_sweeps: u64,
    /// Sweeps of interval iteration after which a component whose bounds have not met is
    /// first tried by policy iteration (it is tried again when the lower bound has settled).
    pub exact_after: u64,
    /// Largest component (in collapsed nodes) solved by policy iteration (0 disables it).
    /// Default 200 000: beyond that a failed try (an ill-conditioned intermediate policy)
    /// costs more than the sweeps it would save.
    pub exact_limit: usize,
    /// Sweep at which a maximised reachability component that is too large for exact policy
    /// iteration (or where it failed) gets a certified lower bound from approximate policy
    /// iteration. Default 64: by then the sweeps' greedy policy points somewhere everywhere.
    pub policy_after: u64,
    /// Size limits of one direct solve.
    pub direct: Limits,
    /// Sweep budget per component before giving up with "unknown".
    pub max_sweeps: u64,
    /// Work budget per component in transition visits (sweeps × transitions); the sweep
    /// budget shrinks for large components so that a stalled solve ends in "unknown" in
    /// bounded time. Default 10^10 (about a minute of sweeps on this machine).
    pub max_work: u64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            epsilon: 1e-6,
            stall_sweeps: 1000,
            exact_after: 32,
            exact_limit: 200_000,
            policy_after: 64,
            direct: Limits::default(),
            max_sweeps: 200_000,
            max_work: 10_000_000_000,
        }
    }
}

/// How a solution was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Decided exactly (graph analysis, a finite number of steps, or an exact linear solve).
    Exact,
    /// Sound lower and upper bounds met within ε.
    Converged,
    /// The bounds did not meet; only `[lower, upper]` is known.
    Unknown,
}

/// A value with its sound bounds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Best estimate: the midpoint of the bounds (or the lower bound if the upper is infinite).
    pub value: f64,
    /// Proven lower bound.
    pub lower: f64,
    /// Proven upper bound (`inf` serialises as `null`).
    pub upper: f64,
    /// Whether the bounds met.
    pub status: Status,
}

/// Per-state bounds for one objective.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Lower bound per state.
    pub lower: Vec<f64>,
    /// Upper bound per state.
    pub upper: Vec<f64>,
    /// Per state, whether its value is exact.
    exact: Vec<bool>,
    /// Relative precision the bounds were asked to meet.
    pub epsilon: f64,
    /// States left to numerical solution after the graph pre-computations.
    pub maybe_states: usize,
    /// Gauss–Seidel sweeps performed, summed over components.
    pub sweeps: u64,
    /// Components solved by exact policy iteration.
    pub exact_components: usize,
    /// Components whose bounds did not meet.
    pub unknown_components: usize,
    /// An optimal (for the lower bound) choice per state, where one was computed.
    pub policy: Vec<u32>,
}

/// Relative gain a choice must bring before approximate policy iteration switches to it
/// ([`Problem::policy_lower`]).
const SWITCH_GAIN: f64 = 1e-10;

fn met(lo: f64, hi: f64, eps: f64) -> bool {
    hi - lo <= eps * (hi + lo) || hi - lo <= 1e-15
}

impl Solution {
    /// The bounds at state `s`.
    pub fn at(&self, s: usize) -> Interval {
        let lower = self.lower.get(s).copied().unwrap_or(0.0);
        let upper = self.upper.get(s).copied().unwrap_or(f64::INFINITY);
        let exact = self.exact.get(s).copied().unwrap_or(false);
        let status = if exact || lower == upper {
            Status::Exact
        } else if met(lower, upper, self.epsilon) {
            Status::Converged
        } else {
            Status::Unknown
        };
        let value = if upper.is_finite() { 0.5 * (lower + upper) } else { lower };
        Interval { value, lower, upper, status }
    }

    /// The bounds at the first initial state (or state 0).
    pub fn at_initial(&self, mdp: &Mdp) -> Interval {
        self.at(mdp.initial.first().copied().unwrap_or(0) as usize)
    }

    /// Worst bounds over all initial states for a maximising (`max = true`) or minimising
    /// reading: the interval of the extreme value.
    pub fn over_initial(&self, mdp: &Mdp, max: bool) -> Interval {
        let mut it = mdp.initial.iter().map(|&s| self.at(s as usize));
        let Some(first) = it.next() else { return self.at(0) };
        it.fold(first, |a, b| {
            let pick_b = if max { b.value > a.value } else { b.value < a.value };
            let lower = if max { a.lower.max(b.lower) } else { a.lower.min(b.lower) };
            let upper = if max { a.upper.max(b.upper) } else { a.upper.min(b.upper) };
            let status = if a.status == Status::Unknown || b.status == Status::Unknown {
                Status::Unknown
            } else if a.status == Status::Exact && b.status == Status::Exact {
                Status::Exact
            } else {
                Status::Converged
            };
            let value = if pick_b { b.value } else { a.value };
            Interval { value, lower, upper, status }
        })
    }
}

fn get(v: &[bool], i: usize) -> bool {
    v.get(i).copied().unwrap_or(false)
}

fn at(v: &[f64], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(0.0)
}

fn at_usize(v: &[usize], i: usize) -> usize {
    v.get(i).copied().unwrap_or(i)
}

/// Compressed-row offsets for `k` rows from the row of each entry: row `r` owns
/// `offsets[r]..offsets[r + 1]`.
fn offsets(k: usize, rows: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut start = vec![0usize; k + 1];
    for r in rows {
        if let Some(x) = start.get_mut(r + 1) {
            *x += 1;
        }
    }
    for r in 0..k {
        let prev = at_usize(&start, r);
        if let Some(x) = start.get_mut(r + 1) {
            *x += prev;
        }
    }
    start
}

/// Append to `queue` each of `items` not yet `queued`.
fn enqueue(queue: &mut std::collections::VecDeque<usize>, queued: &mut [bool], items: impl IntoIterator<Item = usize>) {
    for h in items {
        if let Some(q) = queued.get_mut(h) {
            if !*q {
                *q = true;
                queue.push_back(h);
            }
        }
    }
}

fn put(v: &mut [f64], i: usize, x: f64) {
    if let Some(e) = v.get_mut(i) {
        *e = x;
    }
}

/// A reachability query `stay U target` (`F target` when `stay` is `None`).
#[derive(Debug, Clone, Copy)]
pub struct Reach<'a> {
    /// States allowed before the target (`None`: all).
    pub stay: Option<&'a [bool]>,
    /// Target states.
    pub target: &'a [bool],
    /// Max or min over schedulers.
    pub opt: OptDir,
}

/// Probability of reaching the target within `steps` steps, exactly (finite iteration).
pub fn bounded_reach(mdp: &Mdp, q: &Reach<'_>, steps: u32) -> Solution {
    let n = mdp.num_states();
    let mut x: Vec<f64> = (0..n).map(|s| if get(q.target, s) { 1.0 } else { 0.0 }).collect();
    let mut y = x.clone();
    let mut policy = vec![0u32; n];
    for _ in 0..steps {
        for s in 0..n {
            let v = if get(q.target, s) {
                1.0
            } else if q.stay.is_some_and(|st| !get(st, s)) {
                0.0
            } else {
                let (best, c) = best_choice(mdp, s, q.opt, |t| at(&x, t), |_| false);
                if let Some(p) = policy.get_mut(s) {
                    *p = u32::try_from(c).unwrap_or(0);
                }
                best
            };
            put(&mut y, s, v);
        }
        std::mem::swap(&mut x, &mut y);
    }
    Solution {
        lower: x.clone(),
        upper: x,
        exact: vec![true; n],
        epsilon: 0.0,
        maybe_states: n,
        sweeps: u64::from(steps),
        exact_components: 0,
        unknown_components: 0,
        policy,
    }
}

/// The optimal value and choice over the choices of `s` (skipping `skip(c)`), with successor
/// values from `val`. Returns `(0, first)` for a state with no usable choice.
fn best_choice(mdp: &Mdp, s: usize, opt: OptDir, val: impl Fn(usize) -> f64, skip: impl Fn(usize) -> bool) -> (f64, usize) {
    let mut best: Option<(f64, usize)> = None;
    for c in mdp.choices(s) {
        if skip(c) {
            continue;
        }
        let v: f64 = mdp.dist(c).map(|(t, p)| p * val(t)).sum();
        best = match best {
            None => Some((v, c)),
            Some((b, bc)) => {
                let better = match opt {
                    OptDir::Max => v > b,
                    OptDir::Min => v < b,
                };
                Some(if better { (v, c) } else { (b, bc) })
            }
        };
    }
    best.unwrap_or((0.0, mdp.choices(s).start))
}

/// Unbounded reachability `stay U target` with sound bounds.
pub fn reach(mdp: &Mdp, preds: &Preds, q: &Reach<'_>, opts: &SolveOptions) -> Solution {
    let n = mdp.num_states();
    let (positive, one) = match q.opt {
        OptDir::Max => {
            let pos = graph::exists_positive(mdp, preds, q.stay, q.target);
            let one = graph::exists_one(mdp, preds, q.stay, q.target);
            (pos, one)
        }
        OptDir::Min => {
            let pos = graph::forall_positive(mdp, preds, q.stay, q.target);
            let one = graph::forall_one(mdp, preds, q.stay, q.target, &pos);
            (pos, one)
        }
    };
    let maybe: Vec<bool> = (0..n).map(|s| get(&positive, s) && !get(&one, s)).collect();
    let mut lower: Vec<f64> = (0..n).map(|s| if get(&one, s) { 1.0 } else { 0.0 }).collect();
    let mut upper: Vec<f64> = (0..n).map(|s| if get(&one, s) || get(&maybe, s) { 1.0 } else { 0.0 }).collect();
    let exact: Vec<bool> = (0..n).map(|s| !get(&maybe, s)).collect();
    let mut rep: Vec<u32> = (0..n).map(|s| u32::try_from(s).unwrap_or(0)).collect();
    if q.opt == OptDir::Max {
        for m in mecs(mdp, preds, &maybe) {
            let r = m.first().copied().unwrap_or(0);
            for &s in &m {
                if let Some(x) = rep.get_mut(s as usize) {
                    *x = r;
                }
            }
        }
    }
    let order = graph::distance_to(mdp, preds, q.target);
    let problem = Problem { mdp, opt: q.opt, maybe: &maybe, rep: &rep, order: &order, cost: None, opts };
    let mut sol = Solution {
        lower: Vec::new(),
        upper: Vec::new(),
        exact,
        epsilon: opts.epsilon,
        maybe_states: maybe.iter().filter(|&&m| m).count(),
        sweeps: 0,
        exact_components: 0,
        unknown_components: 0,
        policy: vec![0; n],
    };
    problem.solve(&mut lower, &mut upper, &mut sol);
    sol.lower = lower;
    sol.upper = upper;
    sol
}

/// Expected accumulated reward until reaching `target`, from reward structure `reward`.
/// States where the optimal scheduler does not reach the target almost surely get `inf`.
pub fn expected_reward(mdp: &Mdp, preds: &Preds, reward: usize, target: &[bool], opt: OptDir, opts: &SolveOptions) -> Solution {
    let n = mdp.num_states();
    let finite = match opt {
        OptDir::Min => graph::exists_one(mdp, preds, None, target),
        OptDir::Max => {
            let pos = graph::forall_positive(mdp, preds, None, target);
            graph::forall_one(mdp, preds, None, target, &pos)
        }
    };
    let maybe: Vec<bool> = (0..n).map(|s| get(&finite, s) && !get(target, s)).collect();
    let mut lower: Vec<f64> = (0..n).map(|s| if get(&finite, s) { 0.0 } else { f64::INFINITY }).collect();
    let mut upper: Vec<f64> = (0..n).map(|s| if get(&maybe, s) || !get(&finite, s) { f64::INFINITY } else { 0.0 }).collect();
    let exact: Vec<bool> = (0..n).map(|s| !get(&maybe, s)).collect();
    let rep: Vec<u32> = (0..n).map(|s| u32::try_from(s).unwrap_or(0)).collect();
    let rv = mdp.rewards.get(reward);
    let cost: Vec<f64> = (0..mdp.num_choices())
        .map(|c| {
            let s = preds.owner.get(c).copied().unwrap_or(0) as usize;
            rv.map_or(0.0, |r| at(&r.state, s) + at(&r.choice, c))
        })
        .collect();
    let order = graph::distance_to(mdp, preds, target);
    let problem = Problem { mdp, opt, maybe: &maybe, rep: &rep, order: &order, cost: Some(&cost), opts };
    let mut sol = Solution {
        lower: Vec::new(),
        upper: Vec::new(),
        exact,
        epsilon: opts.epsilon,
        maybe_states: maybe.iter().filter(|&&m| m).count(),
        sweeps: 0,
        exact_components: 0,
        unknown_components: 0,
        policy: vec![0; n],
    };
    problem.solve(&mut lower, &mut upper, &mut sol);
    sol.lower = lower;
    sol.upper = upper;
    sol
}

/// The equations `x_s = opt_c [cost_c + Σ_t P(c,t) x_t]` on the maybe states, with fixed
/// values elsewhere; `rep` maps states of a collapsed end component to one representative.
struct Problem<'a> {
    mdp: &'a Mdp,
    opt: OptDir,
    maybe: &'a [bool],
    rep: &'a [u32],
    order: &'a [u32],
    cost: Option<&'a [f64]>,
    opts: &'a SolveOptions,
}

/// One component: nodes (representatives) and, per node, the usable choices.
struct Component {
    nodes: Vec<u32>,
    choice_start: Vec<usize>,
    choices: Vec<u32>,
}

impl Problem<'_> {
    fn rep(&self, s: usize) -> usize {
        self.rep.get(s).copied().unwrap_or(0) as usize
    }

    /// Index within the component being solved (`pos`) of the node that state `t` belongs to;
    /// `None` for a state outside it (an exit).
    fn local(&self, pos: &[u32], t: usize) -> Option<usize> {
        pos.get(self.rep(t)).copied().filter(|&p| p != u32::MAX).map(|p| p as usize)
    }

    fn cost(&self, c: usize) -> f64 {
        self.cost.map_or(0.0, |k| at(k, c))
    }

    /// Transitions of the component's usable choices (the cost of one sweep), at least 1.
    fn work(&self, comp: &Component) -> u64 {
        comp.choices.iter().map(|&c| self.mdp.transitions(c as usize).len() as u64).sum::<u64>().max(1)
    }

    /// The value of choice `c`: its cost plus its successors at `inside` (by position in the
    /// component being solved, `pos`) or, for exits, at `outside` (by state).
    fn choice_value(&self, pos: &[u32], c: u32, inside: &[f64], outside: &[f64]) -> f64 {
        self.cost(c as usize)
            + self
                .mdp
                .dist(c as usize)
                .map(|(t, p)| {
                    p * match self.local(pos, t) {
                        Some(j) => at(inside, j),
                        None => at(outside, self.rep(t)),
                    }
                })
                .sum::<f64>()
    }

    fn better(&self, a: f64, b: f64) -> bool {
        match self.opt {
            OptDir::Max => a > b,
            OptDir::Min => a < b,
        }
    }

    fn solve(&self, lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) {
        let n = self.mdp.num_states();
        let nodes: Vec<u32> = (0..n).filter(|&s| get(self.maybe, s)).map(|s| u32::try_from(s).unwrap_or(0)).collect();
        let mut scratch = SccScratch::new(n);
        let comps = scratch.sccs(self.mdp, &nodes, &|s| get(self.maybe, s), &|_| true);
        let mut pos = vec![u32::MAX; n];
        for comp in comps {
            let c = self.component(&comp);
            for (i, &node) in c.nodes.iter().enumerate() {
                if let Some(p) = pos.get_mut(node as usize) {
                    *p = u32::try_from(i).unwrap_or(u32::MAX);
                }
            }
            self.solve_component(&c, &pos, lower, upper, sol);
            for &node in &c.nodes {
                if let Some(p) = pos.get_mut(node as usize) {
                    *p = u32::MAX;
                }
            }
            for &s in &comp {
                let r = self.rep(s as usize);
                let (lo, hi) = (at(lower, r), at(upper, r));
                put(lower, s as usize, lo);
                put(upper, s as usize, hi);
            }
        }
    }

    fn component(&self, comp: &[u32]) -> Component {
        let mut nodes: Vec<u32> = comp.iter().copied().filter(|&s| self.rep(s as usize) == s as usize).collect();
        nodes.sort_unstable_by_key(|&s| (self.order.get(s as usize).copied().unwrap_or(u32::MAX), s));
        let mut members: Vec<(u32, u32)> = comp.iter().map(|&s| (u32::try_from(self.rep(s as usize)).unwrap_or(0), s)).collect();
        members.sort_unstable();
        let mut choice_start = Vec::with_capacity(nodes.len() + 1);
        let mut choices = Vec::new();
        for &node in &nodes {
            choice_start.push(choices.len());
            let lo = members.partition_point(|&(r, _)| r < node);
            let hi = members.partition_point(|&(r, _)| r <= node);
            for &(_, s) in members.get(lo..hi).unwrap_or(&[]) {
                for c in self.mdp.choices(s as usize) {
                    let internal = self.mdp.dist(c).all(|(t, _)| self.rep(t) == node as usize);
                    if !(internal && self.opt == OptDir::Max && self.cost.is_none()) {
                        choices.push(u32::try_from(c).unwrap_or(0));
                    }
                }
            }
        }
        choice_start.push(choices.len());
        Component { nodes, choice_start, choices }
    }

    fn node_choices<'c>(&self, comp: &'c Component, i: usize) -> &'c [u32] {
        let a = comp.choice_start.get(i).copied().unwrap_or(0);
        let b = comp.choice_start.get(i + 1).copied().unwrap_or(0);
        comp.choices.get(a..b).unwrap_or(&[])
    }

    /// Bellman update of node `i` on value vector `v`: the optimal value and choice.
    fn update(&self, comp: &Component, i: usize, v: &[f64]) -> (f64, u32) {
        let mut best: Option<(f64, u32)> = None;
        for &c in self.node_choices(comp, i) {
            let mut x = self.cost(c as usize);
            for (t, p) in self.mdp.dist(c as usize) {
                x += p * at(v, self.rep(t));
            }
            best = match best {
                Some((b, bc)) if !self.better(x, b) => Some((b, bc)),
                _ => Some((x, c)),
            };
        }
        best.unwrap_or((0.0, 0))
    }

    fn solve_component(&self, comp: &Component, pos: &[u32], lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) {
        let eps = self.opts.epsilon;
        if comp.nodes.len() == 1 {
            if let Some(&node) = comp.nodes.first() {
                self.solve_single(comp, node as usize, lower, upper, sol);
            }
            return;
        }
        let mut sweeps = 0u64;
        let has_upper = self.cost.is_none();
        let maximise = self.opt == OptDir::Max;
        let mut next_guess = 8u64;
        let mut exact_tries = 0u32;
        let mut ovi_failed = false;
        let work = self.work(comp);
        let budget = self.opts.max_sweeps.min((self.opts.max_work / work).max(64));
        let node = |i: u32| comp.nodes.get(i as usize).copied().unwrap_or(0) as usize;
        let identity: Vec<u32> = (0..comp.nodes.len()).map(|i| u32::try_from(i).unwrap_or(u32::MAX)).collect();
        // Pack in `order` and load the bounds and choices in that order.
        let repack = |order: &[u32], lower: &[f64], upper: &[f64], policy: &[u32]| {
            let p = self.pack(comp, pos, order, lower, upper);
            let (lo, hi, pol) = (p.gather(lower), p.gather(upper), p.gather(policy));
            (p, lo, hi, pol)
        };
        // Probabilities flow from high values (near the target) to low ones, so a sweep in
        // descending order of the lower bound carries new information down the whole value
        // landscape instead of one state per sweep.
        let by_lower_desc = |order: &mut [u32], lower: &[f64]| order.sort_by(|&a, &b| at(lower, node(b)).total_cmp(&at(lower, node(a))));
        let (mut packed, mut lo, mut hi, mut pol) = repack(&identity, lower, upper, &sol.policy);
        // Copy the packed values back into the per-state arrays.
        let store = |packed: &Packed, lo: &[f64], hi: &[f64], pol: &[u32], lower: &mut [f64], upper: &mut [f64], policy: &mut [u32]| {
            packed.scatter(lo, lower);
            packed.scatter(hi, upper);
            packed.scatter(pol, policy);
        };
        loop {
            sweeps += 1;
            // (From sweep 64 on: the first policy-iteration try, at `exact_after`, starts from
            // the greedy policy of the distance-ordered sweeps, which is the better start.)
            if has_upper && (sweeps.is_power_of_two() && sweeps >= 64 || sweeps.is_multiple_of(512)) {
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                let mut order = std::mem::take(&mut packed).node_at;
                by_lower_desc(&mut order, lower);
                (packed, lo, hi, pol) = repack(&order, lower, upper, &sol.policy);
            }
            let st = packed.sweep(&mut lo, false, None, Some(&mut pol));
            // Too large for exact policy iteration: a certified approximate policy value
            // replaces the slow creep of the lower bound, once the sweeps' greedy policy has a
            // direction everywhere.
            if maximise && has_upper && sweeps == self.opts.policy_after && (comp.nodes.len() > self.opts.exact_limit || exact_tries > 0) {
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                // The packed copy is rebuilt afterwards: free it while the solves run.
                let mut order = std::mem::take(&mut packed).node_at;
                if self.policy_lower(comp, pos, lower, sol) {
                    by_lower_desc(&mut order, lower);
                    next_guess = sweeps + 1;
                }
                (packed, lo, hi, pol) = repack(&order, lower, upper, &sol.policy);
            }
            // The plain upper iteration is only a fallback (the guesses below usually close the
            // gap much sooner), so it runs on every 8th sweep.
            if has_upper && sweeps.is_multiple_of(8) {
                packed.sweep(&mut hi, true, Some(&lo), None);
            }
            let done = has_upper && lo.iter().zip(&hi).all(|(&l, &h)| met(l, h.max(l), eps));
            if done {
                break;
            }
            let (delta_lo, max_lo) = (st.delta, st.max);
            if has_upper && sweeps >= next_guess && (delta_lo <= 0.5 * eps * max_lo || delta_lo <= 1e-17) {
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                let ok = if maximise {
                    self.grouped_upper(comp, pos, &packed.node_at, lower, upper)
                } else {
                    self.optimistic(comp, lower, upper)
                };
                hi = packed.gather(upper);
                if ok {
                    break;
                }
                next_guess = sweeps + if maximise { 16 } else { sweeps.max(8) };
                ovi_failed = true;
            }
            let stalled =
                sweeps == self.opts.exact_after || std::mem::take(&mut ovi_failed) || sweeps.is_multiple_of(self.opts.stall_sweeps.max(1));
            let lower_settled = !has_upper && delta_lo <= eps * 1e-3 * max_lo;
            let may_exact = exact_tries < 2 && comp.nodes.len() <= self.opts.exact_limit;
            if (stalled || lower_settled) && may_exact {
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                let exact = self.exact(comp, pos, lower, upper, sol);
                (lo, hi, pol) = (packed.gather(lower), packed.gather(upper), packed.gather(&sol.policy));
                if exact {
                    sol.exact_components += 1;
                    for &n in &comp.nodes {
                        if let Some(e) = sol.exact.get_mut(n as usize) {
                            *e = true;
                        }
                    }
                    break;
                }
                exact_tries += 1;
            }
            if sweeps >= budget || (lower_settled && !may_exact) {
                sol.unknown_components += 1;
                break;
            }
        }
        store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
        sol.sweeps += sweeps;
    }

    /// Pack the component in `order` (node indices) with its exits at their current bounds.
    fn pack(&self, comp: &Component, pos: &[u32], order: &[u32], lower: &[f64], upper: &[f64]) -> Packed {
        let mut position = vec![u32::MAX; comp.nodes.len()];
        for (p, &i) in order.iter().enumerate() {
            if let Some(x) = position.get_mut(i as usize) {
                *x = u32::try_from(p).unwrap_or(u32::MAX);
            }
        }
        let states = order.iter().map(|&i| comp.nodes.get(i as usize).copied().unwrap_or(0)).collect();
        let cap = if self.cost.is_none() { 1.0 } else { f64::INFINITY };
        Packed::new(order.to_vec(), states, self.opt == OptDir::Max, cap, |p| {
            let i = order.get(p).copied().unwrap_or(0) as usize;
            self.node_choices(comp, i)
                .iter()
                .map(|&c| {
                    let trans = self
                        .mdp
                        .dist(c as usize)
                        .map(|(t, pr)| {
                            let r = self.rep(t);
                            let at_pos = self.local(pos, t).and_then(|i| position.get(i).copied());
                            (at_pos.ok_or((at(lower, r), at(upper, r))), pr)
                        })
                        .collect();
                    (c, self.cost(c as usize), trans)
                })
                .collect()
        })
    }

    /// Upper bound from a guess that is constant on *flat groups*: states joined (single
    /// linkage) by transitions between values within `ε/8` relative of each other, whose
    /// lower bounds span at most `ε` relative. Each group is guessed at its largest lower bound
    /// times `1 + ε/2`. The guess `U` is then checked to be a pre-fixpoint of the Bellman
    /// operator, `T(U) ≤ U`, which proves `U ≥` the least fixpoint, i.e. the reachability
    /// probability (Knaster–Tarski; no uniqueness of the fixpoint is needed). Because a choice's
    /// mass inside its own group meets the very same number, the check reduces to
    /// `Σ_{t∉g} P(t)·U(t) ≤ (Σ_{t∉g} P(t))·U_g`: choices that wander inside a near-flat region
    /// (where the plain optimistic check fails on rounding, and upper iteration needs ~10^11
    /// sweeps) pass exactly, and only the moves between groups need slack. Where a group's
    /// guess is too low it rises to its exits' value; groups are revisited from a worklist
    /// when an exit rose, and the check near equality is decided exactly
    /// ([`exact_sign`]), so stationary values never creep by rounding.
    fn grouped_upper(&self, comp: &Component, pos: &[u32], order: &[u32], lower: &[f64], upper: &mut [f64]) -> bool {
        let eps = self.opts.epsilon;
        let k = comp.nodes.len();
        let local = |t: usize| self.local(pos, t);
        let node = |i: usize| comp.nodes.get(i).copied().unwrap_or(0) as usize;
        let lo = |i: usize| at(lower, node(i));
        let mut parent: Vec<usize> = (0..k).collect();
        let find = |parent: &mut Vec<usize>, mut i: usize| -> usize {
            while let Some(&p) = parent.get(i) {
                if p == i {
                    break;
                }
                let gp = parent.get(p).copied().unwrap_or(p);
                if let Some(x) = parent.get_mut(i) {
                    *x = gp;
                }
                i = gp;
            }
            i
        };
        let link = eps / 8.0;
        for i in 0..k {
            for &c in self.node_choices(comp, i) {
                for (t, _) in self.mdp.dist(c as usize) {
                    let Some(j) = local(t) else { continue };
                    let (a, b) = (lo(i), lo(j));
                    if j != i && (a - b).abs() <= link * a.max(b) {
                        let (ra, rb) = (find(&mut parent, i), find(&mut parent, j));
                        if ra != rb {
                            if let Some(x) = parent.get_mut(ra.max(rb)) {
                                *x = ra.min(rb);
                            }
                        }
                    }
                }
            }
        }
        let mut group: Vec<usize> = (0..k).map(|i| find(&mut parent, i)).collect();
        let (mut gmax, mut gmin) = (vec![0.0f64; k], vec![f64::INFINITY; k]);
        for i in 0..k {
            let g = at_usize(&group, i);
            if let (Some(x), Some(n)) = (gmax.get_mut(g), gmin.get_mut(g)) {
                *x = x.max(lo(i));
                *n = n.min(lo(i));
            }
        }
        let cap = |i: usize| at(upper, node(i));
        let mut u = vec![0.0f64; k];
        for i in 0..k {
            let g = at_usize(&group, i);
            let base = if at(&gmax, g) <= at(&gmin, g) * (1.0 + eps) { at(&gmax, g) } else { lo(i) };
            put(&mut u, i, (base * (1.0 + eps / 2.0) + 1e-300).min(cap(i)).max(lo(i)));
        }
        // A group's members must share one guess: a member whose guess differs from its
        // group's (capped by its known bound, or the group spans more than ε) goes alone.
        for i in 0..k {
            let g = at_usize(&group, i);
            if g != i && at(&u, g) != at(&u, i) {
                if let Some(x) = group.get_mut(i) {
                    *x = i;
                }
            }
        }
        // Members per group (groups are named by a member), in sweep order.
        let start = offsets(k, (0..k).map(|i| at_usize(&group, i)));
        let mut fill = start.clone();
        let mut members = vec![0usize; k];
        for &i in order {
            let i = i as usize;
            let g = at_usize(&group, i);
            if let Some(f) = fill.get_mut(g) {
                if let Some(m) = members.get_mut(*f) {
                    *m = i;
                }
                *f += 1;
            }
        }
        let groups: Vec<usize> = order.iter().map(|&i| i as usize).filter(|&i| at_usize(&group, i) == i).collect();
        // Groups to revisit when a group's value rises: those with a choice exiting into it.
        let (pred_start, preds) = {
            let mut edges: Vec<(u32, u32)> = Vec::new();
            let mut seen: Vec<usize> = Vec::new();
            for i in 0..k {
                let g = at_usize(&group, i);
                seen.clear();
                for &c in self.node_choices(comp, i) {
                    for (t, _) in self.mdp.dist(c as usize) {
                        if let Some(h) = local(t).map(|j| at_usize(&group, j)) {
                            if h != g && !seen.contains(&h) {
                                seen.push(h);
                                edges.push((u32::try_from(h).unwrap_or(u32::MAX), u32::try_from(g).unwrap_or(u32::MAX)));
                            }
                        }
                    }
                }
            }
            edges.sort_unstable();
            edges.dedup();
            (offsets(k, edges.iter().map(|&(h, _)| h as usize)), edges.into_iter().map(|(_, g)| g).collect::<Vec<u32>>())
        };
        // A worklist in sweep order: every group is checked once, and again whenever an exit
        // of it rose. When the list runs empty, every group has passed its check against the
        // current values of its exits, so `T(U) ≤ U` holds everywhere.
        let mut queue = std::collections::VecDeque::with_capacity(groups.len());
        let mut queued = vec![false; k];
        enqueue(&mut queue, &mut queued, groups.iter().copied());
        let full = groups.len().max(1);
        let orig = group.clone();
        let mut dissolved = vec![false; k];
        let preds_of =
            |g: usize| preds.get(at_usize(&pred_start, g)..at_usize(&pred_start, g + 1)).unwrap_or(&[]).iter().map(|&h| h as usize);
        let mut visits = 0usize;
        let mut expansion = Vec::new();
        let mut rising: Vec<u32> = Vec::new();
        while let Some(g) = queue.pop_front() {
            if let Some(q) = queued.get_mut(g) {
                *q = false;
            }
            visits += 1;
            // A dissolved group's members are singletons now (named by themselves).
            let og = at_usize(&orig, g);
            let all = members.get(at_usize(&start, og)..at_usize(&start, og + 1)).unwrap_or(&[]);
            let ms: &[usize] = if get(&dissolved, og) { std::slice::from_ref(&g) } else { all };
            let old = at(&u, g);
            // The group's new value: the largest exit value, mass-normalised, over its
            // members' choices (mass inside the group meets the group's own value), each
            // rounded up by a bound on its rounding error.
            let exit_value = |t: usize| -> Option<f64> {
                match local(t) {
                    Some(j) if at_usize(&group, j) == g => None,
                    Some(j) => Some(at(&u, j)),
                    None => Some(at(upper, self.rep(t))),
                }
            };
            let mut new: f64 = 0.0;
            let mut nearest: f64 = 0.0;
            rising.clear();
            for &i in ms {
                for &c in self.node_choices(comp, i) {
                    let (mut out, mut mass, mut n) = (0.0f64, 0.0f64, 0.0f64);
                    for (t, p) in self.mdp.dist(c as usize) {
                        if let Some(v) = exit_value(t) {
                            out += p * v;
                            mass += p;
                            n += 1.0;
                        }
                    }
                    if mass > 0.0 {
                        let r = out / mass * (1.0 + (2.0 * n + 4.0) * f64::EPSILON);
                        new = new.max(r);
                        if r > old {
                            rising.push(c);
                            nearest = nearest.max(out / mass);
                        }
                    }
                }
            }
            // Rounding must not make a stationary value creep up: around a cycle of groups
            // that only exit into each other, any rounded-up value makes the next one rise,
            // forever. So where the rounded-up bound exceeds the old value, the exact check
            // decides whether the old value still holds, and otherwise the new value is the
            // first float above the exact exit value (not the rounded-up bound).
            let holds = |v: f64, expansion: &mut Vec<f64>| {
                rising.iter().all(|&c| {
                    let terms = self.mdp.dist(c as usize).filter_map(|(t, p)| exit_value(t).map(|x| (p, x)));
                    exact_sign::weighted_excess_nonpositive(terms, v, expansion)
                })
            };
            if new > old {
                if holds(old, &mut expansion) {
                    new = old;
                } else {
                    // (`old` itself just failed.)
                    let mut v = if nearest > old { nearest } else { f64::from_bits(old.to_bits() + 1) };
                    for _ in 0..16 {
                        if holds(v, &mut expansion) {
                            new = new.min(v);
                            break;
                        }
                        v = f64::from_bits(v.to_bits() + 1);
                    }
                }
            }
            let limit = ms.iter().map(|&i| cap(i)).fold(f64::INFINITY, f64::min);
            // Capping at the members' known upper bound is sound only where every member has
            // that bound (then `T(U) ≤ T(known) ≤ known = U` there); otherwise the group is
            // dissolved into singletons, each capped by its own bound.
            if new > limit && ms.iter().any(|&i| cap(i) != limit) {
                if let Some(d) = dissolved.get_mut(og) {
                    *d = true;
                }
                for &i in all {
                    if let Some(x) = group.get_mut(i) {
                        *x = i;
                    }
                    put(&mut u, i, new.min(cap(i)));
                }
                enqueue(&mut queue, &mut queued, all.iter().copied().chain(preds_of(og)));
                continue;
            }
            let new = new.min(limit);
            if new > old && old < limit {
                // A guess that has risen beyond ε of the lower bound cannot close the gap; the
                // lower bound is not yet good enough, so stop and let the caller iterate on.
                if visits > 4 * full && ms.iter().any(|&i| !met(lo(i), new, eps)) || visits > 256 * full {
                    return false;
                }
                let siblings = if get(&dissolved, og) { all } else { &[] };
                enqueue(&mut queue, &mut queued, siblings.iter().copied().chain(preds_of(og)));
            }
            for &i in ms {
                put(&mut u, i, new);
            }
        }
        let mut all_met = true;
        for i in 0..k {
            let s = node(i);
            let h = at(&u, i).min(at(upper, s)).max(at(lower, s));
            put(upper, s, h);
            all_met &= met(at(lower, s), h, eps);
        }
        all_met
    }

    /// Optimistic value iteration (Hartmanns & Kaminski 2020): guess an upper bound just above
    /// the converged lower bound and verify it by Gauss–Seidel sweeps from the guess. A sweep in
    /// which no value increases proves the result a pre-fixpoint of the Bellman operator, hence
    /// (the fixpoint being unique on these states) an upper bound. On success the upper bounds
    /// are tightened and true is returned; otherwise they are restored.
    fn optimistic(&self, comp: &Component, lower: &[f64], upper: &mut [f64]) -> bool {
        let eps = self.opts.epsilon;
        let saved: Vec<f64> = comp.nodes.iter().map(|&s| at(upper, s as usize)).collect();
        for &node in &comp.nodes {
            let s = node as usize;
            let l = at(lower, s);
            put(upper, s, (l + eps * l + 1e-15).min(at(upper, s)).max(l));
        }
        for _ in 0..256 {
            let mut decreasing = true;
            let mut all_met = true;
            for (i, &node) in comp.nodes.iter().enumerate() {
                let s = node as usize;
                let (h, _) = self.update(comp, i, upper);
                if h > at(upper, s) {
                    decreasing = false;
                }
                all_met &= met(at(lower, s), h, eps);
                put(upper, s, h);
            }
            if decreasing {
                for (&node, &old) in comp.nodes.iter().zip(&saved) {
                    let s = node as usize;
                    let h = at(upper, s).min(old).max(at(lower, s));
                    put(upper, s, h);
                }
                return all_met;
            }
        }
        for (&node, &old) in comp.nodes.iter().zip(&saved) {
            put(upper, node as usize, old);
        }
        false
    }

    /// A component of one node: `x = opt_c (cost_c + self_c x + rest_c)` in closed form.
    fn solve_single(&self, comp: &Component, node: usize, lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) {
        let mut best_lo: Option<(f64, u32)> = None;
        let mut best_hi: Option<f64> = None;
        for &c in self.node_choices(comp, 0) {
            let (mut selfp, mut rest_lo, mut rest_hi) = (0.0, self.cost(c as usize), self.cost(c as usize));
            for (t, p) in self.mdp.dist(c as usize) {
                if self.rep(t) == node {
                    selfp += p;
                } else {
                    rest_lo += p * at(lower, self.rep(t));
                    rest_hi += p * at(upper, self.rep(t));
                }
            }
            let (vl, vh) = if selfp >= 1.0 {
                if self.cost(c as usize) > 0.0 {
                    (f64::INFINITY, f64::INFINITY)
                } else {
                    (0.0, 0.0)
                }
            } else {
                (rest_lo / (1.0 - selfp), rest_hi / (1.0 - selfp))
            };
            best_lo = match best_lo {
                Some((b, bc)) if !self.better(vl, b) => Some((b, bc)),
                _ => Some((vl, c)),
            };
            best_hi = Some(match best_hi {
                Some(b) if !self.better(vh, b) => b,
                _ => vh,
            });
        }
        let (lo, c) = best_lo.unwrap_or((0.0, 0));
        let hi = best_hi.unwrap_or(0.0);
        let cap = if self.cost.is_none() { 1.0 } else { f64::INFINITY };
        put(lower, node, lo.clamp(0.0, cap));
        put(upper, node, hi.clamp(lo.clamp(0.0, cap), cap));
        if let Some(p) = sol.policy.get_mut(node) {
            *p = c;
        }
        if let Some(e) = sol.exact.get_mut(node) {
            *e = true;
        }
    }

    /// The linear system of `policy` on the component: `x_i = Σ_{j inside} P x_j + rhs_i` with
    /// `rhs_i` the choice's cost plus its exits valued by `fixed`, or, with `weights`, just
    /// `weights_i` (for the expected accumulated weight along the policy's paths).
    fn policy_system(&self, pos: &[u32], policy: &[u32], fixed: &[f64], weights: Option<&[f64]>, sys: &mut System) {
        sys.clear();
        for (i, &c) in policy.iter().enumerate() {
            let mut rhs = self.cost(c as usize);
            sys.push_row(0.0);
            for (t, p) in self.mdp.dist(c as usize) {
                match self.local(pos, t) {
                    Some(j) => sys.push_entry(j, p),
                    None => rhs += p * at(fixed, self.rep(t)),
                }
            }
            if let Some(r) = sys.rhs.last_mut() {
                *r = weights.map_or(rhs, |w| at(w, i));
            }
        }
        sys.finish();
    }

    /// A lower bound for a maximised reachability probability from *approximate* policy
    /// iteration: choices switch only for a relative gain above [`SWITCH_GAIN`], so the
    /// policies avoid the near-ties (wandering in near-flat regions) whose chains are too
    /// ill-conditioned to solve, and the last policy's value is within about that gain of the
    /// optimum. The value is then *certified* (see [`Problem::certify_lower`]) and raises
    /// `lower` where it is higher. Returns whether a certified value was obtained.
    fn policy_lower(&self, comp: &Component, pos: &[u32], lower: &mut [f64], sol: &mut Solution) -> bool {
        let k = comp.nodes.len();
        let mut policy: Vec<u32> = (0..k)
            .map(|i| {
                let node = comp.nodes.get(i).copied().unwrap_or(0) as usize;
                let cur = sol.policy.get(node).copied().unwrap_or(u32::MAX);
                if self.node_choices(comp, i).contains(&cur) {
                    cur
                } else {
                    self.update(comp, i, lower).1
                }
            })
            .collect();
        let work = self.work(comp);
        let rounds = (self.opts.max_work / 2 / work).clamp(8, 1024);
        let mut sys = System::with_capacity(k);
        let mut best: Option<(Vec<f64>, Vec<u32>)> = None;
        for _ in 0..rounds {
            self.policy_system(pos, &policy, lower, None, &mut sys);
            let Some(mut x) = linear::solve(&sys, &self.opts.direct) else { break };
            // An ill-conditioned intermediate policy (one that wanders) can put a value
            // slightly outside [0, 1]; clamp it (certification comes later), but give up on
            // garbage.
            if x.iter().any(|&v| !(-1e-6..=1.0 + 1e-6).contains(&v)) {
                break;
            }
            for v in &mut x {
                *v = v.clamp(0.0, 1.0);
            }
            // Switches that no longer raise any value are rounding noise between near-ties.
            if let Some((prev, _)) = &best {
                if x.iter().zip(prev).all(|(&a, &b)| a <= b * (1.0 + 1e-9)) {
                    break;
                }
            }
            // Improvement with look-ahead: one Gauss–Seidel pass from the policy's values in
            // descending order, so a better choice near the target already counts for the
            // states upstream of it in the same round (plain improvement moves one step per
            // round, and these models need hundreds).
            let mut y = x.clone();
            let mut by_value: Vec<usize> = (0..k).collect();
            by_value.sort_by(|&a, &b| at(&x, b).total_cmp(&at(&x, a)));
            let mut next = policy.clone();
            let mut changed = false;
            let q = |c: u32, y: &[f64]| self.choice_value(pos, c, y, lower);
            for &i in &by_value {
                let Some(pc) = next.get_mut(i) else { continue };
                let cur = q(*pc, &y);
                let mut pick = (cur * (1.0 + SWITCH_GAIN), *pc);
                for &c in self.node_choices(comp, i) {
                    let v = q(c, &y);
                    if v > pick.0 {
                        pick = (v, c);
                    }
                }
                if pick.1 != *pc {
                    *pc = pick.1;
                    changed = true;
                }
                let v = q(*pc, &y);
                if let Some(slot) = y.get_mut(i) {
                    *slot = slot.max(v).min(1.0);
                }
            }
            best = Some((x, std::mem::replace(&mut policy, next)));
            if !changed {
                break;
            }
        }
        let Some((x, policy)) = best else { return false };
        let Some(certified) = self.certify_lower(pos, &policy, &x, lower, &mut sys) else { return false };
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let c = at(&certified, i);
            if c > at(lower, s) {
                put(lower, s, c);
                if let (Some(slot), Some(&ch)) = (sol.policy.get_mut(s), policy.get(i)) {
                    *slot = ch;
                }
            }
        }
        true
    }

    /// Turn a floating-point policy value `x` into a proven lower bound. A vector `y` with
    /// `y ≤ T_σ(y)` (σ the policy) is below σ's value, hence below the optimum, because the
    /// component has no end component and σ's fixpoint is unique. The solve's residual
    /// `r = T_σ(x) − x` can be slightly negative, so `y = x − d` with `d = g + P_σ d` for a
    /// slack `g ≥ −r`: then `T_σ(y) − y = r + g ≥ 0`. The loss `d` is the slack accumulated
    /// along σ's paths, tiny where the residuals are rounding. The inequality is checked with
    /// every sum rounded down; the slack grows until it holds (`None` if it never does).
    fn certify_lower(&self, pos: &[u32], policy: &[u32], x: &[f64], lower: &[f64], sys: &mut System) -> Option<Vec<f64>> {
        let apply = |y: &[f64], c: u32| self.choice_value(pos, c, y, lower);
        let deficit: Vec<f64> = policy.iter().enumerate().map(|(i, &c)| (at(x, i) - apply(x, c)).max(0.0)).collect();
        let mut scale = 2.0;
        for _attempt in 0..6 {
            let g: Vec<f64> = deficit.iter().zip(x).map(|(&d, &xi)| scale * (d + 4.0 * f64::EPSILON * xi)).collect();
            self.policy_system(pos, policy, lower, Some(&g), sys);
            let d = linear::solve(sys, &self.opts.direct)?;
            let y: Vec<f64> = x.iter().zip(&d).map(|(&xi, &di)| (xi - di.max(0.0)).max(0.0)).collect();
            let ok = policy.iter().enumerate().all(|(i, &c)| {
                let yi = at(&y, i);
                let n = self.mdp.transitions(c as usize).len() as f64;
                yi <= 0.0 || apply(&y, c) * (1.0 - (n + 2.0) * f64::EPSILON) >= yi
            });
            if ok {
                return Some(y);
            }
            scale *= 8.0;
        }
        None
    }

    /// Policy iteration with exact dense solves, once with the successors' lower bounds and
    /// (if they differ) once with their upper bounds. Returns false if a solve failed.
    fn exact(&self, comp: &Component, pos: &[u32], lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) -> bool {
        let Some((xl, pol)) = self.policy_iteration(comp, pos, lower, None) else { return false };
        let exits_differ = comp.nodes.iter().enumerate().any(|(i, _)| {
            self.node_choices(comp, i).iter().any(|&c| {
                self.mdp.dist(c as usize).any(|(t, _)| {
                    let r = self.rep(t);
                    self.local(pos, t).is_none() && at(lower, r) != at(upper, r)
                })
            })
        });
        let xh = if exits_differ {
            match self.policy_iteration(comp, pos, upper, Some(&pol)) {
                Some((x, _)) => x,
                None => return false,
            }
        } else {
            xl.clone()
        };
        // The direct solves are floating point: a result outside the proven bounds (beyond
        // rounding) means an ill-conditioned chain, and is refused rather than clamped.
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let (ol, oh) = (at(lower, s), at(upper, s));
            let tol = 1e-9 * ol.abs().max(oh.abs().min(1.0)) + 1e-15;
            let (a, b) = (at(&xl, i), at(&xh, i));
            if !(a >= ol - tol && b <= oh + tol && a <= b + tol) {
                return false;
            }
        }
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let (ol, oh) = (at(lower, s), at(upper, s));
            let l = at(&xl, i).clamp(ol, oh.max(ol));
            let h = at(&xh, i).clamp(l, oh.max(l));
            put(lower, s, l);
            put(upper, s, h);
            if let (Some(p), Some(&c)) = (sol.policy.get_mut(s), pol.get(i)) {
                *p = c;
            }
        }
        true
    }

    /// Policy iteration on the component with exits valued by `fixed`, from `init` (else the
    /// choices that are optimal for `fixed`). Returns the values and the final policy.
    fn policy_iteration(&self, comp: &Component, pos: &[u32], fixed: &[f64], init: Option<&[u32]>) -> Option<(Vec<f64>, Vec<u32>)> {
        let k = comp.nodes.len();
        let mut policy: Vec<u32> = match init {
            Some(p) if p.len() == k => p.to_vec(),
            _ => (0..k).map(|i| self.update(comp, i, fixed).1).collect(),
        };
        let mut sys = System::with_capacity(k);
        // Each round costs a direct solve: bound the rounds by the work budget.
        let work = self.work(comp);
        let rounds = (self.opts.max_work / 10 / work).clamp(8, 64);
        for _ in 0..rounds {
            self.policy_system(pos, &policy, fixed, None, &mut sys);
            let x = linear::solve(&sys, &self.opts.direct)?;
            // A value outside [0, cap] can only come from an ill-conditioned chain (a policy
            // that almost never leaves a region): give up on policy iteration.
            let cap = if self.cost.is_none() { 1.0 + 1e-9 } else { f64::INFINITY };
            if x.iter().any(|&v| !(v >= -1e-12 && v <= cap)) {
                return None;
            }
            let q = |c: u32| self.choice_value(pos, c, &x, fixed);
            let mut changed = false;
            for (i, pc) in policy.iter_mut().enumerate() {
                let cur = q(*pc);
                let mut best = (cur, *pc);
                for &c in self.node_choices(comp, i) {
                    let v = q(c);
                    // Relative: values can be tiny (reach-avoid across many hazards).
                    let tol = 1e-12 * cur.abs().max(1e-300);
                    let strictly = match self.opt {
                        OptDir::Max => v > best.0 + tol,
                        OptDir::Min => v < best.0 - tol,
                    };
                    if strictly {
                        best = (v, c);
                    }
                }
                if best.1 != *pc {
                    *pc = best.1;
                    changed = true;
                }
            }
            if !changed {
                return Some((x, policy));
            }
        }
        None
    }
}
