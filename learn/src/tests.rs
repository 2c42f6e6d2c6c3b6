//! Trainer tests: training FN = 0 always (property test), serialisation round trip, degenerate
//! inputs, and held-out FN = 0 on a smooth boundary with the calibrated threshold.

use super::*;
use proptest::prelude::*;

fn smooth(n: usize, seed: u64) -> Labelled {
    let mut rng = SplitMix64::unmixed(seed);
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    let mut d = Labelled { features: vec!["x".into(), "y".into()], ..Labelled::default() };
    for _ in 0..n {
        let (x, y) = (u(), u());
        d.x.push(vec![x, y]);
        d.unsafe_.push(y > 0.5 * (3.0 * x).sin());
    }
    d
}

fn all_unsafe_flagged(model: &Svm, data: &Labelled) -> bool {
    data.x.iter().zip(&data.unsafe_).all(|(x, u)| !*u || !model.is_safe(x))
}

fn points(n: std::ops::Range<usize>) -> impl Strategy<Value = Vec<(f64, f64, bool)>> {
    prop::collection::vec((-5.0f64..5.0, -5.0f64..5.0, any::<bool>()), n)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    /// Random labels: non-separable data; every unsafe point must still be flagged.
    #[test]
    fn training_fn_is_zero_on_random_labels(pts in points(4..60), rbf in any::<bool>(), cal in 0.0f64..0.5, seed in 0u64..1000) {
        let mut d = Labelled { features: vec!["a".into(), "b".into()], ..Labelled::default() };
        for (a, b, u) in &pts {
            d.x.push(vec![*a, *b]);
            d.unsafe_.push(*u);
        }
        let cfg = TrainConfig { kernel: if rbf { KernelChoice::Rbf(None) } else { KernelChoice::Linear }, calibration: cal, seed, ..TrainConfig::default() };
        match train(&d, &cfg) {
            Ok(t) => {
                prop_assert!(all_unsafe_flagged(&t.model, &d));
                prop_assert_eq!(t.report.train_fn, 0);
            }
            Err(LearnError::OneClass { .. } | LearnError::Conflict { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    /// Separable data (a random circle or half-plane) with a random cost ratio.
    #[test]
    fn training_fn_is_zero_on_separable_data(pts in points(6..80), cx in -2.0f64..2.0, r in 0.5f64..4.0, half in any::<bool>(), cu in 0.1f64..1000.0, rbf in any::<bool>()) {
        let mut d = Labelled { features: vec!["a".into(), "b".into()], ..Labelled::default() };
        for (a, b, _) in &pts {
            d.x.push(vec![*a, *b]);
            let u = if half { *a > cx } else { (a - cx).hypot(*b) > r };
            d.unsafe_.push(u);
        }
        let cfg = TrainConfig { kernel: if rbf { KernelChoice::Rbf(Some(2.0)) } else { KernelChoice::Linear }, c_unsafe: cu, ..TrainConfig::default() };
        if let Ok(t) = train(&d, &cfg) {
            prop_assert!(all_unsafe_flagged(&t.model, &d));
        }
    }
}

#[test]
fn round_trip_gives_identical_decisions() {
    let d = smooth(300, 7);
    for kernel in [KernelChoice::Rbf(None), KernelChoice::Linear] {
        let t = train(&d, &TrainConfig { kernel, ..TrainConfig::default() }).unwrap();
        let back = Svm::from_json(&t.model.to_json()).unwrap();
        let probe = smooth(2000, 8);
        for x in &probe.x {
            assert_eq!(t.model.decision(x).to_bits(), back.decision(x).to_bits());
            assert_eq!(t.model.is_safe(x), back.is_safe(x));
        }
        assert_eq!(back.to_json(), t.model.to_json());
    }
}

#[test]
fn same_seed_same_model() {
    let d = smooth(400, 3);
    let cfg = TrainConfig { seed: 11, ..TrainConfig::default() };
    let (a, b) = (train(&d, &cfg).unwrap().model, train(&d, &cfg).unwrap().model);
    // No timing in the file: the same data and seed give the same bytes.
    assert_eq!(a.to_json(), b.to_json());
}

#[test]
fn heldout_fn_is_zero_on_a_smooth_boundary() {
    for seed in 0..3 {
        let d = smooth(1500, 100 + seed);
        let cfg = TrainConfig { c_unsafe: 500.0, c_safe: 10.0, seed, ..TrainConfig::default() };
        let t = train(&d, &cfg).unwrap();
        let ev = evaluate(&t.model, &smooth(20_000, 900 + seed)).unwrap();
        assert_eq!(ev.fn_, 0, "seed {seed}: {ev:?}");
        assert!(ev.precision.unwrap() > 0.75, "seed {seed}: {ev:?}");
        assert!(ev.fn_rate_bound_95.unwrap() < 1e-3);
        let cal = &t.model.file().calibration;
        assert!(cal.n_calibration_unsafe > 100 && cal.fn_rate_bound_95.unwrap() < 0.03);
    }
}

#[test]
fn degenerate_inputs_are_typed_errors() {
    let cfg = TrainConfig::default();
    let empty = Labelled { features: vec!["a".into()], ..Labelled::default() };
    assert_eq!(train(&empty, &cfg).unwrap_err(), LearnError::Empty);
    let mut one = smooth(10, 1);
    one.unsafe_.iter_mut().for_each(|u| *u = false);
    assert!(matches!(train(&one, &cfg), Err(LearnError::OneClass { label: "safe", n: 10 })));
    one.unsafe_.iter_mut().for_each(|u| *u = true);
    assert!(matches!(train(&one, &cfg), Err(LearnError::OneClass { label: "unsafe", .. })));
    let mut nan = smooth(10, 1);
    nan.x[4][1] = f64::NAN;
    assert!(matches!(train(&nan, &cfg), Err(LearnError::NonFinite { row: 4, .. })));
    nan.x[4][1] = f64::INFINITY;
    assert!(matches!(train(&nan, &cfg), Err(LearnError::NonFinite { row: 4, .. })));
    let mut dup = smooth(10, 1);
    dup.x[7] = dup.x[2].clone();
    dup.unsafe_[7] = !dup.unsafe_[2];
    assert_eq!(train(&dup, &cfg).unwrap_err(), LearnError::Conflict { first: 2, second: 7 });
    dup.unsafe_[7] = dup.unsafe_[2];
    let both = smooth(10, 1);
    if both.n_unsafe() > 0 && both.n_unsafe() < 10 {
        assert!(train(&dup, &cfg).is_ok(), "a consistent duplicate is fine");
    }
    let mut ragged = smooth(10, 1);
    ragged.x[3].push(1.0);
    assert!(matches!(train(&ragged, &cfg), Err(LearnError::Dimension { row: 3, expected: 2, got: 3 })));
    let d = smooth(50, 2);
    for bad in [
        TrainConfig { c_unsafe: -1.0, ..TrainConfig::default() },
        TrainConfig { c_safe: f64::NAN, ..TrainConfig::default() },
        TrainConfig { calibration: 0.95, ..TrainConfig::default() },
        TrainConfig { kernel: KernelChoice::Rbf(Some(0.0)), ..TrainConfig::default() },
    ] {
        assert!(matches!(train(&d, &bad), Err(LearnError::Setting(_))), "{bad:?}");
    }
}

#[test]
fn csv_parsing_and_located_errors() {
    let d = Labelled::from_csv("# comment\nx,y,label\n1,2,safe\n\n3,4.5,unsafe\n").unwrap();
    assert_eq!(d.features, ["x", "y"]);
    assert_eq!(d.unsafe_, [false, true]);
    assert_eq!(d.lines, [3, 5]);
    assert_eq!(Labelled::from_csv(&d.to_csv()).unwrap().x, d.x);
    let err = |s: &str| match Labelled::from_csv(s) {
        Err(LearnError::Csv { line, message }) => (line, message),
        other => panic!("{other:?}"),
    };
    assert_eq!(err("x,y,label\n1,2,safe\n1,nan,safe\n").0, 3);
    assert_eq!(err("x,y,label\n1,2,maybe\n").0, 2);
    assert_eq!(err("x,y,label\n1,2\n").0, 2);
    assert_eq!(err("x,y,label\n1,abc,safe\n").0, 2);
    assert_eq!(err("x,y\n").0, 1);
    assert_eq!(err("").0, 1);
}

#[test]
fn evaluation_counts_and_feature_check() {
    let d = smooth(400, 5);
    let t = train(&d, &TrainConfig::default()).unwrap();
    let ev = evaluate(&t.model, &d).unwrap();
    assert_eq!(ev.fn_, 0);
    assert_eq!(ev.tp + ev.fn_, d.n_unsafe());
    assert_eq!(ev.tp + ev.tn + ev.fp + ev.fn_, d.len());
    let mut renamed = d.clone();
    renamed.features[0] = "z".into();
    assert!(matches!(evaluate(&t.model, &renamed), Err(LearnError::Setting(_))));
}

#[test]
fn spec_scaling_is_used() {
    let d = smooth(200, 9);
    let cfg = TrainConfig { scaling: Some((vec![0.0, 0.0], vec![1.0, 1.0])), ..TrainConfig::default() };
    let t = train(&d, &cfg).unwrap();
    assert_eq!(t.model.file().scaling.source, "spec");
    assert!(all_unsafe_flagged(&t.model, &d));
}
