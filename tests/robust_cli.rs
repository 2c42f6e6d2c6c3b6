//! Parametric discrete specs through the CLI: `verify` reports each property's worst case over
//! the parameter box (coupled by default, `--robust uncoupled`), `regions` splits the box,
//! and every refusal is a coded error with exit 2.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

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

fn tmp_spec(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("safespec-robust-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn verify_reports_the_worst_case_in_both_modes() {
    for mode in [None, Some("coupled"), Some("uncoupled")] {
        let mut args = vec!["verify", "specs/cliff_grid_slip.safe", "--format", "json"];
        if let Some(m) = mode {
            args.extend(["--robust", m]);
        }
        let (code, stdout, stderr) = safespec(&args);
        // quick_arrival fails for large slips: exit 1.
        assert_eq!(code, 1, "{stdout}{stderr}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["mode"], mode.unwrap_or("coupled"));
        assert_eq!(v["parameters"][0]["name"], "slip");
        for p in v["properties"].as_array().unwrap() {
            assert_eq!(p["holds"], p["name"] != "quick_arrival", "{p}");
            assert!(p["lower"].as_f64().unwrap() <= p["upper"].as_f64().unwrap());
            assert!(["exact", "converged"].contains(&p["status"].as_str().unwrap()), "{p}");
        }
        // reach_safely's worst case is at the largest slip.
        let reach = &v["properties"][0];
        assert_eq!(reach["nature"], "min");
        assert!((reach["value"].as_f64().unwrap() - 0.851669).abs() < 1e-5, "{reach}");
    }
    let (code, stdout, _) = safespec(&["verify", "specs/cliff_grid_slip.safe"]);
    assert_eq!(code, 1);
    assert!(stdout.contains("worst case over slip in [0.05, 0.3] (coupled)"), "{stdout}");
}

#[test]
fn a_violated_worst_case_is_exit_1_and_output_is_deterministic() {
    let (code, a, _) = safespec(&["verify", "specs/lossy_link.safe"]);
    assert_eq!(code, 1, "{a}");
    assert!(a.contains("delivered_safely") && a.contains("VIOLATED"), "{a}");
    let (_, b, _) = safespec(&["verify", "specs/lossy_link.safe"]);
    assert_eq!(a, b);
}

#[test]
fn regions_text_json_and_svg() {
    let base = ["regions", "specs/lossy_link.safe", "--property", "delivered_safely", "--depth", "3"];
    let (code, text, stderr) = safespec(&base);
    assert_eq!(code, 1, "{text}{stderr}");
    assert!(text.contains("holds ") && text.contains("violated ") && text.contains("covered"), "{text}");
    let mut json = base.to_vec();
    json.extend(["--format", "json"]);
    let (_, out, _) = safespec(&json);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let covered = v["covered"].as_f64().unwrap();
    assert!(covered > 0.3 && covered < 1.0, "{covered}");
    let vol: f64 = v["regions"].as_array().unwrap().iter().map(|r| r["volume"].as_f64().unwrap()).sum();
    assert!((vol - 1.0).abs() < 1e-12, "the regions tile the box: {vol}");
    let mut svg = base.to_vec();
    svg.extend(["--format", "svg"]);
    let (_, out, _) = safespec(&svg);
    assert!(out.starts_with("<svg") && out.contains("<rect") && out.trim_end().ends_with("</svg>"), "{out}");
    // A coverage target refines further than depth 3.
    let (_, out, _) =
        safespec(&["regions", "specs/lossy_link.safe", "--property", "delivered_safely", "--coverage", "0.9", "--format", "json"]);
    let w: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(w["covered"].as_f64().unwrap() >= 0.9, "{}", w["covered"]);
}

#[test]
fn refusals_are_coded() {
    let (code, _, err) = safespec(&["regions", "specs/lossy_link.safe", "--property", "nope"]);
    assert_eq!(code, 2);
    assert!(err.contains("safespec::E0606") && err.contains("delivered_safely"), "{err}");
    let (code, _, err) = safespec(&["regions", "specs/cliff_grid.safe", "--property", "reach_safely"]);
    assert_eq!(code, 2);
    assert!(err.contains("safespec::E0607"), "{err}");
    let (code, _, err) = safespec(&["verify", "specs/cliff_grid.safe", "--robust", "uncoupled"]);
    assert_eq!(code, 2);
    assert!(err.contains("safespec::E0607"), "{err}");
    // Fine for the checker (state-dependent, not surely outside [0, 1]), but 2 * 0.6 > 1 in a
    // reachable state: the interval builder says where.
    let bad = tmp_spec(
        "bad.safe",
        "spec bad
param p: real in [0.1, 0.6]
state x: int in [0, 3] init 0
action go
transitions {
  [go] x < 3 -> x * p: (x' = x + 1) + 1 - x * p: (x' = x + 1)
  [] x == 3 -> true
}
unsafe top: x == 3
verify { r: Pmax(F unsafe) <= 1 }
",
    );
    let (code, _, err) = safespec(&["verify", &bad]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0605") && err.contains("bad.safe:6:") && err.contains("x=2"), "{err}");
}

#[test]
fn classes_against_the_worst_parameters() {
    let (code, out, err) = safespec(&["classes", "specs/cliff_grid_slip.safe", "--bound", "0.2", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["mode"], "uncoupled");
    assert_eq!(v["summary"]["unsafe"], 4);
    let rec = v["recommended_shield"].as_str().unwrap();
    let shield = v["shields"].as_array().unwrap().iter().find(|s| s["name"] == rec).unwrap();
    assert_eq!(shield["meets_bound"], true);
    assert!(shield["worst_pmax_unsafe"]["upper"].as_f64().unwrap() <= 0.2);
    let (_, text, _) = safespec(&["classes", "specs/cliff_grid_slip.safe", "--bound", "0.2"]);
    assert!(text.contains("against the worst parameters in slip in [0.05, 0.3]") && text.contains("recommended shield"), "{text}");
}

#[test]
fn claims_not_judged_yet_are_unknown() {
    let spec = std::fs::read_to_string(format!("{}/specs/cliff_grid_slip.safe", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let claimed = tmp_spec("claimed.safe", &format!("{spec}\nsafe upper_rows: y >= 2\n"));
    let (code, out, err) = safespec(&["verify", &claimed, "--format", "json"]);
    assert_eq!(code, 1, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let region = v["properties"].as_array().unwrap().iter().find(|p| p["name"] == "upper_rows").unwrap();
    assert_eq!(region["holds"], serde_json::Value::Null);
    let (code, out, _) = safespec(&["classes", &claimed, "--bound", "0.2"]);
    assert_eq!(code, 1);
    assert!(out.contains("not checked"), "{out}");
}
