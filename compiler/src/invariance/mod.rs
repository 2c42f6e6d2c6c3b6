//! Safety beyond one step: the maximal controlled-invariant set ("viability kernel") of a
//! continuous spec, computed soundly on a grid.
//!
//! The one-step check ([`crate::ensemble::actions`]) proves that the *next* state is not unsafe.
//! It says nothing about whether a safe continuation exists afterwards. This module computes a
//! set `K` of states and, for every cell of `K`, an action interval that keeps the state in `K`
//! for every parameter of the plausible box — so a shield that only ever picks such actions stays
//! safe forever, not just for one step.
//!
//! # The abstraction
//!
//! - **Cells**: a uniform grid over the declared state box ([`grid::Grid`]); cells whose points
//!   may satisfy an unsafe predicate (interval evaluation of the predicates over the cell) are
//!   unsafe and never in `K`.
//! - **Actions**: the candidate action boxes are the whole action box first, then a uniform
//!   partition of each action range into intervals and the partition's end points (degenerate
//!   intervals: some specs are only safe at one exact action, like egg curling's weakest push).
//! - **Successors**: for a cell × action box × parameter sub-box, the next-state box is the
//!   interval evaluation of the dynamics ([`crate::sim::IntervalSimulator::next_box`]; outward
//!   rounded, so it encloses every exact successor). The plausible parameter box may be split
//!   into sub-boxes ([`InvarianceSettings::param_splits`]) to cut wrapping: the successors are
//!   then the union of the sub-boxes' boxes. A successor box that leaves the declared state box,
//!   or whose evaluation may fail, makes the action unusable for the cell (counted unsafe).
//! - **Greatest fixpoint**: start from all non-unsafe cells; remove every cell none of whose
//!   candidate actions maps all its successors into cells of the set; repeat until nothing is
//!   removed. Since the set only shrinks, an action that failed once fails forever, so each cell
//!   keeps a pointer to its first candidate not yet refuted, and the membership test of a
//!   successor box is one summed-area-table query ([`grid::Sat`]). Once a sweep removes few
//!   cells, only the cells whose cached successor boxes may hold a removed cell are re-tested
//!   (the engine in `gfp.rs`): a set that shrinks one cell per sweep costs linear work, not a
//!   sweep of the whole grid per removed cell, and the result is the same.
//! - **Refinement**: after the fixpoint, the grid is halved along every axis near the set's
//!   boundary (within [`InvarianceSettings::band`] coarse cells of it) and the fixpoint is run
//!   again on those fine cells; fine cells inside the coarse set keep their coarse action (a
//!   fine cell's successors lie inside its parent's, which lie in the coarse set), far-away cells
//!   stay out. Every level's set contains the previous one.
//!
//! # Soundness
//!
//! Every state of a cell in `K` is not unsafe, and the cell's witness action interval maps it,
//! for every parameter in the plausible box and every action of the interval, into a cell of
//! `K`. By induction, a controller that always picks an action of its cell's witness interval
//! never reaches an unsafe state, whatever the (even time-varying) parameter in the box. Cells
//! not in `K` are *not proven* safe: the class "unsafe" of [`CellClass::NotInvariant`] is
//! conservative (the true kernel may be larger, by up to the abstraction's resolution).

mod closed_loop;
mod fixpoint;
mod gfp;
pub mod grid;
mod query;
mod table;

use crate::expr::Interval;
use crate::sim::IntervalSimulator;
use grid::{Grid, Sat};
use safespec_lang::model::{Action, Domain, Expr, Model};
use thiserror::Error;

pub use closed_loop::{closed_loop, ClosedLoop};
pub use query::{PointActions, QuerySettings};
pub use table::{check_table, TableClosure, Unproven};

