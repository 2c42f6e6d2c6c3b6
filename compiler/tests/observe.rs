//! Observation files (located errors) and parameter pruning (monotone, never loses the true
//! value, names the contradicting observation).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use proptest::prelude::*;
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::model_bounds;
use safespec_compiler::observe::prune::{narrow, PruneLimits};
use safespec_compiler::observe::{generate, parse_observations, prune, PruneError, PruneMethod};
use safespec_compiler::sim::{Outcome, SimError, Simulator};
use safespec_lang::model::Model;

fn model(dynamics: &str, params: &str, sampling: &str) -> Model {
    let src = format!(
        "spec t\nstate x: real in [0, 2] init 1\naction u: real in [0.1, 100]\n{params}\n\
         dynamics {{\n  x' = {dynamics}\n}}\nunsafe fallen: x < 0\nreward x'\n\
         ensemble {{\n  {sampling}\n  verdict all\n  observation_noise 0.01\n  seed 1\n}}\n"
    );
    let c = safespec_lang::check_source(&src);
    c.model.unwrap_or_else(|| panic!("{src}\n{:?}", c.diagnostics))
}

fn egg(true_p: f64) -> Model {
    model("x - max(0, ln(p * u))", &format!("param p: real in [0.5, 10] true {true_p}"), "p: grid 64")
}

fn names() -> (Vec<String>, Vec<String>) {
    (vec!["x".into()], vec!["u".into()])
}

fn parse_err(text: &str, file: &str) -> String {
    let (s, a) = names();
    parse_observations(text, file, &s, &a).unwrap_err().to_string()
}

#[test]
fn csv_and_json_parse() {
    let (s, a) = names();
    let obs = parse_observations("# comment\nx,u,x_next\n1,0.5,1\n\n0.5, 2, -0.2\n", "o.csv", &s, &a).unwrap();
    assert_eq!(obs.len(), 2);
    assert_eq!((obs[1].state[0], obs[1].action[0], obs[1].next[0], obs[1].line), (0.5, 2.0, -0.2, 5));
    // Columns in any order.
    let obs = parse_observations("u,x_next,x\n0.5,1,1\n", "o.csv", &s, &a).unwrap();
    assert_eq!((obs[0].state[0], obs[0].action[0], obs[0].next[0]), (1.0, 0.5, 1.0));
    let json = "[\n  {\"x\": 1, \"u\": 0.5, \"x_next\": 1},\n  {\"x\": 0.5, \"u\": 2, \"x_next\": -0.2}\n]";
    let obs = parse_observations(json, "o.json", &s, &a).unwrap();
    assert_eq!(obs.len(), 2);
    assert_eq!(obs[1].line, 3);
    let wrapped = format!("{{\"observations\": {json}}}");
    assert_eq!(parse_observations(&wrapped, "o.json", &s, &a).unwrap().len(), 2);
}

#[test]
fn bad_files_get_located_errors() {
    assert!(parse_err("x,u,x_next\n1,0.5,1\n1,abc,1\n", "o.csv").starts_with("o.csv:3: column `u`: `abc` is not a number"));
    assert!(parse_err("x,u,x_next\n1,NaN,1\n", "o.csv").starts_with("o.csv:2: column `u`"));
    assert!(parse_err("x,u,x_next\n1,inf,1\n", "o.csv").contains("not a finite number"));
    assert!(parse_err("x,u\n1,0.5\n", "o.csv").starts_with("o.csv:1: missing column `x_next`"));
    assert!(parse_err("x,u,y,x_next\n", "o.csv").starts_with("o.csv:1: unknown column `y`"));
    assert!(parse_err("x,u,x_next\n1,2\n", "o.csv").starts_with("o.csv:2: expected 3 fields, found 2"));
    assert!(parse_err("", "o.csv").starts_with("o.csv:1: empty observation file"));
    assert!(parse_err("[\n {\"x\": 1, \"u\": 0.5, \"x_next\": 1},\n {\"x\": 1, \"u\": \"a\", \"x_next\": 1}\n]", "o.json")
        .starts_with("o.json:3: `u`"));
    assert!(parse_err("[\n {\"x\": 1, \"u\": 0.5}\n]", "o.json").starts_with("o.json:2: missing value for `x_next`"));
    assert!(parse_err("[\n {\"x\": 1,\n", "o.json").starts_with("o.json:3: invalid JSON"));
}

