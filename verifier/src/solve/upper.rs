//! The flat-group upper-bound certificate for maximised reachability
//! ([`Problem::grouped_upper`]): a guess constant on groups of near-equal lower bounds,
//! checked as a pre-fixpoint of the Bellman operator group by group from a worklist, with
//! the check near equality decided exactly ([`crate::exact_sign`]).

use super::{met, Component, Problem};
use crate::exact_sign;
use crate::invariant::{self, IndexError};
use std::collections::VecDeque;

/// Compressed-row offsets for `k` rows from the row of each entry (each `< k`): row `r` owns
/// `offsets[r]..offsets[r + 1]`.
#[expect(clippy::indexing_slicing, reason = "rows < k, and the offsets have k + 1 entries")]
fn offsets(k: usize, rows: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut start = vec![0usize; k + 1];
    for r in rows {
        start[r + 1] += 1;
    }
    for r in 0..k {
        start[r + 1] += start[r];
    }
    start
}

/// Append to `queue` each of `items` not yet `queued` (items `< queued.len()`).
#[expect(clippy::indexing_slicing, reason = "items are group names, < queued.len()")]
fn enqueue(queue: &mut VecDeque<usize>, queued: &mut [bool], items: impl IntoIterator<Item = usize>) {
    for h in items {
        if !queued[h] {
            queued[h] = true;
            queue.push_back(h);
        }
    }
}

/// The groups of one check, by their initial assignment (a group is named by a member node):
/// each group's members in sweep order, and the groups to revisit when a group's value rises
/// (those with a choice exiting into it).
struct GroupIndex {
    /// Per group name, the first of its members in `members`; one extra entry at the end.
    member_start: Vec<usize>,
    /// Member nodes, group after group.
    members: Vec<usize>,
    /// Per group name, the first of its predecessors in `preds`; one extra entry at the end.
    pred_start: Vec<usize>,
    /// Predecessor groups, group after group.
    preds: Vec<u32>,
}

impl GroupIndex {
    /// Index the groups `group` (per node, its group's name, a node `< k`) of `comp`, with
    /// members in `order` (a permutation of the nodes).
    #[expect(clippy::indexing_slicing, reason = "group names and nodes < k = comp.nodes.len(); offsets have k + 1 entries")]
    fn new(problem: &Problem<'_>, comp: &Component, pos: &[u32], group: &[usize], order: &[u32]) -> GroupIndex {
        let k = comp.nodes.len();
        let member_start = offsets(k, (0..k).map(|i| group[i]));
        let mut fill = member_start.clone();
        let mut members = vec![0usize; k];
        for &i in order {
            let i = i as usize;
            let g = group[i];
            members[fill[g]] = i;
            fill[g] += 1;
        }
        let mut edges: Vec<(u32, u32)> = Vec::new();
        let mut seen: Vec<usize> = Vec::new();
        for i in 0..k {
            let g = group[i];
            seen.clear();
            for &c in problem.node_choices(comp, i) {
                for (t, _) in problem.mdp.dist(c as usize) {
                    if let Some(h) = problem.local(pos, t).map(|j| group[j]) {
                        if h != g && !seen.contains(&h) {
                            seen.push(h);
                            // Group names are nodes, fewer than the states: they fit `u32`.
                            edges.push((h as u32, g as u32));
                        }
                    }
                }
            }
        }
        edges.sort_unstable();
        edges.dedup();
        let pred_start = offsets(k, edges.iter().map(|&(h, _)| h as usize));
        let preds = edges.into_iter().map(|(_, g)| g).collect();
        let index = GroupIndex { member_start, members, pred_start, preds };
        debug_assert_eq!(index.validate(k), Ok(()));
        index
    }

    /// Check the layout for `k` nodes: both offset arrays have `k + 1` entries from 0 to the
    /// length of what they index without decreasing, and members and predecessors are nodes.
    fn validate(&self, k: usize) -> Result<(), IndexError> {
        const S: &str = "group index";
        invariant::offsets(S, "member_start", &self.member_start, k, self.members.len())?;
        invariant::indices(S, "members", &self.members, k)?;
        invariant::offsets(S, "pred_start", &self.pred_start, k, self.preds.len())?;
        invariant::indices(S, "preds", &self.preds, k)
    }

    /// The members of group `g` (by its initial name), in sweep order.
    #[expect(clippy::indexing_slicing, reason = "layout checked by GroupIndex::validate; g < k")]
    fn members(&self, g: usize) -> &[usize] {
        &self.members[self.member_start[g]..self.member_start[g + 1]]
    }

    /// The groups with a choice exiting into group `g` (by initial names).
    #[expect(clippy::indexing_slicing, reason = "layout checked by GroupIndex::validate; g < k")]
    fn preds(&self, g: usize) -> impl Iterator<Item = usize> + '_ {
        self.preds[self.pred_start[g]..self.pred_start[g + 1]].iter().map(|&h| h as usize)
    }
}

