//! Outward rounding: the reported `[lower, upper]` must contain the *exact* value of the
//! model's equations, checked in exact rational arithmetic (`num-rational`), never with a
//! floating-point tolerance.
//!
//! The reference is independent of the solver: every memoryless deterministic policy is
//! enumerated, its chain solved by Gaussian elimination over big rationals (each
//! floating-point probability converted exactly), and the optimum taken per state. Hand
//! models with short fractions as values (chains, gambler's ruin, Haddad–Monmege) check the
//! reference itself against their closed forms.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, clippy::needless_range_loop)]

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, Zero};
use proptest::prelude::*;
use safespec_compiler::mdp::{self, BuildOptions, Label, Mdp, OptDir, StateLayout, VarKind, NO_ACTION};
use safespec_verifier::graph::Preds;
use safespec_verifier::solve::{bounded_reach, reach, Quantity, Reach, SolveOptions, Status};

/// A float as the exact rational it is.
fn q(x: f64) -> BigRational {
    BigRational::from_float(x).unwrap()
}

fn frac(a: i64, b: i64) -> BigRational {
    BigRational::new(BigInt::from(a), BigInt::from(b))
}

/// Whether `[lower, upper]` contains `exact` (an infinite upper bound contains everything).
fn contains(iv: &Quantity, exact: &BigRational) -> bool {
    q(iv.lower) <= *exact && (iv.upper == f64::INFINITY || *exact <= q(iv.upper))
}

/// An MDP from per state, per choice, `(successor, probability)` lists; state 0 is initial.
fn mdp_from(states: &[Vec<Vec<(u32, f64)>>], target: &[bool]) -> Mdp {
    let n = states.len();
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
        labels: vec![Label { name: "target".into(), states: target.to_vec() }],
        rewards: vec![],
        deadlocks: 0,
    };
    for chs in states {
        for ch in chs {
            for &(t, p) in ch {
                m.succ.push(t);
                m.prob.push(p);
            }
            m.trans_start.push(m.succ.len() as u32);
            m.choice_action.push(NO_ACTION);
        }
        m.choice_start.push(m.choice_action.len() as u32);
    }
    assert_eq!(m.validate(), Ok(()));
    m
}

/// Solve `a x = b` exactly (a non-singular).
fn gauss(mut a: Vec<Vec<BigRational>>, mut b: Vec<BigRational>) -> Vec<BigRational> {
    let n = b.len();
    for col in 0..n {
        let piv = (col..n).find(|&r| !a[r][col].is_zero()).expect("singular system");
        a.swap(col, piv);
        b.swap(col, piv);
        for r in 0..n {
            if r != col && !a[r][col].is_zero() {
                let f = &a[r][col] / &a[col][col];
                for k in col..n {
                    let d = &f * &a[col][k];
                    a[r][k] -= d;
                }
                let d = &f * &b[col];
                b[r] -= d;
            }
        }
    }
    (0..n).map(|i| &b[i] / &a[i][i]).collect()
}

