//! Throughput of compiled expressions on the egg-curling dynamics
//! `x' = x - max(0, ln(p * u))` (target: ≥ 20 M evaluations/s on one core).
//!
//! Each benchmark runs twice: timed by the wall clock (criterion's default) and by the thread's
//! own CPU time (Linux `/proc/thread-self/schedstat`), which is the "one core" figure even when
//! the machine is shared with other work. A native Rust closure of the same formula is the
//! baseline.

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::expr::{Dual, Scalar};
use std::hint::black_box;

const N: usize = 1024;

/// CPU time of the calling thread, in nanoseconds.
struct ThreadCpu;

fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

static WALL: WallTime = WallTime;

impl Measurement for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        thread_cpu_ns().saturating_sub(i)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        WALL.formatter()
    }
}

fn bench<M: Measurement>(c: &mut Criterion<M>, group: &str, flat: bool) {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/egg_curling.safe")).unwrap();
    let model = safespec_lang::check_source(&src).model.unwrap();
    let sim = AnalyticSim::new(&model).unwrap();
    let prog = &sim.next_programs()[0];
    let l = prog.layout();
    let mut inputs = vec![0.0f64; l.len()];
    let mut regs = prog.scratch::<f64>();
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(N as u64));
    if flat {
        // Equal, long samples: the scheduler's CPU-time counter advances in ticks.
        g.sampling_mode(SamplingMode::Flat).sample_size(20).measurement_time(std::time::Duration::from_secs(6));
    }
    g.bench_function("f64", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for k in 0..N {
                inputs[l.state(0)] = 1.0;
                inputs[l.action(0)] = 0.1 + k as f64 * 0.09;
                inputs[l.param(0)] = 2.0;
                acc += prog.eval(black_box(&inputs), &mut regs).unwrap();
            }
            black_box(acc)
        });
    });
    g.bench_function("native_baseline", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for k in 0..N {
                let (x, u, p) = (black_box(1.0f64), black_box(0.1 + k as f64 * 0.09), black_box(2.0f64));
                acc += x - 0.0f64.max((p * u).ln());
            }
            black_box(acc)
        });
    });
    let mut dinputs = vec![Dual::<2>::constant(0.0); l.len()];
    let mut dregs = prog.scratch::<Dual<2>>();
    g.bench_function("dual2", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for k in 0..N {
                dinputs[l.state(0)] = Dual::variable(1.0, 0);
                dinputs[l.action(0)] = Dual::variable(0.1 + k as f64 * 0.09, 1);
                dinputs[l.param(0)] = Dual::constant(2.0);
                acc += prog.eval(black_box(&dinputs), &mut dregs).unwrap().d[1];
            }
            black_box(acc)
        });
    });
    let mut ws = sim.workspace();
    g.bench_function("full_step", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for k in 0..N {
                let r = sim.step_with(&mut ws, &[1.0], &[0.1 + k as f64 * 0.09], &[2.0]).unwrap();
                acc += r.reward + ws.next()[0];
            }
            black_box(acc)
        });
    });
    g.finish();
}

fn wall(c: &mut Criterion) {
    bench(c, "egg_curling_dynamics", false);
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    bench(c, "egg_curling_dynamics_cpu", true);
}

criterion_group!(wall_clock, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu
}
criterion_main!(wall_clock, cpu_time);
