//! The limits on every size a user can ask for, in one place: each is checked before anything
//! is allocated or run, so that no flag or spec can make a command exhaust memory or run for
//! hours; past a limit the command stops with [`Error::Limit`] (`safespec::E0530`), which says
//! the limit, why it is there and how to change it.
//!
//! Sizes with a fixed range (an iteration count, a sample count) are bounded by the command
//! line's value parsers with the constants below; sizes that depend on the spec (a grid per
//! axis, raised to the number of axes) are checked by the functions here.

use crate::error::{Error, Result};
use crate::spec::Spec;
use safespec_lang::model::{ModelKind, ObjectiveKind, Path, PropertyKind, Sampling};

/// Default limit on the cells of a sound action table (`compile --cells`, all axes together):
/// 2^16 = 65 536. Each cell is an interval proof of up to 20 000 interval evaluations and about
/// 80 bytes of the artifact's JSON: measured on egg curling (debug build, 2 shared cores), 256
/// cells take 3 s, 4 096 cells 18 s and 16 384 cells 64 s, so the limit stands for minutes of
/// work and a 5 MB artifact; `--max-cells` raises it.
pub const DEFAULT_MAX_TABLE_CELLS: usize = 1 << 16;

/// Held-out grid points of the gate in all (`verify --heldout-grid N`, the spec's
/// `heldout … grid N`, `run --gate-grid`): the N^d points over the d state and action axes are
/// each simulated once; 10^6 points are about 100 MB of points and a few seconds of expression
/// dynamics. The same number as the gate's own cap ([`crate::gate::MAX_GRID_POINTS`]), which
/// is checked here first so that a grid is never silently coarser than asked.
pub const MAX_HELDOUT_POINTS: usize = crate::gate::MAX_GRID_POINTS;

/// Held-out grid points per axis (any command): 10 000. Past it even two axes exceed
/// [`MAX_HELDOUT_POINTS`].
pub const MAX_GRID_PER_AXIS: u64 = 10_000;

/// Cells of a safety map in all (`map --grid SxA`): 250 000 (500 × 500). Every cell runs the
/// whole ensemble through a physics scene (milliseconds each), so the default 100 × 100 map is
/// already a minute of work on one core.
pub const MAX_MAP_CELLS: usize = 250_000;

/// Cells of a safety map per axis (`map --grid SxA`).
pub const MAX_MAP_AXIS: u64 = 2_000;

/// Policy-search iterations (`search -n`, `run -n`): 10 000. Each one is a QP and a sound
/// re-check, often with executions on the real system.
pub const MAX_SEARCH_ITERATIONS: u64 = 10_000;

/// Learning-loop iterations (`learn --iterations`, `run --learn-iterations`): 1 000. Each one
/// retrains the classifier on a growing training set (seconds to minutes).
pub const MAX_LEARN_ITERATIONS: u64 = 1_000;

/// Training episodes (`train --episodes`): 100 000 traversals of a physics course.
pub const MAX_EPISODES: u64 = 100_000;

/// Observations one command writes (`sample-observations --count`): 10^7 rows, about 500 MB
/// of CSV; pruning reads them all back.
pub const MAX_OBSERVATIONS: u64 = 10_000_000;

/// Falsification points (`verify --falsify`, `learn --falsify`): 10^6 points, each judged by
/// every instance of the ensemble.
pub const MAX_FALSIFY: u64 = 1_000_000;

/// Counts of the learning loop's per-iteration work (`learn --candidates`, `--perturb`,
/// `--sweep-points`): 100 000 simulations each per point or iteration.
pub const MAX_LEARN_COUNT: u64 = 100_000;

/// Kernel centres of the NP-SVM (`classifier train --max-rank`): 10 000. The solver holds a
/// points × centres matrix of f64 (10^5 points × 10^4 centres = 8 GB would be past any budget).
pub const MAX_RANK: u64 = 10_000;

/// Newton iterations of the NP-SVM solver (`classifier train --max-iter`), and the margin's
/// order statistic (`--margin-k`): 100 000.
pub const MAX_SOLVER_COUNT: u64 = 100_000;

