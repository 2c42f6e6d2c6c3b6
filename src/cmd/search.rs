//! `safespec search SPEC`: safe policy search, one Clarabel QP per step, every step re-checked
//! soundly before it is taken; accepted policies are executed on the "real" system (the
//! parameters' `true` values) and what they reveal prunes the plausible set (bounded noise, or
//! Gaussian noise at a stated confidence with `--noise-sigma`). Margins come from the ensemble
//! or from a learned classifier (`--classifier`). Discrete specs get a tabular policy improved
//! by safe policy-improvement steps, each checked exactly by the verifier.

use super::cautious::{self, named, named_box, Failure, Format};
use super::io;
use safespec::compiler::analytic::AnalyticSim;
use safespec::compiler::mdp::{self, BuildOptions, Mdp, VarKind};
use safespec::compiler::observe::NoiseModel;
use safespec::exit;
use safespec::lang::model::{Dynamics, Model, ModelKind};
use safespec::runtime::svm::Svm;
use safespec::search::analytic::{run, RunSettings};
use safespec::search::tabular::{self, TabularSettings};
use safespec::search::{sampled, StateActions};
use safespec::verifier::classes::{classify, recommended, unsafe_and_goal, unsafe_bound};
use safespec::verifier::policy::check_induced;
use safespec::verifier::solve::SolveOptions;
use serde_json::{json, Value};
use std::path::Path;

/// Arguments of `search`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec: continuous (expression dynamics or a physics scene) with a `policy { … }` —
    /// Gaussian when it declares `noise u = σ` — or discrete with a `goal` (tabular policy,
    /// maximising P(!unsafe U goal) subject to the spec's Pmax(F unsafe) bound, else δ).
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
    /// Write the final policy as JSON here (atomically): θ, or for discrete specs the table in
    /// the form `safespec verify --policy` reads.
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
    // Discrete specs take the tabular path (load_spec below insists on continuous dynamics).
    if let Ok(src) = std::fs::read_to_string(&args.spec) {
        if let Some(m) = safespec::lang::check_source(&src).model {
            if m.kind == ModelKind::Discrete {
                return go_tabular(args);
            }
        }
    }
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
        "policy": if gaussian_policy(&model) { "gaussian (final.actions are the means)" } else { "deterministic" },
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
    if args.noise_sigma.is_some() {
        return Err(Failure::invalid("--noise-sigma: pruning is not available for physics scenes yet"));
    }
    let classifier = match &args.classifier {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| Failure::invalid(format!("{path}: {e}")))?;
            Some(Svm::from_json(&text).map_err(|e| Failure::invalid(format!("{path}: {e}")))?)
        }
        None => None,
    };
    let sim = safespec_physics::simulator_for_scene(model).map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let settings = RunSettings::from_model(model).step;
    let iterations = args.iterations.unwrap_or(model.search.iterations);
    let report = sampled::run_with(sim.as_ref(), model, iterations, &settings, classifier.as_ref())
        .map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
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
        "margins": if classifier.is_some() { "classifier" } else { "ensemble" },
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

