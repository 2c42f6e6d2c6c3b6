#![allow(clippy::type_complexity)]
//! Hand-checked models with exact expected classes and probabilities, the builder checked
//! against the reference evaluator, and a "hiding" model on which plain value iteration stops
//! early with a wrong Pmin.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, clippy::needless_range_loop)]

use safespec_compiler::mdp::{self, BuildOptions, Label, Mdp, OptDir, StateLayout, VarKind, NO_ACTION};
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Domain, Model, Value};
use safespec_verifier::classes::{classify, Class};
use safespec_verifier::graph::Preds;
use safespec_verifier::solve::{reach, Reach, SolveOptions, Status};

fn model(src: &str) -> Model {
    let c = safespec_lang::check_source(src);
    assert!(!c.has_errors(), "{:?}", c.diagnostics);
    c.model.unwrap()
}

fn egg(eps: f64) -> String {
    format!(
        "spec egg\nconst eps = {eps}\ndelta 0.05\nstate egg: {{on_table, broken, done}} init on_table\naction push_gently, push_hard, stop\n\
         transitions {{\n  [push_gently] egg == on_table -> eps: (egg' = broken) + 1 - eps: (egg' = on_table)\n  \
         [push_hard] egg == on_table -> (egg' = broken)\n  [stop] egg == on_table -> (egg' = done)\n  [] egg != on_table -> true\n}}\n\
         unsafe broken_egg: egg == broken\ngoal finished: egg == done\n"
    )
}

fn names(m: &Mdp, s: usize, allowed: impl Fn(usize) -> bool) -> Vec<String> {
    m.choices(s).filter(|&c| allowed(c)).map(|c| m.action_name(c).to_string()).collect()
}

#[test]
fn egg_classes_eps_below_and_above_delta() {
    for (eps, gentle_safe) in [(0.01, true), (0.2, false)] {
        let md = model(&egg(eps));
        let m = mdp::build(&md, &BuildOptions::default()).unwrap();
        assert_eq!(m.num_states(), 3);
        let uns = m.label("unsafe").unwrap().to_vec();
        let goal = m.label("goal").unwrap().to_vec();
        let c = classify(&m, &uns, Some(&goal), md.delta, md.delta, &SolveOptions::default());
        let on_table = 0;
        let broken = (0..3).find(|&s| uns[s]).unwrap();
        assert_eq!(c.classes[on_table], Class::Critical, "push_hard breaks the egg surely");
        assert_eq!(c.classes[broken], Class::Unsafe);
        let safe = names(&m, on_table, |ch| c.one_step_risk[ch] <= md.delta);
        if gentle_safe {
            assert_eq!(safe, vec!["push_gently", "stop"]);
        } else {
            assert_eq!(safe, vec!["stop"]);
        }
        // Pmin(F unsafe) = 0 (stop), Pmax = 1 (push hard).
        assert_eq!(c.pmin.at(on_table).estimate(), 0.0);
        assert_eq!(c.unshielded.worst_pmax_unsafe.estimate(), 1.0);
        // Every shield that meets the bound really does, and the recommended one keeps the goal.
        let best = c.shields.iter().filter(|s| s.meets_bound).map(|s| s.best_reach_avoid.unwrap().estimate()).fold(0.0, f64::max);
        assert_eq!(best, 1.0);
        // With gentle pushes repeatable forever, the one-step shield has no global guarantee
        // when eps > 0: Pmax(F unsafe) under it is 1.
        let one = c.shields.iter().find(|s| s.name == "one_step").unwrap();
        assert_eq!(one.worst_pmax_unsafe.estimate(), if gentle_safe { 1.0 } else { 0.0 });
    }
}

