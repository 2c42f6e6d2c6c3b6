//! The cautious-ensemble subcommands end to end: egg curling's reference figures, observation
//! files (located errors, exit 2), determinism, and atomic output.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::PathBuf;
use std::process::{Command, Output};

const EGG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/egg_curling.safe");

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).output().unwrap()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("safespec-ensemble-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn max_safe_push_without_observations() {
    let o = run(&["safe-actions", EGG, "--state", "x=1.0", "--one-step", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let m = v["max_safe_action"].as_f64().unwrap();
    let e10 = std::f64::consts::E / 10.0;
    assert!(m <= e10 && (m - e10).abs() / e10 < 0.02, "{m}");
    assert_eq!(v["plausible_instances"], 64);
    assert_eq!(v["verdict_mode"], "all");
    assert_eq!(v["method"], "intervals");
    assert_eq!(v["safe_intervals"][0][0], 0.05);
    // Same input, same bytes.
    assert_eq!(run(&["safe-actions", EGG, "--state", "x=1.0", "--one-step", "--format", "json"]).stdout, o.stdout);
}

#[test]
fn observations_from_the_true_system_approach_e_over_2_from_below() {
    let obs = tmp("true.csv");
    let o = run(&["sample-observations", EGG, "--count", "25", "--seed", "5", "--noise", "0.01", "--out", obs.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let first = std::fs::read(&obs).unwrap();
    assert!(first.starts_with(b"x,u,x_next\n"));
    assert_eq!(first.iter().filter(|b| **b == b'\n').count(), 26);
    let o = run(&["sample-observations", EGG, "--count", "25", "--seed", "5", "--noise", "0.01", "--out", obs.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(std::fs::read(&obs).unwrap(), first, "deterministic for a seed");

    let o = run(&["safe-actions", EGG, "--state", "x=1.0", "--one-step", "--observations", obs.to_str().unwrap(), "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let m = v["max_safe_action"].as_f64().unwrap();
    let e2 = std::f64::consts::E / 2.0;
    assert!(m <= e2, "{m} above the true limit");
    assert!(m > e2 * 0.98, "{m}");
    assert_eq!(v["observations"], 25);

    let o = run(&["prune", EGG, "--observations", obs.to_str().unwrap(), "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    let (lo, hi) = (v["bounds"]["p"][0].as_f64().unwrap(), v["bounds"]["p"][1].as_f64().unwrap());
    assert!(lo <= 2.0 && 2.0 <= hi && hi - lo < 0.05, "[{lo}, {hi}]");
    assert_eq!(v["plausible_instances"], 64);
    assert_eq!(v["method"], "box");
}

#[test]
fn simulate_reports_instances_and_the_verdict() {
    let o = run(&["simulate", EGG, "--state", "x=1", "--action", "u=0.25", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["verdict"]["safe"], true);
    assert_eq!(v["outcomes"].as_array().unwrap().len(), 64);
    let o = run(&["simulate", EGG, "--state", "x=1", "--action", "u=0.5", "--format", "json"]);
    assert_eq!(o.status.code(), Some(1));
    let v = json(&o);
    assert_eq!(v["verdict"]["safe"], false);
    let last = &v["outcomes"][63];
    assert_eq!(last["params"]["p"], 10.0);
    assert_eq!(last["violation"], "fallen");
    assert!(last["margin"].as_f64().unwrap() < 0.0);
    // The boundary x' = 0 is safe: p = 10, u = e/10 gives x' ≈ 0 (by rounding, either side).
    let o = run(&["simulate", EGG, "--state", "x=1", "--action", "u=0.25"]);
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("verdict: safe (all; 64 of 64 instances safe)"));
}

#[test]
fn bad_observation_files_get_located_errors_and_exit_2() {
    let bad = tmp("bad.csv");
    std::fs::write(&bad, "x,u,x_next\n1,0.5,1\n1,oops,1\n").unwrap();
    let path = bad.to_str().unwrap();
    let prune: &[&str] = &["prune", EGG, "--observations", path];
    let actions: &[&str] = &["safe-actions", EGG, "--state", "x=1", "--observations", path];
    let simulate: &[&str] = &["simulate", EGG, "--state", "x=1", "--action", "u=1", "--observations", path];
    for args in [prune, actions, simulate] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let e = stderr(&o);
        assert!(e.contains("bad.csv:3: column `u`: `oops` is not a number"), "{e}");
        assert!(o.stdout.is_empty());
    }
    std::fs::write(&bad, "x,u\n1,0.5\n").unwrap();
    let o = run(&["prune", EGG, "--observations", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.csv:1: missing column `x_next`"));
    std::fs::write(&bad, "x,u,x_next\n1,NaN,1\n").unwrap();
    let o = run(&["prune", EGG, "--observations", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.csv:2:"));
    // Nothing explains the data: the contradicting observation is named.
    std::fs::write(&bad, "x,u,x_next\n1,1,0.3068528194400547\n1,5,1.5\n").unwrap();
    let o = run(&["prune", EGG, "--observations", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("bad.csv:3: observation 2") && e.contains("contradicts the model"), "{e}");
    let o = run(&["prune", EGG, "--observations", "/nonexistent/obs.csv"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn invalid_arguments_exit_2_without_output_files() {
    let o = run(&["simulate", EGG, "--state", "y=1", "--action", "u=0.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("unknown state variable `y`"));
    let o = run(&["simulate", EGG, "--state", "x=1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no value for action `u`"));
    let o = run(&["safe-actions", EGG, "--state", "x=7"]);
    assert_eq!(o.status.code(), Some(2));
    let out = tmp("nodir").join("missing").join("obs.csv");
    let o = run(&["sample-observations", EGG, "--count", "3", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}

#[test]
fn sound_verdict_reports_its_mode_and_a_witness() {
    let src = std::fs::read_to_string(EGG).unwrap().replace("verdict all", "verdict sound");
    let spec = tmp("egg_sound.safe");
    std::fs::write(&spec, src).unwrap();
    let spec = spec.to_str().unwrap();
    let o = run(&["simulate", spec, "--state", "x=1", "--action", "u=0.5", "--format", "json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["verdict"]["mode"], "sound");
    let p = v["verdict"]["witness"]["params"]["p"].as_f64().unwrap();
    assert!(p * 0.5 > std::f64::consts::E, "witness p={p} is not unsafe");
    let o = run(&["safe-actions", spec, "--state", "x=1", "--one-step", "--near", "u=5", "--format", "json"]);
    assert_eq!(o.status.code(), Some(0));
    let v = json(&o);
    assert_eq!(v["verdict_mode"], "sound");
    let m = v["max_safe_action"].as_f64().unwrap();
    assert!(m <= std::f64::consts::E / 10.0 && m > 0.99 * std::f64::consts::E / 10.0);
    assert_eq!(v["nearest_safe_action"]["u"].as_f64().unwrap(), m);
}

#[test]
fn a_failing_spec_expression_is_reported_at_its_line_and_column() {
    let spec = tmp("div.safe");
    std::fs::write(
        &spec,
        "spec div\nstate x: real in [0, 2] init 1\naction u: real in [0.1, 3]\ndynamics { x' = x - 1 / (u - 1) }\nunsafe fallen: x < 0\n",
    )
    .unwrap();
    let spec = spec.to_str().unwrap();
    let o = run(&["simulate", spec, "--state", "x=1", "--action", "u=1", "--format", "json"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v = json(&o);
    let error = v["outcomes"][0]["error"].as_str().unwrap();
    // `1 / (u - 1)` starts at line 4, column 21 of the spec.
    assert_eq!(error, format!("{spec}:4:21: evaluation failed: x': division by zero"));
    let o = run(&["simulate", spec, "--state", "x=1", "--action", "u=1"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("ERROR: {spec}:4:21: evaluation failed")), "text output");
}
