//! Throughput of compiled expressions on the egg-curling dynamics
//! `x' = x - max(0, ln(p * u))` (target: ≥ 20 M evaluations/s on one core).

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::expr::{Dual, Scalar};
use std::hint::black_box;

const N: usize = 1024;

fn bench(c: &mut Criterion) {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/egg_curling.safe")).unwrap();
    let model = safespec_lang::check_source(&src).model.unwrap();
    let sim = AnalyticSim::new(&model).unwrap();
    let prog = &sim.next_programs()[0];
    let l = prog.layout();
    let mut inputs = vec![0.0f64; l.len()];
    let mut regs = prog.scratch::<f64>();
    let mut g = c.benchmark_group("egg_curling_dynamics");
    g.throughput(Throughput::Elements(N as u64));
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

criterion_group!(benches, bench);
criterion_main!(benches);
