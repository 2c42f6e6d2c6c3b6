//! `safespec verify`: model-check the properties of a spec, or a PRISM model directly.
//!
//! Dispatches on the model kind: discrete specs (and PRISM imports) are built into an
//! explicit MDP and checked exactly; continuous specs take a separate branch.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::discrete::{self, PolicyInput, PrismReport};
use safespec_pipeline::Spec;
use safespec_verifier::exact::ExactOptions;
use safespec_verifier::solve::SolveOptions;

/// Arguments of `verify`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("prism_query").args(["label", "prop", "props"]).multiple(true)))]
pub struct Args {
    /// The spec to verify (omit with --prism).
    #[arg(required_unless_present = "prism")]
    pub spec: Option<String>,
    /// Check a PRISM model instead: prints Pmax/Pmin of `F label` (and of `!label U goal`
    /// with --goal) at the initial state, or the properties of --prop / --props, each with
    /// its status (exact, converged or unknown with its proven bounds). Exit 1 when a
    /// quantity is unknown.
    #[arg(long, value_name = "MODEL", conflicts_with = "spec", requires = "prism_query")]
    pub prism: Option<String>,
    /// With --prism: a PRISM property to check (repeatable), e.g.
    /// `--prop 'Pmax=? [ !"crash" U<=20 "goal" ]'`. `P` and `R` operators over `F`, `G` and
    /// `U`, step bounds `<=k` / `<k` (k an integer constant expression), `=?` queries
    /// (`Pmax=?`, `Pmin=?`; `P=?` for DTMCs) and thresholds `<=`, `<`, `>=`, `>` (on an MDP
    /// `P<=b` means for all schedulers, i.e. Pmax <= b, and `P>=b` means Pmin >= b);
    /// `R{"name"}max=? [ F φ ]` for the expected reward to reach φ. A `"name":` prefix is
    /// allowed. One line per property: exit 1 when a query is unknown or a threshold fails or
    /// is undecided; refused constructs (C, I, S, X, W, filter, multi, nested P/R) are located
    /// errors safespec::E0580–E0589 (exit 2).
    #[arg(long, value_name = "PROPERTY", requires = "prism", conflicts_with_all = ["label", "goal", "exact"])]
    pub prop: Vec<String>,
    /// With --prism: a PRISM properties file (repeatable): properties as for --prop,
    /// separated by `;` or new lines, with `//` comments, `const` declarations (a missing
    /// value comes from --const) and `label` declarations.
    #[arg(long, value_name = "FILE", requires = "prism", conflicts_with_all = ["label", "goal", "exact"])]
    pub props: Vec<String>,
    /// The PRISM label whose states are unsafe (with --prism).
    #[arg(long)]
    pub label: Option<String>,
    /// The PRISM label of goal states (with --prism).
    #[arg(long)]
    pub goal: Option<String>,
    /// PRISM constant values, e.g. `--const N=3,K=2`.
    #[arg(long = "const", value_name = "NAME=VALUE", value_delimiter = ',')]
    pub consts: Vec<String>,
    /// Relative precision of the sound bounds (strictly between 0 and 1).
    #[arg(long, default_value_t = 1e-6, value_parser = super::args::open_unit())]
    pub epsilon: f64,
    /// Output format (`junit` needs `--artifact`).
    #[arg(long, value_parser = super::format::text_json_junit(), default_value = "text")]
    pub format: Format,
    /// Check a compiled artifact (`safespec compile`) against the spec. Everything the spec
    /// determines is re-derived and must match (variables, kind, an action table's proof rule
    /// and shape, a shield's labels and states: `safespec::E0515`; the plausible box:
    /// `safespec::E0516`, see --observations); then every action-table cell is re-proved, the
    /// held-out false negatives of its safety function counted, its policy checked under every
    /// plausible parameter, falsification run, and (discrete specs) the properties and its shield
    /// checked against the spec's bound. A tampered or mismatching artifact is exit 2.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["prism", "policy"])]
    pub artifact: Option<String>,
    /// With --artifact: held-out points as CSV (state columns, action columns, then `label`
    /// with `safe` / `unsafe`) instead of a grid labelled by the true-parameter simulator.
    #[arg(long, value_name = "CSV", requires = "artifact")]
    pub heldout: Option<String>,
    /// With --artifact: held-out grid points per state and action axis over the spec's ranges
    /// (default: the property's `grid`, else 20). A point is labelled unsafe when it is unsafe
    /// for any plausible parameter or on the true system: for expression dynamics, unless
    /// interval arithmetic proves it safe over the whole plausible box; for physics scenes (and
    /// `fraction` verdicts), by the spec's verdict on the ensemble instances. At least 2, and at
    /// most 10^6 points over all state and action axes.
    #[arg(long, value_name = "N", requires = "artifact", conflicts_with = "heldout",
          value_parser = super::args::count::<u32>(2, safespec_pipeline::limits::MAX_GRID_PER_AXIS, "held-out points per axis"))]
    pub heldout_grid: Option<u32>,
    /// With --artifact (continuous specs): the falsification budget. Falsification runs by
    /// default: this many (state, action) points the artifact calls safe (half of them nearest
    /// its boundary, drawn deterministically from the artifact's seed) are judged by the
    /// cautious ensemble over the plausible box. At least 1, at most 10^6; `--no-falsify`
    /// turns it off.
    #[arg(long, value_name = "N", requires = "artifact", default_value_t = safespec_pipeline::gate::DEFAULT_FALSIFY,
          value_parser = super::args::count::<usize>(1, safespec_pipeline::limits::MAX_FALSIFY, "falsification points"), conflicts_with = "no_falsify")]
    pub falsify: usize,
    /// With --artifact: no falsification search (the other checks still run).
    #[arg(long, requires = "artifact")]
    pub no_falsify: bool,
    /// With --artifact: the observations the artifact's plausible box was
    /// pruned with (`compile --observations FILE`, or `run --out DIR`'s `DIR/observations.csv`).
    /// A box narrower than the declared one is accepted only with this file: its SHA-256 must be
    /// the one in the artifact's provenance and re-pruning it must give a box inside the
    /// artifact's (else `safespec::E0516`, exit 2). Parametric discrete specs: re-pruning it
    /// (at confidence 0.99) must give exactly the artifact's box.
    #[arg(long, value_name = "FILE", requires = "artifact")]
    pub observations: Option<String>,
    /// With --artifact: when every check holds (verdict `holds`), sign the artifact file's exact
    /// bytes with this secret key (`safespec keygen`) and write the detached signature to
    /// `ARTIFACT.sig` (or `--signature`), atomically. A violated or unknown verdict, or any
    /// input error, writes no signature (and removes a stale one at that path).
    #[arg(long, value_name = "KEY", requires = "artifact")]
    pub sign: Option<String>,
    /// With --artifact: accept only an artifact signed by this public key (`safespec.pub`);
    /// a missing, malformed or forged signature is exit 2 before any other check.
    #[arg(long, value_name = "PUB", requires = "artifact")]
    pub trusted_key: Option<String>,
    /// With --sign or --trusted-key: the signature file (default `ARTIFACT.sig`).
    #[arg(long, value_name = "FILE", requires = "artifact")]
    pub signature: Option<String>,
    /// With --prism and --goal: compute only the reach-avoid maximum (the other fields are
    /// printed as null). For benchmarks.
    #[arg(long, requires = "goal")]
    pub reach_avoid_only: bool,
    /// Print build and check times to standard error.
    #[arg(long)]
    pub stats: bool,
    /// Compute reachability exactly with rational arithmetic (probabilities read as the
    /// fractions they were written as) and print fractions: `"exact": "7/10"` next to the
    /// nearest double, with the neighbouring doubles as bounds. `verify under shield`
    /// properties are exact too, on the model restricted to the shield (the shield's choices
    /// come from the float analysis). Refused with safespec::E0550 (exit 2) beyond 100 000
    /// undecided states or when the fractions grow too long.
    #[arg(long, conflicts_with_all = ["artifact", "policy"])]
    pub exact: bool,
    /// Check a policy against the spec's `Pmax(F unsafe) <= b` (else δ) and its `policy safe`
    /// properties (`Pmax(F unsafe) <= δ` under the policy): a JSON table
    /// `[{"state": {...}, "action": "a" | {"a": p, ...}}]`, a CSV table (header: the state
    /// variables, `action`, optionally `probability`), or `shield` for the worst case over
    /// every policy the recommended shield allows. On violation a counterexample (the most
    /// probable path to an unsafe state) is printed and replayed.
    #[arg(long, value_name = "FILE|shield")]
    pub policy: Option<String>,
    /// Parametric discrete specs (transition probabilities that depend on parameters, or
    /// interval probabilities): `coupled` (the default) judges one parameter vector per run
    /// by splitting the parameter box into regions; `uncoupled` lets every state–action
    /// distribution vary inside its hull over the box at every step (an interval MDP; faster,
    /// and an over-approximation of the coupled worst case). Either way a property holds only
    /// when it holds for every parameter value in the box.
    #[arg(long, value_enum, value_name = "MODE", conflicts_with_all = ["artifact", "exact", "policy", "prism"])]
    pub robust: Option<RobustMode>,
    /// Limits of explicit-state building.
    #[command(flatten)]
    pub limits: super::limits::Limits,
}

