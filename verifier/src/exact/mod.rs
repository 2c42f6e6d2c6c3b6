//! Exact solution with rational arithmetic: `verify --exact`, and the fallback that closes the
//! components where the floating-point bounds stall.
//!
//! Method, for `Pmax` / `Pmin` of `stay U target` (and `F target`):
//! 1. graph pre-computation ([`crate::graph`]): the states with value 0 and 1 are decided by
//!    the support of the transitions alone, which is exact by nature; for `Pmax` the maximal
//!    end components of the rest are collapsed, so no end component is left among the
//!    undecided states and every policy's chain leaves them almost surely;
//! 2. policy iteration: each policy's equations are solved exactly ([`linear`]: sparse state
//!    elimination in Markowitz order), then every state switches to a choice that is strictly
//!    better *in exact arithmetic* (a float pre-filter with a proven error margin skips the
//!    choices that are clearly worse); when no choice is strictly better the policy's value is
//!    the unique fixpoint of the Bellman equations, i.e. the optimum. The first policy comes
//!    from a bounded number of float value-iteration sweeps (or, in the fallback, from the
//!    float solver), so few rounds are needed.
//!
//! Probabilities are read as the fractions they were written as ([`rational`]). All limits
//! ([`ExactOptions`]) are counts, never wall-clock time: the number of undecided states, a
//! budget of bit operations for the rational arithmetic, and the number of policy-iteration
//! rounds. Past a limit the exact mode refuses with an [`ExactError`] (the fallback then
//! leaves the float bounds as they were), so it never hangs and never guesses.

pub mod fast;
pub mod linear;
pub mod rational;
pub mod reach;

pub use rational::{show, Rational, Round};
pub use reach::{bounded_reach, reach, ExactSolution, Fallback, FallbackResult};

use crate::graph::Preds;
use crate::solve::{Method, Quantity, Reach, Status};
use safespec_compiler::mdp::{Mdp, Objective, OptDir, Relation};

/// Limits of one exact solve. All are counts, so results are deterministic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExactOptions {
    /// Largest number of undecided states (after graph pre-computation and end-component
    /// collapse) solved exactly. Default 100 000.
    pub max_states: usize,
    /// Budget of the rational arithmetic, in bit operations (the sizes of the operands of
    /// every multiplication and addition, summed). Default 2·10^11, tens of seconds at most.
    pub max_work: u64,
    /// Largest number of policy-iteration rounds. Default 1000.
    pub max_iterations: usize,
    /// Float value-iteration sweeps that pick the first policy (fewer on large models: at most
    /// 10^8 transition visits). Default 500.
    pub hint_sweeps: u64,
}

impl Default for ExactOptions {
    fn default() -> Self {
        ExactOptions { max_states: 100_000, max_work: 200_000_000_000, max_iterations: 1000, hint_sweeps: 500 }
    }
}

impl ExactOptions {
    /// The smaller limits of the automatic fallback inside the float solver: it must cost
    /// at most about a second where it does not succeed.
    pub fn fallback() -> Self {
        ExactOptions { max_states: 2_000, max_work: 200_000_000, max_iterations: 200, hint_sweeps: 0 }
    }
}

/// Why an exact solve was refused or stopped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExactError {
    /// Too many undecided states for the exact mode.
    #[error("{states} states are left undecided after graph pre-computation, more than the exact mode's limit of {limit}")]
    TooLarge {
        /// Undecided states (collapsed end components count once).
        states: usize,
        /// The limit ([`ExactOptions::max_states`]).
        limit: usize,
    },
    /// A choice whose probabilities, read as fractions, do not sum to 1.
    #[error("the probabilities of choice {choice} of state {state}, read as fractions, sum to {sum}, not 1 (a probability that is not a ratio of integers, such as a square root?)")]
    NotRational {
        /// The state (index in the explicit MDP).
        state: usize,
        /// The choice's number within the state (0-based).
        choice: usize,
        /// The sum, as a fraction.
        sum: String,
    },
    /// The rational arithmetic ran out of its budget (the fractions grew too long).
    #[error("the rational arithmetic exceeded its budget of {limit} bit operations (the fractions grow too long for this model)")]
    Budget {
        /// The budget ([`ExactOptions::max_work`]).
        limit: u64,
    },
    /// Policy iteration did not settle within its round limit.
    #[error("policy iteration did not settle within {limit} rounds")]
    Iterations {
        /// The limit ([`ExactOptions::max_iterations`]).
        limit: usize,
    },
    /// A policy's chain returns to a state with probability 1 (never leaves the undecided
    /// states): an internal error, since end components are removed first.
    #[error("internal error: a policy's chain never leaves the undecided states")]
    Singular,
    /// A broken invariant (never the model's fault).
    #[error("internal error: {0}")]
    Internal(String),
}

/// The work budget of one exact solve, in bit operations.
#[derive(Debug, Clone)]
pub struct Budget {
    left: u64,
    limit: u64,
}

impl Budget {
    /// A budget of `limit` bit operations.
    pub fn new(limit: u64) -> Self {
        Budget { left: limit, limit }
    }

    /// Spend `work`; an error once the budget is exhausted.
    pub fn charge(&mut self, work: u64) -> Result<(), ExactError> {
        match self.left.checked_sub(work) {
            Some(left) => {
                self.left = left;
                Ok(())
            }
            None => {
                self.left = 0;
                Err(ExactError::Budget { limit: self.limit })
            }
        }
    }

    /// Work spent so far.
    pub fn spent(&self) -> u64 {
        self.limit - self.left
    }
}

/// Solve a lowered objective exactly: reachability (unbounded or step-bounded); `None` for
/// expected rewards, which the exact mode does not cover yet.
pub fn solve_objective(
    mdp: &Mdp,
    preds: &Preds,
    opt: OptDir,
    objective: &Objective,
    opts: &ExactOptions,
) -> Option<Result<ExactSolution, ExactError>> {
    match objective {
        Objective::Reach { stay, target, steps } => {
            let q = Reach { stay: stay.as_deref(), target, opt };
            Some(match steps {
                Some(k) => bounded_reach(mdp, &q, *k, opts),
                None => reach(mdp, preds, &q, opts),
            })
        }
        Objective::Reward { .. } => None,
    }
}

/// Decide `value REL bound` exactly, the bound read as the fraction it was written as
/// ([`rational::simplest_f64`]: `0.7` is `7/10`).
pub fn decide(value: &Rational, rel: Relation, bound: f64) -> bool {
    let Some(b) = rational::simplest_f64(bound) else { return false };
    match rel {
        Relation::Lt => *value < b,
        Relation::Le => *value <= b,
        Relation::Gt => *value > b,
        Relation::Ge => *value >= b,
        Relation::Eq => *value == b,
    }
}

/// A rational as doubles: `(nearest, largest at or below, smallest at or above)`.
pub fn to_floats(q: &Rational) -> (f64, f64, f64) {
    (rational::to_f64(q, Round::Nearest), rational::to_f64(q, Round::Down), rational::to_f64(q, Round::Up))
}

/// An exact value as the reported [`Quantity`]: status exact, decided by rational arithmetic,
/// `value` the nearest double and `lower` / `upper` the doubles on either side (equal to it
/// when the fraction is a double), so the bounds contain the fraction.
pub fn quantity(q: &Rational) -> Quantity {
    let (value, lower, upper) = to_floats(q);
    Quantity { status: Status::Exact, value: Some(value), lower, upper, method: Method::Rational }
}
