//! Policy iteration on one component: with direct solves (each policy's chain solved by
//! [`crate::linear`], improved until no choice is better; [`Problem::exact`]) and approximate
//! ([`Problem::policy_bound`]: switches only for a relative gain above [`SWITCH_GAIN`]).
//!
//! A direct solve is floating point, so its values are never reported as they are: each is
//! turned into a proven bound by [`Problem::certify`] — a vector checked, with every sum
//! rounded outward, to be a sub-fixpoint (lower bound) or super-fixpoint (upper bound) of the
//! Bellman operator of the policy or of the optimum, as the direction requires.

use super::{met, Component, Problem, Solution};
use crate::linear::{self, System};
use crate::rounding;
use safespec_compiler::mdp::OptDir;

/// Which bound a certificate proves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    /// A proven lower bound of the optimal value.
    Lower,
    /// A proven upper bound of the optimal value.
    Upper,
}

/// Relative gain a choice must bring before approximate policy iteration switches to it
/// ([`Problem::policy_bound`]).
const SWITCH_GAIN: f64 = 1e-10;

/// Components above this many nodes try the scaled certificate before the corrected one
/// ([`Problem::certify`]): a check costs a sweep, a correction a direct solve.
const SCALED_FIRST: usize = 10_000;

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

    /// A bound from *approximate* policy iteration: choices switch only for a relative gain
    /// above [`SWITCH_GAIN`], so the policies avoid the near-ties (wandering in near-flat
    /// regions) whose chains are too ill-conditioned to solve, and the last policy's value is
    /// within about that gain of the optimum. Any policy's value bounds the optimum from one
    /// side — from below when maximising, from above when minimising — so the value is
    /// *certified* on that side ([`Problem::certify`]) and raises `lower` (maximising) or lowers
    /// `upper` (minimising) where it is better. Returns whether a certified value was obtained.
    pub(super) fn policy_bound(&self, comp: &Component, pos: &[u32], lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) -> bool {
        let maximise = self.opt == OptDir::Max;
        let k = comp.nodes.len();
        let mut policy: Vec<u32> = (0..k)
            .map(|i| {
                let cur = sol.policy[comp.nodes[i] as usize];
                if self.node_choices(comp, i).contains(&cur) {
                    cur
                } else {
                    self.update(comp, i, if maximise { lower } else { upper }).1
                }
            })
            .collect();
        // The side this bound proves reads the exits at their bounds on that side.
        let exits: &[f64] = if maximise { lower } else { upper };
        let work = self.work(comp);
        let rounds = (self.opts.max_work / 2 / work).clamp(8, 1024);
        let mut sys = System::with_capacity(k);
        let mut best: Option<(Vec<f64>, Vec<u32>)> = None;
        let gain = if maximise { 1.0 + SWITCH_GAIN } else { 1.0 - SWITCH_GAIN };
        for _ in 0..rounds {
            self.policy_system(pos, &policy, exits, None, &mut sys);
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
            // Switches that no longer improve any value are rounding noise between near-ties.
            if let Some((prev, _)) = &best {
                let stalled = if maximise {
                    x.iter().zip(prev).all(|(&a, &b)| a <= b * (1.0 + 1e-9))
                } else {
                    x.iter().zip(prev).all(|(&a, &b)| a >= b * (1.0 - 1e-9))
                };
                if stalled {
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
            let q = |c: u32, y: &[f64]| self.choice_value(pos, c, y, exits);
            for &i in &by_value {
                let pc = &mut next[i];
                let cur = q(*pc, &y);
                let mut pick = (cur * gain, *pc);
                for &c in self.node_choices(comp, i) {
                    let v = q(c, &y);
                    if self.better(v, pick.0) {
                        pick = (v, c);
                    }
                }
                if pick.1 != *pc {
                    *pc = pick.1;
                    changed = true;
                }
                let v = q(*pc, &y);
                y[i] = if maximise { y[i].max(v).min(1.0) } else { y[i].min(v).max(0.0) };
            }
            best = Some((x, std::mem::replace(&mut policy, next)));
            if !changed {
                break;
            }
        }
        let Some((x, policy)) = best else { return false };
        let side = if maximise { Side::Lower } else { Side::Upper };
        let Some(certified) = self.certify(comp, pos, &policy, &x, exits, side, &mut sys) else { return false };
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let c = certified[i];
            if maximise && c > lower[s] {
                lower[s] = c;
                sol.policy[s] = policy[i];
            } else if !maximise && c < upper[s] {
                upper[s] = c.max(lower[s]);
            }
        }
        true
    }

    /// Whether `policy` leaves the component almost surely from every node: every node reaches,
    /// inside the policy's chain, a node whose choice has mass outside the component. Then the
    /// policy's equations have a unique solution, so a sub- (super-) fixpoint of its operator
    /// is below (above) its value.
    fn transient(&self, pos: &[u32], policy: &[u32]) -> bool {
        let k = policy.len();
        let mut leaves = vec![false; k];
        let mut edges: Vec<(u32, u32)> = Vec::new();
        for (i, &c) in policy.iter().enumerate() {
            for (t, p) in self.mdp.dist(c as usize) {
                if p <= 0.0 {
                    continue;
                }
                match self.local(pos, t) {
                    // Node indices fit `u32` (fewer nodes than states).
                    Some(j) => edges.push((j as u32, i as u32)),
                    None => leaves[i] = true,
                }
            }
        }
        edges.sort_unstable();
        let mut reached = leaves.clone();
        let mut stack: Vec<usize> = (0..k).filter(|&i| leaves[i]).collect();
        while let Some(j) = stack.pop() {
            let from = edges.partition_point(|&(a, _)| (a as usize) < j);
            for &(a, i) in &edges[from..] {
                if a as usize != j {
                    break;
                }
                if !reached[i as usize] {
                    reached[i as usize] = true;
                    stack.push(i as usize);
                }
            }
        }
        reached.iter().all(|&r| r)
    }

    /// Turn a floating-point policy value `x` (exits valued by `exits`) into a proven bound of
    /// the optimum on `side`, or `None`.
    ///
    /// The four cases: a lower bound when maximising and an upper bound when minimising come
    /// from the *policy* σ: a vector `y` with `y ≤ T_σ(y)` (`≥`) is below (above) σ's value,
    /// which is below (above) the optimum, provided σ leaves the component almost surely
    /// ([`Problem::transient`], so its fixpoint is unique). An upper bound when maximising and
    /// a lower bound when minimising need the *optimal* operator: `T(y) ≤ y` proves `y ≥` the
    /// least fixpoint, the maximal probability (Knaster–Tarski); `y ≤ T(y)` proves `y ≤` the
    /// minimal value because the minimising fixpoint is unique (no end component remains in
    /// the maybe states after the graph pre-computation; for rewards this needs every choice
    /// to cost something, else no lower certificate is given).
    ///
    /// The solve's residual `r = T(x) − x` can have the wrong sign, so `y = x ∓ d` with `d = g +
    /// P_σ d` for a slack `g` beyond the residual: then `T_σ(y) − y = r ± g` has the right sign.
    /// The inequality is checked with every sum rounded outward; the slack grows until it
    /// holds (`None` if it never does).
    #[expect(clippy::too_many_arguments, reason = "the component, the policy, its value, the exits and the side: all needed")]
    pub(super) fn certify(
        &self,
        comp: &Component,
        pos: &[u32],
        policy: &[u32],
        x: &[f64],
        exits: &[f64],
        side: Side,
        sys: &mut System,
    ) -> Option<Vec<f64>> {
        let all = matches!((side, self.opt), (Side::Upper, OptDir::Max) | (Side::Lower, OptDir::Min));
        if side == Side::Lower && self.opt == OptDir::Min && self.cost.is_some() {
            let costly = comp.choices.iter().all(|&c| self.cost(c as usize) > 0.0);
            if !costly {
                return None;
            }
        }
        if !all && !self.transient(pos, policy) {
            return None;
        }
        let cap = if self.cost.is_none() { 1.0 } else { f64::INFINITY };
        let apply = |y: &[f64], c: u32| self.choice_value(pos, c, y, exits);
        let terms = |c: u32| self.mdp.transitions(c as usize).len() + 1;
        // The operator at node i, in floating point: σ's choice, or the optimum.
        let op = |y: &[f64], i: usize| -> f64 {
            if all {
                let cs = self.node_choices(comp, i);
                cs.iter().skip(1).fold(apply(y, cs[0]), |b, &c| {
                    let v = apply(y, c);
                    if self.better(v, b) {
                        v
                    } else {
                        b
                    }
                })
            } else {
                apply(y, policy[i])
            }
        };
        let gap: Vec<f64> = (0..x.len())
            .map(|i| match side {
                Side::Lower => (x[i] - op(x, i)).max(0.0),
                Side::Upper => (op(x, i) - x[i]).max(0.0),
            })
            .collect();
        // The check, with sums rounded outward: every relevant choice bounds `y` on the
        // right side.
        let holds = |y: &[f64]| {
            (0..y.len()).all(|i| {
                let yi = y[i];
                let choices: &[u32] = if all { self.node_choices(comp, i) } else { std::slice::from_ref(&policy[i]) };
                match side {
                    // Lower: y ≤ T(y); for σ it suffices that σ's choice reaches y, for the
                    // (minimising) optimum every choice must.
                    Side::Lower => yi <= 0.0 || choices.iter().all(|&c| rounding::down(apply(y, c), terms(c)) >= yi),
                    // Upper: T(y) ≤ y (at the cap, T stays below it by construction).
                    Side::Upper => yi >= cap || choices.iter().all(|&c| rounding::up(apply(y, c), terms(c)) <= yi),
                }
            })
        };
        // The value scaled away from the fixpoint: with positive costs,
        // `T(x(1 + δ)) = (1 + δ)T(x) − δ·cost ≤ x(1 + δ)` once `δ·cost` covers the gap, for
        // every choice at once — which ties between choices can deny the correction below.
        // It costs one check per δ, the correction a direct solve per try: on a large
        // component it goes first; on a small one last, as the correction is tighter.
        let scaled = || {
            [1e-14, 1e-12, 1e-10, 1e-8].into_iter().find_map(|delta| {
                let y: Vec<f64> = match side {
                    Side::Lower => x.iter().map(|&xi| (xi - xi.abs() * delta).max(0.0)).collect(),
                    Side::Upper => x.iter().map(|&xi| (xi + xi.abs() * delta + 1e-300).min(cap)).collect(),
                };
                (y.iter().all(|v| !v.is_nan()) && holds(&y)).then_some(y)
            })
        };
        let large = x.len() > SCALED_FIRST;
        if large {
            if let Some(y) = scaled() {
                return Some(y);
            }
        }
        let mut scale = 2.0;
        for _attempt in 0..6 {
            let g: Vec<f64> = gap.iter().zip(x).map(|(&d, &xi)| scale * (d + 4.0 * f64::EPSILON * xi.abs()) + 1e-300).collect();
            self.policy_system(pos, policy, exits, Some(&g), sys);
            let Some(d) = linear::solve(sys, &self.opts.direct) else { break };
            let y: Vec<f64> = match side {
                Side::Lower => x.iter().zip(&d).map(|(&xi, &di)| (xi - di.max(0.0)).max(0.0)).collect(),
                Side::Upper => x.iter().zip(&d).map(|(&xi, &di)| (xi + di.max(0.0)).min(cap)).collect(),
            };
            if y.iter().all(|v| !v.is_nan()) && holds(&y) {
                return Some(y);
            }
            scale *= 8.0;
        }
        if large {
            None
        } else {
            scaled()
        }
    }

    /// Policy iteration with direct solves, once with the successors' lower bounds and (if
    /// they differ) once with their upper bounds; each result is certified on its side
    /// ([`Problem::certify`]) before it tightens the bounds. Returns whether the (proven)
    /// bounds now meet within ε on the whole component, or `None` when policy iteration
    /// itself failed (no converged policy, or values outside the proven bounds).
    pub(super) fn exact(&self, comp: &Component, pos: &[u32], lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) -> Option<bool> {
        let (xl, pol) = self.policy_iteration(comp, pos, lower, None)?;
        let exits_differ = comp.nodes.iter().enumerate().any(|(i, _)| {
            self.node_choices(comp, i).iter().any(|&c| {
                self.mdp.dist(c as usize).any(|(t, _)| {
                    let r = self.rep(t);
                    self.local(pos, t).is_none() && lower[r] != upper[r]
                })
            })
        });
        let (xh, pol_h) = if exits_differ { self.policy_iteration(comp, pos, upper, Some(&pol))? } else { (xl.clone(), pol.clone()) };
        // A result far outside the proven bounds means an ill-conditioned chain: refuse it
        // before spending a certification on it.
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            let (ol, oh) = (lower[s], upper[s]);
            let tol = 1e-9 * ol.abs().max(oh.abs().min(1.0)) + 1e-15;
            let (a, b) = (xl[i], xh[i]);
            if !(a >= ol - tol && b <= oh + tol && a <= b + tol) {
                return None;
            }
        }
        let mut sys = System::with_capacity(comp.nodes.len());
        let lo = self.certify(comp, pos, &pol, &xl, lower, Side::Lower, &mut sys);
        let hi = self.certify(comp, pos, &pol_h, &xh, upper, Side::Upper, &mut sys);
        for (i, &node) in comp.nodes.iter().enumerate() {
            let s = node as usize;
            if let Some(lo) = &lo {
                if lo[i] > lower[s] {
                    lower[s] = lo[i];
                    sol.policy[s] = pol[i];
                }
            }
            if let Some(hi) = &hi {
                debug_assert!(hi[i] >= lower[s], "certified bounds cross at state {s}: [{}, {}]", lower[s], hi[i]);
                upper[s] = upper[s].min(hi[i]).max(lower[s]);
            }
        }
        // The upper certificate needs every choice below the guess, which ties and zero-cost
        // choices can break; the certified lower bound is then close enough to the value
        // for an optimistic guess (the only upper bound rewards have).
        if hi.is_none() && lo.is_some() {
            self.optimistic(comp, lower, upper, 32);
        }
        let eps = self.opts.epsilon;
        Some(comp.nodes.iter().all(|&s| met(lower[s as usize], upper[s as usize], eps)))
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
