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
//!
//! The module is split by method: this file holds the options, the results, the entry points
//! and the equations of one problem; `iteration` the per-component loop of interval
//! iteration (Gauss–Seidel sweeps, optimistic guesses, one-node components); `upper` the
//! flat-group upper-bound certificate; `policy_iteration` exact and certified approximate
//! policy iteration.
//!
//! Every index structure the kernels read is checked once where it is built: the MDP by
//! [`Mdp::validate`] (debug-checked again by [`Preds::new`]), the predecessor lists by
//! [`Preds::validate`], a component by `Component::validate`, the packed sweep and the group
//! index by their own `validate`. The kernels then index directly (`#[expect]` on the
//! function, with the reason), so a broken invariant panics instead of turning into a silent
//! probability 0 or state 0.

mod exact_fallback;
mod iteration;
mod policy_iteration;
mod upper;

use crate::graph::{self, Preds};
use crate::invariant::{self, IndexError};
use crate::linear::Limits;
use crate::rounding;
use crate::scc::mecs;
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
    /// Largest component (in collapsed nodes) solved by policy iteration (0 disables it, and
    /// with it the rational fallback for stalled components).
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
    /// bounded time. Default 10^10 (its wall-clock cost is measured in
    /// `bench/notes/verifier.md`).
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

/// How far a quantity is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Proven exact: the proven lower and upper bounds are the same number (graph analysis,
    /// a closed form or a finite iteration without rounding).
    Exact,
    /// Sound lower and upper bounds met within the relative precision ε.
    Converged,
    /// The bounds did not meet: only `[lower, upper]` is known.
    Unknown,
}

/// What decided a quantity's bounds (the last method that moved them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Graph pre-computation (probability 0 or 1, reward 0 or infinite).
    Graph,
    /// A finite number of steps of a step-bounded objective, rounded outward.
    StepIteration,
    /// The closed form of a one-node component, rounded outward.
    ClosedForm,
    /// Interval iteration: Gauss–Seidel sweeps of both bounds, rounded outward.
    IntervalIteration,
    /// An optimistic upper guess verified as a pre-fixpoint with rounded-up sums.
    OptimisticIteration,
    /// The flat-group upper certificate, checked exactly near equality.
    GroupCertificate,
    /// Policy iteration with direct solves; both bounds certified from the policy values.
    PolicyIteration,
    /// Rational arithmetic (`--exact`, or the exact fallback of a stalled component): the
    /// bounds are the doubles on either side of the exact fraction.
    Rational,
}

/// One reported number — a probability or an expected reward — with its status: the one
/// type every JSON output uses for such a number.
///
/// `lower` and `upper` are proven bounds of the exact value (of the model's floating-point
/// probabilities); `value`, their midpoint, is present only when the status is not
/// [`Status::Unknown`], so an undecided number never shows a value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantity {
    /// `exact`, `converged` or `unknown`.
    pub status: Status,
    /// The value (the midpoint of the bounds; the bound itself when exact); absent when unknown.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Proven lower bound.
    pub lower: f64,
    /// Proven upper bound (`inf` serialises as `null`).
    pub upper: f64,
    /// What decided the bounds.
    pub method: Method,
}

impl Quantity {
    /// The quantity with bounds `[lower, upper]`, decided by `method`, whose bounds were asked
    /// to meet within relative precision `epsilon`: exact when they are equal, converged when
    /// they met, unknown otherwise.
    pub fn from_bounds(lower: f64, upper: f64, epsilon: f64, method: Method) -> Quantity {
        let status = if lower == upper {
            Status::Exact
        } else if upper.is_finite() && met(lower, upper, epsilon) {
            Status::Converged
        } else {
            Status::Unknown
        };
        let value = match status {
            Status::Exact => Some(lower),
            Status::Converged => Some(0.5 * (lower + upper)),
            Status::Unknown => None,
        };
        Quantity { status, value, lower, upper, method }
    }

