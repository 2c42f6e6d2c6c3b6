//! The greatest-fixpoint engine shared by the invariance analysis and the closed loop: remove
//! every active element none of whose candidates maps all its successor boxes into the set,
//! until nothing is removed.
//!
//! Each element keeps a pointer to its first candidate not yet refuted (the set only shrinks, so
//! a refuted candidate stays refuted) and that candidate's cached successor boxes. The engine
//! runs in rounds with Jacobi semantics: every round tests elements against the membership at
//! the round's start, then removes the elements left without a candidate.
//!
//! - **Sweeps** (while many elements go per round): every active element is re-tested in
//!   parallel against a freshly built summed-area table ([`Sat`], `O(elements)` to build).
//! - **Worklist** (once a sweep removes few elements, [`Schedule::Adaptive`]): only elements
//!   whose cached successor boxes may hold an element removed in the previous round are
//!   re-tested ([`Dependants`], a sound over-approximation), against the table of the switch
//!   plus a [`Fenwick`] tree of the elements removed since. A set that loses one element per
//!   round then costs about one test per round instead of one sweep per round.
//!
//! An element that is not re-tested has cached boxes that passed at its last test and hold no
//! element removed since, so it would pass again with the same pointer: the rounds remove
//! exactly the elements the full sweeps remove, in the same rounds, and leave the same
//! pointers. The member set, the witnesses, the sweep count and the successor evaluations are
//! those of the plain sweeps (the property tests compare them).

use super::grid::{Fenwick, Grid, IndexBox, Sat};
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// The successor boxes of element `cell` under candidate `k` (one index box per parameter
/// piece, flattened), or `None` when the candidate is unusable there.
pub(super) type Successors<'a> = dyn Fn(usize, usize) -> Option<IndexBox> + Sync + 'a;

/// Whether every element of an index box is in the set.
type Members<'a> = dyn Fn(&[(u32, u32)]) -> bool + Sync + 'a;

/// When the engine leaves the full sweeps for the worklist.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Schedule {
    /// After a sweep that removed fewer than one active element in [`SWITCH_RATIO`].
    Adaptive,
    /// Full sweeps only (the previous algorithm; tests compare against it).
    #[cfg(test)]
    Sweeps,
    /// Worklist right after the first sweep (tests drive the worklist on small grids with it).
    #[cfg(test)]
    Worklist,
}

/// [`Schedule::Adaptive`] switches once a sweep removes fewer than `1 / SWITCH_RATIO` of the
/// active elements: from then on a sweep would mostly re-test elements that cannot change.
pub(super) const SWITCH_RATIO: usize = 16;

/// Worklist rounds with fewer elements to test run sequentially (rayon's overhead dominates).
const PAR_MIN: usize = 256;

impl Schedule {
    fn switch(self, removed: usize, active: usize) -> bool {
        match self {
            Schedule::Adaptive => removed.saturating_mul(SWITCH_RATIO) < active,
            #[cfg(test)]
            Schedule::Sweeps => false,
            #[cfg(test)]
            Schedule::Worklist => true,
        }
    }
}

/// What the engine did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct Work {
    /// Rounds (sweeps or worklist rounds), the last one removing nothing.
    pub sweeps: usize,
    /// Successor evaluations (calls of the [`Successors`] callback).
    pub evaluations: usize,
    /// Element tests (one per element re-tested in a round).
    pub checks: usize,
}

/// An element still in the set, with its first candidate not yet refuted.
#[derive(Debug, Clone)]
struct Active {
    cell: usize,
    ptr: usize,
    succ: Option<Option<IndexBox>>,
    dead: bool,
}

/// Re-test `a` against the membership `all`: advance its pointer past refuted candidates, or
/// mark it dead. Returns the successor evaluations.
fn check(a: &mut Active, n_cand: usize, d: usize, succ: &Successors<'_>, all: &Members<'_>) -> usize {
    let mut evals = 0;
    while a.ptr < n_cand {
        let (cell, ptr) = (a.cell, a.ptr);
        let s = a.succ.get_or_insert_with(|| {
            evals += 1;
            succ(cell, ptr)
        });
        if s.as_ref().is_some_and(|s| s.chunks(d).all(all)) {
            return evals;
        }
        a.ptr += 1;
        a.succ = None;
    }
    a.dead = true;
    evals
}