#[test]
fn contradicting_observation_is_named() {
    let m = egg(2.0);
    let sim = AnalyticSim::new(&m).unwrap();
    let (s, a) = names();
    // x' = 1 - ln(p * 5) would need p = e^(1 - 1.9) / 5 < 0.5 for x' = 0.1, and p ≈ 2 for the first.
    let obs = parse_observations("x,u,x_next\n1,1,0.3068528194400547\n1,5,1.5\n", "o.csv", &s, &a).unwrap();
    let e = prune(&sim, &m, &model_bounds(&m), &obs).unwrap_err();
    assert!(matches!(e, PruneError::Contradiction { index: 2, line: 3, .. }), "{e}");
    assert!(e.to_string().contains("x=1, u=5 -> x_next=1.5"), "{e}");
}

/// The same dynamics without the interval view, to exercise instance pruning.
struct PointOnly(AnalyticSim);

impl Simulator for PointOnly {
    fn state_names(&self) -> &[String] {
        self.0.state_names()
    }
    fn action_names(&self) -> &[String] {
        self.0.action_names()
    }
    fn param_names(&self) -> &[String] {
        self.0.param_names()
    }
    fn step(&self, s: &[f64], a: &[f64], p: &[f64]) -> Result<Outcome, SimError> {
        self.0.step(s, a, p)
    }
}

#[test]
fn instance_pruning_without_intervals() {
    // A 20-point grid over [0.5, 10] contains p = 2 (spacing 0.5).
    let m = model("x - max(0, ln(p * u))", "param p: real in [0.5, 10] true 2", "p: grid 20");
    let sim = PointOnly(AnalyticSim::new(&m).unwrap());
    let obs = generate::generate(&sim, &m, 20, 4, 0.01).unwrap();
    let p = prune(&sim, &m, &model_bounds(&m), &obs).unwrap();
    assert_eq!(p.method, PruneMethod::Instances);
    assert_eq!(p.instances.len(), 1);
    assert!((p.instances[0][0] - 2.0).abs() < 1e-12, "{:?}", p.instances);
}

#[test]
fn generator_is_deterministic_and_csv_round_trips() {
    let m = egg(2.0);
    let sim = AnalyticSim::new(&m).unwrap();
    let a = generate::generate(&sim, &m, 10, 11, 0.01).unwrap();
    let b = generate::generate(&sim, &m, 10, 11, 0.01).unwrap();
    assert_eq!(a, b);
    let csv = generate::to_csv(&sim, &a);
    assert!(csv.starts_with("x,u,x_next\n"));
    assert_eq!(generate::to_csv(&sim, &b), csv);
    let (s, n) = names();
    let back = parse_observations(&csv, "g.csv", &s, &n).unwrap();
    for (x, y) in a.iter().zip(&back) {
        assert_eq!((&x.state, &x.action, &x.next), (&y.state, &y.action, &y.next));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn pruning_is_monotone_and_keeps_the_true_value(p_true in 0.6..9.5f64, sigma in 0.0..0.01f64, seed in 0..1000u64) {
        let m = egg(p_true);
        let sim = AnalyticSim::new(&m).unwrap();
        let obs = generate::generate(&sim, &m, 12, seed, sigma).unwrap();
        let mut b = model_bounds(&m);
        for o in &obs {
            let nb = narrow(&sim, o, &b, 0.01, PruneLimits::default()).unwrap();
            prop_assert!(b[0].encloses(&nb[0]), "{:?} grew to {:?}", b, nb);
            prop_assert!(nb[0].contains(p_true), "lost {} in {:?}", p_true, nb);
            b = nb;
        }
        let all = prune(&sim, &m, &model_bounds(&m), &obs).unwrap();
        prop_assert_eq!(&all.bounds, &b);
        prop_assert!(all.instances.iter().all(|i| b[0].contains(i[0])));
    }

    #[test]
    fn two_parameter_boxes_keep_the_true_values(a in 0.2..1.8f64, c in -0.5..0.5f64, seed in 0..1000u64) {
        let m = model(
            "x - a * ln(u) + c * x",
            &format!("param a: real in [0.1, 2] true {a}\nparam c: real in [-1, 1] true {c}"),
            "a: grid 4\n  c: latin 4",
        );
        let sim = AnalyticSim::new(&m).unwrap();
        let obs = generate::generate(&sim, &m, 6, seed, 0.01).unwrap();
        let mut prev = model_bounds(&m);
        for o in &obs {
            let b = narrow(&sim, o, &prev, 0.01, PruneLimits::default()).unwrap();
            prop_assert!(b[0].contains(a) && b[1].contains(c), "{:?}", b);
            prop_assert!(prev.iter().zip(&b).all(|(o, n)| o.encloses(n)));
            prev = b;
        }
    }
}
