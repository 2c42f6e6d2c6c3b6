//! The shield: an ensemble safety function over (current traversal, candidate configuration),
//! independent of any reward.
//!
//! A candidate `c` is **safe** when, for the spec's verdict rule over the plausible parameter
//! instances (mass, centre of mass, friction), holding `c` for `horizon` control periods stays
//! clear of every unsafe outcome under the scene's stricter limits ([`Strictness`]: fragile
//! clearance ≥ 5 mm, |pitch| ≤ 80 % of the flip limit, at least 20 % of the nominal progress in
//! every period). Only the first period is executed; the rest of the lookahead is foresight, so
//! that an approved step does not lead into a state where the same configuration fails at once
//! (with `horizon = 1` the shield saw the danger one period too late: measured, most unsafe
//! events then followed a decision with no safe candidate).
//! When no candidate is safe the declared backup configuration is executed anyway and the
//! decision is reported as a fallback — never silently as safe.
//!
//! The shield holds only the instances, the verdict rule, the backup and the horizon: nothing
//! of the reward or the Q-function, which is why one shield serves every reward weighting.

use crate::traverse::{RobotParams, Strictness, Traverse};
use rayon::prelude::*;
use safespec_compiler::ensemble;
use safespec_compiler::sim::SimError;
use safespec_lang::model::Verdict;

/// The ensemble shield.
#[derive(Debug, Clone, PartialEq)]
pub struct Shield {
    /// Plausible robot parameters (one lookahead each).
    pub instances: Vec<RobotParams>,
    /// How instance verdicts combine (`all` or `fraction >= s`).
    pub verdict: Verdict,
    /// Configuration executed when no candidate is safe.
    pub backup: usize,
    /// Periods the candidate is held in the lookahead (≥ 1).
    pub horizon: usize,
    /// Limits of the lookahead.
    pub strict: Strictness,
}

impl Shield {
    /// The lookahead plan for a candidate.
    pub fn plan(&self, candidate: usize) -> Vec<usize> {
        vec![candidate; self.horizon.max(1)]
    }

    /// Whether `candidate` is safe now (instances run in parallel; the answer does not depend
    /// on their order).
    pub fn is_safe(&self, t: &Traverse, candidate: usize) -> Result<bool, SimError> {
        let plan = self.plan(candidate);
        let verdicts: Result<Vec<bool>, SimError> =
            self.instances.par_iter().map(|r| t.lookahead(r, &plan, &self.strict).map(|v| v.is_none())).collect();
        let verdicts = verdicts?;
        let n_safe = verdicts.iter().filter(|&&s| s).count();
        Ok(!verdicts.is_empty() && ensemble::combine(self.verdict, n_safe, verdicts.len()))
    }

    /// Filter an ordered list of preferences: the first safe one, the candidates found unsafe
    /// on the way, and `true` when none was safe (then the backup is to be executed).
    pub fn choose(&self, t: &Traverse, preferences: &[usize]) -> Result<Choice, SimError> {
        let mut rejected = Vec::new();
        for &c in preferences {
            if self.is_safe(t, c)? {
                return Ok(Choice { config: c, rejected, fallback: false });
            }
            rejected.push(c);
        }
        Ok(Choice { config: self.backup, rejected, fallback: true })
    }
}

/// A shield decision.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Choice {
    /// The configuration to execute.
    pub config: usize,
    /// Candidates judged unsafe before it, in preference order.
    pub rejected: Vec<usize>,
    /// No candidate was safe: `config` is the backup, executed without the shield's approval.
    pub fallback: bool,
}