/// Exact probability of `stay U target` in the chain of `policy` (a choice per state).
fn chain_exact(m: &Mdp, policy: &[usize], stay: &[bool], target: &[bool]) -> Vec<BigRational> {
    let n = m.num_states();
    let mut can = target.to_vec();
    loop {
        let mut changed = false;
        for s in 0..n {
            if !can[s] && stay[s] && m.dist(policy[s]).any(|(t, p)| p > 0.0 && can[t]) {
                can[s] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let mut a = vec![vec![BigRational::zero(); n]; n];
    let mut b = vec![BigRational::zero(); n];
    for s in 0..n {
        a[s][s] = BigRational::one();
        if target[s] {
            b[s] = BigRational::one();
        } else if can[s] {
            for (t, p) in m.dist(policy[s]) {
                a[s][t] -= q(p);
            }
        }
    }
    gauss(a, b)
}

/// The optimum over every memoryless deterministic policy, per state (exact).
fn brute_exact(m: &Mdp, stay: &[bool], target: &[bool], max: bool) -> Vec<BigRational> {
    let n = m.num_states();
    let mut policies: Vec<Vec<usize>> = vec![vec![]];
    for s in 0..n {
        policies = policies.into_iter().flat_map(|p| m.choices(s).map(move |c| [p.clone(), vec![c]].concat())).collect();
    }
    let mut best: Option<Vec<BigRational>> = None;
    for pol in policies {
        let v = chain_exact(m, &pol, stay, target);
        best = Some(match best {
            None => v,
            Some(b) => b.into_iter().zip(v).map(|(x, y)| if (y > x) == max && y != x { y } else { x }).collect(),
        });
    }
    best.unwrap()
}

/// Exact step-bounded reachability by backward induction (memoryless per step suffices).
fn bounded_exact(m: &Mdp, stay: &[bool], target: &[bool], k: u32, max: bool) -> Vec<BigRational> {
    let n = m.num_states();
    let mut x: Vec<BigRational> = (0..n).map(|s| if target[s] { BigRational::one() } else { BigRational::zero() }).collect();
    for _ in 0..k {
        x = (0..n)
            .map(|s| {
                if target[s] {
                    return BigRational::one();
                }
                if !stay[s] {
                    return BigRational::zero();
                }
                let vals = m.choices(s).map(|c| m.dist(c).fold(BigRational::zero(), |acc, (t, p)| acc + q(p) * &x[t]));
                vals.reduce(|a, b| if (b > a) == max { b } else { a }).unwrap()
            })
            .collect();
    }
    x
}

/// Random small MDPs. Each distribution is in sixteenths (its floats sum to exactly 1, so the
/// float model is a true probability model and graph-decided 0/1 values are exact for it);
/// the values are rationals with arbitrary denominators (thirds, sevenths, …), so the
/// solver's products and sums round all the same.
fn arb_mdp() -> impl Strategy<Value = (Mdp, Vec<bool>, Vec<bool>)> {
    (2usize..=5).prop_flat_map(|n| {
        let choice = (prop::collection::vec((0..n, 1u32..=5), 0..=2), 0..n);
        let state = prop::collection::vec(choice, 1..=3);
        (
            prop::collection::vec(state, n),
            prop::collection::vec(prop::bool::weighted(0.25), n),
            prop::collection::vec(prop::bool::weighted(0.8), n),
        )
            .prop_map(move |(states, target, stay)| {
                let lists: Vec<Vec<Vec<(u32, f64)>>> = states
                    .iter()
                    .map(|chs| {
                        chs.iter()
                            .map(|(ch, last)| {
                                // The last successor takes the rest of the 16 (at least 6).
                                let rest = 16 - ch.iter().map(|(_, w)| w).sum::<u32>();
                                let mut d: Vec<(u32, f64)> = Vec::new();
                                for &(t, w) in ch.iter().chain(std::iter::once(&(*last, rest))) {
                                    let p = f64::from(w) / 16.0;
                                    match d.iter_mut().find(|(u, _)| *u == t as u32) {
                                        Some(e) => e.1 += p,
                                        None => d.push((t as u32, p)),
                                    }
                                }
                                d
                            })
                            .collect()
                    })
                    .collect();
                (mdp_from(&lists, &target), target, stay)
            })
    })
}

/// Every state's bounds contain the exact value, under several tunings: the default, direct
/// solves forced early, and iteration only (no direct solves; with and without a certified
/// approximate policy value from the first sweep).
fn check_contains(m: &Mdp, stay: Option<&[bool]>, target: &[bool], max: bool) -> Result<(), TestCaseError> {
    let n = m.num_states();
    let all = vec![true; n];
    let exact = brute_exact(m, stay.unwrap_or(&all), target, max);
    let opt = if max { OptDir::Max } else { OptDir::Min };
    let tunings = [
        SolveOptions::default(),
        SolveOptions { epsilon: 1e-12, exact_after: 1, ..SolveOptions::default() },
        SolveOptions { epsilon: 1e-12, ..SolveOptions::default() },
        SolveOptions { exact_limit: 0, ..SolveOptions::default() },
        SolveOptions { exact_limit: 0, policy_after: 1, ..SolveOptions::default() },
        SolveOptions { epsilon: 1e-3, exact_limit: 0, policy_after: 1, ..SolveOptions::default() },
    ];
    for (k, opts) in tunings.iter().enumerate() {
        let sol = reach(m, &Preds::new(m), &Reach { stay, target, opt }, opts);
        for s in 0..n {
            let iv = sol.at(s);
            prop_assert!(contains(&iv, &exact[s]), "tuning {k}, state {s}: {iv:?} does not contain {}", exact[s]);
            if iv.status == Status::Unknown {
                prop_assert!(iv.value.is_none());
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 100, ..ProptestConfig::default() })]

    #[test]
    fn eventually_bounds_contain_the_exact_value((m, target, _stay) in arb_mdp()) {
        check_contains(&m, None, &target, true)?;
        check_contains(&m, None, &target, false)?;
    }

    #[test]
    fn reach_avoid_bounds_contain_the_exact_value((m, target, stay) in arb_mdp()) {
        check_contains(&m, Some(&stay), &target, true)?;
        check_contains(&m, Some(&stay), &target, false)?;
    }

    #[test]
    fn bounded_bounds_contain_the_exact_value((m, target, stay) in arb_mdp(), k in 0u32..5) {
        for max in [true, false] {
            let exact = bounded_exact(&m, &stay, &target, k, max);
            let opt = if max { OptDir::Max } else { OptDir::Min };
            let sol = bounded_reach(&m, &Reach { stay: Some(&stay), target: &target, opt }, k);
            for s in 0..m.num_states() {
                let iv = sol.at(s);
                prop_assert!(contains(&iv, &exact[s]), "k {k}, state {s}: {iv:?} vs {}", exact[s]);
                prop_assert!(iv.upper - iv.lower <= 1e-12, "{iv:?}");
            }
        }
    }
}

/// Haddad–Monmege (2014, Fig. 3 style): a chain `0 … N−1` where each step advances with 1/2
/// and falls back to 0 with 1/2; from `N − 1` the target `N` is reached with `p`, the sink
/// `N + 1` with `1 − p`. Every chain state reaches `N − 1` almost surely, so the value is
/// exactly `p` — while value iteration needs ~2^N steps per unit of progress.
fn haddad_monmege(n: u32, p: f64) -> (Mdp, Vec<bool>) {
    let mut states: Vec<Vec<Vec<(u32, f64)>>> = (0..n - 1).map(|s| vec![vec![(s + 1, 0.5), (0, 0.5)]]).collect();
    states.push(vec![vec![(n, p), (n + 1, 1.0 - p)]]);
    states.push(vec![vec![(n, 1.0)]]);
    states.push(vec![vec![(n + 1, 1.0)]]);
    let target: Vec<bool> = (0..=n + 1).map(|s| s == n).collect();
    (mdp_from(&states, &target), target)
}

#[test]
fn haddad_monmege_bounds_contain_the_exact_value() {
    for (n, p, exact) in [(20, 0.75, frac(3, 4)), (20, 0.7, q(0.7)), (12, 0.7, q(0.7)), (30, 0.7, q(0.7))] {
        let (m, target) = haddad_monmege(n, p);
        // The reference agrees with the closed form.
        assert_eq!(brute_exact(&m, &vec![true; m.num_states()], &target, true)[0], exact);
        for opt in [OptDir::Max, OptDir::Min] {
            let iv = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt }, &SolveOptions::default()).at_initial(&m);
            assert!(contains(&iv, &exact), "N = {n}, p = {p}, {opt:?}: {iv:?} does not contain {exact}");
            if n == 20 && p == 0.7 {
                // The case: bounds that are proofs also contain the decimal 7/10
                // (the float 0.7 is 4.4e-17 below it, and an outward bound is at least one
                // ulp wide unless exact).
                assert!(iv.status == Status::Unknown || q(iv.upper) >= frac(7, 10), "{iv:?}");
            }
        }
    }
}

#[test]
fn haddad_monmege_100_is_honest() {
    let (m, target) = haddad_monmege(100, 0.7);
    // A small work budget keeps this test fast; the point is the status, not the effort.
    let opts = SolveOptions { max_sweeps: 3000, ..SolveOptions::default() };
    let iv = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt: OptDir::Max }, &opts).at_initial(&m);
    assert!(contains(&iv, &q(0.7)), "{iv:?}");
    if iv.status == Status::Unknown {
        assert_eq!(iv.value, None);
        let json = serde_json::to_value(iv).unwrap();
        assert!(json.get("value").is_none() && json["status"] == "unknown", "{json}");
    }
}

