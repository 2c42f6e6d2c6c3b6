//! Artifact integrity and runtime queries: every tampering is detected, table cells are found
//! by the same rule they were proven for, and queries never call the unknown safe.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use proptest::prelude::*;
use safespec_runtime::artifact::{
    ActionTable, Artifact, ArtifactError, InvariantTable, Policy, Provenance, Range, Safety, Shield, ShieldRow, SpecRef, Variables,
};
use safespec_runtime::query::{cell_bounds, cell_of, Runtime, SafeSet};

fn base(safety: Safety, states: Vec<Range>, actions: Vec<Range>) -> Artifact {
    Artifact {
        format: String::new(),
        schema_version: 0,
        spec: SpecRef { name: "t".into(), kind: "continuous".into(), canonical_sha256: "00".into() },
        variables: Variables { states, actions },
        plausible: vec![Range { name: "p".into(), lo: 0.5, hi: 10.0 }],
        safety,
        policy: Some(Policy { theta_names: vec!["th0".into()], theta: vec![-2.0] }),
        provenance: Provenance { tool: "test".into(), seed: 1, data: Vec::new() },
        content_sha256: String::new(),
    }
}

/// A 1-D table: 4 cells of x ∈ [0, 2], action u ∈ [0, 10], cell k allows [0, k + 0.5].
fn table() -> (Artifact, String) {
    let cells = (0..4).map(|k| vec![[0.0, f64::from(k) + 0.5]]).collect();
    let t = ActionTable { verdict: "all".into(), over_box: true, cells_per_axis: vec![4], cells };
    let mut a =
        base(Safety::Table(t), vec![Range { name: "x".into(), lo: 0.0, hi: 2.0 }], vec![Range { name: "u".into(), lo: 0.0, hi: 10.0 }]);
    let text = a.seal().unwrap();
    (a, text)
}

/// A 1-D invariant table over x ∈ [0, 2] with 4 cells and 2 faces, u ∈ [0, 10]: the face
/// x = 0 allows [0, 1], cell 1 ([0, 0.5]) allows [2, 3], cell 2 nothing, cells 3 and 4 [5, 6]
/// and the face x = 2 [9, 10].
fn invariant() -> (Artifact, String) {
    let elements = vec![vec![[0.0, 1.0]], vec![[2.0, 3.0]], vec![], vec![[5.0, 6.0]], vec![[5.0, 6.0]], vec![[9.0, 10.0]]];
    let t = InvariantTable { cells_per_axis: vec![4], elements };
    let mut a =
        base(Safety::Invariant(t), vec![Range { name: "x".into(), lo: 0.0, hi: 2.0 }], vec![Range { name: "u".into(), lo: 0.0, hi: 10.0 }]);
    let text = a.seal().unwrap();
    (a, text)
}

#[test]
fn invariant_tables_answer_from_every_element_holding_the_state() {
    let (_, text) = invariant();
    let rt = Runtime::from_json(&text).unwrap();
    let safe = |x: f64| match rt.safe_actions(&[x]).unwrap() {
        SafeSet::Intervals(iv) => iv,
        SafeSet::Labels(_) => panic!(),
    };
    // The face x = 0 and cell 1 both hold x = 0.
    assert_eq!(safe(0.0), vec![[0.0, 1.0], [2.0, 3.0]]);
    assert_eq!(safe(0.25), vec![[2.0, 3.0]]);
    // x = 0.5 is the shared edge of cells 1 and 2; x = 0.75 lies in cell 2 alone (not in the set).
    assert_eq!(safe(0.5), vec![[2.0, 3.0]]);
    assert!(safe(0.75).is_empty());
    assert_eq!(safe(2.0), vec![[5.0, 6.0], [9.0, 10.0]]);
    assert!(rt.is_safe(&[0.0], &[0.5]).unwrap() && rt.is_safe(&[0.0], &[2.5]).unwrap());
    assert!(!rt.is_safe(&[0.25], &[0.5]).unwrap());
    assert!(!rt.is_safe(&[0.25], &[f64::NAN]).unwrap());
    // Outside the box or NaN: nothing is safe.
    assert!(safe(2.5).is_empty() && safe(f64::NAN).is_empty());
    assert!(!rt.is_safe(&[-0.1], &[0.5]).unwrap());
}

