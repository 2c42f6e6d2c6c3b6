//! `safespec map --shard I/N` and `--merge`: shards put back together give the unsharded run's
//! stdout, CSV and SVG byte for byte, in any order; shards of another grid, mode or spec,
//! duplicates, gaps and broken files are refused (exit 2, coded, no output file).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SPEC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/specs/step_descent.safe");

fn safespec(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("safespec-map-shard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Write shards 1/n … n/n of `spec` on `grid` (extra args e.g. `--true`) and return their paths.
fn shards(spec: &str, grid: &str, extra: &[&str], n: usize, tag: &str) -> Vec<PathBuf> {
    (1..=n)
        .map(|i| {
            let path = tmp(&format!("{tag}-{i}of{n}.json"));
            let id = format!("{i}/{n}");
            let mut args = vec!["map", spec, "--grid", grid, "--shard", &id, "--out", s(&path)];
            args.extend_from_slice(extra);
            let out = safespec(&args);
            assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
            assert!(String::from_utf8_lossy(&out.stdout).starts_with(&format!("map shard {id}: state rows ")));
            path
        })
        .collect()
}

/// What a map run leaves: stdout (text then JSON), the CSV and the SVG.
type Outputs = (Vec<u8>, Vec<u8>, Vec<u8>);

/// The unsharded run's outputs and the merged run's, for these shard paths.
fn both(grid: &str, extra: &[&str], merged_from: &[PathBuf], tag: &str) -> (Outputs, Outputs) {
    let run = |merge: &[PathBuf], which: &str, format: &str| {
        let (csv, svg) = (tmp(&format!("{tag}-{which}-{format}.csv")), tmp(&format!("{tag}-{which}-{format}.svg")));
        let mut args = vec!["map", SPEC, "--grid", grid, "--format", format, "--out", s(&csv), "--svg", s(&svg)];
        args.extend_from_slice(extra);
        if !merge.is_empty() {
            args.push("--merge");
            args.extend(merge.iter().map(|p| s(p)));
        }
        let out = safespec(&args);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        (out.stdout, std::fs::read(&csv).unwrap(), std::fs::read(&svg).unwrap())
    };
    let mut stdout_single = Vec::new();
    let mut stdout_merged = Vec::new();
    let (mut files_single, mut files_merged) = (None, None);
    for format in ["text", "json"] {
        let a = run(&[], "single", format);
        let b = run(merged_from, "merged", format);
        stdout_single.extend(a.0);
        stdout_merged.extend(b.0);
        files_single = Some((a.1, a.2));
        files_merged = Some((b.1, b.2));
    }
    let (c1, s1) = files_single.unwrap();
    let (c2, s2) = files_merged.unwrap();
    ((stdout_single, c1, s1), (stdout_merged, c2, s2))
}

#[test]
fn merged_shards_equal_the_unsharded_map_byte_for_byte() {
    // 7 state rows in 3 shards (3, 2, 2 rows: uneven blocks), merged in a shuffled order.
    let mut parts = shards(SPEC, "7x4", &["--true"], 3, "true");
    parts.swap(0, 2);
    let (single, merged) = both("7x4", &["--true"], &parts, "true");
    assert!(!single.1.is_empty() && single.1.iter().filter(|&&b| b == b'\n').count() == 1 + 7 * 4);
    assert_eq!(single, merged);
    // More shards than rows: some shards are empty, the merge is the same.
    let parts = shards(SPEC, "2x3", &["--true"], 4, "empty");
    let (single, merged) = both("2x3", &["--true"], &parts, "empty");
    assert_eq!(single, merged);
    // The ensemble (every instance per cell, the verdict rule).
    let parts = shards(SPEC, "3x2", &[], 2, "ens");
    let (single, merged) = both("3x2", &[], &parts, "ens");
    assert_eq!(single, merged);
}

fn refused(args: &[&str], code: &str) {
    let out = safespec(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(code), "{args:?}: want {code}: {err}");
}

#[test]
fn bad_shards_and_bad_merges_are_refused_with_codes() {
    let parts = shards(SPEC, "4x2", &["--true"], 2, "bad");
    let (a, b) = (s(&parts[0]), s(&parts[1]));
    let out = tmp("bad-out.csv");
    let o = s(&out);
    // A missing shard, a duplicate, another grid, another mode.
    refused(&["map", SPEC, "--grid", "4x2", "--true", "--merge", a, "--out", o], "safespec::E0592");
    refused(&["map", SPEC, "--grid", "4x2", "--true", "--merge", a, a, b, "--out", o], "safespec::E0592");
    refused(&["map", SPEC, "--grid", "5x2", "--true", "--merge", a, b, "--out", o], "safespec::E0592");
    refused(&["map", SPEC, "--grid", "4x2", "--merge", a, b, "--out", o], "safespec::E0592");
    // Another spec: the same scene with one constant changed.
    let other = tmp("other.safe");
    let text = std::fs::read_to_string(SPEC).unwrap();
    let changed = text.replacen("verdict fraction >= 0.7", "verdict fraction >= 0.6", 1);
    assert_ne!(text, changed);
    std::fs::write(&other, changed).unwrap();
    refused(&["map", s(&other), "--grid", "4x2", "--true", "--merge", a, b, "--out", o], "safespec::E0592");
    // A broken file, a shard whose cells were cut, bad --shard values.
    let broken = tmp("broken.json");
    std::fs::write(&broken, "{ not json").unwrap();
    refused(&["map", SPEC, "--grid", "4x2", "--true", "--merge", s(&broken), b, "--out", o], "safespec::E0591");
    let cut = tmp("cut.json");
    let mut doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&parts[0]).unwrap()).unwrap();
    doc["cells"].as_array_mut().unwrap().pop();
    std::fs::write(&cut, doc.to_string()).unwrap();
    refused(&["map", SPEC, "--grid", "4x2", "--true", "--merge", s(&cut), b, "--out", o], "safespec::E0591");
    assert!(!out.exists(), "no output is left behind");
    for bad in ["0/2", "3/2", "x"] {
        refused(&["map", SPEC, "--grid", "4x2", "--shard", bad, "--out", o], "safespec::E0590");
    }
    assert!(!out.exists());
}
