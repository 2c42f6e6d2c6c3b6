//! The f32 pre-filter of RBF queries (`Svm::is_safe_fast`, `Svm::prefilter`) gives exactly the
//! f64 answer (`Svm::is_safe`): random models and queries, queries placed right at the
//! threshold (threshold = their f64 decision value, and one ulp above it), and queries nudged
//! from there by tiny steps.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use proptest::prelude::*;
use safespec_runtime::svm::{Calibration, Kernel, Scaling, Svm, SvmFile, Training};

#[derive(Debug, Clone)]
struct Parts {
    gamma: f64,
    centres: Vec<Vec<f64>>,
    coef: Vec<f64>,
    offset: Vec<f64>,
    scale: Vec<f64>,
    bias: f64,
}

fn build(p: &Parts, threshold: f64) -> Svm {
    let d = p.offset.len();
    Svm::from_parts(SvmFile {
        format: String::new(),
        version: 0,
        features: (0..d).map(|k| format!("f{k}")).collect(),
        scaling: Scaling { offset: p.offset.clone(), scale: p.scale.clone(), source: "data".into() },
        kernel: Kernel::Rbf { gamma: p.gamma },
        centres: p.centres.clone(),
        coef: p.coef.clone(),
        bias: p.bias,
        threshold,
        calibration: Calibration {
            n_train_unsafe: 1,
            n_train_safe: 1,
            n_calibration_unsafe: 0,
            n_calibration_safe: 0,
            min_unsafe_train: 0.0,
            min_unsafe_calibration: None,
            margin: 0.0,
            fn_rate_bound_95: None,
        },
        training: Training { solver: "test".into(), c_unsafe: 1.0, c_safe: 1.0, seed: 0, n_support: p.coef.len() },
        checksum: String::new(),
    })
    .unwrap()
}

fn parts() -> impl Strategy<Value = Parts> {
    (1usize..5, 1usize..140).prop_flat_map(|(d, n)| {
        (
            prop_oneof![0.01f64..1.0, 1.0f64..30.0],
            prop::collection::vec(prop::collection::vec(-3.0f64..3.0, d), n),
            prop::collection::vec(prop_oneof![-50.0f64..50.0, -1e-3f64..1e-3], n),
            prop::collection::vec(prop_oneof![-5.0f64..5.0, -1e4f64..1e4], d),
            prop::collection::vec(prop_oneof![0.1f64..3.0, 10.0f64..1e3], d),
            -5.0f64..5.0,
        )
            .prop_map(|(gamma, centres, coef, offset, scale, bias)| Parts { gamma, centres, coef, offset, scale, bias })
    })
}

/// A query in raw units near the model's centres (standardised coordinates in [−4, 4]).
fn query(p: &Parts, t: &[f64]) -> Vec<f64> {
    p.offset.iter().zip(&p.scale).zip(t.iter().cycle()).map(|((o, s), t)| o + s * t).collect()
}

fn agree(m: &Svm, x: &[f64]) -> Result<(), TestCaseError> {
    let want = m.is_safe(x);
    prop_assert_eq!(m.is_safe_fast(x), want, "decision {} threshold {}", m.decision(x), m.threshold());
    if let Some(p) = m.prefilter(x) {
        prop_assert_eq!(p, want);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn fast_path_equals_f64(p in parts(), t in prop::collection::vec(-4.0f64..4.0, 8), thr in -20.0f64..20.0,
                            others in prop::collection::vec(prop::collection::vec(-4.0f64..4.0, 4), 1..16)) {
        let x0 = query(&p, &t);
        let m0 = build(&p, thr);
        agree(&m0, &x0)?;
        for o in &others {
            agree(&m0, &query(&p, o))?;
        }
        // Right at the threshold: decision(x0) == threshold is unsafe, one ulp above is safe.
        let v = m0.decision(&x0);
        for thr in [v, v.next_up(), v.next_down(), v + 1e-9, v - 1e-9, v + 1e-5 * v.abs(), v - 1e-5 * v.abs()] {
            let m = build(&p, thr);
            agree(&m, &x0)?;
            // Nudged queries around x0, where the decision value crosses the threshold.
            for k in 0..x0.len() {
                for h in [1e-12, -1e-12, 1e-7, -1e-7, 1e-4, -1e-4] {
                    let mut x = x0.clone();
                    x[k] += h * p.scale[k];
                    agree(&m, &x)?;
                }
            }
        }
        prop_assert!(!build(&p, v).is_safe_fast(&x0), "decision == threshold is unsafe");
        prop_assert!(build(&p, v.next_up()).is_safe_fast(&x0), "one ulp below the threshold is safe");
    }
}

/// The pre-filter must actually decide queries away from the threshold (else it is no faster):
/// on typical models at least 95 % of random queries are decided in f32.
#[test]
fn prefilter_decides_most_queries() {
    let mut seed = 0x1234_5678_9abc_def0u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut decided, mut total) = (0, 0);
    for _ in 0..20 {
        let (d, n) = (2 + (next() * 3.0) as usize, 50 + (next() * 300.0) as usize);
        let p = Parts {
            gamma: 0.5 + next() * 5.0,
            centres: (0..n).map(|_| (0..d).map(|_| next() * 4.0 - 2.0).collect()).collect(),
            coef: (0..n).map(|_| next() * 20.0 - 10.0).collect(),
            offset: (0..d).map(|_| next() * 10.0).collect(),
            scale: (0..d).map(|_| 0.5 + next() * 2.0).collect(),
            bias: next() - 0.5,
        };
        let m = build(&p, 0.0);
        for _ in 0..500 {
            let t: Vec<f64> = (0..d).map(|_| next() * 6.0 - 3.0).collect();
            let x = query(&p, &t);
            total += 1;
            if let Some(s) = m.prefilter(&x) {
                assert_eq!(s, m.is_safe(&x));
                decided += 1;
            }
        }
    }
    assert!(decided * 100 >= total * 95, "decided {decided} of {total}");
}