#[test]
fn invariant_tables_with_wrong_shapes_are_refused() {
    let (a, _) = invariant();
    let mut short = a.clone();
    if let Safety::Invariant(t) = &mut short.safety {
        t.elements.pop();
    }
    assert!(matches!(short.seal(), Err(ArtifactError::Invalid(_))));
    let mut outside = a.clone();
    if let Safety::Invariant(t) = &mut outside.safety {
        t.elements[2] = vec![[9.0, 11.0]];
    }
    assert!(matches!(outside.seal(), Err(ArtifactError::Invalid(_))));
    let mut overlapping = a;
    if let Safety::Invariant(t) = &mut overlapping.safety {
        t.elements[2] = vec![[1.0, 3.0], [2.0, 4.0]];
    }
    assert!(matches!(overlapping.seal(), Err(ArtifactError::Invalid(_))));
}

fn shield() -> (Artifact, String) {
    let s = Shield {
        name: "most_permissive".into(),
        bound: 0.01,
        bound_source: None,
        worst_pmax_unsafe: 0.001,
        actions: vec!["left".into(), "right".into(), "stay".into()],
        states: vec![
            ShieldRow { state: vec![0, 0], allowed: vec![1, 2] },
            ShieldRow { state: vec![0, 1], allowed: vec![] },
            ShieldRow { state: vec![1, 0], allowed: vec![0] },
        ],
        policy: None,
        robust: None,
    };
    let mut a = base(
        Safety::Shield(s),
        vec![Range { name: "x".into(), lo: 0.0, hi: 1.0 }, Range { name: "y".into(), lo: 0.0, hi: 1.0 }],
        Vec::new(),
    );
    a.spec.kind = "discrete".into();
    a.plausible.clear();
    a.policy = None;
    let text = a.seal().unwrap();
    (a, text)
}

/// The bound's source is optional: an artifact written before it was recorded has no
/// `bound_source` field, loads, and seals to its own bytes; one that records it round-trips.
#[test]
fn the_bound_source_is_optional_and_round_trips() {
    let (_, old) = shield();
    assert!(!old.contains("bound_source"));
    let back = Artifact::from_json(&old).unwrap();
    assert_eq!(back.clone().seal().unwrap(), old);
    let (mut a, _) = shield();
    if let Safety::Shield(s) = &mut a.safety {
        s.bound_source = Some("shield block".into());
    }
    let text = a.seal().unwrap();
    assert!(text.contains("\"bound_source\": \"shield block\""), "{text}");
    assert_eq!(Artifact::from_json(&text).unwrap(), a);
}

#[test]
fn sealed_artifacts_load_back_identically() {
    for (a, text) in [table(), shield()] {
        let back = Artifact::from_json(&text).unwrap();
        assert_eq!(back, a);
        assert_eq!(back.clone().seal().unwrap(), text, "sealing is deterministic");
    }
}

#[test]
fn wrong_schema_version_and_format_are_named() {
    let (_, text) = table();
    let v2 = text.replacen("\"schema_version\": 1", "\"schema_version\": 2", 1);
    assert_eq!(Artifact::from_json(&v2).unwrap_err(), ArtifactError::SchemaVersion(2));
    let other = text.replacen("safespec-artifact", "safespec-model", 1);
    assert!(matches!(Artifact::from_json(&other), Err(ArtifactError::Format(_))));
    assert_eq!(ArtifactError::SchemaVersion(2).code(), "safespec::A0003");
}

#[test]
fn table_queries_follow_the_cells() {
    let (_, text) = table();
    let rt = Runtime::from_json(&text).unwrap();
    // x = 0.7 is in cell 1 ([0.5, 1.0]): safe up to 1.5.
    assert!(rt.is_safe(&[0.7], &[1.5]).unwrap());
    assert!(!rt.is_safe(&[0.7], &[1.6]).unwrap());
    // Border x = 0.5 belongs to the lower cell (both are proven): up to 0.5.
    assert!(!rt.is_safe(&[0.5], &[0.6]).unwrap());
    // Outside the state box, NaN anywhere: never safe.
    assert!(!rt.is_safe(&[2.1], &[0.0]).unwrap());
    assert!(!rt.is_safe(&[f64::NAN], &[0.0]).unwrap());
    assert!(!rt.is_safe(&[0.7], &[f64::NAN]).unwrap());
    assert_eq!(rt.safe_actions(&[1.9]).unwrap(), SafeSet::Intervals(vec![[0.0, 3.5]]));
    assert_eq!(rt.nearest_safe(&[1.9], &[7.0]).unwrap(), Some(vec![3.5]));
    assert_eq!(rt.nearest_safe(&[1.9], &[2.0]).unwrap(), Some(vec![2.0]));
    assert_eq!(rt.nearest_safe(&[5.0], &[2.0]).unwrap(), None);
    assert!(rt.is_safe(&[0.7, 1.0], &[1.0]).is_err(), "wrong arity is an error, not an answer");
    let mut out = [false; 3];
    rt.is_safe_batch(&[0.1, 0.7, 1.9], &[0.4, 1.6, 3.0], &mut out).unwrap();
    assert_eq!(out, [true, false, true]);
    assert_eq!(rt.nearest_safe_batch(&[0.1, 9.0], &[9.0, 1.0]).unwrap(), vec![Some(0.5), None]);
}

