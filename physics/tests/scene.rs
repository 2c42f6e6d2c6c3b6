//! The step-descent scene: determinism, the flat and very-high cases, each unsafe reason in a
//! constructed case, the margins' consistency with the engine's sensors, and ensemble caution.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, missing_docs)]

use safespec_compiler::ensemble::{model_bounds, Ensemble};
use safespec_compiler::sim::{SimError, Simulator};
use safespec_lang::model::{Model, Verdict};
use safespec_physics::batch::{step_batch, with_threads, Job};
use safespec_physics::instances;
use safespec_physics::map::{self, Mode};
use safespec_physics::step_descent::{run, Episode, StepParams, Unsafe};
use safespec_physics::StepDescentSim;

fn spec() -> Model {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/step_descent.safe")).unwrap();
    let checked = safespec_lang::check_source(&src);
    assert!(!checked.has_errors(), "{:?}", checked.diagnostics);
    checked.model.unwrap()
}

fn at(height: f64, flipper: f64) -> StepParams {
    StepParams { height, flipper, ..StepParams::default() }
}

fn bits(e: &Episode) -> (Option<Unsafe>, [u64; 4], u32) {
    let m = e.margins;
    (e.verdict, [m.clearance.to_bits(), m.max_pitch.to_bits(), m.position_error.to_bits(), e.final_x.to_bits()], e.steps)
}

#[test]
fn episodes_are_bit_identical() {
    for p in [at(0.3, 0.6), at(0.45, -0.5), StepParams { mass: 21.3, com_offset: 0.017, friction: 0.55, ..at(0.2, 1.1) }] {
        assert_eq!(bits(&run(&p).unwrap()), bits(&run(&p).unwrap()));
    }
}

#[test]
fn flat_ground_with_a_neutral_angle_is_safe_for_every_corner() {
    for mass in [18.0, 22.0] {
        for com_offset in [-0.03, 0.03] {
            for friction in [0.4, 1.2] {
                for torque_limit in [20.0, 30.0] {
                    let p = StepParams { mass, com_offset, friction, torque_limit, ..at(0.0, 0.0) };
                    let e = run(&p).unwrap();
                    assert_eq!(e.verdict, None, "{p:?}: {e:?}");
                    assert!(e.margins.clearance > 0.0 && e.margins.max_pitch < 0.1, "{e:?}");
                }
            }
        }
    }
}

#[test]
fn a_very_high_step_is_unsafe_for_every_angle() {
    for k in 0..6 {
        let a = -1.0 + 2.5 * f64::from(k) / 5.0;
        let e = run(&at(0.9, a)).unwrap();
        assert!(e.verdict.is_some(), "a = {a}: {e:?}");
    }
}

#[test]
fn a_nose_dive_with_raised_flippers_hits_the_camera() {
    let e = run(&at(0.35, -0.5)).unwrap();
    assert_eq!(e.verdict, Some(Unsafe::FragileContact("camera")), "{e:?}");
    assert!(e.margins.clearance <= 0.0);
    assert!(e.steps < 180, "the episode stops at the contact");
}

#[test]
fn pitch_past_the_flip_limit_is_flipped() {
    // A moderate step pitches the robot by about 0.2 rad; with a 0.1 rad limit that is a flip.
    let e = run(&StepParams { flip_limit: 0.1, ..at(0.2, 0.5) }).unwrap();
    assert_eq!(e.verdict, Some(Unsafe::Flipped), "{e:?}");
    assert!(e.margins.max_pitch > 0.1);
}

#[test]
fn missing_the_target_is_off_target() {
    let far = run(&StepParams { target_x: 3.0, ..at(0.0, 0.0) }).unwrap();
    assert_eq!(far.verdict, Some(Unsafe::OffTarget), "{far:?}");
    // Without friction the tracks have no grip: the robot stays where it started.
    let stall = run(&StepParams { friction: 0.0, ..at(0.0, 0.0) }).unwrap();
    assert_eq!(stall.verdict, Some(Unsafe::OffTarget), "{stall:?}");
    assert!(stall.final_x < -0.4, "{stall:?}");
}

