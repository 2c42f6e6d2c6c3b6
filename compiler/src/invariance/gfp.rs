//! The greatest-fixpoint engine shared by the invariance analysis and the closed loop: remove
//! every active element none of whose candidates maps all its successor boxes into the set,
//! until nothing is removed.
//!
//! Each element keeps a pointer to its first candidate not yet refuted (the set only shrinks, so
//! a refuted candidate stays refuted) and that candidate's cached successor boxes. The engine
//! runs in rounds with Jacobi semantics: every round tests elements against the membership at
//! the round's start, then removes the elements left without a candidate. A round is one of:
//!
//! - **Sweep**: every active element is re-tested, in parallel, against a freshly built
//!   summed-area table ([`Sat`], `O(elements)` to build).
//! - **Worklist round**: only the elements whose cached successor boxes may hold an element
//!   removed in the previous round are re-tested ([`Dependants`], a sound over-approximation),
//!   against the table of the last sweep plus a [`Fenwick`] tree of the elements removed since
//!   (small boxes: the member flags directly).
//!
//! [`Schedule::Adaptive`] sweeps until a sweep removes fewer than one active element in
//! [`SWITCH_RATIO`], then indexes the dependants and runs worklist rounds, except that a round
//! whose removed elements have more registered dependants than half the active elements is a
//! sweep again. A set that loses one element per round then costs a few tests per round
//! instead of a sweep per round.
//!
//! An element that is not re-tested has cached boxes that passed at its last test and hold no
//! element removed since, so it would pass again with the same pointer: the rounds remove
//! exactly the elements the plain sweeps remove, in the same rounds, and leave the same
//! pointers. The member set, the witnesses, the round count and the successor evaluations are
//! those of the plain sweeps (the property tests compare them with the previous algorithm and
//! with a brute force).

use super::grid::{Fenwick, Grid, IndexBox, Sat};
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// The successor boxes of element `cell` under candidate `k` (one index box per parameter
/// piece, flattened), or `None` when the candidate is unusable there.
pub(super) type Successors<'a> = dyn Fn(usize, usize) -> Option<IndexBox> + Sync + 'a;

/// Whether every element of an index box is in the set.
type Members<'a> = dyn Fn(&[(u32, u32)]) -> bool + Sync + 'a;

/// How the engine chooses between sweeps and worklist rounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Schedule {
    /// See the module documentation.
    Adaptive,
    /// Sweeps only (the previous algorithm; tests compare against it).
    #[cfg(test)]
    Sweeps,
    /// Worklist rounds from the second round on.
    #[cfg(test)]
    Worklist,
    /// Worklist from the second round on, every third round a sweep (tests the switch back).
    #[cfg(test)]
    Alternate,
}

/// [`Schedule::Adaptive`] leaves the sweeps once a sweep removes fewer than
/// `1 / SWITCH_RATIO` of the active elements.
pub(super) const SWITCH_RATIO: usize = 16;

/// Worklist rounds with fewer elements to test run sequentially (rayon's overhead dominates).
const PAR_MIN: usize = 256;

/// Boxes up to this many elements are tested on the member flags directly in worklist rounds.
const SMALL_BOX: u64 = 64;

impl Schedule {
    /// Whether to start the worklist after a sweep that removed `removed` of `active` elements.
    fn start(self, removed: usize, active: usize) -> bool {
        match self {
            Schedule::Adaptive => removed.saturating_mul(SWITCH_RATIO) < active,
            #[cfg(test)]
            Schedule::Sweeps => false,
            #[cfg(test)]
            Schedule::Worklist | Schedule::Alternate => true,
        }
    }

    /// Whether round `round` of the worklist phase, with `dirty` registered dependants of the
    /// removed elements, should be a sweep.
    #[cfg_attr(not(test), expect(unused_variables, reason = "only a test schedule counts the rounds"))]
    fn sweep(self, round: usize, dirty: usize, active: usize) -> bool {
        match self {
            Schedule::Adaptive => dirty.saturating_mul(2) > active,
            #[cfg(test)]
            Schedule::Sweeps => true,
            #[cfg(test)]
            Schedule::Worklist => false,
            #[cfg(test)]
            Schedule::Alternate => round.is_multiple_of(3),
        }
    }
}

