//! `safespec compile` and `safespec verify --artifact`: artifacts verify on the spec they were
//! compiled from, tampering is exit 2, an unsafe policy is exit 1 with a counterexample that
//! replays by hand, output is deterministic, and a closed stdout pipe ends quietly.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use serde_json::Value;
use std::io::Read;
use std::process::{Command, Stdio};

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp(name: &str) -> String {
    std::env::temp_dir().join(format!("safespec-artifact-{}-{name}", std::process::id())).to_str().unwrap().to_string()
}

fn compile(spec: &str, extra: &[&str], name: &str) -> String {
    let out = tmp(name);
    let mut args = vec!["compile", spec, "--out", &out];
    args.extend_from_slice(extra);
    let (code, _, err) = safespec(&args);
    assert_eq!(code, 0, "{err}");
    out
}

fn verify_json(spec: &str, artifact: &str) -> (i32, Value) {
    let (code, out, err) = safespec(&["verify", spec, "--artifact", artifact, "--format", "json"]);
    let v: Value = serde_json::from_str(&out).unwrap();
    let want = if v["verdict"] == "holds" { 0 } else { 1 };
    assert_eq!(code, want, "exit {code} for verdict {}: {err}", v["verdict"]);
    (code, v)
}

#[test]
fn egg_curling_artifact_verifies_and_is_deterministic() {
    let a = compile("specs/egg_curling.safe", &[], "egg-a.json");
    let b = compile("specs/egg_curling.safe", &[], "egg-b.json");
    let (ta, tb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ta, tb, "same spec, same artifact bytes");
    let (code, v) = verify_json("specs/egg_curling.safe", &a);
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["verdict"], "holds");
    let props = v["properties"].as_array().unwrap();
    let heldout = props.iter().find(|p| p["kind"] == "heldout").unwrap();
    assert_eq!(heldout["fn"], 0);
    assert!(heldout["tp"].as_u64().unwrap() > 0 && heldout["tn"].as_u64().unwrap() > 0, "{heldout}");
    let policy = props.iter().find(|p| p["kind"] == "policy_safe").unwrap();
    assert_eq!(policy["holds"], true);
}

#[test]
fn an_unsafe_policy_fails_with_a_counterexample_that_replays() {
    let pol = tmp("bad-policy.json");
    std::fs::write(&pol, r#"{"theta": {"th0": 0.5, "th1": 0}}"#).unwrap();
    let a = compile("specs/egg_curling.safe", &["--policy", &pol], "egg-bad.json");
    let (code, v) = verify_json("specs/egg_curling.safe", &a);
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["verdict"], "violated");
    let p = v["properties"].as_array().unwrap().iter().find(|p| p["kind"] == "policy_safe").unwrap().clone();
    assert_eq!(p["holds"], false);
    let cx = &p["counterexample"];
    assert_eq!(cx["replays"], true);
    // Replay by hand with the spec's dynamics: x' = x - max(0, ln(p u)) must be < 0.
    let step = &cx["steps"][0];
    let (x, u, par) = (step["state"]["x"].as_f64().unwrap(), step["action"]["u"].as_f64().unwrap(), cx["params"]["p"].as_f64().unwrap());
    assert!((0.5..=10.0).contains(&par));
    assert!(x - (par * u).ln().max(0.0) < 0.0, "x={x} u={u} p={par} does not fall");
    // JUnit marks it as a failure.
    let (code, xml, _) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &a, "--format", "junit"]);
    assert_eq!(code, 1);
    assert!(xml.contains("<failure message=\"stays_on_table: violated\""), "{xml}");
    assert!(xml.contains("failures=\"1\""), "{xml}");
}