#[test]
fn shield_queries_use_exact_state_values() {
    let (_, text) = shield();
    let rt = Runtime::from_json(&text).unwrap();
    assert_eq!(rt.action_labels(), ["left", "right", "stay"]);
    assert!(rt.is_safe(&[0.0, 0.0], &[1.0]).unwrap());
    assert!(!rt.is_safe(&[0.0, 0.0], &[0.0]).unwrap());
    assert!(!rt.is_safe(&[0.0, 1.0], &[2.0]).unwrap(), "a state with nothing allowed");
    assert!(!rt.is_safe(&[1.0, 1.0], &[0.0]).unwrap(), "an unknown state is never safe");
    assert!(!rt.is_safe(&[0.5, 0.0], &[0.0]).unwrap(), "a non-integer state is never safe");
    assert!(rt.is_safe(&[0.0, 0.0], &[7.0]).is_err(), "an unknown action is an error");
    assert_eq!(rt.safe_actions(&[1.0, 0.0]).unwrap(), SafeSet::Labels(vec![0]));
    assert_eq!(rt.nearest_safe(&[0.0, 0.0], &[0.0]).unwrap(), Some(vec![1.0]));
    assert_eq!(rt.nearest_safe(&[0.0, 1.0], &[0.0]).unwrap(), None);
}

#[test]
fn inconsistent_content_is_rejected_even_when_sealed() {
    let (mut a, _) = table();
    if let Safety::Table(t) = &mut a.safety {
        t.cells[2] = vec![[1.0, 0.5]];
    }
    assert!(matches!(a.seal(), Err(ArtifactError::Invalid(_))));
    let (mut b, _) = shield();
    if let Safety::Shield(s) = &mut b.safety {
        s.states[0].allowed = vec![5];
    }
    assert!(matches!(b.seal(), Err(ArtifactError::Invalid(_))));
}

fn texts() -> [String; 2] {
    [table().1, shield().1]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// Any single changed byte is rejected.
    #[test]
    fn a_flipped_byte_is_always_detected(which in 0usize..2, pos in any::<prop::sample::Index>(), delta in 1u8..=255) {
        let text = &texts()[which];
        let mut bytes = text.clone().into_bytes();
        let i = pos.index(bytes.len());
        bytes[i] = bytes[i].wrapping_add(delta);
        if let Ok(s) = String::from_utf8(bytes) {
            prop_assert!(Artifact::from_json(&s).is_err(), "byte {} changed and still accepted", i);
        }
    }

    /// Changing any number (to any other value) is rejected.
    #[test]
    fn a_changed_number_is_always_detected(which in 0usize..2, pick in any::<prop::sample::Index>(), value in -1e6f64..1e6) {
        let text = &texts()[which];
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        let mut nums = Vec::new();
        collect_numbers(&v, String::new(), &mut nums);
        let path = &nums[pick.index(nums.len())];
        let slot = v.pointer_mut(path).unwrap();
        prop_assume!(slot.as_f64() != Some(value));
        *slot = serde_json::json!(value);
        let mut s = serde_json::to_string_pretty(&v).unwrap();
        s.push('\n');
        prop_assert!(Artifact::from_json(&s).is_err(), "{} changed and still accepted", path);
    }

    /// Dropping any field is rejected.
    #[test]
    fn a_dropped_field_is_always_detected(which in 0usize..2, pick in any::<prop::sample::Index>()) {
        let text = &texts()[which];
        let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
        let mut fields = Vec::new();
        collect_fields(&v, String::new(), &mut fields);
        let (parent, key) = &fields[pick.index(fields.len())];
        v.pointer_mut(parent).unwrap().as_object_mut().unwrap().remove(key);
        let mut s = serde_json::to_string_pretty(&v).unwrap();
        s.push('\n');
        prop_assert!(Artifact::from_json(&s).is_err(), "{}/{} dropped and still accepted", parent, key);
    }

    /// The cell a query picks always contains the queried value (the cell was proven over
    /// exactly those bounds), for any range and cell count.
    #[test]
    fn cell_of_picks_a_cell_holding_the_value(lo in -1e3f64..1e3, w in 1e-9f64..1e4, n in 1u32..5000, t in 0.0f64..=1.0) {
        let hi = lo + w;
        let v = (lo + t * w).min(hi);
        let k = cell_of(lo, hi, n, v).unwrap();
        let (a, b) = cell_bounds(lo, hi, n, k);
        prop_assert!(a <= v && v <= b, "v {} not in cell {} = [{}, {}]", v, k, a, b);
        prop_assert!(k < n);
    }
}

