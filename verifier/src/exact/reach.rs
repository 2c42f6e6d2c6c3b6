//! Exact `Pmax` / `Pmin` of `stay U target` (unbounded and step-bounded) by graph
//! pre-computation and exact policy iteration, and the per-component solve behind the float
//! solver's fallback ([`Fallback`]).

use super::fast;
use super::linear::{self, Row, RowF};
use super::rational::{bits, exact_f64, show, simplest_f64, simplest_near, to_f64, Rational, Round};
use super::{Budget, ExactError, ExactOptions};
use crate::graph::{self, Preds};
use crate::scc::mecs;
use crate::solve::Reach;
use num_traits::{One, Zero};
use safespec_compiler::mdp::{Mdp, OptDir};
use std::collections::HashMap;

/// Exact values of a reachability objective.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactSolution {
    /// The value of every state.
    pub values: Vec<Rational>,
    /// An optimal choice (MDP choice number) per undecided state; 0 elsewhere.
    pub policy: Vec<u32>,
    /// States left undecided by the graph pre-computation (collapsed end components count once).
    pub maybe_states: usize,
    /// Policy-iteration rounds (for step-bounded objectives: the number of steps).
    pub iterations: usize,
    /// Bit operations the rational arithmetic took.
    pub work: u64,
}

impl ExactSolution {
    /// The extreme value over the initial states, in the objective's own direction: the
    /// largest for `max`, the smallest otherwise (state 0 when there are no initial states).
    pub fn over_initial(&self, mdp: &Mdp, max: bool) -> Rational {
        let mut values = mdp.initial.iter().filter_map(|&s| self.values.get(s as usize));
        let first = values.next().or_else(|| self.values.first()).cloned().unwrap_or_default();
        values.fold(first, |a, b| if (max && *b > a) || (!max && *b < a) { b.clone() } else { a })
    }
}

/// The model's probabilities as fractions, per distribution: first each probability read as
/// the simplest fraction that rounds to it; when a choice's fractions do not sum to exactly 1
/// (a probability computed in floats, like `1 - p`), the reading is widened to a few units in
/// the last place ([`simplest_near`], 2 to 1024 half-gaps), the smallest widening at which the
/// sum is exactly 1 winning. Results are cached by the distribution's sorted probabilities.
#[derive(Default)]
struct Probs {
    /// Sorted bit patterns of a distribution's probabilities -> their fractions.
    cache: HashMap<Vec<u64>, Vec<Rational>>,
}

impl Probs {
    /// The fractions of choice `c` of state `s`, one per transition (in the MDP's order), or
    /// [`ExactError::NotRational`] when no reading sums to exactly 1.
    fn dist(&mut self, mdp: &Mdp, s: usize, c: usize) -> Result<Vec<(usize, Rational)>, ExactError> {
        let mut key: Vec<u64> = mdp.dist(c).map(|(_, p)| p.to_bits()).collect();
        key.sort_unstable();
        if !self.cache.contains_key(&key) {
            let fractions = Self::read(&key).map_err(|sum| ExactError::NotRational { state: s, choice: c - mdp.choices(s).start, sum })?;
            self.cache.insert(key.clone(), fractions);
        }
        let fractions = self.cache.get(&key).ok_or_else(|| ExactError::Internal("probability cache".into()))?;
        mdp.dist(c)
            .map(|(t, p)| {
                let at = key.binary_search(&p.to_bits()).map_err(|_| ExactError::Internal("probability cache".into()))?;
                Ok((t, fractions.get(at).cloned().unwrap_or_default()))
            })
            .collect()
    }

    /// Fractions for the sorted probabilities `key` summing to exactly 1; the first reading's
    /// sum as a fraction when none does.
    fn read(key: &[u64]) -> Result<Vec<Rational>, String> {
        let exact: Vec<Rational> = key.iter().map(|&b| simplest_f64(f64::from_bits(b)).unwrap_or_default()).collect();
        let sum: Rational = exact.iter().sum();
        if sum.is_one() {
            return Ok(exact);
        }
        let mut widen = 2;
        while widen <= 1024 {
            let near: Vec<Rational> =
                key.iter().zip(&exact).map(|(&b, e)| simplest_near(f64::from_bits(b), widen).unwrap_or_else(|| e.clone())).collect();
            if near.iter().sum::<Rational>().is_one() {
                return Ok(near);
            }
            widen *= 2;
        }
        Err(show(&sum))
    }
}