/// Gambler's ruin with win probability 1/3 (not a binary fraction): from `i` the probability
/// of reaching `N` before 0 is `(2^i − 1)/(2^N − 1)` for the rational model; the float
/// model's exact value (the reference) lies within 1e-15 of that, and inside the bounds.
#[test]
fn gamblers_ruin_one_third() {
    let n = 8u32;
    let p = 1.0 / 3.0;
    let states: Vec<Vec<Vec<(u32, f64)>>> =
        (0..=n).map(|s| if s == 0 || s == n { vec![vec![(s, 1.0)]] } else { vec![vec![(s + 1, p), (s - 1, 1.0 - p)]] }).collect();
    let target: Vec<bool> = (0..=n).map(|s| s == n).collect();
    let m = mdp_from(&states, &target);
    let exact = brute_exact(&m, &vec![true; m.num_states()], &target, true);
    let sol = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt: OptDir::Max }, &SolveOptions::default());
    for i in 1..n {
        let hand = frac((1i64 << i) - 1, (1i64 << n) - 1);
        let gap = (&exact[i as usize] - &hand).abs();
        assert!(gap < q(1e-15), "reference vs closed form at {i}: {gap}");
        let iv = sol.at(i as usize);
        // The bounds contain the exact value of the model: of its doubles, or — where the
        // rational fallback decided a component, reading each probability as the simplest
        // fraction that rounds to it (1/3) — of the model as written, as Storm's exact mode reads it.
        assert!(
            iv.status != Status::Unknown && (contains(&iv, &exact[i as usize]) || contains(&iv, &hand)),
            "state {i}: {iv:?} vs {} or {hand}",
            exact[i as usize]
        );
    }
}

