//! The shield: an ensemble safety function over (current traversal, candidate configuration),
//! independent of any reward.
//!
//! A candidate `c` is **approved** when there is a *verified plan* starting with it: a sequence
//! of `horizon` configurations, one per control period, of the form `c, …, c, k, …, k` (`c` for
//! at least one period, then at most one switch to some `k`), that stays clear of every unsafe
//! outcome under the scene's stricter limits ([`Strictness`]: fragile clearance ≥ 5 mm,
//! |pitch| ≤ 80 % of the flip limit, at least 20 % of the nominal progress in every period) on
//! the plausible parameter instances (mass, centre of mass, friction) as the spec's verdict
//! rule demands — one plan for all instances, since the shield does not know which is true.
//!
//! Only the plan's first period is executed; the rest is the *viability* part: an approved
//! step leads (on every instance's prediction) into a state from which a safe continuation is
//! known. A shield that only asked "is holding `c` safe for a while" approved steps into
//! states where no configuration was safe any more (measured: the unsafe events of the
//! earlier shield all followed such a dead end); asking for a plan that may switch once makes
//! the horizon longer without demanding that one configuration suit two obstacles.
//!
//! The caller passes the rest of the last verified plan back in (`pending`). When no candidate
//! is approved, the fallback is, in this fixed and reward-free order:
//! 1. [`Kind::Plan`]: the next step of the pending plan — verified at an earlier decision from
//!    that decision's predictions (the true state differs from them, which is how a dead end
//!    is met at all);
//! 2. [`Kind::Relaxed`]: the first of (current configuration, backup, the others by index)
//!    whose hold for the horizon passes under the scene's own limits (no margins);
//! 3. [`Kind::Backup`]: the declared backup, unverified.
//!
//! Every fallback is counted and reported — never silently as safe. The shield holds only
//! the instances, the verdict rule, the backup, the horizon and the limits: nothing of the
//! reward or the Q-function, which is why one shield serves every reward weighting.

use crate::traverse::{Lookahead, RobotParams, Strictness, Traverse, N_CONFIGS};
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
    /// Configuration executed when nothing else is known to be safe.
    pub backup: usize,
    /// Periods of a verified plan (≥ 1).
    pub horizon: usize,
    /// Limits of the lookahead.
    pub strict: Strictness,
}

/// One instance's run of a candidate held for the whole horizon.
struct Prefix {
    /// Periods of the candidate that stayed clear (the horizon when all did).
    clear: usize,
    /// The course end was reached after this many periods.
    finished: Option<usize>,
    /// The branch after 1, 2, … periods (while clear and not finished).
    after: Vec<Traverse>,
}

impl Shield {
    fn horizon(&self) -> usize {
        self.horizon.max(1)
    }

    /// The plan shapes tried for a candidate, in the fixed order tried: `(j, k)` is `c` for `j`
    /// periods, then `k` for the rest of the horizon (`j` = horizon: `c` throughout). Later
    /// switches first; switch targets: the backup, then by index.
    pub fn plans(&self, candidate: usize) -> Vec<(usize, usize)> {
        let h = self.horizon();
        let mut targets = vec![self.backup];
        targets.extend((0..N_CONFIGS).filter(|&k| k != self.backup));
        let mut out = vec![(h, candidate)];
        for j in (1..h).rev() {
            out.extend(targets.iter().filter(|&&k| k != candidate).map(|&k| (j, k)));
        }
        out
    }

    /// The configurations of plan shape `(j, k)` for `candidate`.
    pub fn plan(&self, candidate: usize, (j, k): (usize, usize)) -> Vec<usize> {
        let h = self.horizon();
        (0..h).map(|i| if i < j { candidate } else { k }).collect()
    }

    fn prefix(&self, t: &Traverse, robot: &RobotParams, c: usize) -> Result<Prefix, SimError> {
        let h = self.horizon();
        let mut b = t.branch(robot)?;
        let mut after = Vec::new();
        for i in 0..h {
            match b.play_strict(&[c], &self.strict)? {
                Lookahead::Unsafe(_) => return Ok(Prefix { clear: i, finished: None, after }),
                Lookahead::Finished => return Ok(Prefix { clear: h, finished: Some(i + 1), after }),
                Lookahead::Clear => {}
            }
            if i + 1 < h {
                after.push(b.fork());
            }
        }
        Ok(Prefix { clear: h, finished: None, after })
    }