/// One usable choice of a node: `value = b + self_p x_node + Σ inner p x_j`, exactly and
/// (for the pre-filter) in floats.
struct Choice {
    /// The MDP's choice number.
    id: u32,
    self_p: Rational,
    inner: Vec<(u32, Rational)>,
    b: Rational,
    self_f: f64,
    inner_f: Vec<(u32, f64)>,
    b_f: f64,
}

/// The equations of a set of nodes: per node its usable choices, exits folded into constants.
struct Region {
    /// Per node, the first of its choices in `choices`; one extra entry at the end.
    start: Vec<usize>,
    choices: Vec<Choice>,
}

/// How the exits of a region are valued and where a state belongs.
struct Layout<'a> {
    mdp: &'a Mdp,
    /// Node index of a state inside the region, `None` for an exit.
    local: &'a dyn Fn(usize) -> Option<usize>,
}

impl Region {
    /// Build the region of `usable` choices (per node, MDP choice numbers; the owning state
    /// of each is given for error messages) with exits valued by `exit` (by state).
    fn new(
        lay: &Layout<'_>,
        usable: &[Vec<(usize, u32)>],
        exit: &dyn Fn(usize) -> Rational,
        probs: &mut Probs,
        budget: &mut Budget,
    ) -> Result<Region, ExactError> {
        let mut start = Vec::with_capacity(usable.len() + 1);
        let mut choices = Vec::new();
        for (i, list) in usable.iter().enumerate() {
            start.push(choices.len());
            if list.is_empty() {
                return Err(ExactError::Internal("an undecided state without a usable choice".into()));
            }
            for &(s, c) in list {
                let mut self_p = Rational::zero();
                let mut inner: Vec<(u32, Rational)> = Vec::new();
                let mut b = Rational::zero();
                for (t, pr) in probs.dist(lay.mdp, s, c as usize)? {
                    match (lay.local)(t) {
                        Some(j) if j == i => self_p += pr,
                        // Node indices fit u32 (fewer nodes than states).
                        Some(j) => inner.push((j as u32, pr)),
                        None => {
                            let v = exit(t);
                            budget.charge(bits(&v) + bits(&pr))?;
                            b += pr * v;
                        }
                    }
                }
                inner.sort_unstable_by_key(|&(j, _)| j);
                let mut merged: Vec<(u32, Rational)> = Vec::with_capacity(inner.len());
                for (j, p) in inner {
                    match merged.last_mut() {
                        Some((k, q)) if *k == j => *q += p,
                        _ => merged.push((j, p)),
                    }
                }
                let inner_f = merged.iter().map(|(j, p)| (*j, to_f64(p, Round::Nearest))).collect();
                let (self_f, b_f) = (to_f64(&self_p, Round::Nearest), to_f64(&b, Round::Nearest));
                choices.push(Choice { id: c, self_p, inner: merged, b, self_f, inner_f, b_f });
            }
        }
        start.push(choices.len());
        Ok(Region { start, choices })
    }

    fn nodes(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// The choices of node `i` (indices into `choices`).
    #[expect(clippy::indexing_slicing, reason = "i < nodes(): start has nodes() + 1 entries")]
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.start[i]..self.start[i + 1]
    }

    /// The exact value of choice `c` (of node `i`) on the values `x`.
    #[expect(clippy::indexing_slicing, reason = "c indexes choices; inner node indices index x (one value per node)")]
    fn value(&self, c: usize, i: usize, x: &[Rational], budget: &mut Budget) -> Result<Rational, ExactError> {
        let ch = &self.choices[c];
        let mut work = bits(&ch.b) + 1;
        let mut v = ch.b.clone();
        if !ch.self_p.is_zero() {
            work += bits(&ch.self_p) + bits(&x[i]);
            v = fast::mul_add(&v, &ch.self_p, &x[i]);
        }
        for (j, p) in &ch.inner {
            work += bits(p) + bits(&x[*j as usize]);
            v = fast::mul_add(&v, p, &x[*j as usize]);
        }
        budget.charge(work)?;
        Ok(v)
    }

    /// The float value of choice `c` (of node `i`) on the float values `x`.
    #[expect(clippy::indexing_slicing, reason = "c indexes choices; inner node indices index x (one value per node)")]
    fn value_f(&self, c: usize, i: usize, x: &[f64]) -> f64 {
        let ch = &self.choices[c];
        ch.b_f + ch.self_f * x[i] + ch.inner_f.iter().map(|&(j, p)| p * x[j as usize]).sum::<f64>()
    }