/// Tuning of the invariance analysis. Every field has a documented default
/// ([`InvarianceSettings::default`]).
#[derive(Debug, Clone, PartialEq)]
pub struct InvarianceSettings {
    /// Cells per state axis at the coarsest level. `None` (default): the largest count whose
    /// `d`-th power stays within [`InvarianceSettings::max_cells`] (256 × 256 in two
    /// dimensions, 40³ in three, 16⁴ in four), at most 4096 in one dimension.
    pub cells_per_axis: Option<usize>,
    /// Target number of coarse cells when `cells_per_axis` is `None`. Default 65 536.
    pub max_cells: usize,
    /// Intervals each action range is cut into (their end points are tried as point actions
    /// too). With `k` action variables each axis gets `⌈action_intervals^(1/k)⌉`, at least 2.
    /// Default 8. The fixpoint only needs the whole box and the points (a box that works has
    /// corners that work); the boxes describe a cell's safe actions afterwards.
    pub action_intervals: usize,
    /// Pieces each parameter range is cut into; successors are the union over the pieces.
    /// Default 1 (the whole plausible box at once).
    pub param_splits: usize,
    /// Levels of refinement near the boundary of the set (each halves the cells there along
    /// every axis). Default 1. A level is skipped when its fine grid would exceed
    /// [`MAX_FINE_CELLS`].
    pub refinements: usize,
    /// Width, in cells of the coarser level, of the band around the set that is refined.
    /// Default 4 (on the braking cart at 256 × 256: 95.3 % of the exact kernel's area, against
    /// 93.2 % with a band of 1; see `bench/invariance.sh`).
    pub band: usize,
    /// Intersect the natural interval successor with the mean-value form (derivative
    /// enclosures over the box, [`crate::expr::mean_value`]): tighter where a variable occurs
    /// several times in the dynamics, at about twice the cost. Default false.
    pub mean_value: bool,
}

impl Default for InvarianceSettings {
    fn default() -> Self {
        InvarianceSettings {
            cells_per_axis: None,
            max_cells: 65_536,
            action_intervals: 8,
            param_splits: 1,
            refinements: 1,
            band: 4,
            mean_value: false,
        }
    }
}

/// The largest finest-level grid the analysis builds (elements in total, faces included).
pub const MAX_FINE_CELLS: usize = 1 << 22;

/// Why the analysis cannot run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InvarianceError {
    /// A state variable is not a bounded real.
    #[error("state variable `{0}` is not a bounded real: the invariance analysis grids the declared real state box")]
    StateNotReal(String),
    /// An action is a discrete label.
    #[error("action `{0}` is a discrete label: the invariance analysis needs continuous action variables")]
    LabelAction(String),
    /// The spec has no state variable.
    #[error("the spec has no state variable")]
    NoStates,
    /// A setting is out of range.
    #[error("invalid invariance setting: {0}")]
    Settings(String),
    /// The grid would be too large.
    #[error("{cells} cells exceed the limit of {limit}")]
    TooManyCells {
        /// Cells asked for.
        cells: usize,
        /// The limit.
        limit: usize,
    },
    /// The parameter box does not match the spec.
    #[error("the parameter box has {got} ranges but the spec declares {want} parameters")]
    Params {
        /// Declared parameters.
        want: usize,
        /// Ranges given.
        got: usize,
    },
}

/// The class of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellClass {
    /// Some point of the cell may satisfy an unsafe predicate (or interval evaluation of the
    /// predicates fails there).
    UnsafeState,
    /// Not proven to be in the invariant set: reaching unsafe may be unavoidable (conservative).
    NotInvariant,
    /// In the invariant set: some candidate action keeps every state of the cell in the set for
    /// every plausible parameter.
    Invariant,
}

