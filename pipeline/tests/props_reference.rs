//! PRISM properties (`safespec_pipeline::props`) against an independent brute-force reference:
//! pseudo-random small MDPs and DTMCs written as PRISM text, every path formula (F, G, U, with
//! and without step bounds) in both directions, checked through the whole path (props parser,
//! import with synthetic labels, build, verifier), and compared with plain value iteration
//! (unbounded) or exact step-by-step iteration (bounded) on the explicit reference model of
//! `prism/tests/common`, which never goes through the import.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

#[path = "../../prism/tests/common/mod.rs"]
mod common;

use common::{explore, RefModel};
use safespec_pipeline::props::{self, PropsSource};
use safespec_pipeline::Spec;
use safespec_verifier::solve::SolveOptions;

/// A deterministic generator (64-bit LCG).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self, n: u64) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 33) % n
    }
}

/// A random model over `x : [0..n-1]`: per state one to three commands, each a distribution
/// over up to three successors with probabilities in quarters or tenths.
struct Table {
    n: usize,
    commands: Vec<Vec<Vec<(f64, String, usize)>>>,
    a: Vec<bool>,
    b: Vec<bool>,
    initial: Vec<usize>,
}

fn table(seed: u64, n: usize, dtmc: bool) -> Table {
    let mut r = Lcg(seed);
    let mut commands = Vec::new();
    for _ in 0..n {
        let k = if dtmc { 1 } else { 1 + r.next(3) as usize };
        let mut cs = Vec::new();
        for _ in 0..k {
            let split: &[(f64, &str)] = match r.next(4) {
                0 => &[(1.0, "1")],
                1 => &[(0.25, "0.25"), (0.75, "0.75")],
                2 => &[(0.1, "0.1"), (0.2, "0.2"), (0.7, "0.7")],
                _ => &[(0.5, "0.5"), (0.5, "0.5")],
            };
            cs.push(split.iter().map(|(p, t)| (*p, t.to_string(), r.next(n as u64) as usize)).collect());
        }
        commands.push(cs);
    }
    let a = (0..n).map(|_| r.next(4) == 0).collect();
    let b = (0..n).map(|_| r.next(3) != 0).collect();
    let initial = if r.next(2) == 0 { vec![0] } else { vec![0, n / 2] };
    Table { n, commands, a, b, initial }
}

fn set_expr(set: &[bool]) -> String {
    let parts: Vec<String> = set.iter().enumerate().filter(|(_, x)| **x).map(|(i, _)| format!("x={i}")).collect();
    if parts.is_empty() {
        "false".into()
    } else {
        parts.join(" | ")
    }
}

fn prism_text(t: &Table, dtmc: bool) -> String {
    let mut s = format!("{}\nmodule m\n  x : [0..{}];\n", if dtmc { "dtmc" } else { "mdp" }, t.n - 1);
    for (i, cs) in t.commands.iter().enumerate() {
        for c in cs {
            let upd: Vec<String> = c.iter().map(|(_, p, j)| format!("{p}:(x'={j})")).collect();
            s.push_str(&format!("  [] x={i} -> {};\n", upd.join(" + ")));
        }
    }
    let init: Vec<String> = t.initial.iter().map(|i| format!("x={i}")).collect();
    s.push_str(&format!("endmodule\ninit {} endinit\n", init.join(" | ")));
    s.push_str(&format!("label \"a\" = {};\nlabel \"b\" = {};\n", set_expr(&t.a), set_expr(&t.b)));
    s
}

fn reference(t: &Table) -> RefModel<usize> {
    explore(t.initial.clone(), |&s| t.commands[s].iter().map(|c| c.iter().map(|(p, _, j)| (*p, *j)).collect()).collect())
}

/// `P{max|min}(stay U<=k target)` (`k = None`: unbounded, by value iteration from 0 to its
/// least fixpoint) per reference state.
fn until(r: &RefModel<usize>, stay: &[bool], target: &[bool], k: Option<u32>, max: bool) -> Vec<f64> {
    let n = r.states.len();
    let tgt: Vec<bool> = (0..n).map(|s| target[r.states[s]]).collect();
    let st: Vec<bool> = (0..n).map(|s| stay[r.states[s]]).collect();
    let mut x: Vec<f64> = tgt.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect();
    let rounds = k.map_or(200_000, |k| k as usize);
    for _ in 0..rounds {
        let mut next = x.clone();
        let mut delta: f64 = 0.0;
        for s in 0..n {
            if tgt[s] || !st[s] {
                continue;
            }
            let vals = r.choices[s].iter().map(|c| c.iter().map(|(u, p)| p * x[*u]).sum::<f64>());
            let v = if max { vals.fold(0.0, f64::max) } else { vals.fold(1.0, f64::min) };
            delta = delta.max((v - x[s]).abs());
            next[s] = v;
        }
        x = next;
        if k.is_none() && delta < 1e-15 {
            break;
        }
    }
    x
}

fn extreme(r: &RefModel<usize>, v: &[f64], max: bool) -> f64 {
    let it = r.initial.iter().map(|&s| v[s]);
    if max {
        it.fold(f64::NEG_INFINITY, f64::max)
    } else {
        it.fold(f64::INFINITY, f64::min)
    }
}

