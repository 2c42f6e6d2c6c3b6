//! `safespec classifier train|eval` end to end: JSON fields, certificate, located CSV errors,
//! tampered models, and no output file on failure.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_safespec"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("safespec-classifier-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Deterministic points on a smooth boundary (unsafe above y = 0.5 sin 3x).
fn csv(n: usize, seed: u64) -> String {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut out = String::from("x,y,label\n");
    for _ in 0..n {
        let (x, y) = (u(), u());
        out.push_str(&format!("{x},{y},{}\n", if y > 0.5 * (3.0 * x).sin() { "unsafe" } else { "safe" }));
    }
    out
}

fn train(dir: &Path, data: &str, extra: &[&str]) -> std::process::Output {
    let path = dir.join("train.csv");
    std::fs::write(&path, data).unwrap();
    bin().args(["classifier", "train", "--data"]).arg(&path).arg("--out").arg(dir.join("model.json")).args(extra).output().unwrap()
}

#[test]
fn train_then_eval_reports_confusion_and_certificate() {
    let dir = tmpdir("ok");
    let out = train(&dir, &csv(600, 1), &["--c-unsafe", "500", "--c-safe", "10", "--format", "json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["report"]["train_fn"], 0);
    std::fs::write(dir.join("held.csv"), csv(5000, 2)).unwrap();
    let ev = bin()
        .args(["classifier", "eval", "--model"])
        .arg(dir.join("model.json"))
        .arg("--data")
        .arg(dir.join("held.csv"))
        .args(["--format", "json", "--fn-bound", "0.001"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&ev.stdout).unwrap();
    for key in ["fn", "fp", "tp", "tn", "accuracy", "precision", "n_support", "fit_seconds"] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["tp"].as_u64().unwrap() + v["fn"].as_u64().unwrap() + v["fp"].as_u64().unwrap() + v["tn"].as_u64().unwrap(), 5000);
    assert_eq!(v["certificate"]["unsafe_samples_needed"], 2995);
    let code = ev.status.code().unwrap();
    assert_eq!(code, if v["fn"] == 0 { 0 } else { 1 });
    // The training data itself: FN = 0 always.
    let ev = bin()
        .args(["classifier", "eval", "--model"])
        .arg(dir.join("model.json"))
        .arg("--data")
        .arg(dir.join("train.csv"))
        .output()
        .unwrap();
    assert!(ev.status.success(), "{}", String::from_utf8_lossy(&ev.stdout));
}

#[test]
fn bad_rows_are_located_and_leave_no_output() {
    let dir = tmpdir("bad");
    let out = train(&dir, "x,y,label\n0,0,safe\n1,oops,unsafe\n", &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("train.csv:3:") && err.contains("oops"), "{err}");
    assert!(!dir.join("model.json").exists());
    let out = train(&dir, "x,y,label\n0,0,safe\n0,0,unsafe\n", &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("train.csv:3:"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = train(&dir, "x,y,label\n0,0,safe\n1,1,safe\n", &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("safe and unsafe"));
}

#[test]
fn tampered_model_is_rejected() {
    let dir = tmpdir("tamper");
    assert!(train(&dir, &csv(200, 3), &[]).status.success());
    let model = std::fs::read_to_string(dir.join("model.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&model).unwrap();
    let t = v["threshold"].as_f64().unwrap();
    let edited = model.replacen(&format!("\"threshold\": {t}"), "\"threshold\": 1000.0", 1);
    assert_ne!(edited, model);
    std::fs::write(dir.join("bad.json"), edited).unwrap();
    std::fs::write(dir.join("held.csv"), csv(50, 4)).unwrap();
    let out =
        bin().args(["classifier", "eval", "--model"]).arg(dir.join("bad.json")).arg("--data").arg(dir.join("held.csv")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("checksum"));
    std::fs::write(dir.join("bad.json"), "{\"format\": 1}").unwrap();
    let out =
        bin().args(["classifier", "eval", "--model"]).arg(dir.join("bad.json")).arg("--data").arg(dir.join("held.csv")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn same_data_and_seed_give_a_byte_identical_model() {
    let dir = tmpdir("determinism");
    let data = csv(600, 4);
    let first = train(&dir, &data, &["--seed", "3"]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let a = std::fs::read(dir.join("model.json")).unwrap();
    assert!(train(&dir, &data, &["--seed", "3"]).status.success());
    let b = std::fs::read(dir.join("model.json")).unwrap();
    assert_eq!(a, b, "the model file must not depend on timing");
    assert!(!String::from_utf8_lossy(&a).contains("fit_seconds"));
}
