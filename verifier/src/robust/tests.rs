//! The robust solver against independent answers: the inner problem against an exhaustive
//! enumeration of the polytope's vertices, and robust reachability on small random interval
//! MDPs against brute force over every memoryless scheduler and every vertex choice of nature.

use super::*;
use proptest::prelude::*;
use safespec_compiler::mdp::{StateLayout, VarKind};

/// The vertices of `{lo ≤ p ≤ hi, Σ p = 1}` by brute force: every coordinate at one of its
/// ends except at most one, which takes the remaining mass when that fits its interval.
fn brute_vertices(lo: &[f64], hi: &[f64]) -> Vec<Vec<f64>> {
    let k = lo.len();
    let mut out = Vec::new();
    for free in 0..=k {
        for mask in 0..(1u32 << k) {
            let mut p: Vec<f64> = (0..k).map(|j| if mask >> j & 1 == 1 { hi[j] } else { lo[j] }).collect();
            if free < k {
                let others: f64 = (0..k).filter(|&j| j != free).map(|j| p[j]).sum();
                p[free] = 1.0 - others;
                if p[free] < lo[free] - 1e-12 || p[free] > hi[free] + 1e-12 {
                    continue;
                }
            }
            // Feasible up to rounding only (a looser test would admit points off the simplex).
            if (p.iter().sum::<f64>() - 1.0).abs() < 1e-12 {
                out.push(p);
            }
        }
    }
    out
}

