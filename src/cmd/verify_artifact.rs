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

/// Candidates drawn per falsification judgement.
const FALSIFY_POOL: usize = 4;

/// Search for points the artifact calls safe that the cautious ensemble (over the artifact's
/// plausible box) calls unsafe: a seeded uniform pool over states × actions, of which the
/// points called safe are judged, half nearest the artifact's boundary first, half at random.
fn falsify(model: &Model, sim: &dyn Simulator, rt: &Runtime, budget: usize) -> Result<Outcome, Failure> {
    let mut o = Outcome::new("falsification", "falsify");
    let art = rt.artifact();
    let bounds: Vec<Interval> = art.plausible.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
    let ens = Ensemble::new(sim, model, bounds).map_err(|e| Failure::invalid(e.to_string()))?;
    let vars = &art.variables;
    let ranges: Vec<(f64, f64)> = vars.states.iter().chain(&vars.actions).map(|r| (r.lo, r.hi)).collect();
    let ds = vars.states.len();
    let mut rng = safespec::compiler::ensemble::rng::SplitMix64::new(art.provenance.seed, 0x5AFE);
    let action_ranges = ranges.get(ds..).unwrap_or_default();
    let mut called_safe: Vec<(f64, usize, Vec<f64>)> = Vec::new();
    for draw in 0..budget.saturating_mul(FALSIFY_POOL) {
        let mut x: Vec<f64> = ranges.iter().map(|(lo, hi)| lo + (hi - lo) * rng.next_f64()).collect();
        // One action: draw it inside the artifact's safe set (where a counterexample must lie),
        // at an end of a safe interval half of the time.
        if let ([_], Some(s)) = (vars.actions.as_slice(), x.get(..ds)) {
            if let Ok(safespec::runtime::query::SafeSet::Intervals(iv)) = rt.safe_actions(s) {
                #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "index below len")]
                let pick = iv.get(((rng.next_f64() * iv.len() as f64) as usize).min(iv.len().saturating_sub(1)));
                if let (Some([lo, hi]), Some(u)) = (pick, x.get_mut(ds)) {
                    let t = rng.next_f64();
                    *u = if t < 0.25 {
                        *lo
                    } else if t < 0.5 {
                        *hi
                    } else {
                        lo + (hi - lo) * rng.next_f64()
                    };
                }
            }
        }
        let (s, a) = x.split_at(ds);
        if rt.is_safe(s, a).map_err(|e| Failure::invalid(e.to_string()))? {
            called_safe.push((boundary_distance(rt, s, a, action_ranges), draw, x));
        }
    }
    // Nearest the boundary first for half the budget, then the rest in draw order.
    called_safe.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
    let split = (budget / 2).min(called_safe.len());
    let mut rest = called_safe.split_off(split);
    rest.sort_by_key(|p| p.1);
    let picks: Vec<Vec<f64>> = called_safe.into_iter().chain(rest).take(budget).map(|p| p.2).collect();
    let (states, actions, _) = cautious::var_names(model);
    let mut found = 0usize;
    for x in &picks {
        let (s, a) = x.split_at(ds);
        let j = ens.judge(s, a).map_err(|e| Failure::invalid(e.to_string()))?;
        if !j.safe {
            found += 1;
            if o.counterexample.is_none() {
                let again = ens.judge(s, a).map_err(|e| Failure::invalid(e.to_string()))?;
                o.counterexample = Some(json!({
                    "state": cautious::named(&states, s),
                    "action": cautious::named(&actions, a),
                    "artifact_says": "safe",
                    "ensemble_safe_instances": j.safe_instances,
                    "ensemble_instances": j.instances,
                    "replays": !again.safe,
                }));
            }
        }
    }
    o.figures.insert("judged".into(), json!(picks.len()));
    o.figures.insert("found".into(), json!(found));
    o.holds = Some(found == 0);
    o.note = format!(
        "{} points the artifact calls safe judged by the ensemble ({} instances, verdict {})",
        picks.len(),
        ens.instances.len(),
        cautious::verdict_name(ens.verdict)
    );
    Ok(o)
}