/// A chain whose probabilities are binary fractions: every sum is exact, so the bounds are
/// the exact value itself and the status says so.
#[test]
fn binary_fractions_are_exact() {
    // 0 → 1 (1/2) or 2 (1/2); 1 → target (1/4) or sink (3/4); 2 → target (1/2) or 0 (1/2).
    // x0 = x1/2 + x2/2, x1 = 1/4, x2 = 1/2 + x0/2  ⇒  x0 = 1/8 + 1/4 + x0/4  ⇒  x0 = 1/2.
    let states = vec![
        vec![vec![(1, 0.5), (2, 0.5)]],
        vec![vec![(3, 0.25), (4, 0.75)]],
        vec![vec![(3, 0.5), (0, 0.5)]],
        vec![vec![(3, 1.0)]],
        vec![vec![(4, 1.0)]],
    ];
    let target = vec![false, false, false, true, false];
    let m = mdp_from(&states, &target);
    let exact = brute_exact(&m, &[true; 5], &target, true);
    assert_eq!(exact[0], frac(1, 2));
    let sol = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt: OptDir::Max }, &SolveOptions::default());
    for s in 0..5 {
        let iv = sol.at(s);
        assert!(contains(&iv, &exact[s]), "state {s}: {iv:?}");
        assert!(iv.status != Status::Unknown, "state {s}: {iv:?}");
    }
    // The step-bounded version of the same chain is exact (no sum rounds).
    let b = bounded_reach(&m, &Reach { stay: None, target: &target, opt: OptDir::Max }, 3).at_initial(&m);
    // Within 3 steps: 0 → 1 → 3 (1/8) and 0 → 2 → 3 (1/4); returning through 0 takes 4.
    assert_eq!((b.status, b.value), (Status::Exact, Some(0.375)));
}

