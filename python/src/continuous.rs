//! `ContinuousModel`: a continuous spec's expression dynamics, for stepping an environment and
//! for checking artifacts against the spec's own dynamics.

use crate::errors::{pipeline_error, read_spec, spec_error};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use safespec_compiler::analytic::AnalyticSim;
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Action, Domain, Dynamics, Expr, Model, Type, Value};

/// An array argument: any array-like of numbers, converted to float64.
type Arg<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// Next states, rewards and unsafe flags before they become NumPy arrays.
type RawSteps = (Array2<f64>, Vec<f64>, Vec<bool>);

/// What `step_batch` returns: next states, rewards, unsafe flags.
type Steps<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>);

/// The expression dynamics of a continuous spec, compiled exactly as the pipeline compiles
/// them (`safespec_compiler::analytic::AnalyticSim`), playing fixed parameter values (the
/// spec's `true` values unless others are given).
#[pyclass(module = "safespec._native", frozen)]
pub struct ContinuousModel {
    sim: AnalyticSim,
    model: Model,
    params: Vec<f64>,
    unsafe_expr: Expr,
    goal_expr: Expr,
    file: String,
}

/// `(n, d)` rows of a 1-D or 2-D array, row-major.
fn rows(a: &Arg<'_>, d: usize, what: &str) -> PyResult<(usize, Vec<f64>)> {
    let shape = a.shape().to_vec();
    let (n, k) = match shape.as_slice() {
        [n] if d == 1 => (*n, 1),
        [n, k] => (*n, *k),
        _ => return Err(PyValueError::new_err(format!("{what} must be an (n, {d}) array, got shape {shape:?}"))),
    };
    if k != d {
        return Err(PyValueError::new_err(format!("{what} must have {d} values per row, got {k}")));
    }
    Ok((n, a.as_array().iter().copied().collect()))
}

impl ContinuousModel {
    fn values(&self, state: &[f64]) -> Vec<Value> {
        self.model
            .states
            .iter()
            .zip(state)
            .map(|(v, &x)| match v.ty {
                Type::Int => Value::Int(x as i64),
                Type::Bool => Value::Bool(x != 0.0),
                _ => Value::Real(x),
            })
            .collect()
    }

    fn holds(&self, e: &Expr, state: &[f64]) -> PyResult<bool> {
        if state.len() != self.model.states.len() {
            return Err(PyValueError::new_err(format!("a state has {} values, got {}", self.model.states.len(), state.len())));
        }
        let values = self.values(state);
        let env = Env { state: &values, next: &values, action: &[], param: &self.params, theta: &[] };
        match eval(e, &env) {
            Ok(Value::Bool(b)) => Ok(b),
            Ok(other) => Err(PyValueError::new_err(format!("a predicate gave {other:?}"))),
            Err(err) => Err(PyValueError::new_err(format!("{}: cannot evaluate a predicate: {err}", self.file))),
        }
    }
}

#[pymethods]
impl ContinuousModel {
    /// Check the spec at `path` and compile its expression dynamics. `params` (one value per
    /// parameter, in declaration order) replaces the spec's `true` values; without it every
    /// parameter needs one. Raises `SpecError` for a spec with errors, `ValueError` for a
    /// discrete spec, a physics scene or a missing `true` value.
    #[staticmethod]
    #[pyo3(signature = (path, params=None))]
    fn load(py: Python<'_>, path: &str, params: Option<Vec<f64>>) -> PyResult<ContinuousModel> {
        let source = read_spec(py, path)?;
        let checked = safespec_lang::check_source(&source);
        if checked.has_errors() || checked.model.is_none() {
            return Err(spec_error(py, path, &source, &checked.diagnostics));
        }
        let spec = safespec_pipeline::Spec::from_source(path, source).map_err(|e| pipeline_error(py, path, &e))?;
        let model = spec.model;
        if !matches!(model.dynamics, Dynamics::Expr(_)) {
            return Err(PyValueError::new_err(format!("{path}: ContinuousModel needs a spec with expression `dynamics {{ … }}`")));
        }
        let params = match params {
            Some(p) if p.len() == model.params.len() => p,
            Some(p) => return Err(PyValueError::new_err(format!("{} parameter values for {} parameters", p.len(), model.params.len()))),
            None => model
                .params
                .iter()
                .map(|p| {
                    p.true_value.ok_or_else(|| {
                        PyValueError::new_err(format!("{path}: parameter `{}` has no `true` value; pass params=[…]", p.name))
                    })
                })
                .collect::<PyResult<_>>()?,
        };
        let sim = AnalyticSim::new(&model).map_err(|e| PyValueError::new_err(format!("{path}: {e}")))?;
        let (unsafe_expr, goal_expr) = (model.unsafe_expr(), model.goal_expr());
        Ok(ContinuousModel { sim, model, params, unsafe_expr, goal_expr, file: path.to_string() })
    }

    /// The spec file.
    #[getter]
    fn file(&self) -> &str {
        &self.file
    }

