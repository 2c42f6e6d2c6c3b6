//! Benchmark: what the server does on every change of a 1,000-line spec — parse, check,
//! collect names, convert the diagnostics — against the "well under 50 ms".
//! Run with `cargo bench -p safespec-lsp --no-default-features --bench analyse` (without the
//! `verify` feature the release build skips the pipeline). Plain `std::time` timing.

use std::fmt::Write as _;
use std::time::Instant;

/// A discrete spec of about `lines` lines (the shape of `safespec-lang`'s check benchmark),
/// with one undefined name so that a diagnostic is converted too.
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
    let _ = writeln!(s, "unsafe crash: v0 == 10 & v1 == 10 & typo > 0");
    s
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn main() {
    let src = big_spec(1000);
    let lines = src.lines().count();
    let uri: lsp_types::Uri = "file:///big.safe".parse().unwrap_or_else(|_| std::process::exit(2));
    let mut times = Vec::new();
    let mut count = 0;
    for _ in 0..30 {
        let t = Instant::now();
        let a = safespec_lsp::Analysis::new(src.clone());
        let d = safespec_lsp::diagnostics::to_lsp(&a, &uri);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        count = d.len();
    }
    let min = times.iter().copied().fold(f64::INFINITY, f64::min);
    println!("analyse {lines}-line spec + {count} diagnostic(s): median {:.2} ms, min {min:.2} ms over 30 runs", median(times));
    // The language's own parse + check of the same text, interleaved runs: the server's
    // overhead is the difference.
    let (mut check, mut server) = (Vec::new(), Vec::new());
    for _ in 0..30 {
        let t = Instant::now();
        let c = safespec_lang::check_source(&src);
        check.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(c);
        let t = Instant::now();
        let a = safespec_lsp::Analysis::new(src.clone());
        std::hint::black_box(safespec_lsp::diagnostics::to_lsp(&a, &uri));
        server.push(t.elapsed().as_secs_f64() * 1e3);
    }
    println!("interleaved: lang check_source median {:.2} ms, server analysis median {:.2} ms", median(check), median(server));
}
