//! Invariant action tables end to end: `compile --invariant` on the braking cart, the gate's
//! closure re-proof (and its verdict on re-sealed edits), and the shipped table against the
//! truth — closed-loop rollouts under time-varying friction that only use the runtime's answers,
//! and the exact stopping condition of the cart (no state claimed invariant can crash).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec::runtime::artifact::{Artifact, InvariantTable, Safety};
use safespec::runtime::query::{Runtime, SafeSet};
use std::process::Command;

const CART: &str = "specs/braking_cart.safe";

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp(name: &str) -> String {
    std::env::temp_dir().join(format!("safespec-invariant-{}-{name}", std::process::id())).to_str().unwrap().to_string()
}

/// The braking cart compiled with `--invariant` on a 32-per-axis coarse grid (64 × 64 fine).
fn cart(name: &str) -> (String, Artifact) {
    let out = tmp(name);
    let (code, _, err) = safespec(&["compile", CART, "--invariant", "--cells", "32", "--out", &out]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("invariant action table"), "{err}");
    let art = Artifact::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
    (out, art)
}

fn table(art: &mut Artifact) -> &mut InvariantTable {
    let Safety::Invariant(t) = &mut art.safety else { panic!("`--invariant` ships an invariant table") };
    t
}

fn reseal(mut art: Artifact, name: &str) -> String {
    let path = tmp(name);
    std::fs::write(&path, art.seal().unwrap()).unwrap();
    path
}

fn closure_status(stdout: &str) -> Option<String> {
    stdout
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("invariant_closure").and_then(|r| r.split_whitespace().next()).map(String::from))
}

#[test]
fn a_fresh_invariant_table_passes_the_gate() {
    let (path, _) = cart("fresh");
    let (code, out, err) = safespec(&["verify", CART, "--artifact", &path]);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(closure_status(&out).as_deref(), Some("holds"), "{out}");
    assert!(out.contains("safe forever"), "{out}");
}

#[test]
fn adding_an_element_outside_the_set_is_caught() {
    let (_, mut art) = cart("add");
    let t = table(&mut art);
    // The last cell before the face x = 10 on the face v = 5: x past 9.5 is unsafe.
    let last = t.elements.len() - 2;
    assert!(t.elements[last].is_empty(), "x ≈ 10, v ≈ 5 cannot be invariant");
    t.elements[last] = vec![[0.0, 3.0]];
    let (code, out, err) = safespec(&["verify", CART, "--artifact", &reseal(art, "add.json")]);
    assert_eq!(code, 1, "{out}{err}");
    assert_eq!(closure_status(&out).as_deref(), Some("VIOLATED"), "{out}");
}

#[test]
fn widening_a_proven_interval_is_caught() {
    let (_, mut art) = cart("widen");
    let t = table(&mut art);
    // An element whose invariant brakes are a strict part of [0, 3]: claim every brake.
    let i = t.elements.iter().position(|e| !e.is_empty() && e.as_slice() != [[0.0, 3.0]]).expect("some element needs braking");
    t.elements[i] = vec![[0.0, 3.0]];
    let (code, out, err) = safespec(&["verify", CART, "--artifact", &reseal(art, "widen.json")]);
    assert_eq!(code, 1, "{out}{err}");
    assert_eq!(closure_status(&out).as_deref(), Some("VIOLATED"), "{out}");
    assert!(out.contains(&format!("element {i}")), "{out}");
}

/// A spec with known dynamics in plain `f64` (independent of the interval code), the box it is
/// sampled in, and its exact viability condition at the worst constant parameter.
struct Truth {
    spec: &'static str,
    cells: &'static str,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// One step from a state under an action and a parameter.
    step: fn(&[f64], f64, f64) -> Vec<f64>,
    /// The parameter range (sampled anew at every step: time-varying).
    param: (f64, f64),
    /// Whether the state is unsafe.
    unsafe_at: fn(&[f64]) -> bool,
    /// Whether full braking at the worst parameter keeps the state safe (necessary for being in
    /// any sound invariant set).
    viable: fn(&[f64]) -> bool,
}

fn cart_step(s: &[f64], b: f64, mu: f64) -> Vec<f64> {
    vec![s[0] + 0.1 * s[1], (s[1] - 0.1 * 2.0 * mu * b).max(0.0)]
}

fn cart_viable(s: &[f64]) -> bool {
    let mut s = s.to_vec();
    while s[1] > 0.0 {
        if s[0] > 9.5 {
            return false;
        }
        s = cart_step(&s, 3.0, 0.2);
    }
    s[0] <= 9.5
}

fn integrator_step(s: &[f64], a: f64, g: f64) -> Vec<f64> {
    vec![s[0] + 0.1 * s[1], s[1] + 0.1 * g * a]
}

fn integrator_viable(s: &[f64]) -> bool {
    let mut s = s.to_vec();
    let dir = if s[1] > 0.0 { -1.0 } else { 1.0 };
    while s[1] * -dir > 0.0 {
        if s[0].abs() > 0.9 {
            return false;
        }
        s = integrator_step(&s, dir, 0.5);
    }
    s[0].abs() <= 0.9
}

