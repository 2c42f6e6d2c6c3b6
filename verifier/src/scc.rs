//! Strongly connected components (one iterative Tarjan, [`SccScratch::tarjan`], shared by the
//! MDP's state graph here and by [`crate::linear`]'s policy systems) and maximal end
//! components.

use crate::graph::Preds;
use safespec_compiler::mdp::Mdp;

const UNSEEN: u32 = u32::MAX;

/// Where the successor enumeration of one node stands (two counters, meaning up to the
/// graph: for an MDP state, the choice and the transition within it).
pub type Cursor = [usize; 2];

/// Reusable Tarjan bookkeeping over the nodes `0..n` of one graph; only touched entries are
/// reset, so many small calls cost time proportional to what they visit.
pub struct SccScratch {
    index: Vec<u32>,
    low: Vec<u32>,
    on_stack: Vec<bool>,
}

impl SccScratch {
    /// Scratch space for a graph with `n` nodes (an MDP with `n` states).
    pub fn new(n: usize) -> Self {
        SccScratch { index: vec![UNSEEN; n], low: vec![0; n], on_stack: vec![false; n] }
    }

    /// Strongly connected components of the sub-graph of states with `member(s)`, reached from
    /// `roots`, using only choices with `use_choice(c)`. Components come in reverse topological
    /// order: every component's successors come before it.
    #[expect(clippy::indexing_slicing, reason = "transition offsets validated by Mdp::validate")]
    pub fn sccs(&mut self, mdp: &Mdp, roots: &[u32], member: &dyn Fn(usize) -> bool, use_choice: &dyn Fn(usize) -> bool) -> Vec<Vec<u32>> {
        // Successors in order: the choices of `s`, each choice's transitions, members only.
        let next = |s: usize, cursor: &mut Cursor| -> Option<usize> {
            let choices = mdp.choices(s);
            while choices.start + cursor[0] < choices.end {
                let c = choices.start + cursor[0];
                if use_choice(c) {
                    let transitions = mdp.transitions(c);
                    while transitions.start + cursor[1] < transitions.end {
                        let t = mdp.succ[transitions.start + cursor[1]] as usize;
                        cursor[1] += 1;
                        if member(t) {
                            return Some(t);
                        }
                    }
                }
                cursor[0] += 1;
                cursor[1] = 0;
            }
            None
        };
        self.tarjan(roots.iter().map(|&r| r as usize).filter(|&r| member(r)), next)
    }

    /// Tarjan's algorithm, iterative: the components reached from `roots` (in that order) in
    /// the graph whose successors of node `v` are enumerated by `next(v, cursor)` (from a
    /// zeroed cursor, advancing it; `None` when exhausted). Components come in reverse
    /// topological order (successors first), each in the order its nodes left the stack.
    ///
    /// Panics if a node is `>= n` of [`SccScratch::new`].
    #[expect(clippy::indexing_slicing, reason = "nodes < n of SccScratch::new, the length of its three arrays")]
    pub fn tarjan(
        &mut self,
        roots: impl IntoIterator<Item = usize>,
        mut next: impl FnMut(usize, &mut Cursor) -> Option<usize>,
    ) -> Vec<Vec<u32>> {
        let mut stack: Vec<u32> = Vec::new();
        let mut out: Vec<Vec<u32>> = Vec::new();
        let mut counter = 0u32;
        let mut frames: Vec<(usize, Cursor)> = Vec::new();
        let mut visit = |scratch: &mut SccScratch, v: usize, stack: &mut Vec<u32>| {
            scratch.index[v] = counter;
            scratch.low[v] = counter;
            scratch.on_stack[v] = true;
            counter += 1;
            // Node numbers fit `u32`: they index arrays of `u32` (state or unknown numbers).
            stack.push(v as u32);
        };
        for root in roots {
            if self.index[root] != UNSEEN {
                continue;
            }
            visit(self, root, &mut stack);
            frames.push((root, [0, 0]));
            while let Some((v, cursor)) = frames.last_mut() {
                let v = *v;
                let mut descend = None;
                while let Some(w) = next(v, cursor) {
                    let iw = self.index[w];
                    if iw == UNSEEN {
                        descend = Some(w);
                        break;
                    } else if self.on_stack[w] {
                        self.low[v] = self.low[v].min(iw);
                    }
                }
                if let Some(w) = descend {
                    visit(self, w, &mut stack);
                    frames.push((w, [0, 0]));
                    continue;
                }
                frames.pop();
                let lv = self.low[v];
                if let Some(&(p, _)) = frames.last() {
                    self.low[p] = self.low[p].min(lv);
                }
                if lv == self.index[v] {
                    let mut comp = Vec::new();
                    while let Some(x) = stack.pop() {
                        self.on_stack[x as usize] = false;
                        comp.push(x);
                        if x as usize == v {
                            break;
                        }
                    }
                    out.push(comp);
                }
            }
        }
        for comp in &out {
            for &x in comp {
                self.index[x as usize] = UNSEEN;
            }
        }
        out
    }
}

