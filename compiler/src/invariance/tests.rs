//! The invariance analysis against independent references: the braking cart's exact
//! discrete-time stopping condition and a brute-force search for a surviving action sequence,
//! and closed-loop runs of the invariant shield under adversarial actions and sampled parameters.

use super::*;
use crate::analytic::AnalyticSim;
use crate::ensemble::model_bounds;
use crate::rng::SplitMix64;
use crate::sim::Simulator;

const CART: &str = include_str!("../../../specs/braking_cart.safe");
const EGG: &str = include_str!("../../../specs/egg_curling.safe");

/// A double integrator with bounded acceleration and an uncertain actuator gain.
const DOUBLE_INTEGRATOR: &str = "spec double_integrator
state x: real in [-5, 5] init 0
state v: real in [-2, 2] init 0
action a: real in [-1, 1]
param k: real in [0.8, 1.2] true 1
dynamics {
  x' = x + 0.2 * v
  v' = v + 0.2 * k * a
}
unsafe wall: x > 4 | x < -4
";

/// Three dimensions: the braking cart with a brake that fades as it heats up.
const FADING_CART: &str = "spec fading_cart
state x: real in [0, 10] init 0
state v: real in [0, 4] init 1
state h: real in [0, 1] init 0
action b: real in [0, 3]
param mu: real in [0.3, 0.8] true 0.5
dynamics {
  x' = x + 0.2 * v
  v' = max(0, v - 0.2 * 2 * mu * b * (1 - 0.5 * h))
  h' = min(1, 0.9 * h + 0.05 * b)
}
unsafe crashed: x > 9.5
";

fn model(src: &str) -> Model {
    let c = safespec_lang::check_source(src);
    c.model.unwrap_or_else(|| panic!("{:?}", c.diagnostics))
}

fn settings(n: usize) -> InvarianceSettings {
    InvarianceSettings { cells_per_axis: Some(n), ..InvarianceSettings::default() }
}

/// The cart's exact test: from (x, v), full braking at the worst friction (optimal by
/// monotonicity: less speed and a smaller position are better, and `v'` is largest at the
/// smallest `mu` and `b`) never passes the wall.
fn cart_truly_safe(sim: &AnalyticSim, x: f64, v: f64) -> bool {
    let mut s = vec![x, v];
    if x > 9.5 {
        return false;
    }
    for _ in 0..200 {
        let o = sim.step(&s, &[3.0], &[0.2]).unwrap();
        if !o.is_safe() {
            return false;
        }
        if o.next == s {
            return true;
        }
        s = o.next;
    }
    true
}

/// Brute force, independent of the analysis: is there a sequence of actions from `actions`
/// (tried in order, depth-first) that survives `horizon` steps with parameters `p`?
fn survives(sim: &AnalyticSim, s: &[f64], actions: &[f64], p: &[f64], horizon: usize, budget: &mut usize) -> bool {
    if horizon == 0 {
        return true;
    }
    for a in actions {
        if *budget == 0 {
            return false;
        }
        *budget -= 1;
        let Ok(o) = sim.step(s, &[*a], p) else { continue };
        if o.is_safe() && (o.next.as_slice() == s || survives(sim, &o.next, actions, p, horizon - 1, budget)) {
            return true;
        }
    }
    false
}

#[test]
fn braking_cart_kernel_is_sound_against_the_stopping_condition() {
    let m = model(CART);
    let sim = AnalyticSim::new(&m).unwrap();
    let k = analyse(&m, &sim, &model_bounds(&m), &settings(64)).unwrap();
    assert!(k.stats.invariant_cells > 0);
    // Exact: every invariant cell's worst corner (largest x and v) can still stop in time.
    let mut claimed = 0usize;
    for (i, c) in k.class.iter().enumerate() {
        if *c == CellClass::Invariant {
            let b = k.grid.cell_box(&k.grid.coords(i));
            assert!(cart_truly_safe(&sim, b[0].hi, b[1].hi), "cell {b:?} claimed invariant but cannot stop");
            claimed += 1;
        }
    }
    // Coverage of the true kernel, on a fine sample.
    let (mut truth, mut covered) = (0usize, 0usize);
    for i in 0..200 {
        for j in 0..200 {
            let (x, v) = (10.0 * (f64::from(i) + 0.5) / 200.0, 5.0 * (f64::from(j) + 0.5) / 200.0);
            if cart_truly_safe(&sim, x, v) {
                truth += 1;
                covered += usize::from(k.class_at(&[x, v]) == Some(CellClass::Invariant));
            }
        }
    }
    let coverage = covered as f64 / truth as f64;
    eprintln!("braking cart 64x64 (+{} refinement): {claimed} invariant cells, coverage {coverage:.4}", k.stats.refinements);
    assert!(coverage > 0.5, "coverage {coverage}");
}

