//! Random small MDPs against an independent brute-force reference: enumerate every memoryless
//! deterministic policy, solve each induced Markov chain exactly with a dense linear solve,
//! and take the optimum. Bounded reachability is checked against an enumeration of every
//! step-dependent deterministic policy.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use safespec_compiler::mdp::{Label, Mdp, OptDir, StateLayout, VarKind, NO_ACTION};
use safespec_verifier::classes::{classify, Class};
use safespec_verifier::graph::Preds;
use safespec_verifier::solve::{bounded_reach, reach, Reach, SolveOptions, Status};

/// A random MDP: per state 1..=3 choices, each over 1..=3 successors with weights.
fn arb_mdp() -> impl Strategy<Value = (Mdp, Vec<bool>, Vec<bool>)> {
    (2usize..=5).prop_flat_map(|n| {
        let choice = prop::collection::vec((0..n, 1u32..=4), 1..=3);
        let state = prop::collection::vec(choice, 1..=3);
        (
            prop::collection::vec(state, n),
            prop::collection::vec(prop::bool::weighted(0.25), n),
            prop::collection::vec(prop::bool::weighted(0.8), n),
        )
            .prop_map(move |(states, target, stay)| {
                let mut m = Mdp {
                    choice_start: vec![0],
                    trans_start: vec![0],
                    succ: vec![],
                    prob: vec![],
                    choice_action: vec![],
                    actions: vec![],
                    initial: vec![0],
                    layout: StateLayout::new(vec![("s".into(), 0, n as u64, VarKind::Int)]),
                    codes: (0..n as u64).collect(),
                    labels: vec![Label { name: "target".into(), states: target.clone() }],
                    rewards: vec![],
                    deadlocks: 0,
                };
                for chs in &states {
                    for ch in chs {
                        let mut d: Vec<(u32, f64)> = Vec::new();
                        let total: u32 = ch.iter().map(|(_, w)| w).sum();
                        for &(t, w) in ch {
                            let p = f64::from(w) / f64::from(total);
                            match d.iter_mut().find(|(u, _)| *u == t as u32) {
                                Some(e) => e.1 += p,
                                None => d.push((t as u32, p)),
                            }
                        }
                        for (t, p) in d {
                            m.succ.push(t);
                            m.prob.push(p);
                        }
                        m.trans_start.push(m.succ.len() as u32);
                        m.choice_action.push(NO_ACTION);
                    }
                    m.choice_start.push(m.choice_action.len() as u32);
                }
                (m, target, stay)
            })
    })
}

