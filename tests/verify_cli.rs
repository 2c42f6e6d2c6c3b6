//! `safespec verify`, `classes` and `import` driven through the CLI, including a few small
//! QVBS instances checked against the reference state counts and values in references.json.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_safespec"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn qvbs() -> Option<PathBuf> {
    let p = root().join("../shared/benchmarks/qvbs");
    p.exists().then_some(p)
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = bin().args(args).current_dir(root()).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("bad JSON ({e}): {s}"))
}

#[test]
fn egg_table_holds_with_exact_values() {
    let (code, out, err) = run(&["verify", "specs/egg_table.safe", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let j = json(&out);
    assert_eq!(j["states"], 2);
    assert_eq!(j["choices"], 3);
    assert_eq!(j["transitions"], 4);
    let p = &j["properties"][0];
    assert_eq!(p["name"], "gentle_first_push");
    assert_eq!(p["holds"], true);
    assert!((p["value"].as_f64().unwrap() - 0.01).abs() < 1e-12);
    assert!(p["lower"].as_f64().unwrap() <= 0.01 && 0.01 <= p["upper"].as_f64().unwrap());
}

#[test]
fn violated_property_exits_1() {
    let dir = std::env::temp_dir().join(format!("safespec-verify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("egg_bad.safe");
    let src = std::fs::read_to_string(root().join("specs/egg_table.safe")).unwrap().replace("<= 0.05", "<= 0.001");
    std::fs::write(&spec, src).unwrap();
    let (code, out, _) = run(&["verify", spec.to_str().unwrap(), "--format", "json"]);
    assert_eq!(code, 1);
    assert_eq!(json(&out)["properties"][0]["holds"], false);
}

#[test]
fn cliff_grid_reach_avoid() {
    let (code, out, err) = run(&["verify", "specs/cliff_grid.safe", "--format", "json"]);
    let j = json(&out);
    assert_eq!(j["holds"], true, "{err}");
    assert_eq!(code, 0, "every cliff_grid property holds, so the exit code is 0: {err}");
    assert_eq!(j["states"], 24);
    let p = j["properties"].as_array().unwrap().iter().find(|p| p["name"] == "reach_safely").unwrap();
    let (lo, hi) = (p["lower"].as_f64().unwrap(), p["upper"].as_f64().unwrap());
    assert!(lo <= hi && hi - lo <= 2e-6 * hi);
    assert!((p["value"].as_f64().unwrap() - 0.995_459).abs() < 1e-5);
}

#[test]
fn classes_shield_meets_bound_and_keeps_goal() {
    let (code, out, err) = run(&["classes", "specs/cliff_grid.safe", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let j = json(&out);
    let rec = j["recommended_shield"].as_str().unwrap();
    let s = j["shields"].as_array().unwrap().iter().find(|s| s["name"] == rec).unwrap();
    assert_eq!(s["meets_bound"], true);
    assert!(s["worst_pmax_unsafe"]["upper"].as_f64().unwrap() <= j["bound"].as_f64().unwrap());
    assert!(s["best_reach_avoid"]["value"].as_f64().unwrap() > 0.99);
    // The one-step shield has no global guarantee on this grid.
    let one = j["shields"].as_array().unwrap().iter().find(|s| s["name"] == "one_step").unwrap();
    assert_eq!(one["worst_pmax_unsafe"]["value"].as_f64().unwrap(), 1.0);
    assert_eq!(j["per_state"].as_array().unwrap().len(), 24);
}

#[test]
fn continuous_spec_is_not_yet_supported() {
    let (code, _, err) = run(&["verify", "specs/egg_curling.safe"]);
    assert_eq!(code, 2);
    assert!(err.contains("not yet supported for continuous specs"), "{err}");
}

#[test]
fn unsupported_prism_is_a_located_error() {
    let dir = std::env::temp_dir().join(format!("safespec-prism-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("m.prism");
    std::fs::write(&f, "ctmc\nmodule m\n x : [0..1];\n [] x=0 -> 2 : (x'=1);\nendmodule\n").unwrap();
    let (code, _, err) = run(&["import", f.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains(":1:1: error") && err.contains("ctmc"), "{err}");
    std::fs::write(
        &f,
        "mdp\nconst int K;\nmodule m\n x : [0..K];\n [a] x<K -> 0.5 : (x'=x+1) + 0.5 : true;\nendmodule\nlabel \"top\" = x=K;\n",
    )
    .unwrap();
    let (code, _, err) = run(&["import", f.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("--const K=VALUE"), "{err}");
    let (code, out, err) = run(&["verify", "--prism", f.to_str().unwrap(), "--const", "K=3", "--label", "top", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let j = json(&out);
    assert_eq!(j["states"], 4);
    assert_eq!(j["pmax"]["value"], 1.0);
    assert_eq!(j["pmin"]["value"], 1.0);
}

fn prism_check(q: &Path, file: &str, consts: &str, label: &str) -> serde_json::Value {
    let path = q.join(file);
    let mut args = vec!["verify", "--prism", path.to_str().unwrap(), "--label", label, "--format", "json"];
    if !consts.is_empty() {
        args.extend(["--const", consts]);
    }
    let (code, out, err) = run(&args);
    assert_eq!(code, 0, "{file}: {err}");
    let j = json(&out);
    for k in ["states", "choices", "transitions", "pmax", "pmin"] {
        assert!(j.get(k).is_some(), "missing {k}");
    }
    j
}

#[test]
fn qvbs_small_instances_match_references() {
    let q = qvbs().expect("the QVBS corpus must be at ../shared/benchmarks/qvbs");
    // pacman MAXSTEPS=5: 498 states, crash = Pmin(F "Crash") = 0.5511.
    let j = prism_check(&q, "pacman/pacman.nm", "MAXSTEPS=5", "Crash");
    assert_eq!(j["states"], 498);
    assert!((j["pmin"]["value"].as_f64().unwrap() - 0.5511).abs() < 1e-6);
    // consensus N=2 K=2: 272 states; the protocol finishes with probability 1.
    let j = prism_check(&q, "consensus/consensus.2.prism", "K=2", "finished");
    assert_eq!(j["states"], 272);
    assert_eq!(j["pmin"]["value"], 1.0);
    // csma 2-2: 1038 states.
    let j = prism_check(&q, "csma/csma.2-2.prism", "", "all_delivered");
    assert_eq!(j["states"], 1038);
    // resource-gathering B=200: 24064 states.
    let j = prism_check(&q, "resource-gathering/resource-gathering.pm", "B=200,GOLD_TO_COLLECT=15,GEM_TO_COLLECT=15", "success");
    assert_eq!(j["states"], 24064);
    // firewire (false) delay=3 deadline=200: 4093 states; a leader is elected (`done`) surely.
    // Its synchronised products are the case the builder's shared guard conjuncts speed up.
    let j = prism_check(&q, "firewire/firewire.false.prism", "delay=3,deadline=200", "done");
    assert_eq!(j["states"], 4093);
    assert_eq!(j["pmin"]["value"], 1.0);
}

#[test]
fn an_unsafe_policy_table_exits_1_with_a_counterexample_that_replays() {
    let dir = std::env::temp_dir().join(format!("safespec-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("policy.json");
    std::fs::write(&p, r#"[{"state": {"x": 0, "y": 0}, "action": "right"}]"#).unwrap();
    let (code, out, err) = run(&["verify", "specs/cliff_grid.safe", "--policy", p.to_str().unwrap(), "--format", "json"]);
    assert_eq!(code, 1, "{err}");
    let v = json(&out);
    let pr = &v["policy"];
    assert_eq!(pr["holds"], false);
    let cp = pr["counterexample_probability"].as_f64().unwrap();
    let rp = pr["replayed_probability"].as_f64().unwrap();
    assert!((cp - 0.9).abs() < 1e-12 && (rp - cp).abs() < 1e-12, "{pr}");
    assert_eq!(pr["counterexample"].as_array().unwrap().len(), 2);
}

#[test]
fn the_shield_policy_meets_the_bound_and_bad_policies_exit_2() {
    let (code, out, err) = run(&["verify", "specs/cliff_grid.safe", "--policy", "shield", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["policy"]["holds"], true);
    let dir = std::env::temp_dir().join(format!("safespec-policy-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.json");
    std::fs::write(&p, r#"[{"state": {"x": 0}, "action": "right"}]"#).unwrap();
    assert_eq!(run(&["verify", "specs/cliff_grid.safe", "--policy", p.to_str().unwrap()]).0, 2);
}

const POLICY_SPEC: &str = "spec corridor
delta 0.05
state x: int in [0, 3] init 0
action step, jump
transitions {
  [step] x < 2 -> 0.99: (x' = x + 1) + 0.01: (x' = 3)
  [jump] x < 2 -> 0.5: (x' = 2) + 0.5: (x' = 3)
  [] x >= 2 -> true
}
unsafe fell: x == 3
verify {
  safe_run: policy safe
  short_run: policy safe horizon 1
}
";

fn policy_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("safespec-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn policy_safe_needs_a_policy_and_is_decided_with_one() {
    let dir = policy_dir("policy-safe");
    let spec = dir.join("corridor.safe");
    std::fs::write(&spec, POLICY_SPEC).unwrap();
    let spec = spec.to_str().unwrap();
    let (code, out, _) = run(&["verify", spec, "--format", "json"]);
    assert_eq!(code, 1, "undecided without a policy");
    assert!(json(&out)["properties"][0]["holds"].is_null());
    // Stepping twice: Pmax(F unsafe) = 1 - 0.99^2 = 0.0199 <= δ; one step: 0.01.
    let good = dir.join("good.csv");
    std::fs::write(&good, "x,action\n0,step\n1,step\n").unwrap();
    let (code, out, err) = run(&["verify", spec, "--policy", good.to_str().unwrap(), "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    assert_eq!(v["properties"][0]["holds"], true);
    assert!((v["properties"][0]["value"].as_f64().unwrap() - 0.0199).abs() < 1e-9);
    assert!((v["properties"][1]["value"].as_f64().unwrap() - 0.01).abs() < 1e-9);
    // Jumping at x = 1 half the time: 0.01 + 0.99 * (0.5 * 0.01 + 0.5 * 0.5) > δ.
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "x,action,probability\n0,step,1\n1,step,0.5\n1,jump,0.5\n").unwrap();
    let (code, out, _) = run(&["verify", spec, "--policy", bad.to_str().unwrap(), "--format", "json"]);
    assert_eq!(code, 1);
    let v = json(&out);
    assert_eq!(v["properties"][0]["holds"], false);
    assert!((v["properties"][0]["value"].as_f64().unwrap() - (0.01 + 0.99 * 0.255)).abs() < 1e-9);
}

#[test]
fn a_bad_csv_row_is_a_located_error() {
    let dir = policy_dir("policy-csv-bad");
    let spec = dir.join("corridor.safe");
    std::fs::write(&spec, POLICY_SPEC).unwrap();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "x,action\n0,step\nnine,step\n").unwrap();
    let (code, out, err) = run(&["verify", spec.to_str().unwrap(), "--policy", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(err.contains("bad.csv: line 3: `x` must be an integer, got `nine`"), "{err}");
}

#[test]
fn json_reports_are_byte_identical_and_carry_no_timing() {
    for args in
        [&["verify", "specs/cliff_grid.safe", "--format", "json"][..], &["classes", "specs/cliff_grid.safe", "--format", "json"][..]]
    {
        let (_, a, _) = run(args);
        let (_, b, _) = run(args);
        assert_eq!(a, b, "{args:?}");
        assert!(!a.contains("millis") && !a.contains("seconds"), "{args:?}");
    }
}

fn fixture(name: &str) -> String {
    root().join("verifier/tests/fixtures").join(name).to_str().unwrap().to_string()
}

/// Every number carries its status, and an undecided one shows no value: the 400-state pits
/// grid (`bench/gridworld.py 20`) and Haddad–Monmege N = 100 are either decided with bounds
/// that contain the exact value or reported unknown with exit 1 — never a bare value.
#[test]
fn prism_quantities_carry_their_status() {
    for (file, label) in [("pits20.prism", "pit"), ("haddad_monmege_20.prism", "Target"), ("haddad_monmege_100.prism", "Target")] {
        let path = fixture(file);
        let (code, out, err) = run(&["verify", "--prism", &path, "--label", label, "--format", "json"]);
        let j = json(&out);
        let mut all_known = true;
        for k in ["pmax", "pmin"] {
            let qty = &j[k];
            let status = qty["status"].as_str().unwrap_or_else(|| panic!("{file} {k}: no status: {qty}"));
            assert!(["exact", "converged", "unknown"].contains(&status), "{file} {k}: {qty}");
            assert!(qty["method"].is_string(), "{file} {k}: {qty}");
            let (lo, hi) = (qty["lower"].as_f64().unwrap(), qty["upper"].as_f64().unwrap());
            assert!(lo <= hi, "{file} {k}: {qty}");
            if status == "unknown" {
                all_known = false;
                assert!(qty.get("value").is_none(), "{file} {k}: an unknown quantity shows a value: {qty}");
            } else {
                let v = qty["value"].as_f64().unwrap();
                assert!(lo <= v && v <= hi, "{file} {k}: {qty}");
            }
        }
        // Haddad–Monmege: the value is 7/10 from the initial state (both directions: a DTMC).
        if file.starts_with("haddad") {
            for k in ["pmax", "pmin"] {
                let (lo, hi) = (j[k]["lower"].as_f64().unwrap(), j[k]["upper"].as_f64().unwrap());
                assert!(lo <= 0.7 && 0.7 <= hi, "{file} {k}: {}", j[k]);
            }
        }
        assert_eq!(code, if all_known { 0 } else { 1 }, "{file}: {err}");
        // The text output says `unknown [lo, hi]` for an undecided quantity and the status of a known one.
        let (_, text, _) = run(&["verify", "--prism", &path, "--label", label]);
        assert!(text.contains(&format!("Pmax(F \"{label}\")")), "{text}");
        for k in ["pmax", "pmin"] {
            let want = match j[k]["status"].as_str().unwrap() {
                "unknown" => "unknown [",
                "exact" => "(exact)",
                _ => "(converged in [",
            };
            assert!(text.contains(want), "{file}: {k} should read {want:?}: {text}");
        }
    }
}

/// The text output names the spec's own labels and formulas as written.
#[test]
fn text_output_names_the_specs_labels() {
    let (code, out, err) = run(&["verify", "specs/cliff_grid.safe"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("Pmax(!unsafe U goal) >= 0.8"), "{out}");
    assert!(out.contains("Pmin(F unsafe) <= 0.2"), "{out}");
    assert!(!out.contains("target"), "{out}");
    let (_, out, _) = run(&["verify", "specs/cliff_grid.safe", "--format", "json"]);
    let j = json(&out);
    for p in j["properties"].as_array().unwrap() {
        assert!(p["status"].is_string() && p["method"].is_string(), "{p}");
    }
}

/// `policy safe` in a discrete spec (tests/golden/W0002_policy_safe_discrete.safe): `check`
/// warns (W0002, exit 0); `verify` without `--policy` reports it unknown and exits 1 — in
/// text, JSON and `--exact` — never holds; `--policy FILE` decides it either way.
#[test]
fn discrete_policy_safe_without_a_policy_is_unknown_never_holds() {
    let spec = "tests/golden/W0002_policy_safe_discrete.safe";
    let (code, _, err) = run(&["check", spec]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("safespec::W0002") && err.contains("--policy FILE"), "{err}");
    let (code, out, _) = run(&["verify", spec]);
    assert_eq!(code, 1, "{out}");
    let line = out.lines().find(|l| l.contains("never_crashes")).unwrap();
    assert!(line.contains("unknown") && !line.contains("holds"), "{out}");
    let (code, out, _) = run(&["verify", spec, "--format", "json"]);
    assert_eq!(code, 1, "{out}");
    let j = json(&out);
    assert_eq!(j["properties"][0]["name"], "never_crashes");
    assert!(j["properties"][0]["holds"].is_null(), "{out}");
    assert!(j["holds"].is_null(), "{out}");
    let (code, out, _) = run(&["verify", spec, "--exact"]);
    assert_eq!(code, 1, "{out}");
    assert!(out.lines().any(|l| l.contains("never_crashes") && l.contains("unknown")), "{out}");
    let dir = std::env::temp_dir().join(format!("safespec-w0002-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let table = |first: &str| {
        let p = dir.join(format!("{first}.json"));
        let rows = format!(
            r#"[{{"state": {{"s": 0}}, "action": "{first}"}}, {{"state": {{"s": 1}}, "action": "stay"}}, {{"state": {{"s": 2}}, "action": "stay"}}]"#
        );
        std::fs::write(&p, rows).unwrap();
        p.to_str().unwrap().to_string()
    };
    let (code, out, err) = run(&["verify", spec, "--policy", &table("stay")]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.lines().any(|l| l.contains("never_crashes") && l.contains("holds")), "{out}");
    let (code, out, err) = run(&["verify", spec, "--policy", &table("go")]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.lines().any(|l| l.contains("never_crashes") && l.contains("VIOLATED")), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}
