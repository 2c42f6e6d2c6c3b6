//! The LP against independent references: hand-computed optima, and on small random MDPs
//! brute force over every deterministic policy and a fine grid of one-state randomisations
//! (lower bounds on the optimum), plus the Lagrangian dual bound
//! `min_λ max_π (reach − λ·unsafe) + λ·b` over deterministic policies (an upper bound on the optimum over *all* policies, since
//! weighted reachability has a deterministic optimal policy). Policies are evaluated by
//! Gaussian elimination on their chains, independently of the LP.

use super::*;
use proptest::prelude::*;
use safespec_compiler::mdp::{Label, StateLayout, VarKind};

/// An MDP over states `0..n` (`x = index`), state 0 initial; `choices[s]` lists each choice's
/// `(successor, weight)` pairs (weights normalised here); action `aK` is the K-th choice.
fn mdp(choices: &[Vec<Vec<(usize, f64)>>], goal: &[bool], unsafe_set: &[bool]) -> Mdp {
    let n = choices.len();
    let mut m = Mdp {
        choice_start: vec![0],
        trans_start: vec![0],
        succ: Vec::new(),
        prob: Vec::new(),
        choice_action: Vec::new(),
        actions: vec!["a0".into(), "a1".into(), "a2".into()],
        initial: vec![0],
        layout: StateLayout::new(vec![("x".into(), 0, n as u64, VarKind::Int)]),
        codes: (0..n as u64).collect(),
        labels: vec![Label { name: "unsafe".into(), states: unsafe_set.to_vec() }, Label { name: "goal".into(), states: goal.to_vec() }],
        rewards: Vec::new(),
        deadlocks: 0,
    };
    for cs in choices {
        for (k, d) in cs.iter().enumerate() {
            let total: f64 = d.iter().map(|x| x.1).sum();
            let mut merged: Vec<(usize, f64)> = Vec::new();
            for &(t, w) in d {
                match merged.iter_mut().find(|x| x.0 == t) {
                    Some(x) => x.1 += w / total,
                    None => merged.push((t, w / total)),
                }
            }
            merged.sort_by_key(|x| x.0);
            for (t, p) in merged {
                m.succ.push(t as u32);
                m.prob.push(p);
            }
            m.trans_start.push(m.succ.len() as u32);
            m.choice_action.push(k as u32);
        }
        m.choice_start.push(m.choice_action.len() as u32);
    }
    m.validate().unwrap();
    m
}