    /// The first policy: a bounded number of Gauss–Seidel value-iteration sweeps from 0 in
    /// floats, then the greedy choice per node (the first choice when `sweeps` is 0).
    #[expect(clippy::indexing_slicing, reason = "i < nodes(); choice indices from range(i)")]
    fn float_start(&self, opt: OptDir, sweeps: u64) -> Vec<usize> {
        let n = self.nodes();
        let mut pol: Vec<usize> = (0..n).map(|i| self.start[i]).collect();
        if sweeps == 0 {
            return pol;
        }
        let work = self.choices.iter().map(|c| c.inner_f.len() as u64 + 1).sum::<u64>().max(1);
        let sweeps = sweeps.min((100_000_000 / work).max(1));
        let mut x = vec![0.0; n];
        for _ in 0..sweeps {
            let mut delta = 0.0f64;
            for i in 0..n {
                let mut best = (self.value_f(pol[i], i, &x), pol[i]);
                for c in self.range(i) {
                    let v = self.value_f(c, i, &x);
                    if better(opt, v, best.0) {
                        best = (v, c);
                    }
                }
                delta = delta.max((best.0 - x[i]).abs());
                (x[i], pol[i]) = best;
            }
            if delta <= 1e-15 {
                break;
            }
        }
        pol
    }

    /// Policy iteration in floating point from `pol`: each policy evaluated by [`linear::solve_f64`],
    /// a node switched only when another choice is better by more than the float noise. Only
    /// a first policy for the exact iteration (each exact round costs far more than a float
    /// one, and near ties make the exact iteration switch a few nodes per round); the exact
    /// iteration decides optimality on its own. Stops at the first policy the floats cannot
    /// improve, after [`FLOAT_ROUNDS`] rounds, or when a solve fails or exceeds its work cap.
    #[expect(clippy::indexing_slicing, reason = "pol has one choice index per node; choice indices from range(i)")]
    fn float_policy_iteration(&self, opt: OptDir, mut pol: Vec<usize>) -> Vec<usize> {
        let max_work = self.choices.iter().map(|c| c.inner_f.len() as u64 + 1).sum::<u64>().saturating_mul(1000).max(1 << 20);
        for _ in 0..FLOAT_ROUNDS {
            let rows: Vec<RowF> = pol
                .iter()
                .map(|&c| {
                    let ch = &self.choices[c];
                    RowF { diag: ch.self_f, entries: ch.inner_f.clone(), b: ch.b_f }
                })
                .collect();
            let Some(x) = linear::solve_f64(rows, max_work) else { return pol };
            let mut switched = false;
            for (i, slot) in pol.iter_mut().enumerate() {
                let cur = *slot;
                let mut best = (self.value_f(cur, i, &x), cur);
                for c in self.range(i) {
                    let v = self.value_f(c, i, &x);
                    let tol = 1e-12 * (1.0 + v.abs());
                    let wins = match opt {
                        OptDir::Max => v > best.0 + tol,
                        OptDir::Min => v < best.0 - tol,
                    };
                    if wins {
                        best = (v, c);
                    }
                }
                if best.1 != cur {
                    *slot = best.1;
                    switched = true;
                }
            }
            if !switched {
                break;
            }
        }
        pol
    }

