//! `verdict scenario eps ε confidence 1 − β` end to end: the physics-scene reports (map text and
//! JSON, map shards, search's check) state the ε, β and N they used; without the line the old
//! wording (instances, not a proof between them) stays.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::PathBuf;
use std::process::Command;

const SPEC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/step_descent.safe");

fn run(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// step_descent with its verdict line replaced by a scenario verdict (N = ⌈ln(1/β)/ε⌉).
fn scenario_spec(eps: f64, confidence: f64) -> PathBuf {
    let src = std::fs::read_to_string(SPEC).unwrap();
    let line = src.lines().find(|l| l.trim_start().starts_with("verdict ")).unwrap();
    let new = src.replace(line, &format!("  verdict scenario eps {eps} confidence {confidence}"));
    let dir = std::env::temp_dir().join(format!("safespec-scenario-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("sd_{eps}_{confidence}.safe"));
    std::fs::write(&path, new).unwrap();
    path
}

#[test]
fn map_and_search_state_eps_beta_and_n() {
    let (eps, conf) = (0.5, 0.9);
    let beta: f64 = 1.0 - conf;
    let n = ((1.0 / beta).ln() / eps).ceil() as usize;
    assert_eq!(n, 5);
    let spec = scenario_spec(eps, conf);
    let spec = spec.to_str().unwrap();
    let text = run(&["map", spec, "--grid", "3x2"]);
    assert!(text.contains(&format!("{n} instance(s) each")), "{text}");
    let eps_used = (1.0 / beta).ln() / n as f64;
    assert!(text.contains(&format!("scenario certificate: eps = {eps_used:.6}, beta = 0.1, N = {n}")), "{text}");
    let json: serde_json::Value = serde_json::from_str(&run(&["map", spec, "--grid", "3x2", "--format", "json"])).unwrap();
    let c = &json["certificate"];
    assert_eq!(c["instances"], n);
    assert!((c["eps"].as_f64().unwrap() - eps_used).abs() < 1e-12 && (c["beta"].as_f64().unwrap() - beta).abs() < 1e-12, "{c}");
    assert_eq!(c["declared_eps"], eps);
    // Deterministic: the same spec and seed give the same bytes.
    assert_eq!(run(&["map", spec, "--grid", "3x2"]), text);
    let search: serde_json::Value = serde_json::from_str(&run(&["search", spec, "--iterations", "1", "--format", "json"])).unwrap();
    let check = search["check"].as_str().unwrap();
    assert!(check.contains(&format!("over {n} i.i.d. uniform instances")) && check.contains("beta = 0.1"), "{check}");
    assert!(!check.contains("not sound"), "{check}");
}

#[test]
fn without_the_verdict_line_the_old_wording_stays() {
    let text = run(&["map", SPEC, "--grid", "3x2"]);
    assert!(text.contains("24 instance(s) each") && !text.contains("certificate"), "{text}");
    let json = run(&["map", SPEC, "--grid", "3x2", "--format", "json"]);
    assert!(!json.contains("certificate"), "{json}");
    let search: serde_json::Value = serde_json::from_str(&run(&["search", SPEC, "--iterations", "1", "--format", "json"])).unwrap();
    assert_eq!(search["check"], "ensemble verdict `fraction >= 0.7` over 24 instances (not sound between instances)");
}
