//! The exact mode (`safespec_verifier::exact`) against hand-computed fractions and an
//! independent brute force (every memoryless deterministic policy, each chain solved by dense
//! rational Gauss–Jordan elimination written here), and the float solver's exact fallback on
//! the hard small cases of issue 17 (Haddad–Monmege, the 20 × 20 pits grid).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, clippy::needless_range_loop)]

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Zero};
use proptest::prelude::*;
use safespec_compiler::mdp::{self, BuildOptions, Label, Mdp, OptDir, StateLayout, VarKind, NO_ACTION};
use safespec_verifier::exact::{self, ExactError, ExactOptions};
use safespec_verifier::graph::Preds;
use safespec_verifier::solve::{self, Reach, SolveOptions, Status};
use std::path::PathBuf;

type Q = BigRational;
/// Per state its choices, each a list of `(successor, numerator, denominator)`.
type States = [Vec<Vec<(u32, i64, i64)>>];

fn q(n: i64, d: i64) -> Q {
    Q::new(BigInt::from(n), BigInt::from(d))
}

/// An MDP from per-state choices, each a list of `(successor, numerator, denominator)`
/// (probabilities stored as the doubles nearest the fractions, as the builder does).
fn mdp_of(states: &States) -> Mdp {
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
        labels: vec![],
        rewards: vec![],
        deadlocks: 0,
    };
    for chs in states {
        for ch in chs {
            for &(t, a, b) in ch {
                m.succ.push(t);
                m.prob.push(a as f64 / b as f64);
            }
            m.trans_start.push(m.succ.len() as u32);
            m.choice_action.push(NO_ACTION);
        }
        m.choice_start.push(m.choice_action.len() as u32);
    }
    m.validate().unwrap();
    m
}

/// The exact rational probability of each transition (the fractions the test wrote).
fn exact_probs(states: &States) -> Vec<Q> {
    states.iter().flatten().flatten().map(|&(_, a, b)| q(a, b)).collect()
}

fn set(n: usize, members: &[usize]) -> Vec<bool> {
    (0..n).map(|s| members.contains(&s)).collect()
}

fn exact_reach(m: &Mdp, stay: Option<&[bool]>, target: &[bool], opt: OptDir) -> Vec<Q> {
    let preds = Preds::new(m);
    exact::reach(m, &preds, &Reach { stay, target, opt }, &ExactOptions::default()).unwrap().values
}

#[test]
fn gamblers_ruin_with_p_one_third() {
    // Walk on 0..=4 up with 1/3, down with 2/3; absorbing ends. P(reach 4 from i) =
    // (2^i - 1) / (2^4 - 1) (ratio q/p = 2): 1/15, 3/15, 7/15.
    let mut states = vec![vec![vec![(0, 1, 1)]]];
    for i in 1..4u32 {
        states.push(vec![vec![(i + 1, 1, 3), (i - 1, 2, 3)]]);
    }
    states.push(vec![vec![(4, 1, 1)]]);
    let m = mdp_of(&states);
    let target = set(5, &[4]);
    for opt in [OptDir::Max, OptDir::Min] {
        let v = exact_reach(&m, None, &target, opt);
        assert_eq!(v, vec![q(0, 1), q(1, 15), q(1, 5), q(7, 15), q(1, 1)]);
    }
}

#[test]
fn two_choices_with_different_max_and_min() {
    // State 0: a -> goal 3/10, fail 7/10 (value 3/10); b -> goal 1/5, back 1/2, fail 3/10
    // (x = 1/5 + x/2: value 2/5). Pmax = 2/5 (b), Pmin = 3/10 (a).
    let states =
        vec![vec![vec![(1, 3, 10), (2, 7, 10)], vec![(1, 1, 5), (0, 1, 2), (2, 3, 10)]], vec![vec![(1, 1, 1)]], vec![vec![(2, 1, 1)]]];
    let m = mdp_of(&states);
    let target = set(3, &[1]);
    let preds = Preds::new(&m);
    let max = exact::reach(&m, &preds, &Reach { stay: None, target: &target, opt: OptDir::Max }, &ExactOptions::default()).unwrap();
    assert_eq!(max.values[0], q(2, 5));
    assert_eq!(max.policy[0], 1);
    let min = exact::reach(&m, &preds, &Reach { stay: None, target: &target, opt: OptDir::Min }, &ExactOptions::default()).unwrap();
    assert_eq!(min.values[0], q(3, 10));
    assert_eq!(min.policy[0], 0);
    assert_eq!(exact::show(&max.values[0]), "2/5");
}

