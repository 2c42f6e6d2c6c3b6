//! `safe-actions` (invariant by default, `--one-step`) and continuous `classes` on the braking
//! cart and egg curling (issue 22).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::process::{Command, Output};

const CART: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/braking_cart.safe");
const EGG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/egg_curling.safe");

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("safespec_invariance_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn a_cart_too_fast_to_stop_has_no_safe_action() {
    // One step ahead every brake is fine ...
    let o = run(&["safe-actions", CART, "--state", "x=7,v=5", "--one-step", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["proven"], "one-step");
    assert_eq!(v["safe_intervals"], serde_json::json!([[0.0, 3.0]]));
    let o = run(&["safe-actions", CART, "--state", "x=7,v=5", "--one-step"]);
    assert!(stdout(&o).contains("proven: one-step"), "{}", stdout(&o));
    // ... but a crash is certain: the invariant answer has none (exit 1).
    let o = run(&["safe-actions", CART, "--state", "x=7,v=5", "--format", "json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["proven"], "invariant");
    assert_eq!(v["safe_intervals"], serde_json::json!([]));
    assert_ne!(v["state_class"], "invariant");
    let o = run(&["safe-actions", CART, "--state", "x=7,v=5"]);
    let t = stdout(&o);
    assert!(t.contains("safe b: none") && t.contains("invariant set"), "{t}");
}

#[test]
fn where_braking_helps_the_hard_brakes_are_safe() {
    // At v = 3: standing far from the wall every brake is safe, near it none is; in between
    // (found by bisection on x) only the harder brakes, an upper range ending at 3.
    let answer = |x: f64| {
        let st = format!("x={x},v=3");
        let o = run(&["safe-actions", CART, "--state", &st, "--cells", "64", "--near", "b=0", "--format", "json"]);
        let v = json(&o);
        let iv = v["safe_intervals"].as_array().unwrap().clone();
        assert_eq!(o.status.code(), Some(if iv.is_empty() { 1 } else { 0 }), "{}", stderr(&o));
        (iv, v)
    };
    assert_eq!(answer(0.0).0, vec![serde_json::json!([0.0, 3.0])]);
    assert!(answer(6.0).0.is_empty());
    let (mut all, mut none) = (0.0, 6.0);
    let mut found = None;
    for _ in 0..10 {
        let mid = 0.5 * (all + none);
        let (iv, v) = answer(mid);
        if iv.is_empty() {
            none = mid;
        } else if iv[0][0] == 0.0 {
            all = mid;
        } else {
            found = Some((iv, v));
            break;
        }
    }
    let (iv, v) = found.expect("a state where only some brakes are safe");
    assert_eq!(iv.last().unwrap()[1], 3.0);
    assert_eq!(v["max_safe_action"], 3.0);
    let lo = iv[0][0].as_f64().unwrap();
    assert!(lo > 0.0);
    assert_eq!(v["nearest_safe_action"]["b"].as_f64().unwrap(), lo);
    // The same bytes again.
    let a = run(&["safe-actions", CART, "--state", "x=2,v=3", "--cells", "64", "--format", "json"]);
    let b = run(&["safe-actions", CART, "--state", "x=2,v=3", "--cells", "64", "--format", "json"]);
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn egg_curling_says_which_answer_it_proved() {
    // As shipped, the weakest push 0.05 leaves the egg in place for every p, so the whole table
    // is invariant and the invariant pushes at x = 1 are those whose successor stays on the
    // table: u <= e/10 for the worst p = 10, the same bound as one step ahead.
    let e10 = std::f64::consts::E / 10.0;
    let o = run(&["safe-actions", EGG, "--state", "x=1", "--cells", "64", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["proven"], "invariant");
    assert_eq!(v["safe_intervals"][0][0], 0.05);
    let m = v["max_safe_action"].as_f64().unwrap();
    assert!(m <= e10 && m > 0.85 * e10, "{m}");
    let o = run(&["safe-actions", EGG, "--state", "x=1", "--one-step", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["proven"], "one-step");
    let m = v["max_safe_action"].as_f64().unwrap();
    assert!(m <= e10 && m > 0.98 * e10, "{m}");
    // With the weakest push 0.1 (the double 0.1000000000000000055…), at p = 10 every push moves
    // the egg a little, so over an unbounded horizon no state is provably viable: the invariant
    // answer is empty, while one step ahead pushes up to e/10 are still safe.
    let spec = tmp("egg-0.1.safe");
    let src = std::fs::read_to_string(EGG).unwrap().replace("real in [0.05, 100]", "real in [0.1, 100]");
    std::fs::write(&spec, src).unwrap();
    let spec = spec.to_str().unwrap();
    let o = run(&["safe-actions", spec, "--state", "x=1", "--cells", "64", "--format", "json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["proven"], "invariant");
    assert_eq!(v["safe_intervals"], serde_json::json!([]));
    let o = run(&["safe-actions", spec, "--state", "x=1", "--one-step", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(json(&o)["max_safe_action"].as_f64().unwrap() > 0.98 * e10);
}

#[test]
fn continuous_classes_with_an_svg_map() {
    let svg = tmp("cart.svg");
    let o = run(&["classes", CART, "--cells", "48", "--format", "json", "--svg", svg.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["proven"], "invariant");
    assert!(v["analysis"]["closure_rechecked"].as_u64().unwrap() > 0);
    let n: Vec<u64> = v["cells_per_axis"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
    assert_eq!(n, vec![96, 96]);
    let map = v["map"].as_str().unwrap();
    assert_eq!(map.len(), 96 * 96);
    let s = &v["summary"];
    let total: u64 = ["unsafe", "critical", "safe"].iter().map(|c| s[c]["cells"].as_u64().unwrap()).sum();
    assert_eq!(total, 96 * 96);
    for c in ["unsafe", "critical", "safe"] {
        assert!(s[c]["cells"].as_u64().unwrap() > 0, "{c}");
    }
    // At rest far from the wall every brake is safe (cell (0, 0)); at full speed at the wall the
    // state is unsafe (the last cell).
    assert_eq!(&map[..1], "s");
    assert_eq!(&map[map.len() - 1..], "u");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("critical"));
    let o = run(&["classes", CART, "--cells", "48"]);
    assert!(stdout(&o).contains("critical"), "{}", stdout(&o));
}

#[test]
fn bad_invariance_input_is_exit_2() {
    let o = run(&["safe-actions", CART, "--state", "x=7,v=5", "--cells", "0"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["classes", CART, "--cells", "100000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("exceed"), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
}

#[test]
fn observations_shrink_the_plausible_box_and_grow_the_invariant_set() {
    let obs = tmp("cart_obs.csv");
    let o = run(&["sample-observations", CART, "--count", "20", "--seed", "3", "--out", obs.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let frac = |extra: &[&str]| {
        let mut args = vec!["classes", CART, "--cells", "48", "--format", "json"];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        json(&o)
    };
    let declared = frac(&[]);
    let pruned = frac(&["--observations", obs.to_str().unwrap()]);
    assert_eq!(declared["pruning"], "declared");
    assert_eq!(pruned["pruning"], "box");
    let mu = pruned["plausible_box"]["mu"].as_array().unwrap();
    assert!(mu[0].as_f64().unwrap() > 0.4 && mu[1].as_f64().unwrap() < 0.6, "{mu:?}");
    let f = |v: &serde_json::Value| v["analysis"]["invariant_fraction"].as_f64().unwrap();
    assert!(f(&pruned) > f(&declared), "{} vs {}", f(&pruned), f(&declared));
}