/// Figures of one analysis (serialised as the reports name them).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Cells per axis of the finest grid.
    pub cells_per_axis: Vec<usize>,
    /// Cells per axis of the coarsest grid.
    pub coarse_cells_per_axis: Vec<usize>,
    /// Refinement levels done.
    pub refinements: usize,
    /// Candidate action boxes.
    #[serde(rename = "action_candidates")]
    pub candidates: usize,
    /// Parameter sub-boxes.
    pub param_pieces: usize,
    /// Interval cells of the finest grid (faces not counted).
    pub cells: usize,
    /// Invariant interval cells of the finest grid.
    pub invariant_cells: usize,
    /// Unsafe interval cells of the finest grid.
    pub unsafe_cells: usize,
    /// Fixpoint sweeps over all levels.
    pub sweeps: usize,
    /// Successor boxes computed (one per cell × candidate, over all parameter pieces).
    pub successor_evaluations: usize,
    /// Cell tests of the fixpoint over all levels (one per cell re-tested in a sweep or
    /// worklist round): the fixpoint's work besides the successor boxes. Not serialised.
    #[serde(skip)]
    pub cell_checks: usize,
    /// Volume of the invariant set as a fraction of the declared state box.
    pub invariant_fraction: f64,
}

/// The result: the invariant set on the finest grid, with a witness action per cell.
#[derive(Debug, Clone)]
pub struct Kernel {
    /// The finest grid.
    pub grid: Grid,
    /// The plausible parameter box the set is proven for.
    pub params: Vec<Interval>,
    /// The parameter sub-boxes successors are computed over.
    pub pieces: Vec<Vec<Interval>>,
    /// The declared action box.
    pub action_box: Vec<Interval>,
    /// Candidate action boxes: the whole action box, then points of the action grid (ends
    /// first), then the grid's boxes.
    pub candidates: Vec<Vec<Interval>>,
    /// Per element of the finest grid (interval cells and faces, see [`grid`]), its class.
    pub class: Vec<CellClass>,
    /// Per invariant cell, the index of a candidate proven to keep it in the set (0: every
    /// action does). Meaningless for other cells.
    pub witness: Vec<u16>,
    /// Figures.
    pub stats: Stats,
    /// Whether successors use the mean-value form too.
    pub mean_value: bool,
    sat: Sat,
}

/// The declared state box of a continuous model.
pub fn state_box(model: &Model) -> Result<(Vec<f64>, Vec<f64>), InvarianceError> {
    if model.states.is_empty() {
        return Err(InvarianceError::NoStates);
    }
    let mut lo = Vec::new();
    let mut hi = Vec::new();
    for s in &model.states {
        match s.domain {
            Domain::Real { lo: l, hi: h } if l.is_finite() && h.is_finite() && l < h => {
                lo.push(l);
                hi.push(h);
            }
            _ => return Err(InvarianceError::StateNotReal(s.name.clone())),
        }
    }
    Ok((lo, hi))
}

/// The declared action box of a continuous model.
pub fn action_box(model: &Model) -> Result<Vec<Interval>, InvarianceError> {
    model
        .actions
        .iter()
        .map(|a| match a {
            Action::Var { lo, hi, .. } => Ok(Interval::new(*lo, *hi)),
            Action::Label { name, .. } => Err(InvarianceError::LabelAction(name.clone())),
        })
        .collect()
}

/// Cut `iv` into `n` equal pieces (the ends exact).
fn cut(iv: Interval, n: usize) -> Vec<Interval> {
    let g = Grid { lo: vec![iv.lo], hi: vec![iv.hi], n: vec![n.max(1)] };
    (0..n.max(1)).map(|k| Interval { lo: g.edge(0, k), hi: g.edge(0, k + 1) }).collect()
}

/// The cartesian product of per-axis lists.
fn product(axes: &[Vec<Interval>]) -> Vec<Vec<Interval>> {
    let mut out: Vec<Vec<Interval>> = vec![Vec::new()];
    for axis in axes {
        let mut next = Vec::with_capacity(out.len() * axis.len());
        for p in &out {
            for iv in axis {
                let mut q = p.clone();
                q.push(*iv);
                next.push(q);
            }
        }
        out = next;
    }
    out
}

