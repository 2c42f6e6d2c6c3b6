//! The gate on a parametric discrete spec's artifact: the recorded mode must be the robust one
//! compile ships, the recorded box must be the one the spec (and the recorded observations)
//! justify, the shield's labels and rows must be the model's, and the shield's guarantee is
//! re-proved from the spec: the robust (uncoupled) worst case of `Pmax(F unsafe)` under the
//! shield, over the whole recorded box, within the spec's bound. The spec's properties are
//! judged over the same box as `verify` judges them (coupled, by region refinement).

use super::{Figures, Outcome, OutcomeKind, Settings};
use crate::error::{Error, Result};
use crate::robust::artifact::{box_ranges, on_box, MODE};
use crate::robust::RobustOptions;
use crate::shield::System;
use crate::spec::Spec;
use safespec_compiler::artifact as build;
use safespec_compiler::mdp::interval::{declared_box, ParamRange};
use safespec_compiler::mdp::OptDir;
use safespec_runtime::artifact::{Artifact, Safety};
use safespec_verifier::classes::unsafe_and_goal;
use safespec_verifier::robust::classes::restrict;
use safespec_verifier::robust::{robust_reach, IntervalModel};
use safespec_verifier::solve::{Reach, SolveOptions};

/// The box the artifact may record: the declared box, or the box the recorded observations
/// prune it to (re-pruned here from the given bytes, never taken from the artifact).
fn justified_box(spec: &Spec, path: &str, art: &Artifact, settings: &Settings) -> Result<Vec<ParamRange>> {
    let declared = declared_box(&spec.model);
    let recorded = art.provenance.data.iter().find(|d| d.role == super::plausible::OBSERVATIONS_ROLE);
    let want = match recorded {
        None => declared,
        Some(r) => {
            let Some(obs) = &settings.observations else {
                return Err(Error::PlausibleUnjustified {
                    path: path.into(),
                    what: format!("the artifact was built from observations `{}`, none were given", r.file),
                    help: format!("pass them: `safespec verify SPEC --artifact {path} --observations {}`", r.file),
                });
            };
            let got = safespec_runtime::artifact::sha256_hex(&obs.bytes);
            if got != r.sha256 {
                return Err(Error::PlausibleUnjustified {
                    path: path.into(),
                    what: format!("{} has SHA-256 {got}, the artifact records {}", obs.file, r.sha256),
                    help: "pass the exact observation file the artifact was compiled from".into(),
                });
            }
            let text = String::from_utf8_lossy(&obs.bytes);
            crate::robust::prune::prune_text(spec, &obs.file, &text, crate::robust::prune::DEFAULT_CONFIDENCE)?.pruned
        }
    };
    if art.plausible != box_ranges(&want) {
        let show = |r: &[safespec_runtime::artifact::Range]| {
            r.iter().map(|r| format!("{} in [{}, {}]", r.name, r.lo, r.hi)).collect::<Vec<_>>().join(", ")
        };
        return Err(Error::PlausibleUnjustified {
            path: path.into(),
            what: format!("it records the parameter box ({}), the spec justifies ({})", show(&art.plausible), show(&box_ranges(&want))),
            help: "recompile: `safespec compile SPEC` records the declared box (or the box its observations prune it to)".into(),
        });
    }
    Ok(want)
}

/// Every gate outcome of a parametric discrete spec's artifact (see the module docs).
pub(super) fn discrete(settings: &Settings, spec: &Spec, path: &str, art: &Artifact) -> Result<Vec<Outcome>> {
    let mismatch = |what: String| Error::ArtifactMismatch { path: path.into(), what };
    let Safety::Shield(shield) = &art.safety else {
        return Err(mismatch("a discrete spec's artifact must carry a shield".into()));
    };
    if shield.robust.as_deref() != Some(MODE) {
        return Err(mismatch(format!(
            "its shield records the mode {}, the spec's probabilities depend on parameters: its shield must be proven `{MODE}` over the parameter box",
            shield.robust.as_deref().map_or("none".to_string(), |m| format!("`{m}`"))
        )));
    }
    if shield.policy.is_some() {
        return Err(mismatch("its shield carries a policy; robust artifacts ship none".into()));
    }
    let bx = justified_box(spec, path, art, settings)?;
    let imdp = crate::robust::build(spec)?;
    super::shield::shield_matches(path, &imdp.mdp, shield)?;
    let props = crate::discrete::properties(spec, &imdp.mdp)?;
    let solve = SolveOptions { epsilon: settings.epsilon, ..SolveOptions::default() };
    let ropts = RobustOptions::new(solve);
    // The spec's claims over the recorded box, as `verify` judges them (coupled).
    let report = crate::robust::verify_on(spec, Some(&bx), &ropts)?;
    let mut out: Vec<Outcome> = report
        .properties
        .into_iter()
        .map(|r| {
            let mut o = Outcome::new(&r.name, OutcomeKind::Probability);
            o.holds = r.holds;
            o.figures = Figures::Probability { formula: r.formula, quantity: r.quantity };
            o.note = r.note.unwrap_or_else(|| format!("worst case over {} ({})", crate::robust::box_words(&r_box(&bx)), r.mode.as_str()));
            o.system = Some(System::Open);
            o
        })
        .collect();
    // The shield's guarantee, re-proved: the bound from the spec (or the caller), never the
    // artifact's.
    let (unsafe_set, _) = unsafe_and_goal(&imdp.mdp);
    let bound = crate::shield::bound_of(spec, &props, &unsafe_set, settings.bound);
    let iv = on_box(&imdp, spec, &bx)?;
    let keep = build::shield_choices(&imdp.mdp, shield);
    let (sub, sub_iv, open) = restrict(&IntervalModel { mdp: &imdp.mdp, intervals: &iv }, &keep);
    let reach = Reach { stay: None, target: &unsafe_set, opt: OptDir::Max };
    let worst =
        robust_reach(&IntervalModel { mdp: &sub, intervals: &sub_iv }, &reach, OptDir::Max, None, &ropts.solver).over_initial(&sub, true);
    let mut o = Outcome::new("artifact_shield", OutcomeKind::Shield);
    o.holds = safespec_verifier::check::decide(&worst, safespec_compiler::mdp::Relation::Le, bound.value);
    o.figures = Figures::Shield { shield: shield.name.clone(), bound: bound.value, bound_source: bound.source, pmax_unsafe: worst };
    o.note = format!(
        "robust worst case ({MODE}) over every policy the artifact's shield allows and every parameter value in {} ({open} states keep all actions), bound {}",
        crate::robust::box_words(&r_box(&bx)),
        bound.describe()
    );
    o.system = Some(System::UnderShield);
    out.push(o);
    // Claims the robust gate does not judge yet: unknown, never passed silently.
    for ir in crate::shield::deployed_properties(spec, &imdp.mdp)? {
        let mut o = Outcome::new(&ir.name, OutcomeKind::Probability);
        o.note = "properties of the deployed system are not checked on parametric specs yet: unknown".into();
        o.system = Some(System::UnderShield);
        out.push(o);
    }
    for region in &spec.model.regions {
        let mut o = Outcome::new(&region.name, OutcomeKind::Region);
        o.note = "declared regions are not checked on parametric specs yet: unknown".into();
        out.push(o);
    }
    Ok(out)
}

fn r_box(bx: &[ParamRange]) -> Vec<crate::robust::Range> {
    crate::robust::ranges(bx)
}
