//! `safespec search SPEC`: safe policy search, one Clarabel QP per step, every step re-checked
//! soundly before it is taken; accepted policies are executed on the "real" system (the
//! parameters' `true` values) and what they reveal prunes the plausible set (bounded noise, or
//! Gaussian noise at a stated confidence with `--noise-sigma`). Margins come from the ensemble
//! or from a learned classifier (`--classifier`). Discrete specs get a tabular policy improved
//! by safe policy-improvement steps, each checked exactly by the verifier.

use super::cautious::{self, named_text, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::search::{self, AnalyticSearch, SceneSearch, SearchOptions, SearchOutcome, TabularSearch};
use safespec_pipeline::text::number;
use std::path::Path;

/// Arguments of `search`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec: continuous (expression dynamics or a physics scene) with a `policy { … }` —
    /// Gaussian when it declares `noise u = σ` — or discrete with a `goal` (tabular policy,
    /// maximising P(!unsafe U goal) subject to the spec's Pmax(F unsafe) bound, else δ).
    pub spec: String,
    /// Iterations (default: the spec's `search { iterations = … }`, else 10; at most 10 000).
    #[arg(long, short = 'n', value_parser = super::args::count::<u32>(1, safespec_pipeline::limits::MAX_SEARCH_ITERATIONS, "policy-search iterations"))]
    pub iterations: Option<u32>,
    /// Observed real transitions (CSV/JSON) that prune the plausible set before searching.
    #[arg(long)]
    pub observations: Option<String>,
    /// Do not execute policies on the real system during the search.
    #[arg(long)]
    pub no_explore: bool,
    /// Bound of the uniform noise added to real observations during exploration (must not
    /// exceed the spec's `observation_noise`, the bound pruning assumes; a finite number ≥ 0).
    #[arg(long, default_value_t = 0.0, value_parser = super::args::non_negative())]
    pub noise: f64,
    /// Gaussian observation noise σ instead: real observations get N(0, σ²) noise, and pruning
    /// keeps every parameter not rejected by the k·σ per-observation and k·σ·√n residual-sum
    /// tests, with k union-bounded over all observations of the run so that the true
    /// parameters survive with probability ≥ --confidence (the spec's bounded
    /// `observation_noise` is then not used). A finite number > 0.
    #[arg(long, conflicts_with = "noise", value_parser = super::args::positive())]
    pub noise_sigma: Option<f64>,
    /// Confidence of Gaussian pruning (with --noise-sigma), strictly between 0 and 1.
    #[arg(long, default_value_t = 0.999, requires = "noise_sigma", value_parser = super::args::open_unit())]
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
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
}

/// Run the search. Exit 0 on success, 1 if any real execution ended unsafe, 2 on bad input.
pub fn run_cmd(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    if let Some(out) = &args.out {
        let inputs = [
            Some(("the spec", args.spec.as_str())),
            args.observations.as_deref().map(|p| ("--observations", p)),
            args.classifier.as_deref().map(|p| ("--classifier", p)),
        ];
        let inputs: Vec<(&str, &str)> = inputs.into_iter().flatten().collect();
        safespec_pipeline::io::refuse_overwrite(&[("--out", Path::new(out))], &inputs)?;
    }
    let spec = cautious::load_any(&args.spec)?;
    let opts = SearchOptions {
        iterations: args.iterations,
        observations: args.observations.clone(),
        explore: !args.no_explore,
        noise: args.noise,
        noise_sigma: args.noise_sigma,
        confidence: args.confidence,
        seed: args.seed,
        classifier: args.classifier.clone(),
    };
    let outcome = search::search(&spec, &opts)?;
    let (policy, text) = match &outcome {
        SearchOutcome::Analytic(a) => (cautious::to_json(&a.policy), analytic_text(a)),
        SearchOutcome::Scene(s) => (cautious::to_json(&s.policy), scene_text(s)),
        SearchOutcome::Tabular(t) => (cautious::to_json(&t.report.final_table.table), tabular_text(t)),
    };
    if let Some(out) = &args.out {
        safespec_pipeline::io::write_atomic(Path::new(out), policy.as_bytes())?;
    }
    match args.format {
        Format::Json => io::stdout(&match &outcome {
            SearchOutcome::Analytic(a) => cautious::to_json(&a.report),
            SearchOutcome::Scene(s) => cautious::to_json(&s.report),
            SearchOutcome::Tabular(t) => cautious::to_json(&t.report),
        }),
        Format::Text | Format::Junit | Format::Csv => io::stdout(&text),
    }
    Ok(if outcome.violated() { exit::VIOLATED } else { exit::OK })
}

