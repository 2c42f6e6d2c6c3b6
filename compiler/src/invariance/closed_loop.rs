//! Safety forever under one given policy (`policy safe horizon inf`): the largest set of grid
//! elements that the policy's closed loop maps into itself for every parameter of the plausible
//! box and that holds no unsafe state. Every start state inside the set is safe over an
//! unbounded horizon.
//!
//! The policy's action over an element is its interval enclosure over the whole element (a
//! callback, so the caller decides how the policy is evaluated, e.g. with an exploration band).
//! The successor box of each element is computed once; the greatest fixpoint (the engine of
//! the invariance analysis, [`super::gfp`], with one candidate per element) then only removes
//! elements whose successors leave the set, until nothing changes.

use super::fixpoint::{may_be_unsafe, successor};
use super::gfp::{greatest_fixpoint, Schedule};
use super::grid::{Grid, IndexBox};
use super::{action_box, coarse_per_axis, state_box, InvarianceError, InvarianceSettings, MAX_FINE_CELLS};
use crate::expr::Interval;
use crate::sim::IntervalSimulator;
use rayon::prelude::*;
use safespec_lang::model::{Expr, Model};

/// The closed loop's invariant set.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    /// The grid (with faces).
    pub grid: Grid,
    /// Per element, whether it is in the set.
    pub member: Vec<bool>,
    /// Elements in the set (faces included).
    pub in_set: usize,
    /// Fixpoint sweeps.
    pub sweeps: usize,
}

impl ClosedLoop {
    /// Whether `state` lies in an element of the set (so it is safe forever under the policy).
    pub fn contains(&self, state: &[f64]) -> bool {
        let Some(b) = self.grid.point_box(state) else { return false };
        let mut found = false;
        super::for_each_cell(&b, &mut |c| found |= self.member.get(self.grid.index(c)).copied().unwrap_or(false));
        found
    }
}

/// The closed-loop invariant set of `model` under `policy` (the action box the policy may take
/// over a state box; `None` = cannot be evaluated there, the element is left out) for every
/// parameter in `params`. `cells_per_axis`: `None` = the invariance analysis's default coarse
/// grid.
pub fn closed_loop(
    model: &Model,
    isim: &dyn IntervalSimulator,
    params: &[Interval],
    cells_per_axis: Option<usize>,
    policy: &(dyn Fn(&[Interval]) -> Option<Vec<Interval>> + Sync),
) -> Result<ClosedLoop, InvarianceError> {
    if params.len() != model.params.len() {
        return Err(InvarianceError::Params { want: model.params.len(), got: params.len() });
    }
    let (lo, hi) = state_box(model)?;
    let actions = action_box(model)?;
    let d = lo.len();
    let settings = InvarianceSettings { cells_per_axis, ..InvarianceSettings::default() };
    if cells_per_axis == Some(0) {
        return Err(InvarianceError::Settings("cells per axis must be at least 1".into()));
    }
    let n = coarse_per_axis(d, &settings);
    let grid = Grid { lo, hi, n: vec![n; d] };
    if grid.n.iter().try_fold(1usize, |a, n| a.checked_mul(n + 2)).is_none_or(|c| c > MAX_FINE_CELLS) {
        let cells = grid.n.iter().fold(1usize, |a, n| a.saturating_mul(n + 2));
        return Err(InvarianceError::TooManyCells { cells, limit: MAX_FINE_CELLS });
    }
    let unsafe_exprs: Vec<Expr> = model.unsafe_preds.iter().map(|p| p.expr.clone()).collect();
    let pieces = vec![params.to_vec()];
    let succ: Vec<Option<IndexBox>> = (0..grid.len())
        .into_par_iter()
        .map(|i| {
            let b = grid.cell_box(&grid.coords(i));
            let u = policy(&b)?;
            let inside = u.len() == actions.len() && u.iter().zip(&actions).all(|(u, a)| u.lo >= a.lo && u.hi <= a.hi);
            if !inside || may_be_unsafe(&unsafe_exprs, &b, &u, params) {
                return None;
            }
            successor(isim, &grid, &pieces, &b, &u, false)
        })
        .collect();
    let mut member: Vec<bool> = succ.iter().map(Option::is_some).collect();
    let active: Vec<usize> = (0..member.len()).filter(|i| member.get(*i).copied().unwrap_or(false)).collect();
    let one = |cell: usize, _: usize| succ.get(cell).cloned().flatten();
    let (_, work) = greatest_fixpoint(&grid, &mut member, active, 1, &one, Schedule::Adaptive);
    let sweeps = work.sweeps;
    let in_set = member.iter().filter(|m| **m).count();
    Ok(ClosedLoop { grid, member, in_set, sweeps })
}