    /// Exact policy iteration from `pol` (one choice index per node): the optimal values, an
    /// optimal policy and the number of rounds.
    #[expect(clippy::indexing_slicing, reason = "pol has one choice index per node; x one value per node")]
    fn iterate(
        &self,
        opt: OptDir,
        mut pol: Vec<usize>,
        opts: &ExactOptions,
        budget: &mut Budget,
    ) -> Result<(Vec<Rational>, Vec<usize>, usize), ExactError> {
        let n = self.nodes();
        pol = self.float_policy_iteration(opt, pol);
        for round in 1..=opts.max_iterations {
            let rows: Vec<Row> = pol
                .iter()
                .map(|&c| {
                    let ch = &self.choices[c];
                    Row { diag: ch.self_p.clone(), entries: ch.inner.clone(), b: ch.b.clone() }
                })
                .collect();
            let x = linear::solve(rows, budget)?;
            let xf: Vec<f64> = x.iter().map(|v| to_f64(v, Round::Nearest)).collect();
            let mut switched = false;
            for i in 0..n {
                let cur = pol[i];
                let mut candidates: Vec<(f64, usize)> = Vec::new();
                for c in self.range(i) {
                    if c == cur {
                        continue;
                    }
                    // Pre-filter: values and constants lie in [0, 1] and every float here is
                    // within a relative 2^-52 of its exact counterpart, so the float value of
                    // a choice with k terms is within (k + 3) 2^-52 of the exact one; a choice
                    // whose float value is worse by more than (k + 8) 2^-50 is worse exactly.
                    let qf = self.value_f(c, i, &xf);
                    let tol = (self.choices[c].inner_f.len() as f64 + 8.0) * f64::powi(2.0, -50);
                    let plausible = match opt {
                        OptDir::Max => qf > xf[i] - tol,
                        OptDir::Min => qf < xf[i] + tol,
                    };
                    if plausible {
                        candidates.push((qf, c));
                    }
                }
                // Most promising first; ties by choice index.
                candidates.sort_by(|a, b| match opt {
                    OptDir::Max => b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)),
                    OptDir::Min => a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)),
                });
                for (_, c) in candidates {
                    let q = self.value(c, i, &x, budget)?;
                    let strictly = match opt {
                        OptDir::Max => q > x[i],
                        OptDir::Min => q < x[i],
                    };
                    if strictly {
                        pol[i] = c;
                        switched = true;
                        break;
                    }
                }
            }
            if !switched {
                return Ok((x, pol, round));
            }
        }
        Err(ExactError::Iterations { limit: opts.max_iterations })
    }
}

fn better(opt: OptDir, a: f64, b: f64) -> bool {
    match opt {
        OptDir::Max => a > b,
        OptDir::Min => a < b,
    }
}

/// Graph pre-computation of `stay U target`: the states with some positive probability (in
/// the objective's direction) and those with probability 1.
fn precompute(mdp: &Mdp, preds: &Preds, q: &Reach<'_>) -> (Vec<bool>, Vec<bool>) {
    match q.opt {
        OptDir::Max => (graph::exists_positive(mdp, preds, q.stay, q.target), graph::exists_one(mdp, preds, q.stay, q.target)),
        OptDir::Min => {
            let pos = graph::forall_positive(mdp, preds, q.stay, q.target);
            let one = graph::forall_one(mdp, preds, q.stay, q.target, &pos);
            (pos, one)
        }
    }
}

/// Exact `Pmax` / `Pmin` of `stay U target` (`F target` without `stay`). The state sets have
/// one flag per state of `mdp` (a valid MDP); `preds` are its predecessor lists.
#[expect(clippy::indexing_slicing, reason = "state sets have one flag per state; MEC members and successors are states")]
pub fn reach(mdp: &Mdp, preds: &Preds, q: &Reach<'_>, opts: &ExactOptions) -> Result<ExactSolution, ExactError> {
    let n = mdp.num_states();
    if q.target.len() != n || q.stay.is_some_and(|s| s.len() != n) {
        return Err(ExactError::Internal("a state set of the wrong length".into()));
    }
    let (positive, one) = precompute(mdp, preds, q);
    let maybe: Vec<bool> = (0..n).map(|s| positive[s] && !one[s]).collect();
    // State numbers fit u32 (the MDP's successors are u32).
    let mut rep: Vec<u32> = (0..n).map(|s| s as u32).collect();
    if q.opt == OptDir::Max {
        for m in mecs(mdp, preds, &maybe) {
            if let Some(&r) = m.first() {
                for &s in &m {
                    rep[s as usize] = r;
                }
            }
        }
    }
    let mut nodes: Vec<u32> = (0..n).filter(|&s| maybe[s] && rep[s] as usize == s).map(|s| s as u32).collect();
    if nodes.len() > opts.max_states {
        return Err(ExactError::TooLarge { states: nodes.len(), limit: opts.max_states });
    }
    // Nearest the target first: the float sweeps that pick the first policy carry values
    // outward in one pass.
    let order = graph::distance_to(mdp, preds, q.target);
    nodes.sort_unstable_by_key(|&s| (order[s as usize], s));
    let mut pos = vec![u32::MAX; n];
    for (i, &s) in nodes.iter().enumerate() {
        pos[s as usize] = i as u32;
    }
    let node_of = |s: usize| -> Option<usize> {
        let p = pos[rep[s] as usize];
        (maybe[s] && p != u32::MAX).then_some(p as usize)
    };
    let mut usable: Vec<Vec<(usize, u32)>> = vec![Vec::new(); nodes.len()];
    for s in (0..n).filter(|&s| maybe[s]) {
        let Some(i) = node_of(s) else { continue };
        for c in mdp.choices(s) {
            // For Pmax, choices that stay inside a collapsed end component are dropped: staying
            // forever reaches nothing, and the component's value is that of its best exit.
            let internal = mdp.dist(c).all(|(t, _)| node_of(t) == Some(i));
            if !(internal && q.opt == OptDir::Max) {
                // Choice numbers fit u32 (the MDP's offsets are u32).
                usable[i].push((s, c as u32));
            }
        }
    }
    let mut budget = Budget::new(opts.max_work);
    let mut probs = Probs::default();
    let lay = Layout { mdp, local: &node_of };
    let exit = |t: usize| if one[t] { Rational::one() } else { Rational::zero() };
    let region = Region::new(&lay, &usable, &exit, &mut probs, &mut budget)?;
    let start = region.float_start(q.opt, opts.hint_sweeps);
    let (x, pol, rounds) = region.iterate(q.opt, start, opts, &mut budget)?;
    let mut values = vec![Rational::zero(); n];
    let mut policy = vec![0u32; n];
    for s in 0..n {
        if one[s] {
            values[s] = Rational::one();
        } else if let Some(i) = node_of(s) {
            values[s] = x[i].clone();
            policy[s] = region.choices[pol[i]].id;
        }
    }
    Ok(ExactSolution { values, policy, maybe_states: nodes.len(), iterations: rounds, work: budget.spent() })
}

