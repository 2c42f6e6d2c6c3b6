//! `safespec learn` end to end on the analytic egg-curling spec (fast): held-out and training
//! FN = 0 in every iteration, byte-identical output for the same seed, located CSV errors, and
//! the Figure 9 picture. The step-descent reproduction is a release-mode measurement (README
//! of the learn module), not a test: its physics is too slow for a debug test suite.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::PathBuf;
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_safespec"))
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("safespec-learn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn spec() -> String {
    format!("{}/specs/egg_curling.safe", env!("CARGO_MANIFEST_DIR"))
}

/// Safe pushes (the true friction is 2: u ≤ e^x / 2 keeps the egg on the table).
const OPERATOR: &str = "trajectory,x,u\nt1,1.0,0.1\nt1,1.0,0.2\nt2,1.5,0.1\nt2,1.5,0.3\nt3,2.0,0.2\nt3,2.0,0.5\nt4,0.5,0.1\n";

fn learn(dir: &std::path::Path, extra: &[&str]) -> Output {
    std::fs::write(dir.join("real.csv"), OPERATOR).unwrap();
    bin()
        .arg("learn")
        .arg(spec())
        .arg("--real")
        .arg(dir.join("real.csv"))
        .args(["--iterations", "2", "--grid", "30", "--radius", "u=0.2", "--scaling", "data", "--format", "json"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn every_iteration_keeps_fn_zero_and_reports_the_fields() {
    let dir = tmpdir("fields");
    let out = learn(&dir, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let its = v["iterations"].as_array().unwrap();
    assert_eq!(its.len(), 3, "S0 plus two iterations");
    for it in its {
        for key in
            ["fn", "fp", "tp", "tn", "accuracy", "precision", "n_train", "n_support", "x_real", "x_sim_safe", "x_sim_unsafe", "falsified"]
        {
            assert!(it.get(key).is_some(), "missing {key}: {it}");
        }
        assert_eq!(it["fn"], 0, "held-out FN: {it}");
        assert_eq!(it["train_fn"], 0, "training FN: {it}");
        let total = ["fn", "fp", "tp", "tn"].iter().map(|k| it[k].as_u64().unwrap()).sum::<u64>();
        assert_eq!(total, 900);
    }
    assert!(its[1]["policy"].is_object(), "a policy was driven: {}", its[1]);
    assert_eq!(its[1]["policy"]["real_violations"], 0);
    assert!(its[2]["x_real"].as_u64().unwrap() > its[0]["x_real"].as_u64().unwrap(), "drives add real points");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("S1:"), "progress on stderr: {stderr}");
}

#[test]
fn same_seed_gives_byte_identical_json_and_model() {
    let dir = tmpdir("determinism");
    let a = learn(&dir, &["--out", dir.join("a.json").to_str().unwrap(), "--seed", "5"]);
    let b = learn(&dir, &["--out", dir.join("b.json").to_str().unwrap(), "--seed", "5"]);
    assert!(a.status.success() && b.status.success());
    assert_eq!(a.stdout, b.stdout);
    assert_eq!(std::fs::read(dir.join("a.json")).unwrap(), std::fs::read(dir.join("b.json")).unwrap());
}

#[test]
fn bad_real_row_is_located_and_exits_2_without_output() {
    let dir = tmpdir("bad");
    std::fs::write(dir.join("bad.csv"), "x,u\n1.0,0.1\n1.0,oops\n").unwrap();
    let out = bin().arg("learn").arg(spec()).arg("--real").arg(dir.join("bad.csv")).arg("--out").arg(dir.join("m.json")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv:3:") && err.contains("oops"), "{err}");
    assert!(!dir.join("m.json").exists());
    std::fs::write(dir.join("range.csv"), "x,u\n5.0,0.1\n").unwrap();
    let out = bin().arg("learn").arg(spec()).arg("--real").arg(dir.join("range.csv")).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("range.csv:2:"));
}

#[test]
fn svg_draws_one_panel_per_model() {
    let dir = tmpdir("svg");
    let svg = dir.join("fig9.svg");
    let out = learn(&dir, &["--svg", svg.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(svg).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    assert_eq!(text.matches("held-out accuracy").count(), 3);
}