#[test]
fn a_chain_into_an_end_component() {
    // 0 <-> 1 is an end component (deterministic moves); 0 may exit to goal 1/4 / fail 3/4,
    // 1 to goal 3/5 / fail 2/5. State 2 enters it: 2 -> 0 (1/2), goal (1/6), fail (1/3).
    // Pmax(0) = Pmax(1) = 3/5, Pmax(2) = 1/2 * 3/5 + 1/6 = 7/15; Pmin = 0 inside the end
    // component (stay forever) and Pmin(2) = 1/6.
    let states = vec![
        vec![vec![(1, 1, 1)], vec![(3, 1, 4), (4, 3, 4)]],
        vec![vec![(0, 1, 1)], vec![(3, 3, 5), (4, 2, 5)]],
        vec![vec![(0, 1, 2), (3, 1, 6), (4, 1, 3)]],
        vec![vec![(3, 1, 1)]],
        vec![vec![(4, 1, 1)]],
    ];
    let m = mdp_of(&states);
    let target = set(5, &[3]);
    assert_eq!(exact_reach(&m, None, &target, OptDir::Max), vec![q(3, 5), q(3, 5), q(7, 15), q(1, 1), q(0, 1)]);
    assert_eq!(exact_reach(&m, None, &target, OptDir::Min), vec![q(0, 1), q(0, 1), q(1, 6), q(1, 1), q(0, 1)]);
}

#[test]
fn bounded_reach_by_hand() {
    // Gambler's walk as above: within 2 steps from 2 the only way up is 2 -> 3 -> 4: 1/9.
    let mut states = vec![vec![vec![(0, 1, 1)]]];
    for i in 1..4u32 {
        states.push(vec![vec![(i + 1, 1, 3), (i - 1, 2, 3)]]);
    }
    states.push(vec![vec![(4, 1, 1)]]);
    let m = mdp_of(&states);
    let target = set(5, &[4]);
    let sol = exact::bounded_reach(&m, &Reach { stay: None, target: &target, opt: OptDir::Max }, 2, &ExactOptions::default()).unwrap();
    assert_eq!(sol.values[2], q(1, 9));
    // From 3 within 2 steps: up at once (1/3), or down and... no way back up in one: 1/3.
    assert_eq!(sol.values[3], q(1, 3));
}

#[test]
fn refusals_are_errors_not_guesses() {
    // A probability that is no fraction of small integers: sqrt(1/2) and 1 - sqrt(1/2).
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let mut m = mdp_of(&[vec![vec![(1, 1, 2), (2, 1, 2)]], vec![vec![(1, 1, 1)]], vec![vec![(2, 1, 1)]]]);
    m.prob[0] = h;
    m.prob[1] = 1.0 - h;
    let preds = Preds::new(&m);
    let target = set(3, &[1]);
    let r = exact::reach(&m, &preds, &Reach { stay: None, target: &target, opt: OptDir::Max }, &ExactOptions::default());
    assert!(matches!(r, Err(ExactError::NotRational { state: 0, choice: 0, .. })), "{r:?}");
    // Too many undecided states for the limit.
    let m = mdp_of(&[vec![vec![(1, 1, 2), (2, 1, 2)]], vec![vec![(1, 1, 1)]], vec![vec![(2, 1, 1)]]]);
    let opts = ExactOptions { max_states: 0, ..ExactOptions::default() };
    let r = exact::reach(&m, &Preds::new(&m), &Reach { stay: None, target: &target, opt: OptDir::Max }, &opts);
    assert_eq!(r, Err(ExactError::TooLarge { states: 1, limit: 0 }));
}

