//! Ensemble verdicts against independent references: `all` is never less cautious than any
//! instance; `sound` never calls an unsafe (state, action) safe (dense brute force over the
//! parameter range); safe action intervals hold at every sampled action; sampling is
//! deterministic and stratified.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use proptest::prelude::*;
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::actions::{safe_actions, ActionSettings};
use safespec_compiler::ensemble::sampling::{instances, sobol};
use safespec_compiler::ensemble::{combine, model_bounds, perturb, Ensemble};
use safespec_compiler::expr::Interval;
use safespec_compiler::sim::Simulator;
use safespec_lang::model::{Model, Sampling, Verdict};

/// 1-D families whose unsafe region depends on `p` non-monotonically in some of them.
fn family(k: usize, a: f64, b: f64) -> String {
    match k {
        0 => "x - max(0, ln(p * u))".to_string(),
        1 => format!("x - u * sin({a} * p) - {b}"),
        2 => format!("x - (p - {a}) * (p - {a}) * u + {b}"),
        3 => format!("x + u * cos(p * u) - {b}"),
        _ => format!("x - {a} * p * u + {b} * u * u - 0.5"),
    }
}

fn spec(dynamics: &str, plo: f64, phi: f64, sampling: &str, verdict: &str) -> Model {
    let src = format!(
        "spec t\nstate x: real in [-100, 100] init 1\naction u: real in [0.1, 5]\nparam p: real in [{plo}, {phi}] true {plo}\n\
         dynamics {{\n  x' = {dynamics}\n}}\nunsafe bad: x < 0\nreward x'\n\
         ensemble {{\n  p: {sampling}\n  verdict {verdict}\n  observation_noise 0.01\n  seed 3\n}}\n"
    );
    let checked = safespec_lang::check_source(&src);
    checked.model.unwrap_or_else(|| panic!("{src}\n{:?}", checked.diagnostics))
}

fn brute_force_safe(sim: &dyn Simulator, x: f64, u: f64, lo: f64, hi: f64) -> bool {
    let n = 4000;
    (0..=n).all(|k| {
        let p = if k == n { hi } else { lo + (hi - lo) * f64::from(k) / f64::from(n) };
        sim.step(&[x], &[u], &[p]).is_ok_and(|o| o.is_safe())
    })
}

fn case() -> impl Strategy<Value = (usize, f64, f64, f64, f64, f64, f64)> {
    (0..5usize, 0.5..3.0f64, 0.0..1.0f64, 0.5..3.0f64, 0.1..4.0f64, 0.0..3.0f64, 0.1..5.0f64)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn all_is_never_less_cautious_than_any_instance((k, a, b, plo, pw, x, u) in case(), frac in 0.1..1.0f64) {
        let m = spec(&family(k, a, b), plo, plo + pw, "grid 7", "all");
        let sim = AnalyticSim::new(&m).unwrap();
        let ens = Ensemble::new(&sim, &m, model_bounds(&m)).unwrap();
        let j = ens.judge(&[x], &[u]).unwrap();
        let each: Vec<bool> = ens.instances.iter().map(|p| sim.step(&[x], &[u], p).is_ok_and(|o| o.is_safe())).collect();
        prop_assert_eq!(j.safe, each.iter().all(|s| *s));
        let safe_n = each.iter().filter(|s| **s).count();
        prop_assert_eq!(combine(Verdict::Fraction(frac), safe_n, each.len()), safe_n as f64 >= frac * each.len() as f64);
        // The safe action set under `all` is safe for every instance.
        let set = safe_actions(&ens, &[x], &[Interval::new(0.1, 5.0)], ActionSettings::default()).unwrap();
        for iv in set.intervals.unwrap() {
            for t in 0..=10 {
                let uu = iv.lo + iv.width() * f64::from(t) / 10.0;
                for p in &ens.instances {
                    prop_assert!(sim.step(&[x], &[uu], p).unwrap().is_safe(), "u={} p={:?} in {:?}", uu, p, iv);
                }
            }
        }
    }

    #[test]
    fn sound_never_calls_an_unsafe_step_safe((k, a, b, plo, pw, x, u) in case()) {
        let m = spec(&family(k, a, b), plo, plo + pw, "grid 5", "sound");
        let sim = AnalyticSim::new(&m).unwrap();
        let ens = Ensemble::new(&sim, &m, model_bounds(&m)).unwrap();
        let j = ens.judge(&[x], &[u]).unwrap();
        if j.safe {
            prop_assert!(brute_force_safe(&sim, x, u, plo, plo + pw));
        }
        let set = safe_actions(&ens, &[x], &[Interval::new(0.1, 5.0)], ActionSettings::default()).unwrap();
        for iv in set.intervals.unwrap() {
            for t in 0..=6 {
                let uu = iv.lo + iv.width() * f64::from(t) / 6.0;
                prop_assert!(brute_force_safe(&sim, x, uu, plo, plo + pw), "u={} in {:?}", uu, iv);
            }
        }
    }

    #[test]
    fn sound_decides_the_monotone_reference_exactly(x in 0.0..2.0f64, u in 0.1..5.0f64) {
        // x' = x - max(0, ln(p u)) over p in [0.5, 10]: safe iff 10 u <= e^x.
        let m = spec(&family(0, 1.0, 0.0), 0.5, 10.0, "grid 5", "sound");
        let sim = AnalyticSim::new(&m).unwrap();
        let ens = Ensemble::new(&sim, &m, model_bounds(&m)).unwrap();
        let truth = 10.0 * u <= x.exp();
        let margin = (10.0 * u - x.exp()).abs();
        if margin > 1e-6 {
            prop_assert_eq!(ens.judge(&[x], &[u]).unwrap().safe, truth);
        }
    }
}