/// Exact probability of reaching the target within `steps` steps (through `stay` states),
/// by `steps` rounds of exact value iteration.
#[expect(clippy::indexing_slicing, reason = "state sets and value vectors have one entry per state; successors are states")]
pub fn bounded_reach(mdp: &Mdp, q: &Reach<'_>, steps: u32, opts: &ExactOptions) -> Result<ExactSolution, ExactError> {
    let n = mdp.num_states();
    if q.target.len() != n || q.stay.is_some_and(|s| s.len() != n) {
        return Err(ExactError::Internal("a state set of the wrong length".into()));
    }
    let free = |s: usize| !q.target[s] && q.stay.is_none_or(|st| st[s]);
    let undecided = (0..n).filter(|&s| free(s)).count();
    if undecided > opts.max_states {
        return Err(ExactError::TooLarge { states: undecided, limit: opts.max_states });
    }
    let mut probs = Probs::default();
    let mut budget = Budget::new(opts.max_work);
    let mut dists: Vec<Vec<(usize, Rational)>> = Vec::new();
    let mut first = Vec::with_capacity(n + 1);
    for s in 0..n {
        first.push(dists.len());
        if free(s) {
            for c in mdp.choices(s) {
                dists.push(probs.dist(mdp, s, c)?);
            }
        }
    }
    first.push(dists.len());
    let mut x: Vec<Rational> = (0..n).map(|s| if q.target[s] { Rational::one() } else { Rational::zero() }).collect();
    let mut policy = vec![0u32; n];
    let mut rounds = 0usize;
    for _ in 0..steps {
        rounds += 1;
        let mut y = x.clone();
        for s in (0..n).filter(|&s| free(s)) {
            let mut best: Option<(Rational, usize)> = None;
            for (k, c) in mdp.choices(s).enumerate() {
                let mut v = Rational::zero();
                let mut work = 1;
                for (t, pr) in &dists[first[s] + k] {
                    work += bits(pr) + bits(&x[*t]);
                    v += pr * &x[*t];
                }
                budget.charge(work)?;
                let take = match &best {
                    None => true,
                    Some((b, _)) => match q.opt {
                        OptDir::Max => v > *b,
                        OptDir::Min => v < *b,
                    },
                };
                if take {
                    best = Some((v, c));
                }
            }
            if let Some((v, c)) = best {
                y[s] = v;
                // Choice numbers fit u32 (the MDP's offsets are u32).
                policy[s] = c as u32;
            }
        }
        // A round that changes no value is a fixed point: every later round is the same.
        let fixed = y == x;
        x = y;
        if fixed {
            break;
        }
    }
    Ok(ExactSolution { values: x, policy, maybe_states: undecided, iterations: rounds, work: budget.spent() })
}