/// `(P(reach goal before unsafe), P(reach unsafe before goal))` from state 0 under `pi`
/// (per state, a distribution over its choices; targets absorbing), by Gaussian elimination
/// on the states that can reach a target in the chain.
fn evaluate(m: &Mdp, pi: &[Vec<(usize, f64)>], goal: &[bool], unsafe_set: &[bool]) -> (f64, f64) {
    let n = m.num_states();
    let target = |s: usize| goal[s] || unsafe_set[s];
    let mut p = vec![vec![0.0; n]; n];
    for s in 0..n {
        if target(s) {
            continue;
        }
        for &(c, w) in &pi[s] {
            for (t, q) in m.dist(c) {
                p[s][t] += w * q;
            }
        }
    }
    // States that reach a target with positive probability in the chain.
    let mut reach: Vec<bool> = (0..n).map(target).collect();
    loop {
        let mut changed = false;
        for s in 0..n {
            if !reach[s] && (0..n).any(|t| p[s][t] > 0.0 && reach[t]) {
                reach[s] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let solve_for = |tgt: &dyn Fn(usize) -> bool| -> f64 {
        let idx: Vec<usize> = (0..n).filter(|&s| reach[s] && !target(s)).collect();
        let k = idx.len();
        let mut a = vec![vec![0.0; k + 1]; k];
        for (i, &s) in idx.iter().enumerate() {
            a[i][i] += 1.0;
            for (t, &q) in p[s].iter().enumerate() {
                if tgt(t) {
                    a[i][k] += q;
                } else if let Some(j) = idx.iter().position(|&u| u == t) {
                    a[i][j] -= q;
                }
            }
        }
        for c in 0..k {
            let piv = (c..k).max_by(|x, y| a[*x][c].abs().total_cmp(&a[*y][c].abs())).unwrap();
            a.swap(c, piv);
            let pivot = a[c].clone();
            assert!(pivot[c].abs() > 1e-12, "singular chain system");
            for (r, row) in a.iter_mut().enumerate() {
                if r != c {
                    let f = row[c] / pivot[c];
                    for (x, q) in row.iter_mut().zip(&pivot).skip(c) {
                        *x -= f * q;
                    }
                }
            }
        }
        match idx.iter().position(|&u| u == 0) {
            Some(i) => a[i][k] / a[i][i],
            None => f64::from(u8::from(tgt(0))),
        }
    };
    let g = solve_for(&|t| goal[t] && !unsafe_set[t]);
    let u = solve_for(&|t| unsafe_set[t]);
    (g, u)
}

/// Every deterministic policy over the non-target states (targets get their first choice).
fn deterministic(m: &Mdp, goal: &[bool], unsafe_set: &[bool]) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new()];
    for s in 0..m.num_states() {
        let cs: Vec<usize> = if goal[s] || unsafe_set[s] { vec![m.choices(s).start] } else { m.choices(s).collect() };
        out = out.into_iter().flat_map(|t| cs.iter().map(move |&c| [t.clone(), vec![c]].concat())).collect();
    }
    out
}

fn as_dist(table: &[usize]) -> Vec<Vec<(usize, f64)>> {
    table.iter().map(|&c| vec![(c, 1.0)]).collect()
}

/// The best feasible reach over deterministic policies and, for each of them, every
/// randomisation of one state between its choice and another in steps of `1 / grid`; `None`
/// when none is feasible. (A constrained optimum randomises in at most one state: a vertex of
/// the LP has at most one more positive variable than flow rows.)
fn brute_best(m: &Mdp, goal: &[bool], unsafe_set: &[bool], bound: f64, grid: u32) -> Option<f64> {
    let mut best: Option<f64> = None;
    let mut consider = |(g, u): (f64, f64)| {
        if u <= bound + 1e-12 {
            best = Some(best.map_or(g, |b: f64| b.max(g)));
        }
    };
    for t in deterministic(m, goal, unsafe_set) {
        consider(evaluate(m, &as_dist(&t), goal, unsafe_set));
        for s in 0..m.num_states() {
            if goal[s] || unsafe_set[s] {
                continue;
            }
            for other in m.choices(s).filter(|&c| c > t[s]) {
                for k in 1..grid {
                    let w = f64::from(k) / f64::from(grid);
                    let mut pi = as_dist(&t);
                    pi[s] = vec![(t[s], 1.0 - w), (other, w)];
                    consider(evaluate(m, &pi, goal, unsafe_set));
                }
            }
        }
    }
    best
}

/// The Lagrangian dual bound, minimised over λ ≥ 0 by golden-section search (the function is
/// convex); any λ gives an upper bound on the constrained optimum.
fn dual_bound(points: &[(f64, f64)], bound: f64) -> f64 {
    let u = |l: f64| points.iter().map(|(g, u)| g - l * (u - bound)).fold(f64::NEG_INFINITY, f64::max);
    let (mut lo, mut hi) = (0.0f64, 1e4f64);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..200 {
        let a = hi - phi * (hi - lo);
        let b = lo + phi * (hi - lo);
        if u(a) <= u(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    u(0.5 * (lo + hi)).min(u(0.0))
}

fn policy_dists(m: &Mdp, sol: &ConstrainedSolution) -> Vec<Vec<(usize, f64)>> {
    (0..m.num_states()).map(|s| sol.policy[s].clone().unwrap_or_else(|| vec![(m.choices(s).start, 1.0)])).collect()
}

fn settings() -> ConstrainedSettings {
    ConstrainedSettings::default()
}

#[test]
fn a_risky_and_a_safe_exit_are_mixed_to_meet_the_bound() {
    // s0: `risky` 0.9 goal / 0.1 unsafe; `slow` 0.2 goal / 0.8 to a dead end (s3).
    let goal = [false, true, false, false];
    let bad = [false, false, true, false];
    let m = mdp(
        &[vec![vec![(1, 0.9), (2, 0.1)], vec![(1, 0.2), (3, 0.8)]], vec![vec![(1, 1.0)]], vec![vec![(2, 1.0)]], vec![vec![(3, 1.0)]]],
        &goal,
        &bad,
    );
    let sol = solve(&m, &goal, &bad, Goal::MaxReach { bound: 0.05 }, &settings()).unwrap();
    // Half risky: reach 0.45 + 0.1 = 0.55, unsafe 0.05 (less the margin).
    assert!((sol.reach - 0.55).abs() < 1e-5, "{sol:?}");
    assert!(sol.unsafe_prob <= 0.05 + 1e-9);
    assert_eq!(sol.randomised_states, 1);
    assert!(sol.attains);
    let (g, u) = evaluate(&m, &policy_dists(&m, &sol), &goal, &bad);
    assert!((g - sol.reach).abs() < 1e-6 && u <= 0.05 + 1e-9, "{g} {u}");
    // Unconstrained: all risky.
    let sol = solve(&m, &goal, &bad, Goal::MaxReach { bound: 1.0 }, &settings()).unwrap();
    assert!((sol.reach - 0.9).abs() < 1e-6);
    assert_eq!(sol.policy[0].as_ref().unwrap().len(), 1);
    // The smallest achievable unsafe probability is 0 (all slow).
    let min = solve(&m, &goal, &bad, Goal::MinUnsafe, &settings()).unwrap();
    assert!(min.unsafe_prob < 1e-7, "{min:?}");
}

#[test]
fn infeasible_bounds_are_typed_errors_with_the_minimum() {
    // Every action risks 0.2 or more.
    let goal = [false, true, false];
    let bad = [false, false, true];
    let m = mdp(&[vec![vec![(1, 0.8), (2, 0.2)], vec![(1, 0.5), (2, 0.5)]], vec![vec![(1, 1.0)]], vec![vec![(2, 1.0)]]], &goal, &bad);
    match solve(&m, &goal, &bad, Goal::MaxReach { bound: 0.1 }, &settings()) {
        Err(ConstrainedError::Infeasible { bound, minimum }) => {
            assert_eq!(bound, 0.1);
            assert!((minimum - 0.2).abs() < 1e-6, "{minimum}");
        }
        other => panic!("{other:?}"),
    }
    // An unsafe initial state: nothing meets a bound below 1.
    let m2 = mdp(&[vec![vec![(0, 1.0)]]], &[false], &[true]);
    assert!(matches!(solve(&m2, &[false], &[true], Goal::MaxReach { bound: 0.5 }, &settings()), Err(ConstrainedError::Infeasible { .. })));
    let ok = solve(&m2, &[false], &[true], Goal::MaxReach { bound: 1.0 }, &settings()).unwrap();
    assert_eq!((ok.reach, ok.unsafe_prob), (0.0, 1.0));
    // Bad input.
    for b in [f64::NAN, -0.1, 1.5, f64::INFINITY] {
        assert!(matches!(solve(&m, &goal, &bad, Goal::MaxReach { bound: b }, &settings()), Err(ConstrainedError::Invalid(_))));
    }
    assert!(matches!(solve(&m, &goal[..2], &bad, Goal::MaxReach { bound: 0.5 }, &settings()), Err(ConstrainedError::Invalid(_))));
    let bad_settings = ConstrainedSettings { tolerance: f64::NAN, ..settings() };
    assert!(matches!(solve(&m, &goal, &bad, Goal::MaxReach { bound: 0.5 }, &bad_settings), Err(ConstrainedError::Invalid(_))));
}

#[test]
fn waiting_forever_is_an_option_the_lp_keeps() {
    // s0 may `wait` (self-loop) or `go` (0.5 goal / 0.5 unsafe). Staying forever has
    // P(unsafe) = 0, so every bound is feasible; with b = 0.1 the optimum over all policies is
    // 0.1 (go once with probability 0.2, then wait), which needs memory.
    let goal = [false, true, false];
    let bad = [false, false, true];
    let m = mdp(&[vec![vec![(0, 1.0)], vec![(1, 0.5), (2, 0.5)]], vec![vec![(1, 1.0)]], vec![vec![(2, 1.0)]]], &goal, &bad);
    let sol = solve(&m, &goal, &bad, Goal::MaxReach { bound: 0.1 }, &settings()).unwrap();
    assert!((sol.reach - 0.1).abs() < 1e-5, "{sol:?}");
    assert!(!sol.attains && sol.stay_mass > 0.7);
    let sol = solve(&m, &goal, &bad, Goal::MaxReach { bound: 0.0 }, &settings()).unwrap();
    assert!(sol.reach < 1e-6);
    // With b = 0 the extracted policy waits: P(unsafe) = 0 exactly.
    let (_, u) = evaluate(&m, &policy_dists(&m, &sol), &goal, &bad);
    assert_eq!(u, 0.0);
}

/// Per state, its choices' `(successor, weight)` lists.
type Choices = Vec<Vec<Vec<(usize, f64)>>>;

/// A random MDP: 2..=6 states, 1..=3 choices each, 1..=3 successors with integer weights.
fn arb_case() -> impl Strategy<Value = (Choices, Vec<bool>, Vec<bool>)> {
    (2usize..=6)
        .prop_flat_map(|n| {
            let choice = prop::collection::vec((0..n, 1u32..=4).prop_map(|(t, w)| (t, f64::from(w))), 1..=3);
            let state = prop::collection::vec(choice, 1..=3);
            (prop::collection::vec(state, n), prop::collection::vec(0u8..6, n))
        })
        .prop_map(|(choices, kinds)| {
            // State 0 is never a target; kind 0 = goal, 1 = unsafe, 2 = both, else neither.
            let goal: Vec<bool> = kinds.iter().enumerate().map(|(s, k)| s > 0 && (*k == 0 || *k == 2)).collect();
            let bad: Vec<bool> = kinds.iter().enumerate().map(|(s, k)| s > 0 && (*k == 1 || *k == 2)).collect();
            (choices, goal, bad)
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn the_lp_matches_brute_force_on_small_random_mdps((choices, goal, bad) in arb_case(), bound_pct in 0u32..=100) {
        let m = mdp(&choices, &goal, &bad);
        let bound = f64::from(bound_pct) / 100.0;
        let points: Vec<(f64, f64)> = deterministic(&m, &goal, &bad).iter().map(|t| evaluate(&m, &as_dist(t), &goal, &bad)).collect();
        let min_unsafe = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let lp = solve(&m, &goal, &bad, Goal::MaxReach { bound }, &settings());
        match lp {
            Err(ConstrainedError::Infeasible { minimum, .. }) => {
                // Infeasible exactly when every policy's unsafe probability exceeds the bound
                // (the minimum is attained by a deterministic policy).
                prop_assert!(min_unsafe > bound - 2e-6, "infeasible, yet a policy has unsafe {min_unsafe} <= {bound}");
                prop_assert!((minimum - min_unsafe).abs() < 1e-6, "reported minimum {minimum} vs {min_unsafe}");
            }
            Err(e) => prop_assert!(false, "solver error {e}"),
            Ok(sol) => {
                prop_assert!(min_unsafe <= bound + 1e-7, "feasible, yet every policy has unsafe >= {min_unsafe} > {bound}");
                prop_assert!(sol.reach.is_finite() && sol.unsafe_prob <= bound + 1e-7, "{sol:?}");
                let upper = dual_bound(&points, bound);
                prop_assert!(sol.reach <= upper + 1e-6, "LP {} above the dual bound {upper}", sol.reach);
                if let Some(best) = brute_best(&m, &goal, &bad, bound - 2e-6, 50) {
                    prop_assert!(sol.reach >= best - 1e-6, "LP {} below an enumerated feasible policy {best}", sol.reach);
                }
                let (g, u) = evaluate(&m, &policy_dists(&m, &sol), &goal, &bad);
                if sol.attains {
                    prop_assert!((g - sol.reach).abs() < 1e-5, "extracted policy reaches {g}, LP says {}", sol.reach);
                    prop_assert!(u <= bound + 1e-7, "extracted policy has unsafe {u} > {bound}");
                }
                // Without stay variables every run must reach a target: a restriction of the
                // stationary policies, so the value is a lower bound that the policy attains.
                let no_stay = ConstrainedSettings { stay: false, ..settings() };
                if let Ok(ns) = solve(&m, &goal, &bad, Goal::MaxReach { bound }, &no_stay) {
                    prop_assert!(ns.attains && ns.reach <= sol.reach + 1e-6, "{ns:?} vs {sol:?}");
                    let (g, u) = evaluate(&m, &policy_dists(&m, &ns), &goal, &bad);
                    prop_assert!((g - ns.reach).abs() < 1e-5 && u <= bound + 1e-7, "no-stay policy: {g} / {u} vs {ns:?}");
                }
            }
        }
    }
}