/// Worker threads (`map --threads`): 1 024.
pub const MAX_THREADS: u64 = 1_024;

/// Ensemble instances a spec may declare (the product of its per-parameter samplings): the
/// compiler's own cap, 2^20. Every judgement of a state and action simulates each instance.
pub const MAX_INSTANCES: usize = safespec_compiler::ensemble::sampling::MAX_INSTANCES;

/// Steps of a rollout or policy check a spec may declare (`objective … horizon N`,
/// `policy safe horizon N`): 100 000 steps from every start state and plausible instance.
pub const MAX_HORIZON: u64 = 100_000;

/// The step bound of a bounded property (`Pmax(F <= k …)`): 10^6 sweeps over the whole MDP.
pub const MAX_STEP_BOUND: u64 = 1_000_000;

/// States sampled per search iteration (`search { samples }`) and perturbations per real
/// point (`ensemble { perturb N }`): 100 000, each simulated by the whole ensemble.
pub const MAX_SPEC_SAMPLES: u64 = 100_000;

/// The sizes a spec declares, each against its limit, located at its declaration where the
/// checked model keeps one (properties, parameters), else at the file: the ensemble's
/// instances, held-out grids over the state and action axes, horizons, step bounds, search
/// iterations and samples, perturbation counts.
pub fn check_spec(spec: &Spec) -> Result<()> {
    let m = &spec.model;
    let at = |span: safespec_lang::ast::Span, what: &str| {
        let (l, c) = spec.line_col(span.start);
        format!("{}:{l}:{c}: {what}", spec.file)
    };
    let count = |s: &Sampling| -> u128 {
        match s {
            Sampling::Corners => 2,
            Sampling::Grid(n) | Sampling::Latin(n) | Sampling::Sobol(n) => u128::from(*n).max(1),
        }
    };
    // Latin and Sobol share their points across parameters (the largest count), grids multiply.
    let shared = m.ensemble.sampling.iter().filter(|s| matches!(s, Sampling::Latin(_) | Sampling::Sobol(_))).map(count).max();
    let product = m.ensemble.sampling.iter().filter(|s| !matches!(s, Sampling::Latin(_) | Sampling::Sobol(_))).map(count);
    let instances = product.fold(shared.unwrap_or(1), u128::saturating_mul);
    if let Some((p, _)) = m.params.iter().zip(&m.ensemble.sampling).max_by_key(|(_, s)| count(s)) {
        check(
            &at(p.span, &format!("the ensemble's instances (largest sampling: `{}`)", p.name)),
            instances,
            MAX_INSTANCES as u128,
            "each judgement of a state and action simulates every instance",
            "sample fewer points per parameter in `ensemble { … }`, or use `verdict sound` over the box",
        )?;
    }
    let axes = m.states.len() + m.actions.len();
    for p in &m.properties {
        match &p.kind {
            PropertyKind::Heldout { grid: Some(g), .. } if m.kind == ModelKind::Continuous => {
                heldout_grid(&at(p.span, "held-out `grid`"), *g, axes)?;
            }
            PropertyKind::PolicySafe { horizon: Some(h) } => {
                check(
                    &at(p.span, "`policy safe horizon`"),
                    u128::from(*h),
                    MAX_HORIZON.into(),
                    "steps from every start state",
                    "check a shorter horizon",
                )?;
            }
            PropertyKind::Prob { path: Path::Eventually { bound: Some(k), .. }, .. } => {
                check(
                    &at(p.span, "the step bound `F <=`"),
                    u128::from(*k),
                    MAX_STEP_BOUND.into(),
                    "one sweep over the MDP per step",
                    "use an unbounded `F` or a smaller bound",
                )?;
            }
            _ => {}
        }
    }
    let file = |what: &str| format!("{}: {what}", spec.file);
    if let Some(ObjectiveKind::Return { horizon, .. }) = m.objective.as_ref().map(|o| &o.kind) {
        check(&file("`objective … horizon`"), u128::from(*horizon), MAX_HORIZON.into(), "steps per rollout", "use a shorter horizon")?;
    }
    check(
        &file("`search { iterations }`"),
        u128::from(m.search.iterations),
        MAX_SEARCH_ITERATIONS.into(),
        "each is a QP and a sound re-check",
        "use fewer iterations",
    )?;
    check(
        &file("`search { samples }`"),
        u128::from(m.search.samples),
        MAX_SPEC_SAMPLES.into(),
        "each is simulated by the whole ensemble",
        "sample fewer states",
    )?;
    check(
        &file("`ensemble { perturb }`"),
        u128::from(m.ensemble.perturb_count),
        MAX_SPEC_SAMPLES.into(),
        "perturbations per real point, each simulated by the whole ensemble",
        "use fewer perturbations",
    )?;
    Ok(())
}

