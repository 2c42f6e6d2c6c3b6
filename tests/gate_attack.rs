//! The gate against an attacker: artifacts compiled fresh, edited and re-sealed (the content
//! hash is public, so re-sealing is easy), must never pass `verify --artifact` with exit 0; and
//! inputs the gate cannot judge are exit 2.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec::runtime::artifact::{Artifact, Safety};
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp(name: &str) -> String {
    std::env::temp_dir().join(format!("safespec-attack-{}-{name}", std::process::id())).to_str().unwrap().to_string()
}

/// Compile `spec` fresh and load the artifact.
fn compiled(spec: &str, name: &str) -> Artifact {
    let out = tmp(name);
    let (code, _, err) = safespec(&["compile", spec, "--out", &out]);
    assert_eq!(code, 0, "{err}");
    Artifact::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

/// Re-seal an edited artifact (as an attacker can) and gate it against `spec`.
fn gate_resealed(spec: &str, mut art: Artifact, name: &str) -> (i32, String) {
    let text = art.seal().unwrap();
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    let (code, _, err) = safespec(&["verify", spec, "--artifact", &path]);
    (code, err)
}

#[test]
fn an_untouched_artifact_passes() {
    let art = compiled("specs/cliff_grid.safe", "plain.json");
    assert_eq!(gate_resealed("specs/cliff_grid.safe", art, "plain-sealed.json").0, 0);
}

#[test]
fn a_shield_that_allows_everything_with_its_bound_raised_is_refused() {
    let mut art = compiled("specs/cliff_grid.safe", "shield.json");
    let Safety::Shield(shield) = &mut art.safety else { panic!("a discrete artifact has a shield") };
    let all: Vec<u32> = (0..u32::try_from(shield.actions.len()).unwrap()).collect();
    for row in &mut shield.states {
        row.allowed.clone_from(&all);
    }
    shield.bound = 1.0;
    shield.worst_pmax_unsafe = 1.0;
    let (code, err) = gate_resealed("specs/cliff_grid.safe", art, "shield-all.json");
    assert_eq!(code, 1, "the spec's own bound is violated by the permissive shield: {err}");
}

#[test]
fn renamed_or_rescaled_variables_and_another_kind_are_a_mismatch() {
    let spec = "specs/egg_curling.safe";
    let base = compiled(spec, "egg.json");
    let mut renamed = base.clone();
    renamed.variables.states[0].name = "y".into();
    let mut shrunk = base.clone();
    shrunk.variables.states[0].hi = 0.5;
    let mut huge = base.clone();
    huge.variables.states[0].hi = 1e300;
    let mut kind = base.clone();
    kind.spec.kind = "discrete".into();
    for (i, art) in [renamed, shrunk, huge, kind].into_iter().enumerate() {
        let (code, err) = gate_resealed(spec, art, &format!("egg-{i}.json"));
        assert_eq!(code, 2, "edit {i}: {err}");
        assert!(err.contains("safespec::E0515"), "edit {i}: {err}");
    }
}

#[test]
fn an_empty_heldout_set_proves_nothing_and_is_exit_2() {
    let out = tmp("egg-heldout.json");
    let (code, _, err) = safespec(&["compile", "specs/egg_curling.safe", "--out", &out]);
    assert_eq!(code, 0, "{err}");
    let csv = tmp("empty.csv");
    std::fs::write(&csv, "x,u,label\n").unwrap();
    let (code, _, err) = safespec(&["verify", "specs/egg_curling.safe", "--artifact", &out, "--heldout", &csv]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no held-out rows"), "{err}");
}

#[test]
fn compile_never_writes_over_its_input_and_bad_bounds_are_refused() {
    let spec = tmp("copy.safe");
    let text = std::fs::read_to_string("specs/egg_table.safe").unwrap();
    std::fs::write(&spec, &text).unwrap();
    let (code, _, err) = safespec(&["compile", &spec, "-o", &spec]);
    assert_eq!(code, 2, "{err}");
    assert_eq!(std::fs::read_to_string(&spec).unwrap(), text, "the spec is untouched");
    for bad in ["NaN", "-0.5", "2"] {
        let (code, _, err) = safespec(&["classes", "specs/egg_table.safe", "--bound", bad]);
        assert_eq!(code, 2, "--bound {bad}: {err}");
    }
}