#[test]
fn analytic_clearance_agrees_with_the_engine_sensors() {
    // A fragile verdict (from Rapier's sensor intersections or the analytic clearance) always
    // comes with clearance <= 0; a safe episode has clearance > 0.
    for h in [0.1, 0.3, 0.5] {
        for a in [-0.8, 0.2, 1.2] {
            let e = run(&at(h, a)).unwrap();
            match e.verdict {
                Some(Unsafe::FragileContact(_)) => assert!(e.margins.clearance <= 0.0, "{e:?}"),
                None => assert!(e.margins.clearance > 0.0, "{e:?}"),
                _ => {}
            }
        }
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    assert!(matches!(run(&StepParams { mass: f64::NAN, ..at(0.1, 0.0) }), Err(SimError::Physics(_))));
    assert!(matches!(run(&at(-0.1, 0.0)), Err(SimError::Physics(_))));
    let sim = StepDescentSim::from_model(&spec()).unwrap();
    assert!(matches!(sim.step(&[0.1, 0.2], &[0.0], &[20.0, 0.0, 0.8, 25.0]), Err(SimError::Dimension { .. })));
}

#[test]
fn the_simulator_binds_the_spec_arguments() {
    let sim = StepDescentSim::from_model(&spec()).unwrap();
    assert_eq!(sim.state_names(), ["h"]);
    assert_eq!(sim.action_names(), ["a"]);
    assert_eq!(sim.param_names(), ["mass", "com", "mu", "torque"]);
    let p = sim.params_for(&[0.25], &[0.7], &[19.0, 0.01, 0.6, 22.0]).unwrap();
    assert_eq!((p.height, p.flipper, p.mass, p.com_offset, p.friction, p.torque_limit), (0.25, 0.7, 19.0, 0.01, 0.6, 22.0));
    let o = sim.step(&[0.35], &[-0.5], &[20.0, 0.0, 0.8, 25.0]).unwrap();
    assert_eq!(o.next, vec![0.35]);
    assert_eq!(o.violation.as_deref(), Some("fragile_contact:camera"));
    assert!(o.margin.unwrap() < 0.0);
    // The signed margin's sign is the verdict's.
    for (h, a) in [(0.0, 0.0), (0.3, 0.8), (0.6, -1.0), (0.5, 1.5)] {
        let o = sim.step(&[h], &[a], &[20.0, 0.0, 0.8, 25.0]).unwrap();
        assert_eq!(o.margin.unwrap() >= 0.0, o.is_safe(), "({h}, {a}): {o:?}");
    }
}

#[test]
fn the_ensemble_is_never_less_cautious_than_its_rule_allows() {
    let mut model = spec();
    let sim = StepDescentSim::from_model(&model).unwrap();
    let insts = instances::instances(&model).unwrap();
    assert_eq!(insts.len(), 24);
    // `all`: an ensemble-safe cell is safe for every instance; with the spec's fraction rule,
    // for at least 70 % of them. Checked through the compiler's ensemble on the trait.
    for verdict in [Verdict::All, Verdict::Fraction(0.7)] {
        model.ensemble.verdict = verdict;
        let ens = Ensemble::new(&sim, &model, model_bounds(&model)).unwrap();
        for (h, a) in [(0.0, 0.0), (0.33, 0.1), (0.5, 1.4)] {
            let j = ens.judge(&[h], &[a]).unwrap();
            let safe: Vec<bool> = insts.iter().map(|p| sim.step(&[h], &[a], p).unwrap().is_safe()).collect();
            let n_safe = safe.iter().filter(|&&s| s).count();
            assert_eq!(j.safe_instances, n_safe);
            if j.safe {
                match verdict {
                    Verdict::All => assert!(safe.iter().all(|&s| s), "({h}, {a})"),
                    _ => assert!(n_safe * 10 >= 7 * safe.len(), "({h}, {a})"),
                }
            }
            assert_eq!(instances::combine(verdict, &safe).unwrap(), j.safe, "map and ensemble agree at ({h}, {a})");
        }
    }
}

#[test]
fn a_small_map_has_the_seed_structure_and_is_deterministic() {
    let model = spec();
    let m = map::compute(&model, 8, 6, Mode::True).unwrap();
    let (safe, unsafe_) = m.counts();
    assert!(safe > 0 && unsafe_ > 0, "{}", m.summary());
    assert!(m.cells[0].iter().filter(|c| c.safe).count() >= 4, "most angles are safe on flat ground");
    assert!(m.nothing_safe_from().is_some(), "{}", m.summary());
    let again = map::compute(&model, 8, 6, Mode::True).unwrap();
    assert_eq!(m.to_json(), again.to_json());
    assert_eq!(m.to_csv(), again.to_csv());
}

#[test]
fn batches_keep_order_and_match_single_steps_on_any_pool() {
    let sim = StepDescentSim::from_model(&spec()).unwrap();
    let jobs: Vec<Job> = [(0.0, 0.0), (0.35, -0.5), (0.2, 1.0), (0.6, 0.7)]
        .iter()
        .map(|&(h, a)| Job { state: vec![h], action: vec![a], params: vec![20.0, 0.0, 0.8, 25.0] })
        .collect();
    let single: Vec<_> = jobs.iter().map(|j| sim.step(&j.state, &j.action, &j.params).unwrap()).collect();
    for threads in [1, 2] {
        let batch = with_threads(Some(threads), || step_batch(&sim, &jobs)).unwrap();
        let batch: Vec<_> = batch.into_iter().map(Result::unwrap).collect();
        assert_eq!(batch, single, "{threads} threads");
    }
    assert!(with_threads(Some(0), || ()).is_err());
}
