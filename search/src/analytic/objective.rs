//! What the step and the classifier margins ask of the problem: the objective and its
//! gradient, the linearised margins and the true check ([`SearchProblem`]), and the states the
//! policy visits with its action band ([`PolicyStates`]).

use super::{eval_err, AnalyticProblem, ThetaDual, TRUNCATION};
use crate::classifier::PolicyStates;
use crate::qp::Linearised;
use crate::{SearchError, SearchProblem};
use safespec_compiler::expr::scalar::Scalar;
use safespec_compiler::sim::Simulator;
use safespec_lang::ast::Sense;

impl PolicyStates for AnalyticProblem<'_> {
    fn visited_states(&self, theta: &[f64]) -> Result<Vec<Vec<f64>>, SearchError> {
        let mut out: Vec<Vec<f64>> = Vec::new();
        for s in &self.starts {
            out.push(s.clone());
            if self.horizon < 2 {
                continue;
            }
            for p in &self.instances {
                let mut x = s.clone();
                for _ in 1..self.horizon {
                    let a = self.action_at(&x, theta)?;
                    let o = self.sim.step(&x, &a, p).map_err(eval_err)?;
                    if !o.is_safe() {
                        break;
                    }
                    x = o.next;
                    if !out.contains(&x) {
                        out.push(x.clone());
                    }
                }
            }
        }
        Ok(out)
    }

    fn policy_action(&self, state: &[f64], theta: &[f64]) -> Result<Vec<f64>, SearchError> {
        self.action_at(state, theta)
    }

    fn policy_band(&self, state: &[f64], theta: &[f64]) -> Result<Vec<Vec<f64>>, SearchError> {
        let mean = self.action_at(state, theta)?;
        if !self.is_stochastic() {
            return Ok(vec![mean]);
        }
        let mut out = vec![mean.clone()];
        for side in [-TRUNCATION, TRUNCATION] {
            let mut a = mean.clone();
            for p in &self.compiled.policy.actions {
                let sigma = self.explore.get(p.action).copied().unwrap_or(0.0);
                let v = (self.compiled.policy.action_mean(p, state, theta)? + side * sigma).clamp(p.lo, p.hi);
                if let Some(slot) = a.get_mut(p.action) {
                    *slot = v;
                }
            }
            out.push(a);
        }
        Ok(out)
    }
}

impl SearchProblem for AnalyticProblem<'_> {
    fn dim(&self) -> usize {
        self.compiled.layout.thetas
    }

    fn objective(&self, theta: &[f64]) -> Result<(f64, Vec<f64>), SearchError> {
        let n = theta.len();
        let th = Self::seeded(theta);
        let j: ThetaDual = if let Some(p) = &self.compiled.policy.objective {
            let l = self.compiled.layout;
            let mut inp = vec![ThetaDual::constant(0.0); l.len()];
            for (k, t) in th.iter().enumerate() {
                if let Some(slot) = inp.get_mut(l.theta(k)) {
                    *slot = *t;
                }
            }
            let mut regs = vec![ThetaDual::constant(0.0); self.compiled.scratch.max(l.len())];
            p.eval(&inp, &mut regs).map_err(eval_err)?
        } else {
            let mut sum = ThetaDual::constant(0.0);
            let mut count = 0.0;
            let offsets = self.objective_offsets();
            for s in &self.starts {
                for p in &self.instances {
                    for o in &offsets {
                        let (r, _) = self.rollout(s, p, &th, *o)?;
                        sum = sum + r;
                        count += 1.0;
                    }
                }
            }
            sum / ThetaDual::constant(count.max(1.0))
        };
        let sign = if self.sense == Sense::Maximize { 1.0 } else { -1.0 };
        let grad = j.d.iter().take(n).map(|g| sign * g).collect();
        Ok((sign * j.v, grad))
    }

    fn constraints(&self, theta: &[f64]) -> Result<Vec<Linearised>, SearchError> {
        let n = theta.len();
        let th = Self::seeded(theta);
        let mut out = Vec::new();
        let offsets = self.margin_offsets();
        for s in &self.starts {
            for p in &self.instances {
                for o in &offsets {
                    let (_, margins) = self.rollout(s, p, &th, *o)?;
                    for m in margins {
                        out.push(Linearised { value: m.v, gradient: m.d.iter().take(n).copied().collect() });
                    }
                }
            }
        }
        Ok(out)
    }

    fn is_safe(&self, theta: &[f64]) -> Result<bool, SearchError> {
        // Fast rejection on the instances, then the sound check over the whole box.
        let offsets = self.margin_offsets();
        for s in &self.starts {
            for p in &self.instances {
                for o in &offsets {
                    match self.rollout::<f64>(s, p, theta, *o) {
                        Ok((_, margins)) if margins.iter().all(|m| *m >= 0.0) => {}
                        _ => return Ok(false),
                    }
                }
            }
        }
        for s in &self.starts {
            if !self.sound_safe(self.sim, s, theta) {
                return Ok(false);
            }
        }
        // `policy safe horizon inf`: the step must also keep the start states in the closed
        // loop's invariant set.
        if let Some(model) = &self.forever {
            return Ok(self.safe_forever(model, theta, None)?.holds);
        }
        Ok(true)
    }
}
