//! `safespec map` through the binary: JSON shape, CSV and SVG files, determinism across thread
//! counts, and invalid input (exit 2, no output file left behind).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::PathBuf;
use std::process::{Command, Output};

const SPEC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/step_descent.safe");

fn safespec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("safespec-physics-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn map_json_has_the_documented_shape() {
    let out = safespec(&["map", SPEC, "--grid", "5x4", "--true", "--format", "json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let mut want = vec!["action", "action_values", "reason", "safe", "state", "state_values"];
    let mut got = keys.clone();
    got.sort_unstable();
    want.sort_unstable();
    assert_eq!(got, want);
    assert_eq!(v["state"], "h");
    assert_eq!(v["action"], "a");
    assert_eq!(v["state_values"].as_array().unwrap().len(), 5);
    assert_eq!(v["action_values"].as_array().unwrap().len(), 4);
    let safe = v["safe"].as_array().unwrap();
    let reason = v["reason"].as_array().unwrap();
    assert_eq!(safe.len(), 5);
    for (srow, rrow) in safe.iter().zip(reason) {
        for (s, r) in srow.as_array().unwrap().iter().zip(rrow.as_array().unwrap()) {
            // A reason exactly when unsafe.
            assert_eq!(s.as_bool().unwrap(), r.is_null());
        }
    }
    // Flat ground: something is safe; the top row (0.7 m): nothing is.
    assert!(safe[0].as_array().unwrap().iter().any(|s| s.as_bool().unwrap()));
    assert!(safe[4].as_array().unwrap().iter().all(|s| !s.as_bool().unwrap()));
}

#[test]
fn map_writes_csv_and_svg_and_is_thread_independent() {
    let (csv1, csv2, svg) = (tmp("m1.csv"), tmp("m2.csv"), tmp("m.svg"));
    let run = |csv: &PathBuf, threads: &str| {
        let out =
            safespec(&["map", SPEC, "--grid", "3x3", "--threads", threads, "--out", csv.to_str().unwrap(), "--svg", svg.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap()
    };
    let summary = run(&csv1, "1");
    assert!(summary.contains("24 instance(s)"), "{summary}");
    run(&csv2, "2");
    let a = std::fs::read_to_string(&csv1).unwrap();
    assert_eq!(a, std::fs::read_to_string(&csv2).unwrap());
    assert!(a.starts_with("h,a,safe,reason,safe_fraction,clearance,max_pitch,position_error\n"));
    assert_eq!(a.lines().count(), 10);
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
}

#[test]
fn invalid_input_exits_2_without_output() {
    let csv = tmp("never.csv");
    let out = safespec(&["map", SPEC, "--grid", "0x10", "--out", csv.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let egg = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/egg_table.safe");
    let out = safespec(&["map", egg, "--grid", "3x3", "--out", csv.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("error:"));
    let out = safespec(&["map", "/nonexistent/spec.safe"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!csv.exists());
}
