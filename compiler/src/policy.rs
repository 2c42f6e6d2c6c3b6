//! The spec's parameterised policy compiled for evaluation: `u = expr(state, θ)`, clipped to the
//! action ranges; also the θ names and initial values, the closed-form objective if any, and the
//! spec's start states. Learning and policy search both run it.

use crate::expr::scalar::{Dual, Scalar};
use crate::expr::{Layout, Program, StateRef};
use safespec_lang::model::{Action, Expr, Model, ObjectiveKind, Policy};

/// Why a policy cannot be compiled or evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolicyError {
    /// The spec lacks what the policy needs.
    #[error("{0}")]
    Unsupported(String),
    /// Evaluating the policy failed.
    #[error("evaluation failed: {0}")]
    Eval(String),
}

/// At most this many policy parameters (the width of the dual numbers used for gradients).
pub const MAX_THETA: usize = 8;

/// One compiled action expression.
#[derive(Debug, Clone)]
pub struct ActionProgram {
    /// Index of the action variable.
    pub action: usize,
    /// The compiled expression.
    pub program: Program,
    /// The source expression (for interval evaluation).
    pub expr: Expr,
    /// Lower clip bound.
    pub lo: f64,
    /// Upper clip bound.
    pub hi: f64,
}

/// The compiled policy.
#[derive(Debug, Clone)]
pub struct PolicyPrograms {
    /// Input layout (state, next, action, param, θ) shared with the other programs.
    pub layout: Layout,
    /// θ names and initial values.
    pub theta: Vec<(String, f64)>,
    /// One program per continuous action.
    pub actions: Vec<ActionProgram>,
    /// The closed-form objective over θ, if the spec gives one.
    pub objective: Option<Program>,
    /// Scratch registers needed by any of the programs.
    pub scratch: usize,
}

fn compile_err(what: &str, e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Unsupported(format!("cannot compile the {what}: {e}"))
}

impl PolicyPrograms {
    /// Compile the policy and closed-form objective of `model`.
    pub fn new(model: &Model) -> Result<PolicyPrograms, PolicyError> {
        let Some(Policy::Expr { theta, actions, .. }) = &model.policy else {
            return Err(PolicyError::Unsupported("the spec declares no parameterised policy: add `policy { theta …; u = … }`".into()));
        };
        if theta.is_empty() || theta.len() > MAX_THETA {
            return Err(PolicyError::Unsupported(format!("the policy needs 1 to {MAX_THETA} θ parameters, it has {}", theta.len())));
        }
        let layout = Layout { states: model.states.len(), actions: model.actions.len(), params: model.params.len(), thetas: theta.len() };
        let mut out = Vec::new();
        for (i, e) in actions {
            let (lo, hi) = match model.actions.get(*i) {
                Some(Action::Var { lo, hi, .. }) => (*lo, *hi),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            let program = Program::compile(e, layout, StateRef::Current).map_err(|er| compile_err("policy", er))?;
            out.push(ActionProgram { action: *i, program, expr: e.clone(), lo, hi });
        }
        let objective = match model.objective.as_ref().map(|o| &o.kind) {
            Some(ObjectiveKind::Expr(e)) => {
                Some(Program::compile(e, layout, StateRef::Current).map_err(|er| compile_err("objective", er))?)
            }
            _ => None,
        };
        let scratch = out
            .iter()
            .map(|a| a.program.scratch_len())
            .chain(objective.iter().map(Program::scratch_len))
            .max()
            .unwrap_or(0)
            .max(layout.len());
        Ok(PolicyPrograms { layout, theta: theta.clone(), actions: out, objective, scratch })
    }

    /// The (clipped) action in `state` and its Jacobian `∂a_i/∂θ_k` (dual numbers through the
    /// policy; zero rows where the action is clipped). Needs `θ.len() ≤ MAX_THETA`.
    pub fn action_jacobian(&self, state: &[f64], theta: &[f64]) -> Result<(Vec<f64>, Vec<Vec<f64>>), PolicyError> {
        type D = Dual<MAX_THETA>;
        let l = self.layout;
        let n = theta.len();
        let mut inp = vec![D::constant(0.0); l.len()];
        for (k, v) in state.iter().enumerate() {
            if let Some(slot) = inp.get_mut(l.state(k)) {
                *slot = D::constant(*v);
            }
        }
        for (k, t) in theta.iter().enumerate() {
            if let Some(slot) = inp.get_mut(l.theta(k)) {
                *slot = D::variable(*t, k);
            }
        }
        let mut regs = vec![D::constant(0.0); self.scratch];
        let mut a = vec![0.0; l.actions];
        let mut jac = vec![vec![0.0; n]; l.actions];
        for p in &self.actions {
            let u = p.program.eval(&inp, &mut regs).map_err(|e| PolicyError::Eval(e.to_string()))?;
            let v = u.value();
            let clipped = v < p.lo || v > p.hi;
            if let (Some(slot), Some(row)) = (a.get_mut(p.action), jac.get_mut(p.action)) {
                *slot = v.clamp(p.lo, p.hi);
                if !clipped {
                    for (r, d) in row.iter_mut().zip(u.d.iter()) {
                        *r = *d;
                    }
                }
            }
        }
        Ok((a, jac))
    }

    /// The program inputs for `state` and `theta` (other slots zero).
    fn inputs(&self, state: &[f64], theta: &[f64]) -> Vec<f64> {
        let l = self.layout;
        let mut inp = vec![0.0; l.len()];
        for (k, v) in state.iter().enumerate() {
            if let Some(slot) = inp.get_mut(l.state(k)) {
                *slot = *v;
            }
        }
        for (k, t) in theta.iter().enumerate() {
            if let Some(slot) = inp.get_mut(l.theta(k)) {
                *slot = *t;
            }
        }
        inp
    }

    /// The unclipped mean of one action expression in `state`.
    pub fn action_mean(&self, p: &ActionProgram, state: &[f64], theta: &[f64]) -> Result<f64, PolicyError> {
        let inp = self.inputs(state, theta);
        let mut regs = vec![0.0; self.scratch];
        p.program.eval(&inp, &mut regs).map_err(|e| PolicyError::Eval(e.to_string()))
    }

    /// The (clipped) action the policy takes in `state`.
    pub fn action_at(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, PolicyError> {
        let inp = self.inputs(state, theta);
        let mut regs = vec![0.0; self.scratch];
        let mut a = vec![0.0; self.layout.actions];
        for p in &self.actions {
            let u = p.program.eval(&inp, &mut regs).map_err(|e| PolicyError::Eval(e.to_string()))?.clamp(p.lo, p.hi);
            if let Some(slot) = a.get_mut(p.action) {
                *slot = u;
            }
        }
        Ok(a)
    }
}

/// The start states of the spec (`start { … }`, missing variables from `init`).
pub fn start_states(model: &Model) -> Result<Vec<Vec<f64>>, PolicyError> {
    let base: Vec<Option<f64>> = model.states.iter().map(|s| s.init.and_then(|v| v.as_f64())).collect();
    let mut out = Vec::new();
    let lists: Vec<Vec<(usize, f64)>> = if model.starts.is_empty() { vec![Vec::new()] } else { model.starts.clone() };
    for l in lists {
        let mut s = base.clone();
        for (i, v) in l {
            if let Some(slot) = s.get_mut(i) {
                *slot = Some(v);
            }
        }
        let full: Option<Vec<f64>> = s.into_iter().collect();
        out.push(full.ok_or_else(|| {
            PolicyError::Unsupported("a start state leaves a variable without a value: add `init` or list it in `start { … }`".into())
        })?);
    }
    Ok(out)
}