/// The semantics of `--robust`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RobustMode {
    /// One parameter vector for the whole run (parameter-region refinement).
    Coupled,
    /// Distributions chosen step by step inside their hulls (robust value iteration).
    Uncoupled,
}

fn fail(msg: &str) -> u8 {
    Failure::invalid(msg).report()
}

/// Run `verify`.
pub fn run(args: &Args) -> u8 {
    if args.format == Format::Junit && args.artifact.is_none() {
        return fail("`--format junit` reports the properties of an artifact check: add `--artifact FILE`");
    }
    if let Err(f) = args.limits.apply() {
        return f.report();
    }
    let opts = SolveOptions { epsilon: args.epsilon, ..SolveOptions::default() };
    if let Some(p) = &args.prism {
        return run_prism(args, p, &opts);
    }
    let Some(file) = &args.spec else { return fail("no spec given") };
    let spec = match cautious::load(file) {
        Ok(x) => x,
        Err(f) => return f.report(),
    };
    if let Some(artifact) = &args.artifact {
        if let (Some(n), false) = (args.heldout_grid, spec.is_discrete()) {
            let axes = spec.model.states.len() + spec.model.actions.len();
            if let Err(e) = safespec_pipeline::limits::heldout_grid("--heldout-grid", n, axes) {
                return Failure::from(e).report();
            }
        }
        let options = super::verify_artifact::Options {
            heldout: args.heldout.clone(),
            heldout_grid: args.heldout_grid,
            epsilon: args.epsilon,
            falsify: if args.no_falsify { 0 } else { args.falsify },
            observations: args.observations.clone(),
            format: args.format,
            sign: args.sign.clone(),
            trusted_key: args.trusted_key.clone(),
            signature: args.signature.clone(),
        };
        return super::verify_artifact::run(&options, artifact, &spec);
    }
    if !spec.is_discrete() {
        return fail(&format!("{file}: verify is not yet supported for continuous specs (only discrete models are model-checked)"));
    }
    Failure::exit_code(run_discrete(args, &spec, &opts))
}