/// `Ok` when `value ≤ limit`, else [`Error::Limit`] naming `what` with `why` and `help`.
pub fn check(what: &str, value: u128, limit: u128, why: &str, help: &str) -> Result<()> {
    if value <= limit {
        return Ok(());
    }
    Err(Error::Limit { what: what.to_string(), value, limit, why: why.to_string(), help: help.to_string() })
}

/// `per_axis^axes`, saturating (the size of a full grid).
pub fn grid_size(per_axis: u64, axes: usize) -> u128 {
    let mut total: u128 = 1;
    for _ in 0..axes {
        total = total.saturating_mul(u128::from(per_axis));
    }
    total
}

/// The held-out grid of the gate: `per_axis` points on each of `axes` state and action axes
/// must not exceed [`MAX_HELDOUT_POINTS`] in all. `what` names where the size came from.
pub fn heldout_grid(what: &str, per_axis: u32, axes: usize) -> Result<()> {
    check(
        &format!("{what} {per_axis} over {axes} state and action axes:"),
        grid_size(u64::from(per_axis), axes),
        MAX_HELDOUT_POINTS as u128,
        "held-out points in all; each is simulated once",
        "use a coarser grid, or give labelled points with `--heldout FILE`",
    )
}

/// The sound action table: `cells` in all must not exceed `limit`.
pub fn table_cells(cells: u128, limit: usize) -> Result<()> {
    check(
        "--cells: the action table's cell count",
        cells,
        limit as u128,
        "action-table cells in all; each is an interval proof and a line of the artifact",
        "use fewer `--cells`, or raise the limit with `--max-cells N` (each cell costs milliseconds of proof and about 80 bytes of artifact)",
    )
}

/// An invariant table asked for with `--cells cells` (`per_axis` coarse cells on each axis once
/// several state variables share the count): `fine` interval cells in all once the grid is
/// refined near the set's boundary (every axis doubled), against `limit`.
pub fn invariant_cells(cells: u32, per_axis: u32, fine: u128, limit: usize) -> Result<()> {
    check(
        &format!("--cells {cells}: the invariant table's cell count ({per_axis} per axis, each axis doubled by refinement)"),
        fine,
        limit as u128,
        "invariant-table cells in all; each is a successor proof and a line of the artifact",
        "use fewer `--cells` (or leave it out: the default grid is sized to fit), or raise the limit with `--max-cells N`",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_sizes_saturate_and_limits_hold_at_and_fail_past() {
        assert_eq!(grid_size(10, 3), 1000);
        assert_eq!(grid_size(7, 0), 1);
        assert_eq!(grid_size(u64::MAX, 4), u128::MAX);
        assert!(heldout_grid("--heldout-grid", 1000, 2).is_ok());
        assert!(matches!(heldout_grid("--heldout-grid", 1001, 2), Err(Error::Limit { value: 1_002_001, .. })));
        assert!(heldout_grid("--heldout-grid", 100, 3).is_ok());
        assert!(heldout_grid("--heldout-grid", 101, 3).is_err());
        assert!(table_cells(16, 16).is_ok());
        let e = table_cells(17, 16).unwrap_err().to_string();
        assert!(e.contains("safespec::E0530") && e.contains("--max-cells") && e.contains("16"), "{e}");
    }
}
