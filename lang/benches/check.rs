//! Benchmark: parse + check a generated 1,000-line spec (the issue asks for well under 50 ms).
//! Run with `cargo bench -p safespec-lang --bench check`. Plain `std::time` timing keeps the
//! language crate free of benchmark dependencies.

use std::fmt::Write as _;
use std::time::Instant;

/// A discrete spec of about `lines` lines: many int variables and guarded commands.
fn big_spec(lines: usize) -> String {
    let mut s = String::from("spec big\ndelta 0.01\nconst slip = 0.1\n");
    let vars = lines / 4;
    for i in 0..vars {
        let _ = writeln!(s, "state v{i}: int in [0, 10] init 0");
    }
    let _ = writeln!(s, "action {}", (0..vars).map(|i| format!("a{i}")).collect::<Vec<_>>().join(", "));
    let _ = writeln!(s, "transitions {{");
    for i in 0..vars {
        let j = (i + 1) % vars;
        let _ = writeln!(s, "  [a{i}] v{i} < 10 & v{j} >= 0 -> 1 - slip: (v{i}' = v{i} + 1) + slip: (v{j}' = max(v{j} - 1, 0))");
        let _ = writeln!(s, "  [a{i}] v{i} == 10 -> (v{i}' = 0) & (v{j}' = min(v{j} + 1, 10))");
    }
    let _ = writeln!(s, "}}");
    for i in 0..vars.min(lines - 3 * vars) {
        let _ = writeln!(s, "label l{i} = v{i} > 5 & v{} < 3", (i + 2) % vars);
    }
    let _ = writeln!(s, "unsafe crash: v0 == 10 & v1 == 10");
    s
}

fn main() {
    let src = big_spec(1000);
    let lines = src.lines().count();
    let mut parse_times = Vec::new();
    for _ in 0..30 {
        let t = Instant::now();
        let parsed = safespec_lang::parser::parse(&src);
        parse_times.push(t.elapsed().as_secs_f64() * 1e3);
        assert!(parsed.is_ok());
    }
    parse_times.sort_by(f64::total_cmp);
    println!("parse only: median {:.2} ms", parse_times.get(parse_times.len() / 2).copied().unwrap_or(f64::NAN));
    let mut times = Vec::new();
    for _ in 0..30 {
        let t = Instant::now();
        let checked = safespec_lang::check_source(&src);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        assert!(!checked.has_errors(), "benchmark spec must be valid: {:?}", checked.diagnostics.first());
    }
    times.sort_by(f64::total_cmp);
    let median = times.get(times.len() / 2).copied().unwrap_or(f64::NAN);
    let min = times.first().copied().unwrap_or(f64::NAN);
    println!("check {lines}-line spec: median {median:.2} ms, min {min:.2} ms over {} runs", times.len());
}
