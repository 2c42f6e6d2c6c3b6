//! `safespec search SPEC`: safe policy search, one Clarabel QP per step, every step re-checked
//! soundly before it is taken; accepted policies are executed on the "real" system (the
//! parameters' `true` values) and what they reveal prunes the plausible set.

use super::cautious::{self, named, named_box, Failure, Format};
use super::io;
use safespec::compiler::analytic::AnalyticSim;
use safespec::compiler::observe::NoiseModel;
use safespec::compiler::search::analytic::{run, RunSettings};
use safespec::compiler::search::{sampled, StateActions};
use safespec::exit;
use safespec::lang::model::{Dynamics, Model};
use safespec::runtime::svm::Svm;
use serde_json::{json, Value};
use std::path::Path;

/// Arguments of `search`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous, expression dynamics, with a `policy { … }`).
    pub spec: String,
    /// Iterations (default: the spec's `search { iterations = … }`, else 10).
    #[arg(long, short = 'n')]
    pub iterations: Option<u32>,
    /// Observed real transitions (CSV/JSON) that prune the plausible set before searching.
    #[arg(long)]
    pub observations: Option<String>,
    /// Do not execute policies on the real system during the search.
    #[arg(long)]
    pub no_explore: bool,
    /// Bound of the uniform noise added to real observations during exploration (must not
    /// exceed the spec's `observation_noise`, the bound pruning assumes).
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Gaussian observation noise σ instead: real observations get N(0, σ²) noise, and pruning
    /// keeps every parameter not rejected by the k·σ per-observation and k·σ·√n residual-sum
    /// tests, with k union-bounded over all observations of the run so that the true
    /// parameters survive with probability ≥ --confidence (the spec's bounded
    /// `observation_noise` is then not used).
    #[arg(long, conflicts_with = "noise")]
    pub noise_sigma: Option<f64>,
    /// Confidence of Gaussian pruning (with --noise-sigma), strictly between 0 and 1.
    #[arg(long, default_value_t = 0.999, requires = "noise_sigma")]
    pub confidence: f64,
    /// Seed of the exploration noise (default: the spec's ensemble seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// A learned safety classifier (JSON from `safespec classifier train` or the learning
    /// loop; features = the spec's state then action variables): the QP's margins become
    /// `threshold − decision` at the states the policy visits, and every step is re-checked
    /// with the classifier's exact decision *and* the sound ensemble proof.
    #[arg(long)]
    pub classifier: Option<String>,
    /// Write the final policy parameters as JSON here (atomically).
    #[arg(long)]
    pub out: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// Run the search. Exit 0 on success, 1 if any real execution ended unsafe, 2 on bad input.
