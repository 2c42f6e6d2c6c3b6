//! `Spec`: a checked spec and the pipeline's typed reports, as the CLI prints them with
//! `--format json` (parsed into Python dicts by `safespec/__init__.py`).

use crate::errors::{pipeline_error, read_spec, spec_error};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use safespec_verifier::solve::SolveOptions;

pyo3::create_exception!(
    _native,
    NothingSafeError,
    crate::errors::SafespecError,
    "Nothing safe to compile: no shield meets the bound, or the invariant set is empty (the CLI's exit 1)."
);

/// Action-table cells per state axis when `cells` is not given (as the CLI's `compile`).
const DEFAULT_CELLS: u32 = 256;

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

    /// `safespec classes SPEC --format json [--bound B]` of a discrete spec, or of a continuous
    /// one `[--observations F] [--cells N] [--refinements R] [--mean-value]` (the invariance
    /// classes), as JSON text.
    #[pyo3(signature = (bound=None, observations=None, cells=None, refinements=1, mean_value=false))]
    fn classes_json(
        &self,
        py: Python<'_>,
        bound: Option<f64>,
        observations: Option<String>,
        cells: Option<usize>,
        refinements: usize,
        mean_value: bool,
    ) -> PyResult<String> {
        let file = &self.spec.file;
        if self.spec.is_discrete() {
            if observations.is_some() || cells.is_some() {
                return Err(PyValueError::new_err(format!("{file}: observations= and cells= are for continuous specs")));
            }
            let report = py.detach(|| safespec_pipeline::discrete::classes(&self.spec, bound)).map_err(|e| pipeline_error(py, file, &e))?;
            return json(&report);
        }
        if bound.is_some() {
            return Err(PyValueError::new_err(format!("{file}: bound= is for discrete specs (shields)")));
        }
        if cells == Some(0) {
            return Err(PyValueError::new_err("cells=0: the grid needs at least one cell per axis"));
        }
        let settings =
            safespec_compiler::invariance::InvarianceSettings { cells_per_axis: cells, refinements, mean_value, ..Default::default() };
        let out = py
            .detach(|| safespec_pipeline::invariance::classes(&self.spec, observations.as_deref(), &settings))
            .map_err(|e| pipeline_error(py, file, &e))?;
        json(&out.report)
    }

    /// `safespec compile SPEC [--observations F] [--bound B] [--cells N] [--invariant |
    /// --one-step] [--classifier M] [--policy P] --out OUT --format json`: the CLI's JSON
    /// summary (`artifact` is `out`, or null) and the sealed artifact text, written atomically
    /// to `out` when given. When nothing safe can be compiled (no shield meets a discrete
    /// spec's bound, an empty invariant set: the CLI's exit 1) raises `NothingSafeError`.
    #[pyo3(signature = (observations=None, out=None, bound=None, cells=None, max_cells=None, table="auto", classifier=None, policy=None))]
    #[expect(clippy::too_many_arguments, reason = "the CLI's `compile` options, as Python keyword arguments")]
    fn compile_json(
        &self,
        py: Python<'_>,
        observations: Option<String>,
        out: Option<String>,
        bound: Option<f64>,
        cells: Option<u32>,
        max_cells: Option<usize>,
        table: &str,
        classifier: Option<String>,
        policy: Option<String>,
    ) -> PyResult<(String, String)> {
        use safespec_pipeline::compile::{build, Compilation, Options, TableKind};
        let table = match table {
            "auto" => TableKind::Auto,
            "invariant" => TableKind::Invariant,
            "one_step" | "one-step" => TableKind::OneStep,
            other => return Err(PyValueError::new_err(format!("table must be 'auto', 'invariant' or 'one_step', got {other:?}"))),
        };
        let file = self.spec.file.clone();
        if let Some(o) = &out {
            let inputs: Vec<(&str, &str)> = [
                Some(("the spec", file.as_str())),
                observations.as_deref().map(|p| ("--observations", p)),
                classifier.as_deref().map(|p| ("--classifier", p)),
                policy.as_deref().map(|p| ("--policy", p)),
            ]
            .into_iter()
            .flatten()
            .collect();
            safespec_pipeline::io::refuse_overwrite(&[("--out", std::path::Path::new(o))], &inputs)
                .map_err(|e| pipeline_error(py, &file, &e))?;
        }
        let opts = Options {
            observations,
            classifier,
            policy_file: policy,
            cells: cells.unwrap_or(DEFAULT_CELLS),
            cells_given: cells.is_some(),
            max_cells: max_cells.unwrap_or(safespec_pipeline::limits::DEFAULT_MAX_TABLE_CELLS),
            table,
            bound,
            ..Options::default()
        };
        let compiled = py.detach(|| build(&self.spec, &opts)).map_err(|e| pipeline_error(py, &file, &e))?;
        let c = match compiled {
            Compilation::Sealed(c) => *c,
            Compilation::NoShield { reason, .. } => {
                return Err(NothingSafeError::new_err(format!("{file}: {reason}; nothing safe to compile")));
            }
            Compilation::NoInvariantSet { cells_per_axis } => {
                return Err(NothingSafeError::new_err(format!(
                    "{file}: no state is proven invariant on a {cells_per_axis:?} grid: nothing safe to compile (a finer grid, cells=…, may find a set; table='one_step' ships the one-step table)"
                )));
            }
        };
        if let Some(o) = &out {
            py.detach(|| safespec_pipeline::io::write_atomic(std::path::Path::new(o), c.text.as_bytes()))
                .map_err(|e| pipeline_error(py, &file, &e))?;
        }
        #[derive(serde::Serialize)]
        struct Summary<'a> {
            artifact: Option<&'a str>,
            content_sha256: &'a str,
            spec: &'a str,
            summary: &'a str,
            #[serde(skip_serializing_if = "Option::is_none")]
            bound: Option<safespec_pipeline::shield::ShieldBound>,
        }
        let doc = Summary {
            artifact: out.as_deref(),
            content_sha256: &c.artifact.content_sha256,
            spec: &c.artifact.spec.name,
            summary: &c.summary,
            bound: c.bound,
        };
        Ok((json(&doc)?, c.text))
    }

    fn __repr__(&self) -> String {
        format!("Spec({:?})", self.spec.file)
    }
}