fn intervals() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    (1usize..6).prop_flat_map(|k| {
        (prop::collection::vec((0.0f64..1.0, 0.0f64..1.0), k), prop::collection::vec(0.0f64..1.0, k), 0.0f64..1.0).prop_map(
            |(pairs, values, t)| {
                // Scale so that Σ lo ≤ 1 ≤ Σ hi: lo shrunk, hi grown as needed.
                let mut lo: Vec<f64> = pairs.iter().map(|(a, b)| a.min(*b)).collect();
                let mut hi: Vec<f64> = pairs.iter().map(|(a, b)| a.max(*b)).collect();
                let sl: f64 = lo.iter().sum();
                if sl > 1.0 {
                    lo.iter_mut().for_each(|x| *x *= t / sl);
                }
                let sh: f64 = hi.iter().sum();
                if sh < 1.0 {
                    let need = 1.0 - sh;
                    let k = hi.len() as f64;
                    hi.iter_mut().for_each(|x| *x = (*x + need / k * 1.0000001).min(1.0));
                }
                for (l, h) in lo.iter_mut().zip(&hi) {
                    *l = l.min(*h);
                }
                (lo, hi, values)
            },
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// The greedy bounds enclose the true extreme (over the brute-force vertices), and the
    /// vertices of `vertices` are feasible and reach the same extremes.
    #[test]
    fn inner_matches_vertex_enumeration((lo, hi, v) in intervals()) {
        let verts = brute_vertices(&lo, &hi);
        prop_assume!(!verts.is_empty());
        let val = |p: &Vec<f64>| p.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
        let max = verts.iter().map(val).fold(f64::NEG_INFINITY, f64::max);
        let min = verts.iter().map(val).fold(f64::INFINITY, f64::min);
        let mut order = Vec::new();
        let up = inner(&lo, &hi, &v, OptDir::Max, &mut order);
        let down = inner(&lo, &hi, &v, OptDir::Min, &mut order);
        prop_assert!(up.lower <= max + 1e-12 && max <= up.upper + 1e-12, "max {max} not in [{}, {}]", up.lower, up.upper);
        prop_assert!(down.lower <= min + 1e-12 && min <= down.upper + 1e-12, "min {min} not in [{}, {}]", down.lower, down.upper);
        prop_assert!(up.upper - up.lower < 1e-9 && down.upper - down.lower < 1e-9);
        let mine = vertices(&lo, &hi);
        for p in &mine {
            prop_assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            for j in 0..p.len() {
                prop_assert!(p[j] >= lo[j] - 1e-12 && p[j] <= hi[j] + 1e-12);
            }
        }
        let mmax = mine.iter().map(val).fold(f64::NEG_INFINITY, f64::max);
        let mmin = mine.iter().map(val).fold(f64::INFINITY, f64::min);
        prop_assert!((mmax - max).abs() < 1e-9 && (mmin - min).abs() < 1e-9);
    }
}

/// A random interval MDP over `n` states: per state 1–2 choices of 1–3 successors.
struct Random {
    mdp: Mdp,
    iv: Intervals,
}

fn random_imdp(seed: u64, n: usize) -> Random {
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let layout = StateLayout::new(vec![("s".into(), 0, n as u64, VarKind::Int)]);
    let mut mdp = Mdp {
        choice_start: vec![0],
        trans_start: vec![0],
        succ: Vec::new(),
        prob: Vec::new(),
        choice_action: Vec::new(),
        actions: vec!["a".into()],
        initial: vec![0],
        codes: (0..n as u64).collect(),
        layout,
        labels: Vec::new(),
        rewards: Vec::new(),
        deadlocks: 0,
    };
    let (mut lower, mut upper) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let choices = 1 + (rnd() * 2.0) as usize;
        for _ in 0..choices {
            let k = 1 + (rnd() * 3.0) as usize;
            let mut succ: Vec<u32> = Vec::new();
            while succ.len() < k {
                let t = (rnd() * n as f64) as u32;
                if !succ.contains(&t) {
                    succ.push(t);
                }
                if succ.len() == n {
                    break;
                }
            }
            // A point distribution, widened into intervals around it.
            let w: Vec<f64> = succ.iter().map(|_| 0.1 + rnd()).collect();
            let tot: f64 = w.iter().sum();
            for (&t, wi) in succ.iter().zip(&w) {
                let p = wi / tot;
                let r = rnd() * 0.3;
                mdp.succ.push(t);
                mdp.prob.push(p);
                lower.push((p - r).max(0.0));
                upper.push((p + r * rnd()).min(1.0));
            }
            mdp.trans_start.push(mdp.succ.len() as u32);
            mdp.choice_action.push(0);
        }
        mdp.choice_start.push(mdp.choice_action.len() as u32);
    }
    mdp.validate().unwrap();
    Random { mdp, iv: Intervals { lower, upper } }
}

/// Reach probability of `target` in the chain that takes `choice[s]` and distribution
/// `dist[choice]` (by long value iteration).
fn chain_value(m: &Mdp, choice: &[usize], dist: &[Vec<f64>], target: &[bool]) -> Vec<f64> {
    let n = m.num_states();
    let mut x: Vec<f64> = (0..n).map(|s| if target[s] { 1.0 } else { 0.0 }).collect();
    for _ in 0..200_000 {
        let mut change = 0.0f64;
        for s in 0..n {
            if target[s] {
                continue;
            }
            let c = choice[s];
            let v: f64 = m.transitions(c).zip(&dist[c]).map(|(t, p)| p * x[m.succ[t] as usize]).sum();
            change = change.max((v - x[s]).abs());
            x[s] = v;
        }
        if change < 1e-15 {
            break;
        }
    }
    x
}

/// Every memoryless scheduler against every memoryless vertex choice of nature: the game
/// value at state 0 (scheduler `opt` outside, nature `nature` inside).
fn brute_game(r: &Random, target: &[bool], opt: OptDir, nature: OptDir) -> f64 {
    let m = &r.mdp;
    let n = m.num_states();
    let verts: Vec<Vec<Vec<f64>>> = (0..m.num_choices())
        .map(|c| {
            let tr = m.transitions(c);
            brute_vertices(&r.iv.lower[tr.clone()], &r.iv.upper[tr])
        })
        .collect();
    let pick = |a: f64, b: f64, d: OptDir| if d == OptDir::Max { a.max(b) } else { a.min(b) };
    let mut sched = vec![0usize; n];
    let mut best_outer: Option<f64> = None;
    loop {
        let choice: Vec<usize> = (0..n).map(|s| m.choices(s).start + sched[s]).collect();
        // Nature's vertex for each chosen choice.
        let mut vsel = vec![0usize; n];
        let mut best_inner: Option<f64> = None;
        loop {
            let mut dist: Vec<Vec<f64>> = (0..m.num_choices()).map(|c| verts[c][0].clone()).collect();
            for s in 0..n {
                dist[choice[s]] = verts[choice[s]][vsel[s]].clone();
            }
            let v = chain_value(m, &choice, &dist, target)[0];
            best_inner = Some(best_inner.map_or(v, |b| pick(b, v, nature)));
            let mut k = 0;
            loop {
                if k == n {
                    break;
                }
                vsel[k] += 1;
                if vsel[k] < verts[choice[k]].len() {
                    break;
                }
                vsel[k] = 0;
                k += 1;
            }
            if k == n {
                break;
            }
        }
        let v = best_inner.unwrap();
        best_outer = Some(best_outer.map_or(v, |b| pick(b, v, opt)));
        let mut k = 0;
        loop {
            if k == n {
                break;
            }
            sched[k] += 1;
            if sched[k] < m.choices(k).len() {
                break;
            }
            sched[k] = 0;
            k += 1;
        }
        if k == n {
            break;
        }
    }
    best_outer.unwrap()
}

#[test]
fn robust_reach_encloses_brute_force_game_values() {
    let mut checked = 0;
    for seed in 1..400u64 {
        let r = random_imdp(seed, 4);
        let combos: usize = (0..4)
            .map(|s| {
                r.mdp
                    .choices(s)
                    .map(|c| {
                        let tr = r.mdp.transitions(c);
                        brute_vertices(&r.iv.lower[tr.clone()], &r.iv.upper[tr]).len()
                    })
                    .sum::<usize>()
            })
            .product();
        if combos > 3000 {
            continue;
        }
        if checked >= 80 {
            break;
        }
        if (0..r.mdp.num_choices()).any(|c| {
            let tr = r.mdp.transitions(c);
            brute_vertices(&r.iv.lower[tr.clone()], &r.iv.upper[tr]).is_empty()
        }) {
            continue;
        }
        let target: Vec<bool> = (0..4).map(|s| s == 3).collect();
        let m = IntervalModel { mdp: &r.mdp, intervals: &r.iv };
        for opt in [OptDir::Max, OptDir::Min] {
            for nature in [OptDir::Max, OptDir::Min] {
                let q = Reach { stay: None, target: &target, opt };
                let sol = robust_reach(&m, &q, nature, None, &RobustOptions::default());
                let truth = brute_game(&r, &target, opt, nature);
                let got = sol.at(0);
                assert!(
                    got.lower <= truth + 1e-6 && truth <= got.upper + 1e-6,
                    "seed {seed} {opt:?}/{nature:?}: {truth} not in [{}, {}]",
                    got.lower,
                    got.upper
                );
                assert!(
                    got.upper - got.lower < 1e-3,
                    "seed {seed} {opt:?}/{nature:?}: loose [{}, {}] (truth {truth})",
                    got.lower,
                    got.upper
                );
                let bounded = robust_reach(&m, &q, nature, Some(200), &RobustOptions::default()).at(0);
                assert!(bounded.lower <= truth + 1e-6, "seed {seed}: 200 steps below the unbounded value");
                checked += 1;
            }
        }
    }
    assert!(checked >= 40, "only {checked} cases checked");
    // (40 cases = 10 random models × 4 direction pairs at least.)
}

#[test]
fn degenerate_intervals_give_the_plain_value() {
    // One choice to the target with 0.3, else to a sink: exactly 0.3.
    let layout = StateLayout::new(vec![("s".into(), 0, 3, VarKind::Int)]);
    let mdp = Mdp {
        choice_start: vec![0, 1, 2, 3],
        trans_start: vec![0, 2, 3, 4],
        succ: vec![1, 2, 1, 2],
        prob: vec![0.3, 0.7, 1.0, 1.0],
        choice_action: vec![0, 0, 0],
        actions: vec!["a".into()],
        initial: vec![0],
        codes: vec![0, 1, 2],
        layout,
        labels: Vec::new(),
        rewards: Vec::new(),
        deadlocks: 0,
    };
    let iv = Intervals { lower: mdp.prob.clone(), upper: mdp.prob.clone() };
    let target = vec![false, true, false];
    let m = IntervalModel { mdp: &mdp, intervals: &iv };
    for nature in [OptDir::Max, OptDir::Min] {
        let q = Reach { stay: None, target: &target, opt: OptDir::Max };
        let got = robust_reach(&m, &q, nature, None, &RobustOptions::default()).at(0);
        assert!(got.lower <= 0.3 && 0.3 <= got.upper && got.upper - got.lower < 1e-12, "{got:?}");
    }
    // Widened to [0.2, 0.4]: nature's extremes are the ends.
    let iv = Intervals { lower: vec![0.2, 0.6, 1.0, 1.0], upper: vec![0.4, 0.8, 1.0, 1.0] };
    let m = IntervalModel { mdp: &mdp, intervals: &iv };
    let q = Reach { stay: None, target: &target, opt: OptDir::Max };
    let hi = robust_reach(&m, &q, OptDir::Max, None, &RobustOptions::default()).at(0);
    let lo = robust_reach(&m, &q, OptDir::Min, None, &RobustOptions::default()).at(0);
    assert!((hi.lower - 0.4).abs() < 1e-9 && (hi.upper - 0.4).abs() < 1e-9, "{hi:?}");
    assert!((lo.lower - 0.2).abs() < 1e-9 && (lo.upper - 0.2).abs() < 1e-9, "{lo:?}");
}