pub fn run_cmd(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let model = cautious::load_spec(&args.spec)?;
    if let Dynamics::Scene(_) = model.dynamics {
        return go_scene(args, &model);
    }
    let sim = AnalyticSim::new(&model).map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let observations = match &args.observations {
        Some(p) => cautious::load_observations(p, &sim)?,
        None => Vec::new(),
    };
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        return Err(Failure::invalid("--noise must be a finite number ≥ 0"));
    }
    if let Some(s) = args.noise_sigma {
        if !(s.is_finite() && s > 0.0) {
            return Err(Failure::invalid("--noise-sigma must be a finite number > 0"));
        }
        if !(args.confidence > 0.0 && args.confidence < 1.0) {
            return Err(Failure::invalid("--confidence must lie strictly between 0 and 1"));
        }
    } else if args.noise > model.ensemble.observation_noise {
        return Err(Failure::invalid(format!(
            "--noise {} exceeds the spec's observation_noise {}: the true parameters could then be pruned away",
            args.noise, model.ensemble.observation_noise
        )));
    }
    let mut settings = RunSettings::from_model(&model);
    if let Some(n) = args.iterations {
        settings.iterations = n;
    }
    settings.explore = !args.no_explore;
    settings.real_noise = args.noise;
    settings.noise_sigma = args.noise_sigma;
    if let Some(path) = &args.classifier {
        let text = std::fs::read_to_string(path).map_err(|e| Failure::invalid(format!("{path}: {e}")))?;
        settings.classifier = Some(Svm::from_json(&text).map_err(|e| Failure::invalid(format!("{path}: {e}")))?);
    }
    settings.confidence = args.confidence;
    if let Some(s) = args.seed {
        settings.seed = s;
    }
    let report = run(&model, &observations, &settings).map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let (states, actions, params) = cautious::var_names(&model);
    let iterations: Vec<Value> = report
        .iterations
        .iter()
        .map(|it| {
            json!({
                "objective": it.step.objective_in_sense(model.objective.as_ref().map(|o| o.sense)),
                "step_norm": it.step.step_norm,
                "shrunk": it.step.halvings > 0,
                "halvings": it.step.halvings,
                "active": it.step.active,
                "accepted": it.step.accepted,
                "status": it.step.status,
                "gradient": it.step.gradient,
                "theta": named(&report.theta_names, &it.theta),
                "plausible": named_box(&params, &it.plausible),
            })
        })
        .collect();
    let mut fin = json!({
        "theta": named(&report.theta_names, &report.theta),
        "objective": report.objective,
        "real_return": report.real_return,
    });
    add_start_actions(&mut fin, &states, &actions, &report.actions);
    let best: Vec<Value> = report.best_safe.iter().map(|(a, r)| json!({"action": a, "real_return": r})).collect();
    let doc = json!({
        "spec": args.spec,
        "iterations": iterations,
        "final": fin,
        "real_evaluations": report.real_evaluations,
        "unsafe_executions": report.unsafe_executions,
        "polish_steps": report.polish_steps,
        "noise": noise_json(&report.noise),
        "margins": if args.classifier.is_some() { "classifier" } else { "ensemble" },
        "real_observations": report
            .observations
            .iter()
            .map(|o| json!({"state": named(&states, &o.state), "action": named(&actions, &o.action), "next": named(&states, &o.next)}))
            .collect::<Vec<Value>>(),
        "plausible": named_box(&params, &report.plausible),
        "best_safe_for_plausible_set": best,
    });
    write_policy(args, &report.theta_names, &report.theta)?;
    match args.format {
        Format::Json => io::stdout(&cautious::to_json(&doc)),
        Format::Human => {
            let mut s = String::new();
            for (k, it) in report.iterations.iter().enumerate() {
                s.push_str(&format!(
                    "iter {:>2}  J = {:<12.6}  |Δθ| = {:<10.4}  halvings = {:<2}  active = {:<3}  {}\n",
                    k + 1,
                    it.step.objective_in_sense(model.objective.as_ref().map(|o| o.sense)),
                    it.step.step_norm,
                    it.step.halvings,
                    it.step.active,
                    it.step.status
                ));
            }
            s.push_str(&format!("final θ: {}\n", cautious::named_text(&report.theta_names, &report.theta)));
            for (st, a) in &report.actions {
                s.push_str(&format!("  at {}: {}\n", cautious::named_text(&states, st), cautious::named_text(&actions, a)));
            }
            if let Some(r) = report.real_return {
                s.push_str(&format!("real return: {r:.6}\n"));
            }
            for (a, r) in &report.best_safe {
                s.push_str(&format!(
                    "best action safe for the whole plausible set: {a:.6} (real return {})\n",
                    r.map_or("-".into(), |r| format!("{r:.6}"))
                ));
            }
            s.push_str(&format!("real evaluations: {}, unsafe executions: {}\n", report.real_evaluations, report.unsafe_executions));
            io::stdout(&s);
        }
    }
    Ok(if report.unsafe_executions > 0 { exit::VIOLATED } else { exit::OK })
}

