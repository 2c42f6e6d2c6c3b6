//! The gate against an attacker: artifacts compiled fresh, edited and re-sealed (the content
//! hash is public, so re-sealing is easy), must never pass `verify --artifact` with exit 0; and
//! inputs the gate cannot judge are exit 2. Each attack asserts the exit code and the stable
//! code (exit 2) or the failing property (exit 1); untouched artifacts of the shipped specs, from
//! `compile` and from `run`, still pass.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec::runtime::artifact::{Artifact, Safety};
use std::process::Command;

const EGG: &str = "specs/egg_curling.safe";
const CLIFF: &str = "specs/cliff_grid.safe";

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp(name: &str) -> String {
    std::env::temp_dir().join(format!("safespec-attack-{}-{name}", std::process::id())).to_str().unwrap().to_string()
}

/// Compile `spec` fresh (extra flags after the spec) and load the artifact.
fn compiled_with(spec: &str, extra: &[&str], name: &str) -> Artifact {
    let out = tmp(name);
    let mut args = vec!["compile", spec, "--out", &out];
    args.extend_from_slice(extra);
    let (code, _, err) = safespec(&args);
    assert_eq!(code, 0, "{err}");
    Artifact::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

/// Compile `spec` fresh with compile's defaults, except that a continuous spec gets the
/// one-step table (`--one-step`), the table most of these attacks edit; the invariant table's
/// attacks are in `tests/invariant_cli.rs`.
fn compiled(spec: &str, name: &str) -> Artifact {
    compiled_with(spec, if spec == CLIFF { &[] } else { &["--one-step"] }, name)
}

/// Re-seal an edited artifact as an attacker can (through `seal`, which also validates).
fn reseal(mut art: Artifact, name: &str) -> String {
    let text = art.seal().unwrap();
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Re-seal without the validation `seal` does: the hash is public, anyone can compute it.
fn reseal_raw(mut art: Artifact, name: &str) -> String {
    art.content_sha256 = art.compute_hash().unwrap();
    let mut text = serde_json::to_string_pretty(&art).unwrap();
    text.push('\n');
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Gate the artifact at `path` against `spec` with extra flags: (exit code, stdout, stderr).
fn verify(spec: &str, path: &str, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec!["verify", spec, "--artifact", path];
    args.extend_from_slice(extra);
    safespec(&args)
}

fn gate_resealed(spec: &str, art: Artifact, name: &str) -> (i32, String) {
    let (code, _, err) = verify(spec, &reseal(art, name), &[]);
    (code, err)
}

/// The status the text report gives property `name` (`holds`, `VIOLATED`, `UNKNOWN`).
fn status<'a>(stdout: &'a str, name: &str) -> Option<&'a str> {
    stdout.lines().find_map(|l| l.trim_start().strip_prefix(name).and_then(|rest| rest.split_whitespace().next()))
}

/// The table's cells, mutably.
fn cells(art: &mut Artifact) -> &mut Vec<Vec<[f64; 2]>> {
    let Safety::Table(t) = &mut art.safety else { panic!("a one-action analytic spec compiles to a table") };
    &mut t.cells
}

/// The egg-curling cell `[a, b]` of `i` (256 cells over x in [0, 2]).
fn egg_cell(i: usize) -> (f64, f64) {
    (2.0 * i as f64 / 256.0, 2.0 * (i + 1) as f64 / 256.0)
}

/// Observations of the real egg-curling system in a temp file.
fn egg_observations(name: &str) -> String {
    let path = tmp(name);
    let (code, _, err) = safespec(&["sample-observations", EGG, "--count", "12", "--seed", "3", "--out", &path]);
    assert_eq!(code, 0, "{err}");
    path
}

// ---------------------------------------------------------------------------------------------
// Untouched artifacts pass.

#[test]
fn freshly_compiled_artifacts_of_the_shipped_specs_pass() {
    // step_descent and traversability are physics scenes: `compile` needs a learned classifier
    // for them (their artifacts come from `run` with operator data, which runs physics
    // episodes for minutes in a debug build, so they are not part of this suite).
    // egg_table is left out: every state there is unsafe in the unbounded sense (pushing
    // gently forever breaks the egg surely), so no shield meets δ and compile refuses it.
    // Each with compile's defaults (egg curling: the invariant table) and egg curling also
    // with the one-step table.
    for (spec, extra) in [(EGG, &[][..]), (EGG, &["--one-step"][..]), (CLIFF, &[][..])] {
        let name = format!("{}{}", spec.rsplit('/').next().unwrap(), extra.len());
        let art = compiled_with(spec, extra, &format!("fresh-{name}.json"));
        let (code, out, err) = verify(spec, &reseal(art, &format!("fresh-sealed-{name}.json")), &[]);
        assert_eq!(code, 0, "{spec}: {out}{err}");
        if spec == EGG {
            let table = if extra.is_empty() { "invariant_closure" } else { "table_cells_proven" };
            assert_eq!(status(&out, table), Some("holds"), "{out}");
            assert_eq!(status(&out, "falsification"), Some("holds"), "falsification runs by default: {out}");
        }
    }
}

#[test]
fn run_output_passes_with_its_observations_and_not_without() {
    let dir = tmp("run-egg");
    let (code, _, err) = safespec(&["run", EGG, "--out", &dir]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("--observations"), "run says how to gate it: {err}");
    let art = format!("{dir}/artifact.json");
    let obs = format!("{dir}/observations.csv");
    assert!(std::fs::read_to_string(&obs).unwrap().starts_with("x,u,x_next\n"), "the format `prune` reads");
    let (code, out, err) = verify(EGG, &art, &["--observations", &obs]);
    assert_eq!(code, 0, "{out}{err}");
    // The run narrowed the box: without the observations it is not justified.
    let (code, _, err) = verify(EGG, &art, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516"), "{err}");
    // The same observations prune the same box in `prune` (the format is the one it reads).
    // Compared at full precision: the JSON (text rounds the box outwards).
    let (code, out, err) = safespec(&["prune", EGG, "--observations", &obs, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let a = Artifact::from_json(&std::fs::read_to_string(&art).unwrap()).unwrap();
    let pruned: serde_json::Value = serde_json::from_str(&out).unwrap();
    let p = &pruned["bounds"]["p"];
    assert_eq!((p[0].as_f64(), p[1].as_f64()), (Some(a.plausible[0].lo), Some(a.plausible[0].hi)), "prune gives the artifact's box: {out}");
}

#[test]
fn runs_of_the_discrete_specs_pass() {
    let dir = tmp("run-cliff_grid.safe");
    let (code, _, err) = safespec(&["run", CLIFF, "--out", &dir]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = verify(CLIFF, &format!("{dir}/artifact.json"), &[]);
    assert_eq!(code, 0, "{out}{err}");
}

#[test]
fn compile_with_observations_passes_only_with_the_same_observations() {
    let obs = egg_observations("obs.csv");
    let art = compiled_with(EGG, &["--observations", &obs, "--one-step"], "egg-obs.json");
    let declared = (0.5, 10.0);
    assert!(art.plausible[0].lo > declared.0 || art.plausible[0].hi < declared.1, "the observations narrow the box");
    let path = reseal(art.clone(), "egg-obs-sealed.json");
    let (code, out, err) = verify(EGG, &path, &["--observations", &obs]);
    assert_eq!(code, 0, "{out}{err}");
    // The observation file edited (one digit): its hash is not the recorded one.
    let edited = tmp("obs-edited.csv");
    let text = std::fs::read_to_string(&obs).unwrap();
    let pos = text.find('\n').unwrap() + 1;
    let mut bytes = text.into_bytes();
    bytes[pos] = if bytes[pos] == b'1' { b'0' } else { b'1' };
    std::fs::write(&edited, bytes).unwrap();
    let (code, _, err) = verify(EGG, &path, &["--observations", &edited]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516") && err.contains("hash"), "{err}");
    // Re-pruning disagrees: the box narrowed further than these observations justify.
    let mut narrower = art;
    let mid = 0.5 * (narrower.plausible[0].lo + narrower.plausible[0].hi);
    narrower.plausible[0].lo = mid;
    let (code, _, err) = verify(EGG, &reseal(narrower, "egg-obs-narrower.json"), &["--observations", &obs]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516") && err.contains("re-pruning"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// The plausible box.

#[test]
fn a_box_narrowed_to_a_point_with_a_policy_that_pushes_hard_is_refused() {
    let mut art = compiled(EGG, "egg-point.json");
    // At p = 0.5 a push of 2·e^x is just safe; at the true p = 2 it moves the egg by ln 4·…
    art.plausible[0].lo = 0.5;
    art.plausible[0].hi = 0.5;
    let pol = art.policy.as_mut().unwrap();
    pol.theta = vec![(2.0f64 * std::f64::consts::E).ln(), 0.0];
    let path = reseal(art, "egg-point-sealed.json");
    for extra in [&[][..], &["--no-falsify"][..]] {
        let (code, _, err) = verify(EGG, &path, extra);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains("safespec::E0516"), "{err}");
    }
    // Observations of another run do not justify it either.
    let obs = egg_observations("obs-point.csv");
    let (code, _, err) = verify(EGG, &path, &["--observations", &obs]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516"), "{err}");
}

#[test]
fn a_box_outside_the_declared_box_or_renamed_is_refused() {
    let base = compiled(EGG, "egg-box.json");
    let mut moved = base.clone();
    moved.plausible[0].lo = 10.0;
    moved.plausible[0].hi = 12.0;
    let mut wider = base.clone();
    wider.plausible[0].lo = 0.1;
    let (code, err) = gate_resealed(EGG, moved, "egg-moved.json");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516") && err.contains("not inside the declared"), "{err}");
    let (code, err) = gate_resealed(EGG, wider, "egg-wider.json");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0516"), "{err}");
    let mut renamed = base;
    renamed.plausible[0].name = "q".into();
    let (code, err) = gate_resealed(EGG, renamed, "egg-param-renamed.json");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0515"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// The action table: every cell re-proved.

#[test]
fn a_cell_widened_between_the_heldout_grid_points_fails_its_re_proof() {
    let mut art = compiled(EGG, "egg-cell.json");
    // The held-out grid has 50 points per axis over x in [0, 2]: find a cell none falls in.
    let xs: Vec<f64> = (0..50).map(|k| 2.0 * f64::from(k) / 49.0).collect();
    let i = (0..256).find(|i| {
        let (a, b) = egg_cell(*i);
        !xs.iter().any(|x| (a..=b).contains(x))
    });
    let i = i.unwrap();
    cells(&mut art)[i] = vec![[0.1, 100.0]];
    let path = reseal(art, "egg-cell-sealed.json");
    for extra in [&[][..], &["--no-falsify"][..]] {
        let (code, out, err) = verify(EGG, &path, extra);
        assert_eq!(code, 1, "{extra:?}: {out}{err}");
        assert_eq!(status(&out, "table_cells_proven"), Some("VIOLATED"), "{out}");
        assert!(out.contains(&format!("\"cell\":{i}")), "the counterexample names the cell: {out}");
    }
}

#[test]
fn cells_widened_to_what_is_safe_for_the_true_parameter_only_fail() {
    let mut art = compiled(EGG, "egg-truth.json");
    // At the true p = 2 the push u is safe from every x of the cell [a, b] iff ln(2u) <= a.
    for (i, cell) in cells(&mut art).iter_mut().enumerate() {
        let (a, _) = egg_cell(i);
        *cell = vec![[0.1, (a.exp() / 2.0).clamp(0.1, 100.0)]];
    }
    let (code, out, err) = verify(EGG, &reseal(art, "egg-truth-sealed.json"), &["--no-falsify"]);
    assert_eq!(code, 1, "{out}{err}");
    assert_eq!(status(&out, "table_cells_proven"), Some("VIOLATED"), "{out}");
    // The held-out labels count a point unsafe for any plausible parameter, not only `true`.
    assert_eq!(status(&out, "no_false_negatives"), Some("VIOLATED"), "{out}");
}

#[test]
fn a_changed_proof_rule_is_a_mismatch() {
    let base = compiled(EGG, "egg-rule.json");
    let edit = |f: &dyn Fn(&mut safespec::runtime::artifact::ActionTable)| {
        let mut a = base.clone();
        let Safety::Table(t) = &mut a.safety else { panic!() };
        f(t);
        a
    };
    let flipped = edit(&|t| t.over_box = false);
    let verdict = edit(&|t| t.verdict = "fraction >= 0.5".into());
    let outside = edit(&|t| t.cells[10] = vec![[0.1, 200.0]]);
    let below = edit(&|t| t.cells[10] = vec![[0.0, 0.2]]);
    for (what, art) in [("over_box", flipped), ("verdict", verdict), ("outside", outside), ("below", below)] {
        let (code, err) = gate_resealed(EGG, art, &format!("egg-rule-{what}.json"));
        assert_eq!(code, 2, "{what}: {err}");
        assert!(err.contains("safespec::E0515"), "{what}: {err}");
    }
    // Overlapping intervals: the runtime's loader refuses them before the gate looks.
    let overlap = edit(&|t| t.cells[10] = vec![[0.1, 0.3], [0.2, 0.4]]);
    let (code, _, err) = verify(EGG, &reseal_raw(overlap, "egg-rule-overlap.json"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::A0007"), "{err}");
}

#[test]
fn fewer_cells_per_axis_than_compiled_fail_the_re_proof() {
    // With one state variable compile's rule allows any count, so 128 cells are a valid shape;
    // but the last 128 of the 256 cells (the pushes safe far from the edge), stretched over the
    // whole range, are not proven. (The first 128 stretched would still be safe: safe pushes
    // grow with x, and the re-proof rightly accepts that table.)
    let mut art = compiled(EGG, "egg-128.json");
    let Safety::Table(t) = &mut art.safety else { panic!() };
    t.cells_per_axis = vec![128];
    t.cells.drain(..128);
    let (code, out, err) = verify(EGG, &reseal(art, "egg-128-sealed.json"), &["--no-falsify"]);
    assert_eq!(code, 1, "{out}{err}");
    assert_eq!(status(&out, "table_cells_proven"), Some("VIOLATED"), "{out}");
}

#[test]
fn cells_per_axis_off_compile_s_rule_are_a_mismatch() {
    let spec = tmp("two_d.safe");
    std::fs::write(
        &spec,
        "spec two_d\n\nstate x: real in [0, 2] init 1\nstate y: real in [0, 1] init 0.5\naction u: real in [0.1, 10]\nparam p: real in [1, 3] true 2\n\ndynamics {\n  x' = x - 0.1 * p * u\n  y' = y\n}\n\nunsafe fallen: x < 0\n\nensemble {\n  p: grid 4\n  verdict all\n  seed 1\n}\n",
    )
    .unwrap();
    let base = compiled_with(&spec, &["--cells", "8", "--one-step"], "two-d.json");
    let path = reseal(base.clone(), "two-d-sealed.json");
    let (code, out, err) = verify(&spec, &path, &["--heldout-grid", "5", "--falsify", "16"]);
    assert_eq!(code, 0, "the untouched 2-D table passes: {out}{err}");
    let mut uneven = base;
    let Safety::Table(t) = &mut uneven.safety else { panic!() };
    assert_eq!(t.cells_per_axis, vec![8, 8]);
    t.cells_per_axis = vec![4, 16];
    let (code, _, err) = verify(&spec, &reseal(uneven, "two-d-uneven.json"), &["--heldout-grid", "5"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0515") && err.contains("cells per axis"), "{err}");
}

#[test]
fn falsify_zero_is_refused_and_no_falsify_turns_it_off() {
    let path = reseal(compiled(EGG, "egg-falsify.json"), "egg-falsify-sealed.json");
    let (code, _, err) = verify(EGG, &path, &["--falsify", "0"]);
    assert_eq!(code, 2, "{err}");
    let (code, out, err) = verify(EGG, &path, &["--no-falsify"]);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(status(&out, "falsification"), None, "{out}");
    let (code, out, err) = verify(EGG, &path, &["--falsify", "32"]);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(status(&out, "falsification"), Some("holds"), "{out}");
}

// ---------------------------------------------------------------------------------------------
// Variables and kind (re-derived from the spec).

#[test]
fn renamed_or_rescaled_variables_and_another_kind_are_a_mismatch() {
    let base = compiled(EGG, "egg.json");
    let mut renamed = base.clone();
    renamed.variables.states[0].name = "y".into();
    let mut shrunk = base.clone();
    shrunk.variables.states[0].hi = 0.5;
    let mut huge = base.clone();
    huge.variables.states[0].hi = 1e300;
    let mut kind = base.clone();
    kind.spec.kind = "discrete".into();
    let mut theta = base.clone();
    theta.policy.as_mut().unwrap().theta_names[0] = "push".into();
    let mut no_policy = base.clone();
    no_policy.policy = None;
    for (i, art) in [renamed, shrunk, huge, kind, theta, no_policy].into_iter().enumerate() {
        let (code, err) = gate_resealed(EGG, art, &format!("egg-{i}.json"));
        assert_eq!(code, 2, "edit {i}: {err}");
        assert!(err.contains("safespec::E0515"), "edit {i}: {err}");
    }
}

#[test]
fn an_empty_heldout_set_proves_nothing_and_is_exit_2() {
    let out = tmp("egg-heldout.json");
    let (code, _, err) = safespec(&["compile", EGG, "--out", &out]);
    assert_eq!(code, 0, "{err}");
    let csv = tmp("empty.csv");
    std::fs::write(&csv, "x,u,label\n").unwrap();
    let (code, _, err) = verify(EGG, &out, &["--heldout", &csv]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no held-out rows"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// Discrete shields.

#[test]
fn an_untouched_shield_passes_and_its_recorded_bound_is_ignored() {
    let art = compiled(CLIFF, "plain.json");
    assert_eq!(gate_resealed(CLIFF, art.clone(), "plain-sealed.json").0, 0);
    // Only the recorded bound changed: the shield is still checked against the spec's bound.
    let mut other = art;
    let Safety::Shield(shield) = &mut other.safety else { panic!() };
    shield.bound = 0.5;
    assert_eq!(gate_resealed(CLIFF, other, "plain-bound.json").0, 0);
}

#[test]
fn a_shield_that_allows_everything_fails_for_any_recorded_bound() {
    for bound in [1.0, 0.5, 1e-9] {
        let mut art = compiled(CLIFF, "shield.json");
        let Safety::Shield(shield) = &mut art.safety else { panic!("a discrete artifact has a shield") };
        let all: Vec<u32> = (0..u32::try_from(shield.actions.len()).unwrap()).collect();
        for row in &mut shield.states {
            row.allowed.clone_from(&all);
        }
        shield.bound = bound;
        shield.worst_pmax_unsafe = bound;
        let (code, out, err) = verify(CLIFF, &reseal(art, "shield-all.json"), &[]);
        assert_eq!(code, 1, "bound {bound}: the spec's own bound is violated by the permissive shield: {err}");
        assert_eq!(status(&out, "artifact_shield"), Some("VIOLATED"), "{out}");
    }
}

#[test]
fn a_shield_with_a_foreign_label_an_unknown_state_or_a_duplicate_row_is_refused() {
    let base = compiled(CLIFF, "shield-struct.json");
    let edit = |f: &dyn Fn(&mut safespec::runtime::artifact::Shield)| {
        let mut a = base.clone();
        let Safety::Shield(s) = &mut a.safety else { panic!() };
        f(s);
        a
    };
    let foreign = edit(&|s| s.actions[0] = "jump".into());
    let swapped = edit(&|s| s.actions.swap(0, 1));
    let unknown = edit(&|s| {
        let mut row = s.states.last().unwrap().clone();
        row.state = vec![99, 99];
        s.states.push(row);
    });
    for (what, art) in [("foreign", foreign), ("swapped", swapped), ("unknown", unknown)] {
        let (code, err) = gate_resealed(CLIFF, art, &format!("shield-{what}.json"));
        assert_eq!(code, 2, "{what}: {err}");
        assert!(err.contains("safespec::E0515"), "{what}: {err}");
    }
    // A duplicated row or an action index out of range: the runtime's loader refuses them.
    let duplicate = edit(&|s| {
        let row = s.states[0].clone();
        s.states.insert(0, row);
    });
    let index = edit(&|s| s.states[0].allowed = vec![7]);
    for (what, art) in [("duplicate", duplicate), ("index", index)] {
        let (code, _, err) = verify(CLIFF, &reseal_raw(art, &format!("shield-{what}.json")), &[]);
        assert_eq!(code, 2, "{what}: {err}");
        assert!(err.contains("safespec::A0007"), "{what}: {err}");
    }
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
