//! `safespec run`: the main job end to end on the bundled specs.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use serde_json::Value;
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn egg_curling_runs_end_to_end_and_keeps_its_outputs() {
    let dir = std::env::temp_dir().join(format!("safespec-run-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, out, err) = safespec(&["run", "specs/egg_curling.safe", "--format", "json", "--out", d]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["verdict"], "ok");
    assert_eq!(v["report"]["search"]["unsafe_executions"], 0);
    assert_eq!(v["report"]["policy_safe"], true);
    let u = v["report"]["search"]["actions"][0]["action"]["u"].as_f64().unwrap();
    assert!(u > 1.0 && u <= std::f64::consts::E / 2.0, "push {u}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["verdict"], "ok");
    let policy: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("policy.json")).unwrap()).unwrap();
    assert!(policy["theta"]["th0"].is_number());
    assert!(err.contains("[run]"), "progress goes to stderr");
}

#[test]
fn discrete_specs_are_verified_and_shielded() {
    let (code, out, err) = safespec(&["run", "specs/cliff_grid.safe"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("reach_safely") && out.contains("shield"), "{out}");
    // egg_table: pushing gently forever breaks the egg surely, so no shield meets δ and there
    // is nothing safe to ship: the run is violated (exit 1), not "all checks hold".
    let (code, out, _) = safespec(&["run", "specs/egg_table.safe", "--format", "json"]);
    assert_eq!(code, 1, "{out}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["report"]["states"], 2);
    assert_eq!(v["verdict"], "violated", "{out}");
}

#[test]
fn invalid_specs_exit_2() {
    let (code, out, err) = safespec(&["run", "tests/golden/E0304_probability_sum.safe"]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(err.contains("safespec::E0304"));
}

#[test]
fn run_json_is_byte_identical_across_runs() {
    let (code, a, err) = safespec(&["run", "specs/egg_curling.safe", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let (_, b, _) = safespec(&["run", "specs/egg_curling.safe", "--format", "json"]);
    assert_eq!(a, b, "same spec, same report");
    assert!(!a.contains("seconds") && !a.contains("millis"), "no timing in the report");
}

/// `run --observations FILE` prunes the plausible box before the search; `--out DIR` writes
/// the file's rows (then the real executions') to DIR/observations.csv, whose hash the
/// artifact's provenance records, so the gate accepts that file and refuses the partial one.
#[test]
fn observations_prune_the_run_and_are_kept_for_the_gate() {
    let dir = std::env::temp_dir().join(format!("safespec-run-obs-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let given = "docs/guide/egg_observations.csv";
    let (code, out, err) = safespec(&["run", "specs/egg_curling.safe", "--observations", given, "--out", d]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("pruned by 1 observation(s)"), "{out}");
    let kept = std::fs::read_to_string(dir.join("observations.csv")).unwrap();
    let rows: Vec<Vec<f64>> = kept.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(kept.lines().next(), Some("x,u,x_next"));
    assert_eq!(rows.first(), Some(&vec![1.0, 1.0, 0.306853]), "the given row first:\n{kept}");
    assert!(rows.len() > 1, "then the real executions:\n{kept}");
    let art = dir.join("artifact.json");
    let a = art.to_str().unwrap();
    let kept_path = dir.join("observations.csv");
    let (code, _, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", a, "--observations", kept_path.to_str().unwrap()]);
    assert_eq!(code, 0, "the kept file justifies the box: {err}");
    let (code, _, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", a, "--observations", given]);
    assert_eq!(code, 2, "the given file alone is not the recorded one: {err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Without a policy nothing is executed: DIR/observations.csv is the given file byte for byte,
/// and the gate accepts the original.
#[test]
fn observations_without_a_search_are_kept_verbatim() {
    let dir = std::env::temp_dir().join(format!("safespec-run-obs-plain-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = std::fs::read_to_string("specs/egg_curling.safe").unwrap();
    let (a, b) = (src.find("policy {").unwrap(), src.find("objective").unwrap());
    let spec = format!("{}{}", &src[..a], &src[b..])
        .replace("objective maximize return horizon 1\n", "")
        .replace("  stays_on_table: policy safe horizon 1\n", "");
    let spec_path = dir.join("egg.safe");
    std::fs::write(&spec_path, spec).unwrap();
    let (s, out_dir) = (spec_path.to_str().unwrap(), dir.join("out"));
    let given = "docs/guide/egg_observations.csv";
    let (code, out, err) = safespec(&["run", s, "--observations", given, "--out", out_dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(std::fs::read(out_dir.join("observations.csv")).unwrap(), std::fs::read(given).unwrap());
    let art = out_dir.join("artifact.json");
    let (code, _, err) = safespec(&["verify", s, "--artifact", art.to_str().unwrap(), "--observations", given]);
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A bad row is an error at its line (exit 2, nothing on stdout); a discrete spec has nothing
/// to prune (exit 2); the observations are never overwritten by `--out`.
#[test]
fn bad_observations_exit_2_with_their_line() {
    let dir = std::env::temp_dir().join(format!("safespec-run-obs-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "x,u,x_next\n1,1,0.306853\n1,zz,1\n").unwrap();
    let b = bad.to_str().unwrap();
    let (code, out, err) = safespec(&["run", "specs/egg_curling.safe", "--observations", b]);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(err.contains(&format!("{b}:3")) && err.contains("zz"), "{err}");
    let outside = dir.join("outside.csv");
    std::fs::write(&outside, "x,u,x_next\n99,1,1\n").unwrap();
    let (code, _, err) = safespec(&["run", "specs/egg_curling.safe", "--observations", outside.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("outside.csv:2") && err.contains("x=99"), "{err}");
    let (code, _, err) = safespec(&["run", "specs/cliff_grid.safe", "--observations", "docs/guide/egg_observations.csv"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no parameters to prune"), "{err}");
    let (code, _, err) = safespec(&["run", "specs/egg_curling.safe", "--observations", b, "--out", dir.to_str().unwrap()]);
    std::fs::rename(&bad, dir.join("observations.csv")).unwrap();
    let kept = dir.join("observations.csv");
    let (code2, _, err2) =
        safespec(&["run", "specs/egg_curling.safe", "--observations", kept.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(code2, 2, "DIR/observations.csv as the input is refused: {err2}");
    assert_eq!(std::fs::read_to_string(&kept).unwrap(), "x,u,x_next\n1,1,0.306853\n1,zz,1\n", "never overwritten");
    let _ = std::fs::remove_dir_all(&dir);
}