    /// A point estimate for *ranking* candidates (never for deciding anything): the value if
    /// known, else the midpoint of finite bounds, else the lower bound.
    pub fn estimate(&self) -> f64 {
        self.value.unwrap_or(if self.upper.is_finite() { 0.5 * (self.lower + self.upper) } else { self.lower })
    }

    /// Whether the value is known (exact or converged).
    pub fn is_known(&self) -> bool {
        self.status != Status::Unknown
    }
}

/// Per-state bounds for one objective.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Lower bound per state.
    pub lower: Vec<f64>,
    /// Upper bound per state.
    pub upper: Vec<f64>,
    /// Per state, the method that decided its bounds.
    method: Vec<Method>,
    /// Relative precision the bounds were asked to meet.
    pub epsilon: f64,
    /// States left to numerical solution after the graph pre-computations.
    pub maybe_states: usize,
    /// Gauss–Seidel sweeps performed, summed over components.
    pub sweeps: u64,
    /// Components solved by policy iteration with certified bounds.
    pub exact_components: usize,
    /// Components whose bounds did not meet.
    pub unknown_components: usize,
    /// An optimal (for the lower bound) choice per state, where one was computed.
    pub policy: Vec<u32>,
}

/// Whether the bounds `[lo, hi]` have met within relative precision `eps`. An infinite upper
/// bound never has (`∞ − lo ≤ ε·∞` would say it had).
fn met(lo: f64, hi: f64, eps: f64) -> bool {
    hi.is_finite() && (hi - lo <= eps * (hi + lo) || hi - lo <= 1e-15)
}

impl Solution {
    /// The quantity at state `s` (a state of the solved MDP).
    #[expect(clippy::indexing_slicing, reason = "the three vectors have one entry per state of the solved MDP; s is one")]
    pub fn at(&self, s: usize) -> Quantity {
        Quantity::from_bounds(self.lower[s], self.upper[s], self.epsilon, self.method[s])
    }

    /// The quantity at the first initial state (or state 0: an MDP without initial states is
    /// read from state 0, as documented).
    pub fn at_initial(&self, mdp: &Mdp) -> Quantity {
        self.at(mdp.initial.first().copied().unwrap_or(0) as usize)
    }

