//! Learning a parametric discrete spec's box from data through the CLI: `sample-observations`
//! plays the true system deterministically, `prune` narrows the box at a stated confidence
//! (keeping the true value), bad files are coded errors, and `run --observations` shows the
//! robust shield widening as data arrive while its artifact still passes the gate.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::process::Command;

const SHORTCUT: &str = "specs/risky_shortcut.safe";

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec"))
        .args(args)
        .env("NO_COLOR", "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run safespec");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("safespec-robust-learn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name).to_string_lossy().into_owned()
}

fn sample(spec: &str, count: &str, seed: &str, name: &str) -> String {
    let out = tmp(name);
    let (code, _, err) = safespec(&["sample-observations", spec, "--count", count, "--seed", seed, "--out", &out]);
    assert_eq!(code, 0, "{err}");
    out
}

fn pruned(spec: &str, obs: &str) -> serde_json::Value {
    let (code, out, err) = safespec(&["prune", spec, "--observations", obs, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

#[test]
fn sampling_is_deterministic_and_pruning_keeps_the_truth() {
    let a = std::fs::read(sample(SHORTCUT, "500", "7", "a.csv")).unwrap();
    let b = std::fs::read(sample(SHORTCUT, "500", "7", "b.csv")).unwrap();
    let c = std::fs::read(sample(SHORTCUT, "500", "8", "c.csv")).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    // The true values: risky_shortcut fail 0.002; cliff_grid_slip slip 0.1; lossy_link loss
    // 0.2, corrupt 0.05. Several seeds: each box narrows and keeps them.
    for (spec, truth) in [(SHORTCUT, vec![0.002]), ("specs/cliff_grid_slip.safe", vec![0.1]), ("specs/lossy_link.safe", vec![0.2, 0.05])] {
        for seed in ["1", "2", "3"] {
            let obs = sample(spec, "4000", seed, "obs.csv");
            let v = pruned(spec, &obs);
            assert_eq!(v["confidence"], 0.99);
            for (i, t) in truth.iter().enumerate() {
                let (lo, hi) = (v["parameters"][i]["lo"].as_f64().unwrap(), v["parameters"][i]["hi"].as_f64().unwrap());
                let (dlo, dhi) = (v["declared"][i]["lo"].as_f64().unwrap(), v["declared"][i]["hi"].as_f64().unwrap());
                assert!(lo <= *t && *t <= hi, "{spec} seed {seed}: true {t} outside [{lo}, {hi}]");
                assert!(dlo <= lo && hi <= dhi && hi - lo < dhi - dlo, "{spec} seed {seed}: [{lo}, {hi}] not narrower than [{dlo}, {dhi}]");
            }
        }
    }
    // A higher confidence keeps a wider box.
    let obs = sample(SHORTCUT, "4000", "1", "conf.csv");
    let (code, out, err) = safespec(&["prune", SHORTCUT, "--observations", &obs, "--confidence", "0.999999", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let wide: serde_json::Value = serde_json::from_str(&out).unwrap();
    let narrow = pruned(SHORTCUT, &obs);
    assert!(wide["parameters"][0]["hi"].as_f64().unwrap() > narrow["parameters"][0]["hi"].as_f64().unwrap());
}

#[test]
fn bad_observations_are_coded() {
    let write = |name: &str, text: &str| {
        let p = tmp(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let cases = [
        ("header.csv", "pos,action,pos_next\n0,walk,1\n", "E0609"),
        ("state.csv", "pos,crashed,action,pos_next,crashed_next\n7,0,walk,1,0\n", "E0609"),
        ("action.csv", "pos,crashed,action,pos_next,crashed_next\n2,0,walk,2,0\n", "E0609"),
        ("succ.csv", "pos,crashed,action,pos_next,crashed_next\n0,0,walk,2,0\n", "E0609"),
        ("int.csv", "pos,crashed,action,pos_next,crashed_next\n0,x,walk,1,0\n", "E0609"),
    ];
    for (name, text, code_name) in cases {
        let (code, _, err) = safespec(&["prune", SHORTCUT, "--observations", &write(name, text)]);
        assert_eq!(code, 2, "{name}: {err}");
        let line = if name == "header.csv" { ":1:" } else { ":2:" };
        assert!(err.contains(code_name) && err.contains(line), "{name}: {err}");
    }
    // Every shortcut crashes: fail near 1 is outside the declared [0, 0.3].
    let crash: String = std::iter::once("pos,crashed,action,pos_next,crashed_next\n".to_string())
        .chain((0..200).map(|_| "0,0,shortcut,0,1\n".to_string()))
        .collect();
    let (code, _, err) = safespec(&["prune", SHORTCUT, "--observations", &write("crash.csv", &crash)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0598"), "{err}");
    let obs = sample(SHORTCUT, "100", "1", "few.csv");
    for bad in ["1.5", "0", "1", "nan"] {
        let (code, _, err) = safespec(&["prune", SHORTCUT, "--observations", &obs, "--confidence", bad]);
        assert_eq!(code, 2, "{bad}: {err}");
        assert!(err.contains("safespec::E0597"), "{bad}: {err}");
    }
}

#[test]
fn run_with_observations_widens_the_shield_and_its_artifact_passes_the_gate() {
    let obs = sample(SHORTCUT, "2000", "3", "run.csv");
    let dir = tmp("run-out");
    let (code, out, err) = safespec(&["run", SHORTCUT, "--observations", &obs, "--out", &dir, "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let prune_rows: Vec<&str> =
        v["stages"].as_array().unwrap().iter().filter(|r| r["stage"] == "prune").map(|r| r["summary"].as_str().unwrap()).collect();
    assert!(prune_rows.len() >= 3, "{prune_rows:?}");
    let allowed = |row: &str| -> usize {
        let i = row.find(" allows ").unwrap();
        row[i + 8..].split_whitespace().next().unwrap().parse().unwrap()
    };
    let counts: Vec<usize> = prune_rows.iter().map(|r| allowed(r)).collect();
    assert!(counts.windows(2).all(|w| w[0] <= w[1]) && counts.first() < counts.last(), "{prune_rows:?}");
    // The declared box allows less than the final box.
    let (_, plain, _) = safespec(&["classes", SHORTCUT]);
    assert!(plain.contains("recommended shield: value_preserving"), "{plain}");
    assert_eq!(v["report"]["gate"]["verdict"], "holds");
    // The artifact records the pruned box; the gate re-prunes the recorded observations.
    let art = format!("{dir}/artifact.json");
    let (code, out, err) = safespec(&["verify", SHORTCUT, "--artifact", &art, "--observations", &format!("{dir}/observations.csv")]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, _, err) = safespec(&["verify", SHORTCUT, "--artifact", &art]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516"), "{err}");
    let other = sample(SHORTCUT, "2000", "4", "other.csv");
    let (code, _, err) = safespec(&["verify", SHORTCUT, "--artifact", &art, "--observations", &other]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516"), "{err}");
}
