//! `Spec`: a checked spec and the pipeline's typed reports, as the CLI prints them with
//! `--format json` (parsed into Python dicts by `safespec/__init__.py`).

use crate::errors::{pipeline_error, read_spec, spec_error};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use safespec_verifier::solve::SolveOptions;

/// A checked spec (`Spec.load(path)`).
#[pyclass(module = "safespec._native", frozen)]
pub struct Spec {
    spec: safespec_pipeline::Spec,
}

fn json<T: serde::Serialize>(report: &T) -> PyResult<String> {
    serde_json::to_string(report).map_err(|e| PyValueError::new_err(format!("cannot serialise the report: {e}")))
}

impl Spec {
    fn discrete(&self, what: &str) -> PyResult<()> {
        if self.spec.is_discrete() {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!("{}: {what} needs a discrete spec (continuous specs: use the CLI for now)", self.spec.file)))
        }
    }
}

#[pymethods]
impl Spec {
    /// Read and check the spec at `path`; `SpecError` (first error's code and place) otherwise.
    #[staticmethod]
    fn load(py: Python<'_>, path: &str) -> PyResult<Spec> {
        let source = read_spec(py, path)?;
        let checked = safespec_lang::check_source(&source);
        if checked.has_errors() || checked.model.is_none() {
            return Err(spec_error(py, path, &source, &checked.diagnostics));
        }
        let spec = safespec_pipeline::Spec::from_source(path, source).map_err(|e| pipeline_error(py, path, &e))?;
        Ok(Spec { spec })
    }

    /// The spec file.
    #[getter]
    fn file(&self) -> &str {
        &self.spec.file
    }

    /// Is this a discrete spec?
    #[getter]
    fn is_discrete(&self) -> bool {
        self.spec.is_discrete()
    }

    /// `safespec verify SPEC --format json` of a discrete spec, as JSON text.
    fn verify_json(&self, py: Python<'_>) -> PyResult<String> {
        self.discrete("verify")?;
        let report = py
            .detach(|| safespec_pipeline::discrete::verify(&self.spec, None, &SolveOptions::default()))
            .map_err(|e| pipeline_error(py, &self.spec.file, &e))?;
        json(&report)
    }

    /// `safespec classes SPEC --format json [--bound B]` of a discrete spec, as JSON text.
    #[pyo3(signature = (bound=None))]
    fn classes_json(&self, py: Python<'_>, bound: Option<f64>) -> PyResult<String> {
        self.discrete("classes")?;
        let report =
            py.detach(|| safespec_pipeline::discrete::classes(&self.spec, bound)).map_err(|e| pipeline_error(py, &self.spec.file, &e))?;
        json(&report)
    }

    fn __repr__(&self) -> String {
        format!("Spec({:?})", self.spec.file)
    }
}
