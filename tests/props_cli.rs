//! `verify --prism MODEL --prop … --props FILE` through the binary, on small models whose
//! answers are computed by hand below: F, G and U with and without step bounds, `=?` queries,
//! thresholds deciding the exit code (0 holds, 1 violated or undecided), several initial
//! states, rewards, DTMC `P=?`, and malformed properties (exit 2, located, coded).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).env("NO_COLOR", "1").output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp_file(name: &str, contents: &str) -> String {
    let dir = std::env::temp_dir().join(format!("safespec-props-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p.to_string_lossy().into_owned()
}

/// From x=0: action `a` goes to the goal x=1 or to x=2 (which returns to 0 or crashes, x=3),
/// each with probability 1/2; action `b` crashes. By hand, from x=0:
/// Pmax(F goal) = 2/3 (always a: p = 1/2 + p/4), Pmin(F goal) = 0 (b);
/// Pmax(F crash) = 1, Pmin(F crash) = 1/3 (q = 1/4 + q/4);
/// Pmax(F<=1 goal) = Pmax(F<=2 goal) = 1/2, Pmax(F<=3 goal) = 5/8;
/// Pmax(G !crash) = 1 − Pmin(F crash) = 2/3; Pmax(G<=2 !crash) = 1 − 1/4 = 3/4;
/// Rmin(F crash) with one per step = 1 (b); Rmax(F crash) = inf (a scheduler that misses).
const MDP: &str = "mdp
const int K = 2;
module m
  x : [0..3] init 0;
  [a] x=0 -> 0.5:(x'=1) + 0.5:(x'=2);
  [b] x=0 -> (x'=3);
  [] x=1 -> (x'=1);
  [] x=2 -> 0.5:(x'=0) + 0.5:(x'=3);
  [] x=3 -> (x'=3);
endmodule
label \"crash\" = x=3;
label \"goal\" = x=1;
rewards \"steps\"
  true : 1;
endrewards
";

fn json(out: &str) -> serde_json::Value {
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn value(p: &serde_json::Value) -> f64 {
    p["value"].as_f64().unwrap_or_else(|| panic!("no value: {p}"))
}

#[test]
fn queries_match_the_hand_computed_values() {
    let m = temp_file("m.prism", MDP);
    let props = [
        (r#"Pmax=? [ F "goal" ]"#, 2.0 / 3.0),
        (r#"Pmin=? [ F "goal" ]"#, 0.0),
        (r#"Pmax=? [ F "crash" ]"#, 1.0),
        (r#"Pmin=? [ F "crash" ]"#, 1.0 / 3.0),
        (r#"Pmax=? [ F<=1 "goal" ]"#, 0.5),
        (r#"Pmax=? [ F<=K "goal" ]"#, 0.5),
        (r#"Pmax=? [ F<K+2 "goal" ]"#, 0.625),
        (r#"Pmax=? [ !"crash" U<=3 "goal" ]"#, 0.625),
        (r#"Pmax=? [ x!=2 U "goal" ]"#, 0.5),
        (r#"Pmax=? [ G !"crash" ]"#, 2.0 / 3.0),
        (r#"Pmin=? [ G !"crash" ]"#, 0.0),
        (r#"Pmax=? [ G<=2 x!=3 ]"#, 0.75),
        (r#"Rmin=? [ F "crash" ]"#, 1.0),
        (r#"R{"steps"}min=? [ F "crash" ]"#, 1.0),
    ];
    let mut args = vec!["verify", "--prism", &m, "--format", "json"];
    for (p, _) in &props {
        args.extend(["--prop", p]);
    }
    let (code, out, err) = safespec(&args);
    assert_eq!(code, 0, "{out}{err}");
    let r = json(&out);
    assert_eq!(r["states"], 4);
    let got = r["properties"].as_array().unwrap();
    assert_eq!(got.len(), props.len());
    for ((text, want), p) in props.iter().zip(got) {
        assert_eq!(p["property"], *text);
        let (lo, hi) = (p["lower"].as_f64().unwrap(), p["upper"].as_f64().unwrap());
        assert!(lo <= *want + 1e-12 && *want <= hi + 1e-12, "{text}: [{lo}, {hi}] misses {want}");
        assert!((value(p) - want).abs() < 1e-6, "{text}: {p}");
        assert_ne!(p["status"], "unknown", "{text}");
        assert!(p.get("holds").is_none(), "{text}");
        assert_eq!(p["initial_states"], 1);
    }
    // Exact where no rounding happens: graph answers and dyadic step-bounded ones.
    assert_eq!(got[1]["status"], "exact");
    assert_eq!(got[6]["status"], "exact");
    assert_eq!(got[11]["status"], "exact");
    // The expected reward of a scheduler that may never crash is infinite.
    let (code, out, err) = safespec(&["verify", "--prism", &m, "--prop", r#"Rmax=? [ F "crash" ]"#]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("inf (exact)"), "{out}");
}

#[test]
fn thresholds_decide_the_exit_code() {
    let m = temp_file("t.prism", MDP);
    // On an MDP `P<=b` is Pmax <= b and `P>=b` is Pmin >= b.
    let holds = [r#"P<=0.7 [ F "goal" ]"#, r#"P>=0.3 [ F "crash" ]"#, r#"P<1 [ G<=2 x!=3 ]"#, r#"R>=0.99 [ F "crash" ]"#];
    for p in holds {
        let (code, out, err) = safespec(&["verify", "--prism", &m, "--prop", p]);
        assert_eq!(code, 0, "{p}: {out}{err}");
        assert!(out.contains("holds"), "{p}: {out}");
    }
    let fails = [r#"P>=0.5 [ F "goal" ]"#, r#"P<0.6 [ F "goal" ]"#, r#"P>0 [ G !"crash" ]"#, r#"Pmin>=0.5 [ F "crash" ]"#];
    for p in fails {
        let (code, out, err) = safespec(&["verify", "--prism", &m, "--prop", p]);
        assert_eq!(code, 1, "{p}: {out}{err}");
        assert!(out.contains("VIOLATED"), "{p}: {out}");
    }
    // One failing property among holding ones fails the run; JSON says which.
    let (code, out, _) = safespec(&["verify", "--prism", &m, "--format", "json", "--prop", holds[0], "--prop", fails[0]]);
    assert_eq!(code, 1);
    let r = json(&out);
    assert_eq!(r["properties"][0]["holds"], true);
    assert_eq!(r["properties"][1]["holds"], false);
}

#[test]
fn a_threshold_the_bounds_straddle_is_undecided_and_exit_1() {
    // Pmax(F goal) = 2/3 exactly, but the threshold 2/3 is the double just below it, and the
    // sound bounds contain both: neither "holds" nor "violated" is proven.
    let m = temp_file("u.prism", MDP);
    let (code, out, err) = safespec(&["verify", "--prism", &m, "--prop", r#"P<=2/3 [ F "goal" ]"#]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("unknown ["), "{out}");
    let (_, out, _) = safespec(&["verify", "--prism", &m, "--format", "json", "--prop", r#"P<=2/3 [ F "goal" ]"#]);
    assert_eq!(json(&out)["properties"][0]["holds"], serde_json::Value::Null);
}

#[test]
fn several_initial_states_take_the_extreme_in_the_property_direction() {
    // From x=2: Pmax(F goal) = 1/2 · 2/3 = 1/3, Pmin(F crash) = 1/2 + 1/2 · 1/3 = 2/3.
    let src = MDP.replace("x : [0..3] init 0;", "x : [0..3];").replace("endmodule", "endmodule\ninit x=0 | x=2 endinit");
    let m = temp_file("i.prism", &src);
    let (code, out, err) = safespec(&[
        "verify",
        "--prism",
        &m,
        "--format",
        "json",
        "--prop",
        r#"Pmax=? [ F "goal" ]"#,
        "--prop",
        r#"Pmin=? [ F "crash" ]"#,
        "--prop",
        r#"P>=0.5 [ F "crash" ]"#,
        "--prop",
        r#"P<=0.5 [ F "goal" ]"#,
    ]);
    assert_eq!(code, 1, "{out}{err}");
    let r = json(&out);
    let p = r["properties"].as_array().unwrap();
    assert!((value(&p[0]) - 2.0 / 3.0).abs() < 1e-6, "{}", p[0]);
    assert!((value(&p[1]) - 1.0 / 3.0).abs() < 1e-6, "{}", p[1]);
    // Thresholds must hold in every initial state: the worst one decides.
    assert_eq!(p[2]["holds"], false);
    assert_eq!(p[3]["holds"], false);
    assert_eq!(p[0]["initial_states"], 2);
}

#[test]
fn props_files_with_names_consts_labels_and_comments() {
    let m = temp_file("f.prism", MDP);
    let props = temp_file(
        "f.props",
        "// a properties file\nconst int T;\nconst double b = 0.7;\nlabel \"risky\" = x=2;\n\
         \"reach\": Pmax=? [ F<=T \"goal\" ];\n\"avoid\": P<=b [ !\"risky\" U \"goal\" ]\nPmin=? [ F \"crash\" | \"risky\" ]\n",
    );
    let (code, out, err) = safespec(&["verify", "--prism", &m, "--props", &props, "--const", "T=3", "--format", "json"]);
    assert_eq!(code, 0, "{out}{err}");
    let r = json(&out);
    let p = r["properties"].as_array().unwrap();
    assert_eq!(p.len(), 3);
    assert_eq!(p[0]["name"], "reach");
    assert_eq!(value(&p[0]), 0.625);
    assert_eq!(p[1]["holds"], true);
    assert!((value(&p[1]) - 0.5).abs() < 1e-9);
    assert!(p[2].get("name").is_none());
    assert!((value(&p[2]) - 0.5).abs() < 1e-9, "{}", p[2]);
    assert!(p[1]["at"].as_str().unwrap().ends_with("f.props:6:1"), "{}", p[1]["at"]);
    // The text output: one line per property.
    let (code, out, _) = safespec(&["verify", "--prism", &m, "--props", &props, "--const", "T=3"]);
    assert_eq!(code, 0);
    assert_eq!(out.lines().count(), 4, "{out}");
    assert!(out.contains("\"reach\": Pmax=? [ F<=T \"goal\" ]") && out.contains("0.625 (exact)"), "{out}");
    // Without T the constant has no value: a located error.
    let (code, _, err) = safespec(&["verify", "--prism", &m, "--props", &props]);
    assert_eq!(code, 2);
    assert!(err.contains("f.props:2:1") && err.contains("safespec::E0586") && err.contains("--const T=VALUE"), "{err}");
}

#[test]
fn dtmcs_take_plain_p_queries_and_mdps_refuse_them() {
    let d =
        temp_file("d.prism", "dtmc\nmodule d\n s : [0..2] init 0;\n [] s=0 -> 0.25:(s'=1) + 0.75:(s'=2);\n [] s>0 -> true;\nendmodule\n");
    let (code, out, err) = safespec(&["verify", "--prism", &d, "--format", "json", "--prop", "P=? [ F s=1 ]", "--prop", "P>0.2 [ F s=1 ]"]);
    assert_eq!(code, 0, "{out}{err}");
    let r = json(&out);
    assert!((value(&r["properties"][0]) - 0.25).abs() < 1e-12, "{out}");
    assert_ne!(r["properties"][0]["status"], "unknown");
    assert_eq!(r["properties"][1]["holds"], true);
    let m = temp_file("p.prism", MDP);
    let (code, _, err) = safespec(&["verify", "--prism", &m, "--prop", "P=? [ F x=1 ]"]);
    assert_eq!(code, 2);
    assert!(err.contains("--prop 1:1:1") && err.contains("safespec::E0584") && err.contains("Pmax=?"), "{err}");
}

#[test]
fn malformed_and_refused_properties_are_located_coded_errors() {
    let m = temp_file("e.prism", MDP);
    let cases = [
        (r#"Pmax=? [ F "goal" "#, "--prop 1:1:8", "E0580"),
        (r#"R{"steps"}max=? [ C<=5 ]"#, "--prop 1:1:19", "E0581"),
        (r#"Pmax=? [ X "goal" ]"#, "--prop 1:1:10", "E0581"),
        (r#"Pmax=? [ F P>0.5 [ F "goal" ] ]"#, "--prop 1:1:12", "E0582"),
        (r#"Pmax=? [ F>=2 "goal" ]"#, "--prop 1:1:11", "E0583"),
        (r#"Pmax=? [ F "nowhere" ]"#, "--prop 1:1:12", "E0585"),
        (r#"Pmax=? [ F y=1 ]"#, "--prop 1:1:12", "E0585"),
        (r#"R{"time"}min=? [ F "goal" ]"#, "--prop 1:1:3", "E0585"),
        (r#"Pmax=? [ F<=1.5 "goal" ]"#, "--prop 1:1:13", "E0586"),
        (r#"P>=1.5 [ F "goal" ]"#, "--prop 1:1:4", "E0586"),
        (r#"Pmax=? [ F "init" ]"#, "--prop 1:1:12", "E0587"),
        ("filter(max, P=? [ F x=1 ])", "--prop 1:1:1", "E0581"),
    ];
    for (p, place, code) in cases {
        let (exit, out, err) = safespec(&["verify", "--prism", &m, "--prop", p]);
        assert_eq!(exit, 2, "{p}: {out}{err}");
        assert!(out.is_empty(), "{p}: {out}");
        assert!(err.contains(&format!("{place}: error: safespec::{code}")), "{p}: {err}");
    }
    // A props file: the place is in the file.
    let props = temp_file("bad.props", "Pmax=? [ F \"goal\" ]\n\n  Pmin=? [ F \"goal\" U x=1 ]\n");
    let (exit, _, err) = safespec(&["verify", "--prism", &m, "--props", &props]);
    assert_eq!(exit, 2);
    assert!(err.contains("bad.props:3:") && err.contains("safespec::E0580"), "{err}");
    // An empty file has nothing to check.
    let empty = temp_file("empty.props", "// nothing\n");
    let (exit, _, err) = safespec(&["verify", "--prism", &m, "--props", &empty]);
    assert_eq!(exit, 2);
    assert!(err.contains("safespec::E0588"), "{err}");
}

#[test]
fn label_shorthands_are_unchanged_and_exclusive_with_props() {
    let m = temp_file("s.prism", MDP);
    let (code, out, err) = safespec(&["verify", "--prism", &m, "--label", "crash", "--goal", "goal"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("Pmax(F \"crash\")"), "{out}");
    let (code, _, _) = safespec(&["verify", "--prism", &m, "--label", "crash", "--prop", r#"Pmax=? [ F "goal" ]"#]);
    assert_eq!(code, 2);
    // --prism still needs something to check.
    let (code, _, _) = safespec(&["verify", "--prism", &m]);
    assert_eq!(code, 2);
}