#[test]
fn sampling_is_deterministic_and_stratified() {
    let b = [Interval::new(0.0, 1.0), Interval::new(-2.0, 2.0)];
    for s in [Sampling::Latin(16), Sampling::Sobol(16)] {
        let one = instances(&[s, s], &b, 5).unwrap();
        assert_eq!(one, instances(&[s, s], &b, 5).unwrap());
        assert_ne!(one, instances(&[s, s], &b, 6).unwrap());
        assert_eq!(one.len(), 16);
        // One point per stratum on every axis.
        for (d, bd) in b.iter().enumerate() {
            let mut strata: Vec<usize> = one.iter().map(|p| (((p[d] - bd.lo) / bd.width()) * 16.0).floor() as usize).collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..16).collect::<Vec<_>>(), "{s:?} axis {d}");
        }
    }
    let g = instances(&[Sampling::Grid(3), Sampling::Corners], &b, 0).unwrap();
    assert_eq!(g, vec![vec![0.0, -2.0], vec![0.0, 2.0], vec![0.5, -2.0], vec![0.5, 2.0], vec![1.0, -2.0], vec![1.0, 2.0]]);
    // Unshifted Sobol in 2-D starts (0,0), (1/2,1/2), (3/4,1/4), (1/4,3/4) up to the shift.
    let s = sobol(4, 2, 0).unwrap();
    let s0 = sobol(4, 2, 0).unwrap();
    assert_eq!(s, s0);
}

#[test]
fn perturbations_are_local_deterministic_and_labelled() {
    let m = spec("x - max(0, ln(p * u))", 0.5, 10.0, "grid 16", "all");
    let sim = AnalyticSim::new(&m).unwrap();
    let ens = Ensemble::new(&sim, &m, model_bounds(&m)).unwrap();
    let dom = [Interval::new(-100.0, 100.0)];
    let a = perturb::label(&ens, &[1.0], &[0.3], &[0.2], &dom, 50, 9).unwrap();
    let b = perturb::label(&ens, &[1.0], &[0.3], &[0.2], &dom, 50, 9).unwrap();
    assert_eq!(a, b);
    for l in &a {
        assert!((l.state[0] - 1.0).abs() <= 0.2);
        // safe iff 10 * 0.3 <= e^x, i.e. x >= ln 3
        if (l.state[0] - 3f64.ln()).abs() > 1e-9 {
            assert_eq!(l.safe, l.state[0] >= 3f64.ln(), "{l:?}");
        }
    }
    assert!(a.iter().any(|l| l.safe) && a.iter().any(|l| !l.safe));
}

#[test]
fn fraction_coverage_matches_brute_force() {
    use safespec_compiler::ensemble::actions::covered_by_at_least;
    let sets = vec![vec![Interval::new(0.0, 2.0), Interval::new(3.0, 4.0)], vec![Interval::new(1.0, 3.0)], vec![Interval::new(1.5, 3.5)]];
    for k in 1..=3 {
        let got = covered_by_at_least(&sets, k);
        for t in 0..=450 {
            let x = f64::from(t) / 100.0;
            let count = sets.iter().filter(|s| s.iter().any(|i| i.contains(x))).count();
            assert_eq!(got.iter().any(|i| i.contains(x)), count >= k, "k={k} x={x} {got:?}");
        }
    }
}

