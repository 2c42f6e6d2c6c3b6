//! The `shield { … }` block and `verify under shield { … }`: parsed, checked into the model's
//! additive fields, formatted canonically and parsed back to the same tree.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_lang::model::ShieldKind;
use safespec_lang::{check_source, format_source, parser};

const SPEC: &str = "spec s
state x: int in [0, 2] init 0
action go, wait
transitions {
  [go] x == 0 -> 0.9: (x' = 1) + 0.1: (x' = 2)
  [wait] x == 0 -> true
  [] x > 0 -> true
}
unsafe x == 2
goal x == 1
shield { bound: 0.05, kind: goal_preserving; require reach: Pmax(F goal) >= 0.5 require Pmin(F unsafe) <= 0.2 }
verify { open: Pmax(F unsafe) <= 1 }
verify under shield { deployed: Pmax(F goal) >= 0.5; Pmax(F unsafe) <= 0.05 }
";

#[test]
fn the_shield_block_is_checked_into_the_model() {
    let checked = check_source(SPEC);
    assert!(checked.diagnostics.is_empty(), "{:?}", checked.diagnostics);
    let m = checked.model.unwrap();
    let s = m.shield.as_ref().unwrap();
    assert_eq!(s.bound, Some(0.05));
    assert_eq!(s.kind, Some(ShieldKind::GoalPreserving));
    let names: Vec<&str> = s.require.iter().map(|p| p.name.as_str()).collect();
    // Unnamed properties are numbered across the open, deployed and required lists.
    assert_eq!(names, ["reach", "property_5"]);
    let open: Vec<&str> = m.properties.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(open, ["open"]);
    let deployed: Vec<&str> = m.deployed_properties.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(deployed, ["deployed", "property_3"]);
}

#[test]
fn formatting_keeps_the_blocks_and_is_idempotent() {
    let once = format_source(SPEC).unwrap();
    assert!(once.contains("shield {\n  bound: 0.05\n  kind: goal_preserving\n  require reach: Pmax(F goal) >= 0.5\n"), "{once}");
    assert!(once.contains("verify under shield {\n  deployed: Pmax(F goal) >= 0.5\n"), "{once}");
    assert_eq!(parser::parse(&once).unwrap(), parser::parse(SPEC).unwrap());
    assert_eq!(format_source(&once).unwrap(), once);
}

#[test]
fn the_words_stay_usable_as_names() {
    // `shield`, `bound`, `kind`, `under`, `require` are contextual: not reserved.
    let src = "spec s\nstate bound: bool\nstate kind: bool\naction shield, under, require\n\
               transitions { [shield] !bound -> (bound' = true) [under] true -> true [require] true -> (kind' = !kind) }\nunsafe bound & kind\n";
    let checked = check_source(src);
    assert!(checked.model.is_some(), "{:?}", checked.diagnostics);
}

#[test]
fn a_property_name_is_unique_across_the_lists() {
    let src = SPEC.replace("deployed: Pmax", "open: Pmax");
    let checked = check_source(&src);
    assert!(checked.diagnostics.iter().any(|d| d.code.as_str() == "safespec::E0101"), "{:?}", checked.diagnostics);
}