/// The indices `0..=m` in "bang-bang first" order: both ends, then midpoints breadth-first.
fn bang_bang_order(m: usize) -> Vec<usize> {
    let mut out = vec![0];
    if m > 0 {
        out.push(m);
    }
    let mut queue = std::collections::VecDeque::from([(0usize, m)]);
    while let Some((lo, hi)) = queue.pop_front() {
        if hi > lo + 1 {
            let mid = lo + (hi - lo) / 2;
            out.push(mid);
            queue.push_back((lo, mid));
            queue.push_back((mid, hi));
        }
    }
    out
}

/// The candidate action boxes: the whole box; then the grid points of a partition of each
/// action range into `m` pieces (ends first); then the partition's boxes. Returns them with the
/// number of leading candidates the fixpoint needs (the whole box and the points): a box that
/// keeps a cell in the set has corner points that do too, so once every point is refuted so is
/// every box, and the boxes only describe the set of safe actions afterwards.
fn candidates(actions: &[Interval], per_total: usize) -> (Vec<Vec<Interval>>, usize) {
    let k = actions.len();
    if k == 0 {
        return (vec![Vec::new()], 1);
    }
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small counts")]
    let m = if k == 1 { per_total } else { ((per_total as f64).powf(1.0 / k as f64).ceil() as usize).max(2) };
    let order = bang_bang_order(m);
    let pieces: Vec<Vec<Interval>> = actions.iter().map(|a| cut(*a, m)).collect();
    let points: Vec<Vec<Interval>> = actions
        .iter()
        .zip(&pieces)
        .map(|(a, p)| order.iter().map(|&j| Interval::point(p.get(j).map_or(a.hi, |iv| iv.lo))).collect())
        .collect();
    let mut out = vec![actions.to_vec()];
    out.extend(product(&points));
    let n_fix = out.len();
    if m > 1 {
        out.extend(product(&pieces));
    }
    (out, n_fix)
}

fn coarse_per_axis(d: usize, s: &InvarianceSettings) -> usize {
    if let Some(n) = s.cells_per_axis {
        return n;
    }
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small counts")]
    let mut n = ((s.max_cells as f64).powf(1.0 / d as f64) + 1e-9).floor() as usize;
    while n > 1 && n.checked_pow(u32::try_from(d).unwrap_or(u32::MAX)).is_none_or(|t| t > s.max_cells) {
        n -= 1;
    }
    n.clamp(1, 4096)
}

/// Compute the invariant set of `model` (continuous, real states, expression dynamics behind
/// `isim`) for every parameter in `params` (the plausible box: declared or pruned).
pub fn analyse(
    model: &Model,
    isim: &dyn IntervalSimulator,
    params: &[Interval],
    settings: &InvarianceSettings,
) -> Result<Kernel, InvarianceError> {
    analyse_scheduled(model, isim, params, settings, gfp::Schedule::Adaptive)
}