    /// The extreme over all initial states for a maximising (`max = true`) or minimising
    /// reading: bounds of the largest (smallest) value, i.e. the largest (smallest) lower and
    /// upper bounds, with the status those bounds give and the method of the state with the
    /// extreme upper (lower) bound.
    pub fn over_initial(&self, mdp: &Mdp, max: bool) -> Quantity {
        let mut it = mdp.initial.iter().map(|&s| self.at(s as usize));
        let Some(first) = it.next() else { return self.at(0) };
        let (lower, upper, method) = it.fold((first.lower, first.upper, first.method), |(lo, hi, m), b| {
            if max {
                (lo.max(b.lower), hi.max(b.upper), if b.upper > hi { b.method } else { m })
            } else {
                (lo.min(b.lower), hi.min(b.upper), if b.lower < lo { b.method } else { m })
            }
        });
        Quantity::from_bounds(lower, upper, self.epsilon, method)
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

/// Probability of reaching the target within `steps` steps by finite iteration, with both
/// bounds rounded outward at every step ([`rounding::enclose`]): exact where no step rounded.
/// The state sets have one flag per state of `mdp` (a valid MDP, [`Mdp::validate`]). The
/// status of the result is judged with the default ε.
#[expect(
    clippy::indexing_slicing,
    reason = "state sets and value vectors have one entry per state; successors < num_states (Mdp::validate)"
)]
pub fn bounded_reach(mdp: &Mdp, q: &Reach<'_>, steps: u32) -> Solution {
    let n = mdp.num_states();
    check_sets(n, q.stay, q.target);
    let init: Vec<f64> = (0..n).map(|s| if q.target[s] { 1.0 } else { 0.0 }).collect();
    let (mut lo, mut hi) = (init.clone(), init);
    let (mut lo_next, mut hi_next) = (lo.clone(), hi.clone());
    let mut policy = vec![0u32; n];
    let better = |a: f64, b: f64| match q.opt {
        OptDir::Max => a > b,
        OptDir::Min => a < b,
    };
    let mut sweeps = 0u64;
    for _ in 0..steps {
        sweeps += 1;
        for s in 0..n {
            let (l, h) = if q.target[s] {
                (1.0, 1.0)
            } else if q.stay.is_some_and(|st| !st[s]) {
                (0.0, 0.0)
            } else {
                // Every state has a choice (Mdp::validate).
                let mut best: Option<(f64, f64, usize)> = None;
                for c in mdp.choices(s) {
                    let tr = mdp.transitions(c);
                    let (l, h) = if tr.len() == 1 && mdp.prob[tr.start] == 1.0 {
                        // A deterministic choice copies its successor's bounds: a product
                        // by 1 and a sum of one term are exact.
                        let t = mdp.succ[tr.start] as usize;
                        (lo[t], hi[t])
                    } else {
                        rounding::enclose_both(0.0, mdp.dist(c).map(|(t, p)| (p, lo[t], hi[t])))
                    };
                    best = Some(match best {
                        None => (l, h, c),
                        Some((bl, bh, bc)) => {
                            let (nl, nc) = if better(l, bl) { (l, c) } else { (bl, bc) };
                            (nl, if better(h, bh) { h } else { bh }, nc)
                        }
                    });
                }
                let (l, h, c) = best.unwrap_or((0.0, 1.0, 0));
                // Choice numbers fit `u32` (the MDP's offsets are `u32`).
                policy[s] = c as u32;
                (l.clamp(0.0, 1.0), h.clamp(0.0, 1.0))
            };
            lo_next[s] = l;
            hi_next[s] = h;
        }
        // A step that changes no bound is a fixed point of the (deterministic) step map:
        // every later step gives the same bounds, so the remaining ones are skipped.
        let fixed = lo_next == lo && hi_next == hi;
        std::mem::swap(&mut lo, &mut lo_next);
        std::mem::swap(&mut hi, &mut hi_next);
        if fixed {
            break;
        }
    }
    let method =
        (0..n).map(|s| if q.target[s] || q.stay.is_some_and(|st| !st[s]) { Method::Graph } else { Method::StepIteration }).collect();
    Solution {
        lower: lo,
        upper: hi,
        method,
        epsilon: SolveOptions::default().epsilon,
        maybe_states: n,
        sweeps,
        exact_components: 0,
        unknown_components: 0,
        policy,
    }
}

/// Debug check of a query's state sets: one flag per state.
fn check_sets(n: usize, stay: Option<&[bool]>, target: &[bool]) {
    debug_assert_eq!(target.len(), n, "target set");
    debug_assert!(stay.is_none_or(|st| st.len() == n), "stay set");
}

/// The identity map of representatives (no collapsed end components).
fn identity_reps(n: usize) -> Vec<u32> {
    // State numbers fit `u32` (the MDP's successors are `u32`).
    (0..n).map(|s| s as u32).collect()
}

