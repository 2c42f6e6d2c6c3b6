//! `safespec verify SPEC --artifact A`: the CI gate. Checks a compiled artifact against its
//! spec: (a) its safety function has no false negatives on held-out states labelled by the
//! true-parameter simulator (or a labelled CSV); (b) its policy stays safe from the start states
//! under every plausible parameter (an interval proof, else a replayed counterexample);
//! (c) for discrete specs, the spec's properties and the artifact's shield re-verified on the
//! model it induces. Output: text, JSON or JUnit XML; exit 0 all hold, 1 a property is violated
//! or undecided, 2 invalid input (including a tampered artifact).

use super::cautious::{self, Failure};
use super::io;
use super::verify::{build_mdp, Args, VerifyFormat as Format};
use safespec::compiler::analytic::AnalyticSim;
use safespec::compiler::artifact as build;
use safespec::compiler::ensemble::Ensemble;
use safespec::compiler::expr::Interval;
use safespec::compiler::learn::data::Labelled;
use safespec::compiler::mdp;
use safespec::compiler::search::analytic::{start_states, AnalyticProblem};
use safespec::compiler::search::sampled::SampledProblem;
use safespec::compiler::search::SearchProblem;
use safespec::compiler::sim::Simulator;
use safespec::exit;
use safespec::lang::ast::Cmp;
use safespec::lang::model::{Dynamics, Model, ModelKind, PropertyKind};
use safespec::runtime::artifact::{Artifact, Safety};
use safespec::runtime::query::Runtime;
use safespec::verifier::artifact as checks;
use safespec::verifier::check::check_properties;
use safespec::verifier::classes::unsafe_and_goal;
use safespec::verifier::policy::check_induced;
use safespec::verifier::solve::SolveOptions;
use serde_json::{json, Map, Value};

/// Held-out grid points per axis when neither the property nor `--heldout-grid` says.
const DEFAULT_GRID: u32 = 20;
/// At most this many held-out grid points in all.
const MAX_GRID_POINTS: usize = 1_000_000;

/// What the checks need besides the spec and the artifact.
#[derive(Debug, Clone, Default)]
pub struct Settings {
    /// Labelled held-out CSV (instead of the simulator-labelled grid).
    pub heldout: Option<String>,
    /// Held-out grid points per axis.
    pub heldout_grid: Option<u32>,
    /// Relative precision of the discrete solver.
    pub epsilon: f64,
    /// Falsification budget (ensemble judgements); 0 = none.
    pub falsify: usize,
}

/// The outcome of one property.
pub struct Outcome {
    /// Property name.
    pub name: String,
    /// `heldout`, `policy_safe`, `probability` or `shield`.
    pub kind: &'static str,
    /// Holds, violated, or undecided (`None`, never "safe").
    pub holds: Option<bool>,
    /// Figures (counts, rates, probability bounds).
    pub figures: Map<String, Value>,
    /// A replayed counterexample, where one exists.
    pub counterexample: Option<Value>,
    /// How it was decided.
    pub note: String,
}

impl Outcome {
    fn new(name: &str, kind: &'static str) -> Outcome {
        Outcome { name: name.into(), kind, holds: None, figures: Map::new(), counterexample: None, note: String::new() }
    }

    /// The JSON form of `properties[]`.
    pub fn json(&self) -> Value {
        let mut m = Map::new();
        m.insert("name".into(), json!(self.name));
        m.insert("kind".into(), json!(self.kind));
        m.insert("holds".into(), json!(self.holds));
        for (k, v) in &self.figures {
            m.insert(k.clone(), v.clone());
        }
        m.insert("counterexample".into(), self.counterexample.clone().unwrap_or(Value::Null));
        m.insert("note".into(), json!(self.note));
        Value::Object(m)
    }
}

/// Run the artifact verification of `file` (already loaded as `src` / `model`).
pub fn run(args: &Args, path: &str, file: &str, src: &str, model: &Model) -> u8 {
    Failure::exit_code(go(args, path, file, src, model))
}