#[test]
fn braking_cart_claimed_states_survive_a_brute_force_search() {
    let m = model(CART);
    let sim = AnalyticSim::new(&m).unwrap();
    let k = analyse(&m, &sim, &model_bounds(&m), &settings(32)).unwrap();
    let mut rng = SplitMix64::new(7, 0);
    let mus: Vec<f64> = (0..=12).map(|i| 0.2 + 0.05 * f64::from(i)).collect();
    let actions = [3.0, 2.0, 1.0, 0.0];
    let mut checked = 0;
    for (i, c) in k.class.iter().enumerate() {
        if *c != CellClass::Invariant || i % 3 != 0 {
            continue;
        }
        let b = k.grid.cell_box(&k.grid.coords(i));
        for corner in [true, false] {
            let s = if corner { vec![b[0].hi, b[1].hi] } else { b.iter().map(|iv| iv.lo + rng.next_f64() * iv.width()).collect() };
            for mu in &mus {
                let mut budget = 100_000;
                assert!(survives(&sim, &s, &actions, &[*mu], 80, &mut budget), "state {s:?} claimed invariant crashes for mu={mu}");
            }
            checked += 1;
        }
    }
    assert!(checked > 50);
}

#[test]
fn braking_cart_point_queries() {
    let m = model(CART);
    let sim = AnalyticSim::new(&m).unwrap();
    let k = analyse(&m, &sim, &model_bounds(&m), &settings(64)).unwrap();
    // x = 7, v = 5: a crash is certain, whatever the brake does.
    let a = k.actions_at(&sim, &[7.0, 5.0], QuerySettings::default());
    assert!(a.is_empty(), "{a:?}");
    assert_ne!(a.class, Some(CellClass::Invariant));
    // Along v = 3, the states where braking still helps but not every brake does: the answer
    // is an upper range of brakes, each of which lets the cart stop in time for every mu
    // (checked with the truth at the successor).
    let mut helped = 0;
    for i in 0..=190 {
        let x = 0.05 * f64::from(i);
        let a = k.actions_at(&sim, &[x, 3.0], QuerySettings::default());
        let iv = a.intervals.clone().unwrap();
        if iv.is_empty() || iv[0].lo == 0.0 {
            continue;
        }
        helped += 1;
        assert_eq!(iv.last().unwrap().hi, 3.0);
        for i in &iv {
            for b in [i.lo, i.mid(), i.hi] {
                for mu in [0.2, 0.5, 0.8] {
                    let o = sim.step(&[x, 3.0], &[b], &[mu]).unwrap();
                    assert!(cart_truly_safe(&sim, o.next[0], o.next[1]), "x={x} b={b} mu={mu}");
                }
            }
        }
    }
    assert!(helped > 0);
    // Standing still far from the wall: every brake keeps it safe.
    let a = k.actions_at(&sim, &[1.0, 0.0], QuerySettings::default());
    assert_eq!(a.intervals.unwrap(), vec![Interval::new(0.0, 3.0)]);
    assert_eq!(a.class, Some(CellClass::Invariant));
}

