//! `verdict scenario eps ε confidence 1 − β`: the instance count from the scenario bound, the
//! checker's range errors, and the formatter's round trip.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_lang::model::{scenario_count, Verdict, SCENARIO_MAX_INSTANCES};
use safespec_lang::{check_source, format_source, Code};

const BASE: &str = "spec s\nstate x: real in [0, 2]\naction u: real in [0.1, 1]\nparam k: real in [0.5, 2]\n\
dynamics { x' = x - k * u }\nunsafe x < 0\n";

fn with(ensemble: &str) -> String {
    format!("{BASE}ensemble {{ {ensemble} }}\n")
}

/// The smallest N with (1 − ε)^N ≤ β is at most the bound's N: the bound is sufficient, and the
/// count is the ceiling of the formula (checked against an independent loop over N).
#[test]
fn count_is_the_ceiling_of_the_zero_violation_bound() {
    for &(eps, conf) in &[(0.01, 0.999), (0.2, 0.9), (0.5, 0.5), (0.05, 0.99), (0.3, 0.999_999)] {
        let n = scenario_count(eps, conf, 0).unwrap();
        let beta: f64 = 1.0 - conf;
        let formula = (1.0 / beta).ln() / eps;
        assert!(n as f64 >= formula && (n as f64) < formula + 1.0, "({eps}, {conf}): N {n}, formula {formula}");
        // Sufficient: the exact miss probability (1 − ε)^N of an ε-bad decision is at most β.
        assert!((1.0 - eps).powf(n as f64) <= beta * (1.0 + 1e-12), "({eps}, {conf}): N {n}");
        let mut exact = 0u64;
        while (1.0 - eps).powf(exact as f64) > beta {
            exact += 1;
        }
        assert!(exact <= n, "({eps}, {conf}): exact {exact} > N {n}");
    }
    assert_eq!(scenario_count(0.01, 0.999, 0), Some(691));
    assert_eq!(scenario_count(0.2, 0.9, 0), Some(12));
    // d decision variables: N >= (2/ε)(ln(1/β) + d).
    let n = scenario_count(0.1, 0.99, 3).unwrap();
    let formula = 2.0 / 0.1 * ((1.0f64 / 0.01).ln() + 3.0);
    assert!(n as f64 >= formula && (n as f64) < formula + 1.0, "N {n}, formula {formula}");
    for (eps, conf) in [(0.0, 0.9), (1.0, 0.9), (0.1, 0.0), (0.1, 1.0), (-0.1, 0.5), (f64::NAN, 0.5)] {
        assert_eq!(scenario_count(eps, conf, 0), None, "({eps}, {conf})");
    }
}

#[test]
fn the_checker_fills_in_the_scenario() {
    let c = check_source(&with("verdict scenario eps 0.2 confidence 0.9; seed 3"));
    let m = c.model.unwrap_or_else(|| panic!("{:?}", c.diagnostics));
    let s = m.ensemble.scenario.unwrap();
    assert_eq!((s.eps, s.confidence, s.instances), (0.2, 0.9, 12));
    assert_eq!(m.ensemble.verdict, Verdict::All);
    let cert = s.certificate(12);
    assert!((cert.eps - 10f64.ln() / 12.0).abs() < 1e-12 && (cert.beta - 0.1).abs() < 1e-12 && cert.instances == 12);
    let text = cert.to_string();
    assert!(text.contains("eps = 0.191882") && text.contains("beta = 0.1") && text.contains("N = 12"), "{text}");
    // Without the verdict line there is no certificate.
    assert_eq!(check_source(&with("seed 3")).model.unwrap().ensemble.scenario, None);
}

fn codes(src: &str) -> Vec<Code> {
    check_source(src).diagnostics.iter().map(|d| d.code).collect()
}

#[test]
fn out_of_range_parameters_are_coded_errors() {
    for eps in ["0", "1", "1.5", "-0.1"] {
        assert_eq!(codes(&with(&format!("verdict scenario eps {eps} confidence 0.9"))), vec![Code::ScenarioEps], "eps {eps}");
    }
    for conf in ["0", "1", "2"] {
        assert_eq!(codes(&with(&format!("verdict scenario eps 0.1 confidence {conf}"))), vec![Code::ScenarioConfidence], "conf {conf}");
    }
    assert_eq!(codes(&with("verdict scenario eps 2 confidence 2")), vec![Code::ScenarioEps, Code::ScenarioConfidence]);
    assert!(scenario_count(1e-6, 0.999, 0).unwrap() > SCENARIO_MAX_INSTANCES);
    assert_eq!(codes(&with("verdict scenario eps 0.000001 confidence 0.999")), vec![Code::ScenarioTooMany]);
}

#[test]
fn formatter_round_trips_the_scenario_verdict() {
    let src = with("verdict   scenario eps 0.01  confidence 0.999");
    let once = format_source(&src).unwrap();
    assert!(once.contains("verdict scenario eps 0.01 confidence 0.999"), "{once}");
    assert_eq!(format_source(&once).unwrap(), once);
    let m = check_source(&once).model.unwrap();
    assert_eq!(m.ensemble.scenario.map(|s| s.instances), Some(691));
    // Contextual words: a constant may still be called `eps` or `confidence`.
    let named = format!("{BASE}const eps = 0.1\nconst confidence = 0.9\nensemble {{ verdict scenario eps eps confidence confidence }}\n");
    assert_eq!(check_source(&named).model.unwrap().ensemble.scenario.map(|s| s.instances), Some(24));
}