fn go(args: &Args, path: &str, file: &str, src: &str, model: &Model) -> Result<u8, Failure> {
    let text = io::read_text(path).map_err(Failure::invalid)?;
    let rt = Runtime::from_json(&text).map_err(|e| Failure::invalid(format!("{path}: {}: {e}\n  help: {}", e.code(), e.help())))?;
    let art = rt.artifact();
    let want = build::spec_ref(model, src);
    if art.spec.canonical_sha256 != want.canonical_sha256 {
        return Err(Failure::invalid(format!(
            "{path}: compiled from a different spec (spec `{}` hash {}, {file} hashes to {})\n  help: recompile with `safespec compile {file}`",
            art.spec.name, art.spec.canonical_sha256, want.canonical_sha256
        )));
    }
    let settings =
        Settings { heldout: args.heldout.clone(), heldout_grid: args.heldout_grid, epsilon: args.epsilon, falsify: args.falsify };
    let outcomes = check(&settings, file, src, model, &rt)?;
    let verdict = verdict(&outcomes);
    match args.format {
        Format::Json => {
            let doc = json!({
                "spec": model.name,
                "artifact": path,
                "content_sha256": art.content_sha256,
                "verdict": verdict,
                "properties": outcomes.iter().map(Outcome::json).collect::<Vec<_>>(),
            });
            io::stdout(&cautious::to_json(&doc));
        }
        Format::Junit => io::stdout(&junit(&model.name, &outcomes)),
        Format::Text => {
            let mut s = format!("verify {file} against {path} (sha256 {})\n", art.content_sha256);
            for o in &outcomes {
                let status = match o.holds {
                    Some(true) => "holds",
                    Some(false) => "VIOLATED",
                    None => "UNKNOWN",
                };
                let figs: Vec<String> = o.figures.iter().map(|(k, v)| format!("{k}={v}")).collect();
                s.push_str(&format!("  {:<24} {:<9} {} {}\n", o.name, status, figs.join(" "), o.note));
                if let Some(c) = &o.counterexample {
                    s.push_str(&format!("    counterexample: {c}\n"));
                }
            }
            s.push_str(&format!("verdict: {verdict}\n"));
            io::stdout(&s);
        }
    }
    Ok(if verdict == "holds" { exit::OK } else { exit::VIOLATED })
}

/// `holds` when every property holds, `violated` when one is violated, else `unknown`.
pub fn verdict(outcomes: &[Outcome]) -> &'static str {
    if outcomes.iter().any(|o| o.holds == Some(false)) {
        "violated"
    } else if outcomes.iter().all(|o| o.holds == Some(true)) {
        "holds"
    } else {
        "unknown"
    }
}

/// Every check of a loaded artifact against its spec (the spec hash is the caller's check).
pub fn check(settings: &Settings, file: &str, src: &str, model: &Model, rt: &Runtime) -> Result<Vec<Outcome>, Failure> {
    match model.kind {
        ModelKind::Discrete => discrete(settings, file, src, model, rt.artifact()),
        ModelKind::Continuous => continuous(settings, model, rt),
    }
}

/// JUnit XML: one test case per property; violated and unknown ones are failures.
fn junit(spec: &str, outcomes: &[Outcome]) -> String {
    let failures = outcomes.iter().filter(|o| o.holds != Some(true)).count();
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<testsuites name=\"safespec verify\" tests=\"{}\" failures=\"{failures}\">\n  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\">\n",
        outcomes.len(),
        xml(spec),
        outcomes.len()
    ));
    for o in outcomes {
        s.push_str(&format!("    <testcase classname=\"safespec.{}\" name=\"{}\"", xml(spec), xml(&o.name)));
        match o.holds {
            Some(true) => s.push_str("/>\n"),
            h => {
                let what = if h == Some(false) { "violated" } else { "unknown (not proven)" };
                s.push_str(&format!(
                    ">\n      <failure message=\"{}: {what}\" type=\"{}\">{}</failure>\n    </testcase>\n",
                    xml(&o.name),
                    o.kind,
                    xml(&cautious::to_json(&o.json()))
                ));
            }
        }
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}

