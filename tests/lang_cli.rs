//! CLI behaviour of `check` and `fmt`: exit codes, stdout/stderr split, files never half-written.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::io::Write;
use std::process::{Command, Stdio};

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp_file(name: &str, contents: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("safespec-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p
}

#[test]
fn help_lists_subcommands() {
    let (code, out, _) = safespec(&["--help"]);
    assert_eq!(code, 0);
    for sub in ["check", "fmt"] {
        assert!(out.contains(sub), "--help should mention {sub}:\n{out}");
    }
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(safespec(&["check"]).0, 2);
    assert_eq!(safespec(&["no-such-command"]).0, 2);
}

#[test]
fn missing_file_is_e0002() {
    let (code, out, err) = safespec(&["check", "does/not/exist.safe"]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(err.contains("safespec::E0002"), "{err}");
}

#[test]
fn check_reports_good_and_bad_files_together() {
    let (code, out, err) = safespec(&["check", "specs/egg_table.safe", "tests/golden/E0304_probability_sum.safe"]);
    assert_eq!(code, 2);
    assert_eq!(out, "ok: specs/egg_table.safe\n");
    assert!(err.contains("safespec::E0304"));
}

#[test]
fn check_reads_stdin() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_safespec"))
        .args(["check", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/specs/cliff_grid.safe")).unwrap().as_slice())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(String::from_utf8_lossy(&out.stdout), "ok: -\n");
}

#[test]
fn example_specs_are_canonically_formatted() {
    let (code, out, err) =
        safespec(&["fmt", "--check", "specs/egg_table.safe", "specs/cliff_grid.safe", "specs/egg_curling.safe", "specs/step_descent.safe"]);
    assert_eq!(code, 0, "{out}{err}");
}

#[test]
fn fmt_rewrites_and_check_detects() {
    let messy = "spec  s\n// keep me\nstate b:bool   init false\naction go\ntransitions{[go] !b->(b'=true)}\nunsafe b // trailing\n";
    let p = temp_file("messy.safe", messy);
    let path = p.to_str().unwrap();
    let (code, out, _) = safespec(&["fmt", "--check", path]);
    assert_eq!(code, 1);
    assert!(out.contains("would reformat"));
    assert_eq!(std::fs::read_to_string(&p).unwrap(), messy, "--check never writes");
    let (code, _, err) = safespec(&["fmt", path]);
    assert_eq!(code, 0, "{err}");
    let formatted = std::fs::read_to_string(&p).unwrap();
    assert!(formatted.contains("// keep me") && formatted.contains("unsafe b // trailing"), "{formatted}");
    assert!(formatted.contains("  [go] !b -> (b' = true)"), "{formatted}");
    assert_eq!(safespec(&["fmt", "--check", path]).0, 0);
    assert_eq!(safespec(&["check", path]).0, 0);
}

#[test]
fn fmt_leaves_unparsable_files_alone() {
    let bad = "spec s\nstate x: real in [0, 1\n";
    let p = temp_file("bad.safe", bad);
    let (code, _, err) = safespec(&["fmt", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("safespec::E0001"));
    assert_eq!(std::fs::read_to_string(&p).unwrap(), bad);
    let leftovers: Vec<_> = std::fs::read_dir(p.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("safespec-tmp"))
        .collect();
    assert!(leftovers.is_empty());
}
