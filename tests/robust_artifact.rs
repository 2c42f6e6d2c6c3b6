//! Robust artifacts of parametric discrete specs through the CLI: `compile` ships the shield
//! chosen against the worst parameters, recording the box and the mode; the gate re-derives
//! both and re-proves the shield, refusing tampered boxes and modes (exit 2) and failing a
//! widened shield (exit 1); `run` works end to end.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec::runtime::artifact::{Artifact, Safety};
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

fn tmp(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("safespec-robust-art-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name).to_string_lossy().into_owned()
}

/// The parametric cliff grid with only the properties that hold over the whole box, so that
/// an untouched artifact passes the gate.
fn holding_spec() -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/cliff_grid_slip.safe")).unwrap();
    let cut = text.find("  // Within 12 steps").unwrap();
    let text = format!("{}}}\n", &text[..cut]);
    let p = tmp("slip_holding.safe");
    std::fs::write(&p, text).unwrap();
    p
}

fn compiled(spec: &str, name: &str) -> Artifact {
    let out = tmp(name);
    let (code, _, err) = safespec(&["compile", spec, "-o", &out]);
    assert_eq!(code, 0, "{err}");
    Artifact::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

fn reseal(mut art: Artifact, name: &str) -> String {
    let text = art.seal().unwrap();
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn gate(spec: &str, path: &str) -> (i32, String, String) {
    safespec(&["verify", spec, "--artifact", path])
}

fn shield(art: &mut Artifact) -> &mut safespec::runtime::artifact::Shield {
    let Safety::Shield(s) = &mut art.safety else { panic!("a discrete artifact carries a shield") };
    s
}

#[test]
fn compile_records_the_box_and_mode_and_the_gate_passes_it() {
    let spec = holding_spec();
    let mut art = compiled(&spec, "a.json");
    assert_eq!(art.plausible.len(), 1);
    assert_eq!((art.plausible[0].name.as_str(), art.plausible[0].lo, art.plausible[0].hi), ("slip", 0.05, 0.3));
    assert_eq!(shield(&mut art).robust.as_deref(), Some("uncoupled"));
    let (code, out, err) = gate(&spec, &tmp("a.json"));
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("artifact_shield") && out.contains("holds"), "{out}");
    // Deterministic: compiling twice gives the same bytes.
    let again = tmp("a2.json");
    assert_eq!(safespec(&["compile", &spec, "-o", &again]).0, 0);
    assert_eq!(std::fs::read(tmp("a.json")).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn a_tampered_box_or_mode_is_refused() {
    let spec = holding_spec();
    let base = compiled(&spec, "b.json");
    for (lo, hi) in [(0.05, 0.1), (0.0, 0.3), (0.1, 0.3)] {
        let mut art = base.clone();
        art.plausible[0].lo = lo;
        art.plausible[0].hi = hi;
        let (code, out, err) = gate(&spec, &reseal(art, &format!("box-{lo}-{hi}.json")));
        assert_eq!(code, 2, "box [{lo}, {hi}]: {out}{err}");
        assert!(err.contains("safespec::E0516"), "{err}");
    }
    let mut art = base.clone();
    art.plausible.clear();
    let (code, _, err) = gate(&spec, &reseal(art, "box-none.json"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516"), "{err}");
    for mode in [None, Some("coupled".to_string())] {
        let mut art = base.clone();
        shield(&mut art).robust.clone_from(&mode);
        let (code, _, err) = gate(&spec, &reseal(art, "mode.json"));
        assert_eq!(code, 2, "mode {mode:?}: {err}");
        assert!(err.contains("safespec::E0515"), "{err}");
    }
    // A robust mode or a box on a plain spec's artifact is a mismatch too.
    let mut plain = compiled("specs/cliff_grid.safe", "plain.json");
    shield(&mut plain).robust = Some("uncoupled".into());
    let (code, _, err) = gate("specs/cliff_grid.safe", &reseal(plain, "plain-mode.json"));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0515"), "{err}");
}

#[test]
fn a_widened_shield_fails_the_gate() {
    let spec = holding_spec();
    let base = compiled(&spec, "c.json");
    // Every action everywhere: moving down next to the cliff falls surely.
    let mut art = base.clone();
    let s = shield(&mut art);
    let all: Vec<u32> = (0..u32::try_from(s.actions.len()).unwrap()).collect();
    for row in &mut s.states {
        row.allowed.clone_from(&all);
    }
    let (code, out, err) = gate(&spec, &reseal(art, "wide-all.json"));
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.lines().any(|l| l.contains("artifact_shield") && l.contains("VIOLATED")), "{out}");
    // One row widened: `right` at the start (0, 0), straight into the cliff.
    let mut art = base;
    let s = shield(&mut art);
    let right = u32::try_from(s.actions.iter().position(|a| a == "right").unwrap()).unwrap();
    let row = s.states.iter_mut().find(|r| r.state == vec![0, 0]).unwrap();
    assert!(!row.allowed.contains(&right), "the robust shield blocks falling: {row:?}");
    row.allowed.push(right);
    row.allowed.sort_unstable();
    let (code, out, err) = gate(&spec, &reseal(art, "wide-one.json"));
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.lines().any(|l| l.contains("artifact_shield") && l.contains("VIOLATED")), "{out}");
}

#[test]
fn run_on_a_parametric_spec_compiles_and_gates() {
    let dir = tmp("run-out");
    let (code, out, err) = safespec(&["run", &holding_spec(), "--out", &dir, "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["verdict"], "ok");
    assert_eq!(v["report"]["parameters"][0]["name"], "slip");
    assert_eq!(v["report"]["gate"]["verdict"], "holds");
    let art = std::fs::read_to_string(format!("{dir}/artifact.json")).unwrap();
    assert!(Artifact::from_json(&art).is_ok());
    // The shipped spec: quick_arrival fails for large slips, so run and its gate say violated.
    let (code, out, _) = safespec(&["run", "specs/cliff_grid_slip.safe"]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("compile    ok") && out.contains("quick_arrival"), "{out}");
}

#[test]
fn unsupported_robust_artifacts_are_coded() {
    let text = std::fs::read_to_string(holding_spec()).unwrap();
    let with_require = text.replace("verify {", "shield {\n  require safe_enough: Pmax(F unsafe) <= 0.1\n}\n\nverify {");
    let p = tmp("slip_require.safe");
    std::fs::write(&p, with_require).unwrap();
    let out = tmp("req.json");
    let (code, _, err) = safespec(&["compile", &p, "-o", &out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0608") && !std::path::Path::new(&out).exists(), "{err}");
}
