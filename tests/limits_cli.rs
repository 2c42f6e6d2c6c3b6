#![allow(clippy::type_complexity)]
//! Sizes, numbers and files a user can hand the CLI, attacked one by one: every size limit at
//! its limit (accepted) and one past it (exit 2 with `safespec::E0530` before any work), every
//! kind of numeric flag given NaN, an infinity or a value out of range (exit 2 naming the flag
//! and the range, `safespec::E0533`), no writing command replacing one of its own inputs (the
//! same path, a symbolic link or a hard link: `safespec::E0531`, the input unchanged), `fmt`
//! keeping a file's mode and refusing a read-only one, `--state` given twice, and observations
//! outside the declared domain.
//!
//! Limits whose work at the limit would take long are tested at the limit with an input that
//! fails *after* the size checks (a missing file): the command must then fail on that file, not
//! on the size. Where the limit can be lowered (`compile --max-cells`), it is also tested with
//! a small limit end to end.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::{Path, PathBuf};
use std::process::Command;

const EGG: &str = "specs/egg_curling.safe";

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// A fresh directory for one test.
fn dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("safespec-limits-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(d: &Path, name: &str, text: &str) -> String {
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn missing(d: &Path) -> String {
    d.join("does-not-exist.json").to_str().unwrap().to_string()
}

fn strs(a: &[String]) -> Vec<&str> {
    a.iter().map(String::as_str).collect()
}

/// Exit 2 with `code` in the message, and no panic.
fn refused(args: &[&str], code: &str) -> String {
    let (rc, out, err) = safespec(args);
    assert_eq!(rc, 2, "{args:?}: exit {rc}\n{out}\n{err}");
    assert!(err.contains(code), "{args:?}: no {code}\n{err}");
    assert!(!err.contains("panicked"), "{args:?}\n{err}");
    err
}

/// Exit 2 for another reason than a limit (the size itself was accepted).
fn accepted_then_fails_on_the_file(args: &[&str]) {
    let (rc, _, err) = safespec(args);
    assert_eq!(rc, 2, "{args:?}\n{err}");
    assert!(!err.contains("E0530") && !err.contains("E0533"), "{args:?}: the size was refused\n{err}");
    assert!(err.contains("does-not-exist") || err.contains("cannot read"), "{args:?}: failed on something else\n{err}");
}

/// The egg-curling spec with `ensemble`, extra `param`s and `verify` lines replaced.
fn egg(params: &str, ensemble: &str, verify: &str) -> String {
    format!(
        "spec egg\nstate x: real in [0, 2] init 1\naction u: real in [0.1, 100]\nparam p: real in [0.5, 10] true 2\n{params}\
         dynamics {{ x' = x - max(0, ln(p * u)) }}\nunsafe fallen: x < 0\nreward 1 / (x' + 0.05)\n\
         ensemble {{ {ensemble} verdict all observation_noise 0.01 seed 1 }}\n\
         policy {{ theta th0 = -2, th1 = 0; u = exp(th0 + th1 * x) }}\nobjective maximize return horizon 1\nstart {{ x = 1 }}\n\
         verify {{ {verify} }}\n"
    )
}

#[test]
fn compile_cells_are_bounded_before_anything_is_allocated() {
    let d = dir("cells");
    let out = d.join("a.json");
    let out_s = out.to_str().unwrap();
    // The sizes of the bug report: refused at once, nothing written, for both tables (the
    // invariant one, compile's default, doubles every axis when it refines).
    for table in ["--one-step", "--invariant"] {
        for cells in ["4294967295", "20000000", "65537"] {
            let err = refused(&["compile", EGG, table, "--cells", cells, "-o", out_s], "safespec::E0530");
            assert!(err.contains(cells) && err.contains("65536") && err.contains("--max-cells"), "{err}");
            assert!(!out.exists());
        }
    }
    let err = refused(&["compile", EGG, "--cells", "32769", "-o", out_s], "safespec::E0530");
    assert!(err.contains("65538") && err.contains("refinement"), "{err}");
    // At the default limit the size is accepted: the command goes on and fails on the missing
    // observation file instead.
    accepted_then_fails_on_the_file(&["compile", EGG, "--one-step", "--cells", "65536", "--observations", &missing(&d), "-o", out_s]);
    accepted_then_fails_on_the_file(&["compile", EGG, "--cells", "32768", "--observations", &missing(&d), "-o", out_s]);
    // `--max-cells` raises it.
    accepted_then_fails_on_the_file(&[
        "compile",
        EGG,
        "--one-step",
        "--cells",
        "65537",
        "--max-cells",
        "65537",
        "--observations",
        &missing(&d),
    ]);
    // A lowered limit, end to end: at it, a table of exactly that many cells; one past, refused.
    let (rc, _, err) = safespec(&["compile", EGG, "--one-step", "--cells", "40", "--max-cells", "40", "-o", out_s]);
    assert_eq!(rc, 0, "{err}");
    let art: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(art["safety"]["cells"].as_array().unwrap().len(), 40, "{}", art["safety"]);
    std::fs::remove_file(&out).unwrap();
    let err = refused(&["compile", EGG, "--one-step", "--cells", "41", "--max-cells", "40", "-o", out_s], "safespec::E0530");
    assert!(err.contains("41") && err.contains("40"), "{err}");
    assert!(!out.exists());
    // The invariant table: 20 coarse cells refined to 40 (plus the two faces) fit a limit of 40.
    let (rc, _, err) = safespec(&["compile", EGG, "--cells", "20", "--max-cells", "40", "-o", out_s]);
    assert_eq!(rc, 0, "{err}");
    let art: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(art["safety"]["elements"].as_array().unwrap().len(), 42, "{}", art["safety"]);
    std::fs::remove_file(&out).unwrap();
    refused(&["compile", EGG, "--cells", "21", "--max-cells", "40", "-o", out_s], "safespec::E0530");
    assert!(!out.exists());
    refused(&["compile", EGG, "--cells", "0"], "safespec::E0533");
    refused(&["compile", EGG, "--max-cells", "0"], "safespec::E0533");
}

#[test]
fn held_out_grids_are_bounded_over_all_axes() {
    let d = dir("heldout");
    let art = missing(&d);
    // Egg curling has 2 axes (x, u): 1000 per axis = 10^6 points is the limit.
    accepted_then_fails_on_the_file(&["verify", EGG, "--artifact", &art, "--heldout-grid", "1000"]);
    let err = refused(&["verify", EGG, "--artifact", &art, "--heldout-grid", "1001"], "safespec::E0530");
    assert!(err.contains("1002001") && err.contains("1000000"), "{err}");
    refused(&["verify", EGG, "--artifact", &art, "--heldout-grid", "4294967295"], "safespec::E0530");
    refused(&["verify", EGG, "--artifact", &art, "--heldout-grid", "1"], "safespec::E0533");
    // Declared in the spec: located at the property, refused by every command, `check` included.
    let at = write(&d, "at.safe", &egg("", "p: grid 8", "h: heldout fn == 0 grid 1000"));
    let past = write(&d, "past.safe", &egg("", "p: grid 8", "h: heldout fn == 0 grid 1001"));
    let (rc, _, err) = safespec(&["check", &at]);
    assert_eq!(rc, 0, "{err}");
    accepted_then_fails_on_the_file(&["verify", &at, "--artifact", &art]);
    for args in [vec!["check", past.as_str()], vec!["verify", past.as_str(), "--artifact", &art], vec!["compile", past.as_str()]] {
        let err = refused(&args, "safespec::E0530");
        assert!(err.contains(&format!("{past}:12:")), "located at the property\n{err}");
    }
    // run's gate grid on the same axes.
    let err = refused(&["run", EGG, "--gate-grid", "1001"], "safespec::E0530");
    assert!(err.contains("--gate-grid"), "{err}");
    refused(&["run", EGG, "--gate-grid", "1"], "safespec::E0533");
}

#[test]
fn ensemble_instances_declared_in_the_spec_are_bounded() {
    let d = dir("instances");
    // 2^20 instances are the limit: `verify` of a continuous spec without an artifact loads
    // the spec (and its limits) and then stops, so the limit is seen without building them.
    let at = write(&d, "at.safe", &egg("param q: real in [0, 1]\n", "p: grid 1024 q: grid 1024", ""));
    let past = write(&d, "past.safe", &egg("param q: real in [0, 1]\n", "p: grid 1024 q: grid 1025", ""));
    let huge = write(&d, "huge.safe", &egg("", "p: grid 4000000000", ""));
    let (rc, _, err) = safespec(&["verify", &at]);
    assert_eq!(rc, 2, "{err}");
    assert!(err.contains("not yet supported for continuous specs") && !err.contains("E0530"), "{err}");
    for f in [&past, &huge] {
        for args in [vec!["check", f.as_str()], vec!["safe-actions", f.as_str(), "--state", "x=1"]] {
            let err = refused(&args, "safespec::E0530");
            assert!(err.contains("instances") && err.contains("1048576"), "{err}");
            assert!(err.contains(&format!("{f}:")), "located\n{err}");
        }
    }
}

#[test]
fn counts_of_every_command_hold_at_their_limit_and_fail_past_it() {
    let d = dir("counts");
    // The spec (or data) file is missing: a count the parser accepts ends on that file.
    let m = missing(&d);
    let out = d.join("o.csv");
    let out_s = out.to_str().unwrap();
    // (command line, the count's flag, its limit, its smallest valid value)
    let cases: Vec<(Vec<&str>, &str, u64, u64)> = vec![
        (vec!["verify", &m, "--artifact", &m], "--falsify", 1_000_000, 1),
        (vec!["search", &m], "--iterations", 10_000, 1),
        (vec!["run", &m], "--iterations", 10_000, 1),
        (vec!["run", &m], "--learn-iterations", 1_000, 0),
        (vec!["run", &m], "--gate-grid", 10_000, 2),
        (vec!["learn", &m, "--real", &m], "--iterations", 1_000, 0),
        (vec!["learn", &m, "--real", &m], "--grid", 10_000, 2),
        (vec!["learn", &m, "--real", &m], "--candidates", 100_000, 1),
        (vec!["learn", &m, "--real", &m], "--perturb", 100_000, 0),
        (vec!["learn", &m, "--real", &m], "--sweep-points", 100_000, 1),
        (vec!["learn", &m, "--real", &m], "--falsify", 1_000_000, 0),
        (vec!["learn", &m, "--real", &m], "--margin-k", 100_000, 2),
        (vec!["classifier", "train", "--data", &m, "--out", out_s], "--max-rank", 10_000, 1),
        (vec!["classifier", "train", "--data", &m, "--out", out_s], "--max-iter", 100_000, 1),
        (vec!["classifier", "train", "--data", &m, "--out", out_s], "--margin-k", 100_000, 2),
        (vec!["sample-observations", &m, "--out", out_s], "--count", 10_000_000, 1),
        (vec!["train", &m], "--episodes", 100_000, 1),
        (vec!["map", &m], "--threads", 1_024, 1),
        (vec!["verify", &m, "--artifact", &m], "--heldout-grid", 10_000, 2),
        (vec!["compile", &m], "--cells", u64::from(u32::MAX), 1),
    ];
    for (base, flag, limit, lowest) in cases {
        let with = |v: &str| {
            let mut a: Vec<String> = base.iter().map(|s| (*s).to_string()).collect();
            a.push(format!("{flag}={v}"));
            a
        };
        accepted_then_fails_on_the_file(&strs(&with(&limit.to_string())));
        accepted_then_fails_on_the_file(&strs(&with(&lowest.to_string())));
        let past = with(&(limit + 1).to_string());
        let err = refused(&strs(&past), "safespec::E0530");
        assert!(err.contains(&format!("limit of {limit}")) && err.contains(flag), "{past:?}\n{err}");
        if lowest > 0 {
            refused(&strs(&with(&(lowest - 1).to_string())), "safespec::E0533");
        }
        for bad in ["-1", "1.5", "NaN", "abc", "", "99999999999999999999999999"] {
            let code = if bad.starts_with('9') { "safespec::E0530" } else { "safespec::E0533" };
            refused(&strs(&with(bad)), code);
        }
    }
    assert!(!out.exists());
}

#[test]
fn map_grids_are_bounded_per_axis_and_in_all() {
    let d = dir("map");
    let m = missing(&d);
    accepted_then_fails_on_the_file(&["map", &m, "--grid", "500x500"]);
    accepted_then_fails_on_the_file(&["map", &m, "--grid", "2000x125"]);
    let err = refused(&["map", &m, "--grid", "501x500"], "safespec::E0530");
    assert!(err.contains("250000"), "{err}");
    refused(&["map", &m, "--grid", "2001x1"], "safespec::E0533");
    refused(&["map", &m, "--grid", "0x10"], "safespec::E0533");
    refused(&["map", &m, "--grid", "18446744073709551616x1"], "safespec::E0533");
}

#[test]
fn float_flags_refuse_nan_infinities_and_values_out_of_range() {
    let d = dir("floats");
    let m = missing(&d);
    let o = d.join("o").to_str().unwrap().to_string();
    let art = m.clone();
    // (command line before the flag, the flag, values refused, a value accepted, the range's words)
    let cases: Vec<(Vec<&str>, &str, Vec<&str>, &str, &str)> = vec![
        (vec!["classes", &m], "--bound", vec!["-0.1", "1.5"], "1", "[0, 1]"),
        (vec!["verify", EGG, "--artifact", &art], "--epsilon", vec!["0", "1", "-1e-6"], "0.5", "between 0 and 1"),
        (vec!["search", &m], "--noise", vec!["-0.01"], "0", "≥ 0"),
        (vec!["search", &m], "--noise-sigma", vec!["0", "-1"], "0.1", "> 0"),
        (vec!["search", &m, "--noise-sigma", "0.1"], "--confidence", vec!["0", "1", "1.01"], "0.99", "between 0 and 1"),
        (vec!["sample-observations", &m, "--count", "1", "--out", &o], "--noise", vec!["-1"], "0", "≥ 0"),
        (vec!["classifier", "train", "--data", &m, "--out", &o], "--gamma", vec!["0", "-1"], "0.5", "> 0"),
        (vec!["classifier", "train", "--data", &m, "--out", &o], "--c-unsafe", vec!["0"], "10", "> 0"),
        (vec!["classifier", "train", "--data", &m, "--out", &o], "--c-safe", vec!["-1"], "1", "> 0"),
        (vec!["classifier", "train", "--data", &m, "--out", &o], "--calibration", vec!["0.95", "-0.1"], "0", "[0, 0.9]"),
        (vec!["classifier", "train", "--data", &m, "--out", &o], "--margin-factor", vec!["-1"], "0", "≥ 0"),
        (vec!["classifier", "train", "--data", &m, "--out", &o], "--tol", vec!["0"], "1e-8", "> 0"),
        (vec!["classifier", "eval", "--model", &m, "--data", &m], "--fn-bound", vec!["0", "1"], "0.01", "between 0 and 1"),
        (vec!["learn", EGG, "--real", &m], "--gamma", vec!["0"], "1", "> 0"),
        (vec!["learn", EGG, "--real", &m], "--calibration", vec!["1"], "0.2", "[0, 0.9]"),
        (vec!["learn", EGG, "--real", &m], "--margin-factor", vec!["-0.5"], "1", "≥ 0"),
    ];
    for (base, flag, bad, good, range) in cases {
        for v in bad.iter().copied().chain(["NaN", "inf", "-inf", "1e999", "x"]) {
            let mut args = base.clone();
            let kv = format!("{flag}={v}");
            args.push(&kv);
            let err = refused(&args, "safespec::E0533");
            assert!(err.contains(flag), "{args:?}: the flag is not named\n{err}");
            if !["NaN", "inf", "-inf", "1e999", "x"].contains(&v) {
                assert!(err.contains(range), "{args:?}: the range is not named\n{err}");
            }
        }
        let mut args = base.clone();
        let kv = format!("{flag}={good}");
        args.push(&kv);
        accepted_then_fails_on_the_file(&args);
    }
}

/// The file's bytes and mode, to show that a refused command left it alone.
fn snapshot(p: &str) -> (Vec<u8>, u32) {
    use std::os::unix::fs::PermissionsExt;
    (std::fs::read(p).unwrap(), std::fs::metadata(p).unwrap().permissions().mode())
}

#[test]
fn fmt_keeps_the_mode_and_refuses_read_only_and_unparsable_files() {
    use std::os::unix::fs::PermissionsExt;
    let d = dir("fmt");
    let messy = "spec   s\nstate x: int in [0, 1] init 0\naction a\ntransitions {  [a] true -> (x' = 0) }\nunsafe   x > 0\n";
    // A writable file with unusual mode bits: formatted in place, mode kept.
    let f = write(&d, "mode.safe", messy);
    std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o640)).unwrap();
    let (rc, out, err) = safespec(&["fmt", &f]);
    assert_eq!(rc, 0, "{err}");
    assert!(out.contains("formatted"), "{out}");
    let (bytes, mode) = snapshot(&f);
    assert_ne!(bytes, messy.as_bytes());
    assert_eq!(mode & 0o777, 0o640);
    // Through a symbolic link: the target is formatted, the link stays a link.
    let target = write(&d, "target.safe", messy);
    let link = d.join("link.safe");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let (rc, _, err) = safespec(&["fmt", link.to_str().unwrap()]);
    assert_eq!(rc, 0, "{err}");
    assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    assert_eq!(std::fs::read(&target).unwrap(), bytes);
    // Read-only: refused, content and mode unchanged (also when run by root, who could write).
    for ro in [0o444, 0o400] {
        let f = write(&d, &format!("ro{ro:o}.safe"), messy);
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(ro)).unwrap();
        let before = snapshot(&f);
        let err = refused(&["fmt", &f], "safespec::E0532");
        assert!(err.contains("read-only") && err.contains(&f), "{err}");
        assert_eq!(snapshot(&f), before);
        // `--check` and `--stdout` write nothing, so a read-only file is fine for them.
        let (rc, _, err) = safespec(&["fmt", "--check", &f]);
        assert_eq!(rc, 1, "{err}");
        let (rc, out, err) = safespec(&["fmt", "--stdout", &f]);
        assert_eq!(rc, 0, "{err}");
        assert!(out.starts_with("spec s"));
    }
    // Unparsable: exit 2, nothing written, no temporary file left.
    let bad = write(&d, "bad.safe", "spec s\nstate x: int in [0, 1 init 0\n");
    let before = snapshot(&bad);
    let (rc, _, _) = safespec(&["fmt", &bad]);
    assert_eq!(rc, 2);
    assert_eq!(snapshot(&bad), before);
    let left: Vec<_> =
        std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n.to_string_lossy().contains("tmp")).collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn no_command_writes_over_one_of_its_inputs() {
    let d = dir("overwrite");
    let spec_text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(EGG)).unwrap();
    let spec = write(&d, "egg.safe", &spec_text);
    let prism = write(&d, "m.prism", "mdp\nmodule m\n x : [0..1] init 0;\n [a] true -> (x'=1);\nendmodule\nlabel \"bad\" = x=1;\n");
    let data = write(&d, "data.csv", "x,u,label\n1,1,safe\n0,2,unsafe\n");
    let obs = write(&d, "obs.csv", "x,u,x_next\n1,0.2,1\n");
    let link = d.join("link.safe");
    std::os::unix::fs::symlink(&spec, &link).unwrap();
    let hard = d.join("hard.safe");
    std::fs::hard_link(&spec, &hard).unwrap();
    let (link, hard) = (link.to_str().unwrap().to_string(), hard.to_str().unwrap().to_string());
    // A spec file named like one of `run --out DIR`'s outputs.
    let run_dir = d.join("run");
    std::fs::create_dir_all(&run_dir).unwrap();
    let in_run_dir = write(&run_dir, "report.json", &spec_text);
    let run_dir = run_dir.to_str().unwrap().to_string();
    // Operator data named like another of them.
    let run_dir2 = d.join("run2");
    std::fs::create_dir_all(&run_dir2).unwrap();
    let run_policy = write(&run_dir2, "policy.json", "x,u\n1,0.2\n");
    let run_dir2 = run_dir2.to_str().unwrap().to_string();
    let twice = d.join("twice.svg").to_str().unwrap().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["compile", &spec, "-o", &spec], &spec),
        (vec!["compile", &spec, "-o", &link], &spec),
        (vec!["compile", &spec, "-o", &hard], &spec),
        (vec!["compile", &spec, "--observations", &obs, "-o", &obs], &obs),
        (vec!["run", &in_run_dir, "--out", &run_dir], &in_run_dir),
        (vec!["run", &spec, "--real", &run_policy, "--out", &run_dir2], &run_policy),
        (vec!["search", &spec, "--out", &hard], &spec),
        (vec!["search", &spec, "--observations", &obs, "--out", &obs], &obs),
        (vec!["sample-observations", &spec, "--count", "3", "--out", &link], &spec),
        (vec!["map", &spec, "--out", &spec], &spec),
        (vec!["map", &spec, "--svg", &hard], &spec),
        (vec!["train", &spec, "--svg", &spec], &spec),
        (vec!["learn", &spec, "--real", &obs, "--out", &obs], &obs),
        (vec!["learn", &spec, "--real", &obs, "--svg", &link], &spec),
        (vec!["learn", &spec, "--real", &obs, "--out", &twice, "--svg", &twice], &obs),
        (vec!["classifier", "train", "--data", &data, "--out", &data], &data),
        (vec!["import", &prism, "-o", &prism], &prism),
    ];
    for (args, input) in cases {
        let before = snapshot(input);
        let err = refused(&args, "safespec::E0531");
        assert!(err.contains("refusing to write over"), "{args:?}\n{err}");
        assert_eq!(snapshot(input), before, "{args:?} changed {input}");
    }
    assert!(!Path::new(&twice).exists());
    // The gate's signature may not land on the spec, the artifact or a key (its own check).
    let art = d.join("a.json").to_str().unwrap().to_string();
    let (rc, _, err) = safespec(&["compile", &spec, "-o", &art]);
    assert_eq!(rc, 0, "{err}");
    let keys = d.join("keys");
    let (rc, _, err) = safespec(&["keygen", "--out", keys.to_str().unwrap()]);
    assert_eq!(rc, 0, "{err}");
    let key = keys.join("safespec.key").to_str().unwrap().to_string();
    for target in [&spec, &art, &key] {
        let before = snapshot(target);
        let (rc, _, err) = safespec(&["verify", &spec, "--artifact", &art, "--sign", &key, "--signature", target]);
        assert_eq!(rc, 2, "--signature {target}\n{err}");
        assert_eq!(snapshot(target), before);
    }
}

