//! The runtime answers exactly what the compiler computed, on 10^5 random queries each:
//! - action table: `Runtime::is_safe` equals membership in the compiler's proven intervals for
//!   the cell it was proven over, and is never "safe" where a plausible instance is unsafe;
//! - classifier: `Runtime::is_safe` equals the trained model's own decision.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec::compiler::analytic::AnalyticSim;
use safespec::compiler::artifact::{action_table, cell_box, variables, TableSettings};
use safespec::compiler::ensemble::actions::proven_safe_intervals_over;
use safespec::compiler::ensemble::{model_bounds, Ensemble};
use safespec::compiler::expr::Interval;
use safespec::compiler::sim::Simulator;
use safespec::learn::data::Labelled;
use safespec::learn::{train, TrainConfig};
use safespec::runtime::artifact::{Artifact, Policy, Provenance, Range, Safety, SpecRef};
use safespec::runtime::query::Runtime;

const QUERIES: usize = 100_000;

/// SplitMix64, so the test needs no RNG crate and is deterministic.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn egg_curling() -> safespec::lang::model::Model {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/egg_curling.safe")).unwrap();
    safespec::lang::check_source(&src).model.unwrap()
}

fn artifact(model: &safespec::lang::model::Model, safety: Safety) -> Runtime {
    let mut a = Artifact {
        format: String::new(),
        schema_version: 0,
        spec: SpecRef { name: model.name.clone(), kind: "continuous".into(), canonical_sha256: String::new() },
        variables: variables(model),
        plausible: vec![Range { name: "p".into(), lo: 0.5, hi: 10.0 }],
        safety,
        policy: Some(Policy { theta_names: vec!["th0".into(), "th1".into()], theta: vec![-2.0, 0.0] }),
        provenance: Provenance { tool: "test".into(), seed: 0, data: Vec::new() },
        content_sha256: String::new(),
    };
    let text = a.seal().unwrap();
    Runtime::from_json(&text).unwrap()
}

#[test]
fn table_runtime_equals_the_compilers_cells_and_is_sound() {
    let model = egg_curling();
    let sim = AnalyticSim::new(&model).unwrap();
    let ens = Ensemble::new(&sim, &model, model_bounds(&model)).unwrap();
    let vars = variables(&model);
    let settings = TableSettings { cells: 64, ..TableSettings::default() };
    let table = action_table(&ens, &vars, &settings).unwrap();
    let isim = sim.interval().unwrap();
    let boxes: Vec<Vec<Interval>> = (0..64).map(|k| cell_box(&vars, 64, k)).collect();
    // The compiler's answer for each cell, recomputed independently of the table.
    let proven: Vec<Vec<Interval>> = boxes
        .iter()
        .map(|b| proven_safe_intervals_over(isim, b, Interval::new(vars.actions[0].lo, vars.actions[0].hi), &ens.bounds, settings.actions))
        .collect();
    let rt = artifact(&model, Safety::Table(table));
    let mut rng = Rng(7);
    let (mut safe, mut unsafe_) = (0, 0);
    for _ in 0..QUERIES {
        let x = 2.0 * rng.next();
        // Half the actions near the boundary u = e^x / 10, where answers are delicate.
        let u = if rng.next() < 0.5 { 0.1 + 99.9 * rng.next() } else { (x.exp() / 10.0) * (0.9 + 0.2 * rng.next()) };
        let got = rt.is_safe(&[x], &[u]).unwrap();
        // Every cell holding x was proven over its closed box: the runtime uses one of them.
        let holders: Vec<usize> = (0..64).filter(|k| boxes[*k][0].lo <= x && x <= boxes[*k][0].hi).collect();
        assert!(!holders.is_empty());
        let want: Vec<bool> = holders.iter().map(|k| proven[*k].iter().any(|i| i.lo <= u && u <= i.hi)).collect();
        assert!(want.contains(&got), "x={x} u={u}: runtime {got}, compiler cells {want:?}");
        if got {
            safe += 1;
            // Sound: every plausible instance (and the box's extremes) keeps the egg on the table.
            for p in ens.instances.iter().chain([&vec![0.5], &vec![10.0]]) {
                assert!(sim.step(&[x], &[u], p).unwrap().is_safe(), "runtime says safe at x={x} u={u} but p={p:?} falls");
            }
        } else {
            unsafe_ += 1;
        }
    }
    assert!(safe > 1000 && unsafe_ > 1000, "both answers are exercised: {safe} safe, {unsafe_} unsafe");
}

#[test]
fn classifier_runtime_equals_the_trained_model() {
    let model = egg_curling();
    let sim = AnalyticSim::new(&model).unwrap();
    // Labelled by the true parameter p = 2.
    let mut rng = Rng(11);
    let mut data = Labelled { features: vec!["x".into(), "u".into()], ..Labelled::default() };
    for _ in 0..600 {
        let x = 2.0 * rng.next();
        let u = 0.1 + 3.0 * rng.next();
        data.unsafe_.push(!sim.step(&[x], &[u], &[2.0]).unwrap().is_safe());
        data.x.push(vec![x, u]);
    }
    let trained = train(&data, &TrainConfig::default()).unwrap();
    let rt = artifact(&model, Safety::Classifier { model: Box::new(trained.model.file().clone()) });
    let mut rng = Rng(13);
    let mut safe = 0;
    for _ in 0..QUERIES {
        let (x, u) = (2.0 * rng.next(), 0.1 + 3.0 * rng.next());
        let want = trained.model.is_safe(&[x, u]);
        assert_eq!(rt.is_safe(&[x], &[u]).unwrap(), want, "x={x} u={u}");
        safe += usize::from(want);
    }
    assert!(safe > 1000 && safe < QUERIES - 1000, "{safe} safe answers");
}