/// Per property: lower and upper bound, value, and a threshold's verdict.
type Got = (f64, f64, Option<f64>, Option<Option<bool>>);

/// Run `props_text` on `model_text` through the pipeline.
fn run(model_text: &str, props_text: &str, tag: &str) -> Vec<Got> {
    let dir = std::env::temp_dir().join(format!("safespec-props-ref-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{tag}.prism"));
    std::fs::write(&file, model_text).unwrap();
    let file = file.to_string_lossy().into_owned();
    let prepared = props::prepare(&file, &[], vec![PropsSource { name: "p".into(), text: props_text.into() }]).unwrap();
    let model = prepared.translation.check().unwrap();
    let spec = Spec { file: file.clone(), source: prepared.translation.text().to_string(), model, warnings: Vec::new() };
    let (m, _) = prepared.translation.build(&spec).unwrap();
    let report = props::check_all(&prepared, &spec.model, &m, &SolveOptions::default()).unwrap();
    report.properties.iter().map(|p| (p.quantity.lower, p.quantity.upper, p.quantity.value, p.holds)).collect()
}

#[test]
fn every_path_formula_agrees_with_brute_force() {
    let mut checked = 0;
    for seed in 0..24u64 {
        let dtmc = seed % 3 == 0;
        let n = 4 + (seed as usize % 7);
        let t = table(seed, n, dtmc);
        let r = reference(&t);
        let all = vec![true; n];
        let not_a: Vec<bool> = t.a.iter().map(|x| !x).collect();
        let not_b: Vec<bool> = t.b.iter().map(|x| !x).collect();
        let k = 1 + (seed % 5) as u32;
        // (property, reference value)
        let mut cases: Vec<(String, f64)> = Vec::new();
        let dirs: &[(&str, bool)] = if dtmc { &[("P", true)] } else { &[("Pmax", true), ("Pmin", false)] };
        for &(op, max) in dirs {
            let ext = |v: Vec<f64>, m: bool| extreme(&r, &v, m);
            cases.push((format!("{op}=? [ F \"a\" ]"), ext(until(&r, &all, &t.a, None, max), max)));
            cases.push((format!("{op}=? [ F<={k} \"a\" ]"), ext(until(&r, &all, &t.a, Some(k), max), max)));
            cases.push((format!("{op}=? [ \"b\" U \"a\" ]"), ext(until(&r, &t.b, &t.a, None, max), max)));
            cases.push((format!("{op}=? [ \"b\" U<{k} \"a\" ]"), ext(until(&r, &t.b, &t.a, Some(k - 1), max), max)));
            // G φ = 1 − P(F ¬φ) with the direction swapped, extreme over initial states in
            // the property's direction.
            let g: Vec<f64> = until(&r, &all, &not_b, None, !max).iter().map(|v| 1.0 - v).collect();
            cases.push((format!("{op}=? [ G \"b\" ]"), ext(g, max)));
            let g: Vec<f64> = until(&r, &all, &not_b, Some(k), !max).iter().map(|v| 1.0 - v).collect();
            cases.push((format!("{op}=? [ G<={k} \"b\" ]"), ext(g, max)));
            let g: Vec<f64> = until(&r, &all, &t.a, None, !max).iter().map(|v| 1.0 - v).collect();
            cases.push((format!("{op}=? [ G !\"a\" ]"), ext(g, max)));
            let _ = &not_a;
        }
        let text: Vec<&str> = cases.iter().map(|(p, _)| p.as_str()).collect();
        let got = run(&prism_text(&t, dtmc), &text.join("\n"), &format!("m{seed}"));
        assert_eq!(got.len(), cases.len());
        for ((p, want), (lo, hi, value, _)) in cases.iter().zip(&got) {
            assert!(*lo <= want + 1e-9 && *want <= hi + 1e-9, "seed {seed} {p}: [{lo}, {hi}] misses {want}");
            let v = value.unwrap_or_else(|| panic!("seed {seed} {p}: unknown [{lo}, {hi}]"));
            assert!((v - want).abs() <= 1e-6, "seed {seed} {p}: {v} vs {want}");
            checked += 1;
        }
        // Thresholds: decided like the worst initial state over all schedulers.
        if !dtmc {
            let pmax = extreme(&r, &until(&r, &all, &t.a, None, true), true);
            let pmin = extreme(&r, &until(&r, &all, &t.a, None, false), false);
            let bound = 0.5;
            let got = run(&prism_text(&t, dtmc), "P<=0.5 [ F \"a\" ]\nP>=0.5 [ F \"a\" ]", &format!("t{seed}"));
            for ((_, _, _, holds), truth) in got.iter().zip([pmax <= bound, pmin >= bound]) {
                // Undecided only where the truth is within rounding of the threshold.
                match holds {
                    Some(Some(h)) => assert_eq!(*h, truth, "seed {seed}"),
                    Some(None) => assert!((pmax - bound).abs() < 1e-6 || (pmin - bound).abs() < 1e-6, "seed {seed}"),
                    None => panic!("a threshold without a verdict"),
                }
            }
        }
    }
    assert!(checked > 200, "{checked}");
}