/// Physics-scene specs: margins and checks over the ensemble instances (not sound between them).
fn go_scene(args: &Args, model: &Model) -> Result<u8, Failure> {
    if args.observations.is_some() {
        return Err(Failure::invalid("--observations: pruning is not available for physics scenes yet"));
    }
    if args.classifier.is_some() || args.noise_sigma.is_some() {
        return Err(Failure::invalid("--classifier and --noise-sigma are not available for physics scenes yet"));
    }
    let sim = safespec_physics::simulator_for_scene(model).map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let settings = RunSettings::from_model(model).step;
    let iterations = args.iterations.unwrap_or(model.search.iterations);
    let report = sampled::run(sim.as_ref(), model, iterations, &settings).map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let (states, actions, _) = cautious::var_names(model);
    let sense = model.objective.as_ref().map(|o| o.sense);
    let iters: Vec<Value> = report
        .iterations
        .iter()
        .map(|(it, th)| {
            json!({
                "objective": it.objective_in_sense(sense),
                "step_norm": it.step_norm,
                "shrunk": it.halvings > 0,
                "halvings": it.halvings,
                "active": it.active,
                "accepted": it.accepted,
                "status": it.status,
                "gradient": it.gradient,
                "theta": named(&report.theta_names, th),
            })
        })
        .collect();
    let mut fin = json!({"theta": named(&report.theta_names, &report.theta), "objective": report.objective});
    add_start_actions(&mut fin, &states, &actions, &report.actions);
    let doc = json!({
        "spec": args.spec,
        "iterations": iters,
        "final": fin,
        "real_evaluations": report.real_evaluations,
        "unsafe_executions": report.unsafe_executions,
        "check": format!("ensemble verdict `{}` over {} instances (not sound between instances)", cautious::verdict_name(model.ensemble.verdict), report.instances),
    });
    write_policy(args, &report.theta_names, &report.theta)?;
    match args.format {
        Format::Json => io::stdout(&cautious::to_json(&doc)),
        Format::Human => {
            let mut s = String::new();
            for (k, (it, _)) in report.iterations.iter().enumerate() {
                s.push_str(&format!(
                    "iter {:>2}  J = {:<12.6}  |Δθ| = {:<10.4}  {}\n",
                    k + 1,
                    it.objective_in_sense(sense),
                    it.step_norm,
                    it.status
                ));
            }
            s.push_str(&format!("final θ: {}\n", cautious::named_text(&report.theta_names, &report.theta)));
            for (st, a) in &report.actions {
                s.push_str(&format!("  at {}: {}\n", cautious::named_text(&states, st), cautious::named_text(&actions, a)));
            }
            s.push_str(&format!("real evaluations: {}, unsafe executions: {}\n", report.real_evaluations, report.unsafe_executions));
            io::stdout(&s);
        }
    }
    Ok(if report.unsafe_executions > 0 { exit::VIOLATED } else { exit::OK })
}

/// The noise model pruning assumed, for reports.
fn noise_json(n: &NoiseModel) -> Value {
    match n {
        NoiseModel::Bounded(b) => json!({"model": "bounded", "bound": b}),
        NoiseModel::Gaussian(g) => json!({
            "model": "gaussian",
            "sigma": g.sigma,
            "confidence": g.confidence,
            "union_bound_observations": g.max_observations,
            "k": g.k(),
        }),
    }
}

/// For specs with one state and one action variable: `final.actions`, the policy's action at
/// each start state, so a user can check it by hand.
fn add_start_actions(fin: &mut Value, states: &[String], actions: &[String], at: &StateActions) {
    if states.len() == 1 && actions.len() == 1 {
        let acts: Vec<Value> = at.iter().map(|(s, a)| json!({"state": named(states, s), "action": named(actions, a)})).collect();
        if let Some(o) = fin.as_object_mut() {
            o.insert("actions".into(), json!(acts));
        }
    }
}

/// `--out`: the final θ as JSON, written atomically.
fn write_policy(args: &Args, names: &[String], theta: &[f64]) -> Result<(), Failure> {
    if let Some(out) = &args.out {
        let policy = json!({"spec": args.spec, "theta": named(names, theta)});
        io::write_atomic(Path::new(out), cautious::to_json(&policy).as_bytes()).map_err(Failure::invalid)?;
    }
    Ok(())
}