/// Run the invariant shield in closed loop: from sampled states of invariant cells, for sampled
/// parameters, an adversary picks among the actions the cell's candidates permit (their ends
/// and midpoints, at random and the first one); the state must stay in invariant cells.
fn closed_loop(src: &str, n: usize, steps: usize, samples: usize) -> Kernel {
    let m = model(src);
    let sim = AnalyticSim::new(&m).unwrap();
    let bounds = model_bounds(&m);
    let k = analyse(&m, &sim, &bounds, &settings(n)).unwrap();
    let inv: Vec<usize> = (0..k.class.len()).filter(|i| k.class[*i] == CellClass::Invariant).collect();
    assert!(!inv.is_empty(), "{}: empty invariant set", m.name);
    let mut rng = SplitMix64::new(11, 0);
    for run in 0..samples {
        let cell = inv[rng.index_below(inv.len())];
        let b = k.grid.cell_box(&k.grid.coords(cell));
        let mut s: Vec<f64> = b.iter().map(|iv| iv.lo + rng.next_f64() * iv.width()).collect();
        let p: Vec<f64> = bounds.iter().map(|iv| if run % 3 == 0 { iv.lo } else { iv.lo + rng.next_f64() * iv.width() }).collect();
        for _ in 0..steps {
            let Some(here) = k.invariant_cell_at(&s) else { panic!("{}: left the set at {s:?}", m.name) };
            let allowed = k.cell_actions(&sim, here);
            assert!(!allowed.is_empty());
            let cand = &k.candidates[allowed[rng.index_below(allowed.len())]];
            let a: Vec<f64> = cand
                .iter()
                .map(|iv| match rng.index_below(3) {
                    0 => iv.lo,
                    1 => iv.hi,
                    _ => iv.mid(),
                })
                .collect();
            let o = sim.step(&s, &a, &p).unwrap();
            assert!(o.is_safe(), "{}: unsafe step from {s:?} with {a:?}, params {p:?}", m.name);
            assert_eq!(k.class_at(&o.next), Some(CellClass::Invariant), "{}: {s:?} -> {:?} left the set", m.name, o.next);
            s = o.next;
        }
    }
    k
}

#[test]
fn shield_closed_loop_braking_cart() {
    closed_loop(CART, 48, 60, 300);
}

#[test]
fn shield_closed_loop_egg_curling_keeps_the_whole_table() {
    // As shipped, with pushes from 0.05, the weakest push never moves the egg for any p in
    // [0.5, 10] (p·u ≤ 0.5 < 1): every state on the table is viable, so the set is the whole box.
    assert!(EGG.contains("action u: real in [0.05, 100]"));
    let k = closed_loop(EGG, 256, 20, 200);
    assert!(k.stats.invariant_fraction > 0.99, "{:?}", k.stats);
}

#[test]
fn egg_curling_with_weakest_push_0_1_has_no_viable_state() {
    // With the weakest push `0.1` (the double 0.1000000000000000055…), at p = 10 every push has
    // p·u > 1 and moves the egg by at least 5.5e-17 m: over an unbounded horizon it falls from
    // anywhere. The analysis (exact up to outward rounding) must not claim otherwise.
    let src = EGG.replace("action u: real in [0.05, 100]", "action u: real in [0.1, 100]");
    assert_ne!(src, EGG);
    let m = model(&src);
    let sim = AnalyticSim::new(&m).unwrap();
    let k = analyse(&m, &sim, &model_bounds(&m), &settings(64)).unwrap();
    assert_eq!(k.stats.invariant_cells, 0);
    assert!(10.0 * 0.1 > 1.0 - f64::EPSILON && (10.0f64).mul_add(0.1, -1.0) > 0.0);
}

#[test]
fn shield_closed_loop_double_integrator() {
    let k = closed_loop(DOUBLE_INTEGRATOR, 48, 60, 300);
    // Known kernel (continuous-time intuition): |v| small near the walls only; the centre with
    // v = 0 is viable and states heading into a wall too fast are not.
    assert_eq!(k.class_at(&[0.0, 0.0]), Some(CellClass::Invariant));
    assert_ne!(k.class_at(&[3.9, 2.0]), Some(CellClass::Invariant));
}

#[test]
fn shield_closed_loop_three_dimensions() {
    let k = closed_loop(FADING_CART, 16, 40, 200);
    assert_eq!(k.grid.dims(), 3);
    assert_eq!(k.class_at(&[0.0, 0.0, 0.0]), Some(CellClass::Invariant));
}