fn ramp_step(s: &[f64], b: f64, mu: f64) -> Vec<f64> {
    vec![s[0] + 0.1 * s[1], (s[1] - 0.1 * (2.0 * mu * b - 9.81 * s[2])).max(0.0), s[2]]
}

fn ramp_viable(s: &[f64]) -> bool {
    let mut s = s.to_vec();
    for _ in 0..100_000 {
        if s[0] > 2.5 {
            return false;
        }
        if s[1] <= 0.0 {
            return true;
        }
        s = ramp_step(&s, 3.0, 0.2);
    }
    false
}

fn truths() -> Vec<Truth> {
    vec![
        Truth {
            spec: CART,
            cells: "32",
            lo: vec![0.0, 0.0],
            hi: vec![10.0, 5.0],
            step: cart_step,
            param: (0.2, 0.8),
            unsafe_at: |s| s[0] > 9.5,
            viable: cart_viable,
        },
        Truth {
            spec: "specs/double_integrator.safe",
            cells: "48",
            lo: vec![-1.0, -1.0],
            hi: vec![1.0, 1.0],
            step: integrator_step,
            param: (0.5, 1.0),
            unsafe_at: |s| s[0].abs() > 0.9,
            viable: integrator_viable,
        },
        Truth {
            spec: "specs/ramp_cart.safe",
            cells: "12",
            lo: vec![0.0, 0.0, 0.0],
            hi: vec![3.0, 1.0, 0.05],
            step: ramp_step,
            param: (0.2, 0.8),
            unsafe_at: |s| s[0] > 2.5,
            viable: ramp_viable,
        },
    ]
}

/// A small deterministic generator (xorshift), so the test needs no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn no_state_claimed_invariant_can_crash_and_rollouts_stay_in_the_set() {
    for t in truths() {
        let out = tmp(&format!("truth-{}", t.spec.replace('/', "_")));
        let (code, _, err) = safespec(&["compile", t.spec, "--invariant", "--cells", t.cells, "--out", &out]);
        assert_eq!(code, 0, "{}: {err}", t.spec);
        let (code, gate, err) = safespec(&["verify", t.spec, "--artifact", &out]);
        assert_eq!(code, 0, "{}: {gate}{err}", t.spec);
        let rt = Runtime::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let (mut claimed, mut steps) = (0usize, 0usize);
        for _ in 0..3000 {
            let s0: Vec<f64> = t.lo.iter().zip(&t.hi).map(|(l, h)| l + (h - l) * rng.next()).collect();
            let SafeSet::Intervals(iv) = rt.safe_actions(&s0).unwrap() else { panic!() };
            if iv.is_empty() {
                continue;
            }
            claimed += 1;
            assert!((t.viable)(&s0), "{}: {s0:?} is claimed invariant but cannot be kept safe", t.spec);
            // Closed loop: any listed action (ends favoured), any parameter of the box at every step.
            let mut s = s0;
            for _ in 0..40 {
                let SafeSet::Intervals(iv) = rt.safe_actions(&s).unwrap() else { panic!() };
                assert!(!iv.is_empty(), "{}: the rollout left the set at {s:?}", t.spec);
                let [lo, hi] = iv[(rng.next() * iv.len() as f64) as usize % iv.len()];
                let r = rng.next();
                let a = if r < 0.3 {
                    lo
                } else if r < 0.6 {
                    hi
                } else {
                    lo + (hi - lo) * rng.next()
                };
                s = (t.step)(&s, a, t.param.0 + (t.param.1 - t.param.0) * rng.next());
                assert!(!(t.unsafe_at)(&s), "{}: reached unsafe {s:?}", t.spec);
                steps += 1;
            }
        }
        assert!(claimed > 100, "{}: only {claimed} of 3000 states are in the set", t.spec);
        assert!(steps > 0);
    }
}

#[test]
fn an_empty_set_compiles_nothing() {
    // Egg curling with the weakest push 0.1: at p = 10 the double 0.1 · 10 rounds above 1, so
    // every push moves the egg a little and nothing is safe forever. Neither the default nor
    // `--invariant` falls back to the one-step table; `--one-step` ships it.
    let spec = tmp("egg-0.1.safe");
    let src = std::fs::read_to_string("specs/egg_curling.safe").unwrap().replace("real in [0.05, 100]", "real in [0.1, 100]");
    std::fs::write(&spec, src).unwrap();
    let out = tmp("egg.json");
    for flags in [&[][..], &["--invariant"][..]] {
        let mut args = vec!["compile", spec.as_str(), "--out", &out];
        args.extend_from_slice(flags);
        let (code, _, err) = safespec(&args);
        assert_eq!(code, 1, "{flags:?}: {err}");
        assert!(err.contains("no state is proven invariant") && err.contains("--one-step"), "{err}");
        assert!(!std::path::Path::new(&out).exists());
    }
    let (code, _, err) = safespec(&["compile", spec.as_str(), "--one-step", "--out", &out]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("sound one-step action table"), "{err}");
}

