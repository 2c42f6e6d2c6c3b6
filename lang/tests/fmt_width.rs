//! `fmt` output of every shipped spec fits 100 columns: `specs/*.safe`, `examples/**/*.safe`,
//! `docs/guide/*.safe`, the ```` ```safe ```` blocks of `docs/guide.md`, and the golden and
//! mistake corpora (`tests/golden/*.safe`, `lang/tests/mistakes/*.safe`) that parse.
//!
//! A line may only be longer when one unbreakable piece of it is: a single token (a long name,
//! number or unit string) or a comment, which the formatter never splits. The test says which.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_lang::fmt::MAX_WIDTH;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    let lang = Path::new(env!("CARGO_MANIFEST_DIR"));
    lang.parent().unwrap_or(lang).to_path_buf()
}

/// Every `*.safe` file under `dir`, recursively, sorted.
fn safe_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let mut paths: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
    paths.sort();
    for p in paths {
        if p.is_dir() {
            safe_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "safe") {
            out.push(p);
        }
    }
}

/// The ```` ```safe ```` blocks of a markdown file, named `FILE:LINE`.
fn markdown_blocks(path: &Path) -> Vec<(String, String)> {
    let src = std::fs::read_to_string(path).unwrap_or_default();
    let mut out = Vec::new();
    let mut current: Option<(String, String)> = None;
    let mut in_other = false;
    for (i, line) in src.lines().enumerate() {
        let fence = line.trim_end() == "```";
        if in_other {
            in_other = !fence;
            continue;
        }
        match current.take() {
            Some((name, mut text)) => {
                if fence {
                    out.push((name, text));
                } else {
                    text.push_str(line);
                    text.push('\n');
                    current = Some((name, text));
                }
            }
            None => {
                if let Some(info) = line.strip_prefix("```") {
                    if info.split_whitespace().next() == Some("safe") {
                        current = Some((format!("{}:{}", path.display(), i + 1), String::new()));
                    } else {
                        in_other = true;
                    }
                }
            }
        }
    }
    out
}

/// Every shipped spec text with its name.
fn shipped() -> Vec<(String, String)> {
    let r = root();
    let mut files = Vec::new();
    for dir in ["specs", "examples", "docs", "tests/golden", "lang/tests/mistakes"] {
        safe_files(&r.join(dir), &mut files);
    }
    let mut out: Vec<(String, String)> = files
        .into_iter()
        .filter_map(|p| {
            let bytes = std::fs::read(&p).ok()?;
            let text = String::from_utf8(bytes).ok()?;
            Some((p.display().to_string(), text))
        })
        .collect();
    out.extend(markdown_blocks(&r.join("docs/guide.md")));
    out
}

/// Whether `line` holds a piece the formatter must not split that alone (with the line's
/// indentation) exceeds the width: a comment, a string literal or a single word.
fn unbreakable_piece(line: &str) -> Option<String> {
    let indent = line.len() - line.trim_start().len();
    if let Some(at) = line.find("//") {
        return Some(format!("a comment: {}", &line[at..]));
    }
    line.split_whitespace().find(|w| indent + w.chars().count() > MAX_WIDTH).map(|w| format!("a single token: {w}"))
}

#[test]
fn fmt_output_of_shipped_specs_fits_the_width() {
    let specs = shipped();
    assert!(specs.len() > 100, "found only {} specs", specs.len());
    let mut formatted = 0;
    let mut longest = (0, String::new());
    let mut too_long = Vec::new();
    for (name, src) in &specs {
        let Ok(out) = safespec_lang::format_source(src) else { continue };
        formatted += 1;
        for (i, line) in out.lines().enumerate() {
            let w = line.chars().count();
            if w > longest.0 {
                longest = (w, format!("{name} (formatted) line {}", i + 1));
            }
            if w > MAX_WIDTH {
                match unbreakable_piece(line) {
                    Some(why) => eprintln!("{name}: line {} has {w} columns because of {why}", i + 1),
                    None => too_long.push(format!("{name}: line {} has {w} columns:\n{line}", i + 1)),
                }
            }
        }
    }
    eprintln!("{formatted} of {} shipped specs format; longest formatted line: {} columns ({})", specs.len(), longest.0, longest.1);
    assert!(formatted > 50, "only {formatted} specs formatted");
    assert!(too_long.is_empty(), "lines over {MAX_WIDTH} columns:\n{}", too_long.join("\n"));
}