/// [`analyse`] with the fixpoint's schedule chosen (tests compare the schedules).
fn analyse_scheduled(
    model: &Model,
    isim: &dyn IntervalSimulator,
    params: &[Interval],
    settings: &InvarianceSettings,
    schedule: gfp::Schedule,
) -> Result<Kernel, InvarianceError> {
    if settings.action_intervals == 0 || settings.param_splits == 0 || settings.cells_per_axis == Some(0) || settings.max_cells == 0 {
        return Err(InvarianceError::Settings(
            "cells per axis, max cells, action intervals and parameter splits must be at least 1".into(),
        ));
    }
    if params.len() != model.params.len() {
        return Err(InvarianceError::Params { want: model.params.len(), got: params.len() });
    }
    let (lo, hi) = state_box(model)?;
    let action_box = action_box(model)?;
    let d = lo.len();
    let n0 = coarse_per_axis(d, settings);
    let grid = Grid { lo, hi, n: vec![n0; d] };
    if grid.n.iter().try_fold(1usize, |a, n| a.checked_mul(n + 2)).is_none_or(|c| c > MAX_FINE_CELLS) {
        let cells = grid.n.iter().fold(1usize, |a, n| a.saturating_mul(n + 2));
        return Err(InvarianceError::TooManyCells { cells, limit: MAX_FINE_CELLS });
    }
    let (candidates, n_fix) = candidates(&action_box, settings.action_intervals);
    if candidates.len() > usize::from(u16::MAX) {
        return Err(InvarianceError::Settings(format!("{} candidate action boxes exceed 65535", candidates.len())));
    }
    let pieces = product(&params.iter().map(|p| cut(*p, settings.param_splits)).collect::<Vec<_>>());
    let unsafe_exprs: Vec<Expr> = model.unsafe_preds.iter().map(|p| p.expr.clone()).collect();
    let problem = fixpoint::Problem {
        isim,
        pieces: &pieces,
        candidates: candidates.get(..n_fix).unwrap_or(&candidates),
        unsafe_exprs: &unsafe_exprs,
        action_box: &action_box,
        params,
        mean_value: settings.mean_value,
        schedule,
    };
    let coarse_n = grid.n.clone();
    let mut level = fixpoint::coarse(&problem, grid);
    let mut refinements = 0;
    for _ in 0..settings.refinements {
        let fine_cells = level.grid.n.iter().try_fold(1usize, |a, n| a.checked_mul(2 * n + 2));
        if fine_cells.is_none_or(|c| c > MAX_FINE_CELLS) {
            break;
        }
        level = fixpoint::refine(&problem, &level, settings.band);
        refinements += 1;
    }
    let fixpoint::Level { grid, class, witness, sweeps, evaluations, checks } = level;
    let cells = grid.cell_indices();
    let count = |want: CellClass| cells.iter().filter(|i| class.get(**i) == Some(&want)).count();
    let (invariant_cells, unsafe_cells) = (count(CellClass::Invariant), count(CellClass::UnsafeState));
    #[expect(clippy::cast_precision_loss, reason = "cell counts are far below 2^53")]
    let invariant_fraction = invariant_cells as f64 / cells.len().max(1) as f64;
    let member: Vec<bool> = class.iter().map(|c| *c == CellClass::Invariant).collect();
    let sat = Sat::build(&grid, &member);
    let stats = Stats {
        cells_per_axis: grid.n.clone(),
        coarse_cells_per_axis: coarse_n,
        refinements,
        candidates: candidates.len(),
        param_pieces: pieces.len(),
        cells: cells.len(),
        invariant_cells,
        unsafe_cells,
        sweeps,
        successor_evaluations: evaluations,
        cell_checks: checks,
        invariant_fraction,
    };
    Ok(Kernel {
        grid,
        params: params.to_vec(),
        pieces,
        action_box,
        candidates,
        class,
        witness,
        stats,
        mean_value: settings.mean_value,
        sat,
    })
}

impl Kernel {
    /// Whether every state of `states` (a box) is mapped into the set by every action of
    /// `action`, for every parameter of the plausible box.
    pub fn keeps(&self, isim: &dyn IntervalSimulator, states: &[Interval], action: &[Interval]) -> bool {
        let d = self.grid.dims();
        fixpoint::successor(isim, &self.grid, &self.pieces, states, action, self.mean_value)
            .is_some_and(|s| s.chunks(d.max(1)).all(|b| self.sat.all(b)))
    }

    /// The class of the cell containing `state` (a cell with the best class, on shared edges),
    /// or `None` outside the declared box.
    pub fn class_at(&self, state: &[f64]) -> Option<CellClass> {
        let b = self.grid.point_box(state)?;
        let mut best = None;
        for_each_cell(&b, &mut |coords| {
            let c = self.class.get(self.grid.index(coords)).copied().unwrap_or(CellClass::NotInvariant);
            best = Some(match (best, c) {
                (Some(CellClass::Invariant), _) | (_, CellClass::Invariant) => CellClass::Invariant,
                (Some(CellClass::NotInvariant), _) | (_, CellClass::NotInvariant) => CellClass::NotInvariant,
                _ => CellClass::UnsafeState,
            });
        });
        best
    }

