//! `safespec pareto`: the warehouse question of issue 23 ("reach the dock with probability ≥
//! 0.939 while collisions stay ≤ 0.05") answered "yes" by a constrained-optimal policy that the
//! sound checker re-verifies; an unmeetable bound answered "no"; bad input exit 2; the front
//! as deterministic JSON and SVG.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use serde_json::Value;
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp(name: &str, text: &str) -> String {
    let path = std::env::temp_dir().join(format!("safespec-pareto-{}-{name}", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn the_warehouse_question_is_answered_yes_and_rechecked() {
    let policy = std::env::temp_dir().join(format!("safespec-pareto-{}-policy.json", std::process::id()));
    let p = policy.to_str().unwrap();
    let (code, out, err) =
        safespec(&["pareto", "specs/warehouse.safe", "--bound", "0.05", "--min-reach", "0.939", "--policy-out", p, "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["feasible"], true);
    assert_eq!(v["bound"], 0.05);
    assert_eq!(v["bound_source"], "--bound");
    let chosen = &v["chosen"];
    let reach = chosen["recheck"]["reach"]["lower"].as_f64().unwrap();
    let unsafe_hi = chosen["recheck"]["unsafe_probability"]["upper"].as_f64().unwrap();
    assert!(reach >= 0.939, "re-checked reach {reach}");
    assert!(unsafe_hi <= 0.05, "re-checked collision {unsafe_hi}");
    // Purified: one constraint needs randomisation in (about) one state.
    assert!(chosen["lp"]["randomised_states"].as_u64().unwrap() <= 2, "{chosen}");
    // The LP's optimum bounds every policy's reach: the re-checked one is not above it.
    assert!(reach <= chosen["lp"]["reach"].as_f64().unwrap() + 1e-6);
    // The written policy is the one reported, in the format `verify --policy` reads.
    let written: Value = serde_json::from_str(&std::fs::read_to_string(&policy).unwrap()).unwrap();
    assert_eq!(written, v["policy"]);
    let _ = std::fs::remove_file(&policy);

    // Text: the verdict line.
    let (code, out, _) = safespec(&["pareto", "specs/warehouse.safe", "--bound", "0.05", "--min-reach", "0.939"]);
    assert_eq!(code, 0);
    assert!(out.contains("yes: P(F unsafe) <= 0.05 with reach >= 0.939"), "{out}");
}

#[test]
fn a_bound_that_costs_reach_is_answered_no() {
    // With no collision risk at all the robot cannot dock with probability 0.5.
    let (code, out, _) = safespec(&["pareto", "specs/warehouse.safe", "--bound", "0", "--min-reach", "0.5"]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("no (the reach requirement is not met)"), "{out}");
}

const RISKY: &str = "spec risky\ndelta 0.01\nstate x: int in [0, 2] init 0\naction careful, fast\n\
    transitions {\n  [careful] x == 0 -> 0.8: (x' = 1) + 0.2: (x' = 2)\n  [fast] x == 0 -> 0.5: (x' = 1) + 0.5: (x' = 2)\n  \
    [] x > 0 -> true\n}\nunsafe crash: x == 2\ngoal home: x == 1\n";

#[test]
fn an_unmeetable_bound_is_no_with_the_smallest_achievable() {
    let spec = temp("risky.safe", RISKY);
    let (code, out, _) = safespec(&["pareto", &spec, "--bound", "0.1"]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("no: no policy keeps P(F unsafe) <= 0.1; the smallest achievable is 0.2"), "{out}");
    let (code, out, _) = safespec(&["pareto", &spec, "--bound", "0.1", "--format", "json"]);
    assert_eq!(code, 1);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["feasible"], false);
    assert!((v["infeasible_minimum"].as_f64().unwrap() - 0.2).abs() < 1e-6);
}

#[test]
fn bad_input_is_exit_2() {
    let spec = temp("risky2.safe", RISKY);
    let (code, _, err) = safespec(&["pareto", &spec, "--objectives", "home,nowhere"]);
    assert_eq!(code, 2);
    assert!(err.contains("safespec::E0570") && err.contains("no label `nowhere`"), "{err}");
    let (code, _, err) = safespec(&["pareto", &spec, "--bound", "1.5"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = safespec(&["pareto", &spec, "--bound", "0.5", "--format", "svg"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = safespec(&["pareto", &spec, "--points", "1"]);
    assert_eq!(code, 2);
    assert!(err.contains("safespec::E0573"), "{err}");
    let (code, _, _) = safespec(&["pareto", "specs/egg_curling.safe"]);
    assert_eq!(code, 2);
}

#[test]
fn the_front_is_deterministic_json_and_svg() {
    let spec = temp("risky3.safe", RISKY);
    let (code, a, err) = safespec(&["pareto", &spec, "--points", "4", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let (_, b, _) = safespec(&["pareto", &spec, "--points", "4", "--format", "json"]);
    assert_eq!(a, b, "same input, same bytes");
    let v: Value = serde_json::from_str(&a).unwrap();
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 4);
    // Mixing careful (0.8 / 0.2) and fast (0.5 / 0.5) is dominated: careful is better on both,
    // so the front is the single point (0.2, 0.8) whatever the bound above 0.2.
    for p in points {
        assert_eq!(p["feasible"], true, "{p}");
        assert!((p["reach"]["lower"].as_f64().unwrap() - 0.8).abs() < 1e-6, "{p}");
    }
    let (code, svg, _) = safespec(&["pareto", &spec, "--points", "4", "--format", "svg"]);
    assert_eq!(code, 0);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>") && svg.contains("<circle"), "{svg}");
}