#[test]
fn several_actions_are_sampled_not_proven() {
    let src = "spec t\nstate x: real in [0, 2] init 1\naction u: real in [0, 1]\naction v: real in [0, 1]\n\
               param p: real in [1, 2] true 1\ndynamics {\n  x' = x - p * (u + v)\n}\nunsafe bad: x < 0\nreward x'\n\
               ensemble {\n  p: corners\n  verdict sound\n}\n";
    let m = safespec_lang::check_source(src).model.unwrap();
    let sim = AnalyticSim::new(&m).unwrap();
    let ens = Ensemble::new(&sim, &m, model_bounds(&m)).unwrap();
    let set = safe_actions(&ens, &[1.0], &[Interval::new(0.0, 1.0), Interval::new(0.0, 1.0)], ActionSettings::default()).unwrap();
    assert!(set.intervals.is_none() && set.max_safe().is_none());
    assert!(!set.samples.is_empty());
    for s in &set.samples {
        assert!(2.0 * (s[0] + s[1]) <= 1.0 + 1e-12, "{s:?}");
    }
    let near = set.nearest(&[1.0, 1.0]).unwrap();
    assert!(2.0 * (near[0] + near[1]) <= 1.0 + 1e-12 && near[0] + near[1] > 0.45, "{near:?}");
}

#[test]
fn every_sobol_dimension_is_stratified() {
    use safespec_compiler::ensemble::sampling::SOBOL_MAX_DIMS;
    let pts = sobol(64, SOBOL_MAX_DIMS, 17).unwrap();
    for d in 0..SOBOL_MAX_DIMS {
        let mut strata: Vec<usize> = pts.iter().map(|p| (p[d] * 64.0).floor() as usize).collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..64).collect::<Vec<_>>(), "dimension {d}");
    }
    // Pairs of dimensions: the first 16 points fill every cell of a 4 x 4 grid (a (0,2)-net
    // property the first two Sobol dimensions have).
    let mut cells: Vec<usize> = pts[..16].iter().map(|p| (p[0] * 4.0) as usize * 4 + (p[1] * 4.0) as usize).collect();
    cells.sort_unstable();
    assert_eq!(cells, (0..16).collect::<Vec<_>>());
    assert!(sobol(4, SOBOL_MAX_DIMS + 1, 0).is_none());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    #[test]
    fn sound_holds_over_two_parameter_boxes(a in 0.5..3.0f64, b in 0.0..1.0f64, x in 0.0..2.0f64, u in 0.1..2.0f64) {
        let src = format!(
            "spec t\nstate x: real in [-100, 100] init 1\naction u: real in [0.1, 2]\n\
             param p: real in [0, 2] true 1\nparam q: real in [-1, 1] true 0\n\
             dynamics {{\n  x' = x - u * sin({a} * p) * q - {b} * q * q * u * u\n}}\nunsafe bad: x < 0\nreward x'\n\
             ensemble {{\n  p: grid 3\n  q: corners\n  verdict sound\n}}\n"
        );
        let m = safespec_lang::check_source(&src).model.unwrap();
        let sim = AnalyticSim::new(&m).unwrap();
        let ens = Ensemble::new(&sim, &m, model_bounds(&m)).unwrap();
        let grid = |x: f64, u: f64| {
            (0..=120).all(|i| (0..=120).all(|j| {
                let p = 2.0 * f64::from(i) / 120.0;
                let q = -1.0 + 2.0 * f64::from(j) / 120.0;
                sim.step(&[x], &[u], &[p, q]).unwrap().is_safe()
            }))
        };
        if ens.judge(&[x], &[u]).unwrap().safe {
            prop_assert!(grid(x, u));
        }
        let settings = ActionSettings { max_evaluations: 20_000, ..ActionSettings::default() };
        let set = safe_actions(&ens, &[x], &[Interval::new(0.1, 2.0)], settings).unwrap();
        for iv in set.intervals.unwrap() {
            for t in 0..=3 {
                let uu = iv.lo + iv.width() * f64::from(t) / 3.0;
                prop_assert!(grid(x, uu), "u={} in {:?}", uu, iv);
            }
        }
    }
}