#[test]
fn tampered_artifacts_are_rejected_with_exit_2() {
    // The one-step table: the `over_box` field below is one of its fields.
    let a = compile("specs/egg_curling.safe", &["--one-step"], "egg-tamper.json");
    let text = std::fs::read_to_string(&a).unwrap();
    let cases = [
        ("number", text.replacen("\"hi\": 10.0", "\"hi\": 11.0", 1), "safespec::A0005"),
        ("layout", text.replacen("{\n  \"format\"", "{\n \"format\"", 1), "safespec::A0006"),
        ("version", text.replacen("\"schema_version\": 1", "\"schema_version\": 7", 1), "safespec::A0003"),
        ("field", text.replacen("\"over_box\": true,\n", "", 1), "safespec::A0004"),
        ("json", text[..text.len() / 2].to_string(), "safespec::A0001"),
    ];
    for (what, bad, code) in cases {
        assert_ne!(bad, text, "{what}: the edit did not apply");
        let p = tmp(&format!("tampered-{what}.json"));
        std::fs::write(&p, bad).unwrap();
        let (exit, out, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &p]);
        assert_eq!(exit, 2, "{what}: {err}");
        assert!(err.contains(code), "{what}: {err}");
        assert!(out.is_empty(), "{what}: no verdict on stdout: {out}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn an_artifact_of_another_spec_version_is_rejected() {
    let a = compile("specs/egg_curling.safe", &[], "egg-other.json");
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/egg_curling.safe")).unwrap();
    let changed = tmp("egg-changed.safe");
    std::fs::write(&changed, src.replacen("param p: real in [0.5, 10]", "param p: real in [0.5, 12]", 1)).unwrap();
    let (code, _, err) = safespec(&["verify", &changed, "--artifact", &a]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("compiled from a different spec"), "{err}");
}

#[test]
fn discrete_shield_artifact_is_reverified_and_unsafe_specs_compile_nothing() {
    let a = compile("specs/cliff_grid.safe", &[], "cliff.json");
    let (code, v) = verify_json("specs/cliff_grid.safe", &a);
    assert_eq!(code, 0, "{v}");
    let shield = v["properties"].as_array().unwrap().iter().find(|p| p["kind"] == "shield").unwrap().clone();
    assert_eq!(shield["holds"], true);
    assert!(shield["pmax_unsafe"]["upper"].as_f64().unwrap() <= shield["bound"].as_f64().unwrap());
    // egg_table: no shield meets its bound, so compile refuses and writes nothing.
    let out = tmp("egg-table.json");
    let (code, _, err) = safespec(&["compile", "specs/egg_table.safe", "--out", &out]);
    assert_eq!(code, 1, "{err}");
    assert!(!std::path::Path::new(&out).exists());
}

#[test]
fn bad_inputs_are_exit_2_with_a_location() {
    let pol = tmp("nan-policy.json");
    std::fs::write(&pol, r#"{"theta": {"th0": "x"}}"#).unwrap();
    let out = tmp("never.json");
    let (code, _, err) = safespec(&["compile", "specs/egg_curling.safe", "--policy", &pol, "--out", &out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("th0"), "{err}");
    assert!(!std::path::Path::new(&out).exists(), "no half-written artifact");
    let a = compile("specs/egg_curling.safe", &[], "egg-heldout.json");
    let csv = tmp("heldout.csv");
    std::fs::write(&csv, "x,u,label\n1.0,0.2,safe\n1.0,zz,unsafe\n").unwrap();
    let (code, _, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &a, "--heldout", &csv]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains('3'), "the bad row's line is named: {err}");
}

#[test]
fn labelled_heldout_csv_counts_false_negatives() {
    let a = compile("specs/egg_curling.safe", &[], "egg-csv.json");
    let csv = tmp("heldout-ok.csv");
    // At x = 1 the true limit is u = e/2 ≈ 1.36; the artifact is cautious over p ∈ [0.5, 10].
    std::fs::write(&csv, "x,u,label\n1.0,0.2,safe\n1.0,5.0,unsafe\n1.0,1.2,safe\n").unwrap();
    let (code, out, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &a, "--heldout", &csv, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let h = v["properties"].as_array().unwrap().iter().find(|p| p["kind"] == "heldout").unwrap().clone();
    assert_eq!((h["fn"].as_u64(), h["tp"].as_u64(), h["tn"].as_u64(), h["fp"].as_u64()), (Some(0), Some(1), Some(1), Some(1)));
}

#[test]
fn a_closed_stdout_pipe_exits_cleanly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_safespec"))
        .args(["compile", "specs/egg_curling.safe", "--cells", "4000"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// The artifacts the CI recipe ships (examples/ci/) still verify against their specs; when a
/// spec changes deliberately, recompile them with `safespec compile SPEC -o examples/ci/…`.
#[test]
fn the_ci_example_artifacts_verify() {
    for (spec, art) in [
        ("specs/egg_curling.safe", "examples/ci/egg_curling.artifact.json"),
        ("specs/cliff_grid.safe", "examples/ci/cliff_grid.artifact.json"),
    ] {
        let (code, out, err) = safespec(&["verify", spec, "--artifact", art, "--format", "junit"]);
        assert_eq!(code, 0, "{spec}: {err}\n{out}");
        assert!(out.starts_with("<?xml") && out.contains("failures=\"0\""), "{out}");
        // And compiling the spec again gives the very same bytes.
        let fresh = tmp(&format!("fresh-{}", art.replace('/', "_")));
        let (code, _, err) = safespec(&["compile", spec, "--out", &fresh]);
        assert_eq!(code, 0, "{err}");
        let shipped = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/").to_string() + art).unwrap();
        assert_eq!(std::fs::read(&fresh).unwrap(), shipped, "{art} is stale: recompile it");
    }
}

/// A learned NP-SVM ships as the safety function: `learn --out` → `compile --classifier` →
/// `verify --artifact` (held-out FN = 0 against the true system); a classifier over other
/// features is refused.
#[test]
fn a_learned_classifier_ships_and_verifies() {
    let real = tmp("egg-real.csv");
    std::fs::write(&real, "x,u\n1.0,0.12\n0.5,0.11\n1.5,0.2\n").unwrap();
    let model = tmp("egg-model.json");
    let (code, _, err) = safespec(&[
        "learn",
        "specs/egg_curling.safe",
        "--real",
        &real,
        "--iterations",
        "1",
        "--grid",
        "20",
        "--radius",
        "u=0.2",
        "--scaling",
        "data",
        "--out",
        &model,
    ]);
    assert_eq!(code, 0, "{err}");
    let a = compile("specs/egg_curling.safe", &["--classifier", &model], "egg-cls.json");
    let (code, v) = verify_json("specs/egg_curling.safe", &a);
    let h = v["properties"].as_array().unwrap().iter().find(|p| p["kind"] == "heldout").unwrap().clone();
    assert_eq!(h["fn"], 0, "{h}");
    // Falsification (on by default) judges the classifier against the cautious ensemble over
    // the whole plausible box, which is stricter than the true system the classifier was
    // trained on: where it finds a point the ensemble does not call safe, the gate fails, and
    // the counterexample replays.
    let f = v["properties"].as_array().unwrap().iter().find(|p| p["kind"] == "falsify").unwrap().clone();
    if f["holds"] == false {
        assert_eq!(code, 1, "{v}");
        assert_eq!(f["counterexample"]["replays"], true, "{f}");
    } else {
        assert_eq!(code, 0, "{v}");
    }
    let data = tmp("other.csv");
    let rows: String = (0..40).map(|i| format!("{},{},{}\n", f64::from(i) / 40.0, 0.5, if i < 20 { "safe" } else { "unsafe" })).collect();
    std::fs::write(&data, format!("a,b,label\n{rows}")).unwrap();
    let other = tmp("other-model.json");
    let (code, _, err) = safespec(&["classifier", "train", "--data", &data, "--out", &other]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = safespec(&["compile", "specs/egg_curling.safe", "--classifier", &other, "--out", &tmp("never2.json")]);
    assert!(err.contains("features are (a, b)"), "{err}");
    assert_eq!(code, 2, "{err}");
}

/// A classifier trained on the wrong physics (friction p = 0.5, pushes up to 2·e^x look safe)
/// is caught twice: held-out false negatives against the true system, and counterexamples the
/// falsifier finds against the cautious ensemble — each replayed.
#[test]
fn a_wrong_classifier_is_falsified() {
    let mut rows = String::from("x,u,label\n");
    for i in 0..30 {
        for j in 0..30 {
            let (x, u) = (2.0 * f64::from(i) / 29.0, 0.1 + 9.9 * f64::from(j) / 29.0);
            let safe = x - (0.5 * u).ln().max(0.0) >= 0.0;
            rows.push_str(&format!("{x},{u},{}\n", if safe { "safe" } else { "unsafe" }));
        }
    }
    let data = tmp("wrong.csv");
    std::fs::write(&data, rows).unwrap();
    let model = tmp("wrong-model.json");
    let (code, _, err) = safespec(&["classifier", "train", "--data", &data, "--out", &model]);
    assert_eq!(code, 0, "{err}");
    let a = compile("specs/egg_curling.safe", &["--classifier", &model], "egg-wrong.json");
    let (code, out, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &a, "--falsify", "64", "--format", "json"]);
    assert_eq!(code, 1, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let props = v["properties"].as_array().unwrap();
    let h = props.iter().find(|p| p["kind"] == "heldout").unwrap();
    assert!(h["fn"].as_u64().unwrap() > 0, "{h}");
    // The first false negative is a point the classifier calls safe that is unsafe on the true
    // system or not provably safe for every plausible parameter.
    assert_eq!(h["counterexample"]["artifact_says"], "safe", "{h}");
    assert_eq!(h["counterexample"]["true_outcome"], "unsafe", "{h}");
    let f = props.iter().find(|p| p["kind"] == "falsify").unwrap();
    assert_eq!(f["holds"], false, "{f}");
    assert!(f["found"].as_u64().unwrap() > 0);
    assert_eq!(f["counterexample"]["replays"], true);
    // By hand: some plausible p makes the egg fall for the counterexample.
    let (x, u) = (f["counterexample"]["state"]["x"].as_f64().unwrap(), f["counterexample"]["action"]["u"].as_f64().unwrap());
    assert!(x - (10.0 * u).ln().max(0.0) < 0.0, "x={x} u={u} is safe for every p in [0.5, 10]");
}
