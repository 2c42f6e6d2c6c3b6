//! Golden diagnostics: every `tests/golden/*.safe` is checked through the CLI and its stderr is
//! compared with `tests/golden/NAME.stderr`. Run with `SAFESPEC_BLESS=1` to (re)write the expected
//! files after a deliberate change, then review the diff.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec::lang::Code;
use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

fn check(path: &str) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec"))
        .args(["check", path])
        .env("NO_COLOR", "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run safespec");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn golden_diagnostics() {
    let bless = std::env::var_os("SAFESPEC_BLESS").is_some();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let mut files: Vec<_> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "safe")).collect();
    files.sort();
    assert!(files.len() >= 30, "the corpus needs at least 30 bad specs, found {}", files.len());
    let mut seen_codes = BTreeSet::new();
    let mut failures = Vec::new();
    for f in &files {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let rel = format!("tests/golden/{name}.safe");
        let (code, stdout, stderr) = check(&rel);
        assert!(!stderr.contains("panicked"), "{rel}: panic\n{stderr}");
        // Every expected code is in the name: E0302_init_out_of_range expects E0302.
        let expected_code = name.split('_').next().unwrap_or("");
        let is_warning = expected_code.starts_with('W');
        if is_warning {
            assert_eq!(code, 0, "{rel}: warnings alone must not fail the check");
            assert!(stdout.contains(&format!("ok: {rel}")), "{rel}: stdout {stdout}");
        } else {
            assert_eq!(code, 2, "{rel}: invalid specs exit 2\n{stderr}");
            assert!(stdout.is_empty(), "{rel}: nothing on stdout for an invalid spec");
        }
        if expected_code.starts_with('E') || is_warning {
            assert!(stderr.contains(&format!("safespec::{expected_code}")), "{rel}: expected code {expected_code}\n{stderr}");
        }
        if expected_code != "E0002" {
            assert!(stderr.contains(&format!("[{rel}:")), "{rel}: expected a file:line:col location\n{stderr}");
        }
        assert!(stderr.contains("help:"), "{rel}: expected a help line\n{stderr}");
        for c in Code::ALL {
            if stderr.contains(c.as_str()) {
                seen_codes.insert(c);
            }
        }
        let expected_path = dir.join(format!("{name}.stderr"));
        if bless {
            std::fs::write(&expected_path, &stderr).unwrap();
        } else {
            let expected = std::fs::read_to_string(&expected_path).unwrap_or_default();
            if expected != stderr {
                failures.push(format!("--- {rel}: expected\n{expected}\n--- got\n{stderr}"));
            }
        }
    }
    assert!(failures.is_empty(), "{} golden mismatch(es) (SAFESPEC_BLESS=1 to update):\n{}", failures.len(), failures.join("\n"));
    let missing: Vec<_> = Code::ALL.iter().filter(|c| !seen_codes.contains(c)).map(|c| c.as_str()).collect();
    assert!(missing.is_empty(), "codes without a golden test: {missing:?}");
}

#[test]
fn json_error_format_is_one_object_per_line() {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec"))
        .args(["check", "--error-format", "json", "tests/golden/many_errors.safe"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let text = String::from_utf8(out.stderr).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 4, "all errors of the file are reported: {text}");
    for l in lines {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        for k in ["file", "code", "severity", "message", "line", "column", "help"] {
            assert!(v.get(k).is_some(), "missing {k} in {l}");
        }
        assert!(v["line"].as_u64().unwrap() >= 1);
    }
}

#[test]
fn example_specs_check_ok() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("specs");
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "safe") {
            let rel = format!("specs/{}", p.file_name().unwrap().to_string_lossy());
            let (code, stdout, stderr) = check(&rel);
            assert_eq!(code, 0, "{rel}:\n{stderr}");
            assert_eq!(stdout, format!("ok: {rel}\n"));
            assert!(stderr.is_empty(), "{rel} has warnings:\n{stderr}");
            n += 1;
        }
    }
    assert!(n >= 4);
}