/// Exact probability of `stay U target` in the chain induced by `policy` (choice per state).
fn chain_value(m: &Mdp, policy: &[usize], stay: &[bool], target: &[bool]) -> Vec<f64> {
    let n = m.num_states();
    // States that can reach the target through stay states in the induced graph.
    let mut can = target.to_vec();
    loop {
        let mut changed = false;
        for s in 0..n {
            if !can[s] && stay[s] && m.dist(policy[s]).any(|(t, _)| can[t]) {
                can[s] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let mut a = DMatrix::<f64>::identity(n, n);
    let mut b = DVector::<f64>::zeros(n);
    for s in 0..n {
        if target[s] {
            b[s] = 1.0;
        } else if can[s] {
            for (t, p) in m.dist(policy[s]) {
                a[(s, t)] -= p;
            }
        }
    }
    let x = a.lu().solve(&b).unwrap();
    x.iter().copied().collect()
}

fn all_policies(m: &Mdp) -> Vec<Vec<usize>> {
    let mut out = vec![vec![]];
    for s in 0..m.num_states() {
        let mut next = Vec::new();
        for p in &out {
            for c in m.choices(s) {
                let mut q = p.clone();
                q.push(c);
                next.push(q);
            }
        }
        out = next;
    }
    out
}

fn brute(m: &Mdp, stay: &[bool], target: &[bool], max: bool) -> Vec<f64> {
    let n = m.num_states();
    let mut best = vec![if max { f64::NEG_INFINITY } else { f64::INFINITY }; n];
    for pol in all_policies(m) {
        let v = chain_value(m, &pol, stay, target);
        for s in 0..n {
            best[s] = if max { best[s].max(v[s]) } else { best[s].min(v[s]) };
        }
    }
    best
}

/// Bounded reachability by enumerating step-dependent deterministic policies.
fn brute_bounded(m: &Mdp, stay: &[bool], target: &[bool], k: u32, max: bool) -> Vec<f64> {
    fn go(m: &Mdp, s: usize, stay: &[bool], target: &[bool], k: u32, max: bool) -> f64 {
        if target[s] {
            return 1.0;
        }
        if k == 0 || !stay[s] {
            return 0.0;
        }
        let vals = m.choices(s).map(|c| m.dist(c).map(|(t, p)| p * go(m, t, stay, target, k - 1, max)).sum::<f64>());
        if max {
            vals.fold(f64::NEG_INFINITY, f64::max)
        } else {
            vals.fold(f64::INFINITY, f64::min)
        }
    }
    (0..m.num_states()).map(|s| go(m, s, stay, target, k, max)).collect()
}

fn check(m: &Mdp, stay: Option<&[bool]>, target: &[bool], max: bool) -> Result<(), TestCaseError> {
    let n = m.num_states();
    let all = vec![true; n];
    let st = stay.unwrap_or(&all);
    let expect = brute(m, st, target, max);
    let opt = if max { OptDir::Max } else { OptDir::Min };
    // Default tuning, and policy iteration with direct solves forced after the first sweep.
    for exact_after in [SolveOptions::default().exact_after, 1] {
        let opts = SolveOptions { epsilon: 1e-12, exact_after, ..SolveOptions::default() };
        let sol = reach(m, &Preds::new(m), &Reach { stay, target, opt }, &opts);
        for s in 0..n {
            let iv = sol.at(s);
            prop_assert!(iv.status != Status::Unknown, "state {s} unknown: {iv:?}");
            prop_assert!(iv.lower <= expect[s] + 1e-9 && expect[s] <= iv.upper + 1e-9, "state {s}: {iv:?} vs {}", expect[s]);
            prop_assert!((iv.estimate() - expect[s]).abs() <= 1e-9, "state {s}: {} vs {}", iv.estimate(), expect[s]);
        }
    }
    // Iteration only (no direct solves), so the upper bounds come from the verified guesses
    // (flat-group guesses for Pmax, optimistic ones for Pmin): they must still enclose the truth.
    // With `policy_after: 1` the lower bound comes from a certified approximate policy value.
    for (epsilon, policy_after) in [(1e-6, 64), (1e-3, 64), (1e-6, 1), (1e-3, 1)] {
        let opts = SolveOptions { epsilon, exact_limit: 0, policy_after, ..SolveOptions::default() };
        let sol = reach(m, &Preds::new(m), &Reach { stay, target, opt }, &opts);
        for s in 0..n {
            let iv = sol.at(s);
            prop_assert!(
                iv.lower <= expect[s] + 1e-12 && expect[s] <= iv.upper + 1e-12,
                "state {s} (eps {epsilon}, policy after {policy_after}): {iv:?} vs {}",
                expect[s]
            );
            if iv.status != Status::Unknown {
                prop_assert!(
                    (iv.estimate() - expect[s]).abs() <= 2.0 * epsilon * expect[s].max(1e-12) + 1e-12,
                    "state {s}: {iv:?} vs {}",
                    expect[s]
                );
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn eventually_matches_brute_force((m, target, _stay) in arb_mdp()) {
        check(&m, None, &target, true)?;
        check(&m, None, &target, false)?;
    }

    #[test]
    fn reach_avoid_matches_brute_force((m, target, stay) in arb_mdp()) {
        check(&m, Some(&stay), &target, true)?;
        check(&m, Some(&stay), &target, false)?;
    }

    /// Seed 5.1 with threshold δ: unsafe = labelled or `Pmin(F unsafe) >= 1 - δ`; critical = not
    /// unsafe and some action enters an unsafe-class state with probability `> δ`; safe otherwise.
    #[test]
    fn classes_match_brute_force((m, unsafe_set, _stay) in arb_mdp(), delta in prop::sample::select(vec![0.01, 0.1, 0.3])) {
        let n = m.num_states();
        let all = vec![true; n];
        let pmin = brute(&m, &all, &unsafe_set, false);
        // Skip draws on a threshold, where rounding decides.
        prop_assume!(pmin.iter().all(|p| (p - (1.0 - delta)).abs() > 1e-9));
        let is_unsafe: Vec<bool> = (0..n).map(|s| unsafe_set[s] || pmin[s] >= 1.0 - delta).collect();
        let risk: Vec<f64> = (0..m.num_choices()).map(|c| m.dist(c).filter(|(t, _)| is_unsafe[*t]).map(|(_, p)| p).sum()).collect();
        prop_assume!(risk.iter().all(|r| (r - delta).abs() > 1e-9));
        let c = classify(&m, &unsafe_set, None, delta, delta, &SolveOptions::default());
        for s in 0..n {
            let want = if is_unsafe[s] {
                Class::Unsafe
            } else if m.choices(s).any(|ch| risk[ch] > delta) {
                Class::Critical
            } else {
                Class::Safe
            };
            prop_assert_eq!(c.classes[s], want, "state {} (pmin {})", s, pmin[s]);
        }
    }

    #[test]
    fn bounded_matches_brute_force((m, target, stay) in arb_mdp(), k in 0u32..4) {
        for max in [true, false] {
            let expect = brute_bounded(&m, &stay, &target, k, max);
            let opt = if max { OptDir::Max } else { OptDir::Min };
            let sol = bounded_reach(&m, &Reach { stay: Some(&stay), target: &target, opt }, k);
            for s in 0..m.num_states() {
                prop_assert!((sol.at(s).estimate() - expect[s]).abs() <= 1e-12);
            }
        }
    }
}