fn discrete(args: &Settings, file: &str, src: &str, model: &Model, art: &Artifact) -> Result<Vec<Outcome>, Failure> {
    let m = build_mdp(file, src, model).map_err(|code| Failure { message: String::new(), code })?;
    let props = mdp::lower_properties(model, &m).map_err(|e| Failure::invalid(format!("{file}: {e}")))?;
    let opts = SolveOptions { epsilon: args.epsilon, ..SolveOptions::default() };
    let mut out: Vec<Outcome> = check_properties(&m, &props, &opts)
        .into_iter()
        .map(|r| {
            let mut o = Outcome::new(&r.name, "probability");
            o.holds = r.holds;
            o.figures.insert("formula".into(), json!(r.formula));
            o.figures.insert("value".into(), json!(r.value));
            o.figures.insert("lower".into(), json!(r.lower));
            o.figures.insert("upper".into(), json!(r.upper));
            o.note = r.note.unwrap_or_default();
            o
        })
        .collect();
    let Safety::Shield(shield) = &art.safety else {
        return Err(Failure::invalid(format!("{file}: a discrete spec needs an artifact with a shield")));
    };
    let keep = build::shield_choices(&m, shield);
    let (restricted, open) = m.restrict(&keep);
    let (unsafe_set, _) = unsafe_and_goal(&m);
    let rep = check_induced(&restricted, open, &unsafe_set, shield.bound, &opts);
    let mut o = Outcome::new("artifact_shield", "shield");
    o.holds = rep.holds;
    o.figures.insert("shield".into(), json!(shield.name));
    o.figures.insert("bound".into(), json!(shield.bound));
    o.figures.insert("pmax_unsafe".into(), serde_json::to_value(rep.pmax_unsafe).unwrap_or(Value::Null));
    o.counterexample = rep.counterexample.as_ref().map(|c| {
        json!({"path": serde_json::to_value(c).unwrap_or(Value::Null), "probability": rep.counterexample_probability, "replayed_probability": rep.replayed_probability})
    });
    o.note = format!("worst case over every policy the artifact's shield allows ({open} states keep all actions)");
    out.push(o);
    Ok(out)
}

fn continuous(args: &Settings, model: &Model, rt: &Runtime) -> Result<Vec<Outcome>, Failure> {
    let sim = cautious::simulator_for(model)?;
    let mut asked: Vec<(String, &PropertyKind)> = model
        .properties
        .iter()
        .filter(|p| matches!(p.kind, PropertyKind::Heldout { .. } | PropertyKind::PolicySafe { .. }))
        .map(|p| (p.name.clone(), &p.kind))
        .collect();
    let default_heldout = PropertyKind::Heldout { cmp: Cmp::Eq, bound: 0.0, grid: None };
    let default_policy = PropertyKind::PolicySafe { horizon: None };
    if asked.is_empty() {
        asked.push(("no_false_negatives".into(), &default_heldout));
        if rt.artifact().policy.is_some() {
            asked.push(("policy_safe".into(), &default_policy));
        }
    }
    let mut out: Vec<Outcome> = asked
        .into_iter()
        .map(|(name, kind)| match kind {
            PropertyKind::Heldout { cmp, bound, grid } => heldout(args, model, sim.as_ref(), rt, &name, *cmp, *bound, *grid),
            _ => policy_safe(model, rt, &name),
        })
        .collect::<Result<_, _>>()?;
    if args.falsify > 0 {
        out.push(falsify(model, sim.as_ref(), rt, args.falsify)?);
    }
    Ok(out)
}

/// Falsification (see [`checks::falsify`]) as a property: holds when the ensemble finds no
/// counterexample among `budget` points the artifact calls safe.
fn falsify(model: &Model, sim: &dyn Simulator, rt: &Runtime, budget: usize) -> Result<Outcome, Failure> {
    let mut o = Outcome::new("falsification", "falsify");
    let art = rt.artifact();
    let bounds: Vec<Interval> = art.plausible.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
    let ens = Ensemble::new(sim, model, bounds).map_err(|e| Failure::invalid(e.to_string()))?;
    let f = checks::falsify(rt, &ens, budget, art.provenance.seed).map_err(|e| Failure::invalid(e.to_string()))?;
    let (states, actions, _) = cautious::var_names(model);
    if let Some((x, j, replays)) = &f.first {
        let (s, a) = x.split_at(states.len().min(x.len()));
        o.counterexample = Some(json!({
            "state": cautious::named(&states, s),
            "action": cautious::named(&actions, a),
            "artifact_says": "safe",
            "ensemble_safe_instances": j.safe_instances,
            "ensemble_instances": j.instances,
            "replays": replays,
        }));
    }
    o.figures.insert("judged".into(), json!(f.judged));
    o.figures.insert("found".into(), json!(f.found));
    o.holds = Some(f.found == 0);
    o.note = format!(
        "{} points the artifact calls safe judged by the ensemble ({} instances, verdict {})",
        f.judged,
        ens.instances.len(),
        cautious::verdict_name(ens.verdict)
    );
    Ok(o)
}

