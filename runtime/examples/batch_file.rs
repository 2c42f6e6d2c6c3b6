//! Batch `is_safe` throughput on an artifact file, the reference for the Python binding's
//! bench (`python/bench/batch_speed.py`): `n` random queries (seeded LCG, uniform over the
//! state box and the one action's range or label indices), one `is_safe_batch` call, wall time.
//!
//! `cargo run --release -p safespec-runtime --example batch_file -- ARTIFACT [N]`

use safespec_runtime::query::Runtime;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: batch_file ARTIFACT [N]");
        std::process::exit(2);
    };
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(2);
        }
    };
    let rt = match Runtime::from_json(&text) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{path}: {e}");
            std::process::exit(2);
        }
    };
    let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = move || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        #[expect(clippy::cast_precision_loss, reason = "53 random bits")]
        let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
        u
    };
    let vars = &rt.artifact().variables;
    let labels = rt.action_labels().len();
    let mut states = Vec::with_capacity(n * vars.states.len());
    let mut actions = Vec::with_capacity(n);
    for _ in 0..n {
        for r in &vars.states {
            let v = r.lo + (r.hi - r.lo) * next();
            states.push(if labels > 0 { v.round() } else { v });
        }
        #[expect(clippy::cast_precision_loss, reason = "few labels")]
        let a = match vars.actions.first() {
            Some(r) => r.lo + (r.hi - r.lo) * next(),
            None => (next() * labels as f64).floor(),
        };
        actions.push(a);
    }
    let mut out = vec![false; n];
    let t = Instant::now();
    if let Err(e) = rt.is_safe_batch(&states, &actions, &mut out) {
        eprintln!("{e}");
        std::process::exit(2);
    }
    let secs = t.elapsed().as_secs_f64();
    let safe = out.iter().filter(|b| **b).count();
    println!("{path}: {n} queries in {secs:.4} s ({:.1} ns/query), {safe} safe", secs * 1e9 / n as f64);
}
