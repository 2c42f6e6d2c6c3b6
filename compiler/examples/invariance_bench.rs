//! Speed and coverage figures of the invariance analysis (`bench/invariance.sh` runs this in
//! release mode). Not a test: it prints figures and asserts nothing about time.
//!
//! - the braking cart (`specs/braking_cart.safe`) at several resolutions, with the coverage of
//!   the exact discrete-time kernel (full braking at the worst friction stops before the wall);
//! - how time grows with the number of state dimensions (1–4) and of action intervals.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, missing_docs)]

use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::model_bounds;
use safespec_compiler::invariance::{analyse, CellClass, InvarianceSettings, Kernel};
use std::time::Instant;

fn model(src: &str) -> safespec_lang::model::Model {
    let c = safespec_lang::check_source(src);
    c.model.unwrap_or_else(|| panic!("{:?}", c.diagnostics))
}

fn timed(src: &str, s: &InvarianceSettings) -> (Kernel, f64) {
    let m = model(src);
    let sim = AnalyticSim::new(&m).unwrap();
    let t = Instant::now();
    let k = analyse(&m, &sim, &model_bounds(&m), s).unwrap();
    (k, t.elapsed().as_secs_f64())
}

/// The cart's stopping distance with full braking at mu = 0.2, in the spec's arithmetic.
fn cart_safe(x: f64, v: f64) -> bool {
    let (mut x, mut v) = (x, v);
    if x > 9.5 {
        return false;
    }
    loop {
        let nx = x + 0.1 * v;
        let nv = (v - 0.1 * 2.0 * 0.2 * 3.0).max(0.0);
        if nx > 9.5 {
            return false;
        }
        if nx == x && nv == v {
            return true;
        }
        x = nx;
        v = nv;
    }
}

fn cart_coverage(k: &Kernel) -> (f64, usize) {
    let n = 1000;
    let (mut truth, mut covered, mut wrong) = (0usize, 0usize, 0usize);
    for j in 0..n {
        let v = 5.0 * (f64::from(j) + 0.5) / f64::from(n);
        for i in 0..n {
            let x = 10.0 * (f64::from(i) + 0.5) / f64::from(n);
            let t = cart_safe(x, v);
            let c = k.class_at(&[x, v]) == Some(CellClass::Invariant);
            truth += usize::from(t);
            covered += usize::from(t && c);
            wrong += usize::from(c && !t);
        }
    }
    (covered as f64 / truth as f64, wrong)
}

/// Coverage of an exact kernel `truth` by the claimed set over a regular sample of the box
/// (`per` points per axis, cell centres), and the samples claimed but not in the truth.
fn coverage(k: &Kernel, lo: &[f64], hi: &[f64], per: usize, truth: &dyn Fn(&[f64]) -> bool) -> (f64, usize) {
    let d = lo.len();
    let (mut t_n, mut covered, mut wrong) = (0usize, 0usize, 0usize);
    let total = per.pow(d as u32);
    for idx in 0..total {
        let mut rest = idx;
        let p: Vec<f64> = (0..d)
            .map(|a| {
                let i = rest % per;
                rest /= per;
                lo[a] + (hi[a] - lo[a]) * (i as f64 + 0.5) / per as f64
            })
            .collect();
        let t = truth(&p);
        let c = k.class_at(&p) == Some(CellClass::Invariant);
        t_n += usize::from(t);
        covered += usize::from(t && c);
        wrong += usize::from(c && !t);
    }
    (covered as f64 / t_n.max(1) as f64, wrong)
}

/// The double integrator: full braking at the weakest gain 0.5 keeps |x| ≤ 0.9.
fn integrator_safe(p: &[f64]) -> bool {
    let (mut x, mut v) = (p[0], p[1]);
    let dir = if v > 0.0 { -1.0 } else { 1.0 };
    loop {
        if x.abs() > 0.9 {
            return false;
        }
        if v * -dir <= 0.0 {
            return true;
        }
        (x, v) = (x + 0.1 * v, v + 0.1 * 0.5 * dir);
    }
}

/// The ramp cart: full braking at mu = 0.2 on grade s stops before x = 2.5.
fn ramp_safe(p: &[f64]) -> bool {
    let (mut x, mut v, s) = (p[0], p[1], p[2]);
    for _ in 0..100_000 {
        if x > 2.5 {
            return false;
        }
        if v <= 0.0 {
            return true;
        }
        (x, v) = (x + 0.1 * v, (v - 0.1 * (2.0 * 0.2 * 3.0 - 9.81 * s)).max(0.0));
    }
    false
}

fn dims_spec(d: usize) -> String {
    // d independent braking carts' worth of state: positions with one shared brake would not be
    // separable; here a chain x1' = x1 + 0.1 * x2, …, the last one braked.
    let mut s = String::from("spec chain\n");
    for i in 0..d {
        s.push_str(&format!("state x{i}: real in [0, 5] init 0\n"));
    }
    s.push_str("action b: real in [0, 3]\nparam mu: real in [0.2, 0.8] true 0.5\ndynamics {\n");
    for i in 0..d {
        if i + 1 < d {
            s.push_str(&format!("  x{i}' = x{i} + 0.1 * x{}\n", i + 1));
        } else {
            s.push_str(&format!("  x{i}' = max(0, x{i} - 0.1 * 2 * mu * b)\n"));
        }
    }
    s.push_str("}\nunsafe wall: x0 > 4.5\n");
    s
}