#[test]
fn refinement_only_grows_the_set() {
    let m = model(CART);
    let sim = AnalyticSim::new(&m).unwrap();
    let bounds = model_bounds(&m);
    let coarse = analyse(&m, &sim, &bounds, &InvarianceSettings { refinements: 0, ..settings(32) }).unwrap();
    let fine = analyse(&m, &sim, &bounds, &InvarianceSettings { refinements: 2, ..settings(32) }).unwrap();
    assert_eq!(fine.grid.n, vec![128, 128]);
    assert!(fine.stats.invariant_fraction >= coarse.stats.invariant_fraction);
    for (i, c) in coarse.class.iter().enumerate() {
        if *c == CellClass::Invariant {
            let b = coarse.grid.cell_box(&coarse.grid.coords(i));
            let mid: Vec<f64> = b.iter().map(Interval::mid).collect();
            assert_eq!(fine.class_at(&mid), Some(CellClass::Invariant));
        }
    }
}

#[test]
fn a_narrower_parameter_box_grows_the_set() {
    let m = model(CART);
    let sim = AnalyticSim::new(&m).unwrap();
    let wide = analyse(&m, &sim, &model_bounds(&m), &settings(32)).unwrap();
    let narrow = analyse(&m, &sim, &[Interval::new(0.6, 0.8)], &settings(32)).unwrap();
    assert!(narrow.stats.invariant_cells > wide.stats.invariant_cells);
}

#[test]
fn bad_input_is_a_typed_error() {
    let m = model(CART);
    let sim = AnalyticSim::new(&m).unwrap();
    let e = analyse(&m, &sim, &[], &InvarianceSettings::default()).unwrap_err();
    assert!(matches!(e, InvarianceError::Params { want: 1, got: 0 }));
    let e = analyse(&m, &sim, &model_bounds(&m), &InvarianceSettings { action_intervals: 0, ..Default::default() }).unwrap_err();
    assert!(matches!(e, InvarianceError::Settings(_)));
    let e = analyse(&m, &sim, &model_bounds(&m), &InvarianceSettings { cells_per_axis: Some(5000), ..Default::default() }).unwrap_err();
    assert!(matches!(e, InvarianceError::TooManyCells { .. }));
}

/// A drag term with the state twice (`v − 0.1·v·v`): the mean-value form proves at least as
/// much, and the shield stays sound in closed loop with it.
const DRAG_CART: &str = "spec drag_cart
state x: real in [0, 10] init 0
state v: real in [0, 4] init 1
action b: real in [0, 2]
param mu: real in [0.3, 0.6] true 0.5
dynamics {
  x' = x + 0.1 * v
  v' = max(0, v - 0.1 * (0.2 * v * v + mu * b))
}
unsafe crashed: x > 9.5
";

#[test]
fn mean_value_form_is_sound_and_no_worse() {
    let m = model(DRAG_CART);
    let sim = AnalyticSim::new(&m).unwrap();
    let bounds = model_bounds(&m);
    let plain = analyse(&m, &sim, &bounds, &settings(48)).unwrap();
    let mv = analyse(&m, &sim, &bounds, &InvarianceSettings { mean_value: true, ..settings(48) }).unwrap();
    assert!(mv.stats.invariant_cells >= plain.stats.invariant_cells, "{} < {}", mv.stats.invariant_cells, plain.stats.invariant_cells);
    eprintln!(
        "drag cart 48x48+1: natural {} invariant cells, with mean-value form {}",
        plain.stats.invariant_cells, mv.stats.invariant_cells
    );
    // Closed loop with the mean-value kernel: never unsafe, never out of the set.
    let mut rng = SplitMix64::new(5, 0);
    let inv: Vec<usize> = (0..mv.class.len()).filter(|i| mv.class[*i] == CellClass::Invariant).collect();
    for _ in 0..200 {
        let b = mv.grid.cell_box(&mv.grid.coords(inv[rng.index_below(inv.len())]));
        let mut s: Vec<f64> = b.iter().map(|iv| iv.lo + rng.next_f64() * iv.width()).collect();
        let p = [0.3 + 0.3 * rng.next_f64()];
        for _ in 0..60 {
            let here = mv.invariant_cell_at(&s).unwrap();
            let allowed = mv.cell_actions(&sim, here);
            let cand = &mv.candidates[allowed[rng.index_below(allowed.len())]];
            let a = [cand[0].lo + rng.next_f64() * cand[0].width()];
            let o = sim.step(&s, &a, &p).unwrap();
            assert!(o.is_safe());
            assert_eq!(mv.class_at(&o.next), Some(CellClass::Invariant), "{s:?} -> {:?}", o.next);
            s = o.next;
        }
    }
}

