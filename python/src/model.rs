//! `DiscreteModel`: the explicit MDP of a discrete spec, for stepping an environment.

use crate::errors::{pipeline_error, read_spec, spec_error};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use safespec_compiler::mdp::Mdp;

/// The `(successor, probability)` pairs of one choice.
type Transitions = Vec<(u32, f64)>;

/// The explicit MDP of a discrete spec, built by the pipeline exactly as `safespec verify`
/// builds it (true parameters, the declared initial states, `unsafe` and `goal` labels).
#[pyclass(module = "safespec._native", frozen)]
pub struct DiscreteModel {
    mdp: Mdp,
    unsafe_states: Vec<bool>,
    goal_states: Vec<bool>,
    file: String,
}

impl DiscreteModel {
    fn state(&self, s: usize) -> PyResult<usize> {
        if s < self.mdp.num_states() {
            Ok(s)
        } else {
            Err(PyIndexError::new_err(format!("state index {s} out of range ({} states)", self.mdp.num_states())))
        }
    }

    fn label(mdp: &Mdp, name: &str) -> Vec<bool> {
        mdp.labels.iter().find(|l| l.name == name).map_or_else(|| vec![false; mdp.num_states()], |l| l.states.clone())
    }
}

#[pymethods]
impl DiscreteModel {
    /// Check the spec at `path` and build its explicit MDP. Raises `SpecError` for a spec with
    /// errors (its first error's code and place), a continuous spec or a failed build.
    #[staticmethod]
    fn load(py: Python<'_>, path: &str) -> PyResult<DiscreteModel> {
        let source = read_spec(py, path)?;
        let checked = safespec_lang::check_source(&source);
        if checked.has_errors() || checked.model.is_none() {
            return Err(spec_error(py, path, &source, &checked.diagnostics));
        }
        let spec = safespec_pipeline::Spec::from_source(path, source).map_err(|e| pipeline_error(py, path, &e))?;
        if spec.model.kind != safespec_lang::model::ModelKind::Discrete {
            return Err(PyValueError::new_err(format!("{path}: DiscreteModel needs a discrete spec")));
        }
        let mdp = py.detach(|| safespec_pipeline::discrete::build_mdp(&spec)).map_err(|e| pipeline_error(py, path, &e))?;
        let unsafe_states = DiscreteModel::label(&mdp, "unsafe");
        let goal_states = DiscreteModel::label(&mdp, "goal");
        Ok(DiscreteModel { mdp, unsafe_states, goal_states, file: path.to_string() })
    }

    /// The spec file.
    #[getter]
    fn file(&self) -> &str {
        &self.file
    }

    /// Number of reachable states.
    #[getter]
    fn num_states(&self) -> usize {
        self.mdp.num_states()
    }

    /// Action labels, in the order the environment's actions use.
    #[getter]
    fn action_labels(&self) -> Vec<String> {
        self.mdp.actions.clone()
    }

    /// State variable names, in the order of a state vector.
    #[getter]
    fn state_names(&self) -> Vec<String> {
        self.mdp.layout.vars.iter().map(|v| v.name.clone()).collect()
    }

    /// Declared ranges `(lo, hi)` of the state variables (booleans 0..1, enums 0..n-1).
    #[getter]
    fn state_bounds(&self) -> Vec<(i64, i64)> {
        self.mdp
            .layout
            .vars
            .iter()
            .map(|v| (v.lo, v.lo.saturating_add(i64::try_from(v.size).unwrap_or(i64::MAX)).saturating_sub(1)))
            .collect()
    }

    /// Indices of the initial states.
    #[getter]
    fn initial_states(&self) -> Vec<u32> {
        self.mdp.initial.clone()
    }

    /// The variable values of state `s`.
    fn values(&self, s: usize) -> PyResult<Vec<i64>> {
        Ok(self.mdp.layout.decode(self.mdp.code(self.state(s)?)))
    }

    /// The index of the reachable state with these values, or `None`.
    fn index_of(&self, values: Vec<i64>) -> Option<usize> {
        let code = self.mdp.layout.encode(&values)?;
        (0..self.mdp.num_states()).find(|s| self.mdp.code(*s) == code.as_slice())
    }

    /// Is state `s` unsafe (the spec's `unsafe` predicates)?
    fn is_unsafe(&self, s: usize) -> PyResult<bool> {
        Ok(self.unsafe_states.get(self.state(s)?).copied().unwrap_or(false))
    }

    /// Is state `s` a goal state?
    fn is_goal(&self, s: usize) -> PyResult<bool> {
        Ok(self.goal_states.get(self.state(s)?).copied().unwrap_or(false))
    }

    /// Indices (into `action_labels`) of the actions enabled in state `s`, sorted.
    fn enabled_actions(&self, s: usize) -> PyResult<Vec<u32>> {
        let mut out: Vec<u32> = self
            .mdp
            .choices(self.state(s)?)
            .filter_map(|c| self.mdp.choice_action.get(c).copied())
            .filter(|a| (*a as usize) < self.mdp.actions.len())
            .collect();
        out.sort_unstable();
        out.dedup();
        Ok(out)
    }

    /// The successors of taking `action` (an index into `action_labels`, or `None` for an
    /// unlabelled command) in state `s`: one list of `(successor, probability)` per enabled
    /// choice with that label (several when commands overlap: the environment takes the first),
    /// empty when the action is not enabled.
    #[pyo3(signature = (s, action))]
    fn successors(&self, s: usize, action: Option<u32>) -> PyResult<Vec<Transitions>> {
        let want = action.unwrap_or(safespec_compiler::mdp::NO_ACTION);
        let mut out = Vec::new();
        for c in self.mdp.choices(self.state(s)?) {
            if self.mdp.choice_action.get(c) != Some(&want) {
                continue;
            }
            let row = self.mdp.transitions(c).filter_map(|t| Some((*self.mdp.succ.get(t)?, *self.mdp.prob.get(t)?))).collect();
            out.push(row);
        }
        Ok(out)
    }

    /// Every choice of state `s` as `(action index or None, [(successor, probability)])`.
    fn choices(&self, s: usize) -> PyResult<Vec<(Option<u32>, Transitions)>> {
        let mut out = Vec::new();
        for c in self.mdp.choices(self.state(s)?) {
            let a = self.mdp.choice_action.get(c).copied().filter(|a| (*a as usize) < self.mdp.actions.len());
            let row = self.mdp.transitions(c).filter_map(|t| Some((*self.mdp.succ.get(t)?, *self.mdp.prob.get(t)?))).collect();
            out.push((a, row));
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("DiscreteModel({:?}, states={})", self.file, self.mdp.num_states())
    }
}