fn main() {
    let cart = include_str!("../../specs/braking_cart.safe");
    println!("braking cart: time, coverage of the exact kernel (1000x1000 sample), claimed-but-unsafe samples");
    for (n, r, band) in
        [(64, 0, 1), (128, 0, 1), (128, 1, 1), (256, 0, 1), (256, 1, 1), (256, 1, 4), (256, 2, 1), (256, 2, 4), (512, 0, 1), (512, 1, 1)]
    {
        let s = InvarianceSettings { cells_per_axis: Some(n), refinements: r, band, ..Default::default() };
        let (k, t) = timed(cart, &s);
        let (cov, wrong) = cart_coverage(&k);
        println!(
            "  {n:>4}x{n:<4} +{r} refinement(s), band {band} -> {:>4}x{:<4}: {t:>7.3} s  coverage {:>6.2} %  wrong {wrong}  sweeps {}  successor boxes {}",
            k.grid.n[0],
            k.grid.n[1],
            100.0 * cov,
            k.stats.sweeps,
            k.stats.successor_evaluations
        );
    }
    println!("compile's default table (128x128 + 1 refinement, band 4 -> 256x256):");
    let (k, t) = timed(cart, &InvarianceSettings { cells_per_axis: Some(128), ..Default::default() });
    let (cov, wrong) = cart_coverage(&k);
    println!("  {t:.3} s, coverage {:.2} %, wrong {wrong}", 100.0 * cov);
    println!("default settings of classes / safe-actions (256x256 + 1 refinement):");
    let (k, t) = timed(cart, &InvarianceSettings::default());
    let (cov, wrong) = cart_coverage(&k);
    println!("  {t:.3} s, coverage {:.2} %, wrong {wrong}, invariant {:.1} % of the box", 100.0 * cov, 100.0 * k.stats.invariant_fraction);

    let (k, t) = timed(cart, &InvarianceSettings { mean_value: true, ..Default::default() });
    let (cov, wrong) = cart_coverage(&k);
    println!("  with the mean-value form: {t:.3} s, coverage {:.2} %, wrong {wrong}", 100.0 * cov);

    println!("other specs with known kernels (default settings; coverage of the exact kernel, claimed-but-unsafe samples):");
    let integrator = include_str!("../../specs/double_integrator.safe");
    let (k, t) = timed(integrator, &InvarianceSettings::default());
    let (cov, wrong) = coverage(&k, &[-1.0, -1.0], &[1.0, 1.0], 1000, &integrator_safe);
    println!("  double integrator {:?}: {t:.3} s, coverage {:.2} %, wrong {wrong}", k.stats.cells_per_axis, 100.0 * cov);
    let ramp = include_str!("../../specs/ramp_cart.safe");
    let (k, t) = timed(ramp, &InvarianceSettings::default());
    let (cov, wrong) = coverage(&k, &[0.0, 0.0, 0.0], &[3.0, 1.0, 0.05], 100, &ramp_safe);
    println!("  ramp cart (3-D) {:?}: {t:.3} s, coverage {:.2} %, wrong {wrong}", k.stats.cells_per_axis, 100.0 * cov);

    println!("a set that shrinks one cell per sweep (egg curling with the weakest push 0.1: empty kernel, 1-D):");
    let egg = include_str!("../../specs/egg_curling.safe").replace("action u: real in [0.05, 100]", "action u: real in [0.1, 100]");
    for n in [4096, 16_384, 65_536] {
        let (k, t) = timed(&egg, &InvarianceSettings { cells_per_axis: Some(n), ..Default::default() });
        println!(
            "  {n:>6} cells: {t:>7.3} s  sweeps {}  successor boxes {}  invariant {}",
            k.stats.sweeps, k.stats.successor_evaluations, k.stats.invariant_cells
        );
    }
    println!("state dimensions (default settings: about 65 536 coarse cells, 1 refinement, band 4, 8 action intervals):");
    for d in 1..=4 {
        let (k, t) = timed(&dims_spec(d), &InvarianceSettings::default());
        println!(
            "  d={d}: coarse {:?} -> fine {:?}: {t:>7.3} s  cells {}  successor boxes {}",
            k.stats.coarse_cells_per_axis, k.stats.cells_per_axis, k.stats.cells, k.stats.successor_evaluations
        );
    }
    println!("action intervals (braking cart, default settings otherwise):");
    for m in [1, 4, 16, 64] {
        let s = InvarianceSettings { action_intervals: m, ..Default::default() };
        let (k, t) = timed(cart, &s);
        let (cov, _) = cart_coverage(&k);
        println!("  {m:>3} intervals ({} candidates): {t:>7.3} s  coverage {:>6.2} %", k.stats.candidates, 100.0 * cov);
    }
}