/// Run the greatest fixpoint over the `active` elements of `member` (other members are fixed).
/// Removes the elements that leave the set from `member`; returns the survivors with their
/// first candidate that keeps them in the set, in the order of `active`, and the work done.
pub(super) fn greatest_fixpoint(
    grid: &Grid,
    member: &mut [bool],
    active: Vec<usize>,
    n_cand: usize,
    succ: &Successors<'_>,
    schedule: Schedule,
) -> (Vec<(usize, usize)>, Work) {
    let d = grid.dims().max(1);
    let mut act: Vec<Active> = active.into_iter().map(|cell| Active { cell, ptr: 0, succ: None, dead: false }).collect();
    let mut work = Work::default();
    let mut removed = Vec::new();
    loop {
        work.sweeps += 1;
        work.checks += act.len();
        let sat = Sat::build(grid, member);
        work.evaluations += act.par_iter_mut().map(|a| check(a, n_cand, d, succ, &|b| sat.all(b))).sum::<usize>();
        removed.clear();
        for a in act.iter().filter(|a| a.dead) {
            if let Some(m) = member.get_mut(a.cell) {
                *m = false;
                removed.push(a.cell);
            }
        }
        act.retain(|a| !a.dead);
        if removed.is_empty() {
            return (survivors(&act), work);
        }
        if schedule.switch(removed.len(), act.len()) {
            break;
        }
    }
    worklist(grid, member, &mut act, removed, n_cand, succ, &mut work);
    (survivors(&act), work)
}

fn survivors(act: &[Active]) -> Vec<(usize, usize)> {
    act.iter().filter(|a| !a.dead).map(|a| (a.cell, a.ptr)).collect()
}

/// The worklist phase, from the survivors of a sweep and the elements it removed.
fn worklist(
    grid: &Grid,
    member: &mut [bool],
    act: &mut [Active],
    mut removed: Vec<usize>,
    n_cand: usize,
    succ: &Successors<'_>,
    work: &mut Work,
) {
    let d = grid.dims().max(1);
    let base = Sat::build(grid, member);
    let mut gone = Fenwick::new(grid);
    let mut deps = Dependants::new(grid);
    for (i, a) in act.iter().enumerate() {
        if let Some(Some(s)) = &a.succ {
            deps.add(i, s);
        }
    }
    let mut dirty = Vec::new();
    while !removed.is_empty() {
        work.sweeps += 1;
        dirty.clear();
        for c in &removed {
            deps.of(&grid.coords(*c), &mut dirty);
        }
        dirty.sort_unstable();
        dirty.dedup();
        let mut batch: Vec<(usize, Active)> =
            dirty.iter().filter_map(|&i| act.get(i).filter(|a| !a.dead).map(|a| (i, a.clone()))).collect();
        work.checks += batch.len();
        {
            let all = |b: &[(u32, u32)]| base.all(b) && gone.count(b) == 0;
            let run = |(_, a): &mut (usize, Active)| check(a, n_cand, d, succ, &all);
            work.evaluations +=
                if batch.len() >= PAR_MIN { batch.par_iter_mut().map(run).sum::<usize>() } else { batch.iter_mut().map(run).sum() };
        }
        removed.clear();
        for (i, a) in batch {
            let Some(slot) = act.get_mut(i) else { continue };
            if a.dead {
                if let Some(m) = member.get_mut(a.cell) {
                    *m = false;
                }
                removed.push(a.cell);
            } else if a.ptr != slot.ptr {
                if let Some(Some(s)) = &a.succ {
                    deps.add(i, s);
                }
            }
            *slot = a;
        }
        for c in &removed {
            gone.insert(&grid.coords(*c));
        }
    }
}

/// Which active elements may depend on an element: each element's successor boxes are
/// registered in the blocks of the coarsest-needed level of a pyramid of blocks (level `l`:
/// blocks of `2^l` elements per axis), at the smallest level where the box spans at most two
/// blocks per axis, so at most `2^d` entries per box. An element's dependants are the entries of
/// its block at every level in use: a superset of the elements whose boxes hold it. Entries go
/// stale when an element moves to its next candidate (re-testing it is harmless) and are never
/// removed.
struct Dependants {
    ext: Vec<usize>,
    blocks: FxHashMap<(u32, usize), Vec<usize>>,
    levels: u64,
}

impl Dependants {
    fn new(grid: &Grid) -> Dependants {
        Dependants { ext: grid.extent(), blocks: FxHashMap::default(), levels: 0 }
    }

    /// The linear index of a block at `level` from per-axis block coordinates.
    fn key(&self, level: u32, block: &[usize]) -> (u32, usize) {
        let mut stride = 1;
        let mut i = 0;
        for (b, e) in block.iter().zip(&self.ext) {
            i += b * stride;
            stride *= e.saturating_sub(1).checked_shr(level).unwrap_or(0) + 1;
        }
        (level, i)
    }

