//! Policy iteration on one component: exact (each policy's chain solved directly by
//! [`crate::linear`], improved until no choice is better; [`Problem::exact`]) and certified
//! approximate for maximised reachability ([`Problem::policy_lower`]: switches only for a
//! relative gain above [`SWITCH_GAIN`], the last value certified as a sub-fixpoint).

use super::{Component, Problem, Solution};
use crate::linear::{self, System};
use safespec_compiler::mdp::OptDir;

/// Relative gain a choice must bring before approximate policy iteration switches to it
/// ([`Problem::policy_lower`]).
const SWITCH_GAIN: f64 = 1e-10;

#[expect(
    clippy::indexing_slicing,
    reason = "node indices < comp.nodes.len() = policy and value lengths; per-state vectors have one entry per state"
)]
impl Problem<'_> {
    /// The linear system of `policy` on the component: `x_i = Σ_{j inside} P x_j + rhs_i` with
    /// `rhs_i` the choice's cost plus its exits valued by `fixed`, or, with `weights`, just
    /// `weights_i` (for the expected accumulated weight along the policy's paths).
    fn policy_system(&self, pos: &[u32], policy: &[u32], fixed: &[f64], weights: Option<&[f64]>, sys: &mut System) {
        sys.clear();
        for (i, &c) in policy.iter().enumerate() {
            let mut rhs = self.cost(c as usize);
            sys.push_row(0.0);
            for (t, p) in self.mdp.dist(c as usize) {
                match self.local(pos, t) {
                    Some(j) => sys.push_entry(j, p),
                    None => rhs += p * fixed[self.rep(t)],
                }
            }
            // Row `i` was just pushed.
            sys.rhs[i] = weights.map_or(rhs, |w| w[i]);
        }
        sys.finish();
    }

    /// A lower bound for a maximised reachability probability from *approximate* policy
    /// iteration: choices switch only for a relative gain above [`SWITCH_GAIN`], so the
    /// policies avoid the near-ties (wandering in near-flat regions) whose chains are too
    /// ill-conditioned to solve, and the last policy's value is within about that gain of the
    /// optimum. The value is then *certified* (see [`Problem::certify_lower`]) and raises
    /// `lower` where it is higher. Returns whether a certified value was obtained.
    pub(super) fn policy_lower(&self, comp: &Component, pos: &[u32], lower: &mut [f64], sol: &mut Solution) -> bool {
        let k = comp.nodes.len();
        let mut policy: Vec<u32> = (0..k)
            .map(|i| {
                let cur = sol.policy[comp.nodes[i] as usize];
                if self.node_choices(comp, i).contains(&cur) {
                    cur
                } else {
                    self.update(comp, i, lower).1
                }
            })
            .collect();
        let work = self.work(comp);
        let rounds = (self.opts.max_work / 2 / work).clamp(8, 1024);
        let mut sys = System::with_capacity(k);
        let mut best: Option<(Vec<f64>, Vec<u32>)> = None;
        for _ in 0..rounds {
            self.policy_system(pos, &policy, lower, None, &mut sys);
            let Some(mut x) = linear::solve(&sys, &self.opts.direct) else { break };
            // An ill-conditioned intermediate policy (one that wanders) can put a value
            // slightly outside [0, 1]; clamp it (certification comes later), but give up on
            // garbage.
            if x.iter().any(|&v| !(-1e-6..=1.0 + 1e-6).contains(&v)) {
                break;
            }
            for v in &mut x {
                *v = v.clamp(0.0, 1.0);
            }
            // Switches that no longer raise any value are rounding noise between near-ties.
            if let Some((prev, _)) = &best {
                if x.iter().zip(prev).all(|(&a, &b)| a <= b * (1.0 + 1e-9)) {
                    break;
                }
            }
            // Improvement with look-ahead: one Gauss–Seidel pass from the policy's values in
            // descending order, so a better choice near the target already counts for the
            // states upstream of it in the same round (plain improvement moves one step per
            // round, and these models need hundreds).
            let mut y = x.clone();
            let mut by_value: Vec<usize> = (0..k).collect();
            by_value.sort_by(|&a, &b| x[b].total_cmp(&x[a]));
            let mut next = policy.clone();
            let mut changed = false;
            let q = |c: u32, y: &[f64]| self.choice_value(pos, c, y, lower);
            for &i in &by_value {
                let pc = &mut next[i];
                let cur = q(*pc, &y);
                let mut pick = (cur * (1.0 + SWITCH_GAIN), *pc);
                for &c in self.node_choices(comp, i) {
                    let v = q(c, &y);
                    if v > pick.0 {
                        pick = (v, c);
                    }
                }
                if pick.1 != *pc {
                    *pc = pick.1;
                    changed = true;
                }
                let v = q(*pc, &y);
                y[i] = y[i].max(v).min(1.0);
            }
            best = Some((x, std::mem::replace(&mut policy, next)));
            if !changed {
                break;
            }
        }
        let Some((x, policy)) = best else { return false };
        let Some(certified) = self.certify_lower(pos, &policy, &x, lower, &mut sys) else { return false };
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let c = certified[i];
            if c > lower[s] {
                lower[s] = c;
                sol.policy[s] = policy[i];
            }
        }
        true
    }

    /// Turn a floating-point policy value `x` into a proven lower bound. A vector `y` with
    /// `y ≤ T_σ(y)` (σ the policy) is below σ's value, hence below the optimum, because the
    /// component has no end component and σ's fixpoint is unique. The solve's residual
    /// `r = T_σ(x) − x` can be slightly negative, so `y = x − d` with `d = g + P_σ d` for a
    /// slack `g ≥ −r`: then `T_σ(y) − y = r + g ≥ 0`. The loss `d` is the slack accumulated
    /// along σ's paths, tiny where the residuals are rounding. The inequality is checked with
    /// every sum rounded down; the slack grows until it holds (`None` if it never does).
    fn certify_lower(&self, pos: &[u32], policy: &[u32], x: &[f64], lower: &[f64], sys: &mut System) -> Option<Vec<f64>> {
        let apply = |y: &[f64], c: u32| self.choice_value(pos, c, y, lower);
        let deficit: Vec<f64> = policy.iter().enumerate().map(|(i, &c)| (x[i] - apply(x, c)).max(0.0)).collect();
        let mut scale = 2.0;
        for _attempt in 0..6 {
            let g: Vec<f64> = deficit.iter().zip(x).map(|(&d, &xi)| scale * (d + 4.0 * f64::EPSILON * xi)).collect();
            self.policy_system(pos, policy, lower, Some(&g), sys);
            let d = linear::solve(sys, &self.opts.direct)?;
            let y: Vec<f64> = x.iter().zip(&d).map(|(&xi, &di)| (xi - di.max(0.0)).max(0.0)).collect();
            let ok = policy.iter().enumerate().all(|(i, &c)| {
                let yi = y[i];
                let n = self.mdp.transitions(c as usize).len() as f64;
                yi <= 0.0 || apply(&y, c) * (1.0 - (n + 2.0) * f64::EPSILON) >= yi
            });
            if ok {
                return Some(y);
            }
            scale *= 8.0;
        }
        None
    }

    /// Policy iteration with exact dense solves, once with the successors' lower bounds and
    /// (if they differ) once with their upper bounds. Returns false if a solve failed.
    pub(super) fn exact(&self, comp: &Component, pos: &[u32], lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) -> bool {
        let Some((xl, pol)) = self.policy_iteration(comp, pos, lower, None) else { return false };
        let exits_differ = comp.nodes.iter().enumerate().any(|(i, _)| {
            self.node_choices(comp, i).iter().any(|&c| {
                self.mdp.dist(c as usize).any(|(t, _)| {
                    let r = self.rep(t);
                    self.local(pos, t).is_none() && lower[r] != upper[r]
                })
            })
        });
        let xh = if exits_differ {
            match self.policy_iteration(comp, pos, upper, Some(&pol)) {
                Some((x, _)) => x,
                None => return false,
            }
        } else {
            xl.clone()
        };
        // The direct solves are floating point: a result outside the proven bounds (beyond
        // rounding) means an ill-conditioned chain, and is refused rather than clamped.
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let (ol, oh) = (lower[s], upper[s]);
            let tol = 1e-9 * ol.abs().max(oh.abs().min(1.0)) + 1e-15;
            let (a, b) = (xl[i], xh[i]);
            if !(a >= ol - tol && b <= oh + tol && a <= b + tol) {
                return false;
            }
        }
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let (ol, oh) = (lower[s], upper[s]);
            let l = xl[i].clamp(ol, oh.max(ol));
            let h = xh[i].clamp(l, oh.max(l));
            lower[s] = l;
            upper[s] = h;
            sol.policy[s] = pol[i];
        }
        true
    }

    /// Policy iteration on the component with exits valued by `fixed`, from `init` (else the
    /// choices that are optimal for `fixed`). Returns the values and the final policy.
    fn policy_iteration(&self, comp: &Component, pos: &[u32], fixed: &[f64], init: Option<&[u32]>) -> Option<(Vec<f64>, Vec<u32>)> {
        let k = comp.nodes.len();
        let mut policy: Vec<u32> = match init {
            Some(p) if p.len() == k => p.to_vec(),
            _ => (0..k).map(|i| self.update(comp, i, fixed).1).collect(),
        };
        let mut sys = System::with_capacity(k);
        // Each round costs a direct solve: bound the rounds by the work budget.
        let work = self.work(comp);
        let rounds = (self.opts.max_work / 10 / work).clamp(8, 64);
        for _ in 0..rounds {
            self.policy_system(pos, &policy, fixed, None, &mut sys);
            let x = linear::solve(&sys, &self.opts.direct)?;
            // A value outside [0, cap] can only come from an ill-conditioned chain (a policy
            // that almost never leaves a region): give up on policy iteration.
            let cap = if self.cost.is_none() { 1.0 + 1e-9 } else { f64::INFINITY };
            if x.iter().any(|&v| !(v >= -1e-12 && v <= cap)) {
                return None;
            }
            let q = |c: u32| self.choice_value(pos, c, &x, fixed);
            let mut changed = false;
            for (i, pc) in policy.iter_mut().enumerate() {
                let cur = q(*pc);
                let mut best = (cur, *pc);
                for &c in self.node_choices(comp, i) {
                    let v = q(c);
                    // Relative: values can be tiny (reach-avoid across many hazards).
                    let tol = 1e-12 * cur.abs().max(1e-300);
                    let strictly = match self.opt {
                        OptDir::Max => v > best.0 + tol,
                        OptDir::Min => v < best.0 - tol,
                    };
                    if strictly {
                        best = (v, c);
                    }
                }
                if best.1 != *pc {
                    *pc = best.1;
                    changed = true;
                }
            }
            if !changed {
                return Some((x, policy));
            }
        }
        None
    }
}
