//! The ground-truth safety map of a physics-scene spec, whole or in shards
//! (`safespec_pipeline::map`), as the texts `safespec map` prints and writes.

use crate::errors::{pipeline_error, read_spec, spec_error};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use safespec_pipeline::limits as L;
use safespec_pipeline::map::{Shard, ShardId};

fn load(py: Python<'_>, path: &str) -> PyResult<safespec_pipeline::Spec> {
    let source = read_spec(py, path)?;
    let checked = safespec_lang::check_source(&source);
    if checked.has_errors() || checked.model.is_none() {
        return Err(spec_error(py, path, &source, &checked.diagnostics));
    }
    safespec_pipeline::Spec::from_source(path, source).map_err(|e| pipeline_error(py, path, &e))
}

fn check_grid(grid: (usize, usize)) -> PyResult<()> {
    let axis = usize::try_from(L::MAX_MAP_AXIS).unwrap_or(usize::MAX);
    let (a, b) = grid;
    if !(1..=axis).contains(&a) || !(1..=axis).contains(&b) || a.saturating_mul(b) > L::MAX_MAP_CELLS {
        return Err(PyValueError::new_err(format!(
            "safespec::E0530: grid {a}x{b}: each axis 1 to {axis}, at most {} cells in all",
            L::MAX_MAP_CELLS
        )));
    }
    Ok(())
}

/// Shard `index` of `count` (1-based) of the map of the spec at `path` on a `grid` of
/// (states, actions): the shard document (JSON text) that `safespec map --shard I/N` writes.
/// Runs without the GIL on `threads` workers (default: all cores).
#[pyfunction]
#[pyo3(signature = (path, grid, index, count, use_true=false, threads=None))]
pub fn map_shard(
    py: Python<'_>,
    path: &str,
    grid: (usize, usize),
    index: usize,
    count: usize,
    use_true: bool,
    threads: Option<usize>,
) -> PyResult<String> {
    check_grid(grid)?;
    let id = ShardId::parse(&format!("{index}/{count}")).map_err(PyValueError::new_err)?;
    let spec = load(py, path)?;
    let shard =
        py.detach(|| safespec_pipeline::map::shard(&spec, grid, use_true, threads, id)).map_err(|e| pipeline_error(py, path, &e))?;
    Ok(shard.to_json())
}

/// The map of the spec at `path` as `safespec map` renders it: a dict of the texts `summary`
/// (`--format text`), `csv` (`--out` / `--format csv`), `json` (`--format json`) and `svg`
/// (`--svg`). With `shards` (shard documents of `map_shard`, any order) they are merged
/// instead of simulated — byte-identical to the unsharded run. Runs without the GIL.
#[pyfunction]
#[pyo3(signature = (path, grid, use_true=false, threads=None, shards=None))]
pub fn map_render<'py>(
    py: Python<'py>,
    path: &str,
    grid: (usize, usize),
    use_true: bool,
    threads: Option<usize>,
    shards: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    check_grid(grid)?;
    let spec = load(py, path)?;
    let m = match shards {
        None => py.detach(|| safespec_pipeline::map::safety_map(&spec, grid, use_true, threads)),
        Some(texts) => py.detach(|| {
            let mut parsed = Vec::with_capacity(texts.len());
            for (i, t) in texts.iter().enumerate() {
                let name = format!("shard #{}", i + 1);
                let s = Shard::from_json(&name, t)?;
                parsed.push((name, s));
            }
            safespec_pipeline::map::merge(&spec, grid, use_true, &parsed)
        }),
    }
    .map_err(|e| pipeline_error(py, path, &e))?;
    let out = PyDict::new(py);
    out.set_item("summary", m.summary())?;
    out.set_item("csv", m.to_csv())?;
    out.set_item("json", m.to_json())?;
    out.set_item("svg", safespec_pipeline::svg::safety_map::render(&m))?;
    Ok(out)
}