/// Most rounds of [`Region::float_policy_iteration`].
const FLOAT_ROUNDS: usize = 200;

/// One component of the float solver, handed over when its bounds stall: its nodes (states
/// that stand for themselves or a collapsed end component) and their usable choices.
pub struct Fallback<'a> {
    /// The MDP.
    pub mdp: &'a Mdp,
    /// Max or min.
    pub opt: OptDir,
    /// Per node, its usable choices (MDP choice numbers).
    pub choices: Vec<&'a [u32]>,
    /// Node index of a state inside the component, `None` for an exit.
    pub local: &'a dyn Fn(usize) -> Option<usize>,
    /// The state whose bounds stand for an exit state (its end component's representative).
    pub rep: &'a dyn Fn(usize) -> usize,
    /// Whether an exit state's value is decided exactly (by graph analysis), so that its
    /// lower bound is its value.
    pub decided: &'a dyn Fn(usize) -> bool,
}

/// Result of [`Fallback::solve`]: bounds per node, rounded outward, and a choice per node.
#[derive(Debug, Clone, PartialEq)]
pub struct FallbackResult {
    /// Lower bound per node.
    pub lower: Vec<f64>,
    /// Upper bound per node.
    pub upper: Vec<f64>,
    /// An optimal choice per node (for the lower exits).
    pub policy: Vec<u32>,
    /// Whether every exit was decided, so that the bounds enclose the exact value itself.
    pub exact: bool,
}

impl Fallback<'_> {
    /// Solve the component exactly with its exits at their bounds `lower` / `upper` (by
    /// state). The optimal value is monotone in the exit values, so solving once with every
    /// exit at its lower bound and once at its upper bound brackets the truth; when every exit
    /// is decided, one solve gives the exact value. `policy` (by node) is the float solver's
    /// choice, the first policy where it is usable.
    pub fn solve(&self, lower: &[f64], upper: &[f64], policy: &[u32], opts: &ExactOptions) -> Result<FallbackResult, ExactError> {
        let n = self.choices.len();
        if n > opts.max_states {
            return Err(ExactError::TooLarge { states: n, limit: opts.max_states });
        }
        let owner = |c: u32| -> usize {
            let starts = &self.mdp.choice_start;
            starts.partition_point(|&x| x <= c).saturating_sub(1)
        };
        let usable: Vec<Vec<(usize, u32)>> = self.choices.iter().map(|cs| cs.iter().map(|&c| (owner(c), c)).collect()).collect();
        let lay = Layout { mdp: self.mdp, local: self.local };
        let exact_exits = self
            .choices
            .iter()
            .flat_map(|cs| cs.iter())
            .all(|&c| self.mdp.dist(c as usize).all(|(t, _)| (self.local)(t).is_some() || (self.decided)(t)));
        let mut budget = Budget::new(opts.max_work);
        let mut probs = Probs::default();
        let at = |v: &[f64], t: usize| exact_f64(v.get((self.rep)(t)).copied().unwrap_or(0.0)).unwrap_or_default();
        let lo_exit = |t: usize| at(lower, t);
        let region_lo = Region::new(&lay, &usable, &lo_exit, &mut probs, &mut budget)?;
        let start: Vec<usize> = (0..n)
            .map(|i| {
                let r = region_lo.range(i);
                let hint = policy.get(i).copied();
                r.clone().find(|&c| region_lo.choices.get(c).is_some_and(|ch| Some(ch.id) == hint)).unwrap_or(r.start)
            })
            .collect();
        let (x_lo, pol, _) = region_lo.iterate(self.opt, start, opts, &mut budget)?;
        let x_hi = if exact_exits {
            x_lo.clone()
        } else {
            let hi_exit = |t: usize| at(upper, t);
            let region_hi = Region::new(&lay, &usable, &hi_exit, &mut probs, &mut budget)?;
            region_hi.iterate(self.opt, pol.clone(), opts, &mut budget)?.0
        };
        Ok(FallbackResult {
            lower: x_lo.iter().map(|v| to_f64(v, Round::Down)).collect(),
            upper: x_hi.iter().map(|v| to_f64(v, Round::Up)).collect(),
            policy: pol.iter().map(|&c| region_lo.choices.get(c).map_or(0, |ch| ch.id)).collect(),
            exact: exact_exits,
        })
    }
}