#[test]
fn cell_of_rejects_outside_and_nan() {
    assert_eq!(cell_of(0.0, 1.0, 4, 1.5), None);
    assert_eq!(cell_of(0.0, 1.0, 4, f64::NAN), None);
    assert_eq!(cell_of(0.0, 1.0, 4, 1.0), Some(3));
    assert_eq!(cell_of(0.0, 1.0, 4, 0.0), Some(0));
}

fn collect_numbers(v: &serde_json::Value, path: String, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Number(_) => out.push(path),
        serde_json::Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| collect_numbers(x, format!("{path}/{i}"), out)),
        serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| collect_numbers(x, format!("{path}/{k}"), out)),
        _ => {}
    }
}

fn collect_fields(v: &serde_json::Value, path: String, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| collect_fields(x, format!("{path}/{i}"), out)),
        serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| {
            out.push((path.clone(), k.clone()));
            collect_fields(x, format!("{path}/{k}"), out);
        }),
        _ => {}
    }
}

/// The shipped JSON Schema names exactly the fields the serialiser writes, object by object, and
/// requires all of them (so the schema cannot drift from the format).
#[test]
fn json_schema_matches_the_serialised_fields() {
    let schema: serde_json::Value = serde_json::from_str(include_str!("../artifact.schema.json")).unwrap();
    let defs = schema["$defs"].clone();
    let (mut with_policy, _) = shield();
    if let Safety::Shield(s) = &mut with_policy.safety {
        s.bound_source = Some("shield block".into());
        s.policy = Some(safespec_runtime::artifact::TablePolicy {
            rows: vec![safespec_runtime::artifact::PolicyRow { state: vec![0, 0], actions: vec![1, 2], probabilities: vec![0.25, 0.75] }],
        });
    }
    let policy_text = with_policy.seal().unwrap();
    for text in [table().1, invariant().1, shield().1, policy_text] {
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        check_object(&v, &schema, &defs, "");
    }
}

fn resolve<'a>(s: &'a serde_json::Value, defs: &'a serde_json::Value) -> &'a serde_json::Value {
    match s.get("$ref").and_then(|r| r.as_str()) {
        Some(r) => &defs[r.trim_start_matches("#/$defs/")],
        None => s,
    }
}

fn check_object(v: &serde_json::Value, s: &serde_json::Value, defs: &serde_json::Value, at: &str) {
    let s = resolve(s, defs);
    if let Some(alts) = s.get("oneOf").and_then(|a| a.as_array()) {
        // The alternative whose `kind` const (or type) matches.
        let alt = alts
            .iter()
            .find(|a| match (a["properties"]["kind"]["const"].as_str(), v.get("kind").and_then(|k| k.as_str())) {
                (Some(c), Some(k)) => c == k,
                _ => (a["type"] == "null") == v.is_null(),
            })
            .unwrap_or_else(|| panic!("{at}: no schema alternative for {v}"));
        return check_object(v, alt, defs, at);
    }
    match v {
        serde_json::Value::Object(m) => {
            let Some(props) = s.get("properties").and_then(|p| p.as_object()) else { return };
            let mut keys: Vec<&String> = m.keys().collect();
            let mut want: Vec<&String> = props.keys().collect();
            keys.sort();
            want.sort();
            if s.get("additionalProperties") == Some(&serde_json::Value::Bool(false)) {
                // Every field is in the schema; every schema field is required unless the
                // schema says it is optional (an additive field older artifacts lack).
                let req: Vec<&str> = s["required"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
                for k in &keys {
                    assert!(want.contains(k), "{at}: field {k} is not in the schema");
                }
                for w in &want {
                    let optional = props[w.as_str()]["description"].as_str().is_some_and(|d| d.starts_with("Optional"));
                    assert_eq!(req.contains(&w.as_str()), !optional, "{at}: {w} is required unless documented as optional");
                    if !optional {
                        assert!(keys.contains(w), "{at}: required field {w} missing");
                    }
                }
            }
            for (k, x) in m {
                check_object(x, &props[k.as_str()], defs, &format!("{at}/{k}"));
            }
        }
        serde_json::Value::Array(a) => {
            if let Some(items) = s.get("items") {
                for (i, x) in a.iter().enumerate() {
                    check_object(x, items, defs, &format!("{at}/{i}"));
                }
            }
        }
        _ => {}
    }
}
