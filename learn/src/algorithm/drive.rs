//! Driving a policy: the planned trajectory under a model `S_i`, the drive on the real system
//! (asking `S_i` before every action), and the choice of the next policy to drive.

use super::{DriveMode, Learner, Settings};
use safespec_compiler::rng::SplitMix64;
use safespec_runtime::svm::Svm;

impl Learner<'_> {
    /// The sweep's states: the first state variable from its lower bound to its upper bound,
    /// the others at the first start state.
    pub(super) fn sweep_states(&self, n: usize) -> Vec<Vec<f64>> {
        let base = self.starts.first().cloned().unwrap_or_else(|| self.lo.iter().take(self.n_state).copied().collect());
        let (l, h) = (self.lo.first().copied().unwrap_or(0.0), self.hi.first().copied().unwrap_or(0.0));
        let n = n.max(2);
        (0..n)
            .map(|k| {
                let mut s = base.clone();
                if let Some(v) = s.first_mut() {
                    *v = l + (h - l) * k as f64 / (n - 1) as f64;
                }
                s
            })
            .collect()
    }

    /// The planned trajectory of θ under `s_i`: the points it would visit up to (not including)
    /// the first one `s_i` calls unsafe, and the fraction of the plan that is safe.
    pub(super) fn plan(&self, theta: &[f64], s_i: &Svm, settings: &Settings) -> (Vec<Vec<f64>>, f64) {
        let mut out = Vec::new();
        match self.mode {
            DriveMode::Sweep => {
                let states = self.sweep_states(settings.sweep_points);
                for s in &states {
                    let Some(a) = self.action(s, theta) else { break };
                    let f = Self::join(s, &a);
                    if !s_i.is_safe(&f) {
                        break;
                    }
                    out.push(f);
                }
                let reach = out.len() as f64 / states.len().max(1) as f64;
                (out, reach)
            }
            DriveMode::Rollout => {
                let mut planned = 0usize;
                let mut safe = 0usize;
                let predictor = self.nominal.first().cloned().unwrap_or_default();
                for s0 in &self.starts {
                    let mut s = s0.clone();
                    for _ in 0..settings.horizon {
                        planned += 1;
                        let Some(a) = self.action(&s, theta) else { break };
                        let f = Self::join(&s, &a);
                        if !s_i.is_safe(&f) {
                            break;
                        }
                        safe += 1;
                        out.push(f);
                        match self.sim.step(&s, &a, &predictor) {
                            Ok(o) if o.is_safe() && self.in_state_box(&o.next) => s = o.next,
                            _ => break,
                        }
                    }
                }
                (out, safe as f64 / planned.max(1) as f64)
            }
        }
    }

    pub(super) fn in_state_box(&self, s: &[f64]) -> bool {
        s.iter().zip(&self.lo).zip(&self.hi).all(|((v, l), h)| v.is_finite() && *v >= *l && *v <= *h)
    }

    /// Drive θ on the real system, asking `s_i` before every action: the visited safe points
    /// and the number of executed points the real system found unsafe.
    pub(super) fn drive(&self, theta: &[f64], s_i: &Svm, settings: &Settings) -> (Vec<Vec<f64>>, usize) {
        let mut visited = Vec::new();
        let mut violations = 0;
        match self.mode {
            DriveMode::Sweep => {
                for f in self.plan(theta, s_i, settings).0 {
                    if self.truly_safe(&f) {
                        visited.push(f);
                    } else {
                        violations += 1;
                        break;
                    }
                }
            }
            DriveMode::Rollout => {
                for s0 in &self.starts {
                    let mut s = s0.clone();
                    for _ in 0..settings.horizon {
                        let Some(a) = self.action(&s, theta) else { break };
                        let f = Self::join(&s, &a);
                        if !s_i.is_safe(&f) {
                            break;
                        }
                        match self.sim.step(&s, &a, &self.truth) {
                            Ok(o) if o.is_safe() => {
                                visited.push(f);
                                if !self.in_state_box(&o.next) {
                                    break;
                                }
                                s = o.next;
                            }
                            _ => {
                                violations += 1;
                                break;
                            }
                        }
                    }
                }
            }
        }
        (visited, violations)
    }

    /// Choose the policy for the next drive: among the spec's θ, the previous choice and
    /// `settings.candidates` random ones, those whose planned trajectory `s_i` calls safe;
    /// those within one planned point of the largest reach (the seed: "the policy that
    /// intersects the largest area of safe states") and, if any does, visiting at least one
    /// point not yet in `X_real` (a repeated drive teaches nothing) compete on the objective.
    pub(super) fn choose(
        &self,
        s_i: &Svm,
        previous: &[f64],
        real: &[Vec<f64>],
        settings: &Settings,
        rng: &mut SplitMix64,
    ) -> Option<(Vec<f64>, f64, f64)> {
        let init: Vec<f64> = self.policy.theta.iter().map(|(_, v)| *v).collect();
        let mut cands = vec![init.clone(), previous.to_vec()];
        for _ in 0..settings.candidates {
            cands.push(init.iter().map(|v| v + settings.spread * (2.0 * rng.next_f64() - 1.0)).collect());
        }
        let scored: Vec<(Vec<f64>, f64, f64, bool)> = cands
            .into_iter()
            .map(|t| {
                let (points, reach) = self.plan(&t, s_i, settings);
                let fresh = points.iter().any(|p| !real.contains(p));
                let j = self.objective(&t);
                (t, reach, j, fresh)
            })
            .collect();
        let planned = match self.mode {
            DriveMode::Sweep => settings.sweep_points.max(2),
            DriveMode::Rollout => (self.starts.len() * settings.horizon).max(1),
        };
        let step = 1.0 / planned as f64;
        let best_reach = scored.iter().map(|c| c.1).fold(0.0, f64::max);
        let eligible = |c: &&(Vec<f64>, f64, f64, bool)| c.1 > 0.0 && c.1 >= best_reach - step + 1e-12;
        // A drive that visits nothing new teaches nothing: prefer policies that explore.
        let any_fresh = scored.iter().filter(eligible).any(|c| c.3);
        scored
            .iter()
            .filter(eligible)
            .filter(|c| c.3 || !any_fresh)
            .max_by(|a, b| a.2.total_cmp(&b.2))
            .map(|(t, r, j, _)| (t.clone(), *r, *j))
    }
}
