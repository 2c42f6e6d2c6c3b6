//! Robust shields for artifacts: `compile` on a parametric discrete spec ships the shield
//! chosen against the worst parameters of a box (the declared one, or one narrowed by
//! observations) in the uncoupled semantics, and records the box (the artifact's
//! `plausible`) and the mode (the shield's `robust`). Its guarantee — the robust worst case of
//! `Pmax(F unsafe)` under the shield is within the bound — then holds for every parameter value
//! in the box. The gate re-derives the box and re-proves the guarantee from the spec.

use crate::error::{Error, Result};
use crate::shield::ShieldBound;
use crate::spec::Spec;
use safespec_compiler::artifact as build;
use safespec_compiler::mdp::interval::{IntervalMdp, Intervals, ParamRange};
use safespec_lang::model::ShieldKind;
use safespec_runtime::artifact::{Range, Shield};
use safespec_verifier::classes::unsafe_and_goal;
use safespec_verifier::robust::classes as rc;
use safespec_verifier::robust::{IntervalModel, RobustOptions as SolverOptions};

/// The robust semantics recorded in artifacts (`Shield::robust`).
pub const MODE: &str = "uncoupled";

/// The probability intervals of `imdp` over `bx`, an error located in `spec`.
pub fn on_box(imdp: &IntervalMdp, spec: &Spec, bx: &[ParamRange]) -> Result<Intervals> {
    imdp.on_box(bx).map_err(|e| Error::Robust {
        file: spec.file.clone(),
        line_col: e.span().filter(|sp| sp.end > sp.start).map(|sp| spec.line_col(sp.start)),
        source: Box::new(e),
    })
}

/// A box as the artifact's `plausible` ranges.
pub fn box_ranges(bx: &[ParamRange]) -> Vec<Range> {
    bx.iter().map(|r| Range { name: r.name.clone(), lo: r.lo, hi: r.hi }).collect()
}

/// What robust artifacts cannot carry yet, refused with [`Error::RobustArtifact`]: a policy
/// file, a shield block's `require` and `kind: best` (each needs a robust check of its own).
pub fn refuse_unsupported(spec: &Spec, policy_file: bool) -> Result<()> {
    let refuse = |what: &str| {
        Err(Error::RobustArtifact {
            file: spec.file.clone(),
            message: format!("{what} is not supported for parametric discrete specs yet (robust shields only)\n  help: remove it, or fix the parameters (a point range) to compile a plain shield"),
        })
    };
    if policy_file {
        return refuse("`--policy` (a tabular policy shipped with the shield)");
    }
    if let Some(s) = &spec.model.shield {
        if !s.require.is_empty() {
            return refuse("a shield block's `require`");
        }
        if s.kind == Some(ShieldKind::Best) {
            return refuse("`kind: best` (the constrained-optimal shield)");
        }
    }
    Ok(())
}

/// A robust shield with its summary line and bound, or the bound with why none ships.
pub type Made = std::result::Result<(Shield, String, ShieldBound), (ShieldBound, String)>;