#[test]
fn state_assignments_name_each_variable_once() {
    let two = ["x=1,x=2", "x=1, x=1"];
    for s in two {
        let err = refused(&["safe-actions", EGG, "--state", s], "given twice");
        assert!(err.contains("`x`"), "{err}");
        refused(&["simulate", EGG, "--state", s, "--action", "u=1"], "given twice");
    }
    refused(&["safe-actions", EGG, "--state", "x=1", "--state", "x=1.5"], "given twice");
    refused(&["simulate", EGG, "--state", "x=1", "--action", "u=1,u=2"], "given twice");
    refused(&["safe-actions", EGG, "--state", "x=1", "--near", "u=1", "--near", "u=3"], "given twice");
    // Unknown names list the spec's; a value outside the domain says the domain.
    let err = refused(&["safe-actions", EGG, "--state", "y=1"], "unknown state variable `y`");
    assert!(err.contains("x"), "{err}");
    let err = refused(&["simulate", EGG, "--state", "x=1", "--action", "v=1"], "unknown action `v`");
    assert!(err.contains("u"), "{err}");
    refused(&["safe-actions", EGG, "--state", "x=2.5"], "outside its declared domain [0, 2]");
    refused(&["simulate", EGG, "--state", "x=1"], "no value for action `u`");
    // A state without `init` must be given.
    let d = dir("state");
    let f = write(&d, "noinit.safe", &egg("", "p: grid 4", "").replace("init 1", ""));
    refused(&["safe-actions", &f], "no value for state variable `x`");
}