/// Pmin with end components: in state 1 the minimiser can stay forever (an end component
/// without the target: Pmin = 0 there, found by the graph pre-computation) or leave to the
/// target; {5, 6} is an end component whose states can also leave (6 exits to the target
/// with 1/4, or to state 2): staying is the minimum there too. State 2 has to go on to 3,
/// which reaches the target with 1/3 (else a sink). State 0 chooses 1 or 2: Pmin(0) = 0,
/// Pmin(2) = Pmin(3) = 1/3 (of the float 1/3).
#[test]
fn pmin_with_end_components() {
    let third = 1.0 / 3.0;
    let states = vec![
        vec![vec![(1, 1.0)], vec![(2, 1.0)]],
        vec![vec![(1, 1.0)], vec![(4, 1.0)]],
        vec![vec![(3, 1.0)]],
        vec![vec![(4, third), (7, 1.0 - third)]],
        vec![vec![(4, 1.0)]],
        vec![vec![(6, 1.0)]],
        vec![vec![(5, 1.0)], vec![(4, 0.25), (2, 0.75)]],
        vec![vec![(7, 1.0)]],
    ];
    let target = vec![false, false, false, false, true, false, false, false];
    let m = mdp_from(&states, &target);
    let exact = brute_exact(&m, &[true; 8], &target, false);
    for s in [0, 1, 5, 6] {
        assert_eq!(exact[s], BigRational::zero(), "state {s}");
    }
    assert!((&exact[2] - frac(1, 3)).abs() < q(1e-15));
    // And the maximum for contrast: from 6, 1/4 + 3/4 · 1/3 = 1/2.
    let exact_max = brute_exact(&m, &[true; 8], &target, true);
    assert!((&exact_max[6] - frac(1, 2)).abs() < q(1e-15));
    for opts in [SolveOptions::default(), SolveOptions { exact_limit: 0, ..SolveOptions::default() }] {
        let sol = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt: OptDir::Max }, &opts);
        for s in 0..8 {
            let iv = sol.at(s);
            assert!(contains(&iv, &exact_max[s]) && iv.status != Status::Unknown, "max, state {s}: {iv:?}");
        }
        let sol = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt: OptDir::Min }, &opts);
        for s in 0..8 {
            let iv = sol.at(s);
            assert!(contains(&iv, &exact[s]) && iv.status != Status::Unknown, "state {s}: {iv:?}");
        }
    }
}

/// A Pmin component with a cycle the minimiser would like to stay in but cannot: every
/// choice of the cycle leaks to the target, so no end component remains, and a certified
/// upper bound comes from the minimising policy's own value.
#[test]
fn pmin_certified_policy_values() {
    // 0 ↔ 1 with leaks: a: 0.9 to the other, 0.1 target; b: 0.5 target, 0.5 sink.
    let states = vec![
        vec![vec![(1, 0.9), (2, 0.1)], vec![(2, 0.5), (3, 0.5)]],
        vec![vec![(0, 0.9), (2, 0.1)], vec![(2, 0.5), (3, 0.5)]],
        vec![vec![(2, 1.0)]],
        vec![vec![(3, 1.0)]],
    ];
    let target = vec![false, false, true, false];
    let m = mdp_from(&states, &target);
    let exact = brute_exact(&m, &[true; 4], &target, false);
    // Staying on the cycle reaches the target surely (x = 0.1 + 0.9 x = 1); b gives 1/2.
    assert!((&exact[0] - frac(1, 2)).abs() < q(1e-15));
    for opts in [
        SolveOptions { exact_after: 1, ..SolveOptions::default() },
        SolveOptions { exact_limit: 0, policy_after: 1, ..SolveOptions::default() },
    ] {
        let sol = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt: OptDir::Min }, &opts);
        for s in 0..2 {
            let iv = sol.at(s);
            assert!(contains(&iv, &exact[s]) && iv.status != Status::Unknown, "state {s}: {iv:?}");
        }
    }
}

/// Import a PRISM model (the fixture under `tests/fixtures`), its `label` read as `unsafe`.
fn load_prism(file: &str, label: &str) -> Mdp {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(file);
    let src = std::fs::read_to_string(&path).unwrap();
    let imported = safespec_prism::import(&src, &[], Some(label), None).unwrap();
    let text = safespec_lang::fmt::format_spec(&imported.spec, "");
    let checked = safespec_lang::check_source(&text);
    assert!(!checked.has_errors(), "{:?}", checked.diagnostics);
    mdp::build(checked.model.as_ref().unwrap(), &BuildOptions::default()).unwrap()
}

