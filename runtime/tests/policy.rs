//! The policy a discrete artifact carries: validated against its shield on load, sampled
//! deterministically from the caller's seed, with empirical frequencies that match the
//! probabilities; artifacts without a policy keep their bytes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_runtime::artifact::{
    Artifact, ArtifactError, PolicyRow, Provenance, Range, Safety, Shield, ShieldRow, SpecRef, TablePolicy, Variables,
};
use safespec_runtime::query::{PolicyRng, Runtime};

fn artifact(policy: Option<TablePolicy>) -> Artifact {
    let shield = Shield {
        name: "best".into(),
        bound: 0.05,
        bound_source: None,
        worst_pmax_unsafe: 0.04,
        actions: vec!["dash".into(), "walk".into(), "wait".into()],
        states: vec![ShieldRow { state: vec![0], allowed: vec![0, 1] }, ShieldRow { state: vec![1], allowed: vec![1, 2] }],
        policy,
        robust: None,
    };
    Artifact {
        format: String::new(),
        schema_version: 0,
        spec: SpecRef { name: "t".into(), kind: "discrete".into(), canonical_sha256: "00".into() },
        variables: Variables { states: vec![Range { name: "s".into(), lo: 0.0, hi: 1.0 }], actions: Vec::new() },
        plausible: Vec::new(),
        safety: Safety::Shield(shield),
        policy: None,
        provenance: Provenance { tool: "test".into(), seed: 1, data: Vec::new() },
        content_sha256: String::new(),
    }
}

fn mixed() -> TablePolicy {
    TablePolicy {
        rows: vec![
            PolicyRow { state: vec![0], actions: vec![0, 1], probabilities: vec![0.3, 0.7] },
            PolicyRow { state: vec![1], actions: vec![2], probabilities: vec![1.0] },
        ],
    }
}

#[test]
fn same_seed_same_actions_and_frequencies_match() {
    let mut a = artifact(Some(mixed()));
    let rt = Runtime::from_json(&a.seal().unwrap()).unwrap();
    let draw = |seed: u64, n: usize| -> Vec<usize> {
        let mut rng = PolicyRng::new(seed);
        (0..n).map(|_| rt.policy_action(&[0.0], &mut rng).unwrap().unwrap()).collect()
    };
    assert_eq!(draw(7, 1000), draw(7, 1000), "same seed, same actions");
    assert_ne!(draw(7, 1000), draw(8, 1000), "another seed, another sequence");
    let n = 200_000;
    let dashes = draw(42, n).iter().filter(|&&a| a == 0).count();
    let freq = dashes as f64 / n as f64;
    // Binomial standard deviation sqrt(0.3 * 0.7 / n) ≈ 0.001: 5 sigma.
    assert!((freq - 0.3).abs() < 0.005, "dash frequency {freq}");
    // A deterministic row always gives its action; an undecided state is open.
    let mut rng = PolicyRng::new(1);
    assert_eq!(rt.policy_action(&[1.0], &mut rng).unwrap(), Some(2));
    assert_eq!(rt.policy_action(&[0.5], &mut rng).unwrap(), None);
    assert!(rt.policy_action(&[0.0, 1.0], &mut rng).is_err(), "arity");
}

#[test]
fn uniform_numbers_are_in_the_unit_interval() {
    let mut rng = PolicyRng::new(0);
    let xs: Vec<f64> = (0..10_000).map(|_| rng.next_f64()).collect();
    assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
}

#[test]
fn a_policy_outside_its_shield_or_not_a_distribution_is_refused() {
    let cases: Vec<(TablePolicy, &str)> = vec![
        (TablePolicy { rows: vec![PolicyRow { state: vec![0], actions: vec![2], probabilities: vec![1.0] }] }, "does not allow"),
        (TablePolicy { rows: vec![PolicyRow { state: vec![0], actions: vec![0, 1], probabilities: vec![0.5, 0.6] }] }, "distribution"),
        (TablePolicy { rows: vec![PolicyRow { state: vec![0], actions: vec![0], probabilities: vec![f64::NAN] }] }, "distribution"),
        (TablePolicy { rows: vec![PolicyRow { state: vec![5], actions: vec![0], probabilities: vec![1.0] }] }, "no row"),
        (TablePolicy { rows: vec![PolicyRow { state: vec![0], actions: vec![1, 0], probabilities: vec![0.5, 0.5] }] }, "sorted"),
        (
            TablePolicy {
                rows: vec![
                    PolicyRow { state: vec![1], actions: vec![2], probabilities: vec![1.0] },
                    PolicyRow { state: vec![0], actions: vec![0], probabilities: vec![1.0] },
                ],
            },
            "sorted",
        ),
    ];
    for (p, what) in cases {
        let a = artifact(Some(p.clone()));
        match a.validate() {
            Err(ArtifactError::Invalid(m)) => assert!(m.contains(what), "{m} (expected {what})"),
            other => panic!("{p:?}: {other:?}"),
        }
    }
}

#[test]
fn an_artifact_without_a_policy_has_no_policy_field() {
    let mut a = artifact(None);
    let text = a.seal().unwrap();
    assert!(!text.contains("\"policy\": {"), "{text}");
    let rt = Runtime::from_json(&text).unwrap();
    assert!(rt.policy_action(&[0.0], &mut PolicyRng::new(1)).is_err(), "no policy to sample");
}