    /// An invariant cell containing `state`, if there is one.
    pub fn invariant_cell_at(&self, state: &[f64]) -> Option<usize> {
        let b = self.grid.point_box(state)?;
        let mut found = None;
        for_each_cell(&b, &mut |coords| {
            let i = self.grid.index(coords);
            if found.is_none() && self.class.get(i) == Some(&CellClass::Invariant) {
                found = Some(i);
            }
        });
        found
    }

    /// Whether every action keeps the invariant cell `cell` in the set (its witness is the
    /// whole action box).
    pub fn all_actions_keep(&self, cell: usize) -> bool {
        self.class.get(cell) == Some(&CellClass::Invariant) && self.witness.get(cell) == Some(&0)
    }

    /// The candidates that keep cell `cell` in the set (empty for cells outside it).
    pub fn cell_actions(&self, isim: &dyn IntervalSimulator, cell: usize) -> Vec<usize> {
        if self.class.get(cell) != Some(&CellClass::Invariant) {
            return Vec::new();
        }
        let b = self.grid.cell_box(&self.grid.coords(cell));
        (0..self.candidates.len()).filter(|&k| self.candidates.get(k).is_some_and(|a| self.keeps(isim, &b, a))).collect()
    }
}

/// Why a set failed the closure re-check ([`Kernel::check_closure`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ClosureError {
    /// An element claimed invariant may contain an unsafe state.
    #[error("element {0} is claimed invariant but may contain an unsafe state")]
    UnsafeElement(usize),
    /// An element's witness does not map it into the set.
    #[error("element {0} is claimed invariant but its witness action does not keep it in the set")]
    Escapes(usize),
    /// The kernel does not fit the model.
    #[error("the set does not match the model: {0}")]
    Mismatch(String),
}

impl Kernel {
    /// Re-prove the set's closure from scratch, independently of the fixpoint's bookkeeping:
    /// every element claimed invariant is free of unsafe states (interval evaluation of the
    /// model's predicates) and its witness action maps it, for every parameter of the plausible
    /// box, into elements claimed invariant. What the gate checks of a shipped set.
    pub fn check_closure(&self, model: &Model, isim: &dyn IntervalSimulator) -> Result<usize, ClosureError> {
        let unsafe_exprs: Vec<Expr> = model.unsafe_preds.iter().map(|p| p.expr.clone()).collect();
        if self.class.len() != self.grid.len() || self.witness.len() != self.grid.len() || model.states.len() != self.grid.dims() {
            return Err(ClosureError::Mismatch(format!("{} classes for {} elements", self.class.len(), self.grid.len())));
        }
        let claimed: Vec<usize> = (0..self.class.len()).filter(|i| self.class.get(*i) == Some(&CellClass::Invariant)).collect();
        use rayon::prelude::*;
        let bad = claimed.par_iter().find_map_first(|&i| {
            let b = self.grid.cell_box(&self.grid.coords(i));
            if fixpoint::may_be_unsafe(&unsafe_exprs, &b, &self.action_box, &self.params) {
                return Some(ClosureError::UnsafeElement(i));
            }
            let w = self.witness.get(i).copied().map_or(usize::MAX, usize::from);
            match self.candidates.get(w) {
                Some(a) if self.keeps(isim, &b, a) => None,
                _ => Some(ClosureError::Escapes(i)),
            }
        });
        bad.map_or(Ok(claimed.len()), Err)
    }
}

/// Call `f` with the coordinates of every cell of an index box.
pub(crate) fn for_each_cell(b: &[(u32, u32)], f: &mut dyn FnMut(&[usize])) {
    let mut c: Vec<usize> = b.iter().map(|(lo, _)| *lo as usize).collect();
    if b.iter().any(|(lo, hi)| lo > hi) {
        return;
    }
    loop {
        f(&c);
        let mut axis = 0;
        loop {
            let (Some(k), Some((lo, hi))) = (c.get_mut(axis), b.get(axis)) else { return };
            if *k < *hi as usize {
                *k += 1;
                break;
            }
            *k = *lo as usize;
            axis += 1;
        }
    }
}

#[cfg(test)]
mod tests;
