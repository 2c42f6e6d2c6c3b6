use super::*;
use crate::real::RealData;
use safespec_compiler::analytic::AnalyticSim;
use safespec_lang::model::Model;

fn egg() -> Model {
    safespec_lang::check_source(include_str!("../../../specs/egg_curling.safe")).model.unwrap()
}

#[test]
fn heldout_labels_match_the_closed_form_truth() {
    let model = egg();
    let sim = AnalyticSim::new(&model).unwrap();
    let l = Learner::new(&model, &sim, 0).unwrap();
    let h = l.heldout(15).unwrap();
    assert_eq!(h.len(), 225);
    for (x, u) in h.x.iter().zip(&h.unsafe_) {
        // True friction 2: the egg falls iff x − max(0, ln(2u)) < 0.
        let truth = x[0] - (2.0 * x[1]).ln().max(0.0) < 0.0;
        assert_eq!(*u, truth, "{x:?}");
    }
}

#[test]
fn loop_on_egg_curling_keeps_training_and_heldout_fn_zero() {
    let model = egg();
    let sim = AnalyticSim::new(&model).unwrap();
    let mut s = Settings::from_model(&model, 2, 3).unwrap();
    s.grid = 20;
    s.train.scaling = None;
    if let Some(r) = s.radius.get_mut(1) {
        *r = 0.2;
    }
    let l = Learner::new(&model, &sim, s.extra_starts).unwrap();
    let op = RealData { points: vec![vec![1.0, 0.1], vec![1.0, 0.2], vec![1.5, 0.3], vec![2.0, 0.5]], trajectory: vec![String::new(); 4] };
    let r = l.run(&op, &s, &mut |_| {}).unwrap();
    assert_eq!(r.iterations.len(), 3);
    for (it, snap) in r.iterations.iter().zip(&r.snapshots) {
        assert_eq!(it.heldout.fn_, 0, "iteration {}", it.iteration);
        let missed = snap.data.x.iter().zip(&snap.data.unsafe_).filter(|(x, u)| **u && snap.model.is_safe(x)).count();
        assert_eq!(missed, 0, "training FN in iteration {}", it.iteration);
        // Every executed point was safe on the real system, and S_i called it safe first.
        if let Some(p) = &it.policy {
            assert_eq!(p.real_violations, 0);
            assert!(p.visited.iter().all(|v| l.truly_safe(v)));
        }
    }
}

#[test]
fn specs_without_true_values_are_refused() {
    let src = include_str!("../../../specs/egg_curling.safe").replace("true 2", "");
    let model = safespec_lang::check_source(&src).model.unwrap();
    let sim = AnalyticSim::new(&model).unwrap();
    assert!(matches!(Learner::new(&model, &sim, 0), Err(LoopError::Unsupported(_))));
}
