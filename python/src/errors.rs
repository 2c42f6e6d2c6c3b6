//! The exceptions (with the stable codes of the CLI) and `check`.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use safespec_lang::diagnostics::{line_col, Diagnostic, Severity};

create_exception!(_native, SafespecError, PyException, "Base class of safespec's errors.");
create_exception!(
    _native,
    SpecError,
    SafespecError,
    "A spec that cannot be read, checked or built (`.code`, `.message`, `.file`, `.line`, `.column`)."
);
create_exception!(
    _native,
    ArtifactError,
    SafespecError,
    "An artifact the runtime's loader refused (`.code`, `.message`, `.file`, `.line`, `.column`)."
);

/// Code of a file that cannot be read (the pipeline's `Error::Read`).
pub const READ_CODE: &str = "safespec::E0501";

/// Where an error is: file and, when known, 1-based line and column.
pub struct Place<'a> {
    /// The file.
    pub file: &'a str,
    /// Line and column.
    pub line_col: Option<(usize, usize)>,
}

/// Build an exception of type `T` with its attributes set.
pub fn located<T: pyo3::PyTypeInfo>(py: Python<'_>, code: &str, message: &str, place: &Place<'_>) -> PyErr {
    let text = match place.line_col {
        Some((l, c)) => format!("{}:{l}:{c}: {code}: {message}", place.file),
        None => format!("{}: {code}: {message}", place.file),
    };
    let err = PyErr::from_type(py.get_type::<T>(), (text,));
    let value = err.value(py);
    let (line, column) = place.line_col.unzip();
    let set = (|| -> PyResult<()> {
        value.setattr("code", code)?;
        value.setattr("message", message)?;
        value.setattr("file", place.file)?;
        value.setattr("line", line)?;
        value.setattr("column", column)?;
        Ok(())
    })();
    match set {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// Read a text file, or a `SpecError` with the pipeline's read code.
pub fn read_spec(py: Python<'_>, path: &str) -> PyResult<String> {
    std::fs::read_to_string(path)
        .map_err(|e| located::<SpecError>(py, READ_CODE, &format!("cannot read `{path}`: {e}"), &Place { file: path, line_col: None }))
}

/// One diagnostic as a dict.
fn diagnostic_dict<'py>(py: Python<'py>, d: &Diagnostic, file: &str, src: &str) -> PyResult<Bound<'py, PyDict>> {
    let (line, column) = line_col(src, d.span.start);
    let out = PyDict::new(py);
    out.set_item("code", d.code.as_str())?;
    out.set_item("severity", if d.severity == Severity::Error { "error" } else { "warning" })?;
    out.set_item("message", &d.message)?;
    out.set_item("file", file)?;
    out.set_item("line", line)?;
    out.set_item("column", column)?;
    out.set_item("label", &d.label)?;
    out.set_item("help", &d.help)?;
    Ok(out)
}

/// The diagnostics of a spec's first error as a `SpecError`.
pub fn spec_error(py: Python<'_>, file: &str, src: &str, diagnostics: &[Diagnostic]) -> PyErr {
    let first = diagnostics.iter().find(|d| d.severity == Severity::Error).or(diagnostics.first());
    match first {
        Some(d) => located::<SpecError>(py, d.code.as_str(), &d.message, &Place { file, line_col: Some(line_col(src, d.span.start)) }),
        None => located::<SpecError>(py, "safespec::E0503", "the spec has errors", &Place { file, line_col: None }),
    }
}

/// A pipeline error as a `SpecError` (with the spec's own diagnostic when there is one).
pub fn pipeline_error(py: Python<'_>, file: &str, e: &safespec_pipeline::Error) -> PyErr {
    use miette::Diagnostic as _;
    match e {
        safespec_pipeline::Error::Spec(s) => spec_error(py, &s.file, &s.source, &s.diagnostics),
        safespec_pipeline::Error::Read { message, .. } => located::<SpecError>(py, READ_CODE, message, &Place { file, line_col: None }),
        safespec_pipeline::Error::Build { line_col, source, .. } => {
            let code = e.code().map(|c| c.to_string()).unwrap_or_default();
            located::<SpecError>(py, &code, &source.to_string(), &Place { file, line_col: *line_col })
        }
        other => {
            let code = other.code().map(|c| c.to_string()).unwrap_or_default();
            located::<SpecError>(py, &code, &other.to_string(), &Place { file, line_col: None })
        }
    }
}

/// Check the spec at `path`: a list of diagnostics (dicts with `code`, `severity`, `message`,
/// `file`, `line`, `column`, `label`, `help`), empty when the spec is clean. An unreadable file
/// raises `SpecError`.
#[pyfunction]
pub fn check<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyList>> {
    let src = read_spec(py, path)?;
    let checked = safespec_lang::check_source(&src);
    let out = PyList::empty(py);
    for d in &checked.diagnostics {
        out.append(diagnostic_dict(py, d, path, &src)?)?;
    }
    Ok(out)
}
