//! Interval iteration on the components of the maybe states: the per-component loop of
//! Gauss–Seidel sweeps on a packed copy ([`crate::sweep`]), re-sorted by descending lower
//! bound, with its fall-backs (approximate and exact policy iteration, flat-group and
//! optimistic upper guesses), optimistic value iteration for `Pmin` and rewards, and the
//! closed form of one-node components.

use super::{met, Component, Method, Problem, Solution};
use crate::rounding;
use crate::scc::SccScratch;
use crate::sweep::Packed;
use safespec_compiler::mdp::OptDir;

/// Most optimistic guesses per component for an expected reward.
const MAX_REWARD_GUESSES: u32 = 4;

#[expect(
    clippy::indexing_slicing,
    reason = "indices validated by Mdp::validate and Component::validate; per-state vectors have one entry per state"
)]
impl Problem<'_> {
    /// Solve every component of the maybe states, successors first, into `lower` and `upper`
    /// (by state), recording choices and counts in `sol`.
    pub(super) fn solve(&self, lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) {
        let n = self.mdp.num_states();
        // State numbers fit `u32` (the MDP's successors are `u32`).
        let nodes: Vec<u32> = (0..n).filter(|&s| self.maybe[s]).map(|s| s as u32).collect();
        let mut scratch = SccScratch::new(n);
        let comps = scratch.sccs(self.mdp, &nodes, &|s| self.maybe[s], &|_| true);
        let mut pos = vec![u32::MAX; n];
        for comp in comps {
            let c = self.component(&comp);
            for (i, &node) in c.nodes.iter().enumerate() {
                pos[node as usize] = i as u32;
            }
            self.solve_component(&c, &pos, lower, upper, sol);
            for &node in &c.nodes {
                pos[node as usize] = u32::MAX;
            }
            for &s in &comp {
                let r = self.rep(s as usize);
                let (lo, hi, m) = (lower[r], upper[r], sol.method[r]);
                lower[s as usize] = lo;
                upper[s as usize] = hi;
                sol.method[s as usize] = m;
            }
        }
    }

    /// The nodes of one strongly connected component `comp` of the maybe states (its
    /// representatives, nearest the target first) and their usable choices: for `Pmax`
    /// reachability, choices that stay inside a collapsed end component are dropped.
    fn component(&self, comp: &[u32]) -> Component {
        let mut nodes: Vec<u32> = comp.iter().copied().filter(|&s| self.rep(s as usize) == s as usize).collect();
        nodes.sort_unstable_by_key(|&s| (self.order[s as usize], s));
        let mut members: Vec<(u32, u32)> = comp.iter().map(|&s| (self.rep[s as usize], s)).collect();
        members.sort_unstable();
        let mut choice_start = Vec::with_capacity(nodes.len() + 1);
        let mut choices = Vec::new();
        for &node in &nodes {
            choice_start.push(choices.len());
            let lo = members.partition_point(|&(r, _)| r < node);
            let hi = members.partition_point(|&(r, _)| r <= node);
            for &(_, s) in &members[lo..hi] {
                for c in self.mdp.choices(s as usize) {
                    let internal = self.mdp.dist(c).all(|(t, _)| self.rep(t) == node as usize);
                    if !(internal && self.opt == OptDir::Max && self.cost.is_none()) {
                        // Choice numbers fit `u32` (the MDP's offsets are `u32`).
                        choices.push(c as u32);
                    }
                }
            }
        }
        choice_start.push(choices.len());
        let component = Component { nodes, choice_start, choices };
        debug_assert_eq!(component.validate(self.mdp), Ok(()));
        component
    }

    /// Interval iteration on one component, with its fall-backs: approximate policy
    /// iteration for the lower bound, flat-group and optimistic upper guesses, exact policy
    /// iteration when the bounds stall.
    fn solve_component(&self, comp: &Component, pos: &[u32], lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) {
        let eps = self.opts.epsilon;
        if let [node] = comp.nodes[..] {
            self.solve_single(comp, node as usize, lower, upper, sol);
            return;
        }
        let mut sweeps = 0u64;
        let mut method = Method::IntervalIteration;
        let has_upper = self.cost.is_none();
        let maximise = self.opt == OptDir::Max;
        // A reward small enough for policy iteration gets that first (at `exact_after`): its
        // certificate is much tighter than an optimistic guess.
        let mut next_guess = if !has_upper && comp.nodes.len() <= self.opts.exact_limit { self.opts.exact_after + 1 } else { 8u64 };
        // How far the lower bound's last sweep may still move it (relative) before an upper
        // guess is tried.
        let mut guess_tol = 0.5 * eps;
        // Reward guesses made (each failed one costs up to 256 unpacked sweeps, and a reward
        // with zero-cost cycles may never pass one).
        let mut guesses = 0u32;
        let mut exact_tries = 0u32;
        let mut ovi_failed = false;
        // Exact fallback (issue 17): tried once, at the first stall.
        let mut rational_tried = false;
        let work = self.work(comp);
        let budget = self.opts.max_sweeps.min((self.opts.max_work / work).max(64));
        let node = |i: u32| comp.nodes[i as usize] as usize;
        // Node indices fit `u32` (there are fewer nodes than states).
        let identity: Vec<u32> = (0..comp.nodes.len()).map(|i| i as u32).collect();
        // Pack in `order` and load the bounds and choices in that order.
        let repack = |order: &[u32], lower: &[f64], upper: &[f64], policy: &[u32]| {
            let p = self.pack(comp, pos, order, lower, upper);
            let (lo, hi, pol) = (p.gather(lower), p.gather(upper), p.gather(policy));
            (p, lo, hi, pol)
        };
        // Probabilities flow from high values (near the target) to low ones, so a sweep in
        // descending order of the lower bound carries new information down the whole value
        // landscape instead of one state per sweep.
        let by_lower_desc = |order: &mut [u32], lower: &[f64]| order.sort_by(|&a, &b| lower[node(b)].total_cmp(&lower[node(a)]));
        let (mut packed, mut lo, mut hi, mut pol) = repack(&identity, lower, upper, &sol.policy);
        // Copy the packed values back into the per-state arrays.
        let store = |packed: &Packed, lo: &[f64], hi: &[f64], pol: &[u32], lower: &mut [f64], upper: &mut [f64], policy: &mut [u32]| {
            packed.scatter(lo, lower);
            packed.scatter(hi, upper);
            packed.scatter(pol, policy);
        };
        loop {
            sweeps += 1;
            // (From sweep 64 on: the first policy-iteration try, at `exact_after`, starts from
            // the greedy policy of the distance-ordered sweeps, which is the better start.)
            if has_upper && (sweeps.is_power_of_two() && sweeps >= 64 || sweeps.is_multiple_of(512)) {
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                let mut order = std::mem::take(&mut packed).node_at;
                by_lower_desc(&mut order, lower);
                (packed, lo, hi, pol) = repack(&order, lower, upper, &sol.policy);
            }
            let st = packed.sweep(&mut lo, false, None, Some(&mut pol));
            // Too large for exact policy iteration: a certified approximate policy value
            // replaces the slow creep of the lower bound (maximising) or of the upper bound
            // (minimising), once the sweeps' greedy policy has a direction everywhere.
            if has_upper && sweeps == self.opts.policy_after && (comp.nodes.len() > self.opts.exact_limit || exact_tries > 0) {
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                // The packed copy is rebuilt afterwards: free it while the solves run.
                let mut order = std::mem::take(&mut packed).node_at;
                if self.policy_bound(comp, pos, lower, upper, sol) {
                    by_lower_desc(&mut order, lower);
                    next_guess = sweeps + 1;
                }
                (packed, lo, hi, pol) = repack(&order, lower, upper, &sol.policy);
            }
            // The plain upper iteration is only a fallback (the guesses below usually close the
            // gap much sooner), so it runs on every 8th sweep.
            if has_upper && sweeps.is_multiple_of(8) {
                packed.sweep(&mut hi, true, Some(&lo), None);
            }
            let done = has_upper && lo.iter().zip(&hi).all(|(&l, &h)| met(l, h.max(l), eps));
            if done {
                break;
            }
            let (delta_lo, max_lo) = (st.delta, st.max);
            // Expected rewards have no upper iteration (no finite start): the optimistic guess
            // is their only upper bound short of policy iteration, for both directions.
            if sweeps >= next_guess && (has_upper || guesses < MAX_REWARD_GUESSES) && (delta_lo <= guess_tol * max_lo || delta_lo <= 1e-17)
            {
                guesses += 1;
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                let ok = if maximise && has_upper {
                    let ok = self.grouped_upper(comp, pos, &packed.node_at, lower, upper);
                    hi = packed.gather(upper);
                    ok
                } else {
                    packed.optimistic(&lo, &mut hi, eps, 256, |l, h| met(l, h, eps))
                };
                if ok {
                    method = if maximise && has_upper { Method::GroupCertificate } else { Method::OptimisticIteration };
                    break;
                }
                next_guess = sweeps + if maximise { 16 } else { sweeps.max(8) };
                // A failed guess means the lower bound was still far from the value: ask it
                // to settle further before the next one (Hartmanns & Kaminski's rule).
                guess_tol *= 0.5;
                ovi_failed = true;
            }
            let stalled =
                sweeps == self.opts.exact_after || std::mem::take(&mut ovi_failed) || sweeps.is_multiple_of(self.opts.stall_sweeps.max(1));
            let lower_settled = !has_upper && delta_lo <= eps * 1e-3 * max_lo;
            let may_exact = exact_tries < 2 && comp.nodes.len() <= self.opts.exact_limit;
            // Exact fallback (issue 17): a stalled component is solved with rational arithmetic.
            if (stalled || lower_settled) && !rational_tried && self.opts.exact_limit > 0 {
                rational_tried = true;
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                if self.exact_fallback(comp, pos, lower, upper, sol) {
                    (lo, hi, pol) = (packed.gather(lower), packed.gather(upper), packed.gather(&sol.policy));
                    break;
                }
            }
            if (stalled || lower_settled) && may_exact {
                store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
                let exact = self.exact(comp, pos, lower, upper, sol);
                (lo, hi, pol) = (packed.gather(lower), packed.gather(upper), packed.gather(&sol.policy));
                match exact {
                    Some(true) => {
                        sol.exact_components += 1;
                        method = Method::PolicyIteration;
                        break;
                    }
                    // A reward's policy iteration converged but an upper certificate failed:
                    // a second run would find the same policy, so it is not repeated.
                    Some(false) if !has_upper => exact_tries = 2,
                    _ => exact_tries += 1,
                }
            }
            if sweeps >= budget || (lower_settled && !may_exact) {
                sol.unknown_components += 1;
                break;
            }
        }
        store(&packed, &lo, &hi, &pol, lower, upper, &mut sol.policy);
        for &n in &comp.nodes {
            sol.method[n as usize] = method;
        }
        sol.sweeps += sweeps;
    }

    /// Pack the component in `order` (node indices) with its exits at their current bounds.
    /// `order` is a permutation of the node indices.
    fn pack(&self, comp: &Component, pos: &[u32], order: &[u32], lower: &[f64], upper: &[f64]) -> Packed {
        debug_assert_eq!(order.len(), comp.nodes.len());
        let mut position = vec![u32::MAX; comp.nodes.len()];
        for (p, &i) in order.iter().enumerate() {
            position[i as usize] = p as u32;
        }
        let states = order.iter().map(|&i| comp.nodes[i as usize]).collect();
        let cap = if self.cost.is_none() { 1.0 } else { f64::INFINITY };
        Packed::new(order.to_vec(), states, self.opt == OptDir::Max, cap, |p| {
            let i = order[p] as usize;
            self.node_choices(comp, i)
                .iter()
                .map(|&c| {
                    let trans = self
                        .mdp
                        .dist(c as usize)
                        .map(|(t, pr)| {
                            let r = self.rep(t);
                            let at_pos = self.local(pos, t).map(|i| position[i]);
                            (at_pos.ok_or((lower[r], upper[r])), pr)
                        })
                        .collect();
                    (c, self.cost(c as usize), trans)
                })
                .collect()
        })
    }

    /// Optimistic value iteration (Hartmanns & Kaminski 2020): guess an upper bound just above
    /// the converged lower bound and verify it by Gauss–Seidel sweeps from the guess, every
    /// update rounded up. A sweep in which no value increases proves the result a pre-fixpoint
    /// of the Bellman operator, `T(U) ≤ U`, hence an upper bound of its least fixpoint, the
    /// optimal value (Knaster–Tarski). On success the upper bounds
    /// are tightened and true is returned; otherwise (after at most `max_sweeps` sweeps) they
    /// are restored.
    pub(super) fn optimistic(&self, comp: &Component, lower: &[f64], upper: &mut [f64], max_sweeps: u64) -> bool {
        let eps = self.opts.epsilon;
        let saved: Vec<f64> = comp.nodes.iter().map(|&s| upper[s as usize]).collect();
        for &node in &comp.nodes {
            let s = node as usize;
            let l = lower[s];
            upper[s] = (l + eps * l + 1e-15).min(upper[s]).max(l);
        }
        for _ in 0..max_sweeps {
            let mut decreasing = true;
            let mut all_met = true;
            for (i, &node) in comp.nodes.iter().enumerate() {
                let s = node as usize;
                // Rounded up, so that "no value increased" proves `T(U) ≤ U` exactly.
                let h = self.update_up(comp, i, upper);
                if h > upper[s] {
                    decreasing = false;
                }
                all_met &= met(lower[s], h, eps);
                upper[s] = h;
            }
            if decreasing {
                for (&node, &old) in comp.nodes.iter().zip(&saved) {
                    let s = node as usize;
                    upper[s] = upper[s].min(old).max(lower[s]);
                }
                return all_met;
            }
        }
        for (&node, &old) in comp.nodes.iter().zip(&saved) {
            upper[node as usize] = old;
        }
        false
    }

    /// A component of one node: `x = opt_c (cost_c + self_c x + rest_c)` in closed form,
    /// `x = opt_c rest_c / (1 − self_c)`, with every sum enclosed and every division rounded
    /// outward ([`rounding`]): the bounds are exact when no operation rounded. (An optimal
    /// memoryless choice exists, so the optimum is the best choice's own fixpoint.)
    fn solve_single(&self, comp: &Component, node: usize, lower: &mut [f64], upper: &mut [f64], sol: &mut Solution) {
        let cap = if self.cost.is_none() { 1.0 } else { f64::INFINITY };
        let mut best_lo: Option<(f64, u32)> = None;
        let mut best_hi: Option<f64> = None;
        // The node has a usable choice (Component::validate), so both bests are set below.
        for &c in self.node_choices(comp, 0) {
            let cost = self.cost(c as usize);
            let dist = || self.mdp.dist(c as usize);
            let (self_lo, self_hi) = rounding::enclose(0.0, dist().filter(|&(t, _)| self.rep(t) == node).map(|(_, p)| (p, 1.0)));
            let exits = || dist().filter(|&(t, _)| self.rep(t) != node);
            let (rest_lo, _) = rounding::enclose(cost, exits().map(|(t, p)| (p, lower[self.rep(t)])));
            let (_, rest_hi) = rounding::enclose(cost, exits().map(|(t, p)| (p, upper[self.rep(t)])));
            // 1 − self: exact for self ≥ 1/2 (Sterbenz), otherwise within half an ulp.
            let den = |x: f64| 1.0 - x;
            let (den_lo, den_hi) = if self_hi < 0.5 {
                (rounding::next_down(den(self_hi)), rounding::next_up(den(self_lo)))
            } else {
                (den(self_hi), den(self_lo))
            };
            let (vl, vh) = if self_lo >= 1.0 {
                // The choice never leaves: probability 0; a reward never reaches the target, so
                // its value is infinite (its lower bound stays the least fixpoint's).
                match self.cost {
                    None => (0.0, 0.0),
                    Some(_) => (if cost > 0.0 { f64::INFINITY } else { 0.0 }, f64::INFINITY),
                }
            } else {
                let vl = if den_hi > 0.0 && rest_lo > 0.0 { rounding::div_down(rest_lo, den_hi) } else { 0.0 };
                let vh = if rest_hi <= 0.0 {
                    0.0
                } else if den_lo > 0.0 {
                    rounding::div_up(rest_hi, den_lo)
                } else {
                    f64::INFINITY
                };
                (vl, vh)
            };
            best_lo = match best_lo {
                Some((b, bc)) if !self.better(vl, b) => Some((b, bc)),
                _ => Some((vl, c)),
            };
            best_hi = Some(match best_hi {
                Some(b) if !self.better(vh, b) => b,
                _ => vh,
            });
        }
        let (Some((lo, c)), Some(hi)) = (best_lo, best_hi) else {
            unreachable!("a component node without a usable choice (Component::validate)");
        };
        let lo = lo.clamp(0.0, cap).max(lower[node]);
        lower[node] = lo;
        upper[node] = hi.min(cap).min(upper[node]).max(lo);
        sol.policy[node] = c;
        sol.method[node] = Method::ClosedForm;
    }
}
