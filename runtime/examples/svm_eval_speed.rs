//! Query throughput of the runtime SVM: 200 RBF centres in 2-D (the reference case).
//!
//! `cargo run --release -p safespec-runtime --example svm_eval_speed`

use safespec_runtime::svm::{Calibration, Kernel, Scaling, Svm, SvmFile, Training};
use std::time::Instant;

fn main() {
    let m = 200;
    let centres: Vec<Vec<f64>> = (0..m).map(|j| vec![(j as f64 * 0.37).sin(), (j as f64 * 0.11).cos()]).collect();
    let file = SvmFile {
        format: String::new(),
        version: 0,
        features: vec!["x".into(), "y".into()],
        scaling: Scaling { offset: vec![0.0, 0.0], scale: vec![1.0, 1.0], source: "data".into() },
        kernel: Kernel::Rbf { gamma: 1.5 },
        centres,
        coef: (0..m).map(|j| (j as f64 * 0.5).sin()).collect(),
        bias: 0.1,
        threshold: 0.0,
        calibration: Calibration {
            n_train_unsafe: 0,
            n_train_safe: 0,
            n_calibration_unsafe: 0,
            n_calibration_safe: 0,
            min_unsafe_train: 0.0,
            min_unsafe_calibration: None,
            margin: 0.0,
            fn_rate_bound_95: None,
        },
        training: Training { solver: "bench".into(), c_unsafe: 1.0, c_safe: 1.0, seed: 0, n_support: m },
        checksum: String::new(),
    };
    let Ok(svm) = Svm::from_parts(file) else { return };
    let n = 2_000_000;
    let queries: Vec<[f64; 2]> = (0..1024).map(|i| [(i as f64 * 0.013).sin(), (i as f64 * 0.029).cos()]).collect();
    let cpu0 = cpu_seconds();
    let start = Instant::now();
    let mut safe = 0usize;
    for i in 0..n {
        if let Some(q) = queries.get(i % queries.len()) {
            safe += usize::from(svm.is_safe(q));
        }
    }
    let s = start.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu0;
    println!(
        "{n} queries, 200 centres, 2-D: wall {s:.3} s = {:.2} M queries/s; CPU {cpu:.3} s = {:.2} M queries per CPU second ({safe} safe)",
        n as f64 / s / 1e6,
        n as f64 / cpu.max(1e-9) / 1e6
    );
}

/// User + system CPU seconds of this process (Linux `/proc/self/stat`, 100 ticks/s); 0 elsewhere.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or_default();
    let fields: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}
