//! `safespec run SPEC`: the main job in one command — check the spec, then, by model kind:
//! discrete specs are built, model-checked and shielded; continuous specs get their cautious
//! ensemble's safe actions, a safe policy search (with real executions and pruning where the
//! parameters have `true` values), and an independent re-check of the final policy. Progress
//! goes to stderr, the summary (or `--format json`) to stdout; `--out DIR` keeps the report and
//! the policy.

use super::cautious::{self, named, named_box};
use super::compile::{self, Options};
use super::io;
use super::verify::{build_mdp, load_model, Format};
use super::verify_artifact::{self, Settings};
use safespec::compiler::analytic::AnalyticSim;
use safespec::compiler::ensemble::actions::{safe_actions, ActionSettings};
use safespec::compiler::ensemble::{model_bounds, Ensemble};
use safespec::compiler::mdp;
use safespec::compiler::search::analytic::{run as search_run, AnalyticProblem, RunSettings};
use safespec::compiler::search::{sampled, SearchProblem};
use safespec::exit;
use safespec::lang::model::{Dynamics, Model, ModelKind};
use safespec::runtime::artifact::Artifact;
use safespec::verifier::check::check_properties;
use safespec::verifier::classes::{classify, recommended, unsafe_and_goal, unsafe_bound, Class};
use safespec::verifier::solve::SolveOptions;
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

/// Arguments of `run`.
///
/// With `--out DIR` the directory receives `report.json`, `artifact.json` (the compiled
/// artifact, re-verified before it is written) and `policy.json` (continuous specs).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec to run.
    pub spec: String,
    /// Keep the report (`report.json`), the artifact (`artifact.json`) and the policy
    /// (`policy.json`) in this directory.
    #[arg(long)]
    pub out: Option<String>,
    /// Policy-search iterations (default: the spec's `search { iterations }`).
    #[arg(long, short = 'n')]
    pub iterations: Option<u32>,
    /// Operator trajectories for learning the safety function (seed Algorithm 1) on physics
    /// scenes; default: `<spec>_operator.csv` next to the spec, when it exists.
    #[arg(long, value_name = "CSV")]
    pub real: Option<String>,
    /// Learning-loop iterations after S0 (with operator data).
    #[arg(long, default_value_t = 3)]
    pub learn_iterations: usize,
    /// Held-out grid points per axis for the artifact gate on physics scenes.
    #[arg(long, default_value_t = 12)]
    pub gate_grid: u32,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// One row of the summary.
struct Row {
    stage: &'static str,
    ok: bool,
    text: String,
}

fn progress(msg: &str) {
    io::stderr(&format!("[run] {msg}\n"));
}

/// Run the whole pipeline. Exit 0 when every check holds, 1 when a property is violated or
/// undecided or a real execution was unsafe, 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    let t0 = Instant::now();
    progress(&format!("checking {}", args.spec));
    let (src, model) = match load_model(&args.spec) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let mut rows = vec![Row {
        stage: "check",
        ok: true,
        text: format!(
            "ok: {} ({}, {} state variable(s), {} action(s), {} parameter(s))",
            model.name,
            if model.kind == ModelKind::Discrete { "discrete" } else { "continuous" },
            model.states.len(),
            model.actions.len(),
            model.params.len()
        ),
    }];
    let mut artifact: Vec<(&'static str, String)> = Vec::new();
    let result = match model.kind {
        ModelKind::Discrete => discrete(args, &src, &model, &mut rows, &mut artifact),
        ModelKind::Continuous => continuous(args, &src, &model, &mut rows, &mut artifact),
    };
    let (report, policy) = match result {
        Ok(x) => x,
        Err(msg) => {
            io::stderr(&format!("error: {}: {msg}\n", args.spec));
            return exit::INVALID;
        }
    };
    let all_ok = rows.iter().all(|r| r.ok);
    let doc = json!({
        "spec": args.spec,
        "verdict": if all_ok { "ok" } else { "violated" },
        "stages": rows.iter().map(|r| json!({"stage": r.stage, "ok": r.ok, "summary": r.text})).collect::<Vec<_>>(),
        "report": report,
    });
    if let Some(dir) = &args.out {
        if let Err(e) = std::fs::create_dir_all(dir) {
            io::stderr(&format!("error: cannot create `{dir}`: {e}\n"));
            return exit::INVALID;
        }
        let mut files = vec![("report.json", cautious::to_json(&doc))];
        files.extend(artifact.iter().map(|(n, t)| (*n, t.clone())));
        if let Some(p) = &policy {
            files.push(("policy.json", cautious::to_json(p)));
        }
        for (name, text) in files {
            if let Err(e) = io::write_atomic(&Path::new(dir).join(name), text.as_bytes()) {
                io::stderr(&format!("error: {e}\n"));
                return exit::INVALID;
            }
        }
        progress(&format!("wrote {dir}/report.json"));
    }
    match args.format {
        Format::Json => io::stdout(&cautious::to_json(&doc)),
        Format::Text => {
            let mut s = format!("safespec run {}\n", args.spec);
            for r in &rows {
                s.push_str(&format!("  {:<10} {:<9} {}\n", r.stage, if r.ok { "ok" } else { "VIOLATED" }, r.text));
            }
            s.push_str(&format!(
                "verdict: {} ({:.2} s)\n",
                if all_ok { "all checks hold" } else { "a check failed" },
                t0.elapsed().as_secs_f64()
            ));
            io::stdout(&s);
        }
    }
    if all_ok {
        exit::OK
    } else {
        exit::VIOLATED
    }
}

