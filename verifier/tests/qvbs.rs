//! Small QVBS instances imported from PRISM, checked against references.json values.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_compiler::mdp::{self, BuildOptions, Mdp, OptDir};
use safespec_verifier::graph::Preds;
use safespec_verifier::solve::{expected_reward, reach, Reach, SolveOptions, Status};
use std::path::PathBuf;

/// Build a QVBS model; the corpus must be present (a missing `../shared` fails the test).
fn load(file: &str, consts: &[(&str, &str)]) -> Mdp {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/benchmarks/qvbs").join(file);
    let path = if path.exists() { path } else { PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/benchmarks/qvbs").join(file) };
    let src = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}: the QVBS corpus must be at ../shared/benchmarks/qvbs", path.display()));
    let consts: Vec<(String, String)> = consts.iter().map(|(a, b)| ((*a).to_string(), (*b).to_string())).collect();
    let imported = safespec_prism::import(&src, &consts, None, None).unwrap();
    let text = safespec_lang::fmt::format_spec(&imported.spec, "");
    let checked = safespec_lang::check_source(&text);
    assert!(!checked.has_errors(), "{:?}", checked.diagnostics);
    mdp::build(checked.model.as_ref().unwrap(), &BuildOptions::default()).unwrap()
}

#[test]
fn consensus_2_k2_values() {
    let m = load("consensus/consensus.2.prism", &[("K", "2")]);
    assert_eq!(m.num_states(), 272);
    let fin = m.label("finished").unwrap().to_vec();
    let ones = m.label("all_coins_equal_1").unwrap();
    let agree = m.label("agree").unwrap();
    let c2: Vec<bool> = (0..m.num_states()).map(|s| fin[s] && ones[s]).collect();
    let dis: Vec<bool> = (0..m.num_states()).map(|s| fin[s] && !agree[s]).collect();
    let preds = Preds::new(&m);
    let opts = SolveOptions::default();
    let v = reach(&m, &preds, &Reach { stay: None, target: &c2, opt: OptDir::Min }, &opts).at_initial(&m);
    assert!(v.status != Status::Unknown && v.lower <= 49.0 / 128.0 + 1e-9 && 49.0 / 128.0 <= v.upper + 1e-9, "{v:?}");
    assert!((v.estimate() - 49.0 / 128.0).abs() < 1e-6);
    let v = reach(&m, &preds, &Reach { stay: None, target: &dis, opt: OptDir::Max }, &opts).at_initial(&m);
    assert!((v.estimate() - 13.0 / 120.0).abs() < 1e-6, "{v:?}");
    let r = m.rewards.iter().position(|r| r.name == "steps").unwrap();
    let v = expected_reward(&m, &preds, r, &fin, OptDir::Min, &opts).at_initial(&m);
    assert!((v.estimate() - 48.0).abs() < 1e-6, "{v:?}");
    let v = expected_reward(&m, &preds, r, &fin, OptDir::Max, &opts).at_initial(&m);
    assert!((v.estimate() - 75.0).abs() < 1e-6, "{v:?}");
}

/// consensus.4 (K = 2): the expected steps have reference values 363 (max) and 192 (min).
/// The maximum used to end `unknown` with no upper bound at all: rewards had no optimistic
/// guess, and the policy certificate failed on tied choices.
#[test]
fn consensus_4_expected_steps_are_bounded_on_both_sides() {
    let m = load("consensus/consensus.4.prism", &[("K", "2")]);
    assert_eq!(m.num_states(), 22656);
    let fin = m.label("finished").unwrap().to_vec();
    let preds = Preds::new(&m);
    let opts = SolveOptions::default();
    let r = m.rewards.iter().position(|r| r.name == "steps").unwrap();
    for (opt, exact) in [(OptDir::Max, 363.0), (OptDir::Min, 192.0)] {
        let v = expected_reward(&m, &preds, r, &fin, opt, &opts).at_initial(&m);
        assert!(v.status != Status::Unknown, "{opt:?}: {v:?}");
        assert!(v.lower <= exact && exact <= v.upper, "{opt:?}: {v:?}");
        assert!(v.upper - v.lower <= 2e-6 * exact, "{opt:?}: {v:?}");
    }
}