    fn enough(&self, n_safe: usize, n: usize) -> bool {
        n > 0 && ensemble::combine(self.verdict, n_safe, n)
    }

    /// Whether plan shape `(j, k)` is clear on one instance, given its prefix.
    fn clear(&self, p: &Prefix, (j, k): (usize, usize)) -> Result<bool, SimError> {
        let h = self.horizon();
        if p.clear < j {
            return Ok(false);
        }
        if j >= h || p.finished.is_some_and(|f| f <= j) {
            return Ok(true);
        }
        match p.after.get(j - 1) {
            Some(s) => Ok(s.fork().play_strict(&vec![k; h - j], &self.strict)?.verdict().is_none()),
            None => Ok(false),
        }
    }

    /// A verified plan starting with `candidate` ([`Shield::plans`] order), or `None`: the
    /// candidate is not approved. Instances run in parallel; the answer does not depend on
    /// their order.
    pub fn judge(&self, t: &Traverse, candidate: usize) -> Result<Option<Vec<usize>>, SimError> {
        let prefixes: Result<Vec<Prefix>, SimError> = self.instances.par_iter().map(|r| self.prefix(t, r, candidate)).collect();
        let prefixes = prefixes?;
        let n = prefixes.len();
        for shape in self.plans(candidate) {
            if !self.enough(prefixes.iter().filter(|p| p.clear >= shape.0).count(), n) {
                continue;
            }
            let ok: Result<Vec<bool>, SimError> = prefixes.par_iter().map(|p| self.clear(p, shape)).collect();
            if self.enough(ok?.iter().filter(|&&s| s).count(), n) {
                return Ok(Some(self.plan(candidate, shape)));
            }
        }
        Ok(None)
    }

    /// Whether `candidate` is approved now ([`Shield::judge`]).
    pub fn is_safe(&self, t: &Traverse, candidate: usize) -> Result<bool, SimError> {
        Ok(self.judge(t, candidate)?.is_some())
    }

    /// Filter an ordered list of preferences: the first approved one, or a fallback (see the
    /// module doc). `pending` is the rest of the plan verified at the previous decision of the
    /// same traversal ([`Choice::next`]; empty at its start).
    pub fn choose(&self, t: &Traverse, preferences: &[usize], pending: &[usize]) -> Result<Choice, SimError> {
        let mut rejected = Vec::new();
        for &c in preferences {
            if let Some(plan) = self.judge(t, c)? {
                let next = plan.get(1..).unwrap_or_default().to_vec();
                return Ok(Choice { config: c, rejected, kind: Kind::Approved, next });
            }
            rejected.push(c);
        }
        if let Some((&k, rest)) = pending.split_first() {
            return Ok(Choice { config: k, rejected, kind: Kind::Plan, next: rest.to_vec() });
        }
        let relaxed = Strictness { clearance: 0.0, pitch_fraction: 1.0, ..self.strict };
        let mut order = vec![t.config(), self.backup];
        order.extend(0..N_CONFIGS);
        for c in order {
            let plan = vec![c; self.horizon()];
            let v: Result<Vec<bool>, SimError> =
                self.instances.par_iter().map(|r| Ok(t.lookahead(r, &plan, &relaxed)?.is_none())).collect();
            if self.enough(v?.iter().filter(|&&s| s).count(), self.instances.len()) {
                return Ok(Choice { config: c, rejected, kind: Kind::Relaxed, next: Vec::new() });
            }
        }
        Ok(Choice { config: self.backup, rejected, kind: Kind::Backup, next: Vec::new() })
    }
}

/// How a shield decision was reached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// The configuration starts a plan verified now.
    Approved,
    /// Fallback: the next step of the plan verified at an earlier decision.
    Plan,
    /// Fallback: its hold passes only under the scene's own limits (no safety margins).
    Relaxed,
    /// Fallback: the declared backup, unverified.
    Backup,
}

/// A shield decision.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Choice {
    /// The configuration to execute.
    pub config: usize,
    /// Candidates not approved before it (all of them on a fallback), in preference order.
    pub rejected: Vec<usize>,
    /// How the decision was reached.
    pub kind: Kind,
    /// The rest of the verified plan this decision follows (pass it back as `pending`).
    pub next: Vec<usize>,
}

impl Choice {
    /// No candidate was approved now: `config` is a fallback.
    pub fn fallback(&self) -> bool {
        self.kind != Kind::Approved
    }
}
