//! The expression simulator: outcomes agree with the reference evaluator, and the signed margin
//! agrees with the unsafe verdict (≥ 0 exactly when safe, away from boundaries).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use proptest::prelude::*;
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::expr::Interval;
use safespec_compiler::sim::{BoxSafety, IntervalSimulator, Simulator};
use safespec_lang::eval::{eval, Env};
use safespec_lang::model::{Dynamics, Model, Value};

fn model(unsafe_pred: &str) -> Model {
    let src = format!(
        "spec t\nstate x: real in [-5, 5] init 0\naction u: real in [-3, 3]\nparam p: real in [0.5, 2] true 1\n\
         dynamics {{\n  x' = x + p * u\n}}\nunsafe bad: {unsafe_pred}\nreward 1 / (1 + x' * x')\n"
    );
    let c = safespec_lang::check_source(&src);
    c.model.unwrap_or_else(|| panic!("{src}\n{:?}", c.diagnostics))
}

const PREDS: [&str; 4] = ["x < 0 | x > 2", "(x > 1 & x < 1.5) | !(x >= -1)", "!(x < 3)", "x <= -1 | 2 <= x"];

proptest! {
    #[test]
    fn margin_sign_matches_the_verdict(k in 0..PREDS.len(), x in -5.0..5.0f64, u in -3.0..3.0f64, p in 0.5..2.0f64) {
        let m = model(PREDS[k]);
        let sim = AnalyticSim::new(&m).unwrap();
        let o = sim.step(&[x], &[u], &[p]).unwrap();
        let margin = o.margin.unwrap();
        if margin.abs() > 1e-12 {
            prop_assert_eq!(margin >= 0.0, o.is_safe(), "{}: x'={} margin={}", PREDS[k], o.next[0], margin);
        }
        // Next state and reward agree with the reference evaluator.
        let Dynamics::Expr(d) = &m.dynamics else { panic!() };
        let env = Env { state: &[Value::Real(x)], next: &[], action: &[u], param: &[p], theta: &[] };
        prop_assert_eq!(eval(&d[0], &env).unwrap().as_f64().unwrap(), o.next[0]);
        // The interval view agrees at a point.
        let pt = |v: f64| [Interval::point(v)];
        match sim.classify(&pt(x), &pt(u), &pt(p)) {
            BoxSafety::Safe => prop_assert!(o.is_safe()),
            BoxSafety::Unsafe => prop_assert!(!o.is_safe()),
            BoxSafety::Unknown => {}
        }
    }
}

#[test]
fn violation_names_the_predicate() {
    let m = model("x < 0");
    let sim = AnalyticSim::new(&m).unwrap();
    let o = sim.step(&[1.0], &[-2.0], &[1.0]).unwrap();
    assert_eq!(o.violation.as_deref(), Some("bad"));
    assert_eq!(o.margin, Some(-1.0));
    assert!((o.reward - 0.5).abs() < 1e-15);
    // x' = 0 is on the boundary and safe.
    let o = sim.step(&[1.0], &[-1.0], &[1.0]).unwrap();
    assert!(o.is_safe());
    assert_eq!(o.margin, Some(0.0));
    assert!(sim.step(&[1.0], &[1.0, 2.0], &[1.0]).is_err());
}