fn analytic_text(a: &AnalyticSearch) -> String {
    let (r, n) = (&a.raw, &a.names);
    let mut s = String::new();
    for (k, it) in a.report.iterations.iter().enumerate() {
        s.push_str(&format!(
            "iter {:>2}  J = {:<12.6}  |Δθ| = {:<10.4}  halvings = {:<2}  active = {:<3}  {}\n",
            k + 1,
            it.objective,
            it.step_norm,
            it.halvings,
            it.active,
            it.status
        ));
    }
    s.push_str(&format!("final θ: {}\n", named_text(&r.theta_names, &r.theta)));
    for (st, act) in &r.actions {
        s.push_str(&format!("  at {}: {}\n", named_text(&n.states, st), named_text(&n.actions, act)));
    }
    if let Some(ret) = r.real_return {
        s.push_str(&format!("real return: {}\n", number(ret)));
    }
    for (act, ret) in &r.best_safe {
        s.push_str(&format!(
            "best action safe for the whole plausible set: {} (real return {})\n",
            safespec_pipeline::text::numbers(&[(*act, safespec_pipeline::text::Round::Down)], &[]).concat(),
            ret.map_or("-".into(), number)
        ));
    }
    s.push_str(&format!("real evaluations: {}, unsafe executions: {}\n", r.real_evaluations, r.unsafe_executions));
    s
}

fn scene_text(sc: &SceneSearch) -> String {
    let (r, n) = (&sc.raw, &sc.names);
    let mut s = String::new();
    for (k, it) in sc.report.iterations.iter().enumerate() {
        s.push_str(&format!("iter {:>2}  J = {:<12.6}  |Δθ| = {:<10.4}  {}\n", k + 1, it.objective, it.step_norm, it.status));
    }
    s.push_str(&format!("final θ: {}\n", named_text(&r.theta_names, &r.theta)));
    for (st, act) in &r.actions {
        s.push_str(&format!("  at {}: {}\n", named_text(&n.states, st), named_text(&n.actions, act)));
    }
    s.push_str(&format!("real evaluations: {}, unsafe executions: {}\n", r.real_evaluations, r.unsafe_executions));
    s
}

fn tabular_text(t: &TabularSearch) -> String {
    let mut s = String::new();
    for (k, it) in t.raw.iterations.iter().enumerate() {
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
        "final P(!unsafe U goal) = {}; Pmax(F unsafe) = {} (bound {} ({}), {}), {} verifier checks\n",
        number(t.raw.objective),
        safespec_pipeline::text::quantity(&t.check.pmax_unsafe),
        t.report.bound,
        t.report.bound_source.as_str(),
        if t.check.holds == Some(true) { "holds" } else { "NOT proven" },
        t.report.verifier_checks
    ));
    if let Some(c) = &t.report.constrained {
        match (c.reach, c.unsafe_probability) {
            (Some(r), Some(u)) => s.push_str(&format!(
                "exact (occupancy LP, re-checked): P(!unsafe U goal) >= {r:.6} with Pmax(F unsafe) <= {u:.6}{}; {}\n",
                c.randomised_states.map_or(String::new(), |k| format!(", randomised in {k} states")),
                c.note
            )),
            _ => s.push_str(&format!("exact (occupancy LP): {}\n", c.note)),
        }
    }
    s
}