#[test]
fn observations_outside_the_declared_domain_are_refused_at_their_row() {
    let d = dir("obs");
    let ok = write(&d, "ok.csv", "x,u,x_next\n1,0.2,1\n1.5,0.3,1.5\n");
    let (rc, out, err) = safespec(&["prune", EGG, "--observations", &ok]);
    assert_eq!(rc, 0, "{err}");
    assert!(out.contains("observations: 2"), "{out}");
    for (name, rows, line, what) in [
        ("state_high.csv", "x,u,x_next\n1,0.2,1\n5,0.2,5\n", 3, "state x=5 is outside its declared domain [0, 2]"),
        ("state_low.csv", "x,u,x_next\n-0.5,0.2,-0.5\n", 2, "state x=-0.5 is outside"),
        ("action.csv", "x,u,x_next\n1,0.2,1\n1,0.2,1\n1,1000,0\n", 4, "action u=1000 is outside its declared range [0.05, 100]"),
    ] {
        let f = write(&d, name, rows);
        for args in [vec!["prune", EGG, "--observations", &f], vec!["safe-actions", EGG, "--state", "x=1", "--observations", &f]] {
            let err = refused(&args, &format!("{f}:{line}:"));
            assert!(err.contains(what), "{args:?}\n{err}");
        }
    }
    // The same in JSON.
    let j = write(&d, "obs.json", "[{\"x\": 1, \"u\": 0.2, \"x_next\": 1}, {\"x\": 3, \"u\": 0.2, \"x_next\": 3}]");
    refused(&["prune", EGG, "--observations", &j], "state x=3 is outside its declared domain");
}