/// `verify` on a parametric discrete spec: each property's worst case over the parameter box.
fn run_robust(args: &Args, spec: &Spec, opts: &SolveOptions) -> Result<u8, Failure> {
    use safespec_pipeline::robust;
    if args.exact || args.policy.is_some() {
        return Err(safespec_pipeline::Error::Parametric {
            file: spec.file.clone(),
            message: "`--exact` and `--policy` do not take parametric specs yet\n  help: drop them: `verify` reports each property's worst case over the parameter box".into(),
        }
        .into());
    }
    let t0 = std::time::Instant::now();
    let mut ropts = robust::RobustOptions::new(*opts);
    if args.robust == Some(RobustMode::Uncoupled) {
        ropts.mode = robust::Mode::Uncoupled;
    }
    let report = robust::verify(spec, &ropts)?;
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
        Format::Text | Format::Junit | Format::Csv => io::stdout(&robust::text(&report)),
    }
    if args.stats {
        io::stderr(&format!("build and robust check: {:.1} ms\n", t0.elapsed().as_secs_f64() * 1e3));
    }
    Ok(if report.holds == Some(true) { exit::OK } else { exit::VIOLATED })
}

fn run_discrete(args: &Args, spec: &Spec, opts: &SolveOptions) -> Result<u8, Failure> {
    if safespec_compiler::mdp::interval::is_parametric(&spec.model) {
        return run_robust(args, spec, opts);
    }
    if args.robust.is_some() {
        return Err(safespec_pipeline::Error::Parametric {
            file: spec.file.clone(),
            message: "`--robust` applies to parametric specs (transition probabilities that depend on parameters); this spec's probabilities are fixed\n  help: drop `--robust`".into(),
        }
        .into());
    }
    let t0 = std::time::Instant::now();
    let text;
    let policy = match args.policy.as_deref() {
        None => None,
        Some("shield") => Some(PolicyInput::Shield),
        Some(path) => {
            text = safespec_pipeline::io::read_text(path)?;
            Some(PolicyInput::Table { path, text: &text })
        }
    };
    let report =
        if args.exact { discrete::verify_exact(spec, opts, &ExactOptions::default())? } else { discrete::verify(spec, policy, opts)? };
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
        Format::Text | Format::Junit | Format::Csv => io::stdout(&safespec_pipeline::text::verify(&report)),
    }
    // Timing goes to stderr with --stats, never into the report: same input, same bytes.
    if args.stats {
        io::stderr(&format!("build and check: {:.1} ms\n", t0.elapsed().as_secs_f64() * 1e3));
        for r in &report.properties {
            io::stderr(&format!("property {}: {:.1} ms\n", r.name, r.millis));
        }
    }
    Ok(if report.holds == Some(true) { exit::OK } else { exit::VIOLATED })
}

