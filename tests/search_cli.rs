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
}

#[test]
fn bad_inputs_exit_2() {
    assert_eq!(safespec(&["search", "specs/egg_table.safe"]).0, 2, "discrete spec");
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--noise", "0.5"]).0, 2, "noise above the declared bound");
    assert_eq!(safespec(&["search", "specs/egg_curling.safe", "--observations", "no/such.csv"]).0, 2);
}
