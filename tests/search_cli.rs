//! `safespec search` on egg curling: zero unsafe executions, a final reward close to the best
//! reward that is safe for the whole plausible set, never a push beyond the true limit e/2.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use serde_json::Value;
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn observations(seed: u64) -> String {
    let path = std::env::temp_dir().join(format!("safespec-search-{}-{seed}.csv", std::process::id()));
    let p = path.to_str().unwrap().to_string();
    let s = seed.to_string();
    let (code, _, err) =
        safespec(&["sample-observations", "specs/egg_curling.safe", "--count", "5", "--seed", &s, "--noise", "0.01", "--out", &p]);
    assert_eq!(code, 0, "{err}");
    p
}

fn search(obs: &str, seed: u64) -> Value {
    let s = seed.to_string();
    let (code, out, err) =
        safespec(&["search", "specs/egg_curling.safe", "--observations", obs, "--noise", "0.01", "--seed", &s, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

#[test]
fn egg_curling_reaches_the_best_safe_push_without_unsafe_executions() {
    let limit = std::f64::consts::E / 2.0;
    for seed in 0..6u64 {
        let obs = observations(seed);
        let v = search(&obs, seed);
        assert_eq!(v["unsafe_executions"], 0, "seed {seed}");
        assert!(v["real_evaluations"].as_u64().unwrap() >= 1);
        let u = v["final"]["actions"][0]["action"]["u"].as_f64().unwrap();
        assert!(u <= limit, "seed {seed}: push {u} beyond the true limit {limit}");
        let best = v["best_safe_for_plausible_set"][0]["real_return"].as_f64().unwrap();
        let got = v["final"]["real_return"].as_f64().unwrap();
        assert!(got >= 0.95 * best, "seed {seed}: reward {got} not within 5 % of {best}");
        for it in v["iterations"].as_array().unwrap() {
            for k in ["objective", "step_norm", "shrunk", "active"] {
                assert!(it.get(k).is_some(), "iteration lacks {k}");
            }
        }
    }
}

#[test]
fn search_is_deterministic() {
    let obs = observations(42);
    assert_eq!(search(&obs, 7), search(&obs, 7));
    let g = || safespec(&["search", "specs/egg_curling.safe", "--noise-sigma", "0.02", "--seed", "3", "--format", "json"]).1;
    assert_eq!(g(), g());
    let t = || safespec(&["search", "specs/cliff_grid.safe", "--format", "json"]).1;
    assert_eq!(t(), t());
}

#[test]
fn gaussian_noise_search_stays_safe_and_reports_its_model() {
    for seed in 0..3u64 {
        let s = seed.to_string();
        let (code, out, err) = safespec(&["search", "specs/egg_curling.safe", "--noise-sigma", "0.02", "--seed", &s, "--format", "json"]);
        assert_eq!(code, 0, "{err}");
        let v: Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["unsafe_executions"], 0, "seed {seed}");
        assert_eq!(v["noise"]["model"], "gaussian");
        assert_eq!(v["noise"]["confidence"], 0.999);
        assert!(v["noise"]["k"].as_f64().unwrap() > 3.0);
        let u = v["final"]["actions"][0]["action"]["u"].as_f64().unwrap();
        assert!(u <= std::f64::consts::E / 2.0, "seed {seed}: push {u} beyond the true limit");
        assert_eq!(v["real_observations"].as_array().unwrap().len(), v["real_evaluations"].as_u64().unwrap() as usize);
    }
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--noise-sigma", "0.02", "--confidence", "1.5"]).0, 2);
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--noise-sigma", "-1"]).0, 2);
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--noise-sigma", "0.02", "--noise", "0.01"]).0, 2);
}

#[test]
fn classifier_margins_from_a_trained_model() {
    let dir = std::env::temp_dir().join(format!("safespec-search-cls-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("egg.csv");
    let mut text = String::from("x,u,label\n");
    for i in 0..=40 {
        for k in 0..=40 {
            let x = 2.0 * f64::from(i) / 40.0;
            let u = 0.1 + 2.9 * f64::from(k) / 40.0;
            let unsafe_ = x - f64::max(0.0, (10.0 * u).ln()) < 0.0;
            text.push_str(&format!("{x},{u},{}\n", if unsafe_ { "unsafe" } else { "safe" }));
        }
    }
    std::fs::write(&csv, text).unwrap();
    let model = dir.join("egg.json");
    let (code, _, err) = safespec(&["classifier", "train", "--data", csv.to_str().unwrap(), "--out", model.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) =
        safespec(&["search", "specs/egg_curling.safe", "--classifier", model.to_str().unwrap(), "--no-explore", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["margins"], "classifier");
    let u = v["final"]["actions"][0]["action"]["u"].as_f64().unwrap();
    assert!(u <= std::f64::consts::E / 10.0 + 1e-12, "push {u} beyond what the declared ensemble allows");
    assert!(v["iterations"].as_array().unwrap().iter().any(|i| i["accepted"] == true));
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"format\": 1}").unwrap();
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--classifier", bad.to_str().unwrap()]).0, 2);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn tabular_search_on_the_cliff_grid_is_verified() {
    let out = std::env::temp_dir().join(format!("safespec-search-cliff-{}.json", std::process::id()));
    let (code, text, err) = safespec(&["search", "specs/cliff_grid.safe", "--format", "json", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["final"]["holds"], true);
    let bound = v["bound"].as_f64().unwrap();
    assert!(v["final"]["pmax_unsafe"]["upper"].as_f64().unwrap() <= bound);
    assert!(v["final"]["objective"].as_f64().unwrap() > 0.99, "{}", v["final"]);
    let objectives: Vec<f64> = v["iterations"].as_array().unwrap().iter().map(|i| i["objective"].as_f64().unwrap()).collect();
    assert!(objectives.windows(2).all(|w| w[1] >= w[0]), "{objectives:?}");
    // The table it wrote is a policy file the verifier accepts and proves.
    let (code, _, err) = safespec(&["verify", "specs/cliff_grid.safe", "--policy", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    std::fs::remove_file(&out).ok();
}

#[test]
fn bad_inputs_exit_2() {
    assert_eq!(safespec(&["search", "specs/egg_table.safe"]).0, 2, "discrete spec without a goal");
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--noise", "0.5"]).0, 2, "noise above the declared bound");
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--observations", "no/such.csv"]).0, 2);
}