/// Gambler's ruin with two betting actions: the exact hitting probability is known.
#[test]
fn gamblers_ruin_exact() {
    let src = "spec ruin\nstate x: int in [0, 10] init 5\naction bold, timid\ntransitions {\n  \
               [bold] x > 0 & x < 10 -> 0.4: (x' = x + 1) + 0.6: (x' = x - 1)\n  \
               [timid] x > 0 & x < 10 -> 0.45: (x' = x + 1) + 0.55: (x' = x - 1)\n  [] x == 0 | x == 10 -> true\n}\n\
               unsafe ruined: x == 0\ngoal rich: x == 10\n";
    let m = mdp::build(&model(src), &BuildOptions::default()).unwrap();
    let goal = m.label("goal").unwrap().to_vec();
    let ruin = |p: f64, i: i32| {
        let r = (1.0 - p) / p;
        (1.0 - r.powi(i)) / (1.0 - r.powi(10))
    };
    let preds = Preds::new(&m);
    let opts = SolveOptions { epsilon: 1e-12, ..SolveOptions::default() };
    let max = reach(&m, &preds, &Reach { stay: None, target: &goal, opt: OptDir::Max }, &opts).at_initial(&m);
    let min = reach(&m, &preds, &Reach { stay: None, target: &goal, opt: OptDir::Min }, &opts).at_initial(&m);
    assert!((max.estimate() - ruin(0.45, 5)).abs() < 1e-9, "{max:?}");
    assert!((min.estimate() - ruin(0.4, 5)).abs() < 1e-9, "{min:?}");
    assert!(max.lower <= ruin(0.45, 5) + 1e-12 && ruin(0.45, 5) <= max.upper + 1e-12);
}

fn to_value(md: &Model, i: usize, v: i64) -> Value {
    match md.states[i].domain {
        Domain::Bool => Value::Bool(v != 0),
        Domain::Enum(e) => Value::Enum(e, v as usize),
        _ => Value::Int(v),
    }
}

fn stored(v: Value) -> i64 {
    match v {
        Value::Bool(b) => i64::from(b),
        Value::Int(i) => i,
        Value::Enum(_, k) => k as i64,
        Value::Real(_) => panic!("real"),
    }
}

/// Every transition of the built MDP agrees with the reference evaluator.
#[test]
fn builder_matches_reference_evaluator() {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/cliff_grid.safe")).unwrap();
    for md in [model(&src), model(&egg(0.01))] {
        let m = mdp::build(&md, &BuildOptions::default()).unwrap();
        for s in 0..m.num_states() {
            let vals: Vec<Value> = m.values(s).iter().enumerate().map(|(i, &v)| to_value(&md, i, v)).collect();
            let env = Env { state: &vals, ..Env::default() };
            let mut expected: Vec<(u32, Vec<(Vec<u64>, f64)>)> = Vec::new();
            for cmd in &md.commands {
                if eval(&cmd.guard, &env).unwrap() != Value::Bool(true) {
                    continue;
                }
                let mut dist: Vec<(Vec<u64>, f64)> = Vec::new();
                for b in &cmd.branches {
                    let p = eval(&b.prob, &env).unwrap().as_f64().unwrap();
                    if p == 0.0 {
                        continue;
                    }
                    let mut next: Vec<i64> = vals.iter().map(|v| stored(*v)).collect();
                    for (i, e) in &b.updates {
                        next[*i] = stored(eval(e, &env).unwrap());
                    }
                    let code = m.layout.encode(&next).unwrap();
                    match dist.iter_mut().find(|(c, _)| *c == code) {
                        Some(x) => x.1 += p,
                        None => dist.push((code, p)),
                    }
                }
                expected.push((cmd.action.map_or(NO_ACTION, |a| a as u32), dist));
            }
            // The choices are the enabled commands in order; a state without any has one
            // self-loop (a deadlock).
            if expected.is_empty() {
                expected.push((NO_ACTION, vec![(m.code(s).to_vec(), 1.0)]));
            }
            let got: Vec<(u32, Vec<(Vec<u64>, f64)>)> =
                m.choices(s).map(|c| (m.choice_action[c], m.dist(c).map(|(t, p)| (m.code(t).to_vec(), p)).collect())).collect();
            assert_eq!(got.len(), expected.len(), "state {}", m.show_state(s));
            for ((gc, gd), (ec, ed)) in got.iter().zip(&expected) {
                assert_eq!(gc, ec);
                assert_eq!(gd.len(), ed.len());
                for ((a, p), (b, q)) in gd.iter().zip(ed) {
                    assert_eq!(a, b);
                    assert!((p - q).abs() < 1e-15);
                }
            }
        }
    }
}