/// The robust shield of `spec` over the box `bx`, or why none ships (no shield of the asked
/// kind meets the bound for every parameter value in `bx`): the shield (mode recorded), a
/// summary line and the bound.
pub fn shield(spec: &Spec, bx: &[ParamRange], bound: Option<f64>) -> Result<Made> {
    let imdp = super::build(spec)?;
    let props = crate::discrete::properties(spec, &imdp.mdp)?;
    let (unsafe_set, goal) = unsafe_and_goal(&imdp.mdp);
    let b = crate::shield::bound_of(spec, &props, &unsafe_set, bound);
    let iv = on_box(&imdp, spec, bx)?;
    let m = IntervalModel { mdp: &imdp.mdp, intervals: &iv };
    let c = rc::classify(&m, &unsafe_set, goal.as_deref(), spec.model.delta, b.value, &SolverOptions::default());
    let kind = spec.model.shield.as_ref().and_then(|s| s.kind);
    let best = match kind {
        None => rc::recommended(&c),
        Some(k) => c.shields.iter().find(|s| s.name == k.name() && s.meets_bound),
    };
    let words = super::box_words(&super::ranges(bx));
    let Some(best) = best else {
        let kind = crate::shield::kind_name(kind);
        return Ok(Err((
            b,
            format!("no shield of kind `{kind}` meets Pmax(F unsafe) <= {} for every parameter value in {words}", b.describe()),
        )));
    };
    let mut shield = build::shield_table(&imdp.mdp, &best.allowed, &best.name, b.value, best.worst_pmax_unsafe.upper);
    shield.bound_source = Some(b.source.as_str().to_string());
    shield.robust = Some(MODE.into());
    let summary = format!(
        "robust shield `{}` over {} states (worst Pmax(F unsafe) ≤ {} ≤ bound {} for every parameter value in {words}, {MODE})",
        shield.name,
        shield.states.len(),
        crate::text::numbers(&[(shield.worst_pmax_unsafe, crate::text::Round::Up)], &[b.value]).concat(),
        b.describe()
    );
    Ok(Ok((shield, summary, b)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use safespec_compiler::mdp::{self, interval, BuildOptions};
    use safespec_verifier::graph::Preds;
    use safespec_verifier::solve::{self, Reach, SolveOptions};

    fn spec(name: &str) -> Spec {
        Spec::load(&format!("{}/../specs/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
    }

    /// The plain `Pmax(F unsafe)` under `shield` of the plain model at parameter `point`:
    /// built by the plain builder from the substituted spec, the shield applied by state
    /// values and labels, solved by the plain solver (independent of the interval code).
    fn plain_under_shield(spec: &Spec, shield: &Shield, point: &[f64]) -> f64 {
        let m = mdp::build(&interval::at_point(&spec.model, point), &BuildOptions::default()).unwrap();
        let keep = build::shield_choices(&m, shield);
        let (sub, _) = m.restrict(&keep);
        let (unsafe_set, _) = unsafe_and_goal(&sub);
        let q = Reach { stay: None, target: &unsafe_set, opt: mdp::OptDir::Max };
        solve::reach(&sub, &Preds::new(&sub), &q, &SolveOptions::default()).over_initial(&sub, true).upper
    }

    /// Points of the box: its corners, its centre and a few inner points.
    fn points(bx: &[ParamRange]) -> Vec<Vec<f64>> {
        let mut out: Vec<Vec<f64>> = vec![Vec::new()];
        for r in bx {
            let vals = [r.lo, r.lo + 0.3 * (r.hi - r.lo), 0.5 * (r.lo + r.hi), r.hi];
            out = out.iter().flat_map(|p| vals.iter().map(move |v| [p.clone(), vec![*v]].concat())).collect();
        }
        out
    }

    #[test]
    fn the_robust_shield_holds_at_every_sampled_parameter_point() {
        for (name, bound) in [("cliff_grid_slip.safe", None), ("lossy_link.safe", None), ("lossy_link.safe", Some(0.3))] {
            let s = spec(name);
            let bx = interval::declared_box(&s.model);
            let (shield, _, b) = shield(&s, &bx, bound).unwrap().unwrap();
            assert!(shield.worst_pmax_unsafe <= b.value);
            let mut worst_seen = 0.0f64;
            for p in points(&bx) {
                let v = plain_under_shield(&s, &shield, &p);
                assert!(v <= shield.worst_pmax_unsafe + 1e-9, "{name} at {p:?}: plain {v} > robust {}", shield.worst_pmax_unsafe);
                worst_seen = worst_seen.max(v);
            }
            if bound == Some(0.3) {
                // The looser bound lets plain `send` through: the worst case is not trivially 0.
                assert!(worst_seen > 0.0, "{name}: {worst_seen}");
            }
        }
    }

    #[test]
    fn narrowing_the_box_to_small_losses_keeps_or_widens_the_shield() {
        let s = spec("lossy_link.safe");
        let bx = interval::declared_box(&s.model);
        let (wide, _, _) = shield(&s, &bx, Some(0.05)).unwrap().unwrap();
        let narrow: Vec<ParamRange> =
            bx.iter().map(|r| ParamRange { name: r.name.clone(), lo: r.lo, hi: r.lo + 0.1 * (r.hi - r.lo) }).collect();
        let (tight, _, _) = shield(&s, &narrow, Some(0.05)).unwrap().unwrap();
        let count = |sh: &Shield| sh.states.iter().map(|r| r.allowed.len()).sum::<usize>();
        assert!(count(&tight) >= count(&wide), "{} < {}", count(&tight), count(&wide));
        for p in points(&narrow) {
            assert!(plain_under_shield(&s, &tight, &p) <= 0.05 + 1e-9, "{p:?}");
        }
    }
}