/// Unbounded reachability `stay U target` with sound bounds. The state sets have one flag
/// per state of `mdp` (a valid MDP, [`Mdp::validate`]); `preds` are its predecessor lists.
#[expect(clippy::indexing_slicing, reason = "state sets have one flag per state; MEC members are states")]
pub fn reach(mdp: &Mdp, preds: &Preds, q: &Reach<'_>, opts: &SolveOptions) -> Solution {
    let n = mdp.num_states();
    check_sets(n, q.stay, q.target);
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
    let maybe: Vec<bool> = (0..n).map(|s| positive[s] && !one[s]).collect();
    let lower: Vec<f64> = (0..n).map(|s| if one[s] { 1.0 } else { 0.0 }).collect();
    let upper: Vec<f64> = (0..n).map(|s| if one[s] || maybe[s] { 1.0 } else { 0.0 }).collect();
    let method = vec![Method::Graph; n];
    let mut rep = identity_reps(n);
    if q.opt == OptDir::Max {
        for m in mecs(mdp, preds, &maybe) {
            // MECs are non-empty; the smallest state represents the MEC.
            let r = m[0];
            for &s in &m {
                rep[s as usize] = r;
            }
        }
    }
    let order = graph::distance_to(mdp, preds, q.target);
    let problem = Problem { mdp, opt: q.opt, maybe: &maybe, rep: &rep, order: &order, cost: None, opts };
    problem.finish(lower, upper, method)
}

/// Expected accumulated reward until reaching `target`, from reward structure `reward` (an
/// index into `mdp.rewards`, as lowered properties give it). States where the optimal
/// scheduler does not reach the target almost surely get `inf`.
#[expect(
    clippy::indexing_slicing,
    reason = "reward indices come from lowered properties of this MDP; reward vectors and state sets are per state / per choice (Mdp::validate)"
)]
pub fn expected_reward(mdp: &Mdp, preds: &Preds, reward: usize, target: &[bool], opt: OptDir, opts: &SolveOptions) -> Solution {
    let n = mdp.num_states();
    check_sets(n, None, target);
    let finite = match opt {
        OptDir::Min => graph::exists_one(mdp, preds, None, target),
        OptDir::Max => {
            let pos = graph::forall_positive(mdp, preds, None, target);
            graph::forall_one(mdp, preds, None, target, &pos)
        }
    };
    let maybe: Vec<bool> = (0..n).map(|s| finite[s] && !target[s]).collect();
    let lower: Vec<f64> = (0..n).map(|s| if finite[s] { 0.0 } else { f64::INFINITY }).collect();
    let upper: Vec<f64> = (0..n).map(|s| if maybe[s] || !finite[s] { f64::INFINITY } else { 0.0 }).collect();
    let method = vec![Method::Graph; n];
    let rep = identity_reps(n);
    let rewards = &mdp.rewards[reward];
    let cost: Vec<f64> = (0..mdp.num_choices())
        .map(|c| {
            let s = preds.owner[c] as usize;
            rewards.state[s] + rewards.choice[c]
        })
        .collect();
    let order = graph::distance_to(mdp, preds, target);
    let problem = Problem { mdp, opt, maybe: &maybe, rep: &rep, order: &order, cost: Some(&cost), opts };
    problem.finish(lower, upper, method)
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

impl Problem<'_> {
    /// Solve from the initial bounds `lower` / `upper` (the maybe states are solved; the others
    /// are decided by `method`, the graph pre-computation) and collect the solution with its
    /// statistics.
    fn finish(&self, mut lower: Vec<f64>, mut upper: Vec<f64>, method: Vec<Method>) -> Solution {
        let mut sol = Solution {
            lower: Vec::new(),
            upper: Vec::new(),
            method,
            epsilon: self.opts.epsilon,
            maybe_states: self.maybe.iter().filter(|&&m| m).count(),
            sweeps: 0,
            exact_components: 0,
            unknown_components: 0,
            policy: vec![0; self.mdp.num_states()],
        };
        self.solve(&mut lower, &mut upper, &mut sol);
        sol.lower = lower;
        sol.upper = upper;
        sol
    }
}

/// One component: nodes (representatives) and, per node, the usable choices.
struct Component {
    /// The nodes (states representing themselves or a collapsed end component), in the order
    /// of their distance to the target.
    nodes: Vec<u32>,
    /// Per node, the first of its usable choices in `choices`; one extra entry at the end.
    choice_start: Vec<usize>,
    /// The usable choices (MDP choice numbers), node after node.
    choices: Vec<u32>,
}