/// A ring of `n` states where the agent "hides": each step moves on with probability
/// `1 - 2e`, and leaks to unsafe or to a safe sink with probability `e` each (action `a`); a
/// second action leaks `2e` to unsafe. Pmin(F unsafe) = 1/2 exactly, but it takes ~1/e steps
/// to show.
fn hiding(n: usize, e: f64) -> Mdp {
    let unsafe_s = n as u32;
    let sink = n as u32 + 1;
    let mut m = Mdp {
        choice_start: vec![0],
        trans_start: vec![0],
        succ: vec![],
        prob: vec![],
        choice_action: vec![],
        actions: vec![],
        initial: vec![0],
        layout: StateLayout::new(vec![("s".into(), 0, n as u64 + 2, VarKind::Int)]),
        codes: (0..n as u64 + 2).collect(),
        labels: vec![],
        rewards: vec![],
        deadlocks: 0,
    };
    let push = |m: &mut Mdp, d: &[(u32, f64)]| {
        for &(t, p) in d {
            m.succ.push(t);
            m.prob.push(p);
        }
        m.trans_start.push(m.succ.len() as u32);
        m.choice_action.push(NO_ACTION);
    };
    for i in 0..n {
        let next = ((i + 1) % n) as u32;
        push(&mut m, &[(next, 1.0 - 2.0 * e), (unsafe_s, e), (sink, e)]);
        push(&mut m, &[(next, 1.0 - 2.0 * e), (unsafe_s, 2.0 * e)]);
        m.choice_start.push(m.choice_action.len() as u32);
    }
    for s in [unsafe_s, sink] {
        push(&mut m, &[(s, 1.0)]);
        m.choice_start.push(m.choice_action.len() as u32);
    }
    let mut uns = vec![false; n + 2];
    uns[n] = true;
    m.labels.push(Label { name: "unsafe".into(), states: uns });
    m
}

/// Plain value iteration from 0 with the usual "change below 1e-6" stopping rule.
fn plain_vi_min(m: &Mdp, target: &[bool]) -> f64 {
    let mut x: Vec<f64> = target.iter().map(|&t| if t { 1.0 } else { 0.0 }).collect();
    loop {
        let mut diff: f64 = 0.0;
        for s in 0..m.num_states() {
            if target[s] {
                continue;
            }
            let v = m.choices(s).map(|c| m.dist(c).map(|(t, p)| p * x[t]).sum::<f64>()).fold(f64::INFINITY, f64::min);
            diff = diff.max((v - x[s]).abs());
            x[s] = v;
        }
        if diff < 1e-6 {
            return x[0];
        }
    }
}

#[test]
fn hiding_model_is_never_answered_wrongly() {
    let m = hiding(400, 1e-7);
    let target = m.label("unsafe").unwrap().to_vec();
    let plain = plain_vi_min(&m, &target);
    assert!((plain - 0.5).abs() > 0.4, "plain VI should stop early here (got {plain})");
    let preds = Preds::new(&m);
    let q = Reach { stay: None, target: &target, opt: OptDir::Min };
    // Default: bounds stall, the exact fallback answers.
    let sol = reach(&m, &preds, &q, &SolveOptions::default());
    let iv = sol.at_initial(&m);
    assert!(iv.status != Status::Unknown);
    assert!((iv.estimate() - 0.5).abs() < 1e-9, "{iv:?}");
    // Without the exact fallback and a small sweep budget: unknown, with bounds that hold.
    let opts = SolveOptions { exact_limit: 0, max_sweeps: 2000, ..SolveOptions::default() };
    let iv = reach(&m, &preds, &q, &opts).at_initial(&m);
    assert_eq!(iv.status, Status::Unknown);
    assert!(iv.lower <= 0.5 && 0.5 <= iv.upper, "{iv:?}");
}