#[test]
fn closure_re_check_accepts_the_sets_and_catches_a_forged_cell() {
    for (src, n) in [(CART, 48), (DOUBLE_INTEGRATOR, 32), (FADING_CART, 12)] {
        let m = model(src);
        let sim = AnalyticSim::new(&m).unwrap();
        let mut k = analyse(&m, &sim, &model_bounds(&m), &settings(n)).unwrap();
        let checked = k.check_closure(&m, &sim).unwrap();
        assert_eq!(checked, (0..k.class.len()).filter(|i| k.class[*i] == CellClass::Invariant).count());
        // Forge: claim a non-invariant, non-unsafe element next to the set.
        let forged = (0..k.class.len()).find(|i| k.class[*i] == CellClass::NotInvariant).unwrap();
        k.class[forged] = CellClass::Invariant;
        assert!(k.check_closure(&m, &sim).is_err(), "{}: forged element {forged} accepted", m.name);
        // Forge: an unsafe element.
        k.class[forged] = CellClass::NotInvariant;
        let bad = (0..k.class.len()).find(|i| k.class[*i] == CellClass::UnsafeState).unwrap();
        k.class[bad] = CellClass::Invariant;
        assert!(matches!(k.check_closure(&m, &sim), Err(ClosureError::UnsafeElement(_))));
    }
}

#[test]
fn two_action_variables_get_candidate_boxes() {
    let src = "spec two_thrusters
state x: real in [-5, 5] init 0
state v: real in [-2, 2] init 0
action a: real in [-1, 1]
action c: real in [-1, 1]
param k: real in [0.8, 1.2] true 1
dynamics {
  x' = x + 0.2 * v
  v' = v + 0.1 * k * (a + c)
}
unsafe wall: x > 4 | x < -4
";
    let m = model(src);
    let sim = AnalyticSim::new(&m).unwrap();
    let k = analyse(&m, &sim, &model_bounds(&m), &settings(64)).unwrap();
    k.check_closure(&m, &sim).unwrap();
    let p = k.actions_at(&sim, &[1.5, 1.0], QuerySettings::default());
    assert!(p.intervals.is_none());
    assert!(!p.boxes.is_empty());
    for b in &p.boxes {
        for (a, c) in [(b[0].lo, b[1].lo), (b[0].hi, b[1].hi), (b[0].mid(), b[1].mid())] {
            for kk in [0.8, 1.0, 1.2] {
                let o = sim.step(&[1.5, 1.0], &[a, c], &[kk]).unwrap();
                assert_eq!(k.class_at(&o.next), Some(CellClass::Invariant));
            }
        }
    }
    // Speeding at the wall: nothing helps.
    assert!(k.actions_at(&sim, &[3.9, 2.0], QuerySettings::default()).is_empty());
}

