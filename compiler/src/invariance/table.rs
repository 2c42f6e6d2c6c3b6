//! The invariant action table a robot loads ([`safespec_runtime::artifact::InvariantTable`]) and
//! the re-proof of its closure the gate runs on a shipped one.
//!
//! The table lists, per element of the finest grid (cells and faces), the action intervals
//! proven to keep that element in the set — the action range bisected down to 1/1024 of its
//! width, so a shield is about as permissive as a point query — merged into disjoint intervals.
//! The gate
//! does not trust the compiler's bookkeeping: [`check_table`] takes the stored intervals alone,
//! rebuilds the set as "the elements that list an action", and proves for each stored interval
//! that it maps its whole element, for every parameter of the plausible box, into that set.

use super::fixpoint::{may_be_unsafe, successor};
use super::grid::{Grid, Sat};
use super::{action_box, cut, state_box, CellClass, ClosureError, InvarianceError, Kernel};
use crate::expr::Interval;
use crate::sim::IntervalSimulator;
use rayon::prelude::*;
use safespec_lang::model::{Expr, Model};
use safespec_runtime::artifact::InvariantTable;
use safespec_runtime::query::union;

/// The finest action intervals of an invariant table are the action range bisected this many
/// times (1/1024 of the range); the gate's re-proof bisects along the very same points.
pub const ACTION_DEPTH: u32 = 10;

/// Successor evaluations per element spent on finding its actions (a bound on compile time;
/// what is found within it is proven).
const ELEMENT_BUDGET: usize = 256;

/// The narrowest action interval bisection produces on `range`.
fn finest(range: Interval) -> f64 {
    range.width() / f64::from(1u32 << ACTION_DEPTH)
}

/// What one action interval does to a state box.
enum Fate {
    /// Every successor lies in the set, for every parameter piece.
    Keeps,
    /// No sub-interval can keep the box in the set: for some piece the successor box lies
    /// wholly outside the declared box, or covers no element of the set.
    Hopeless,
    /// Neither proven: a narrower interval may keep it.
    Unknown,
}

impl Kernel {
    /// What `action` does to the box `states`.
    fn fate(&self, isim: &dyn IntervalSimulator, states: &[Interval], action: Interval) -> Fate {
        let mut keeps = true;
        for p in &self.pieces {
            let next = if self.mean_value { isim.next_box_mean_value(states, &[action], p) } else { isim.next_box(states, &[action], p) };
            let Some(next) = next else { return Fate::Unknown };
            let outside = next.iter().zip(self.grid.lo.iter().zip(&self.grid.hi)).any(|(iv, (lo, hi))| iv.lo > *hi || iv.hi < *lo);
            if outside {
                return Fate::Hopeless;
            }
            match self.grid.index_box(&next) {
                Some(b) if self.sat.count(&b) == 0 => return Fate::Hopeless,
                Some(b) => keeps &= self.sat.all(&b),
                None => keeps = false,
            }
        }
        if keeps {
            Fate::Keeps
        } else {
            Fate::Unknown
        }
    }

    /// The actions stored for element `cell` of the set: the action range bisected (at most
    /// [`ACTION_DEPTH`] times, within [`ELEMENT_BUDGET`] evaluations) into intervals proven to
    /// keep the whole element in the set, plus the range's end points when no interval is; when
    /// bisection proves nothing, the analysis' own candidates (one of them is the element's
    /// witness). Merged into disjoint intervals.
    fn element_actions(&self, isim: &dyn IntervalSimulator, cell: usize) -> Vec<[f64; 2]> {
        let Some(range) = self.action_box.first().copied() else { return Vec::new() };
        let b = self.grid.cell_box(&self.grid.coords(cell));
        let tol = finest(range);
        let mut out = Vec::new();
        let mut stack = vec![range];
        let mut spent = 0;
        while let Some(a) = stack.pop() {
            spent += 1;
            if spent > ELEMENT_BUDGET {
                break;
            }
            match self.fate(isim, &b, a) {
                Fate::Keeps => out.push([a.lo, a.hi]),
                Fate::Hopeless => {}
                Fate::Unknown if a.width() > tol => {
                    let (l, r) = a.split();
                    stack.push(r);
                    stack.push(l);
                }
                Fate::Unknown => {}
            }
        }
        if out.is_empty() {
            for v in [range.lo, range.hi] {
                if self.keeps(isim, &b, &[Interval::point(v)]) {
                    out.push([v, v]);
                }
            }
        }
        if out.is_empty() {
            let kept = self.cell_actions(isim, cell);
            out = kept.iter().filter_map(|k| self.candidates.get(*k)?.first().map(|a| [a.lo, a.hi])).collect();
        }
        union(out)
    }

    /// The invariant action table of the set: per element of the finest grid, the action
    /// intervals proven to keep it in the set (empty outside the set; see
    /// `Kernel::element_actions`). Needs exactly one action variable.
    pub fn action_table(&self, isim: &dyn IntervalSimulator) -> Result<InvariantTable, InvarianceError> {
        if self.action_box.len() != 1 {
            return Err(InvarianceError::Settings(format!(
                "an invariant action table needs exactly one action variable, the spec has {}",
                self.action_box.len()
            )));
        }
        let elements: Vec<Vec<[f64; 2]>> = (0..self.grid.len())
            .into_par_iter()
            .map(|i| {
                if self.class.get(i) != Some(&CellClass::Invariant) {
                    return Vec::new();
                }
                self.element_actions(isim, i)
            })
            .collect();
        let cells_per_axis = self.grid.n.iter().map(|n| u32::try_from(*n).unwrap_or(u32::MAX)).collect();
        Ok(InvariantTable { cells_per_axis, elements })
    }
}

