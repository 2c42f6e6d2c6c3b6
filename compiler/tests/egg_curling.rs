//! The reference case: egg curling's max safe push with and without observations.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::actions::{safe_actions, ActionSettings};
use safespec_compiler::ensemble::{model_bounds, Ensemble};
use safespec_compiler::expr::Interval;
use safespec_compiler::observe::{generate, prune};
use safespec_lang::model::{Model, Verdict};

fn model() -> Model {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/egg_curling.safe")).unwrap();
    safespec_lang::check_source(&src).model.unwrap()
}

fn max_safe(m: &Model, sim: &AnalyticSim, bounds: Vec<Interval>) -> f64 {
    let ens = Ensemble::new(sim, m, bounds).unwrap();
    let set = safe_actions(&ens, &[1.0], &[Interval::new(0.1, 100.0)], ActionSettings::default()).unwrap();
    set.max_safe().unwrap()
}

#[test]
fn max_safe_push_without_observations_is_e_over_10() {
    let m = model();
    let sim = AnalyticSim::new(&m).unwrap();
    let v = max_safe(&m, &sim, model_bounds(&m));
    let e10 = std::f64::consts::E / 10.0;
    assert!(v <= e10 && v > e10 * 0.999_999, "{v}");
    let mut sound = m.clone();
    sound.ensemble.verdict = Verdict::Sound;
    let v = max_safe(&sound, &sim, model_bounds(&sound));
    assert!(v <= e10 && v > e10 * 0.999_999, "{v}");
}

#[test]
fn observations_approach_e_over_2_from_below() {
    let m = model();
    let sim = AnalyticSim::new(&m).unwrap();
    let e2 = std::f64::consts::E / 2.0;
    let mut last = 0.0;
    for n in [1usize, 3, 10, 30, 100] {
        let obs = generate::generate(&sim, &m, n, 7, 0.01).unwrap();
        let pruned = prune(&sim, &m, &model_bounds(&m), &obs).unwrap();
        assert!(pruned.bounds[0].contains(2.0));
        let v = max_safe(&m, &sim, pruned.bounds.clone());
        assert!(v <= e2, "{n}: {v}");
        assert!(v >= last - 1e-6, "{v} < {last}");
        last = v;
        eprintln!("{n} observations: box {:?}, max safe {v}", pruned.bounds);
    }
    assert!(last > e2 * 0.98, "{last}");
}
