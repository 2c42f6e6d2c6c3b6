//! Episode throughput of the `step_descent` scene: `cargo bench -p safespec-physics`.
//!
//! Prints episodes per second for a full-length safe episode (3 s at 60 Hz, no early stop) on
//! one thread and on every core, a map-like mixed batch, and where the time goes (world set-up
//! versus stepping).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, missing_docs)]

use safespec_physics::batch::{par_map, with_threads};
use safespec_physics::step_descent::{run, StepParams};
use std::time::Instant;

fn per_second(n: usize, secs: f64) -> f64 {
    n as f64 / secs
}

fn time<R>(f: impl FnOnce() -> R) -> (R, f64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_secs_f64())
}

/// CPU seconds this process has used (user + system), from `/proc/self/stat` (Linux; 10 ms
/// resolution). Unlike wall time it does not count time other processes held the cores.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is ignored.
    let n: usize = std::env::var("EPISODES").ok().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let full = StepParams { height: 0.0, flipper: 0.5, ..StepParams::default() };
    let e = run(&full).unwrap();
    assert!(e.verdict.is_none() && e.steps == 180, "the reference episode must run all 180 steps safely");
    let jobs = vec![full; n];
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());

    // Warm up.
    let _ = with_threads(Some(1), || par_map(&jobs[..50.min(n)], run)).unwrap();

    let c0 = cpu_seconds();
    let (_, t1) = time(|| with_threads(Some(1), || par_map(&jobs, run)).unwrap());
    let c1 = cpu_seconds();
    println!("full episode (3 s @ 60 Hz, 180 steps): 1 thread : {:8.0} episodes/s ({:.3} ms each)", per_second(n, t1), 1e3 * t1 / n as f64);
    let (_, tn) = time(|| with_threads(Some(cores), || par_map(&jobs, run)).unwrap());
    let c2 = cpu_seconds();
    println!("full episode (3 s @ 60 Hz, 180 steps): {cores} threads: {:8.0} episodes/s ({:.2}x)", per_second(n, tn), t1 / tn);
    if let (Some(c0), Some(c1), Some(c2)) = (c0, c1, c2) {
        println!(
            "per CPU second (does not count time other processes held the cores): 1 thread {:.0} episodes/s, {cores} threads {:.0} episodes/s per core",
            per_second(n, c1 - c0),
            per_second(n, c2 - c1)
        );
    }

    // A map-like batch: heights 0..0.7 × angles −1..1.5 (unsafe episodes stop early).
    let mut mixed = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            mixed.push(StepParams { height: 0.7 * f64::from(i) / 19.0, flipper: -1.0 + 2.5 * f64::from(j) / 19.0, ..full });
        }
    }
    let (steps, tm1) = time(|| with_threads(Some(1), || par_map(&mixed, |p| run(p).unwrap().steps)).unwrap());
    let (_, tmn) = time(|| with_threads(Some(cores), || par_map(&mixed, run)).unwrap());
    let mean_steps = steps.iter().map(|&s| f64::from(s)).sum::<f64>() / steps.len() as f64;
    println!(
        "map-like mix (400 cells, mean {mean_steps:.0} steps): 1 thread {:6.0}/s, {cores} threads {:6.0}/s",
        per_second(mixed.len(), tm1),
        per_second(mixed.len(), tmn)
    );

    // Where the time goes: an episode of one step is the world's set-up.
    let one = StepParams { duration: full.dt, ..full };
    let setups = vec![one; n];
    let (_, ts) = time(|| with_threads(Some(1), || par_map(&setups, run)).unwrap());
    let setup = ts / n as f64;
    let total = t1 / n as f64;
    println!(
        "per episode: set-up + 1 step {:.1} µs ({:.0}%), stepping {:.1} µs per step",
        1e6 * setup,
        100.0 * setup / total,
        1e6 * (total - setup) / 179.0
    );
}
