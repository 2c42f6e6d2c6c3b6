//! Strongly connected components (iterative Tarjan) and maximal end components.

use crate::graph::Preds;
use safespec_compiler::mdp::Mdp;

const UNSEEN: u32 = u32::MAX;

/// Reusable Tarjan bookkeeping over all states of one MDP; only touched entries are reset, so
/// many small calls cost time proportional to what they visit.
pub struct SccScratch {
    index: Vec<u32>,
    low: Vec<u32>,
    on_stack: Vec<bool>,
}

impl SccScratch {
    /// Scratch space for an MDP with `n` states.
    pub fn new(n: usize) -> Self {
        SccScratch { index: vec![UNSEEN; n], low: vec![0; n], on_stack: vec![false; n] }
    }

    /// Strongly connected components of the sub-graph of states with `member(s)`, reached from
    /// `roots`, using only choices with `use_choice(c)`. Components come in reverse topological
    /// order: every component's successors come before it.
    pub fn sccs(&mut self, mdp: &Mdp, roots: &[u32], member: &dyn Fn(usize) -> bool, use_choice: &dyn Fn(usize) -> bool) -> Vec<Vec<u32>> {
        let mut stack: Vec<u32> = Vec::new();
        let mut out: Vec<Vec<u32>> = Vec::new();
        let mut counter = 0u32;
        let mut frames: Vec<(usize, usize, usize)> = Vec::new();
        for &root in roots {
            let root = root as usize;
            if self.index.get(root).copied() != Some(UNSEEN) || !member(root) {
                continue;
            }
            frames.push((root, 0, 0));
            while let Some(frame) = frames.last_mut() {
                let s = frame.0;
                if self.index.get(s).copied() == Some(UNSEEN) {
                    if let (Some(i), Some(l), Some(o)) = (self.index.get_mut(s), self.low.get_mut(s), self.on_stack.get_mut(s)) {
                        *i = counter;
                        *l = counter;
                        *o = true;
                    }
                    counter += 1;
                    stack.push(u32::try_from(s).unwrap_or(u32::MAX));
                }
                let mut descend = None;
                let chs = mdp.choices(s);
                'outer: while chs.start + frame.1 < chs.end {
                    let c = chs.start + frame.1;
                    if use_choice(c) {
                        let tr = mdp.transitions(c);
                        while tr.start + frame.2 < tr.end {
                            let t = mdp.succ.get(tr.start + frame.2).copied().unwrap_or(0) as usize;
                            frame.2 += 1;
                            if !member(t) {
                                continue;
                            }
                            let it = self.index.get(t).copied().unwrap_or(0);
                            if it == UNSEEN {
                                descend = Some(t);
                                break 'outer;
                            } else if self.on_stack.get(t).copied().unwrap_or(false) {
                                if let Some(l) = self.low.get_mut(s) {
                                    *l = (*l).min(it);
                                }
                            }
                        }
                    }
                    frame.1 += 1;
                    frame.2 = 0;
                }
                if let Some(t) = descend {
                    frames.push((t, 0, 0));
                    continue;
                }
                frames.pop();
                let ls = self.low.get(s).copied().unwrap_or(0);
                if let Some(&(p, _, _)) = frames.last() {
                    if let Some(l) = self.low.get_mut(p) {
                        *l = (*l).min(ls);
                    }
                }
                if ls == self.index.get(s).copied().unwrap_or(0) {
                    let mut comp = Vec::new();
                    while let Some(x) = stack.pop() {
                        if let Some(o) = self.on_stack.get_mut(x as usize) {
                            *o = false;
                        }
                        comp.push(x);
                        if x as usize == s {
                            break;
                        }
                    }
                    out.push(comp);
                }
            }
        }
        for comp in &out {
            for &x in comp {
                if let Some(i) = self.index.get_mut(x as usize) {
                    *i = UNSEEN;
                }
            }
        }
        out
    }
}

/// Maximal end components inside the states with `member[s]`: maximal sets of states with, for
/// each state, a choice that keeps the process inside, and strongly connected under such
/// choices. Each MEC's states are sorted; MECs are ordered by their smallest state.
pub fn mecs(mdp: &Mdp, preds: &Preds, member: &[bool]) -> Vec<Vec<u32>> {
    let n = mdp.num_states();
    let mut comp = vec![UNSEEN; n];
    let mut good = vec![0u32; n];
    let mut scratch = SccScratch::new(n);
    let initial: Vec<u32> = (0..n).filter(|&s| member.get(s).copied().unwrap_or(false)).map(|s| u32::try_from(s).unwrap_or(0)).collect();
    let mut work: Vec<Vec<u32>> = vec![initial];
    let mut result = Vec::new();
    let mut next_id = 0u32;
    let comp_of = |comp: &[u32], t: usize| comp.get(t).copied().unwrap_or(UNSEEN);
    while let Some(cand) = work.pop() {
        let id = next_id;
        next_id = next_id.wrapping_add(1);
        for &s in &cand {
            if let Some(c) = comp.get_mut(s as usize) {
                *c = id;
            }
        }
        // Count, per state, the choices that stay inside; drop states without one, repeatedly.
        let stays = |comp: &[u32], c: usize| mdp.dist(c).all(|(t, _)| comp_of(comp, t) == id);
        let mut queue = Vec::new();
        for &s in &cand {
            let k = mdp.choices(s as usize).filter(|&c| stays(&comp, c)).count();
            if let Some(g) = good.get_mut(s as usize) {
                *g = u32::try_from(k).unwrap_or(u32::MAX);
            }
            if k == 0 {
                queue.push(s as usize);
            }
        }
        while let Some(s) = queue.pop() {
            if comp_of(&comp, s) != id {
                continue;
            }
            // Which choices into `s` were staying before `s` leaves?
            let mut affected: Vec<u32> = preds
                .into(s)
                .iter()
                .copied()
                .filter(|&c| comp_of(&comp, preds.owner.get(c as usize).copied().unwrap_or(0) as usize) == id)
                .filter(|&c| stays(&comp, c as usize))
                .collect();
            affected.sort_unstable();
            affected.dedup();
            if let Some(c) = comp.get_mut(s) {
                *c = UNSEEN;
            }
            for c in affected {
                let o = preds.owner.get(c as usize).copied().unwrap_or(0) as usize;
                if o == s {
                    continue;
                }
                if let Some(g) = good.get_mut(o) {
                    *g = g.saturating_sub(1);
                    if *g == 0 {
                        queue.push(o);
                    }
                }
            }
        }
        let set: Vec<u32> = cand.into_iter().filter(|&s| comp_of(&comp, s as usize) == id).collect();
        if set.is_empty() {
            continue;
        }
        if set.len() == 1 {
            result.push(set);
            continue;
        }
        let parts = {
            let comp_ref = &comp;
            scratch.sccs(mdp, &set, &|t| comp_of(comp_ref, t) == id, &|c| stays(comp_ref, c))
        };
        if parts.len() == 1 {
            let mut m = set;
            m.sort_unstable();
            result.push(m);
        } else {
            work.extend(parts);
        }
    }
    result.sort_unstable_by_key(|m| m.first().copied().unwrap_or(0));
    result
}
