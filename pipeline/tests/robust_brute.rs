//! Robust verification of parametric discrete specs against independent answers: at sampled
//! parameter points the plain verifier's value (the parameters substituted, the plain MDP
//! built and checked) must lie inside the robust bounds — the uncoupled worst case over the
//! box, the coupled worst case, and the interval model of the point itself — the coupled worst
//! case must be at least the worst sampled value, and every decided parameter region must
//! agree with the plain verdict at every sampled point inside it.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_compiler::mdp::interval::{self, ParamRange};
use safespec_pipeline::param_regions::{self, Target, Verdict};
use safespec_pipeline::robust::{self, Mode, RobustOptions};
use safespec_pipeline::{discrete, Spec};
use safespec_verifier::robust::RobustOptions as SolverOptions;
use safespec_verifier::solve::{Quantity, SolveOptions};

fn load(name: &str) -> Spec {
    Spec::load(&format!("{}/../specs/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// The plain model at `point`, checked by the plain verifier: one quantity per property
/// (`None` where the plain verifier gives none).
fn plain(spec: &Spec, point: &[f64]) -> Vec<Option<Quantity>> {
    let pt =
        Spec { file: spec.file.clone(), source: spec.source.clone(), model: interval::at_point(&spec.model, point), warnings: Vec::new() };
    let report = discrete::verify(&pt, None, &SolveOptions::default()).unwrap();
    report.properties.iter().map(|r| r.quantity).collect()
}

/// A grid of `k` points per parameter over `bx` (ends included).
fn grid(bx: &[(f64, f64)], k: usize) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::new()];
    for &(lo, hi) in bx {
        out = out
            .into_iter()
            .flat_map(|p: Vec<f64>| {
                (0..k).map(move |i| {
                    let mut q = p.clone();
                    q.push(lo + (hi - lo) * i as f64 / (k - 1) as f64);
                    q
                })
            })
            .collect();
    }
    out
}

const TOL: f64 = 1e-9;

fn check_spec(name: &str, k: usize) {
    let spec = load(name);
    let bx: Vec<(f64, f64)> = spec.model.params.iter().map(|p| (p.lo, p.hi)).collect();
    let solve = SolveOptions::default();
    let unc = robust::verify(&spec, &RobustOptions { mode: Mode::Uncoupled, ..RobustOptions::new(solve) }).unwrap();
    let cou = robust::verify(&spec, &RobustOptions::new(solve)).unwrap();
    let imdp = robust::build(&spec).unwrap();
    let props = discrete::properties(&spec, &imdp.mdp).unwrap();
    let points = grid(&bx, k);
    let mut worst: Vec<Option<f64>> = vec![None; props.len()];
    let mut judged = 0;
    for point in &points {
        let values = plain(&spec, point);
        let degenerate: Vec<ParamRange> =
            spec.model.params.iter().zip(point).map(|(p, &v)| ParamRange { name: p.name.clone(), lo: v, hi: v }).collect();
        for (i, ir) in props.iter().enumerate() {
            let (Some(v), Some(u), Some(c)) = (values[i], unc.properties[i].quantity, cou.properties[i].quantity) else { continue };
            let Ok(p) = robust::Judged::of(ir) else { continue };
            let high = p.worst_high();
            // The worst case over the box bounds every point's value from the worst side.
            if high {
                assert!(v.lower <= u.upper + TOL && v.lower <= c.upper + TOL, "{name} {} at {point:?}: {v:?} above {u:?} / {c:?}", ir.name);
            } else {
                assert!(v.upper >= u.lower - TOL && v.upper >= c.lower - TOL, "{name} {} at {point:?}: {v:?} below {u:?} / {c:?}", ir.name);
            }
            // The interval model of the point itself encloses the plain value, tightly.
            for nature in [safespec_compiler::mdp::OptDir::Max, safespec_compiler::mdp::OptDir::Min] {
                let q = robust::solve_on(&imdp, &spec, &degenerate, &p, nature, &SolverOptions::default()).unwrap();
                assert!(
                    q.lower <= v.upper + TOL && v.lower <= q.upper + TOL,
                    "{name} {} at {point:?}: plain {v:?}, point model {q:?}",
                    ir.name
                );
                assert!(q.upper - q.lower < 1e-5, "{name} {} at {point:?}: loose point bounds {q:?}", ir.name);
            }
            // A point that violates the bound makes the robust verdict anything but holds.
            if p.decide(&v) == Some(false) {
                assert_ne!(cou.properties[i].holds, Some(true), "{name} {} holds robustly but fails at {point:?}", ir.name);
                assert_ne!(unc.properties[i].holds, Some(true));
            }
            let e = if high { v.lower } else { v.upper };
            worst[i] = Some(worst[i].map_or(e, |w: f64| if high { w.max(e) } else { w.min(e) }));
            // The uncoupled semantics over-approximates the coupled one.
            if high {
                assert!(c.lower <= u.upper + TOL);
            } else {
                assert!(c.upper >= u.lower - TOL);
            }
            judged += 1;
        }
    }
    assert!(judged >= points.len(), "{name}: only {judged} comparisons");
    // The coupled worst case is at least the worst sampled value; these models are monotone
    // in their parameters, so the worst sample (a corner) is the worst case itself and the
    // coupled bounds must reach it.
    for (i, ir) in props.iter().enumerate() {
        let (Some(w), Some(c)) = (worst[i], cou.properties[i].quantity) else { continue };
        let high = robust::Judged::of(ir).unwrap().worst_high();
        if high {
            assert!(c.upper >= w - TOL && c.lower <= w + 1e-6, "{name} {}: coupled {c:?}, worst sample {w}", ir.name);
        } else {
            assert!(c.lower <= w + TOL && c.upper >= w - 1e-6, "{name} {}: coupled {c:?}, worst sample {w}", ir.name);
        }
    }
}

#[test]
fn cliff_grid_slip_points_inside_robust_bounds() {
    check_spec("cliff_grid_slip.safe", 6);
}

#[test]
fn lossy_link_points_inside_robust_bounds() {
    check_spec("lossy_link.safe", 4);
}

/// Every decided region agrees with the plain verdict at sampled points inside it (its
/// corners and centre).
#[test]
fn decided_regions_agree_with_plain_verdicts() {
    let spec = load("lossy_link.safe");
    let r = param_regions::regions(&spec, "delivered_safely", Target::Depth(4), &SolverOptions::default()).unwrap();
    let imdp = robust::build(&spec).unwrap();
    let props = discrete::properties(&spec, &imdp.mdp).unwrap();
    let i = props.iter().position(|p| p.name == "delivered_safely").unwrap();
    let p = robust::Judged::of(&props[i]).unwrap();
    let mut decided = 0;
    for g in &r.regions {
        if g.verdict == Verdict::Unknown {
            continue;
        }
        let bx: Vec<(f64, f64)> = g.bx.iter().map(|x| (x.lo, x.hi)).collect();
        let mut pts = grid(&bx, 2);
        pts.push(bx.iter().map(|(a, b)| 0.5 * (a + b)).collect());
        for pt in pts {
            let v = plain(&spec, &pt)[i].unwrap();
            let want = g.verdict == Verdict::Holds;
            assert_eq!(p.decide(&v), Some(want), "region {:?} is {:?} but the plain model at {pt:?} gives {v:?}", g.bx, g.verdict);
        }
        decided += 1;
    }
    assert!(decided >= 3 && r.covered > 0.5 && r.covered < 1.0, "{} decided, covered {}", decided, r.covered);
    assert!(r.regions.iter().any(|g| g.verdict == Verdict::Violated) && r.regions.iter().any(|g| g.verdict == Verdict::Holds));
}

/// PRISM-style interval probabilities: nature picks inside `[0.1, 0.3]` adversarially.
#[test]
fn interval_probabilities_take_the_adversarial_end() {
    let src = "spec imdp
state x: int in [0, 2] init 0
action go
transitions {
  [go] x == 0 -> [0.1, 0.3]: (x' = 2) + [0.7, 0.9]: (x' = 1)
  [] x > 0 -> true
}
unsafe fell: x == 2
verify {
  low_risk: Pmax(F unsafe) <= 0.25
  some_risk: Pmax(F unsafe) >= 0.05
}
";
    let spec = Spec::from_source("imdp.safe", src.to_string()).unwrap();
    for mode in [Mode::Coupled, Mode::Uncoupled] {
        let r = robust::verify(&spec, &RobustOptions { mode, ..RobustOptions::new(SolveOptions::default()) }).unwrap();
        let hi = r.properties[0].quantity.unwrap();
        let lo = r.properties[1].quantity.unwrap();
        assert!((hi.lower - 0.3).abs() < 1e-9 && (hi.upper - 0.3).abs() < 1e-9, "{hi:?}");
        assert!((lo.lower - 0.1).abs() < 1e-9 && (lo.upper - 0.1).abs() < 1e-9, "{lo:?}");
        assert_eq!(r.properties[0].holds, Some(false));
        assert_eq!(r.properties[1].holds, Some(true));
    }
}

/// Robust classes and shields against the plain analysis at sampled parameter points: a state
/// the plain model at a point calls unsafe (critical) is unsafe (at least critical) robustly,
/// and every robust shield that meets the bound meets it, by the plain verifier, on the plain
/// model at every sampled point.
fn check_classes(name: &str, bound: f64, k: usize) {
    use safespec_verifier::classes::{self, Class};
    let spec = load(name);
    let opts = SolverOptions::default();
    let report = robust::classes(&spec, Some(bound), &opts).unwrap();
    let imdp = robust::build(&spec).unwrap();
    let m = safespec_verifier::robust::IntervalModel { mdp: &imdp.mdp, intervals: &imdp.intervals };
    let (unsafe_set, goal) = classes::unsafe_and_goal(&imdp.mdp);
    let rc = safespec_verifier::robust::classes::classify(&m, &unsafe_set, goal.as_deref(), spec.model.delta, bound, &opts);
    let bx: Vec<(f64, f64)> = spec.model.params.iter().map(|p| (p.lo, p.hi)).collect();
    let mut shields_checked = 0;
    for point in grid(&bx, k) {
        let pt = Spec {
            file: spec.file.clone(),
            source: spec.source.clone(),
            model: interval::at_point(&spec.model, &point),
            warnings: Vec::new(),
        };
        let a = discrete::Analysis::new(&pt, Some(bound), &SolveOptions::default()).unwrap();
        let index = a.mdp.code_index();
        // Robust state s is plain state map[s] (same layout), when reachable at this point.
        let map: Vec<Option<usize>> = (0..imdp.mdp.num_states()).map(|s| index.get(imdp.mdp.code(s)).copied()).collect();
        for (s, t) in map.iter().enumerate() {
            let Some(t) = *t else { continue };
            let (robust_class, plain_class) = (rc.classes[s], a.classification.classes[t]);
            if plain_class == Class::Unsafe {
                assert_eq!(robust_class, Class::Unsafe, "{name} at {point:?}: state {} plain unsafe", imdp.mdp.show_state(s));
            }
            if plain_class == Class::Critical {
                assert_ne!(robust_class, Class::Safe, "{name} at {point:?}: state {} plain critical", imdp.mdp.show_state(s));
            }
        }
        for sh in report.shields.iter().filter(|s| s.meets_bound) {
            // The shield's flags moved onto the plain model's choices (same order per state).
            let mut allowed = vec![true; a.mdp.num_choices()];
            for (s, t) in map.iter().enumerate() {
                let Some(t) = *t else { continue };
                assert_eq!(imdp.mdp.choices(s).len(), a.mdp.choices(t).len());
                for (c, d) in imdp.mdp.choices(s).zip(a.mdp.choices(t)) {
                    allowed[d] = sh.allowed[c];
                }
            }
            let (pu, pg) = classes::unsafe_and_goal(&a.mdp);
            let plain = classes::evaluate(&a.mdp, &sh.name, String::new(), allowed, &pu, pg.as_deref(), bound, &SolveOptions::default());
            assert!(
                plain.worst_pmax_unsafe.lower <= sh.worst_pmax_unsafe.upper + TOL && plain.worst_pmax_unsafe.lower <= bound + TOL,
                "{name} at {point:?}: shield {} robustly {:?}, plainly {:?}",
                sh.name,
                sh.worst_pmax_unsafe,
                plain.worst_pmax_unsafe
            );
            shields_checked += 1;
        }
    }
    assert!(shields_checked > 0, "{name}: no shield meets {bound}");
}

#[test]
fn robust_classes_and_shields_hold_at_sampled_points() {
    check_classes("cliff_grid_slip.safe", 0.2, 6);
    check_classes("lossy_link.safe", 0.01, 4);
}