/// Discrete specs: safe policy-improvement steps on a deterministic table (see
/// `safespec_search::tabular`), starting inside the recommended shield, each step
/// checked exactly by the verifier (`Pmax(F unsafe) <= bound` on the model the table induces).
fn go_tabular(args: &Args) -> Result<u8, Failure> {
    let model = super::cautious::load(&args.spec)?.model;
    if args.observations.is_some() || args.classifier.is_some() || args.noise_sigma.is_some() {
        return Err(Failure::invalid("--observations, --classifier and --noise-sigma apply to continuous specs only"));
    }
    let m = mdp::build(&model, &BuildOptions::default()).map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let props = mdp::lower_properties(&model, &m).map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let (unsafe_set, goal) = unsafe_and_goal(&m);
    let Some(goal) = goal else {
        return Err(Failure::invalid(format!("{}: a tabular search maximises P(!unsafe U goal): declare a `goal` predicate", args.spec)));
    };
    let bound = unsafe_bound(&props, &unsafe_set).unwrap_or(model.delta);
    let opts = SolveOptions::default();
    let classes = classify(&m, &unsafe_set, Some(&goal), model.delta, bound, &opts);
    let Some(shield) = recommended(&classes) else {
        return Err(Failure::invalid(format!("{}: no shield meets Pmax(F unsafe) <= {bound}: no safe start table", args.spec)));
    };
    // Start: in each state the shield's first allowed choice (any table inside the shield
    // meets the bound), else the state's first choice.
    let start: Vec<usize> = (0..m.num_states())
        .map(|s| m.choices(s).find(|c| shield.allowed.get(*c).copied().unwrap_or(false)).unwrap_or(m.choices(s).start))
        .collect();
    let induce = |t: &[usize]| -> Mdp {
        let mut keep = vec![false; m.num_choices()];
        for c in t {
            if let Some(k) = keep.get_mut(*c) {
                *k = true;
            }
        }
        m.restrict(&keep).0
    };
    let mut checks = 0usize;
    let mut check = |t: &[usize]| -> Result<bool, safespec::search::SearchError> {
        checks += 1;
        Ok(check_induced(&induce(t), 0, &unsafe_set, bound, &opts).holds == Some(true))
    };
    let iterations = args.iterations.unwrap_or(model.search.iterations);
    let rep = tabular::search(&m, &unsafe_set, &goal, start, &mut check, TabularSettings { iterations })
        .map_err(|e| Failure::invalid(format!("{}: {e}", args.spec)))?;
    let fin = check_induced(&induce(&rep.table), 0, &unsafe_set, bound, &opts);
    let table: Vec<Value> = (0..m.num_states())
        .filter(|s| !unsafe_set.get(*s).copied().unwrap_or(false) && !goal.get(*s).copied().unwrap_or(false))
        .filter_map(|s| rep.table.get(s).map(|c| json!({"state": state_json(&m, s), "action": m.action_name(*c)})))
        .collect();
    let iters: Vec<Value> = rep
        .iterations
        .iter()
        .map(|it| {
            json!({
                "objective": it.objective,
                "step_norm": it.switched,
                "candidates": it.candidates,
                "shrunk": it.halvings > 0,
                "halvings": it.halvings,
                "active": 0,
                "accepted": it.accepted,
                "status": it.status,
            })
        })
        .collect();
    let doc = json!({
        "spec": args.spec,
        "policy": "tabular",
        "objective": "P(!unsafe U goal) from the initial states",
        "bound": bound,
        "shield": shield.name,
        "iterations": iters,
        "final": {"objective": rep.objective, "pmax_unsafe": fin.pmax_unsafe, "holds": fin.holds, "table": table},
        "verifier_checks": checks,
        "real_evaluations": 0,
        "unsafe_executions": 0,
    });
    if let Some(out) = &args.out {
        io::write_atomic(Path::new(out), cautious::to_json(&json!(table)).as_bytes()).map_err(Failure::invalid)?;
    }
    match args.format {
        Format::Json => io::stdout(&cautious::to_json(&doc)),
        Format::Human => {
            let mut s = String::new();
            for (k, it) in rep.iterations.iter().enumerate() {
                s.push_str(&format!(
                    "iter {:>2}  P(reach goal safely) = {:<10.6}  switched {:>3} of {:>3}  halvings = {:<2}  {}\n",
                    k + 1,
                    it.objective,
                    it.switched,
                    it.candidates,
                    it.halvings,
                    it.status
                ));
            }
            s.push_str(&format!(
                "final P(!unsafe U goal) = {:.6}; Pmax(F unsafe) = {:.6} (bound {bound}, {}), {} verifier checks\n",
                rep.objective,
                fin.pmax_unsafe.value,
                if fin.holds == Some(true) { "holds" } else { "NOT proven" },
                checks
            ));
            io::stdout(&s);
        }
    }
    Ok(if fin.holds == Some(true) { exit::OK } else { exit::VIOLATED })
}

/// Whether the spec's policy declares exploration noise.
fn gaussian_policy(model: &Model) -> bool {
    matches!(&model.policy, Some(safespec::lang::model::Policy::Expr { noise, .. }) if noise.iter().any(|(_, s)| *s > 0.0))
}

/// A state of `m` as `{"x": 1, "b": true, "e": "name"}` (the verifier's policy-file form).
fn state_json(m: &Mdp, s: usize) -> Value {
    let vals = m.values(s);
    let mut o = serde_json::Map::new();
    for ((i, slot), v) in m.layout.vars.iter().enumerate().zip(vals) {
        let j = match slot.kind {
            VarKind::Int => json!(v),
            VarKind::Bool => json!(v != 0),
            VarKind::Enum(_) => json!(m.layout.show_value(i, v)),
        };
        o.insert(slot.name.clone(), j);
    }
    Value::Object(o)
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