    /// Register `who` for every box of `boxes` (flattened, one per parameter piece).
    fn add(&mut self, who: usize, boxes: &[(u32, u32)]) {
        let d = self.ext.len().max(1);
        for b in boxes.chunks(d) {
            let level = b
                .iter()
                .map(|(lo, hi)| {
                    let mut l = 0u32;
                    while hi.checked_shr(l).unwrap_or(0).saturating_sub(lo.checked_shr(l).unwrap_or(0)) > 1 {
                        l += 1;
                    }
                    l
                })
                .max()
                .unwrap_or(0);
            self.levels |= 1u64.checked_shl(level).unwrap_or(0);
            let range: IndexBox =
                b.iter().map(|(lo, hi)| (lo.checked_shr(level).unwrap_or(0), hi.checked_shr(level).unwrap_or(0))).collect();
            let mut keys = Vec::new();
            super::for_each_cell(&range, &mut |c| keys.push(self.key(level, c)));
            for k in keys {
                self.blocks.entry(k).or_default().push(who);
            }
        }
    }

    /// Append the registered dependants of the element at `coords` to `out`.
    fn of(&self, coords: &[usize], out: &mut Vec<usize>) {
        for level in (0..64u32).filter(|l| self.levels >> l & 1 == 1) {
            let block: Vec<usize> = coords.iter().map(|c| c.checked_shr(level).unwrap_or(0)).collect();
            if let Some(v) = self.blocks.get(&self.key(level, &block)) {
                out.extend_from_slice(v);
            }
        }
    }
}

