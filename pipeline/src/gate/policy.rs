//! The artifact's policy, checked from every start state: over the rollout's horizon by
//! interval proof (`policy safe [horizon N]`), forever by the closed loop's invariant set
//! (`policy safe horizon inf`), or on ensemble instances (physics scenes). Not proven: a
//! concrete unsafe rollout, replayed on a freshly compiled simulator, is the counterexample.

use super::{Counterexample, Figures, Outcome, OutcomeKind, RolloutStep};
use crate::checks;
use crate::error::{Error, Result};
use crate::names::{named, verdict_name, VarNames};
use crate::simulator::simulator_for;
use crate::spec::Spec;
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::ensemble::Ensemble;
use safespec_compiler::expr::Interval;
use safespec_compiler::sim::Simulator;
use safespec_lang::model::Dynamics;
use safespec_runtime::artifact::Artifact;
use safespec_runtime::query::Runtime;
use safespec_search::analytic::{start_states, AnalyticProblem};
use safespec_search::sampled::SampledProblem;
use safespec_search::SearchProblem;

/// `policy safe [horizon N]`: an interval proof over the artifact's whole plausible box.
pub(super) fn policy_safe(spec: &Spec, rt: &Runtime, ens: &Ensemble<'_>, name: &str) -> Result<Outcome> {
    let model = &spec.model;
    let mut o = Outcome::new(name, OutcomeKind::PolicySafe);
    let art = rt.artifact();
    let Some(pol) = &art.policy else {
        o.note = "the artifact has no policy".into();
        return Ok(o);
    };
    if matches!(model.dynamics, Dynamics::Scene(_)) {
        return scene_policy(spec, art, ens, o);
    }
    let asim = AnalyticSim::new(model).map_err(Error::eval)?;
    let bounds: Vec<Interval> = art.plausible.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
    let instances = checks::probe_params(&bounds);
    let problem = AnalyticProblem::new(model, &asim, bounds.clone(), instances.clone()).map_err(Error::eval)?;
    o.figures = Figures::Policy { theta: named(&pol.theta_names, &pol.theta), instances: None };
    if problem.is_safe(&pol.theta).map_err(Error::eval)? {
        o.holds = Some(true);
        o.note = format!("interval proof over the whole plausible box, for {} step(s) from every start state", problem.horizon());
        return Ok(o);
    }
    // Not proven: look for a concrete unsafe rollout, and replay it on a freshly compiled
    // simulator before reporting it.
    let starts = start_states(model).map_err(Error::eval)?;
    if let Some(ce) = replayed_rollout(model, &asim, &problem, &starts, &instances, &pol.theta, problem.horizon())? {
        o.holds = Some(false);
        o.counterexample = Some(ce);
        o.note = "an unsafe rollout under a plausible parameter".into();
        return Ok(o);
    }
    o.note = "not proven safe, and no unsafe rollout found at the probed parameters".into();
    Ok(o)
}

/// The first unsafe rollout of `horizon` steps from one of `starts` at one of `instances`
/// under θ, replayed on a freshly compiled simulator, as a counterexample (`None`: none found).
fn replayed_rollout(
    model: &safespec_lang::model::Model,
    asim: &AnalyticSim,
    problem: &AnalyticProblem<'_>,
    starts: &[Vec<f64>],
    instances: &[Vec<f64>],
    theta: &[f64],
    horizon: usize,
) -> Result<Option<Counterexample>> {
    let names = VarNames::of(model);
    let fresh = AnalyticSim::new(model).map_err(Error::eval)?;
    for s0 in starts {
        for p in instances {
            let Some(trace) = checks::unsafe_rollout(asim, problem, s0, p, theta, horizon).map_err(Error::eval)? else {
                continue;
            };
            let replay = checks::unsafe_rollout(&fresh, problem, s0, p, theta, horizon).map_err(Error::eval)?;
            let steps: Vec<RolloutStep> =
                trace.iter().map(|(s, a)| RolloutStep { state: named(&names.states, s), action: named(&names.actions, a) }).collect();
            return Ok(Some(Counterexample::Rollout { params: named(&names.params, p), steps, replays: replay.as_ref() == Some(&trace) }));
        }
    }
    Ok(None)
}

/// Steps of the rollout searched for a counterexample when `policy safe horizon inf` is not
/// proven.
pub const FOREVER_ROLLOUT: usize = 1000;

