//! Query throughput of a loaded artifact, per CPU second: an RBF classifier with 200 centres
//! in 2-D (`is_safe`), a 1-D sound action table (`is_safe`, `nearest_safe`) and a discrete
//! shield of 10 000 states (`is_safe`).
//!
//! `cargo run --release -p safespec-runtime --example query_speed`

use safespec_runtime::artifact::{ActionTable, Artifact, Provenance, Range, Safety, Shield, ShieldRow, SpecRef, Variables};
use safespec_runtime::query::Runtime;
use safespec_runtime::svm::{Calibration, Kernel, Scaling, SvmFile, Training};
use std::hint::black_box;

fn artifact(states: Vec<Range>, actions: Vec<Range>, safety: Safety) -> Option<Runtime> {
    let mut a = Artifact {
        format: String::new(),
        schema_version: 0,
        spec: SpecRef { name: "bench".into(), kind: "continuous".into(), canonical_sha256: String::new() },
        variables: Variables { states, actions },
        plausible: Vec::new(),
        safety,
        policy: None,
        provenance: Provenance { tool: "bench".into(), seed: 0, data: Vec::new() },
        content_sha256: String::new(),
    };
    if matches!(a.safety, Safety::Shield(_)) {
        a.spec.kind = "discrete".into();
    }
    let text = a.seal().ok()?;
    Runtime::from_json(&text).ok()
}

fn range(name: &str, lo: f64, hi: f64) -> Range {
    Range { name: name.into(), lo, hi }
}

fn classifier() -> Option<Runtime> {
    let m = 200;
    let file = SvmFile {
        format: String::new(),
        version: 0,
        features: vec!["x".into(), "u".into()],
        scaling: Scaling { offset: vec![0.0, 0.0], scale: vec![1.0, 1.0], source: "data".into() },
        kernel: Kernel::Rbf { gamma: 1.5 },
        centres: (0..m).map(|j| vec![(f64::from(j) * 0.37).sin(), (f64::from(j) * 0.11).cos()]).collect(),
        coef: (0..m).map(|j| (f64::from(j) * 0.5).sin()).collect(),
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
        training: Training { solver: "bench".into(), c_unsafe: 1.0, c_safe: 1.0, seed: 0, n_support: 200 },
        checksum: String::new(),
    };
    let model = safespec_runtime::svm::Svm::from_parts(file).ok()?.file().clone();
    artifact(vec![range("x", -1.0, 1.0)], vec![range("u", -1.0, 1.0)], Safety::Classifier { model: Box::new(model) })
}

fn table() -> Option<Runtime> {
    let cells = (0..256).map(|k| vec![[0.1, 0.1 + f64::from(k) / 256.0]]).collect();
    let t = ActionTable { verdict: "all".into(), over_box: true, cells_per_axis: vec![256], cells };
    artifact(vec![range("x", 0.0, 2.0)], vec![range("u", 0.1, 100.0)], Safety::Table(t))
}

fn shield() -> Option<Runtime> {
    let states = (0..100).flat_map(|x| (0..100).map(move |y| ShieldRow { state: vec![x, y], allowed: vec![(x + y) as u32 % 4] })).collect();
    let s = Shield {
        name: "bench".into(),
        bound: 0.01,
        bound_source: None,
        worst_pmax_unsafe: 0.0,
        actions: vec!["n".into(), "e".into(), "s".into(), "w".into()],
        states,
        policy: None,
        robust: None,
    };
    artifact(vec![range("x", 0.0, 99.0), range("y", 0.0, 99.0)], Vec::new(), Safety::Shield(s))
}

/// Time `n` calls of `f`, each answering `per_call` queries.
fn measure(name: &str, n: usize, per_call: usize, mut f: impl FnMut(usize) -> bool) {
    let cpu0 = cpu_seconds();
    let wall = std::time::Instant::now();
    let mut yes = 0usize;
    for i in 0..n {
        yes += usize::from(black_box(f(i)));
    }
    let cpu = (cpu_seconds() - cpu0).max(1e-9);
    #[expect(clippy::cast_precision_loss, reason = "counts")]
    let rate = (n * per_call) as f64 / cpu / 1e6;
    let queries = n * per_call;
    println!("{name:<44} {queries:>9} queries  {rate:>8.2} M/CPU-s  (wall {:.3} s, {yes} true)", wall.elapsed().as_secs_f64());
}

fn main() {
    let (Some(c), Some(t), Some(s)) = (classifier(), table(), shield()) else {
        eprintln!("could not build the benchmark artifacts");
        std::process::exit(2);
    };
    #[expect(clippy::cast_precision_loss, reason = "small indices")]
    let q = |i: usize| ((i as f64 * 0.013).sin(), (i as f64 * 0.029).cos());
    measure("classifier is_safe (RBF, 200 centres, 2-D)", 2_000_000, 1, |i| {
        let (x, u) = q(i % 1024);
        c.is_safe(&[x], &[u]).unwrap_or(false)
    });
    let mut out = vec![false; 1024];
    let xs: Vec<f64> = (0..1024).map(|i| q(i).0).collect();
    let us: Vec<f64> = (0..1024).map(|i| q(i).1).collect();
    measure("classifier is_safe_batch (1024 per call)", 2_000, 1024, |_| c.is_safe_batch(&xs, &us, &mut out).is_ok());
    measure("table is_safe (256 cells)", 20_000_000, 1, |i| {
        let (x, u) = q(i % 4096);
        t.is_safe(&[1.0 + x], &[u.abs()]).unwrap_or(false)
    });
    measure("table nearest_safe", 20_000_000, 1, |i| {
        let (x, u) = q(i % 4096);
        t.nearest_safe(&[1.0 + x], &[50.0 * u.abs()]).ok().flatten().is_some()
    });
    measure("shield is_safe (10 000 states)", 20_000_000, 1, |i| {
        #[expect(clippy::cast_precision_loss, reason = "small indices")]
        let (x, y, a) = ((i % 100) as f64, ((i / 100) % 100) as f64, (i % 4) as f64);
        s.is_safe(&[x, y], &[a]).unwrap_or(false)
    });
}

/// User + system CPU seconds of this process (Linux `/proc/self/stat`, 100 ticks/s); 0 elsewhere.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or_default();
    let fields: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| fields.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}
