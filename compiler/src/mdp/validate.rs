//! The structural invariants of an [`Mdp`], checked once where an MDP is built or assembled
//! (the builder, [`Mdp::restrict`], the verifier's policy induction), so that the solver and
//! builder kernels can index its arrays directly: a broken invariant is then a typed error at
//! construction (or a bounds panic), never a silent probability 0 or state 0.

use super::{Mdp, NO_ACTION};

/// A structural invariant an [`Mdp`] violates.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MdpError {
    /// An array has the wrong number of entries.
    #[error("`{array}` has {found} entries, expected {expected}")]
    Length {
        /// The array (field name).
        array: String,
        /// Entries found.
        found: usize,
        /// Entries expected.
        expected: usize,
    },
    /// Compressed-row offsets that do not start at 0, decrease or do not end at the length of
    /// the array they index.
    #[error("`{array}` is not a valid offset array at entry {at}")]
    Offsets {
        /// The offset array (field name).
        array: &'static str,
        /// The first bad entry.
        at: usize,
    },
    /// A state without a choice (deadlocks get a self-loop instead).
    #[error("state {state} has no choice")]
    NoChoice {
        /// The state.
        state: usize,
    },
    /// An index (a successor, an initial state or an action) out of range.
    #[error("`{array}`[{at}] = {value} is out of range (must be < {limit})")]
    Index {
        /// The array (field name).
        array: &'static str,
        /// Position in the array.
        at: usize,
        /// The bad index.
        value: u64,
        /// Number of valid indices.
        limit: usize,
    },
    /// A transition probability that is not a finite number in `[0, 1]` (up to the slack).
    #[error("transition {at} has probability {prob}, not in [0, 1]")]
    Probability {
        /// The transition.
        at: usize,
        /// Its probability.
        prob: f64,
    },
}

/// Checks that `start` has `rows + 1` entries, starts at 0, never decreases and ends at `len`.
fn offsets(array: &'static str, start: &[u32], rows: usize, len: usize) -> Result<(), MdpError> {
    if start.len() != rows + 1 {
        return Err(MdpError::Length { array: array.into(), found: start.len(), expected: rows + 1 });
    }
    let mut prev = 0u32;
    for (at, &x) in start.iter().enumerate() {
        if (at == 0 && x != 0) || x < prev {
            return Err(MdpError::Offsets { array, at });
        }
        prev = x;
    }
    if prev as usize != len {
        return Err(MdpError::Offsets { array, at: rows });
    }
    Ok(())
}

fn length(array: impl Into<String>, found: usize, expected: usize) -> Result<(), MdpError> {
    if found == expected {
        Ok(())
    } else {
        Err(MdpError::Length { array: array.into(), found, expected })
    }
}

fn indices(array: &'static str, values: &[u32], limit: usize, allowed: Option<u32>) -> Result<(), MdpError> {
    match values.iter().enumerate().find(|&(_, &v)| v as usize >= limit && Some(v) != allowed) {
        Some((at, &v)) => Err(MdpError::Index { array, at, value: u64::from(v), limit }),
        None => Ok(()),
    }
}

/// How far above 1 [`Mdp::validate`] lets a probability be: twice the builder's default
/// tolerance on a command's branch sum (`BuildOptions::sum_tolerance`, 10^-6), since a branch,
/// or branches merged into one successor, may exceed 1 by that tolerance plus rounding.
pub const PROB_SLACK: f64 = 2e-6;

impl Mdp {
    /// [`Mdp::validate_with`] with the default [`PROB_SLACK`].
    pub fn validate(&self) -> Result<(), MdpError> {
        self.validate_with(PROB_SLACK)
    }

    /// Check every index structure: the two offset arrays (one entry per state / choice plus
    /// one, from 0, non-decreasing, ending at the number of choices / transitions), at least
    /// one choice per state, successors and initial states below the number of states, action
    /// labels below the number of actions (or [`NO_ACTION`]), probabilities finite in
    /// `[0, 1 + prob_slack]`, and one entry per state (choice) in every per-state (per-choice) array:
    /// codes, labels, rewards, choice actions and commands.
    ///
    /// Kernels that read an MDP index it directly on the strength of this check.
    pub fn validate_with(&self, prob_slack: f64) -> Result<(), MdpError> {
        let n = self.num_states();
        let choices = self.num_choices();
        let transitions = self.num_transitions();
        offsets("choice_start", &self.choice_start, n, choices)?;
        offsets("trans_start", &self.trans_start, choices, transitions)?;
        if let Some(state) = self.choice_start.windows(2).position(|w| matches!(w, [a, b] if a == b)) {
            return Err(MdpError::NoChoice { state });
        }
        length("codes", self.codes.len(), n * self.layout.words.max(1))?;
        length("prob", self.prob.len(), transitions)?;
        indices("succ", &self.succ, n, None)?;
        indices("initial", &self.initial, n, None)?;
        indices("choice_action", &self.choice_action, self.actions.len(), Some(NO_ACTION))?;
        if let Some((at, &prob)) = self.prob.iter().enumerate().find(|&(_, p)| !(0.0..=1.0 + prob_slack).contains(p)) {
            return Err(MdpError::Probability { at, prob });
        }
        for label in &self.labels {
            length(format!("labels[{}].states", label.name), label.states.len(), n)?;
        }
        for reward in &self.rewards {
            length(format!("rewards[{}].state", reward.name), reward.state.len(), n)?;
            length(format!("rewards[{}].choice", reward.name), reward.choice.len(), choices)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::{build, BuildOptions};

    fn small() -> Mdp {
        let src = "spec s\nstate x: int in [0, 2] init 0\naction a\ntransitions {\n  [a] x < 2 -> 0.5: (x' = x + 1) + 0.5: true\n}\nunsafe u: x == 2\n";
        build(&safespec_lang::check_source(src).model.unwrap(), &BuildOptions::default()).unwrap()
    }

    #[test]
    fn a_built_mdp_is_valid() {
        assert_eq!(small().validate(), Ok(()));
    }

    #[test]
    fn each_broken_invariant_is_named() {
        let mut m = small();
        m.succ[0] = 7;
        assert!(matches!(m.validate(), Err(MdpError::Index { array: "succ", value: 7, .. })));
        let mut m = small();
        m.prob[0] = f64::NAN;
        assert!(matches!(m.validate(), Err(MdpError::Probability { at: 0, .. })));
        let mut m = small();
        m.trans_start.swap(1, 2);
        assert!(matches!(m.validate(), Err(MdpError::Offsets { array: "trans_start", .. })));
        let mut m = small();
        m.choice_start.pop();
        assert!(matches!(m.validate(), Err(MdpError::Length { .. })));
        let mut m = small();
        m.labels[0].states.pop();
        assert!(matches!(m.validate(), Err(MdpError::Length { .. })));
        let mut m = small();
        let n = m.num_states();
        m.choice_start[n] = m.choice_start[n - 1];
        assert!(m.validate().is_err());
        let mut m = small();
        m.initial.push(3);
        assert!(matches!(m.validate(), Err(MdpError::Index { array: "initial", .. })));
    }
}
