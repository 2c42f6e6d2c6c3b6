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

/// The cart's exact dynamics, in plain `f64`, independent of the interval code.
fn step(x: f64, v: f64, b: f64, mu: f64) -> (f64, f64) {
    (x + 0.1 * v, (v - 0.1 * 2.0 * mu * b).max(0.0))
}

/// Whether the cart stops before the wall from `(x, v)` when it brakes fully at the worst
/// friction (the exact discrete-time stopping condition, with a margin for rounding).
fn can_stop(mut x: f64, mut v: f64) -> bool {
    while v > 0.0 {
        if x > 9.5 {
            return false;
        }
        (x, v) = step(x, v, 3.0, 0.2);
    }
    x <= 9.5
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
    let (path, art) = cart("truth");
    let rt = Runtime::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut claimed, mut steps) = (0usize, 0usize);
    for _ in 0..4000 {
        let (x, v) = (10.0 * rng.next(), 5.0 * rng.next());
        let SafeSet::Intervals(iv) = rt.safe_actions(&[x, v]).unwrap() else { panic!() };
        if iv.is_empty() {
            continue;
        }
        claimed += 1;
        assert!(can_stop(x, v), "({x}, {v}) is claimed invariant but cannot stop before the wall");
        // Closed loop: any listed brake, any friction in the box at every step.
        let (mut x, mut v) = (x, v);
        for _ in 0..60 {
            let SafeSet::Intervals(iv) = rt.safe_actions(&[x, v]).unwrap() else { panic!() };
            assert!(!iv.is_empty(), "the rollout left the set at ({x}, {v})");
            let [lo, hi] = iv[(rng.next() * iv.len() as f64) as usize % iv.len()];
            let b = if rng.next() < 0.3 {
                lo
            } else if rng.next() < 0.5 {
                hi
            } else {
                lo + (hi - lo) * rng.next()
            };
            (x, v) = step(x, v, b, 0.2 + 0.6 * rng.next());
            assert!(x <= 9.5, "crashed at ({x}, {v})");
            steps += 1;
        }
    }
    assert!(claimed > 300, "only {claimed} of 4000 states are in the set");
    assert!(steps > 0);
    assert_eq!(art.spec.name, "braking_cart");
}

#[test]
fn an_empty_set_compiles_nothing() {
    // Egg curling: every push moves the egg a little, so nothing is safe forever.
    let out = tmp("egg.json");
    let (code, _, err) = safespec(&["compile", "specs/egg_curling.safe", "--invariant", "--out", &out]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("no state is proven invariant"), "{err}");
    assert!(!std::path::Path::new(&out).exists());
}

#[test]
fn invariant_and_classifier_are_refused_together() {
    let (code, _, err) = safespec(&["compile", CART, "--invariant", "--classifier", "no-such-model.json"]);
    assert_eq!(code, 2, "{err}");
}