/// The previous algorithm, kept as the reference of the tests: full sweeps, the summed-area
/// table rebuilt for every sweep.
#[cfg(test)]
pub(super) fn reference(
    grid: &Grid,
    member: &mut [bool],
    active: Vec<usize>,
    n_cand: usize,
    succ: &Successors<'_>,
) -> (Vec<(usize, usize)>, usize, usize) {
    let d = grid.dims().max(1);
    let mut act: Vec<Active> = active.into_iter().map(|cell| Active { cell, ptr: 0, succ: None, dead: false }).collect();
    let mut sweeps = 0;
    let mut evaluations = 0;
    loop {
        sweeps += 1;
        let sat = Sat::build(grid, member);
        let evals: usize = act
            .par_iter_mut()
            .map(|a| {
                let mut evals = 0;
                loop {
                    if a.ptr >= n_cand {
                        a.dead = true;
                        return evals;
                    }
                    let s = a.succ.get_or_insert_with(|| {
                        evals += 1;
                        succ(a.cell, a.ptr)
                    });
                    if s.as_ref().is_some_and(|s| s.chunks(d).all(|b| sat.all(b))) {
                        return evals;
                    }
                    a.ptr += 1;
                    a.succ = None;
                }
            })
            .sum();
        evaluations += evals;
        let mut removed = false;
        for a in act.iter().filter(|a| a.dead) {
            if let Some(m) = member.get_mut(a.cell) {
                *m = false;
                removed = true;
            }
        }
        act.retain(|a| !a.dead);
        if !removed {
            break;
        }
    }
    (survivors(&act), sweeps, evaluations)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;
    use proptest::prelude::*;

    /// A random fixpoint problem: a grid, the starting members (unsafe elements out, some fixed
    /// members), the active elements, and a table of successor boxes per element × candidate.
    struct Case {
        grid: Grid,
        member: Vec<bool>,
        active: Vec<usize>,
        n_cand: usize,
        table: Vec<Option<IndexBox>>,
    }

    fn case(n: &[usize], n_cand: usize, pieces: usize, reach: usize, seed: u64) -> Case {
        let grid = Grid { lo: vec![0.0; n.len()], hi: vec![1.0; n.len()], n: n.to_vec() };
        let ext = grid.extent();
        let mut rng = SplitMix64::new(seed, 3);
        let (mut member, mut active) = (vec![false; grid.len()], Vec::new());
        for (i, m) in member.iter_mut().enumerate() {
            match rng.index_below(10) {
                0 => {}
                1 => *m = true,
                _ => {
                    *m = true;
                    active.push(i);
                }
            }
        }
        let mut table = Vec::with_capacity(grid.len() * n_cand);
        for i in 0..grid.len() {
            let c = grid.coords(i);
            for _ in 0..n_cand {
                if rng.index_below(6) == 0 {
                    table.push(None);
                    continue;
                }
                let mut b = IndexBox::new();
                for _ in 0..pieces {
                    for (&c, &e) in c.iter().zip(&ext) {
                        let centre = (c + rng.index_below(2 * reach + 1)).saturating_sub(reach).min(e - 1);
                        let half = if rng.index_below(10) == 0 { rng.index_below(e) } else { rng.index_below(2) };
                        let lo = u32::try_from(centre.saturating_sub(half)).unwrap();
                        let hi = u32::try_from((centre + half).min(e - 1)).unwrap();
                        b.push((lo, hi));
                    }
                }
                table.push(Some(b));
            }
        }
        Case { grid, member, active, n_cand, table }
    }

    /// Brute force from the definition, independent of the summed-area table and the rounds:
    /// remove elements one at a time until every active member has a candidate whose boxes lie
    /// in the set; the witness is the first such candidate.
    fn brute_force(c: &Case) -> (Vec<bool>, Vec<(usize, usize)>) {
        let d = c.grid.dims();
        let mut member = c.member.clone();
        let ok = |member: &[bool], cell: usize| -> Option<usize> {
            (0..c.n_cand).find(|k| {
                c.table[cell * c.n_cand + k].as_ref().is_some_and(|s| {
                    s.chunks(d).all(|b| {
                        let mut all = true;
                        crate::invariance::for_each_cell(b, &mut |e| all &= member[c.grid.index(e)]);
                        all
                    })
                })
            })
        };
        while let Some(&gone) = c.active.iter().find(|&&i| member[i] && ok(&member, i).is_none()) {
            member[gone] = false;
        }
        let survivors = c.active.iter().filter(|&&i| member[i]).map(|&i| (i, ok(&member, i).unwrap())).collect();
        (member, survivors)
    }

    fn run(c: &Case, schedule: Option<Schedule>) -> (Vec<bool>, Vec<(usize, usize)>, usize, usize) {
        let succ = |cell: usize, k: usize| c.table[cell * c.n_cand + k].clone();
        let mut member = c.member.clone();
        match schedule {
            None => {
                let (s, sweeps, evals) = reference(&c.grid, &mut member, c.active.clone(), c.n_cand, &succ);
                (member, s, sweeps, evals)
            }
            Some(sch) => {
                let (s, w) = greatest_fixpoint(&c.grid, &mut member, c.active.clone(), c.n_cand, &succ, sch);
                (member, s, w.sweeps, w.evaluations)
            }
        }
    }

    fn compare(c: &Case) {
        let old = run(c, None);
        let (bm, bs) = brute_force(c);
        assert_eq!((&old.0, &old.1), (&bm, &bs), "reference against brute force");
        for sch in [Schedule::Adaptive, Schedule::Sweeps, Schedule::Worklist] {
            assert_eq!(run(c, Some(sch)), old, "{sch:?}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

        #[test]
        fn one_dimension_matches_the_reference(n in 1usize..80, n_cand in 1usize..4, pieces in 1usize..3, reach in 0usize..4, seed in any::<u64>()) {
            compare(&case(&[n], n_cand, pieces, reach, seed));
        }

        #[test]
        fn two_dimensions_match_the_reference(nx in 1usize..12, ny in 1usize..12, n_cand in 1usize..4, pieces in 1usize..3, reach in 0usize..3, seed in any::<u64>()) {
            compare(&case(&[nx, ny], n_cand, pieces, reach, seed));
        }

        #[test]
        fn three_dimensions_match_the_reference(n in 1usize..5, n_cand in 1usize..3, seed in any::<u64>()) {
            compare(&case(&[n, n + 1, 2], n_cand, 1, 1, seed));
        }
    }

    /// A chain that loses one element per round: element `k` needs `k − 1` and `k`, element 1
    /// has no usable candidate. The worklist tests each element a bounded number of times.
    #[test]
    fn a_chain_costs_linear_work() {
        let n = 20_000;
        let grid = Grid { lo: vec![0.0], hi: vec![1.0], n: vec![n] };
        let mut member = vec![true; grid.len()];
        let active: Vec<usize> = (0..grid.len()).collect();
        let succ = |cell: usize, _: usize| {
            let c = u32::try_from(cell).ok()?;
            (c > 1).then(|| vec![(c - 1, c)])
        };
        let (s, w) = greatest_fixpoint(&grid, &mut member, active, 1, &succ, Schedule::Adaptive);
        assert!(s.is_empty() && member.iter().all(|m| !m));
        assert_eq!(w.sweeps, n + 2);
        assert!(w.checks <= 3 * grid.len(), "{w:?}");
    }
}
