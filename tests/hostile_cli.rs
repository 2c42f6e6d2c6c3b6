//! Hostile input through the CLI binary: nesting exactly at the limit goes through `check`,
//! `fmt`, `run` and `verify --prism` without crashing; one past it is exit 2 with a located
//! `safespec::E0003`; a syntax error at column 70 000 renders without panicking.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec::lang::nesting::{scan, Dialect};
use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).env("NO_COLOR", "1").output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp_file(name: &str, contents: &str) -> String {
    let dir = std::env::temp_dir().join(format!("safespec-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p.to_string_lossy().into_owned()
}

fn spec(pred: &str) -> String {
    format!("spec s\nstate x: int in [0, 1] init 0\naction a\ntransitions {{ [a] true -> (x' = 0) }}\nunsafe {pred}\n")
}

fn generate(kind: &str, n: usize) -> String {
    match kind {
        "parens" => spec(&format!("{}x{} > 5", "(".repeat(n), ")".repeat(n))),
        "sum" => spec(&format!("x{} > 5", " + x".repeat(n))),
        "neg" => spec(&format!("{}x > 5", "-".repeat(n))),
        "if" => spec(&format!("{}x > 5", "if x > 0 then x > 1 else ".repeat(n))),
        "call" => spec(&format!("{}x{} > 5", "abs(".repeat(n), ")".repeat(n))),
        _ => unreachable!(),
    }
}

fn prism(kind: &str, n: usize) -> String {
    let guard = match kind {
        "parens" => format!("{}x=0{}", "(".repeat(n), ")".repeat(n)),
        "sum" => format!("x{} < 5", " + x".repeat(n)),
        "neg" => format!("{}x < 5", "-".repeat(n)),
        "ternary" => format!("{}true", "x=0 ? true : ".repeat(n)),
        _ => unreachable!(),
    };
    format!("mdp\nmodule m\n x : [0..1] init 0;\n [a] {guard} -> 0.5 : (x'=0) + 0.5 : (x'=1);\nendmodule\nlabel \"bad\" = x=1;\n")
}

fn at_limit(src: impl Fn(usize) -> String, dialect: Dialect) -> usize {
    let mut n = 1;
    while scan(&src(n + 1), dialect).is_ok() {
        n += 1;
    }
    n
}

fn assert_no_crash(what: &str, code: i32, stderr: &str) {
    assert!((0..=2).contains(&code), "{what}: exit {code}\n{stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("overflow"), "{what}:\n{stderr}");
}

#[test]
fn specs_at_the_limit_pass_every_command_and_one_past_is_e0003() {
    for kind in ["parens", "sum", "neg", "if", "call"] {
        let n = at_limit(|n| generate(kind, n), Dialect::Spec);
        let ok = temp_file(&format!("{kind}_ok.safe"), &generate(kind, n));
        for args in [vec!["check", ok.as_str()], vec!["fmt", "--stdout", ok.as_str()], vec!["run", ok.as_str()]] {
            let (code, _, err) = safespec(&args);
            assert_no_crash(&format!("{kind} at {n}: {args:?}"), code, &err);
            assert!(!err.contains("E0003"), "{kind} at {n}: {args:?}\n{err}");
            if args[0] != "run" {
                assert_eq!(code, 0, "{kind} at {n}: {args:?}\n{err}");
            }
        }
        let past = temp_file(&format!("{kind}_past.safe"), &generate(kind, n + 1));
        for args in [vec!["check", past.as_str()], vec!["fmt", "--stdout", past.as_str()], vec!["run", past.as_str()]] {
            let (code, _, err) = safespec(&args);
            assert_eq!(code, 2, "{kind} past: {args:?}\n{err}");
            assert!(err.contains("safespec::E0003") && err.contains("help:"), "{kind} past: {args:?}\n{err}");
            assert!(err.contains(&format!("{past}:5:")), "{kind}: located on the unsafe line\n{err}");
        }
    }
}

#[test]
fn the_sizes_from_the_bug_report_exit_2() {
    for (kind, n) in [("parens", 5_000), ("sum", 7_000), ("neg", 10_000)] {
        let f = temp_file(&format!("{kind}_huge.safe"), &generate(kind, n));
        for args in [vec!["check", f.as_str()], vec!["fmt", "--stdout", f.as_str()]] {
            let (code, _, err) = safespec(&args);
            assert_eq!(code, 2, "{kind} {n}: {args:?}\n{err}");
            assert!(err.contains("safespec::E0003"), "{err}");
        }
        let m = temp_file(&format!("{kind}_huge.prism"), &prism(kind, n));
        let (code, _, err) = safespec(&["verify", "--prism", &m, "--label", "bad"]);
        assert_eq!(code, 2, "{kind} {n}\n{err}");
        assert!(err.contains("safespec::E0003"), "{err}");
    }
}

#[test]
fn prism_models_at_the_limit_verify_and_one_past_is_e0003() {
    for kind in ["parens", "sum", "neg", "ternary"] {
        let n = at_limit(|n| prism(kind, n), Dialect::Prism);
        let ok = temp_file(&format!("{kind}_ok.prism"), &prism(kind, n));
        let (code, _, err) = safespec(&["verify", "--prism", &ok, "--label", "bad"]);
        assert_no_crash(&format!("{kind} at {n}"), code, &err);
        assert!(!err.contains("E0003"), "{kind} at {n}\n{err}");
        let past = temp_file(&format!("{kind}_past.prism"), &prism(kind, n + 1));
        let (code, _, err) = safespec(&["verify", "--prism", &past, "--label", "bad"]);
        assert_eq!(code, 2, "{kind} past\n{err}");
        assert!(err.contains("safespec::E0003") && err.contains(&format!("{past}:4:")), "{kind} past\n{err}");
    }
}

#[test]
fn a_syntax_error_at_column_70000_renders_plainly() {
    let mut line = String::new();
    let mut i = 0;
    while line.len() < 70_000 {
        line.push_str(&format!("const c{i} = {i} "));
        i += 1;
    }
    line.push_str("const = 1");
    let src = format!("spec long\n{line}\n");
    let f = temp_file("long_line.safe", &src);
    let (code, out, err) = safespec(&["check", &f]);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty());
    assert!(!err.contains("panicked"), "{err}");
    let col = line.len() - "= 1".len() + 1;
    assert!(err.starts_with(&format!("{f}:2:{col}: safespec::E0001: error: syntax error")), "{}", &err[..err.len().min(300)]);
    assert!(err.contains("help:"), "{err}");
    assert!(err.len() < 2_000, "the long line is not echoed: {} bytes", err.len());
    // JSON output is unaffected.
    let (code, _, err) = safespec(&["check", "--error-format", "json", &f]);
    assert_eq!(code, 2);
    assert!(err.contains(&format!("\"column\":{col}")), "{err}");
}

#[test]
fn const_values_that_are_not_numbers_say_so() {
    let m = temp_file(
        "consts.prism",
        "mdp\nconst int N;\nmodule m\n x : [0..N] init 0;\n [a] x<N -> (x'=x+1);\nendmodule\nlabel \"bad\" = x=N;\n",
    );
    let (code, _, err) = safespec(&["verify", "--prism", &m, "--label", "bad", "--const", "N=abc"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("`abc` is not a number"), "{err}");
    let (code, _, err) = safespec(&["verify", "--prism", &m, "--label", "bad", "--const", "N=3"]);
    assert!(code == 0 || code == 1, "{err}");
}

#[test]
fn a_spec_with_a_byte_order_mark_checks() {
    let f = temp_file("bom.safe", &format!("\u{feff}{}", spec("x > 0")));
    let (code, out, err) = safespec(&["check", &f]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("ok:"), "{out}");
}