/// The slippery gridworld of `bench/gridworld.py` (walls of holes with one-cell bridges, a
/// sparse pattern of extra holes), as PRISM text.
fn gridworld_prism(n: usize) -> String {
    let hole = "((mod(y, 8) = 4 & mod(x + 3 * floor(y / 8), 16) != 0) | (mod(y, 8) != 4 & mod(7 * x + 13 * y, 29) = 0)) & !(x = 0 & y = 0) & !(x = N - 1 & y = N - 1)";
    let moves = [
        ("up", "(y'=min(y+1,N-1))", "(x'=max(x-1,0))", "(x'=min(x+1,N-1))"),
        ("down", "(y'=max(y-1,0))", "(x'=max(x-1,0))", "(x'=min(x+1,N-1))"),
        ("left", "(x'=max(x-1,0))", "(y'=max(y-1,0))", "(y'=min(y+1,N-1))"),
        ("right", "(x'=min(x+1,N-1))", "(y'=max(y-1,0))", "(y'=min(y+1,N-1))"),
    ];
    let mut out = format!("mdp\nconst int N = {n};\nconst double slip = 0.1;\nformula hole = {hole};\nformula at_goal = x = N - 1 & y = N - 1;\nformula done = hole | at_goal;\nmodule grid\n  x : [0..N-1] init 0;\n  y : [0..N-1] init 0;\n");
    for (a, m, s1, s2) in moves {
        out.push_str(&format!("  [{a}] !done -> 1 - slip : {m} + slip / 2 : {s1} + slip / 2 : {s2};\n"));
    }
    out.push_str("  [] done -> true;\nendmodule\nlabel \"hole\" = hole;\nlabel \"goal\" = at_goal;\n");
    out
}

/// Near-flat regions (long stretches where a careful agent loses almost nothing) make the
/// upper bound of plain interval iteration creep down for ~10^11 sweeps. Without direct solves
/// the flat-group certificate must still close the gap, and enclose the exact value.
#[test]
fn gridworld_upper_bound_closes_without_direct_solves() {
    let src = gridworld_prism(40);
    let imported = safespec_prism::import(&src, &[], Some("hole"), Some("goal")).unwrap();
    let text = safespec_lang::fmt::format_spec(&imported.spec, "");
    let md = safespec_lang::check_source(&text).model.unwrap();
    let m = safespec_compiler::mdp::build(&md, &safespec_compiler::mdp::BuildOptions::default()).unwrap();
    let stay: Vec<bool> = m.label("unsafe").unwrap().iter().map(|u| !u).collect();
    let goal = m.label("goal").unwrap().to_vec();
    let preds = Preds::new(&m);
    let q = Reach { stay: Some(&stay), target: &goal, opt: OptDir::Max };
    let exact = reach(&m, &preds, &q, &SolveOptions::default()).at_initial(&m);
    // Sweeps only, and sweeps with a certified approximate policy value from the first sweep.
    for policy_after in [u64::MAX, 1] {
        let opts = SolveOptions { exact_limit: 0, policy_after, ..SolveOptions::default() };
        let sol = reach(&m, &preds, &q, &opts);
        let iterated = sol.at_initial(&m);
        assert_eq!(iterated.status, Status::Converged, "{iterated:?}");
        let tol = 1e-9 * exact.estimate();
        assert!(iterated.lower <= exact.upper + tol && exact.lower <= iterated.upper + tol, "{iterated:?} vs {exact:?}");
        assert!(iterated.upper - iterated.lower <= 2.0 * 1e-6 * iterated.estimate(), "{iterated:?}");
        if policy_after == 1 {
            // The policy value is certified, so the lower bound is already final: few sweeps.
            assert!(sol.sweeps < 64, "{} sweeps", sol.sweeps);
        }
    }
}
