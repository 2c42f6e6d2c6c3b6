//! Shields as the spec states them (issue 23): the `shield { … }` block's bound and kind,
//! `--bound` overriding it, every report naming the bound and its source, and properties of
//! the open model versus the deployed system (`verify under shield { … }`). The values under
//! the shield are checked against an independent brute force: every deterministic policy of
//! the hand-written courier MDP, restricted to the one-step shield derived here from δ.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use serde_json::Value;
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp(name: &str, text: &str) -> String {
    let path = std::env::temp_dir().join(format!("safespec-shield-{}-{name}", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// Per state, its choices: (action, [(probability, next state)]).
type Mdp = Vec<Vec<(&'static str, Vec<(f64, usize)>)>>;

/// `specs/courier.safe` written out by hand: per state, its choices as (action, [(p, next)]).
/// 2 = goal, 3 = crash (unsafe), 4 = stuck.
fn courier() -> Mdp {
    vec![
        vec![("dash", vec![(0.7, 2), (0.3, 3)]), ("walk", vec![(1.0, 1)])],
        vec![("dash", vec![(0.5, 2), (0.5, 3)]), ("walk", vec![(0.4, 2), (0.6, 4)])],
        vec![("stay", vec![(1.0, 2)])],
        vec![("stay", vec![(1.0, 3)])],
        vec![("stay", vec![(1.0, 4)])],
    ]
}

/// The one-step shield: a choice is allowed when it enters an unsafe state with probability at
/// most δ; a state left without a choice keeps all of its choices.
fn one_step(m: &Mdp, unsafe_states: &[usize], delta: f64) -> Mdp {
    m.iter()
        .map(|choices| {
            let kept: Vec<_> = choices
                .iter()
                .filter(|(_, d)| d.iter().filter(|(_, t)| unsafe_states.contains(t)).map(|(p, _)| p).sum::<f64>() <= delta)
                .cloned()
                .collect();
            if kept.is_empty() {
                choices.clone()
            } else {
                kept
            }
        })
        .collect()
}

/// Min and max of `P(F target)` from state 0 over every deterministic memoryless policy
/// (they attain both extremes of reachability), each evaluated by iterating its chain.
fn brute_force(m: &Mdp, target: usize) -> (f64, f64) {
    let counts: Vec<usize> = m.iter().map(Vec::len).collect();
    let total: usize = counts.iter().product();
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..total {
        let mut rest = k;
        let pick: Vec<usize> = counts
            .iter()
            .map(|c| {
                let i = rest % c;
                rest /= c;
                i
            })
            .collect();
        let mut x: Vec<f64> = (0..m.len()).map(|s| if s == target { 1.0 } else { 0.0 }).collect();
        for _ in 0..200 {
            x = (0..m.len()).map(|s| if s == target { 1.0 } else { m[s][pick[s]].1.iter().map(|(p, t)| p * x[*t]).sum() }).collect();
        }
        lo = lo.min(x[0]);
        hi = hi.max(x[0]);
    }
    (lo, hi)
}

fn by_name<'a>(props: &'a Value, name: &str) -> &'a Value {
    props.as_array().unwrap().iter().find(|p| p["name"] == name).unwrap_or_else(|| panic!("no property {name} in {props}"))
}

#[test]
fn open_and_deployed_properties_are_judged_on_their_own_systems() {
    let (code, out, err) = safespec(&["verify", "specs/courier.safe", "--format", "json"]);
    assert_eq!(code, 1, "a property is violated\n{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let open = courier();
    let shielded = one_step(&open, &[3], 0.01);
    // The shield the tool chose is the one derived here.
    let (code, classes, _) = safespec(&["classes", "specs/courier.safe", "--format", "json"]);
    assert_eq!(code, 0);
    let c: Value = serde_json::from_str(&classes).unwrap();
    let rows = c["per_state"].as_array().unwrap();
    assert_eq!(rows.len(), 5);
    for row in rows {
        let s = row["state"]["s"].as_u64().unwrap() as usize;
        if s >= 2 {
            continue; // absorbing: their one unlabelled choice
        }
        let tool: Vec<&str> = row["shield_actions"].as_array().unwrap().iter().map(|a| a.as_str().unwrap()).collect();
        let mine: Vec<&str> = shielded[s].iter().map(|(a, _)| *a).collect();
        assert_eq!(tool, mine, "state {s}");
    }

    assert_eq!(v["system"], "open model");
    let (_, goal_open) = brute_force(&open, 2);
    let (_, crash_open) = brute_force(&open, 3);
    let fast = by_name(&v["properties"], "open_fast");
    assert!((fast["value"].as_f64().unwrap() - goal_open).abs() < 1e-6, "{fast} vs {goal_open}");
    assert_eq!(fast["holds"], true, "reach holds on the open model");
    let safe = by_name(&v["properties"], "open_safe");
    assert!((safe["value"].as_f64().unwrap() - crash_open).abs() < 1e-6);
    assert_eq!(safe["holds"], false, "collision bound fails on the open model");

    let d = &v["deployed"];
    assert_eq!(d["system"], "under shield");
    assert_eq!(d["shield"], "one_step");
    assert_eq!(d["bound"]["value"], 0.05);
    assert_eq!(d["bound"]["source"], "shield block");
    let (goal_min, goal_max) = brute_force(&shielded, 2);
    let (_, crash_max) = brute_force(&shielded, 3);
    let fast = by_name(&d["properties"], "deployed_fast");
    assert!((fast["value"].as_f64().unwrap() - goal_max).abs() < 1e-6, "{fast} vs {goal_max}");
    assert_eq!(fast["holds"], false, "the same reach property fails under the shield");
    let safe = by_name(&d["properties"], "deployed_safe");
    assert!((safe["value"].as_f64().unwrap() - crash_max).abs() < 1e-6);
    assert_eq!(safe["holds"], true, "the same collision bound holds under the shield");
    let sure = by_name(&d["properties"], "deployed_sure");
    assert!((sure["value"].as_f64().unwrap() - goal_min).abs() < 1e-6);
    assert_eq!(sure["holds"], true);
    assert_eq!(d["required"], serde_json::json!(["safe_enough"]));

    // Text names both systems and the bound's source.
    let (_, text, _) = safespec(&["verify", "specs/courier.safe"]);
    assert!(text.contains("open model:\n"), "{text}");
    assert!(text.contains("under shield (shield `one_step`, kind one_step, bound 0.05 (shield block)):"), "{text}");
}

#[test]
fn the_gate_judges_deployed_properties_under_the_artifacts_shield() {
    let art = temp("courier.json", "");
    let (code, _, err) = safespec(&["compile", "specs/courier.safe", "-o", &art]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("bound 0.05 (shield block)"), "{err}");
    let (code, out, _) = safespec(&["verify", "specs/courier.safe", "--artifact", &art, "--format", "json"]);
    assert_eq!(code, 1, "deployed_fast fails under the shield");
    let v: Value = serde_json::from_str(&out).unwrap();
    let props = &v["properties"];
    assert_eq!(by_name(props, "open_fast")["system"], "open model");
    assert_eq!(by_name(props, "open_fast")["holds"], true);
    let fast = by_name(props, "deployed_fast");
    assert_eq!(fast["system"], "under shield");
    assert_eq!(fast["holds"], false);
    let (_, goal_max) = brute_force(&one_step(&courier(), &[3], 0.01), 2);
    assert!((fast["value"].as_f64().unwrap() - goal_max).abs() < 1e-6);
    assert_eq!(by_name(props, "deployed_safe")["holds"], true);
    let shield = by_name(props, "artifact_shield");
    assert_eq!(shield["bound"], 0.05);
    assert_eq!(shield["bound_source"], "shield block");
    let _ = std::fs::remove_file(&art);
}

#[test]
fn a_policy_is_judged_with_the_shield_and_must_stay_inside_it() {
    let walk = temp("walk.json", r#"[{"state": {"s": 0}, "action": "walk"}, {"state": {"s": 1}, "action": "walk"}]"#);
    let (code, out, err) = safespec(&["verify", "specs/courier.safe", "--policy", &walk, "--format", "json"]);
    assert_eq!(code, 1, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["deployed"]["system"], "under shield + policy");
    // Walking twice: goal with probability 0.4 exactly, never a crash.
    let fast = by_name(&v["deployed"]["properties"], "deployed_fast");
    assert!((fast["value"].as_f64().unwrap() - 0.4).abs() < 1e-6);
    let dash = temp("dash.json", r#"[{"state": {"s": 0}, "action": "dash"}]"#);
    let (code, _, err) = safespec(&["verify", "specs/courier.safe", "--policy", &dash]);
    assert_eq!(code, 2, "a policy outside the shield is refused");
    assert!(err.contains("safespec::E0600") && err.contains("not allowed by the shield"), "{err}");
    let _ = std::fs::remove_file(&walk);
    let _ = std::fs::remove_file(&dash);
}

#[test]
fn every_report_names_the_bound_and_its_source() {
    // The shield block's bound, and `--bound` overriding it.
    let (_, out, _) = safespec(&["classes", "specs/courier.safe", "--format", "json"]);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!((v["bound"].as_f64(), v["bound_source"].as_str()), (Some(0.05), Some("shield block")));
    let (_, out, _) = safespec(&["classes", "specs/courier.safe", "--bound", "0.6", "--format", "json"]);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!((v["bound"].as_f64(), v["bound_source"].as_str()), (Some(0.6), Some("--bound")));
    let (_, text, _) = safespec(&["classes", "specs/courier.safe", "--bound", "0.6"]);
    assert!(text.contains("bound 0.6 (--bound)"), "{text}");

    // Without a shield block: the open `Pmax(F unsafe) <= b`, else δ, each said so.
    let base = "spec s\nstate s: int in [0, 2] init 0\naction go, wait\ndelta 0.01\n\
                transitions {\n  [go] s == 0 -> 0.9: (s' = 1) + 0.1: (s' = 2)\n  [wait] s == 0 -> (s' = 1)\n  [] s > 0 -> true\n}\n\
                unsafe s == 2\ngoal s == 1\n";
    let with_prop = temp("prop.safe", &format!("{base}verify {{\n  Pmax(F unsafe) <= 0.2\n}}\n"));
    let (_, out, _) = safespec(&["classes", &with_prop, "--format", "json"]);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!((v["bound"].as_f64(), v["bound_source"].as_str()), (Some(0.2), Some("verify property")));
    let bare = temp("bare.safe", base);
    let (_, out, _) = safespec(&["classes", &bare, "--format", "json"]);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!((v["bound"].as_f64(), v["bound_source"].as_str()), (Some(0.01), Some("delta fallback")));

    // compile: the JSON summary carries it; `run --bound` holds the gate to the same bound.
    let art = temp("bare.json", "");
    let (code, out, err) = safespec(&["compile", &bare, "--bound", "0.1", "-o", &art, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["bound"], serde_json::json!({"value": 0.1, "source": "--bound"}));
    let (code, out, err) = safespec(&["run", &bare, "--bound", "0.1", "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let report = &v["report"];
    assert_eq!(report["bound"], serde_json::json!({"value": 0.1, "source": "--bound"}), "{report}");
    // The artifact records the bound's source beside the bound.
    let a: Value = serde_json::from_str(&std::fs::read_to_string(&art).unwrap()).unwrap();
    assert_eq!((a["safety"]["bound"].as_f64(), a["safety"]["bound_source"].as_str()), (Some(0.1), Some("--bound")), "{}", a["safety"]);
    for p in [with_prop, bare, art] {
        let _ = std::fs::remove_file(p);
    }
}

/// `pareto` without `--bound` answers the question at the shield block's bound and says so;
/// `--points` still draws the front; `--min-reach` without any bound is an input error.
#[test]
fn pareto_takes_the_shield_blocks_bound() {
    let (code, out, err) = safespec(&["pareto", "specs/courier.safe", "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!((v["bound"].as_f64(), v["bound_source"].as_str()), (Some(0.05), Some("shield block")));
    // Dash from the start with probability 1/6 (crash 0.3 · 1/6 = 0.05), else walk and walk:
    // reach 0.7/6 + 0.4 · 5/6 = 0.45.
    let reach = &v["chosen"]["recheck"]["reach"];
    assert!((reach["lower"].as_f64().unwrap() - 0.45).abs() < 1e-5, "{reach}");
    let (code, text, _) = safespec(&["pareto", "specs/courier.safe"]);
    assert_eq!(code, 0);
    assert!(text.contains("P(F unsafe) <= 0.05 (bound from shield block)"), "{text}");
    let (code, out, _) = safespec(&["pareto", "specs/courier.safe", "--points", "3", "--format", "json"]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["points"].as_array().unwrap().len(), 3);
    // The warehouse has no shield block: the front, and --min-reach needs --bound.
    let (code, _, err) = safespec(&["pareto", "specs/warehouse.safe", "--min-reach", "0.9"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("give --bound B"), "{err}");
}

/// `verify --exact` judges the deployed properties exactly too: fractions under the shield,
/// the same verdicts as the brute force of the courier under its one-step shield.
#[test]
fn verify_exact_judges_deployed_properties_exactly() {
    let (code, out, err) = safespec(&["verify", "specs/courier.safe", "--exact", "--format", "json"]);
    assert_eq!(code, 1, "open_safe is violated\n{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let d = &v["deployed"];
    assert_eq!(d["system"], "under shield");
    for (name, fraction, holds) in [("deployed_fast", "2/5", false), ("deployed_safe", "0", true), ("deployed_sure", "2/5", true)] {
        let p = by_name(&d["properties"], name);
        assert_eq!(p["exact"], fraction, "{p}");
        assert_eq!(p["holds"], holds, "{p}");
        assert!(p.get("note").is_none_or(Value::is_null), "{p}");
    }
}

/// At an attained bound (dash from the start: crash exactly 0.3) the float re-check's
/// outward-rounded bound is above 0.3; the exact re-check proves the optimum 0.7 itself.
#[test]
fn pareto_proves_an_attained_bound_exactly() {
    let (code, out, err) = safespec(&["pareto", "specs/courier.safe", "--bound", "0.3", "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let rc = &v["chosen"]["recheck"];
    assert_eq!(rc["exact"], true, "{rc}");
    assert_eq!(rc["reach"]["value"], 0.7, "{rc}");
    assert_eq!(rc["unsafe_probability"]["value"], 0.3, "{rc}");
    let (_, text, _) = safespec(&["pareto", "specs/courier.safe", "--bound", "0.3"]);
    assert!(text.contains("exact, in rational arithmetic"), "{text}");
}

#[test]
fn a_requirement_that_fails_under_the_shield_ships_nothing() {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/courier.safe")).unwrap();
    let src = src.replace("require safe_enough: Pmax(F unsafe) <= 0.05", "require quick: Pmax(F goal) >= 0.6");
    let spec = temp("require.safe", &src);
    let art = temp("require.json", "");
    let _ = std::fs::remove_file(&art);
    let (code, _, err) = safespec(&["compile", &spec, "-o", &art]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("requirement `quick: Pmax(F goal) >= 0.6` fails under it"), "{err}");
    assert!(!std::path::Path::new(&art).exists(), "nothing written");
    let _ = std::fs::remove_file(&spec);
}

/// A spec whose shield allows both actions everywhere (neither is risky): a policy inside the
/// shield decides whether the deployed robot ever arrives.
const PATIENT: &str = "spec patient
state s: int in [0, 2] init 0
action go, wait
delta 0.01
transitions {
  [go] s == 0 -> 0.9: (s' = 1) + 0.1: true
  [wait] s == 0 -> true
  [] s > 0 -> true
}
unsafe s == 2
goal s == 1
shield {
  bound: 0.05
}
verify under shield {
  arrives: Pmin(F goal) >= 0.99
}
";

fn policy_artifact(name: &str, policy: &str) -> (String, String, safespec::runtime::artifact::Artifact) {
    let spec = temp(&format!("{name}.safe"), PATIENT);
    let table = temp(&format!("{name}.policy.json"), policy);
    let art = temp(&format!("{name}.json"), "");
    let (code, _, err) = safespec(&["compile", &spec, "--policy", &table, "-o", &art]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("policy") && err.contains("under shield + policy"), "{err}");
    let a = safespec::runtime::artifact::Artifact::from_json(&std::fs::read_to_string(&art).unwrap()).unwrap();
    let _ = std::fs::remove_file(&table);
    (spec, art, a)
}

#[test]
fn a_policy_travels_in_the_artifact_and_the_gate_judges_shield_plus_policy() {
    use safespec::runtime::artifact::Safety;
    let (spec, art, a) = policy_artifact("go", r#"[{"state": {"s": 0}, "action": "go"}]"#);
    let Safety::Shield(shield) = &a.safety else { panic!("a discrete artifact has a shield") };
    let p = shield.policy.as_ref().unwrap();
    assert_eq!(p.rows.len(), 1);
    assert_eq!(shield.actions[p.rows[0].actions[0] as usize], "go");
    // The robot samples it from its own seed.
    let rt = safespec::runtime::query::Runtime::from_json(&std::fs::read_to_string(&art).unwrap()).unwrap();
    let mut rng = safespec::runtime::query::PolicyRng::new(3);
    assert_eq!(rt.policy_action(&[0.0], &mut rng).unwrap(), Some(0));
    let (code, out, err) = safespec(&["verify", &spec, "--artifact", &art, "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let arrives = by_name(&v["properties"], "arrives");
    assert_eq!(arrives["system"], "under shield + policy");
    assert_eq!(arrives["holds"], true, "go until it arrives: probability 1");
    assert_eq!(by_name(&v["properties"], "artifact_policy")["holds"], true);

    // Without the policy the same property is judged under the shield alone, where waiting
    // forever is allowed: it fails.
    let bare = temp("bare.json", "");
    let (code, _, _) = safespec(&["compile", &spec, "-o", &bare]);
    assert_eq!(code, 0);
    let (code, out, _) = safespec(&["verify", &spec, "--artifact", &bare, "--format", "json"]);
    assert_eq!(code, 1);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(by_name(&v["properties"], "arrives")["system"], "under shield");
    assert_eq!(by_name(&v["properties"], "arrives")["holds"], false);
    for f in [spec, art, bare] {
        let _ = std::fs::remove_file(f);
    }
}

/// Re-seal an edited artifact as an attacker can (the content hash is public).
fn reseal_raw(mut a: safespec::runtime::artifact::Artifact, name: &str) -> String {
    a.content_sha256 = a.compute_hash().unwrap();
    let mut text = serde_json::to_string_pretty(&a).unwrap();
    text.push('\n');
    temp(name, &text)
}

#[test]
fn a_tampered_policy_is_refused_or_fails_the_gate() {
    use safespec::runtime::artifact::Safety;
    let (spec, art, a) = policy_artifact("tamper", r#"[{"state": {"s": 0}, "action": "go"}]"#);
    let policy_of = |a: &mut safespec::runtime::artifact::Artifact| {
        let Safety::Shield(shield) = &mut a.safety else { panic!() };
        shield.policy.as_mut().unwrap().rows.remove(0)
    };
    // Waiting instead of going: inside the shield, so it loads, but the deployed robot never
    // arrives and the gate says so (exit 1).
    let mut waits = a.clone();
    let mut row = policy_of(&mut waits);
    row.actions = vec![1];
    let Safety::Shield(shield) = &mut waits.safety else { panic!() };
    shield.policy.as_mut().unwrap().rows.push(row.clone());
    let path = reseal_raw(waits, "waits.json");
    let (code, out, err) = safespec(&["verify", &spec, "--artifact", &path, "--format", "json"]);
    assert_eq!(code, 1, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(by_name(&v["properties"], "arrives")["holds"], false);
    // An action the shield blocks there (the goal state allows only its unlabelled loop), a
    // broken distribution, a state the model never reaches: refused on load, exit 2.
    let mut attacks = Vec::new();
    let mut blocked = a.clone();
    let mut r = policy_of(&mut blocked);
    r.state = vec![1];
    let Safety::Shield(shield) = &mut blocked.safety else { panic!() };
    shield.policy.as_mut().unwrap().rows.push(r);
    attacks.push((blocked, "blocked"));
    let mut broken = a.clone();
    let mut r = policy_of(&mut broken);
    r.probabilities = vec![0.5];
    let Safety::Shield(shield) = &mut broken.safety else { panic!() };
    shield.policy.as_mut().unwrap().rows.push(r);
    attacks.push((broken, "broken"));
    for (attack, name) in attacks {
        let path = reseal_raw(attack, &format!("{name}.json"));
        let (code, _, err) = safespec(&["verify", &spec, "--artifact", &path]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains("safespec::A0007") || err.contains("safespec::E0515"), "{name}: {err}");
        let _ = std::fs::remove_file(&path);
    }
    for f in [spec, art] {
        let _ = std::fs::remove_file(f);
    }
}

#[test]
fn the_warehouse_ships_the_best_shield_for_its_bound_and_the_gate_passes() {
    // Issue 23's question, stated in the spec: collisions <= 0.05 under the deployed shield,
    // the dock reached with probability >= 0.939 there.
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warehouse.safe")).unwrap();
    let src = format!(
        "{src}\nshield {{\n  bound: 0.05\n  kind: best\n}}\n\nverify under shield {{\n  docks: Pmax(!unsafe U goal) >= 0.939\n  collides: Pmax(F unsafe) <= 0.05\n}}\n"
    );
    let spec = temp("warehouse.safe", &src);
    let art = temp("warehouse.json", "");
    let (code, _, err) = safespec(&["compile", &spec, "-o", &art]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("shield `best`") && err.contains("bound 0.05 (shield block)"), "{err}");
    let (code, out, err) = safespec(&["verify", &spec, "--artifact", &art, "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let docks = by_name(&v["properties"], "docks");
    assert_eq!(docks["system"], "under shield");
    let reach = docks["lower"].as_f64().unwrap();
    assert!(reach >= 0.939, "{docks}");
    let collides = by_name(&v["properties"], "collides");
    assert!(collides["upper"].as_f64().unwrap() <= 0.05, "{collides}");
    // No shield beats the LP's optimum (an upper bound on every policy's reach at this bound).
    let (_, lp, _) = safespec(&["pareto", &spec, "--bound", "0.05", "--format", "json"]);
    let lp: Value = serde_json::from_str(&lp).unwrap();
    assert!(reach <= lp["chosen"]["lp"]["reach"].as_f64().unwrap() + 1e-6, "{lp}");
    for f in [spec, art] {
        let _ = std::fs::remove_file(f);
    }
}

#[test]
fn the_discrete_search_reports_the_exact_constrained_answer_beside_its_own() {
    // The local search stops at about 0.869; the occupancy LP at the same bound (the shield
    // block's 0.05) proves more than 0.939 is reachable.
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/warehouse.safe")).unwrap();
    let spec = temp("search.safe", &format!("{src}\nshield {{\n  bound: 0.05\n}}\n"));
    let (code, out, err) = safespec(&["search", &spec, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["bound_source"], "shield block");
    let local = v["final"]["objective"].as_f64().unwrap();
    let c = &v["constrained"];
    assert_eq!(c["feasible"], true, "{c}");
    let exact = c["reach"].as_f64().unwrap();
    assert!(exact >= 0.939 && exact >= local, "LP {exact} vs local {local}");
    assert!(c["unsafe_probability"].as_f64().unwrap() <= 0.05);
    let _ = std::fs::remove_file(&spec);
}