fn true_params(model: &Model) -> Option<Vec<f64>> {
    model.params.iter().map(|p| p.true_value).collect()
}

#[expect(clippy::too_many_arguments, reason = "the property's fields plus the shared context")]
fn heldout(
    args: &Settings,
    model: &Model,
    sim: &dyn Simulator,
    rt: &Runtime,
    name: &str,
    cmp: Cmp,
    bound: f64,
    grid: Option<u32>,
) -> Result<Outcome, Failure> {
    let mut o = Outcome::new(name, "heldout");
    let vars = &rt.artifact().variables;
    let ds = vars.states.len();
    let names: Vec<String> = vars.states.iter().chain(&vars.actions).map(|r| r.name.clone()).collect();
    let truth = true_params(model);
    let (points, labels): (Vec<Vec<f64>>, Option<Vec<bool>>) = match &args.heldout {
        Some(path) => {
            let text = io::read_text(path).map_err(Failure::invalid)?;
            let data = Labelled::from_csv(&text).map_err(|e| Failure::invalid(format!("{path}: {e}")))?;
            if data.features != names {
                return Err(Failure::invalid(format!(
                    "{path}: columns ({}) must be the spec's state then action variables ({}) and `label`",
                    data.features.join(", "),
                    names.join(", ")
                )));
            }
            o.note = format!("{} labelled rows from {path}", data.len());
            (data.x, Some(data.unsafe_))
        }
        None => {
            let n = args.heldout_grid.or(grid).unwrap_or(DEFAULT_GRID).max(2);
            let ranges: Vec<(f64, f64)> = vars.states.iter().chain(&vars.actions).map(|r| (r.lo, r.hi)).collect();
            o.note = "grid over states × actions, labelled by the true-parameter simulator".into();
            (checks::grid_points(&ranges, n, MAX_GRID_POINTS), None)
        }
    };
    let labels = match labels {
        Some(l) => l,
        None => {
            let Some(p) = &truth else {
                o.note = "no held-out data: give `--heldout FILE` or `true` values for every parameter".into();
                return Ok(o);
            };
            points
                .iter()
                .map(|x| {
                    let (s, a) = x.split_at(ds);
                    sim.step(s, a, p).map_or(true, |out| !out.is_safe())
                })
                .collect()
        }
    };
    let c = checks::confusion(rt, &points, &labels, ds).map_err(|e| Failure::invalid(e.to_string()))?;
    for (k, v) in [
        ("fn", json!(c.fn_)),
        ("fp", json!(c.fp)),
        ("tp", json!(c.tp)),
        ("tn", json!(c.tn)),
        ("accuracy", json!(c.accuracy())),
        ("precision", json!(c.precision())),
    ] {
        o.figures.insert(k.into(), v);
    }
    let (fn_, first_fn) = (c.fn_, c.first_fn);
    #[expect(clippy::cast_precision_loss, reason = "counts")]
    let count = fn_ as f64;
    o.holds = Some(match cmp {
        Cmp::Eq => count == bound,
        Cmp::Le => count <= bound,
        Cmp::Lt => count < bound,
        Cmp::Ge => count >= bound,
        Cmp::Gt => count > bound,
    });
    if let Some(x) = first_fn {
        let (s, a) = x.split_at(ds);
        let (state_names, action_names) = names.split_at(ds);
        let replay = truth.as_ref().and_then(|p| sim.step(s, a, p).ok()).map(|out| out.violation.unwrap_or_else(|| "safe".into()));
        o.counterexample = Some(json!({
            "state": cautious::named(state_names, s),
            "action": cautious::named(action_names, a),
            "artifact_says": "safe",
            "true_outcome": "unsafe",
            "replayed": replay,
        }));
    }
    Ok(o)
}

