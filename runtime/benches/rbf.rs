//! RBF safety queries per second on one core: the f64 decision (`Svm::is_safe`) and the f32
//! pre-filter with f64 fallback (`Svm::is_safe_fast`), in the same run, on random models of a
//! few sizes (features d, centres n) and random queries around the centres; also the share of
//! queries the pre-filter leaves to f64, the pre-filter alone (below 32 centres `is_safe_fast`
//! uses f64 directly), and a check that both paths agree on every query.
//!
//! Run: `cargo bench -p safespec-runtime --bench rbf` (release build, one thread).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_runtime::svm::{Calibration, Kernel, Scaling, Svm, SvmFile, Training};
use std::hint::black_box;
use std::time::Instant;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn model(rng: &mut Rng, d: usize, n: usize) -> Svm {
    let centres: Vec<Vec<f64>> = (0..n).map(|_| (0..d).map(|_| rng.next() * 4.0 - 2.0).collect()).collect();
    let coef: Vec<f64> = (0..n).map(|_| rng.next() * 2.0 - 1.0).collect();
    let file = SvmFile {
        format: String::new(),
        version: 0,
        features: (0..d).map(|k| format!("f{k}")).collect(),
        scaling: Scaling { offset: vec![0.5; d], scale: vec![2.0; d], source: "spec".into() },
        kernel: Kernel::Rbf { gamma: 1.0 },
        centres,
        coef,
        bias: -0.1,
        threshold: 0.0,
        calibration: Calibration {
            n_train_unsafe: 1,
            n_train_safe: 1,
            n_calibration_unsafe: 0,
            n_calibration_safe: 0,
            min_unsafe_train: 0.0,
            min_unsafe_calibration: None,
            margin: 0.0,
            fn_rate_bound_95: None,
        },
        training: Training { solver: "bench".into(), c_unsafe: 1.0, c_safe: 1.0, seed: 0, n_support: n },
        checksum: String::new(),
    };
    Svm::from_parts(file).expect("valid bench model")
}

fn rate(queries: &[Vec<f64>], f: impl Fn(&[f64]) -> bool) -> (f64, usize) {
    let mut best = 0.0f64;
    let mut safe = 0;
    for _ in 0..5 {
        let t = Instant::now();
        safe = queries.iter().filter(|x| f(black_box(x))).count();
        best = best.max(queries.len() as f64 / t.elapsed().as_secs_f64());
    }
    (best, safe)
}

fn main() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    println!("{:>3} {:>5} {:>14} {:>14} {:>8} {:>10} {:>14}", "d", "n", "f64 q/s", "fast q/s", "speedup", "fallback", "f32 alone q/s");
    for &(d, n) in &[(2, 16), (2, 64), (3, 64), (4, 128), (2, 256), (4, 512), (6, 1024)] {
        let m = model(&mut rng, d, n);
        let queries: Vec<Vec<f64>> =
            (0..200_000usize.min(20_000_000 / n)).map(|_| (0..d).map(|_| rng.next() * 8.0 - 3.5).collect()).collect();
        let (slow, safe64) = rate(&queries, |x| m.is_safe(x));
        let (fast, safe32) = rate(&queries, |x| m.is_safe_fast(x));
        assert_eq!(safe64, safe32, "the two paths disagree");
        assert!(queries.iter().all(|x| m.is_safe(x) == m.is_safe_fast(x)), "the two paths disagree");
        let fallback = queries.iter().filter(|x| m.prefilter(x).is_none()).count() as f64 / queries.len() as f64;
        let (pre, _) = rate(&queries, |x| m.prefilter(x).unwrap_or(false));
        println!("{d:>3} {n:>5} {slow:>14.0} {fast:>14.0} {:>7.2}x {:>9.3}% {pre:>14.0}", fast / slow, 100.0 * fallback);
    }
}
