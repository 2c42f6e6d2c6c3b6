//! The sound check: interval arithmetic through the rollout (policy band, dynamics, unsafe
//! predicates) over the whole plausible box, bisecting the parameter box when undecided;
//! undecided at the end counts as unsafe.

use super::{AnalyticProblem, TRUNCATION};
use crate::SearchError;
use safespec_compiler::expr::interval::{self, IVal, IntervalEnv};
use safespec_compiler::expr::{Interval, StateRef};
use safespec_compiler::sim::{BoxSafety, IntervalSimulator};

impl AnalyticProblem<'_> {
    /// Interval evaluation of the policy over a state box.
    pub(super) fn policy_box(&self, state: &[Interval], theta: &[f64]) -> Option<Vec<Interval>> {
        let th: Vec<Interval> = theta.iter().map(|t| Interval::point(*t)).collect();
        let env = IntervalEnv { state, next: &[], action: &[], param: &[], theta: &th };
        let mut a = vec![Interval::point(0.0); self.compiled.layout.actions];
        for p in &self.compiled.policy.actions {
            let IVal::Num(u) = interval::eval(&p.expr, &env, StateRef::Current).ok()? else { return None };
            // A Gaussian policy may take any action in the truncated band around its mean.
            let band = TRUNCATION * self.explore.get(p.action).copied().unwrap_or(0.0);
            let u = Interval::new(u.lo - band, u.hi + band);
            let clipped = Interval::new(u.lo.clamp(p.lo, p.hi), u.hi.clamp(p.lo, p.hi));
            if let Some(slot) = a.get_mut(p.action) {
                *slot = clipped;
            }
        }
        Some(a)
    }

    /// Sound check of the rollout from `start` for every parameter in `params`.
    pub(super) fn box_safe(&self, isim: &dyn IntervalSimulator, start: &[f64], params: &[Interval], theta: &[f64]) -> BoxSafety {
        let mut x: Vec<Interval> = start.iter().map(|v| Interval::point(*v)).collect();
        for _ in 0..self.horizon {
            let Some(u) = self.policy_box(&x, theta) else { return BoxSafety::Unknown };
            match isim.classify(&x, &u, params) {
                BoxSafety::Safe => {}
                other => return other,
            }
            let Some(n) = isim.next_box(&x, &u, params) else { return BoxSafety::Unknown };
            x = n;
        }
        BoxSafety::Safe
    }

    pub(super) fn sound_safe(&self, isim: &dyn IntervalSimulator, start: &[f64], theta: &[f64]) -> bool {
        let widths: Vec<f64> = self.bounds.iter().map(Interval::width).collect();
        let mut stack = vec![self.bounds.clone()];
        let mut budget = 4096usize;
        while let Some(b) = stack.pop() {
            if budget == 0 {
                return false;
            }
            budget -= 1;
            match self.box_safe(isim, start, &b, theta) {
                BoxSafety::Safe => {}
                BoxSafety::Unsafe => return false,
                BoxSafety::Unknown => {
                    // Split the widest side (relative to the original box); too small = unsafe.
                    let Some((k, rel)) = b
                        .iter()
                        .zip(&widths)
                        .enumerate()
                        .map(|(k, (i, w))| (k, if *w > 0.0 { i.width() / w } else { 0.0 }))
                        .max_by(|a, c| a.1.total_cmp(&c.1))
                    else {
                        return false;
                    };
                    if rel < 1e-6 {
                        return false;
                    }
                    let Some(side) = b.get(k) else { return false };
                    let (l, r) = side.split();
                    let mut lb = b.clone();
                    let mut rb = b.clone();
                    if let (Some(x), Some(y)) = (lb.get_mut(k), rb.get_mut(k)) {
                        *x = l;
                        *y = r;
                    }
                    stack.push(rb);
                    stack.push(lb);
                }
            }
        }
        true
    }

    /// `policy safe horizon inf`: the closed loop's invariant set under θ
    /// ([`safespec_compiler::invariance::closed_loop`], the policy's action over each element
    /// by interval evaluation, exploration band included) and the start states outside it. The
    /// property holds when none is outside; otherwise it is not proven at this resolution.
    pub fn safe_forever(
        &self,
        model: &safespec_lang::model::Model,
        theta: &[f64],
        cells_per_axis: Option<usize>,
    ) -> Result<Forever, SearchError> {
        let policy = |b: &[Interval]| self.policy_box(b, theta);
        let set = safespec_compiler::invariance::closed_loop(model, self.sim, &self.bounds, cells_per_axis, &policy)
            .map_err(|e| SearchError::Unsupported(e.to_string()))?;
        let outside: Vec<Vec<f64>> = self.starts.iter().filter(|s| !set.contains(s)).cloned().collect();
        Ok(Forever { holds: outside.is_empty(), set, outside })
    }
}

/// What [`AnalyticProblem::safe_forever`] proved.
#[derive(Debug, Clone)]
pub struct Forever {
    /// Every start state lies in the closed loop's invariant set.
    pub holds: bool,
    /// The set.
    pub set: safespec_compiler::invariance::ClosedLoop,
    /// Start states not in the set (not proven safe forever).
    pub outside: Vec<Vec<f64>>,
}
