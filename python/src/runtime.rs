//! `Runtime`: a loaded artifact answering safety queries from NumPy arrays.

use crate::errors::{located, ArtifactError, Place, READ_CODE};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};

/// An array argument: any array-like of numbers, converted to float64.
type Arg<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;
use safespec_runtime::artifact::Safety;
use safespec_runtime::query::{QueryError, Runtime as Inner, SafeSet};
use std::borrow::Cow;

/// A loaded, integrity-checked artifact (`Runtime.load(path, trusted_key=None)`).
#[pyclass(module = "safespec._native", frozen)]
pub struct Runtime {
    inner: Inner,
    path: String,
}

fn query_error(e: &QueryError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn read_bytes(py: Python<'_>, path: &str) -> PyResult<Vec<u8>> {
    std::fs::read(path)
        .map_err(|e| located::<ArtifactError>(py, READ_CODE, &format!("cannot read `{path}`: {e}"), &Place { file: path, line_col: None }))
}

/// Rows of a 1-D (one value per row) or 2-D array as one row-major slice.
fn rows<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>, what: &str) -> PyResult<(usize, usize, Cow<'a, [f64]>)> {
    let shape = a.shape();
    let (n, d) = match shape {
        [n] => (*n, 1),
        [n, d] => (*n, *d),
        _ => return Err(PyValueError::new_err(format!("{what} must be a 1-D or 2-D array, got {} dimensions", shape.len()))),
    };
    let data = match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    };
    Ok((n, d, data))
}

impl Runtime {
    fn loaded(py: Python<'_>, path: &str, r: Result<Inner, safespec_runtime::artifact::ArtifactError>) -> PyResult<Runtime> {
        use safespec_runtime::artifact::ArtifactError as E;
        match r {
            Ok(inner) => Ok(Runtime { inner, path: path.to_string() }),
            Err(e) => {
                let line_col = match &e {
                    E::Json { line, column, .. } | E::NotCanonical { line, column } => Some((*line, *column)),
                    _ => None,
                };
                Err(located::<ArtifactError>(py, e.code(), &e.to_string(), &Place { file: path, line_col }))
            }
        }
    }

    fn state_dim(&self) -> usize {
        self.inner.artifact().variables.states.len()
    }
}

#[pymethods]
impl Runtime {
    /// Load the artifact at `path`. With `trusted_key` (the path of a `safespec.pub` file) the
    /// detached signature `signature` (default `path + ".sig"`) is checked before the artifact
    /// is parsed. Raises `ArtifactError` (with the runtime's stable code) when it is refused.
    #[staticmethod]
    #[pyo3(signature = (path, trusted_key=None, signature=None))]
    fn load(py: Python<'_>, path: &str, trusted_key: Option<&str>, signature: Option<&str>) -> PyResult<Runtime> {
        let bytes = read_bytes(py, path)?;
        let r = match trusted_key {
            Some(key) => {
                let key = read_bytes(py, key)?;
                let sig_path = signature.map_or_else(|| format!("{path}.sig"), str::to_string);
                let sig = std::fs::read(&sig_path).map_err(|e| {
                    // The CLI's code for "a trusted key but no signature" (`verify-artifact`).
                    let message =
                        format!("no signature for `{path}` at `{sig_path}` ({e}): with a trusted key only signed artifacts are accepted");
                    located::<ArtifactError>(py, "safespec::E0513", &message, &Place { file: &sig_path, line_col: None })
                })?;
                Inner::from_signed(&bytes, &sig, &key)
            }
            None => match String::from_utf8(bytes) {
                Ok(text) => Inner::from_json(&text),
                Err(_) => {
                    return Err(located::<ArtifactError>(
                        py,
                        READ_CODE,
                        "the artifact is not UTF-8 text",
                        &Place { file: path, line_col: None },
                    ))
                }
            },
        };
        Runtime::loaded(py, path, r)
    }

    /// Load an artifact from its JSON text (e.g. what `Spec.compile` returns); `name` is used
    /// in errors. No signature check: use `load(path, trusted_key=…)` for signed artifacts.
    #[staticmethod]
    #[pyo3(signature = (text, name="<artifact>"))]
    fn from_text(py: Python<'_>, text: &str, name: &str) -> PyResult<Runtime> {
        Runtime::loaded(py, name, Inner::from_json(text))
    }

    /// The artifact's path as loaded.
    #[getter]
    fn path(&self) -> &str {
        &self.path
    }

    /// Action labels of a discrete shield (empty for continuous artifacts).
    #[getter]
    fn action_labels(&self) -> Vec<String> {
        self.inner.action_labels().to_vec()
    }

