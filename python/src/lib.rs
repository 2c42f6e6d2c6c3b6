//! `safespec._native`: the Python extension behind the `safespec` package.
//!
//! A thin shell over the library crates, like the CLI: `check` calls `safespec_lang`, `Runtime`
//! wraps `safespec_runtime::query::Runtime` (batched queries release the GIL), and
//! `DiscreteModel` exposes the explicit MDP that `safespec_pipeline::discrete::build_mdp` builds,
//! so that the Gymnasium environment (pure Python, `safespec.gym`) steps the very model the
//! verifier checked. Errors are `SpecError` / `ArtifactError` carrying the stable code, message,
//! file, line and column.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

mod continuous;
mod errors;
mod map;
mod model;
mod runtime;
mod spec;

use pyo3::prelude::*;

/// The native module (re-exported by `safespec/__init__.py`).
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("SafespecError", py.get_type::<errors::SafespecError>())?;
    m.add("SpecError", py.get_type::<errors::SpecError>())?;
    m.add("ArtifactError", py.get_type::<errors::ArtifactError>())?;
    m.add("NothingSafeError", py.get_type::<spec::NothingSafeError>())?;
    m.add_function(wrap_pyfunction!(errors::check, m)?)?;
    m.add_function(wrap_pyfunction!(map::map_shard, m)?)?;
    m.add_function(wrap_pyfunction!(map::map_render, m)?)?;
    m.add_class::<continuous::ContinuousModel>()?;
    m.add_class::<runtime::Runtime>()?;
    m.add_class::<model::DiscreteModel>()?;
    m.add_class::<spec::Spec>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