/// What the engine did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct Work {
    /// Rounds (sweeps and worklist rounds), the last one removing nothing.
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

/// The worklist's state: the dependants index and the membership as the table of the last
/// sweep plus the elements removed since.
struct Index {
    deps: Dependants,
    base: Sat,
    gone: Fenwick,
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
    let mut alive = act.len();
    let mut work = Work::default();
    let mut removed: Vec<usize> = Vec::new();
    let mut index: Option<Index> = None;
    let mut dirty = Vec::new();
    let mut worklist_rounds = 0;
    loop {
        work.sweeps += 1;
        if work.sweeps > 1 && index.is_none() && schedule.start(removed.len(), alive) {
            let mut deps = Dependants::new(grid);
            for (i, a) in act.iter().enumerate().filter(|(_, a)| !a.dead) {
                if let Some(Some(s)) = &a.succ {
                    deps.add(i, s);
                }
            }
            index = Some(Index { deps, base: Sat::build(grid, member), gone: Fenwick::new(grid) });
        }
        let sweep = match &index {
            None => true,
            Some(ix) => {
                worklist_rounds += 1;
                dirty.clear();
                for c in &removed {
                    ix.deps.of(&grid.coords(*c), &mut dirty);
                }
                schedule.sweep(worklist_rounds, dirty.len(), alive)
            }
        };
        // Each entry: (index into `act`, whether the element moved to another candidate).
        let mut changed: Vec<(usize, bool)> = Vec::new();
        if sweep {
            let sat = Sat::build(grid, member);
            work.checks += alive;
            let results: Vec<(usize, Option<usize>)> = act
                .par_iter_mut()
                .enumerate()
                .filter(|(_, a)| !a.dead)
                .map(|(i, a)| {
                    let ptr = a.ptr;
                    let e = check(a, n_cand, d, succ, &|b| sat.all(b));
                    (e, (a.ptr != ptr || a.dead).then_some(i))
                })
                .collect();
            work.evaluations += results.iter().map(|r| r.0).sum::<usize>();
            changed.extend(results.iter().filter_map(|r| r.1).map(|i| (i, true)));
            if let Some(ix) = &mut index {
                ix.base = sat;
                ix.gone = Fenwick::new(grid);
            }
        } else if let Some(ix) = &index {
            dirty.sort_unstable();
            dirty.dedup();
            let mut batch: Vec<(usize, Active)> =
                dirty.iter().filter_map(|&i| act.get(i).filter(|a| !a.dead).map(|a| (i, a.clone()))).collect();
            work.checks += batch.len();
            let m: &[bool] = member;
            let all = |b: &[(u32, u32)]| {
                if !ix.base.all(b) {
                    return false;
                }
                if b.iter().map(|(lo, hi)| u64::from(hi - lo) + 1).product::<u64>() <= SMALL_BOX {
                    let mut ok = true;
                    super::for_each_cell(b, &mut |c| ok &= m.get(grid.index(c)).copied().unwrap_or(false));
                    ok
                } else {
                    ix.gone.count(b) == 0
                }
            };
            let run = |(_, a): &mut (usize, Active)| check(a, n_cand, d, succ, &all);
            work.evaluations +=
                if batch.len() >= PAR_MIN { batch.par_iter_mut().map(run).sum::<usize>() } else { batch.iter_mut().map(run).sum() };
            for (i, a) in batch {
                if let Some(slot) = act.get_mut(i) {
                    changed.push((i, slot.ptr != a.ptr || a.dead));
                    *slot = a;
                }
            }
            changed.retain(|c| c.1);
        }
        removed.clear();
        for &(i, _) in &changed {
            let Some(a) = act.get(i) else { continue };
            if a.dead {
                if let Some(m) = member.get_mut(a.cell) {
                    *m = false;
                }
                removed.push(a.cell);
                alive -= 1;
            } else if let (Some(ix), Some(Some(s))) = (&mut index, &a.succ) {
                ix.deps.add(i, s);
            }
        }
        if let Some(ix) = &mut index {
            for c in &removed {
                ix.gone.insert(&grid.coords(*c));
            }
        }
        if removed.is_empty() {
            return (survivors(&act), work);
        }
    }
}

