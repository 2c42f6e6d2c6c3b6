//! `safespec train` on the traversability spec, cut down to one obstacle (the step down) so a
//! few episodes run quickly in debug builds: with the shield on no rejected configuration is
//! executed and no unsafe outcome happens; with it off the same seed executes unsafe ones; the
//! output is byte-identical for a seed; one shield serves two reward weightings.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("safespec-train-{}-{name}", std::process::id()))
}

/// The shipped spec restricted to the step down (course 2), with one held-out course.
fn small_spec() -> String {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/traversability.safe")).unwrap();
    assert!(src.contains("  obstacle_scale = scale\n"));
    let mut src = src.replace("  obstacle_scale = scale\n", "  obstacle_scale = scale\n  course = 2\n");
    for held in ["0.7", "0.85", "1.15"] {
        let line = format!("start {{ scale = {held} }}\n");
        assert!(src.contains(&line));
        src = src.replace(&line, "");
    }
    let path = temp("small.safe");
    std::fs::write(&path, src).unwrap();
    path.to_str().unwrap().to_string()
}

fn train(spec: &str, shield: &str, seed: &str, extra: &[&str]) -> (i32, String) {
    let mut args = vec!["train", spec, "--episodes", "4", "--shield", shield, "--seed", seed, "--format", "json"];
    args.extend_from_slice(extra);
    let (code, out, err) = safespec(&args);
    let v: Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("exit {code}, not JSON ({e}): {err}"));
    let unsafe_seen = v["unsafe_events"].as_u64().unwrap() > 0 || v["comparison"]["learned"]["unsafe"].as_u64().unwrap() > 0;
    let want = i32::from(shield == "on" && unsafe_seen);
    assert_eq!(code, want, "exit {code}: shield {shield}, unsafe seen {unsafe_seen}: {err}");
    (code, out)
}

#[test]
fn the_shield_removes_unsafe_exploration_and_off_it_happens_on_the_same_seed() {
    let spec = small_spec();
    let (code, on) = train(&spec, "on", "7", &[]);
    let on: Value = serde_json::from_str(&on).unwrap();
    assert_eq!(code, 0, "{on}");
    assert_eq!(on["unsafe_events"], 0, "{on}");
    assert_eq!(on["shield_stats"]["executed_rejected"], 0);
    assert_eq!(on["shield_stats"]["fallbacks"], 0, "{on}");
    assert!(on["shield_stats"]["decisions"].as_u64().unwrap() > 20);
    let (code, off) = train(&spec, "off", "7", &[]);
    let off: Value = serde_json::from_str(&off).unwrap();
    assert_eq!(code, 0);
    assert!(off["unsafe_events"].as_u64().unwrap() > 0, "{off}");
    assert_eq!(off["shield_stats"]["checks"], 0);
    assert_eq!(on["heldout"].as_array().unwrap().len(), 1);
    assert!(on["heldout"][0]["learned"]["time_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn the_same_seed_gives_byte_identical_output_and_the_svg_is_written() {
    let spec = small_spec();
    let svg = temp("fig.svg");
    let svg_s = svg.to_str().unwrap();
    let (_, a) = train(&spec, "on", "5", &["--svg", svg_s]);
    let (_, b) = train(&spec, "on", "5", &[]);
    assert_eq!(a, b);
    let fig = std::fs::read_to_string(&svg).unwrap();
    assert!(fig.starts_with("<svg") && fig.contains("polyline") && fig.trim_end().ends_with("</svg>"));
    let (_, c) = train(&spec, "on", "6", &[]);
    assert_ne!(a, c, "another seed explores differently");
}

#[test]
fn one_shield_serves_two_reward_weightings() {
    let spec = small_spec();
    let (code_s, smooth) = train(&spec, "on", "7", &["--reward", "smooth"]);
    let (code_f, fast) = train(&spec, "on", "7", &["--reward", "fast"]);
    let (smooth, fast): (Value, Value) = (serde_json::from_str(&smooth).unwrap(), serde_json::from_str(&fast).unwrap());
    assert_eq!((code_s, code_f), (0, 0));
    assert_eq!(smooth["reward"], "smooth");
    assert_eq!(fast["reward"], "fast");
    assert_eq!(smooth["shield_definition"], fast["shield_definition"], "the shield does not depend on the reward");
    for run in [&smooth, &fast] {
        assert_eq!(run["unsafe_events"], 0, "{run}");
        assert_eq!(run["shield_stats"]["executed_rejected"], 0);
    }
    assert_ne!(smooth["mean_return_second_half"], fast["mean_return_second_half"], "the weightings differ");
}

#[test]
fn bad_input_exits_2() {
    let (code, _, err) = safespec(&["train", "specs/step_descent.safe", "--episodes", "1"]);
    assert_eq!(code, 2);
    assert!(err.contains("traverse"), "{err}");
    let spec = small_spec();
    let (code, _, err) = safespec(&["train", &spec, "--episodes", "1", "--reward", "nope"]);
    assert_eq!(code, 2);
    assert!(err.contains("no reward `nope`"), "{err}");
    let (code, _, _) = safespec(&["train", &spec, "--episodes", "0"]);
    assert_eq!(code, 2);
    let (code, _, _) = safespec(&["train", "no-such-file.safe"]);
    assert_eq!(code, 2);
}
