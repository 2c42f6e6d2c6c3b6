//! Declared class regions through the CLI: the shipped specs' regions hold in `classes`,
//! `verify` and `run`; every `tests/golden/regions/*.safe` carries one wrong region, and its
//! output (with the rendered, replayed witness) must equal `NAME.stdout`, exit 1: `verify` for
//! a discrete spec, `classes --cells 32` on the invariance grid for a continuous one (where a
//! `safe` region that is not proven is `unknown`, never `holds`).
//! Run with `SAFESPEC_BLESS=1` to (re)write the expected files, then review the diff.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::Path;
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec"))
        .args(args)
        .env("NO_COLOR", "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run safespec");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn wrong_regions_fail_with_a_replayed_witness() {
    let bless = std::env::var_os("SAFESPEC_BLESS").is_some();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/regions");
    let mut files: Vec<_> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "safe")).collect();
    files.sort();
    assert!(files.len() >= 2, "one wrong region per kind");
    let mut failures = Vec::new();
    for f in &files {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let rel = format!("tests/golden/regions/{name}.safe");
        let continuous = std::fs::read_to_string(f).unwrap().contains("dynamics {");
        let args: Vec<&str> = if continuous { vec!["classes", &rel, "--cells", "32"] } else { vec!["verify", &rel] };
        let (code, stdout, stderr) = safespec(&args);
        assert_eq!(code, 1, "{rel}: a violated or unproven region is exit 1\n{stdout}{stderr}");
        assert!((stdout.contains("VIOLATED") || stdout.contains("unknown")) && stdout.contains("witness: state"), "{rel}:\n{stdout}");
        assert!(stdout.contains("[replayed by the reference evaluator]"), "{rel}:\n{stdout}");
        let mut json_args = args.clone();
        json_args[0] = "classes";
        json_args.extend(["--format", "json"]);
        let (code, json, _) = safespec(&json_args);
        assert_eq!(code, 1, "{rel}: classes exits 1 on a violated or unproven region");
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert!(v["regions"].as_array().unwrap().iter().any(|r| r["holds"] != true && r["witness"]["replayed"] == true), "{json}");
        let expected_path = dir.join(format!("{name}.stdout"));
        if bless {
            std::fs::write(&expected_path, &stdout).unwrap();
        } else if std::fs::read_to_string(&expected_path).unwrap_or_default() != stdout {
            failures.push(format!("--- {rel}: got\n{stdout}"));
        }
    }
    assert!(failures.is_empty(), "golden mismatch (SAFESPEC_BLESS=1 to update):\n{}", failures.join("\n"));
}

#[test]
fn shipped_regions_hold() {
    let (code, out, err) = safespec(&["classes", "specs/cliff_grid.safe"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("upper_rows") && out.contains("cliff_edge") && !out.contains("VIOLATED"), "{out}");
    let (code, out, _) = safespec(&["verify", "specs/cliff_grid.safe", "--format", "json"]);
    assert_eq!(code, 0, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["regions"].as_array().unwrap().len(), 2);
    assert!(v["regions"].as_array().unwrap().iter().all(|r| r["holds"] == true));
    let (code, out, err) = safespec(&["classes", "specs/braking_cart.safe", "--cells", "32"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("parked") && out.contains("past_the_line") && !out.contains("VIOLATED") && !out.contains("unknown"), "{out}");
    let (_, out, _) = safespec(&["run", "specs/cliff_grid.safe"]);
    assert!(out.lines().filter(|l| l.trim_start().starts_with("regions")).count() == 2, "{out}");
    assert!(!out.lines().any(|l| l.trim_start().starts_with("regions") && l.contains("VIOLATED")), "{out}");
}

#[test]
fn the_gate_rederives_regions_from_the_spec() {
    let dir = std::env::temp_dir().join(format!("safespec-regions-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let art = dir.join("cliff.json");
    let art = art.to_str().unwrap();
    let (code, _, err) = safespec(&["compile", "tests/golden/regions/cliff_grid_wrong_safe.safe", "-o", art]);
    assert_eq!(code, 0, "{err}");
    let (code, out, _) = safespec(&["verify", "tests/golden/regions/cliff_grid_wrong_safe.safe", "--artifact", art, "--format", "json"]);
    assert_eq!(code, 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let region = v["properties"].as_array().unwrap().iter().find(|o| o["kind"] == "region").expect("a region outcome");
    assert_eq!(region["holds"], false);
    assert_eq!(region["counterexample"]["derived"], "critical");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_gate_judges_continuous_regions_on_the_invariance_grid() {
    let dir = std::env::temp_dir().join(format!("safespec-regions-cart-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let art = dir.join("cart.json");
    let art = art.to_str().unwrap();
    let spec = "tests/golden/regions/braking_cart_wrong_critical.safe";
    let (code, _, err) = safespec(&["compile", spec, "-o", art]);
    assert_eq!(code, 0, "{err}");
    let (code, out, _) = safespec(&["verify", spec, "--artifact", art, "--format", "json"]);
    assert_eq!(code, 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let regions: Vec<&serde_json::Value> = v["properties"].as_array().unwrap().iter().filter(|o| o["kind"] == "region").collect();
    assert_eq!(regions.len(), 2, "{out}");
    assert_eq!(regions[0]["holds"], true, "`parked` is proven safe");
    assert_eq!(regions[1]["holds"], false, "`at_rest` lies in proven-safe cells");
    assert_eq!(regions[1]["counterexample"]["derived"], "safe");
    let _ = std::fs::remove_dir_all(&dir);
}
