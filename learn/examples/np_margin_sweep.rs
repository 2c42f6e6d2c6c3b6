//! Development sweep for the threshold margin rule: trains on several smooth 2-D boundaries,
//! sizes and seeds and prints, per run, how far below the lowest unsafe calibration score the
//! held-out unsafe scores reach, and FN / precision for candidate margin rules.
//!
//! `cargo run --release -p safespec-compiler --example np_margin_sweep -- [N...]`
//! (env: `GAMMA=g`, `RULES=k:factor,...`, `LOO=1`).

#![allow(clippy::unwrap_used, clippy::indexing_slicing, reason = "development sweep, not library code")]

use safespec_compiler::rng::SplitMix64;
use safespec_learn::{self as learn, Labelled, MarginRule, TrainConfig};

fn boundary(kind: usize, x: f64, y: f64) -> bool {
    match kind {
        0 => y > 0.5 * (3.0 * x).sin(),
        1 => x * x + y * y > 0.45,
        _ => y > 0.3 * (5.0 * x).cos() + 0.2 * x,
    }
}

fn data(kind: usize, n: usize, seed: u64) -> Labelled {
    let mut rng = SplitMix64::unmixed(seed);
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    let mut d = Labelled { features: vec!["x".into(), "y".into()], ..Labelled::default() };
    for _ in 0..n {
        let (x, y) = (u(), u());
        d.x.push(vec![x, y]);
        d.unsafe_.push(boundary(kind, x, y));
    }
    d
}

fn main() {
    let sizes: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes = if sizes.is_empty() { vec![500, 2000, 5000] } else { sizes };
    let rules: Vec<(usize, f64)> = std::env::var("RULES")
        .ok()
        .map(|r| {
            r.split(',')
                .filter_map(|p| {
                    let (k, f) = p.split_once(':')?;
                    Some((k.parse().ok()?, f.parse().ok()?))
                })
                .collect()
        })
        .unwrap_or_else(|| vec![(2, 1.0), (5, 1.0), (5, 2.0), (10, 1.0), (20, 1.0)]);
    let gamma: Option<f64> = std::env::var("GAMMA").ok().and_then(|g| g.parse().ok());
    for kind in 0..3 {
        for &n in &sizes {
            let mut tot = vec![(0usize, 0.0f64, 0usize); rules.len()];
            for seed in 0..5u64 {
                let d = data(kind, n, seed);
                let held = data(kind, 100_000, 1000 + seed);
                let cfg =
                    TrainConfig { c_unsafe: 500.0, c_safe: 10.0, seed, kernel: learn::KernelChoice::Rbf(gamma), ..TrainConfig::default() };
                let t = learn::train(&d, &cfg).unwrap();
                print!("b{kind} n={n} s={seed} fit={:.3} rank={} |", t.report.fit_seconds, t.report.n_centres);
                for (j, (k, f)) in rules.iter().enumerate() {
                    let loo = std::env::var("LOO").is_ok();
                    let cfg = TrainConfig { margin: MarginRule { k: *k, factor: *f, loo }, ..cfg.clone() };
                    let ev = learn::evaluate(&learn::train(&d, &cfg).unwrap().model, &held).unwrap();
                    let prec = ev.precision.unwrap_or(0.0);
                    print!(" {}/{prec:.3}", ev.fn_);
                    tot[j].0 += ev.fn_;
                    tot[j].1 += prec / 5.0;
                    tot[j].2 += usize::from(ev.fn_ == 0);
                }
                println!();
            }
            print!("SUMMARY b{kind} n={n}:");
            for (j, r) in rules.iter().enumerate() {
                print!("  k{} f{}: fn0 {}/5 fn {} prec {:.4}", r.0, r.1, tot[j].2, tot[j].0, tot[j].1);
            }
            println!();
        }
    }
}