/// `policy safe horizon inf`: the closed loop's invariant set over the artifact's plausible box
/// must contain every start state ([`AnalyticProblem::safe_forever`]). Not proven: a concrete
/// unsafe rollout of [`FOREVER_ROLLOUT`] steps at the probed parameters, replayed, is a
/// violation; without one the outcome is unknown (never "safe").
pub(super) fn policy_forever(spec: &Spec, rt: &Runtime, name: &str) -> Result<Outcome> {
    let model = &spec.model;
    let mut o = Outcome::new(name, OutcomeKind::PolicySafe);
    let art = rt.artifact();
    let Some(pol) = &art.policy else {
        o.note = "the artifact has no policy".into();
        return Ok(o);
    };
    if matches!(model.dynamics, Dynamics::Scene(_)) {
        o.note = "`horizon inf` needs expression dynamics (interval evaluation); a physics scene is only simulated".into();
        return Ok(o);
    }
    let asim = AnalyticSim::new(model).map_err(Error::eval)?;
    let bounds: Vec<Interval> = art.plausible.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
    let instances = checks::probe_params(&bounds);
    let problem = AnalyticProblem::new(model, &asim, bounds, instances.clone()).map_err(Error::eval)?;
    o.figures = Figures::Policy { theta: named(&pol.theta_names, &pol.theta), instances: None };
    let forever = problem.safe_forever(model, &pol.theta, None).map_err(Error::eval)?;
    let elements = forever.set.member.len();
    if forever.holds {
        o.holds = Some(true);
        o.note = format!(
            "safe forever (unbounded horizon): every start state lies in the closed loop's invariant set ({} of {elements} grid elements, {} sweeps), proven by interval arithmetic over the whole plausible box",
            forever.set.in_set, forever.set.sweeps
        );
        return Ok(o);
    }
    if let Some(ce) = replayed_rollout(model, &asim, &problem, &forever.outside, &instances, &pol.theta, FOREVER_ROLLOUT)? {
        o.holds = Some(false);
        o.counterexample = Some(ce);
        o.note = "an unsafe rollout under a plausible parameter (unbounded horizon)".into();
        return Ok(o);
    }
    o.note = format!(
        "not proven safe forever: {} start state(s) lie outside the closed loop's invariant set at this resolution ({} of {elements} elements), and no unsafe rollout of {FOREVER_ROLLOUT} steps was found at the probed parameters",
        forever.outside.len(),
        forever.set.in_set
    );
    Ok(o)
}

/// Physics scenes: one episode per start state and ensemble instance drawn in the artifact's
/// plausible box, judged by the spec's verdict rule. Not a proof between instances; the note says
/// so, and an unsafe instance is reported as a counterexample only with its replay on a freshly
/// built simulator.
fn scene_policy(spec: &Spec, art: &Artifact, ens: &Ensemble<'_>, mut o: Outcome) -> Result<Outcome> {
    let model = &spec.model;
    let Some(pol) = &art.policy else { return Ok(o) };
    let sim = ens.sim;
    let n = ens.instances.len();
    let problem = SampledProblem::new(sim, model, ens.instances.clone()).map_err(Error::eval)?;
    o.figures = Figures::Policy { theta: named(&pol.theta_names, &pol.theta), instances: Some(n) };
    let safe = problem.is_safe(&pol.theta).map_err(Error::eval)?;
    let names = VarNames::of(model);
    for s0 in problem.starts() {
        let a = problem.policy().action_at(s0, &pol.theta).map_err(Error::eval)?;
        for p in &ens.instances {
            let unsafe_on = |sim: &dyn Simulator| sim.step(s0, &a, p).map_or(true, |out| !out.is_safe());
            if unsafe_on(sim) && !safe {
                let fresh = simulator_for(model)?;
                o.holds = Some(false);
                o.counterexample = Some(Counterexample::Rollout {
                    params: named(&names.params, p),
                    steps: vec![RolloutStep { state: named(&names.states, s0), action: named(&names.actions, &a) }],
                    replays: unsafe_on(fresh.as_ref()),
                });
                o.note = format!("an unsafe episode under a plausible instance (verdict {})", verdict_name(ens.verdict));
                return Ok(o);
            }
        }
    }
    if let (true, Some(c)) = (safe, ens.certificate()) {
        o.holds = Some(true);
        o.note = format!("safe on all {n} i.i.d. uniform ensemble instances; {c}");
    } else if safe {
        o.holds = Some(true);
        o.note = format!(
            "safe on {n} ensemble instances under verdict {} (physics scene: checked on instances, not proven between them)",
            verdict_name(ens.verdict)
        );
    } else {
        o.note = "not safe under the ensemble verdict, and no single unsafe episode replayed".into();
    }
    Ok(o)
}