    /// Names of the state variables, in the order of a state row.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.inner.artifact().variables.states.iter().map(|r| r.name.clone()).collect()
    }

    /// Names of the action variables (continuous artifacts).
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.inner.artifact().variables.actions.iter().map(|r| r.name.clone()).collect()
    }

    /// The artifact's content hash.
    #[getter]
    fn content_sha256(&self) -> String {
        self.inner.artifact().content_sha256.clone()
    }

    /// `is_safe(states, actions)`: `states` is (n, n_state_vars); `actions` is (n,) or (n, k)
    /// (discrete shields: the action's index in `action_labels`). A bool array (n,). The batch
    /// runs without the GIL. Unknown states, NaN and out-of-range values are never safe.
    fn is_safe<'py>(&self, py: Python<'py>, states: Arg<'py>, actions: Arg<'py>) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let (n, _, s) = rows(&states, "states")?;
        let (m, _, a) = rows(&actions, "actions")?;
        if n != m {
            return Err(PyValueError::new_err(format!("{n} states but {m} actions")));
        }
        let mut out = vec![false; n];
        py.detach(|| self.inner.is_safe_batch(&s, &a, &mut out)).map_err(|e| query_error(&e))?;
        Ok(out.into_pyarray(py))
    }

    /// `nearest_safe(states, actions)`: the safe action nearest to each proposed one (itself
    /// when safe; discrete: the lowest allowed index), NaN where no action is safe. One action
    /// variable; a float array (n,). Runs without the GIL.
    fn nearest_safe<'py>(&self, py: Python<'py>, states: Arg<'py>, actions: Arg<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (n, _, s) = rows(&states, "states")?;
        let (m, d, a) = rows(&actions, "actions")?;
        if n != m || d != 1 {
            return Err(PyValueError::new_err(format!("{n} states need {n} actions of one value each, got shape ({m}, {d})")));
        }
        let out = py.detach(|| self.inner.nearest_safe_batch(&s, &a)).map_err(|e| query_error(&e))?;
        Ok(out.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect::<Vec<f64>>().into_pyarray(py))
    }

    /// `action_mask(states)`: for a discrete shield, a bool array (n, len(action_labels)), True
    /// where the shield allows the action. Runs without the GIL.
    fn action_mask<'py>(&self, py: Python<'py>, states: Arg<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let k = self.inner.action_labels().len();
        if k == 0 {
            return Err(PyValueError::new_err("action_mask needs a discrete shield; this artifact has continuous actions"));
        }
        let (n, d, s) = rows(&states, "states")?;
        let ds = self.state_dim();
        if d != ds && n != 0 {
            return Err(PyValueError::new_err(format!("states have {d} values per row, expected {ds}")));
        }
        let mask = py.detach(|| -> Result<Array2<bool>, QueryError> {
            let mut mask = Array2::from_elem((n, k), false);
            for (row, state) in mask.rows_mut().into_iter().zip(s.chunks(ds.max(1))) {
                if let SafeSet::Labels(allowed) = self.inner.safe_actions(state)? {
                    let mut row = row;
                    for a in allowed {
                        if let Some(x) = row.get_mut(a) {
                            *x = true;
                        }
                    }
                }
            }
            Ok(mask)
        });
        Ok(mask.map_err(|e| query_error(&e))?.into_pyarray(py))
    }

    /// `safe_actions(state)`: discrete shields, the list of allowed action indices; continuous
    /// artifacts, the list of proven safe `(lo, hi)` intervals.
    fn safe_actions<'py>(&self, py: Python<'py>, state: Vec<f64>) -> PyResult<Bound<'py, PyList>> {
        match self.inner.safe_actions(&state).map_err(|e| query_error(&e))? {
            SafeSet::Labels(l) => PyList::new(py, l),
            SafeSet::Intervals(iv) => PyList::new(py, iv.into_iter().map(|[lo, hi]| (lo, hi))),
        }
    }

    /// For a discrete shield: `(name, bound, worst_pmax_unsafe)`, the verified upper bound on
    /// the probability of ever reaching an unsafe state under the shield; `None` otherwise.
    #[getter]
    fn shield(&self) -> Option<(String, f64, f64)> {
        match &self.inner.artifact().safety {
            Safety::Shield(s) => Some((s.name.clone(), s.bound, s.worst_pmax_unsafe)),
            _ => None,
        }
    }

    fn __repr__(&self) -> String {
        format!("Runtime({:?})", self.path)
    }
}
