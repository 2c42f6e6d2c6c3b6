//! `map`: the ground-truth safety map of a physics-scene spec over a (state, action) grid,
//! with the ensemble or with the parameters' true values (rendered by
//! `safespec_physics::map::Map` as text, CSV and JSON, and by [`crate::svg::safety_map`]).

use crate::error::{Error, Result};
use crate::spec::Spec;
use safespec_physics::batch::with_threads;
use safespec_physics::map::{self, Map, Mode};

/// Simulate every cell of a `states × actions` grid; `use_true` runs the parameters' `true`
/// values instead of the ensemble; `threads` workers (default: all cores; the map does not
/// depend on it).
pub fn safety_map(spec: &Spec, grid: (usize, usize), use_true: bool, threads: Option<usize>) -> Result<Map> {
    let mode = if use_true { Mode::True } else { Mode::Ensemble };
    let (ns, na) = grid;
    with_threads(threads, || map::compute(&spec.model, ns, na, mode))
        .map_err(|e| Error::input(e.to_string()))?
        .map_err(|e| Error::input(format!("{}: {e}", spec.file)))
}
