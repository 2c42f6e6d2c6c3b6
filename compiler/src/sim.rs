//! The simulator interface shared by expression dynamics and physics scenes: one step from a
//! (state, action, parameter instance) to an [`Outcome`]. Ensembles, perturbation sampling,
//! learning and policy search only ever talk to this trait.

use thiserror::Error;

/// The result of simulating one step (or one episode, for physics scenes).
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The next state, one value per state variable.
    pub next: Vec<f64>,
    /// The reward of the step.
    pub reward: f64,
    /// `Some(name)` when the outcome is unsafe: the violated predicate or the scene's reason.
    pub violation: Option<String>,
    /// A signed safety margin where one is defined: ≥ 0 when safe, < 0 when unsafe.
    pub margin: Option<f64>,
}

impl Outcome {
    /// True when no unsafe predicate holds.
    pub fn is_safe(&self) -> bool {
        self.violation.is_none()
    }
}

/// Why a simulation step failed (as opposed to ending unsafe, which is an [`Outcome`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A vector has the wrong length.
    #[error("{what} has {got} values but the model has {want}")]
    Dimension {
        /// Which input.
        what: &'static str,
        /// Expected length.
        want: usize,
        /// Given length.
        got: usize,
    },
    /// An expression could not be evaluated (division by zero, NaN, …).
    #[error("evaluation failed: {0}")]
    Eval(String),
    /// The physics engine failed or produced a non-finite state.
    #[error("physics simulation failed: {0}")]
    Physics(String),
}

/// A (possibly cautious) simulator of the system.
pub trait Simulator: Send + Sync {
    /// Names of the state variables, in model order.
    fn state_names(&self) -> &[String];
    /// Names of the (continuous) action variables, in model order.
    fn action_names(&self) -> &[String];
    /// Names of the unknown parameters, in model order.
    fn param_names(&self) -> &[String];
    /// Simulate one step from `state` under `action` with parameter values `params`.
    fn step(&self, state: &[f64], action: &[f64], params: &[f64]) -> Result<Outcome, SimError>;
}