/// What [`check_table`] re-proved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TableClosure {
    /// Elements in the set (listing at least one action).
    pub elements: usize,
    /// Stored intervals, each proven to keep its element in the set.
    pub intervals: usize,
}

/// A stored interval that failed the re-proof.
#[derive(Debug, Clone, PartialEq)]
pub struct Unproven {
    /// The element (index into [`InvariantTable::elements`]).
    pub element: usize,
    /// The element as a box of states.
    pub state: Vec<Interval>,
    /// The interval (`None` when the element itself may hold an unsafe state).
    pub action: Option<Interval>,
}

/// Re-prove a stored invariant table for `model` over the plausible box `params`: every element
/// that lists an action is free of unsafe states, and every stored interval maps the whole
/// element, for every parameter of the box, into elements that list an action. An interval
/// whose proof as one box fails is cut at the points of the uniform partition of the action
/// range into `action_intervals` pieces (the compiler's candidates) and each piece proven.
///
/// `Ok(Err(u))` is a table that does not re-prove (the first failing element in index order);
/// `Err` a table that does not fit the model.
pub fn check_table(
    model: &Model,
    isim: &dyn IntervalSimulator,
    params: &[Interval],
    table: &InvariantTable,
    action_intervals: usize,
) -> Result<Result<TableClosure, Unproven>, ClosureError> {
    let mismatch = |m: String| ClosureError::Mismatch(m);
    let (lo, hi) = state_box(model).map_err(|e| mismatch(e.to_string()))?;
    let actions = action_box(model).map_err(|e| mismatch(e.to_string()))?;
    let [action] = actions.as_slice() else {
        return Err(mismatch(format!("an invariant table needs exactly one action variable, the spec has {}", actions.len())));
    };
    if params.len() != model.params.len() {
        return Err(mismatch(format!("{} parameter ranges for {} parameters", params.len(), model.params.len())));
    }
    if table.cells_per_axis.len() != lo.len() || table.cells_per_axis.contains(&0) {
        return Err(mismatch(format!("{} cell counts for {} state variables", table.cells_per_axis.len(), lo.len())));
    }
    let n: Vec<usize> = table.cells_per_axis.iter().map(|c| *c as usize).collect();
    let grid = Grid { lo, hi, n };
    if table.elements.len() != grid.len() {
        return Err(mismatch(format!("{} elements, the grid has {}", table.elements.len(), grid.len())));
    }
    let member: Vec<bool> = table.elements.iter().map(|e| !e.is_empty()).collect();
    let sat = Sat::build(&grid, &member);
    let pieces = vec![params.to_vec()];
    let unsafe_exprs: Vec<Expr> = model.unsafe_preds.iter().map(|p| p.expr.clone()).collect();
    let edges: Vec<f64> = cut(*action, action_intervals.max(1)).iter().map(|iv| iv.lo).skip(1).collect();
    let keeps = |states: &[Interval], a: Interval| {
        successor(isim, &grid, &pieces, states, &[a], false).is_some_and(|s| s.chunks(grid.dims().max(1)).all(|b| sat.all(b)))
    };
    // A stored interval is proven as a whole, else cut at the candidates' edges, else along
    // the bisection of the action range the compiler's tables are built from (each node cut to
    // the interval, down to the finest width).
    let tol = finest(*action);
    let bisected = |states: &[Interval], iv: [f64; 2]| {
        let mut stack = vec![*action];
        while let Some(d) = stack.pop() {
            let part = Interval { lo: d.lo.max(iv[0]), hi: d.hi.min(iv[1]) };
            if part.lo > part.hi || keeps(states, part) {
                continue;
            }
            if d.width() <= tol {
                return false;
            }
            let (l, r) = d.split();
            stack.push(r);
            stack.push(l);
        }
        true
    };
    let proven = |states: &[Interval], iv: [f64; 2]| {
        let whole = Interval { lo: iv[0], hi: iv[1] };
        if keeps(states, whole) {
            return true;
        }
        let mut at = iv[0];
        let mut cut_ok = true;
        for e in edges.iter().copied().filter(|e| *e > iv[0] && *e < iv[1]).chain([iv[1]]) {
            if !keeps(states, Interval { lo: at, hi: e }) {
                cut_ok = false;
                break;
            }
            at = e;
        }
        cut_ok || bisected(states, iv)
    };
    let bad = (0..table.elements.len()).into_par_iter().find_map_first(|i| {
        let list = table.elements.get(i)?;
        if list.is_empty() {
            return None;
        }
        let b = grid.cell_box(&grid.coords(i));
        if may_be_unsafe(&unsafe_exprs, &b, &actions, params) {
            return Some(Unproven { element: i, state: b, action: None });
        }
        let failing = list.iter().find(|iv| !(iv[0] >= action.lo && iv[1] <= action.hi && proven(&b, **iv)))?;
        Some(Unproven { element: i, state: b, action: Some(Interval { lo: failing[0], hi: failing[1] }) })
    });
    Ok(match bad {
        Some(u) => Err(u),
        None => Ok(TableClosure { elements: member.iter().filter(|m| **m).count(), intervals: table.elements.iter().map(Vec::len).sum() }),
    })
}
