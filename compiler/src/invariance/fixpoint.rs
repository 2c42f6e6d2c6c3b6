//! Successor boxes and the greatest fixpoint, on the coarse grid and on refined bands.

use super::gfp::{greatest_fixpoint, Schedule, Work};
use super::grid::{Grid, IndexBox, Sat};
use super::CellClass;
use crate::expr::interval::{self, IVal, IntervalEnv};
use crate::expr::{Interval, StateRef};
use crate::sim::IntervalSimulator;
use rayon::prelude::*;
use safespec_lang::model::Expr;

/// What every level needs: the simulator's interval view, the parameter pieces, the candidate
/// actions and the unsafe predicates.
pub(super) struct Problem<'a> {
    pub isim: &'a dyn IntervalSimulator,
    pub pieces: &'a [Vec<Interval>],
    pub candidates: &'a [Vec<Interval>],
    pub unsafe_exprs: &'a [Expr],
    pub action_box: &'a [Interval],
    pub params: &'a [Interval],
    pub mean_value: bool,
    /// When the fixpoint leaves full sweeps for the worklist ([`Schedule::Adaptive`] outside
    /// tests).
    pub schedule: Schedule,
}

/// One level's result.
pub(super) struct Level {
    pub grid: Grid,
    pub class: Vec<CellClass>,
    pub witness: Vec<u16>,
    pub sweeps: usize,
    pub evaluations: usize,
    /// Cell tests of the fixpoint (one per cell re-tested in a round), over all levels.
    pub checks: usize,
}

/// The successor cells of `states × action` over every parameter piece: one index box per
/// piece, flattened. `None` when some successor may leave the grid's box or the evaluation may
/// fail.
pub(super) fn successor(
    isim: &dyn IntervalSimulator,
    grid: &Grid,
    pieces: &[Vec<Interval>],
    states: &[Interval],
    action: &[Interval],
    mean_value: bool,
) -> Option<IndexBox> {
    let mut out = Vec::with_capacity(pieces.len() * grid.dims());
    for p in pieces {
        let next = if mean_value { isim.next_box_mean_value(states, action, p)? } else { isim.next_box(states, action, p)? };
        out.extend(grid.index_box(&next)?);
    }
    Some(out)
}

/// Whether some point of the box may satisfy an unsafe predicate (or the evaluation may fail).
fn unsafe_state(p: &Problem<'_>, cell: &[Interval]) -> bool {
    may_be_unsafe(p.unsafe_exprs, cell, p.action_box, p.params)
}

/// Whether some point of `cell` may satisfy one of the unsafe predicates (or their evaluation
/// may fail there), for some action of `actions` and parameter of `params`.
pub(super) fn may_be_unsafe(unsafe_exprs: &[Expr], cell: &[Interval], actions: &[Interval], params: &[Interval]) -> bool {
    let env = IntervalEnv { state: cell, next: cell, action: actions, param: params, theta: &[] };
    !unsafe_exprs.iter().all(|e| matches!(interval::eval(e, &env, StateRef::Next), Ok(IVal::Bool(b)) if !b.may_true))
}

/// Run the greatest fixpoint over the `active` cells of `member` (other members are fixed:
/// their witnesses are already proven against a subset of the final set) with the engine of
/// [`super::gfp`]. Fills `witness` of the surviving active cells; returns the work done.
fn fixpoint(p: &Problem<'_>, grid: &Grid, member: &mut [bool], active: Vec<usize>, witness: &mut [u16]) -> Work {
    let succ = |cell: usize, k: usize| {
        let cand = p.candidates.get(k)?;
        successor(p.isim, grid, p.pieces, &grid.cell_box(&grid.coords(cell)), cand, p.mean_value)
    };
    let (survivors, work) = greatest_fixpoint(grid, member, active, p.candidates.len(), &succ, p.schedule);
    for (cell, ptr) in survivors {
        if let Some(w) = witness.get_mut(cell) {
            *w = u16::try_from(ptr).unwrap_or(u16::MAX);
        }
    }
    work
}

/// The classes of a level from its member flags and unsafe flags.
fn classes(member: &[bool], unsafe_flags: &[bool]) -> Vec<CellClass> {
    member
        .iter()
        .zip(unsafe_flags)
        .map(|(m, u)| {
            if *u {
                CellClass::UnsafeState
            } else if *m {
                CellClass::Invariant
            } else {
                CellClass::NotInvariant
            }
        })
        .collect()
}

