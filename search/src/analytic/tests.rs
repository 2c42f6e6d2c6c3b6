use super::*;
use safespec_lang::model::Model;

fn egg(extra_policy: &str) -> Model {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/egg_curling.safe")).unwrap();
    let src = src.replace("  u = exp(th0 + th1 * x)\n", &format!("  u = exp(th0 + th1 * x)\n{extra_policy}"));
    let c = safespec_lang::check_source(&src);
    c.model.unwrap_or_else(|| panic!("{:?}", c.diagnostics))
}

#[test]
fn quadrature_nodes_are_symmetric_and_inside_the_band() {
    let n = quadrature_nodes();
    assert_eq!(n.len(), NODES);
    for (a, b) in n.iter().zip(n.iter().rev()) {
        assert!((a + b).abs() < 1e-8, "{a} {b}");
    }
    assert!(n.iter().all(|e| e.abs() < TRUNCATION));
    // Variance of the truncated normal at ±3: 1 − 2·3·φ(3)/(1 − 2Φ(−3)) ≈ 0.9733 (the
    // probability midpoints of 16 bins under-weight the tails a little: ≈ 0.91).
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    let var = n.iter().map(|e| e * e).sum::<f64>() / NODES as f64;
    assert!((var - 0.9733).abs() < 0.08, "{var}");
}

#[test]
fn gaussian_policy_keeps_the_whole_band_safe() {
    // Without exploration the declared box (p ≤ 10) allows u ≤ e/10; the Gaussian policy's
    // mean must stay 3σ below it, and the search should get there.
    let model = egg("  noise u = 0.02\n");
    let mut s = RunSettings::from_model(&model);
    s.explore = false;
    let r = run(&model, &[], &s).unwrap();
    let u = r.actions[0].1[0];
    let limit = std::f64::consts::E / 10.0 - TRUNCATION * 0.02;
    assert!(u <= limit + 1e-9, "mean {u} leaves the band unsafe (limit {limit})");
    assert!(u >= limit - 1e-3, "mean {u} far below the limit {limit}");
}

#[test]
fn gaussian_policy_executions_never_fall() {
    let model = egg("  noise u = 0.03\n");
    for seed in 0..4 {
        let mut s = RunSettings::from_model(&model);
        s.seed = seed;
        let r = run(&model, &[], &s).unwrap();
        assert_eq!(r.unsafe_executions, 0, "seed {seed}");
        assert!(r.real_evaluations > 0);
        // The real limit is e/2 (p = 2); every sampled push stayed below it.
        assert!(r.observations.iter().all(|o| o.action[0] <= std::f64::consts::E / 2.0), "seed {seed}");
    }
}

fn spec_model(file: &str, extra: &str) -> Model {
    let src = std::fs::read_to_string(format!("{}/../specs/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap() + extra;
    let c = safespec_lang::check_source(&src);
    c.model.unwrap_or_else(|| panic!("{:?}", c.diagnostics))
}

#[test]
fn a_horizon_inf_property_makes_the_search_demand_safety_forever() {
    use crate::SearchProblem;
    // Proportional braking is safe for the 20-step horizon but not provable forever (it stops
    // only in the limit): with `policy safe horizon inf` the search may not accept it.
    for (extra, forever) in [("", false), ("\nverify {\n  forever: policy safe horizon inf\n}\n", true)] {
        let model = spec_model("braking_cart.safe", extra);
        let sim = safespec_compiler::analytic::AnalyticSim::new(&model).unwrap();
        let bounds = safespec_compiler::ensemble::model_bounds(&model);
        let p = AnalyticProblem::new(&model, &sim, bounds, Vec::new()).unwrap();
        assert_eq!(p.is_safe(&[1.0]).unwrap(), !forever, "forever = {forever}");
    }
    // The double integrator's linear feedback is proven forever, so the search keeps it.
    let model = spec_model("double_integrator.safe", "");
    let sim = safespec_compiler::analytic::AnalyticSim::new(&model).unwrap();
    let p = AnalyticProblem::new(&model, &sim, safespec_compiler::ensemble::model_bounds(&model), Vec::new()).unwrap();
    assert!(p.forever.is_some());
    assert!(p.is_safe(&[1.0, 1.5]).unwrap());
}
