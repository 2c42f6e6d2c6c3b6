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
//! 2. [`Kind::Backup`]: the declared backup, unverified.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traverse::{Course, TraverseParams};

    fn shield(horizon: usize) -> Shield {
        let heavy = |mass| RobotParams { mass, ..RobotParams::default() };
        Shield { instances: vec![heavy(18.0), heavy(22.0)], verdict: Verdict::All, backup: 2, horizon, strict: Strictness::default() }
    }

    /// The reference: some plan `c` for `j ≥ 1` periods, then `k`, clear on every instance,
    /// each plan run by a fresh [`Traverse::lookahead`].
    fn brute(s: &Shield, t: &Traverse, c: usize) -> bool {
        let h = s.horizon;
        (1..=h).any(|j| {
            (0..N_CONFIGS).any(|k| {
                let plan: Vec<usize> = (0..h).map(|i| if i < j { c } else { k }).collect();
                s.instances.iter().all(|r| t.lookahead(r, &plan, &s.strict).unwrap().is_none())
            })
        })
    }

    #[test]
    fn a_step_into_a_dead_end_is_rejected_and_judgements_match_brute_force() {
        // A 0.6 m wall that no configuration climbs: driving at it, there is a period that is
        // itself clear (a one-period shield approves it) after which every configuration is
        // blocked on some instance; the viability-aware shield rejects it.
        let p = TraverseParams { course: Course { only: 1, step_up: 0.6, ..Course::default() }, ..TraverseParams::default() };
        let mut t = Traverse::new(&p, 0).unwrap();
        let (one, two) = (shield(1), shield(2));
        let mut dead_end = None;
        for _ in 0..10 {
            for c in 0..N_CONFIGS {
                let plan = two.judge(&t, c).unwrap();
                assert_eq!(plan.is_some(), brute(&two, &t, c), "candidate {c} at x = {}", t.x().unwrap());
                if let Some(plan) = &plan {
                    assert_eq!(plan.first(), Some(&c));
                    assert!(two.instances.iter().all(|r| t.lookahead(r, plan, &two.strict).unwrap().is_none()));
                } else if one.is_safe(&t, c).unwrap() {
                    dead_end = Some(c);
                }
            }
            if dead_end.is_some() {
                break;
            }
            t.period(0).unwrap();
        }
        let c = dead_end.expect("driving at the wall meets a clear step into a dead end");
        // Independently: after that one clear period, no configuration is clear on every instance.
        for k in 0..N_CONFIGS {
            assert!(two.instances.iter().any(|r| t.lookahead(r, &[c, k], &two.strict).unwrap().is_some()));
        }
    }

    #[test]
    fn the_fallback_follows_the_pending_plan_then_the_backup() {
        // Limits nothing can meet (ten times the nominal progress per period): no candidate is
        // ever approved, so every decision is a fallback.
        let t = Traverse::new(&TraverseParams::default(), 0).unwrap();
        let s = Shield { strict: Strictness { min_progress: 10.0, ..Strictness::default() }, ..shield(2) };
        let prefs: Vec<usize> = (0..N_CONFIGS).collect();
        let planned = s.choose(&t, &prefs, &[4, 3]).unwrap();
        assert_eq!((planned.config, planned.kind, planned.next.as_slice()), (4, Kind::Plan, &[3][..]));
        assert!(planned.fallback() && planned.rejected == prefs);
        let backup = s.choose(&t, &prefs, &[]).unwrap();
        assert_eq!((backup.config, backup.kind, backup.next.len()), (2, Kind::Backup, 0));
        // With the scene's limits the first preference is approved at the start, with its plan.
        let ok = shield(2).choose(&t, &[3, 0], &[4]).unwrap();
        assert_eq!((ok.config, ok.kind, ok.next.len()), (3, Kind::Approved, 1));
    }
}
