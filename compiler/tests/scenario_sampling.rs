//! Scenario instances: N i.i.d. uniform draws from the box, deterministic for a seed.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_compiler::ensemble::sampling::{model_instances, scenario_instances};
use safespec_compiler::expr::Interval;

#[test]
fn draws_are_seeded_inside_the_box_and_uniform() {
    let b = vec![Interval::new(1.0, 3.0), Interval::new(-0.5, 0.5), Interval::new(2.0, 2.0)];
    let a = scenario_instances(4000, &b, 7).unwrap();
    assert_eq!(a, scenario_instances(4000, &b, 7).unwrap(), "same seed, same draws");
    assert_ne!(a, scenario_instances(4000, &b, 8).unwrap(), "another seed, other draws");
    assert_eq!(a.len(), 4000);
    for p in &a {
        assert!((1.0..=3.0).contains(&p[0]) && (-0.5..=0.5).contains(&p[1]) && p[2] == 2.0, "{p:?}");
    }
    // Uniform: each coordinate's mean near the midpoint and each quarter of the range near 1/4
    // of the draws (4000 draws: the standard error of a quarter's share is about 0.007).
    for (k, iv) in b.iter().take(2).enumerate() {
        let mean = a.iter().map(|p| p[k]).sum::<f64>() / 4000.0;
        assert!((mean - iv.mid()).abs() < 0.05 * (iv.hi - iv.lo), "axis {k}: mean {mean}");
        for q in 0..4 {
            let lo = iv.lo + (iv.hi - iv.lo) * f64::from(q) / 4.0;
            let share = a.iter().filter(|p| p[k] >= lo && p[k] < lo + (iv.hi - iv.lo) / 4.0).count() as f64 / 4000.0;
            assert!((share - 0.25).abs() < 0.04, "axis {k} quarter {q}: {share}");
        }
    }
    // The two axes are drawn independently: their correlation is near 0.
    let (m0, m1) = (2.0, 0.0);
    let cov = a.iter().map(|p| (p[0] - m0) * (p[1] - m1)).sum::<f64>() / 4000.0;
    assert!(cov.abs() < 0.02, "covariance {cov}");
}

#[test]
fn the_model_ensemble_uses_the_scenario_count() {
    let src = "spec s\nstate x: real in [0, 2]\naction u: real in [0.1, 1]\nparam k: real in [0.5, 2]\nparam j: real in [0, 1]\n\
dynamics { x' = x - k * u * j }\nunsafe x < 0\nensemble { k: grid 5; verdict scenario eps 0.2 confidence 0.9; seed 11 }\n";
    let m = safespec_lang::check_source(src).model.unwrap();
    let b = vec![Interval::new(0.5, 2.0), Interval::new(0.0, 1.0)];
    let inst = model_instances(&m.ensemble, &b).unwrap();
    assert_eq!(inst.len(), 12);
    assert_eq!(inst, scenario_instances(12, &b, 11).unwrap());
    let mut plain = m.ensemble.clone();
    plain.scenario = None;
    assert_eq!(model_instances(&plain, &b).unwrap().len(), 5 * 16, "without the certificate the per-parameter grid");
}