/// How close a safe-called point is to the artifact's boundary: a classifier's margin below its
/// threshold, or for an action table the distance (relative to the range) to the nearest end of
/// the safe set along the action axis.
fn boundary_distance(rt: &Runtime, s: &[f64], a: &[f64], action_ranges: &[(f64, f64)]) -> f64 {
    if let Some(m) = rt.classifier_margin(s, a) {
        return m;
    }
    let ([u], [(lo, hi)]) = (a, action_ranges) else { return 0.0 };
    let w = (hi - lo).max(f64::MIN_POSITIVE);
    match rt.safe_actions(s) {
        Ok(safespec::runtime::query::SafeSet::Intervals(iv)) => {
            iv.iter().flat_map(|i| [i[0], i[1]]).map(|e| (e - u).abs() / w).fold(f64::INFINITY, f64::min)
        }
        _ => 0.0,
    }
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
            (grid_points(&ranges, n), None)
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
    let (mut tp, mut tn, mut fp, mut fn_) = (0usize, 0usize, 0usize, 0usize);
    let mut first_fn = None;
    for (x, is_unsafe) in points.iter().zip(&labels) {
        let (s, a) = x.split_at(ds);
        let predicted_safe = rt.is_safe(s, a).map_err(|e| Failure::invalid(e.to_string()))?;
        match (*is_unsafe, predicted_safe) {
            (true, true) => {
                fn_ += 1;
                if first_fn.is_none() {
                    first_fn = Some(x.clone());
                }
            }
            (true, false) => tp += 1,
            (false, true) => tn += 1,
            (false, false) => fp += 1,
        }
    }
    let total = tp + tn + fp + fn_;
    #[expect(clippy::cast_precision_loss, reason = "counts")]
    let ratio = |a: usize, b: usize| if b == 0 { Value::Null } else { json!(a as f64 / b as f64) };
    for (k, v) in [
        ("fn", json!(fn_)),
        ("fp", json!(fp)),
        ("tp", json!(tp)),
        ("tn", json!(tn)),
        ("accuracy", ratio(tp + tn, total)),
        ("precision", ratio(tp, tp + fp)),
    ] {
        o.figures.insert(k.into(), v);
    }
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

fn grid_points(ranges: &[(f64, f64)], n: u32) -> Vec<Vec<f64>> {
    let d = ranges.len().max(1);
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "small positive counts")]
    let cap = ((MAX_GRID_POINTS as f64).powf(1.0 / d as f64).floor() as u32).max(2);
    let per = n.min(cap);
    let mut pts: Vec<Vec<f64>> = vec![Vec::new()];
    for (lo, hi) in ranges {
        let mut next = Vec::with_capacity(pts.len() * per as usize);
        for p in &pts {
            for k in 0..per {
                let mut q = p.clone();
                q.push(if k + 1 == per { *hi } else { lo + (hi - lo) * f64::from(k) / f64::from(per - 1) });
                next.push(q);
            }
        }
        pts = next;
    }
    pts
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
    let instances = probe_params(&bounds);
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
    let horizon = problem_horizon(model);
    for s0 in &starts {
        for p in &instances {
            let Some(trace) = rollout(&asim, &problem, s0, p, &pol.theta, horizon)? else { continue };
            let replay = rollout(&asim, &problem, s0, p, &pol.theta, horizon)?;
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

fn problem_horizon(model: &Model) -> usize {
    match model.objective.as_ref().map(|o| &o.kind) {
        Some(safespec::lang::model::ObjectiveKind::Return { horizon, .. }) => (*horizon as usize).max(1),
        _ => 1,
    }
}

/// Parameters to probe for a counterexample: the box's corners, centre and a per-axis grid.
fn probe_params(bounds: &[Interval]) -> Vec<Vec<f64>> {
    let mut out: Vec<Vec<f64>> = vec![bounds.iter().map(Interval::mid).collect()];
    let d = bounds.len().min(10);
    for mask in 0..(1usize << d) {
        out.push(bounds.iter().enumerate().map(|(i, b)| if i < d && mask >> i & 1 == 1 { b.hi } else { b.lo }).collect());
    }
    for (i, b) in bounds.iter().enumerate() {
        for k in 0..=64 {
            let mut p: Vec<f64> = bounds.iter().map(Interval::mid).collect();
            if let Some(x) = p.get_mut(i) {
                *x = b.lo + b.width() * f64::from(k) / 64.0;
            }
            out.push(p);
        }
    }
    out
}

type Trace = Vec<(Vec<f64>, Vec<f64>)>;

/// Roll the policy out; `Some(trace)` when a step ends unsafe (the trace ends with that step).
fn rollout(
    sim: &AnalyticSim,
    problem: &AnalyticProblem<'_>,
    s0: &[f64],
    p: &[f64],
    theta: &[f64],
    horizon: usize,
) -> Result<Option<Trace>, Failure> {
    let mut s = s0.to_vec();
    let mut trace = Vec::new();
    for _ in 0..horizon {
        let a = problem.action_at(&s, theta).map_err(|e| Failure::invalid(e.to_string()))?;
        let out = sim.step(&s, &a, p).map_err(|e| Failure::invalid(e.to_string()))?;
        trace.push((s.clone(), a));
        if !out.is_safe() {
            return Ok(Some(trace));
        }
        s = out.next;
    }
    Ok(None)
}