#[expect(clippy::indexing_slicing, reason = "nodes and group names < k = comp.nodes.len(); per-state vectors have one entry per state")]
impl Problem<'_> {
    /// Upper bound from a guess that is constant on *flat groups*: states joined (single
    /// linkage) by transitions between values within `ε/8` relative of each other, whose
    /// lower bounds span at most `ε` relative. Each group is guessed at its largest lower bound
    /// times `1 + ε/2`. The guess `G` is then checked to be a pre-fixpoint of the Bellman
    /// operator, `T(G) ≤ G`, which proves `G ≥` the least fixpoint, i.e. the reachability
    /// probability (Knaster–Tarski; no uniqueness of the fixpoint is needed). Because a choice's
    /// mass inside its own group meets the very same number, the check reduces to
    /// `Σ_{t∉g} P(t)·G(t) ≤ (Σ_{t∉g} P(t))·G_g`: choices that wander inside a near-flat region
    /// (where the plain optimistic check fails on rounding, and upper iteration needs ~10^11
    /// sweeps) pass exactly, and only the moves between groups need slack. Where a group's
    /// guess is too low it rises to its exits' value; groups are revisited from a worklist
    /// when an exit rose, and the check near equality is decided exactly
    /// ([`exact_sign`]), so stationary values never creep by rounding.
    ///
    /// `order` is the sweep order (a permutation of the node indices).
    pub(super) fn grouped_upper(&self, comp: &Component, pos: &[u32], order: &[u32], lower: &[f64], upper: &mut [f64]) -> bool {
        let eps = self.opts.epsilon;
        let k = comp.nodes.len();
        let local = |t: usize| self.local(pos, t);
        let node = |i: usize| comp.nodes[i] as usize;
        let lo = |i: usize| lower[node(i)];
        let mut parent: Vec<usize> = (0..k).collect();
        let find = |parent: &mut Vec<usize>, mut i: usize| -> usize {
            loop {
                let p = parent[i];
                if p == i {
                    break;
                }
                let grandparent = parent[p];
                parent[i] = grandparent;
                i = grandparent;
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
                            parent[ra.max(rb)] = ra.min(rb);
                        }
                    }
                }
            }
        }
        let mut group: Vec<usize> = (0..k).map(|i| find(&mut parent, i)).collect();
        let (mut group_max, mut group_min) = (vec![0.0f64; k], vec![f64::INFINITY; k]);
        for (i, &g) in group.iter().enumerate() {
            group_max[g] = group_max[g].max(lo(i));
            group_min[g] = group_min[g].min(lo(i));
        }
        let cap = |i: usize| upper[node(i)];
        // The guess per node.
        let mut guess = vec![0.0f64; k];
        for i in 0..k {
            let g = group[i];
            let base = if group_max[g] <= group_min[g] * (1.0 + eps) { group_max[g] } else { lo(i) };
            guess[i] = (base * (1.0 + eps / 2.0) + 1e-300).min(cap(i)).max(lo(i));
        }
        // A group's members must share one guess: a member whose guess differs from its
        // group's (capped by its known bound, or the group spans more than ε) goes alone.
        for i in 0..k {
            let g = group[i];
            if g != i && guess[g] != guess[i] {
                group[i] = i;
            }
        }
        let index = GroupIndex::new(self, comp, pos, &group, order);
        let groups: Vec<usize> = order.iter().map(|&i| i as usize).filter(|&i| group[i] == i).collect();
        // A worklist in sweep order: every group is checked once, and again whenever an exit
        // of it rose. When the list runs empty, every group has passed its check against the
        // current values of its exits, so `T(U) ≤ U` holds everywhere.
        let mut queue = std::collections::VecDeque::with_capacity(groups.len());
        let mut queued = vec![false; k];
        enqueue(&mut queue, &mut queued, groups.iter().copied());
        let full = groups.len().max(1);
        let original = group.clone();
        let mut dissolved = vec![false; k];
        let mut visits = 0usize;
        let mut expansion = Vec::new();
        let mut rising: Vec<u32> = Vec::new();
        while let Some(g) = queue.pop_front() {
            queued[g] = false;
            visits += 1;
            // A dissolved group's members are singletons now (named by themselves).
            let og = original[g];
            let all = index.members(og);
            let ms: &[usize] = if dissolved[og] { std::slice::from_ref(&g) } else { all };
            let old = guess[g];
            // The group's new value: the largest exit value, mass-normalised, over its
            // members' choices (mass inside the group meets the group's own value), each
            // rounded up by a bound on its rounding error.
            let exit_value = |t: usize| -> Option<f64> {
                match local(t) {
                    Some(j) if group[j] == g => None,
                    Some(j) => Some(guess[j]),
                    None => Some(upper[self.rep(t)]),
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
                dissolved[og] = true;
                for &i in all {
                    group[i] = i;
                    guess[i] = new.min(cap(i));
                }
                enqueue(&mut queue, &mut queued, all.iter().copied().chain(index.preds(og)));
                continue;
            }
            let new = new.min(limit);
            if new > old && old < limit {
                // A guess that has risen beyond ε of the lower bound cannot close the gap; the
                // lower bound is not yet good enough, so stop and let the caller iterate on.
                if visits > full && ms.iter().any(|&i| !met(lo(i), new, eps)) || visits > 256 * full {
                    return false;
                }
                let siblings = if dissolved[og] { all } else { &[] };
                enqueue(&mut queue, &mut queued, siblings.iter().copied().chain(index.preds(og)));
            }
            for &i in ms {
                guess[i] = new;
            }
        }
        let mut all_met = true;
        for (&s, &g) in comp.nodes.iter().zip(&guess) {
            let s = s as usize;
            let h = g.min(upper[s]).max(lower[s]);
            upper[s] = h;
            all_met &= met(lower[s], h, eps);
        }
        all_met
    }
}