fn policy_safe(model: &Model, rt: &Runtime, name: &str) -> Result<Outcome, Failure> {
    let mut o = Outcome::new(name, "policy_safe");
    let art = rt.artifact();
    let Some(pol) = &art.policy else {
        o.note = "the artifact has no policy".into();
        return Ok(o);
    };
    if matches!(model.dynamics, Dynamics::Scene(_)) {
        return scene_policy(model, art, o);
    }
    let asim = AnalyticSim::new(model).map_err(|e| Failure::invalid(e.to_string()))?;
    let bounds: Vec<Interval> = art.plausible.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
    let instances = checks::probe_params(&bounds);
    let problem = AnalyticProblem::new(model, &asim, bounds.clone(), instances.clone()).map_err(|e| Failure::invalid(e.to_string()))?;
    o.figures.insert("theta".into(), cautious::named(&pol.theta_names, &pol.theta));
    if problem.is_safe(&pol.theta).map_err(|e| Failure::invalid(e.to_string()))? {
        o.holds = Some(true);
        o.note = "interval proof over the whole plausible box".into();
        return Ok(o);
    }
    // Not proven: look for a concrete unsafe rollout, and replay it before reporting it.
    let (states, actions, params) = cautious::var_names(model);
    let starts = start_states(model).map_err(|e| Failure::invalid(e.to_string()))?;
    let horizon = problem.horizon();
    for s0 in &starts {
        for p in &instances {
            let Some(trace) =
                checks::unsafe_rollout(&asim, &problem, s0, p, &pol.theta, horizon).map_err(|e| Failure::invalid(e.to_string()))?
            else {
                continue;
            };
            let replay =
                checks::unsafe_rollout(&asim, &problem, s0, p, &pol.theta, horizon).map_err(|e| Failure::invalid(e.to_string()))?;
            let steps: Vec<Value> =
                trace.iter().map(|(s, a)| json!({"state": cautious::named(&states, s), "action": cautious::named(&actions, a)})).collect();
            o.holds = Some(false);
            o.counterexample = Some(json!({
                "params": cautious::named(&params, p),
                "steps": steps,
                "replays": replay.as_ref() == Some(&trace),
            }));
            o.note = "an unsafe rollout under a plausible parameter".into();
            return Ok(o);
        }
    }
    o.note = "not proven safe, and no unsafe rollout found at the probed parameters".into();
    Ok(o)
}

/// Physics scenes: one episode per start state and ensemble instance drawn in the artifact's
/// plausible box, judged by the spec's verdict rule. Not a proof between instances; the note says
/// so, and an unsafe instance is reported as a counterexample only after it replays.
fn scene_policy(model: &Model, art: &Artifact, mut o: Outcome) -> Result<Outcome, Failure> {
    let Some(pol) = &art.policy else { return Ok(o) };
    let sim = cautious::simulator_for(model)?;
    let bounds: Vec<Interval> = art.plausible.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
    let ens = Ensemble::new(sim.as_ref(), model, bounds).map_err(|e| Failure::invalid(e.to_string()))?;
    let n = ens.instances.len();
    let problem = SampledProblem::new(sim.as_ref(), model, ens.instances.clone()).map_err(|e| Failure::invalid(e.to_string()))?;
    o.figures.insert("theta".into(), cautious::named(&pol.theta_names, &pol.theta));
    o.figures.insert("instances".into(), json!(n));
    let safe = problem.is_safe(&pol.theta).map_err(|e| Failure::invalid(e.to_string()))?;
    let (states, actions, params) = cautious::var_names(model);
    for s0 in problem.starts() {
        let a = problem.policy().action_at(s0, &pol.theta).map_err(|e| Failure::invalid(e.to_string()))?;
        for p in &ens.instances {
            let unsafe_now = |p: &[f64]| sim.step(s0, &a, p).map_or(true, |out| !out.is_safe());
            if unsafe_now(p) && !safe {
                o.holds = Some(false);
                o.counterexample = Some(json!({
                    "params": cautious::named(&params, p),
                    "steps": [{"state": cautious::named(&states, s0), "action": cautious::named(&actions, &a)}],
                    "replays": unsafe_now(p),
                }));
                o.note = format!("an unsafe episode under a plausible instance (verdict {})", cautious::verdict_name(ens.verdict));
                return Ok(o);
            }
        }
    }
    if safe {
        o.holds = Some(true);
        o.note = format!(
            "safe on {n} ensemble instances under verdict {} (physics scene: checked on instances, not proven between them)",
            cautious::verdict_name(ens.verdict)
        );
    } else {
        o.note = "not safe under the ensemble verdict, and no single unsafe episode replayed".into();
    }
    Ok(o)
}