#[test]
fn invariant_and_classifier_are_refused_together() {
    let (code, _, err) = safespec(&["compile", CART, "--invariant", "--classifier", "no-such-model.json"]);
    assert_eq!(code, 2, "{err}");
}

/// `spec` with `policy` in place of its policy line and a `forever` property appended.
fn with_forever(spec: &str, policy: Option<(&str, &str)>, name: &str) -> String {
    let mut src = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(spec)).unwrap();
    if let Some((from, to)) = policy {
        assert!(src.contains(from), "{spec} has no `{from}`");
        src = src.replace(from, to);
    }
    if !src.contains("horizon inf") {
        src.push_str("\nverify {\n  forever: policy safe horizon inf\n}\n");
    }
    let path = tmp(name);
    std::fs::write(&path, src).unwrap();
    path
}

/// Compile `spec` (one-step table, the spec's policy) and gate it: (exit code, the JSON outcome
/// of the `horizon inf` property).
fn forever_outcome(spec: &str, name: &str) -> (i32, serde_json::Value) {
    let art = tmp(&format!("{name}.json"));
    // A coarse one-step table and held-out grid keep the other checks of the gate cheap.
    let (code, _, err) = safespec(&["compile", spec, "--cells", "8", "--one-step", "--out", &art]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = safespec(&["verify", spec, "--artifact", &art, "--no-falsify", "--heldout-grid", "3", "--format", "json"]);
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"));
    let o = doc["properties"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["note"].as_str().is_some_and(|n| n.contains("forever") || n.contains("unbounded")))
        .cloned();
    (code, o.unwrap_or_else(|| panic!("no horizon-inf outcome in {out}")))
}

#[test]
fn a_stabilising_policy_is_proven_safe_forever() {
    // Linear feedback on the double integrator: the closed loop's invariant set holds the start.
    let (code, o) = forever_outcome("specs/double_integrator.safe", "di-forever");
    assert_eq!(o["holds"], serde_json::Value::Bool(true), "{o}");
    assert_eq!(code, 0, "{o}");
}

#[test]
fn a_policy_that_drifts_into_the_wall_is_violated_with_a_replayed_rollout() {
    // On the ramp, braking in proportion to speed settles at a positive speed: it reaches the wall.
    let spec = with_forever("specs/ramp_cart.safe", None, "ramp.safe");
    let (code, o) = forever_outcome(&spec, "ramp-forever");
    assert_eq!(o["holds"], serde_json::Value::Bool(false), "{o}");
    assert_eq!(code, 1, "{o}");
    let ce = &o["counterexample"];
    assert_eq!(ce["replays"], serde_json::Value::Bool(true), "{o}");
    let last = ce["steps"].as_array().unwrap().last().unwrap();
    // The rollout ends at the step before the wall is passed; replay it here in plain f64.
    let (x, v) = (last["state"]["x"].as_f64().unwrap(), last["state"]["v"].as_f64().unwrap());
    let s = ce["steps"][0]["state"]["s"].as_f64().unwrap();
    let b = last["action"]["b"].as_f64().unwrap();
    let mu = ce["params"]["mu"].as_f64().unwrap();
    let next = ramp_step(&[x, v, s], b, mu);
    assert!(next[0] > 2.5 || x > 2.5, "the rollout does not reach the wall: {o}");
}

#[test]
fn a_policy_the_grid_cannot_prove_is_unknown_never_safe() {
    // Proportional braking stops the cart only in the limit: no grid element of speed [0, h]
    // is proven to stop, so the closed loop is not proven — and no crash exists either.
    let spec = with_forever(CART, None, "cart.safe");
    let (code, o) = forever_outcome(&spec, "cart-forever");
    assert!(o["holds"].is_null(), "{o}");
    assert_eq!(code, 1, "{o}");
}

#[test]
fn horizon_inf_is_refused_in_a_discrete_spec() {
    let spec = with_forever("specs/cliff_grid.safe", None, "cliff.safe");
    let (code, _, err) = safespec(&["check", &spec]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("E0410") && err.contains("horizon inf"), "{err}");
}

#[test]
fn a_huge_cell_count_is_refused_and_the_default_lowered_at_once() {
    // `--cells` at u32::MAX must not walk down one count at a time: a given count whose refined
    // grid does not fit `--max-cells` is refused at once (as for the one-step table), and the
    // default grid is the largest whose refined cells fit.
    let out = tmp("huge.json");
    let (code, _, err) = safespec(&["compile", CART, "--invariant", "--cells", "4294967295", "--max-cells", "4096", "--out", &out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0530") && err.contains("--cells 4294967295") && err.contains("4096"), "{err}");
    assert!(!std::path::Path::new(&out).exists());
    let (code, _, err) = safespec(&["compile", CART, "--max-cells", "4096", "--out", &out]);
    assert_eq!(code, 0, "{err}");
    let art = Artifact::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let Safety::Invariant(t) = &art.safety else { panic!() };
    assert_eq!(t.cells_per_axis, vec![64, 64], "32 coarse cells per axis, refined once: 64² = 4096 cells");
}