/// The fixpoint's schedules (plain sweeps, the adaptive switch, the worklist from the first
/// sweep on) give the very same kernel: classes, witnesses, sweeps and successor boxes.
#[test]
fn fixpoint_schedules_agree_on_the_shipped_and_test_specs() {
    let egg01 = EGG.replace("action u: real in [0.05, 100]", "action u: real in [0.1, 100]");
    let cases: [(&str, InvarianceSettings); 7] = [
        (CART, settings(32)),
        (CART, InvarianceSettings { refinements: 2, ..settings(24) }),
        (DOUBLE_INTEGRATOR, settings(24)),
        (FADING_CART, settings(8)),
        (EGG, settings(64)),
        (&egg01, settings(64)),
        (DRAG_CART, InvarianceSettings { mean_value: true, param_splits: 2, ..settings(24) }),
    ];
    for (src, s) in &cases {
        let m = model(src);
        let sim = AnalyticSim::new(&m).unwrap();
        let bounds = model_bounds(&m);
        let old = analyse_scheduled(&m, &sim, &bounds, s, gfp::Schedule::Sweeps).unwrap();
        for schedule in [gfp::Schedule::Adaptive, gfp::Schedule::Worklist, gfp::Schedule::Alternate] {
            let new = analyse_scheduled(&m, &sim, &bounds, s, schedule).unwrap();
            assert_eq!(new.class, old.class, "{} {schedule:?}", m.name);
            let inv = |k: &Kernel| -> Vec<u16> {
                k.class.iter().zip(&k.witness).map(|(c, w)| if *c == CellClass::Invariant { *w } else { u16::MAX }).collect()
            };
            assert_eq!(inv(&new), inv(&old), "{} {schedule:?}", m.name);
            assert_eq!(new.stats.sweeps, old.stats.sweeps, "{} {schedule:?}", m.name);
            assert_eq!(new.stats.successor_evaluations, old.stats.successor_evaluations, "{} {schedule:?}", m.name);
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 24, ..proptest::prelude::ProptestConfig::default() })]

    /// Random small 1-D and 2-D linear specs: the worklist gives the plain sweeps' kernel.
    #[test]
    fn fixpoint_schedules_agree_on_random_specs(a in 0.5f64..1.3, b in -0.5f64..0.5, c in 0.05f64..0.6, wall in 1.0f64..4.5, two in proptest::bool::ANY, n in 4usize..40) {
        let src = if two {
            format!("spec r2\nstate x: real in [-5, 5] init 0\nstate v: real in [-2, 2] init 0\naction u: real in [-1, 1]\nparam k: real in [0.8, 1.2] true 1\ndynamics {{\n  x' = x + 0.2 * v\n  v' = {a} * v + {c} * k * u + {b} * 0.1 * x\n}}\nunsafe wall: x > {wall} | x < -{wall}\n")
        } else {
            format!("spec r1\nstate x: real in [-5, 5] init 0\naction u: real in [-1, 1]\nparam k: real in [0.8, 1.2] true 1\ndynamics {{\n  x' = {a} * x + {c} * k * u + {b}\n}}\nunsafe wall: x > {wall} | x < -{wall}\n")
        };
        let m = model(&src);
        let sim = AnalyticSim::new(&m).unwrap();
        let bounds = model_bounds(&m);
        let s = InvarianceSettings { refinements: 1, ..settings(if two { n.min(24) } else { 8 * n }) };
        let old = analyse_scheduled(&m, &sim, &bounds, &s, gfp::Schedule::Sweeps).unwrap();
        for schedule in [gfp::Schedule::Worklist, gfp::Schedule::Alternate] {
            let new = analyse_scheduled(&m, &sim, &bounds, &s, schedule).unwrap();
            proptest::prop_assert_eq!(&new.class, &old.class);
            proptest::prop_assert_eq!(&new.witness, &old.witness);
            proptest::prop_assert_eq!(new.stats.sweeps, old.stats.sweeps);
            proptest::prop_assert_eq!(new.stats.successor_evaluations, old.stats.successor_evaluations);
        }
    }
}

/// The set that shrinks one cell per sweep (egg curling with the weakest push 0.1 at 65 536
/// cells, as `classes --cells 65536` runs it): the fixpoint still takes one round per cell, but
/// each round re-tests only the cells next to the removed one, not the whole grid (the plain
/// sweeps did about 2.1·10⁹ cell tests here).
#[test]
fn a_set_shrinking_one_cell_per_sweep_costs_linear_work() {
    let src = EGG.replace("action u: real in [0.05, 100]", "action u: real in [0.1, 100]");
    let m = model(&src);
    let sim = AnalyticSim::new(&m).unwrap();
    let k = analyse(&m, &sim, &model_bounds(&m), &settings(65_536)).unwrap();
    assert_eq!(k.stats.invariant_cells, 0);
    let elements = 65_538;
    assert!(k.stats.sweeps > 65_000, "{:?}", k.stats);
    assert!(k.stats.cell_checks <= 3 * elements, "{:?}", k.stats);
}