/// `Pmin(F target)` at state 0 by textbook policy iteration with dense LU solves (nalgebra),
/// independent of the verifier's solver: start from "go to a target if possible", solve the
/// chain, switch to any choice better by more than 1e-14, repeat. For models where every
/// policy leaves the non-target states (no end component outside the target), each chain is
/// non-singular and the iteration ends at the optimum. A floating-point reference: good to
/// about 1e-12 here, not a proof.
fn pi_min_reference(m: &Mdp, target: &[bool]) -> f64 {
    use nalgebra::{DMatrix, DVector};
    let n = m.num_states();
    let absorbing = |s: usize| m.choices(s).all(|c| m.dist(c).all(|(t, _)| t == s));
    let mut policy: Vec<usize> = (0..n).map(|s| m.choices(s).next().unwrap()).collect();
    loop {
        let mut a = DMatrix::<f64>::identity(n, n);
        let mut b = DVector::<f64>::zeros(n);
        for s in 0..n {
            if target[s] {
                b[s] = 1.0;
            } else if !absorbing(s) {
                for (t, p) in m.dist(policy[s]) {
                    a[(s, t)] -= p;
                }
            }
        }
        let x = a.lu().solve(&b).unwrap();
        let mut changed = false;
        for s in 0..n {
            if target[s] || absorbing(s) {
                continue;
            }
            let value = |c: usize| m.dist(c).map(|(t, p)| p * x[t]).sum::<f64>();
            let cur = value(policy[s]);
            if let Some(c) = m.choices(s).find(|&c| value(c) < cur - 1e-14) {
                policy[s] = c;
                changed = true;
            }
        }
        if !changed {
            return x[0];
        }
    }
}

/// `Pmin(F "pit")` from the start of `tests/fixtures/pits20.prism`, as computed by
/// [`pi_min_reference`] (textbook policy iteration with dense LU, independent of the
/// verifier's solver; it takes ~40 s in a debug build, so the ignored test
/// `pits_grid_reference_is_reproduced` recomputes it on demand).
const PITS_PMIN: f64 = 0.297_848_994_558_538_4;

#[test]
#[ignore = "slow in debug builds (~40 s): recomputes PITS_PMIN"]
fn pits_grid_reference_is_reproduced() {
    let m = load_prism("pits20.prism", "pit");
    let pit = m.label("unsafe").unwrap().to_vec();
    assert!((pi_min_reference(&m, &pit) - PITS_PMIN).abs() < 1e-12);
}

/// A 20 × 20 grid with scattered pits (`tests/fixtures/pits20.prism`): `Pmin(F "pit")` from
/// the start needs a careful walk, and the lower bound of interval iteration creeps (near
/// end components). The verifier must decide it with bounds that contain the reference, or
/// say unknown with such bounds — never a value outside them. (A reduced sweep budget keeps
/// the test fast; the default budget ends the same way, unknown, in the CLI.)
#[test]
fn pits_grid_pmin_is_honest() {
    let m = load_prism("pits20.prism", "pit");
    // 20 × 20 cells, of which the four corners and a few border cells behind pits are unreachable.
    assert_eq!(m.num_states(), 390);
    let pit = m.label("unsafe").unwrap().to_vec();
    let (ref_lo, ref_hi) = (PITS_PMIN - 1e-10, PITS_PMIN + 1e-10);
    let opts = SolveOptions { max_sweeps: 3000, ..SolveOptions::default() };
    let iv = reach(&m, &Preds::new(&m), &Reach { stay: None, target: &pit, opt: OptDir::Min }, &opts).at_initial(&m);
    assert!(iv.lower <= ref_hi && iv.upper >= ref_lo, "{iv:?} vs {PITS_PMIN}");
    match iv.status {
        Status::Unknown => assert_eq!(iv.value, None),
        _ => assert!((iv.value.unwrap() - PITS_PMIN).abs() <= 2e-6 * PITS_PMIN, "{iv:?}"),
    }
}