// ---------------------------------------------------------------------------------------
// Brute force: every memoryless deterministic policy, each chain solved exactly.

/// `stay U target` in the chain of `policy`, by dense rational Gauss–Jordan elimination on the
/// states that can reach the target in the policy's graph (the others have value 0).
fn chain_value(m: &Mdp, probs: &[Q], policy: &[usize], stay: &[bool], target: &[bool]) -> Vec<Q> {
    let n = m.num_states();
    let mut can = target.to_vec();
    loop {
        let mut changed = false;
        for s in 0..n {
            if !can[s] && stay[s] && m.transitions(policy[s]).any(|k| can[m.succ[k] as usize]) {
                can[s] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    // Augmented matrix [I - P | b].
    let mut a = vec![vec![Q::zero(); n + 1]; n];
    for s in 0..n {
        a[s][s] = Q::one();
        if target[s] {
            a[s][n] = Q::one();
        } else if can[s] {
            for k in m.transitions(policy[s]) {
                let t = m.succ[k] as usize;
                a[s][t] -= &probs[k];
            }
        }
    }
    for col in 0..n {
        let piv = (col..n).find(|&r| !a[r][col].is_zero()).expect("nonsingular");
        a.swap(col, piv);
        let inv = a[col][col].clone().recip();
        for j in 0..=n {
            a[col][j] = &a[col][j] * &inv;
        }
        for r in 0..n {
            if r != col && !a[r][col].is_zero() {
                let f = a[r][col].clone();
                for j in 0..=n {
                    let d = &f * &a[col][j];
                    a[r][j] -= d;
                }
            }
        }
    }
    (0..n).map(|s| a[s][n].clone()).collect()
}

fn brute(m: &Mdp, probs: &[Q], stay: &[bool], target: &[bool], max: bool) -> Vec<Q> {
    let n = m.num_states();
    let mut best: Option<Vec<Q>> = None;
    let mut policy: Vec<usize> = (0..n).map(|s| m.choices(s).start).collect();
    loop {
        let v = chain_value(m, probs, &policy, stay, target);
        best = Some(match best {
            None => v,
            Some(b) => b.into_iter().zip(v).map(|(x, y)| if (max && y > x) || (!max && y < x) { y } else { x }).collect(),
        });
        // Next policy (odometer over the states' choices).
        let mut s = 0;
        loop {
            if s == n {
                return best.unwrap();
            }
            policy[s] += 1;
            if policy[s] < m.choices(s).end {
                break;
            }
            policy[s] = m.choices(s).start;
            s += 1;
        }
    }
}

/// A random small MDP as fractions: per state 1..=3 choices over 1..=3 successors with
/// integer weights (merged per successor before dividing, so each probability is a fraction
/// with a denominator of at most 12).
#[allow(clippy::type_complexity)]
fn arb_states() -> impl Strategy<Value = (Vec<Vec<Vec<(u32, i64, i64)>>>, Vec<bool>, Vec<bool>)> {
    (2usize..=5).prop_flat_map(|n| {
        let choice = prop::collection::vec((0..n as u32, 1i64..=4), 1..=3);
        let state = prop::collection::vec(choice, 1..=3);
        (
            prop::collection::vec(state, n),
            prop::collection::vec(prop::bool::weighted(0.25), n),
            prop::collection::vec(prop::bool::weighted(0.8), n),
        )
            .prop_map(|(states, target, stay)| {
                let states = states
                    .into_iter()
                    .map(|chs| {
                        chs.into_iter()
                            .map(|ch| {
                                let total: i64 = ch.iter().map(|(_, w)| w).sum();
                                let mut d: Vec<(u32, i64)> = Vec::new();
                                for (t, w) in ch {
                                    match d.iter_mut().find(|(u, _)| *u == t) {
                                        Some(e) => e.1 += w,
                                        None => d.push((t, w)),
                                    }
                                }
                                d.into_iter().map(|(t, w)| (t, w, total)).collect()
                            })
                            .collect()
                    })
                    .collect();
                (states, target, stay)
            })
    })
}

fn check_against_brute(states: &States, target: &[bool], stay: Option<&[bool]>) -> Result<(), TestCaseError> {
    let m = mdp_of(states);
    let probs = exact_probs(states);
    let n = m.num_states();
    let all = vec![true; n];
    let preds = Preds::new(&m);
    for (opt, max) in [(OptDir::Max, true), (OptDir::Min, false)] {
        let want = brute(&m, &probs, stay.unwrap_or(&all), target, max);
        let got = exact::reach(&m, &preds, &Reach { stay, target, opt }, &ExactOptions::default()).unwrap();
        prop_assert_eq!(&got.values, &want, "{:?}", opt);
        // The float solver's sound bounds contain the exact value (up to 1e-12: outward
        // rounding of every float bound is another part of issue 17).
        let float = solve::reach(&m, &preds, &Reach { stay, target, opt }, &SolveOptions::default());
        for s in 0..n {
            let iv = float.at(s);
            let (v, _, _) = exact::to_floats(&want[s]);
            prop_assert!(iv.lower - 1e-12 <= v && v <= iv.upper + 1e-12, "state {s}: {v} not in {iv:?}");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 100, ..ProptestConfig::default() })]

    #[test]
    fn eventually_matches_the_exact_brute_force((states, target, _stay) in arb_states()) {
        check_against_brute(&states, &target, None)?;
    }

    #[test]
    fn reach_avoid_matches_the_exact_brute_force((states, target, stay) in arb_states()) {
        check_against_brute(&states, &target, Some(&stay))?;
    }
}

/// A 3 × 3 slippery grid, actions right and up (9/10 as intended, 1/20 to each side, walls
/// clamp), a hole at the centre, the goal in the far corner: `Pmax(!hole U goal)` and
/// `Pmin` against the brute force over all 2^7 policies.
#[test]
fn reach_avoid_grid_matches_the_brute_force() {
    let w = 3i64;
    let id = |x: i64, y: i64| (y * w + x) as u32;
    let clamp = |v: i64| v.clamp(0, w - 1);
    let (hole, goal) = (id(1, 1), id(2, 2));
    let mut states = Vec::new();
    for y in 0..w {
        for x in 0..w {
            let s = id(x, y);
            if s == hole || s == goal {
                states.push(vec![vec![(s, 1, 1)]]);
                continue;
            }
            let mut chs = Vec::new();
            for (dx, dy) in [(1, 0), (0, 1)] {
                let moves =
                    [(id(clamp(x + dx), clamp(y + dy)), 18), (id(clamp(x + dy), clamp(y + dx)), 1), (id(clamp(x - dy), clamp(y - dx)), 1)];
                let mut d: Vec<(u32, i64, i64)> = Vec::new();
                for (t, wgt) in moves {
                    match d.iter_mut().find(|e| e.0 == t) {
                        Some(e) => e.1 += wgt,
                        None => d.push((t, wgt, 20)),
                    }
                }
                chs.push(d);
            }
            states.push(chs);
        }
    }
    let n = states.len();
    let target = set(n, &[goal as usize]);
    let stay: Vec<bool> = (0..n).map(|s| s != hole as usize).collect();
    let m = mdp_of(&states);
    let probs = exact_probs(&states);
    for (opt, max) in [(OptDir::Max, true), (OptDir::Min, false)] {
        let want = brute(&m, &probs, &stay, &target, max);
        assert_eq!(exact_reach(&m, Some(&stay), &target, opt), want, "{opt:?}");
    }
}

// ---------------------------------------------------------------------------------------
// The hard small cases of issue 17, from PRISM fixtures.

/// Build a fixture with PRISM label `unsafe` (and `goal`) as the spec's `unsafe` (and `goal`).
fn load(file: &str, unsafe_label: &str, goal: Option<&str>) -> Mdp {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(file);
    let src = std::fs::read_to_string(&path).unwrap();
    let imported = safespec_prism::import(&src, &[], Some(unsafe_label), goal).unwrap();
    let text = safespec_lang::fmt::format_spec(&imported.spec, "");
    let checked = safespec_lang::check_source(&text);
    assert!(!checked.has_errors(), "{:?}", checked.diagnostics);
    mdp::build(checked.model.as_ref().unwrap(), &BuildOptions::default()).unwrap()
}

fn label(m: &Mdp, name: &str) -> Vec<bool> {
    m.labels.iter().find(|l: &&Label| l.name == name).unwrap_or_else(|| panic!("label {name}")).states.clone()
}

#[test]
fn haddad_monmege_is_seven_tenths_exactly() {
    for (file, states) in [("haddad_monmege_20.prism", 41), ("haddad_monmege_100.prism", 201)] {
        let m = load(file, "Target", None);
        assert_eq!(m.num_states(), states);
        let target = label(&m, "unsafe");
        let preds = Preds::new(&m);
        for opt in [OptDir::Max, OptDir::Min] {
            let q = Reach { stay: None, target: &target, opt };
            // --exact: policy iteration in rationals.
            let sol = exact::reach(&m, &preds, &q, &ExactOptions::default()).unwrap();
            assert_eq!(sol.over_initial(&m, opt == OptDir::Max), q7_10(), "{file}");
            // The float solver decides it too (interval iteration, or the exact fallback when its
            // bounds stall): known, with bounds a double apart that contain 7/10.
            let iv = solve::reach(&m, &preds, &q, &SolveOptions::default()).at_initial(&m);
            assert_ne!(iv.status, Status::Unknown, "{file} {opt:?}: {iv:?}");
            assert!(iv.lower <= 0.7 && 0.7 <= iv.upper && iv.upper - iv.lower <= 2e-16, "{file}: {iv:?}");
        }
    }
}

fn q7_10() -> Q {
    q(7, 10)
}

/// The 20 × 20 gridworld of `bench/gridworld.py` (walls of holes with bridges, scattered
/// holes, slip 1/10). Its bottom row holds no hole and `down` keeps the agent in it, so
/// `Pmin(F hole) = 0` at the start by graph analysis; holes are absorbing and never the goal,
/// so `Pmax(!hole U goal) = Pmax(F goal)`. Every float answer brackets the exact one.
#[test]
fn pits_grid_exact_values_lie_in_the_float_bounds() {
    let m = load("pits_grid_20.prism", "hole", Some("goal"));
    assert_eq!(m.num_states(), 400);
    let hole = label(&m, "unsafe");
    let goal = label(&m, "goal");
    let avoid: Vec<bool> = hole.iter().map(|h| !h).collect();
    let preds = Preds::new(&m);
    let value = |stay: Option<&[bool]>, target: &[bool], opt: OptDir| {
        let q = Reach { stay, target, opt };
        let sol = exact::reach(&m, &preds, &q, &ExactOptions::default()).unwrap();
        let v = sol.over_initial(&m, opt == OptDir::Max);
        let (_, lo, hi) = exact::to_floats(&v);
        let iv = solve::reach(&m, &preds, &q, &SolveOptions::default()).at_initial(&m);
        assert!(iv.status != Status::Unknown, "{opt:?}: {iv:?}");
        assert!(iv.lower <= hi + 1e-12 && lo - 1e-12 <= iv.upper, "{opt:?}: float {iv:?} vs exact {lo}");
        v
    };
    assert_eq!(value(None, &hole, OptDir::Min), q(0, 1));
    assert_eq!(value(None, &hole, OptDir::Max), q(1, 1));
    let ra = value(Some(&avoid), &goal, OptDir::Max);
    assert_eq!(ra, value(None, &goal, OptDir::Max));
    assert!(ra > q(89, 100) && ra < q(91, 100), "{ra}");
    assert_eq!(value(Some(&avoid), &goal, OptDir::Min), q(0, 1));
}