    /// Names of the state variables, in the order of a state vector.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.model.states.iter().map(|s| s.name.clone()).collect()
    }

    /// Declared ranges `(lo, hi)` of the state variables.
    #[getter]
    fn state_bounds(&self) -> Vec<(f64, f64)> {
        self.model
            .states
            .iter()
            .map(|s| match s.domain {
                Domain::Real { lo, hi } => (lo, hi),
                Domain::Int { lo, hi } => (lo as f64, hi as f64),
                Domain::Bool => (0.0, 1.0),
                Domain::Enum(e) => (0.0, self.model.enums.get(e).map_or(0.0, |t| t.variants.len().saturating_sub(1) as f64)),
            })
            .collect()
    }

    /// Names of the continuous action variables.
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.model.actions.iter().filter(|a| matches!(a, Action::Var { .. })).map(|a| a.name().to_string()).collect()
    }

    /// Declared ranges `(lo, hi)` of the action variables.
    #[getter]
    fn action_bounds(&self) -> Vec<(f64, f64)> {
        self.model
            .actions
            .iter()
            .filter_map(|a| match a {
                Action::Var { lo, hi, .. } => Some((*lo, *hi)),
                Action::Label { .. } => None,
            })
            .collect()
    }

    /// Names of the parameters.
    #[getter]
    fn param_names(&self) -> Vec<String> {
        self.model.params.iter().map(|p| p.name.clone()).collect()
    }

    /// Declared ranges `(lo, hi)` of the parameters.
    #[getter]
    fn param_bounds(&self) -> Vec<(f64, f64)> {
        self.model.params.iter().map(|p| (p.lo, p.hi)).collect()
    }

    /// The parameter values the model plays.
    #[getter]
    fn params(&self) -> Vec<f64> {
        self.params.clone()
    }

    /// The spec's start states (`start { … }`, missing variables from `init`).
    fn start_states(&self) -> PyResult<Vec<Vec<f64>>> {
        safespec_compiler::policy::start_states(&self.model).map_err(|e| PyValueError::new_err(format!("{}: {e}", self.file)))
    }

    /// Does a `unsafe` predicate hold in `state`?
    fn is_unsafe(&self, state: Vec<f64>) -> PyResult<bool> {
        self.holds(&self.unsafe_expr, &state)
    }

    /// Does a `goal` predicate hold in `state`? (False when the spec declares none.)
    fn is_goal(&self, state: Vec<f64>) -> PyResult<bool> {
        self.holds(&self.goal_expr, &state)
    }

    /// One step: `(next_state, reward, violation)` where `violation` names the first unsafe
    /// predicate that holds on the next state (`None` when it is safe).
    fn step(&self, state: Vec<f64>, action: Vec<f64>) -> PyResult<(Vec<f64>, f64, Option<String>)> {
        use safespec_compiler::sim::Simulator as _;
        let out = self.sim.step(&state, &action, &self.params).map_err(|e| PyValueError::new_err(format!("{}: {e}", self.file)))?;
        Ok((out.next, out.reward, out.violation))
    }

    /// Many steps at once without the GIL: `states` (n, n_states), `actions` (n, n_actions),
    /// `params` (p,) for every row or (n, p) per row (default: the model's). Returns
    /// `(next (n, n_states), reward (n,), unsafe (n,))`; an evaluation failure raises.
    #[pyo3(signature = (states, actions, params=None))]
    fn step_batch<'py>(&self, py: Python<'py>, states: Arg<'py>, actions: Arg<'py>, params: Option<Arg<'py>>) -> PyResult<Steps<'py>> {
        let (ds, da, dp) = (self.model.states.len(), self.action_bounds().len(), self.params.len());
        let (n, s) = rows(&states, ds, "states")?;
        let (m, a) = rows(&actions, da, "actions")?;
        if n != m {
            return Err(PyValueError::new_err(format!("{n} states but {m} actions")));
        }
        // (p,): one parameter vector for every row; (n, p): one per row.
        let (per_row, p): (bool, Vec<f64>) = match &params {
            None => (false, self.params.clone()),
            Some(arr) if arr.shape().len() == 1 => {
                if arr.shape() != [dp] {
                    return Err(PyValueError::new_err(format!("params must have {dp} values, got shape {:?}", arr.shape())));
                }
                (false, arr.as_array().iter().copied().collect())
            }
            Some(arr) => {
                let (k, v) = rows(arr, dp, "params")?;
                if k != n {
                    return Err(PyValueError::new_err(format!("{n} states but {k} parameter rows")));
                }
                (true, v)
            }
        };
        let out = py.detach(|| -> Result<RawSteps, String> {
            let mut next = Array2::<f64>::zeros((n, ds));
            let mut reward = vec![0.0; n];
            let mut unsafe_ = vec![false; n];
            let mut ws = self.sim.workspace();
            for (i, mut row) in next.rows_mut().into_iter().enumerate() {
                let st = s.get(i * ds..(i + 1) * ds).unwrap_or(&[]);
                let ac = a.get(i * da..(i + 1) * da).unwrap_or(&[]);
                let pr = if per_row { p.get(i * dp..(i + 1) * dp).unwrap_or(&[]) } else { &p };
                let r = self.sim.step_with(&mut ws, st, ac, pr).map_err(|e| format!("row {i}: {e}"))?;
                for (dst, v) in row.iter_mut().zip(ws.next()) {
                    *dst = *v;
                }
                if let Some(x) = reward.get_mut(i) {
                    *x = r.reward;
                }
                if let Some(x) = unsafe_.get_mut(i) {
                    *x = r.violation.is_some();
                }
            }
            Ok((next, reward, unsafe_))
        });
        let (next, reward, unsafe_) = out.map_err(|e| PyValueError::new_err(format!("{}: {e}", self.file)))?;
        Ok((next.into_pyarray(py), reward.into_pyarray(py), unsafe_.into_pyarray(py)))
    }

    fn __repr__(&self) -> String {
        format!("ContinuousModel({:?})", self.file)
    }
}