type Outcome = Result<(Value, Option<Value>), String>;

/// Compile the artifact and re-verify it through the runtime's loader, as CI would; adds the
/// `compile` and `gate` rows and returns the gate's report with the artifact (`None` when there
/// is nothing safe to ship).
/// `heldout_grid`: points per axis of the held-out grid (physics scenes keep it small: one
/// episode per point); `None` = the spec's or the default.
fn gate(
    args: &Args,
    src: &str,
    model: &Model,
    opts: &Options,
    rows: &mut Vec<Row>,
    artifact: &mut Vec<(&'static str, String)>,
    heldout_grid: Option<u32>,
) -> Result<(Value, Option<Artifact>), String> {
    progress("compiling the artifact");
    let fail = |f: cautious::Failure| f.message;
    let Some((art, text, summary)) = compile::build(&args.spec, src, model, opts).map_err(fail)? else {
        // Nothing safe to ship; the classes row already says no shield meets the bound, and the
        // spec's own properties were checked above. `safespec compile` exits 1 here.
        rows.push(Row {
            stage: "compile",
            ok: true,
            text: "skipped: no shield meets the bound, so there is no safe artifact to ship".into(),
        });
        return Ok((Value::Null, None));
    };
    rows.push(Row { stage: "compile", ok: true, text: format!("{summary}; sha256 {}", art.content_sha256) });
    progress("verifying the artifact (as `safespec verify --artifact` does)");
    let rt = safespec::runtime::query::Runtime::from_json(&text).map_err(|e| format!("{}: {e}", e.code()))?;
    // Expression dynamics are cheap to judge: the gate also searches for counterexamples.
    let falsify = if matches!(model.dynamics, Dynamics::Scene(_)) || model.kind == ModelKind::Discrete { 0 } else { 256 };
    let settings = Settings { epsilon: 1e-6, heldout_grid, falsify, ..Settings::default() };
    let outcomes = verify_artifact::check(&settings, &args.spec, src, model, &rt).map_err(fail)?;
    let verdict = verify_artifact::verdict(&outcomes);
    let list: Vec<String> = outcomes
        .iter()
        .map(|o| {
            format!(
                "{} {}",
                o.name,
                match o.holds {
                    Some(true) => "holds",
                    Some(false) => "VIOLATED",
                    None => "unknown",
                }
            )
        })
        .collect();
    rows.push(Row { stage: "gate", ok: verdict == "holds", text: format!("{verdict}: {}", list.join(", ")) });
    artifact.push(("artifact.json", text));
    let report = json!({"content_sha256": art.content_sha256, "verdict": verdict, "properties": outcomes.iter().map(verify_artifact::Outcome::json).collect::<Vec<_>>()});
    Ok((report, Some(art)))
}

fn discrete(args: &Args, src: &str, model: &Model, rows: &mut Vec<Row>, artifact: &mut Vec<(&'static str, String)>) -> Outcome {
    progress("building the explicit MDP");
    let m = build_mdp(&args.spec, src, model).map_err(|_| "the MDP could not be built".to_string())?;
    rows.push(Row {
        stage: "build",
        ok: true,
        text: format!("{} states, {} choices, {} transitions", m.num_states(), m.num_choices(), m.num_transitions()),
    });
    progress("model checking the properties");
    let props = mdp::lower_properties(model, &m).map_err(|e| e.to_string())?;
    let opts = SolveOptions::default();
    let results = check_properties(&m, &props, &opts);
    for r in &results {
        let val = match (r.value, r.lower, r.upper) {
            (Some(v), Some(l), Some(u)) => format!("{v:.6} in [{l:.6}, {u:.6}]"),
            (Some(v), _, _) => format!("{v:.6}"),
            _ => r.note.clone().unwrap_or_default(),
        };
        rows.push(Row { stage: "verify", ok: r.holds == Some(true), text: format!("{}: {} = {val}", r.name, r.formula) });
    }
    progress("deriving safety classes and shields");
    let (unsafe_set, goal) = unsafe_and_goal(&m);
    // The shield bound: the spec's `Pmax(F unsafe) <= b` if it has one, else δ (as `classes`).
    let bound = unsafe_bound(&props, &unsafe_set).unwrap_or(model.delta);
    let c = classify(&m, &unsafe_set, goal.as_deref(), model.delta, bound, &opts);
    let count = |k: Class| c.classes.iter().filter(|x| **x == k).count();
    let best = recommended(&c);
    rows.push(Row {
        stage: "classes",
        ok: true,
        text: format!(
            "{} unsafe, {} critical, {} safe (δ = {}); shield for Pmax(F unsafe) <= {bound}: {}",
            count(Class::Unsafe),
            count(Class::Critical),
            count(Class::Safe),
            model.delta,
            best.map_or("none meets the bound".to_string(), |s| format!(
                "`{}` (worst Pmax(F unsafe) ≤ {:.6}, {} of {} choices allowed)",
                s.name,
                s.worst_pmax_unsafe.upper,
                s.allowed_choices,
                s.allowed_choices + s.blocked_choices
            ))
        ),
    });
    let (gate, _) = gate(args, src, model, &Options { cells: 256, ..Options::default() }, rows, artifact, None)?;
    let report = json!({
        "gate": gate,
        "states": m.num_states(),
        "choices": m.num_choices(),
        "transitions": m.num_transitions(),
        "properties": serde_json::to_value(&results).unwrap_or(Value::Null),
        "classes": {"unsafe": count(Class::Unsafe), "critical": count(Class::Critical), "safe": count(Class::Safe)},
        "shield": best.map(|s| s.name.clone()),
    });
    Ok((report, None))
}

fn continuous(args: &Args, src: &str, model: &Model, rows: &mut Vec<Row>, artifact: &mut Vec<(&'static str, String)>) -> Outcome {
    match &model.dynamics {
        Dynamics::Scene(_) => scene(args, src, model, rows, artifact),
        _ => expressions(args, src, model, rows, artifact),
    }
}

fn expressions(args: &Args, src: &str, model: &Model, rows: &mut Vec<Row>, artifact: &mut Vec<(&'static str, String)>) -> Outcome {
    let sim = AnalyticSim::new(model).map_err(|e| e.to_string())?;
    let (states, actions, params) = cautious::var_names(model);
    progress("building the cautious ensemble");
    let ens = Ensemble::new(&sim, model, model_bounds(model)).map_err(|e| e.to_string())?;
    let starts = safespec::compiler::search::analytic::start_states(model).map_err(|e| e.to_string())?;
    let mut safe_rep = Vec::new();
    for s in &starts {
        let sa = safe_actions(&ens, s, &cautious::action_box(model), ActionSettings::default()).map_err(|e| e.to_string())?;
        let max = sa.max_safe();
        safe_rep.push(json!({"state": named(&states, s), "max_safe_action": max}));
        rows.push(Row {
            stage: "ensemble",
            ok: true,
            text: format!(
                "{} instances, verdict {}; largest safe action at {}: {}",
                ens.instances.len(),
                cautious::verdict_name(ens.verdict),
                cautious::named_text(&states, s),
                max.map_or("none".into(), |m| format!("{m:.6}"))
            ),
        });
    }
    if model.policy.is_none() {
        let (gate, _) = gate(args, src, model, &Options { cells: 256, ..Options::default() }, rows, artifact, None)?;
        return Ok((json!({"safe_actions": safe_rep, "gate": gate}), None));
    }
    progress("searching for a better safe policy");
    let mut settings = RunSettings::from_model(model);
    if let Some(n) = args.iterations {
        settings.iterations = n;
    }
    let rep = search_run(model, &[], &settings).map_err(|e| e.to_string())?;
    rows.push(Row {
        stage: "search",
        ok: rep.unsafe_executions == 0,
        text: format!(
            "{} iterations, θ = ({}), real return {}, {} real evaluations, {} unsafe",
            rep.iterations.len(),
            cautious::named_text(&rep.theta_names, &rep.theta),
            rep.real_return.map_or("-".into(), |r| format!("{r:.4}")),
            rep.real_evaluations,
            rep.unsafe_executions
        ),
    });
    progress("re-checking the final policy independently");
    let problem = AnalyticProblem::new(model, &sim, rep.plausible.clone(), Vec::new()).map_err(|e| e.to_string())?;
    let safe = problem.is_safe(&rep.theta).map_err(|e| e.to_string())?;
    rows.push(Row {
        stage: "verify",
        ok: safe,
        text: format!(
            "policy safe from every start state for every parameter in {}: {}",
            cautious::box_text(&params, &rep.plausible),
            if safe { "holds (interval proof)" } else { "NOT proven" }
        ),
    });
    let acts: Vec<Value> = rep.actions.iter().map(|(s, a)| json!({"state": named(&states, s), "action": named(&actions, a)})).collect();
    let policy = json!({"spec": model.name, "theta": named(&rep.theta_names, &rep.theta)});
    let opts = Options { plausible: Some(rep.plausible.clone()), theta: Some(rep.theta.clone()), cells: 256, ..Options::default() };
    let (gate, art) = gate(args, src, model, &opts, rows, artifact, None)?;
    if let Some(svg) = art.and_then(|a| picture(model, &sim, &problem, &rep.theta, &a)) {
        artifact.push(("safe_actions.svg", svg));
    }
    let report = json!({
        "gate": gate,
        "safe_actions": safe_rep,
        "search": {
            "iterations": rep.iterations.len(),
            "theta": named(&rep.theta_names, &rep.theta),
            "actions": acts,
            "real_return": rep.real_return,
            "real_evaluations": rep.real_evaluations,
            "unsafe_executions": rep.unsafe_executions,
            "plausible": named_box(&params, &rep.plausible),
        },
        "policy_safe": safe,
    });
    Ok((report, Some(policy)))
}

/// The one-state, one-action picture of the artifact, the true system and the policy.
fn picture(model: &Model, sim: &AnalyticSim, problem: &AnalyticProblem<'_>, theta: &[f64], art: &Artifact) -> Option<String> {
    use safespec::compiler::sim::Simulator;
    let ([s], [a]) = (art.variables.states.as_slice(), art.variables.actions.as_slice()) else { return None };
    let truth_p: Vec<f64> = model.params.iter().map(|p| p.true_value).collect::<Option<_>>()?;
    let top = match &art.safety {
        safespec::runtime::artifact::Safety::Table(t) => t.cells.iter().flatten().map(|iv| iv[1]).fold(a.lo, f64::max),
        _ => a.hi,
    };
    let a_hi = (a.lo + 4.0 * (top - a.lo)).min(a.hi);
    let mut truth = Vec::new();
    for i in 0..=80u32 {
        let x = s.lo + (s.hi - s.lo) * f64::from(i) / 80.0;
        for j in 0..=80u32 {
            let u = a.lo + (a_hi - a.lo) * f64::from(j) / 80.0;
            let bad = sim.step(&[x], &[u], &truth_p).map_or(true, |o| !o.is_safe());
            truth.push((x, u, bad));
        }
    }
    let policy: Vec<(f64, f64)> = (0..=100u32)
        .filter_map(|i| {
            let x = s.lo + (s.hi - s.lo) * f64::from(i) / 100.0;
            problem.action_at(&[x], theta).ok().and_then(|v| v.first().copied()).map(|u| (x, u))
        })
        .collect();
    super::plot::table_svg(art, &truth, &policy)
}

fn scene(args: &Args, src: &str, model: &Model, rows: &mut Vec<Row>, artifact: &mut Vec<(&'static str, String)>) -> Outcome {
    let sim = safespec_physics::simulator_for_scene(model).map_err(|e| e.to_string())?;
    if model.policy.is_none() {
        rows.push(Row { stage: "scene", ok: true, text: "no policy to search; see `safespec map` for the safety map".into() });
        return Ok((json!({}), None));
    }
    let learned = learn(args, model, sim.as_ref(), rows)?;
    progress("searching with the scene ensemble (this runs physics episodes)");
    let settings = RunSettings::from_model(model).step;
    let rep =
        sampled::run(sim.as_ref(), model, args.iterations.unwrap_or(model.search.iterations), &settings).map_err(|e| e.to_string())?;
    let (states, actions, _) = cautious::var_names(model);
    rows.push(Row {
        stage: "search",
        ok: rep.unsafe_executions == 0,
        text: format!(
            "{} iterations over {} instances (checked on instances only), θ = ({}), objective {:.4}, {} unsafe of {} real",
            rep.iterations.len(),
            rep.instances,
            cautious::named_text(&rep.theta_names, &rep.theta),
            rep.objective,
            rep.unsafe_executions,
            rep.real_evaluations
        ),
    });
    let acts: Vec<Value> = rep.actions.iter().map(|(s, a)| json!({"state": named(&states, s), "action": named(&actions, a)})).collect();
    let policy = json!({"spec": model.name, "theta": named(&rep.theta_names, &rep.theta)});
    let (gate, learning) = match learned {
        Some((svm, per)) => {
            let opts = Options { classifier_model: Some(svm), theta: Some(rep.theta.clone()), cells: 256, ..Options::default() };
            (gate(args, src, model, &opts, rows, artifact, Some(args.gate_grid))?.0, per)
        }
        None => {
            rows.push(Row {
                stage: "compile",
                ok: true,
                text: "skipped: a physics scene needs a learned safety function (give operator data with `--real`)".into(),
            });
            (Value::Null, Value::Null)
        }
    };
    Ok((
        json!({
            "learn": learning,
            "search": {"theta": named(&rep.theta_names, &rep.theta), "actions": acts, "objective": rep.objective, "unsafe_executions": rep.unsafe_executions},
            "gate": gate,
        }),
        Some(policy),
    ))
}

/// Learn the safety function from operator data when there is some (`--real`, or
/// `<spec>_operator.csv` beside the spec): the seed's Algorithm 1 via the library's learner.
fn learn(
    args: &Args,
    model: &Model,
    sim: &dyn safespec::compiler::sim::Simulator,
    rows: &mut Vec<Row>,
) -> Result<Option<(safespec::runtime::svm::SvmFile, Value)>, String> {
    use safespec::compiler::learn::algorithm::{Learner, Settings as LearnSettings};
    use safespec::compiler::learn::real;
    let sibling = Path::new(&args.spec).with_extension("").to_string_lossy().into_owned() + "_operator.csv";
    let path = match &args.real {
        Some(p) => p.clone(),
        None if Path::new(&sibling).exists() => sibling,
        None => return Ok(None),
    };
    progress(&format!("learning the safety function from {path} ({} iterations; physics episodes)", args.learn_iterations));
    let text = io::read_text(&path)?;
    let settings = LearnSettings::from_model(model, args.learn_iterations, 0).map_err(|e| e.to_string())?;
    let learner = Learner::new(model, sim, settings.extra_starts).map_err(|e| e.to_string())?;
    let (lo, hi) = learner.feature_box();
    let operator = real::parse(&text, learner.features(), lo, hi).map_err(|e| format!("{path}: {e}"))?;
    let report = learner.run(&operator, &settings, &mut |m: &str| progress(&format!("learn: {m}"))).map_err(|e| e.to_string())?;
    let Some(svm) = report.final_model() else { return Err("the learning loop produced no model".into()) };
    let per: Vec<Value> = report
        .iterations
        .iter()
        .map(|it| {
            json!({"iteration": it.iteration, "fn": it.heldout.fn_, "fp": it.heldout.fp, "tp": it.heldout.tp, "tn": it.heldout.tn,
                   "accuracy": it.heldout.accuracy, "precision": it.heldout.precision, "n_train": it.n_train, "n_support": it.n_support})
        })
        .collect();
    let last = report.iterations.last();
    let fn_all: usize = report.iterations.iter().map(|it| it.heldout.fn_).sum();
    rows.push(Row {
        stage: "learn",
        ok: fn_all == 0,
        text: format!(
            "{} models from {path}; final held-out FN {} accuracy {:.3} precision {}; {} held-out points",
            report.iterations.len(),
            last.map_or(0, |l| l.heldout.fn_),
            last.map_or(0.0, |l| l.heldout.accuracy),
            last.and_then(|l| l.heldout.precision).map_or("-".into(), |p| format!("{p:.3}")),
            report.heldout.len()
        ),
    });
    Ok(Some((svm.file().clone(), json!(per))))
}