/// Maximal end components inside the states with `member[s]` (one flag per state): maximal
/// sets of states with, for each state, a choice that keeps the process inside, and strongly
/// connected under such choices. Each MEC's states are sorted; MECs are ordered by their
/// smallest state.
#[expect(
    clippy::indexing_slicing,
    reason = "states < num_states (Mdp::validate), choices < num_choices = preds.owner.len() (Preds::validate)"
)]
pub fn mecs(mdp: &Mdp, preds: &Preds, member: &[bool]) -> Vec<Vec<u32>> {
    let n = mdp.num_states();
    debug_assert_eq!(member.len(), n);
    let mut comp = vec![UNSEEN; n];
    let mut good = vec![0u32; n];
    let mut scratch = SccScratch::new(n);
    // State numbers fit `u32` (the MDP's successors are `u32`).
    let initial: Vec<u32> = (0..n).filter(|&s| member[s]).map(|s| s as u32).collect();
    let mut work: Vec<Vec<u32>> = vec![initial];
    let mut result = Vec::new();
    let mut next_id = 0u32;
    while let Some(candidate) = work.pop() {
        let id = next_id;
        next_id = next_id.wrapping_add(1);
        for &s in &candidate {
            comp[s as usize] = id;
        }
        // Count, per state, the choices that stay inside; drop states without one, repeatedly.
        let stays = |comp: &[u32], c: usize| mdp.dist(c).all(|(t, _)| comp[t] == id);
        let mut queue = Vec::new();
        for &s in &candidate {
            let k = mdp.choices(s as usize).filter(|&c| stays(&comp, c)).count();
            // At most the state's choice count, which fits `u32`.
            good[s as usize] = k as u32;
            if k == 0 {
                queue.push(s as usize);
            }
        }
        while let Some(s) = queue.pop() {
            if comp[s] != id {
                continue;
            }
            // Which choices into `s` were staying before `s` leaves?
            let mut affected: Vec<u32> = preds
                .into(s)
                .iter()
                .copied()
                .filter(|&c| comp[preds.owner[c as usize] as usize] == id)
                .filter(|&c| stays(&comp, c as usize))
                .collect();
            affected.sort_unstable();
            affected.dedup();
            comp[s] = UNSEEN;
            for c in affected {
                let o = preds.owner[c as usize] as usize;
                if o == s {
                    continue;
                }
                good[o] = good[o].saturating_sub(1);
                if good[o] == 0 {
                    queue.push(o);
                }
            }
        }
        let set: Vec<u32> = candidate.into_iter().filter(|&s| comp[s as usize] == id).collect();
        if set.is_empty() {
            continue;
        }
        if set.len() == 1 {
            result.push(set);
            continue;
        }
        let parts = {
            let comp_ref = &comp;
            scratch.sccs(mdp, &set, &|t| comp_ref[t] == id, &|c| stays(comp_ref, c))
        };
        if parts.len() == 1 {
            let mut m = set;
            m.sort_unstable();
            result.push(m);
        } else {
            work.extend(parts);
        }
    }
    // MECs are non-empty and disjoint, so the smallest states order them without ties.
    result.sort_unstable_by_key(|m| m.first().copied());
    result
}