fn run_prism(args: &Args, file: &str, opts: &SolveOptions) -> u8 {
    if !args.prop.is_empty() || !args.props.is_empty() {
        return Failure::exit_code(run_props(args, file, opts));
    }
    let t0 = std::time::Instant::now();
    let (translation, model) = match super::import::translate(file, &args.consts, args.label.as_deref(), args.goal.as_deref()) {
        Ok(x) => x,
        Err(f) => return f.report(),
    };
    // The imported syntax tree has no source positions (every span is empty), so nothing
    // reads the spec's text here: it is not printed.
    let spec = Spec { file: file.to_string(), source: String::new(), model, warnings: Vec::new() };
    let m = match translation.build(&spec) {
        Ok((m, warning)) => {
            if let Some(w) = warning {
                io::stderr(&format!("{file}: warning: {w}\n"));
            }
            m
        }
        Err(e) => return Failure::from(e).report(),
    };
    let t_build = t0.elapsed().as_secs_f64();
    let (report, stats): (PrismReport, _) = if args.exact {
        match discrete::check_prism_exact(file, &m, args.goal.is_some(), args.reach_avoid_only, &ExactOptions::default()) {
            Ok(x) => x,
            Err(e) => return Failure::from(e).report(),
        }
    } else {
        discrete::check_prism(&m, args.goal.is_some(), args.reach_avoid_only, opts)
    };
    if args.stats {
        for s in &stats {
            io::stderr(&format!(
                "objective {:?}: {:.3} s, maybe {} states, {} sweeps, {} exact / {} unknown components\n",
                s.direction, s.seconds, s.maybe_states, s.sweeps, s.exact_components, s.unknown_components
            ));
        }
        let t_check = t0.elapsed().as_secs_f64() - t_build;
        io::stderr(&format!("build_seconds {t_build:.3}\ncheck_seconds {t_check:.3}\nmdp_bytes {}\n", m.heap_bytes()));
    }
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string(&report).unwrap_or_default())),
        Format::Text | Format::Junit | Format::Csv => {
            io::stdout(&safespec_pipeline::text::prism(&report, args.label.as_deref().unwrap_or("unsafe"), args.goal.as_deref()))
        }
    }
    // An undecided quantity is not an answer: exit 1, as an undecided property of a spec.
    if report.all_known() {
        exit::OK
    } else {
        exit::VIOLATED
    }
}

/// `verify --prism MODEL --prop … --props FILE`: the PRISM properties, one line each.
fn run_props(args: &Args, file: &str, opts: &SolveOptions) -> Result<u8, Failure> {
    use safespec_pipeline::props::{self, PropsSource};
    let t0 = std::time::Instant::now();
    let mut sources = Vec::new();
    for path in &args.props {
        sources.push(PropsSource { name: path.clone(), text: safespec_pipeline::io::read_text(path)? });
    }
    for (i, text) in args.prop.iter().enumerate() {
        sources.push(PropsSource { name: format!("--prop {}", i + 1), text: text.clone() });
    }
    let prepared = props::prepare(file, &args.consts, sources)?;
    for w in prepared.translation.warnings() {
        io::stderr(&format!("{file}: warning: {w}\n"));
    }
    let model = prepared.translation.check()?;
    // As in `run_prism`: spans are empty, the text is not needed.
    let spec = Spec { file: file.to_string(), source: String::new(), model, warnings: Vec::new() };
    let (m, warning) = prepared.translation.build(&spec)?;
    if let Some(w) = warning {
        io::stderr(&format!("{file}: warning: {w}\n"));
    }
    let t_build = t0.elapsed().as_secs_f64();
    let report = props::check_all(&prepared, &spec.model, &m, opts)?;
    if args.stats {
        let t_check = t0.elapsed().as_secs_f64() - t_build;
        io::stderr(&format!("build_seconds {t_build:.3}\ncheck_seconds {t_check:.3}\nmdp_bytes {}\n", m.heap_bytes()));
    }
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string(&report).unwrap_or_default())),
        Format::Text | Format::Junit | Format::Csv => io::stdout(&report.text()),
    }
    Ok(if report.all_ok() { exit::OK } else { exit::VIOLATED })
}