fn survivors(act: &[Active]) -> Vec<(usize, usize)> {
    act.iter().filter(|a| !a.dead).map(|a| (a.cell, a.ptr)).collect()
}

/// Which active elements may depend on an element. Each successor box is registered in blocks
/// of a pyramid: at per-axis levels `l` (blocks of `2^l` elements along that axis), the smallest
/// at which the box spans at most two blocks per axis, so at most `2^d` entries per box and
/// blocks at most about four times the box's side. An element's dependants are the entries of
/// its block at every level vector in use: a superset of the elements whose boxes hold it.
/// Entries go stale when an element moves to its next candidate or leaves (re-testing it is
/// harmless) and are never removed.
struct Dependants {
    ext: Vec<usize>,
    /// One level for all axes (more axes than a packed level vector holds).
    uniform: bool,
    blocks: FxHashMap<(u64, usize), Vec<usize>>,
    /// The packed level vectors in use (few: boxes of one spec have similar shapes).
    levels: Vec<u64>,
}

/// Bits per axis of a packed level vector; grids with more axes than fit use one level for all.
const LEVEL_BITS: usize = 6;

impl Dependants {
    fn new(grid: &Grid) -> Dependants {
        let ext = grid.extent();
        Dependants { uniform: LEVEL_BITS * ext.len() > 64, ext, blocks: FxHashMap::default(), levels: Vec::new() }
    }

    /// The level of `axis` in a packed level vector.
    fn level(&self, packed: u64, axis: usize) -> u32 {
        let shift = if self.uniform { 0 } else { u32::try_from(LEVEL_BITS * axis).unwrap_or(0) };
        u32::try_from(packed.checked_shr(shift).unwrap_or(0) & ((1 << LEVEL_BITS) - 1)).unwrap_or(0)
    }

    /// The block key of the element or block coordinates `coords` (element coordinates when
    /// `shifted` is false) at the packed level vector.
    fn key(&self, packed: u64, coords: &[usize], shifted: bool) -> (u64, usize) {
        let mut stride = 1;
        let mut i = 0;
        for (a, (c, e)) in coords.iter().zip(&self.ext).enumerate() {
            let l = self.level(packed, a);
            let b = if shifted { *c } else { c.checked_shr(l).unwrap_or(0) };
            i += b * stride;
            stride *= e.saturating_sub(1).checked_shr(l).unwrap_or(0) + 1;
        }
        (packed, i)
    }

    /// Register `who` for every box of `boxes` (flattened, one per parameter piece).
    fn add(&mut self, who: usize, boxes: &[(u32, u32)]) {
        let d = self.ext.len().max(1);
        for b in boxes.chunks(d) {
            let mut levels: Vec<u32> = b
                .iter()
                .map(|(lo, hi)| {
                    let mut l = 0u32;
                    while hi.checked_shr(l).unwrap_or(0).saturating_sub(lo.checked_shr(l).unwrap_or(0)) > 1 {
                        l += 1;
                    }
                    l
                })
                .collect();
            let packed = if self.uniform {
                let top = levels.iter().copied().max().unwrap_or(0);
                levels.iter_mut().for_each(|l| *l = top);
                u64::from(top)
            } else {
                levels
                    .iter()
                    .enumerate()
                    .fold(0u64, |p, (a, l)| p | u64::from(*l).checked_shl(u32::try_from(LEVEL_BITS * a).unwrap_or(64)).unwrap_or(0))
            };
            if !self.levels.contains(&packed) {
                self.levels.push(packed);
            }
            let range: IndexBox =
                b.iter().zip(&levels).map(|((lo, hi), l)| (lo.checked_shr(*l).unwrap_or(0), hi.checked_shr(*l).unwrap_or(0))).collect();
            let mut keys = Vec::new();
            super::for_each_cell(&range, &mut |c| keys.push(self.key(packed, c, true)));
            for k in keys {
                self.blocks.entry(k).or_default().push(who);
            }
        }
    }

    /// Append the registered dependants of the element at `coords` to `out`.
    fn of(&self, coords: &[usize], out: &mut Vec<usize>) {
        for &packed in &self.levels {
            if let Some(v) = self.blocks.get(&self.key(packed, coords, false)) {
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
        for sch in [Schedule::Adaptive, Schedule::Sweeps, Schedule::Worklist, Schedule::Alternate] {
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