impl Component {
    /// Check the layout against `mdp`: nodes are states, offsets run from 0 to the number of
    /// usable choices without decreasing, every node has a usable choice (a node of a
    /// collapsed end component in the maybe states always has a choice leaving it) and every
    /// choice is one of the MDP's.
    fn validate(&self, mdp: &Mdp) -> Result<(), IndexError> {
        const S: &str = "component";
        invariant::indices(S, "nodes", &self.nodes, mdp.num_states())?;
        invariant::offsets(S, "choice_start", &self.choice_start, self.nodes.len(), self.choices.len())?;
        if let Some(at) = self.choice_start.windows(2).position(|w| matches!(w, [a, b] if a == b)) {
            return Err(IndexError::Offsets { structure: S, array: "choice_start (a node without a choice)", at });
        }
        invariant::indices(S, "choices", &self.choices, mdp.num_choices())
    }
}

/// Kernels of one problem. Indices into the MDP are valid by [`Mdp::validate`]; `rep`,
/// `maybe` and `order` have one entry per state (built so in [`reach`] and
/// [`expected_reward`]); `cost` one per choice; component positions (`pos`, by state, from
/// [`Problem::solve`]) are `u32::MAX` outside the component being solved.
#[expect(
    clippy::indexing_slicing,
    reason = "indices validated by Mdp::validate and Component::validate; per-state vectors have one entry per state"
)]
impl Problem<'_> {
    /// The representative of state `s` (itself unless in a collapsed end component).
    fn rep(&self, s: usize) -> usize {
        self.rep[s] as usize
    }

    /// Index within the component being solved (`pos`) of the node that state `t` belongs to;
    /// `None` for a state outside it (an exit).
    fn local(&self, pos: &[u32], t: usize) -> Option<usize> {
        let p = pos[self.rep(t)];
        (p != u32::MAX).then_some(p as usize)
    }

    /// The cost of choice `c` (reachability problems have none: 0).
    fn cost(&self, c: usize) -> f64 {
        self.cost.map_or(0.0, |k| k[c])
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
                        Some(j) => inside[j],
                        None => outside[self.rep(t)],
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

    /// The usable choices of node `i` of the component (at least one, `Component::validate`).
    fn node_choices<'c>(&self, comp: &'c Component, i: usize) -> &'c [u32] {
        &comp.choices[comp.choice_start[i]..comp.choice_start[i + 1]]
    }

    /// Bellman update of node `i` on value vector `v` (by state): the optimal value and
    /// choice, the first optimal choice winning ties.
    fn update(&self, comp: &Component, i: usize, v: &[f64]) -> (f64, u32) {
        let value = |c: u32| {
            let mut x = self.cost(c as usize);
            for (t, p) in self.mdp.dist(c as usize) {
                x += p * v[self.rep(t)];
            }
            x
        };
        let choices = self.node_choices(comp, i);
        let mut best = (value(choices[0]), choices[0]);
        for &c in &choices[1..] {
            let x = value(c);
            if self.better(x, best.0) {
                best = (x, c);
            }
        }
        best
    }

    /// [`Problem::update`] with every choice's value rounded up ([`rounding::up`]): a proven
    /// upper bound of the exact Bellman update of node `i` on `v`.
    fn update_up(&self, comp: &Component, i: usize, v: &[f64]) -> f64 {
        let value = |c: u32| {
            let mut x = self.cost(c as usize);
            let mut n = 1;
            for (t, p) in self.mdp.dist(c as usize) {
                x += p * v[self.rep(t)];
                n += 1;
            }
            rounding::up(x, n)
        };
        let choices = self.node_choices(comp, i);
        let mut best = value(choices[0]);
        for &c in &choices[1..] {
            let x = value(c);
            if self.better(x, best) {
                best = x;
            }
        }
        best
    }
}