/// The fixpoint on the coarse grid: every non-unsafe cell starts in the set.
pub(super) fn coarse(p: &Problem<'_>, grid: Grid) -> Level {
    let n = grid.len();
    let unsafe_flags: Vec<bool> = (0..n).into_par_iter().map(|i| unsafe_state(p, &grid.cell_box(&grid.coords(i)))).collect();
    let mut member: Vec<bool> = unsafe_flags.iter().map(|u| !u).collect();
    let active: Vec<usize> = (0..n).filter(|i| member.get(*i).copied().unwrap_or(false)).collect();
    let mut witness = vec![0u16; n];
    let w = fixpoint(p, &grid, &mut member, active, &mut witness);
    Level { class: classes(&member, &unsafe_flags), grid, witness, sweeps: w.sweeps, evaluations: w.evaluations, checks: w.checks }
}

/// What a fine cell starts as.
enum Start {
    /// Inside the coarse set: keeps the parent's witness.
    Inherited(u16),
    /// In the band: a candidate for the fine fixpoint (`true` when unsafe).
    Band(bool),
    /// Far from the set: keeps the parent's class.
    Far(CellClass),
}

/// One refinement level: halve the cells along every axis, keep the coarse set, and run the
/// fixpoint on the fine cells within `band` coarse cells of it.
pub(super) fn refine(p: &Problem<'_>, coarse: &Level, band: usize) -> Level {
    let cg = &coarse.grid;
    let grid = Grid { lo: cg.lo.clone(), hi: cg.hi.clone(), n: cg.n.iter().map(|n| 2 * n).collect() };
    let coarse_member: Vec<bool> = coarse.class.iter().map(|c| *c == CellClass::Invariant).collect();
    let coarse_sat = Sat::build(cg, &coarse_member);
    let band = u32::try_from(band).unwrap_or(u32::MAX);
    let n = grid.len();
    let starts: Vec<Start> = (0..n)
        .into_par_iter()
        .map(|i| {
            let c = grid.coords(i);
            // Faces map to faces, fine interval cell e to coarse cell (e − 1) / 2 + 1.
            let parent: Vec<usize> = c
                .iter()
                .zip(&cg.n)
                .map(|(&e, &n)| {
                    if e == 0 {
                        0
                    } else if e > 2 * n {
                        n + 1
                    } else {
                        (e - 1) / 2 + 1
                    }
                })
                .collect();
            let pi = cg.index(&parent);
            let pclass = coarse.class.get(pi).copied().unwrap_or(CellClass::NotInvariant);
            if pclass == CellClass::Invariant {
                return Start::Inherited(coarse.witness.get(pi).copied().unwrap_or(u16::MAX));
            }
            let around: Vec<(u32, u32)> = parent
                .iter()
                .zip(&cg.n)
                .map(|(k, n)| {
                    let k = u32::try_from(*k).unwrap_or(u32::MAX);
                    let top = u32::try_from(n + 1).unwrap_or(u32::MAX);
                    (k.saturating_sub(band), k.saturating_add(band).min(top))
                })
                .collect();
            if coarse_sat.count(&around) > 0 {
                Start::Band(unsafe_state(p, &grid.cell_box(&c)))
            } else {
                Start::Far(pclass)
            }
        })
        .collect();
    let mut member = vec![false; n];
    let mut unsafe_flags = vec![false; n];
    let mut witness = vec![0u16; n];
    let mut active = Vec::new();
    for (i, s) in starts.iter().enumerate() {
        match s {
            Start::Inherited(w) => {
                if let (Some(m), Some(x)) = (member.get_mut(i), witness.get_mut(i)) {
                    *m = true;
                    *x = *w;
                }
            }
            Start::Band(true) | Start::Far(CellClass::UnsafeState) => {
                if let Some(u) = unsafe_flags.get_mut(i) {
                    *u = true;
                }
            }
            Start::Band(false) => {
                if let Some(m) = member.get_mut(i) {
                    *m = true;
                }
                active.push(i);
            }
            Start::Far(_) => {}
        }
    }
    let w = fixpoint(p, &grid, &mut member, active, &mut witness);
    Level {
        class: classes(&member, &unsafe_flags),
        grid,
        witness,
        sweeps: coarse.sweeps + w.sweeps,
        evaluations: coarse.evaluations + w.evaluations,
        checks: coarse.checks + w.checks,
    }
}
