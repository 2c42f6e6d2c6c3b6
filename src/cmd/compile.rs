//! `safespec compile SPEC`: write the artifact a robot runtime loads — the spec's hash, the
//! plausible parameter set, the safety function (sound action table, NP-SVM classifier or
//! discrete shield), the policy parameters and provenance — content-hashed and versioned.

use super::cautious::{self, Failure};
use super::io;
use super::verify::{build_mdp, load_model, Format};
use safespec::compiler::artifact::{self as build, TableSettings};
use safespec::compiler::mdp;
use safespec::exit;
use safespec::lang::model::{Model, ModelKind, Policy as PolicyDecl};
use safespec::runtime::artifact::{sha256_hex, Artifact, DataRef, Policy, Provenance, Safety};
use safespec::runtime::svm::{Svm, SvmFile};
use safespec::verifier::classes::{classify, recommended, unsafe_and_goal, unsafe_bound};
use safespec::verifier::solve::SolveOptions;
use serde_json::{json, Value};
use std::path::Path;

/// Arguments of `compile`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec to compile.
    pub spec: String,
    /// Narrow the plausible parameters by these observed transitions first (CSV or JSON).
    #[arg(long, value_name = "FILE")]
    pub observations: Option<String>,
    /// Use this NP-SVM model (`safespec classifier train` / `learn --out`) as the safety
    /// function; its features must be the spec's state then action variables. Without it a
    /// continuous spec with one action gets a sound action table.
    #[arg(long, value_name = "MODEL")]
    pub classifier: Option<String>,
    /// Policy parameters to ship (`search --out` / `run --out` writes `{"theta": {...}}`);
    /// default: the spec's declared initial θ.
    #[arg(long, value_name = "FILE")]
    pub policy: Option<String>,
    /// Action-table cells per state axis (one state variable; several share 16 384 cells).
    #[arg(long, default_value_t = 256)]
    pub cells: u32,
    /// Write the artifact here (atomically); without it the artifact goes to stdout.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub out: Option<String>,
    /// Summary format: `text` (one line on stderr) or `json` (on stdout; needs `--out`).
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// Run `compile`: exit 0 with an artifact, 1 when no shield meets a discrete spec's bound,
/// 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

/// What to build an artifact from, besides the spec.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Observation file narrowing the plausible set.
    pub observations: Option<String>,
    /// Already narrowed plausible box (e.g. by `run`'s real executions); wins over
    /// `observations` for the box, while the file is still recorded.
    pub plausible: Option<Vec<safespec::compiler::expr::Interval>>,
    /// NP-SVM model file to ship as the safety function.
    pub classifier: Option<String>,
    /// An NP-SVM model already in memory (wins over `classifier`; e.g. just learned by `run`).
    pub classifier_model: Option<SvmFile>,
    /// Policy file (`{"theta": {...}}`).
    pub policy_file: Option<String>,
    /// Policy parameters (wins over `policy_file`).
    pub theta: Option<Vec<f64>>,
    /// Action-table cells per state axis.
    pub cells: u32,
}

/// Build and seal the artifact of `model` (from `file`, source `src`): `Ok(None)` when a
/// discrete spec has no shield meeting its bound (reported on stderr).
pub fn build(file: &str, src: &str, model: &Model, opts: &Options) -> Result<Option<(Artifact, String, String)>, Failure> {
    let mut data = Vec::new();
    let (mut art, summary) = match model.kind {
        ModelKind::Discrete => {
            if opts.classifier.is_some() || opts.observations.is_some() {
                return Err(Failure::invalid("`--classifier` and `--observations` apply to continuous specs only"));
            }
            match discrete(file, src, model)? {
                Some(x) => x,
                None => return Ok(None),
            }
        }
        ModelKind::Continuous => continuous(file, model, opts, &mut data)?,
    };
    art.spec = build::spec_ref(model, src);
    art.policy = policy(file, model, opts, &mut data)?;
    art.provenance = Provenance { tool: format!("safespec {}", env!("CARGO_PKG_VERSION")), seed: model.ensemble.seed, data };
    let text = art.seal().map_err(|e| Failure::invalid(format!("{}: {e}", e.code())))?;
    Ok(Some((art, text, summary)))
}

fn go(args: &Args) -> Result<u8, Failure> {
    if args.format == Format::Json && args.out.is_none() {
        return Err(Failure::invalid("`--format json` prints a summary on stdout, so it needs `--out FILE` for the artifact"));
    }
    let (src, model) = load_model(&args.spec).map_err(|code| Failure { message: String::new(), code })?;
    let opts = Options {
        observations: args.observations.clone(),
        plausible: None,
        classifier: args.classifier.clone(),
        classifier_model: None,
        policy_file: args.policy.clone(),
        theta: None,
        cells: args.cells,
    };
    let Some((art, text, summary)) = build(&args.spec, &src, &model, &opts)? else { return Ok(exit::VIOLATED) };
    match &args.out {
        Some(out) => {
            io::write_atomic(Path::new(out), text.as_bytes()).map_err(Failure::invalid)?;
            let doc = json!({"artifact": out, "content_sha256": art.content_sha256, "spec": art.spec.name, "summary": summary});
            match args.format {
                Format::Json => io::stdout(&cautious::to_json(&doc)),
                Format::Text => io::stderr(&format!("wrote {out}: {summary} (sha256 {})\n", art.content_sha256)),
            }
        }
        None => {
            io::stdout(&text);
            io::stderr(&format!("{summary}\n"));
        }
    }
    Ok(exit::OK)
}

fn empty(vars: safespec::runtime::artifact::Variables, safety: Safety, plausible: Vec<safespec::runtime::artifact::Range>) -> Artifact {
    Artifact {
        format: String::new(),
        schema_version: 0,
        spec: safespec::runtime::artifact::SpecRef { name: String::new(), kind: String::new(), canonical_sha256: String::new() },
        variables: vars,
        plausible,
        safety,
        policy: None,
        provenance: Provenance { tool: String::new(), seed: 0, data: Vec::new() },
        content_sha256: String::new(),
    }
}

fn file_ref(role: &str, path: &str) -> Result<(DataRef, String), Failure> {
    let text = io::read_text(path).map_err(Failure::invalid)?;
    Ok((DataRef { role: role.into(), file: path.into(), sha256: sha256_hex(text.as_bytes()) }, text))
}

fn continuous(file: &str, model: &Model, opts: &Options, data: &mut Vec<DataRef>) -> Result<(Artifact, String), Failure> {
    let sim = cautious::simulator_for(model)?;
    let ens = match &opts.plausible {
        Some(b) => {
            safespec::compiler::ensemble::Ensemble::new(sim.as_ref(), model, b.clone()).map_err(|e| Failure::invalid(e.to_string()))?
        }
        None => cautious::plausible(sim.as_ref(), model, opts.observations.as_deref())?.0,
    };
    if let Some(obs) = &opts.observations {
        data.push(file_ref("observations", obs)?.0);
    }
    let vars = build::variables(model);
    let (_, _, params) = cautious::var_names(model);
    let plausible = build::ranges(&params, &ens.bounds);
    let loaded = match (&opts.classifier_model, &opts.classifier) {
        (Some(f), _) => Some(("the learned model".to_string(), Svm::from_file(f.clone()).map_err(|e| Failure::invalid(e.to_string()))?)),
        (None, Some(path)) => {
            let (r, text) = file_ref("classifier", path)?;
            data.push(r);
            Some((path.clone(), Svm::from_json(&text).map_err(|e| Failure::invalid(format!("{path}: {e}")))?))
        }
        (None, None) => None,
    };
    let (safety, what) = match loaded {
        Some((path, svm)) => {
            let want: Vec<&str> = vars.states.iter().chain(&vars.actions).map(|r| r.name.as_str()).collect();
            let got: Vec<&str> = svm.file().features.iter().map(String::as_str).collect();
            if want != got {
                return Err(Failure::invalid(format!(
                    "{path}: the classifier's features are ({}), the spec's state and action variables are ({})",
                    got.join(", "),
                    want.join(", ")
                )));
            }
            (
                Safety::Classifier { model: Box::new(svm.file().clone()) },
                format!("NP-SVM classifier with {} centres", svm.file().centres.len()),
            )
        }
        None => {
            let settings = TableSettings { cells: opts.cells, ..TableSettings::default() };
            let table = build::action_table(&ens, &vars, &settings).map_err(|e| Failure::invalid(format!("{file}: {e}")))?;
            let nonempty = table.cells.iter().filter(|c| !c.is_empty()).count();
            let what =
                format!("sound action table, {} cells ({} with a safe action), verdict {}", table.cells.len(), nonempty, table.verdict);
            (Safety::Table(table), what)
        }
    };
    Ok((empty(vars, safety, plausible), format!("{what}; plausible {}", cautious::box_text(&params, &ens.bounds))))
}

fn discrete(file: &str, src: &str, model: &Model) -> Result<Option<(Artifact, String)>, Failure> {
    let m = build_mdp(file, src, model).map_err(|code| Failure { message: String::new(), code })?;
    let props = mdp::lower_properties(model, &m).map_err(|e| Failure::invalid(format!("{file}: {e}")))?;
    let opts = SolveOptions::default();
    let (unsafe_set, goal) = unsafe_and_goal(&m);
    let bound = unsafe_bound(&props, &unsafe_set).unwrap_or(model.delta);
    let c = classify(&m, &unsafe_set, goal.as_deref(), model.delta, bound, &opts);
    let Some(best) = recommended(&c) else {
        io::stderr(&format!("error: {file}: no shield meets Pmax(F unsafe) <= {bound}; nothing safe to compile\n"));
        return Ok(None);
    };
    let shield = build::shield_table(&m, &best.allowed, &best.name, bound, best.worst_pmax_unsafe.upper);
    let summary = format!(
        "shield `{}` over {} states (worst Pmax(F unsafe) ≤ {:.6} ≤ {bound})",
        shield.name,
        shield.states.len(),
        shield.worst_pmax_unsafe
    );
    let mut vars = build::variables(model);
    vars.actions.clear();
    Ok(Some((empty(vars, Safety::Shield(shield), Vec::new()), summary)))
}

/// The policy parameters: from `--policy` (every θ named, nothing else) or the spec's initial θ.
fn policy(file: &str, model: &Model, opts: &Options, data: &mut Vec<DataRef>) -> Result<Option<Policy>, Failure> {
    let Some(PolicyDecl::Expr { theta, .. }) = &model.policy else {
        return match &opts.policy_file {
            Some(_) => Err(Failure::invalid(format!("{file}: the spec declares no parametric policy for `--policy`"))),
            None => Ok(None),
        };
    };
    let theta_names: Vec<String> = theta.iter().map(|(n, _)| n.clone()).collect();
    let mut values: Vec<f64> = theta.iter().map(|(_, v)| *v).collect();
    if let Some(path) = &opts.policy_file {
        let (r, text) = file_ref("policy", path)?;
        data.push(r);
        values = policy_values(path, &text, &theta_names)?;
    }
    if let Some(t) = &opts.theta {
        if t.len() != theta_names.len() {
            return Err(Failure::invalid(format!("{file}: {} policy parameters given, the spec has {}", t.len(), theta_names.len())));
        }
        values.clone_from(t);
    }
    Ok(Some(Policy { theta_names, theta: values }))
}

/// Read `{"theta": {"name": value, ...}}` naming exactly the spec's θ.
pub fn policy_values(path: &str, text: &str, names: &[String]) -> Result<Vec<f64>, Failure> {
    let v: Value =
        serde_json::from_str(text).map_err(|e| Failure::invalid(format!("{path}:{}:{}: not JSON: {e}", e.line(), e.column())))?;
    let Some(obj) = v.get("theta").and_then(Value::as_object) else {
        return Err(Failure::invalid(format!("{path}: expected an object `{{\"theta\": {{\"name\": value, ...}}}}`")));
    };
    if let Some(extra) = obj.keys().find(|k| !names.contains(k)) {
        return Err(Failure::invalid(format!("{path}: `{extra}` is not a policy parameter of the spec (θ: {})", names.join(", "))));
    }
    names
        .iter()
        .map(|n| match obj.get(n).and_then(Value::as_f64) {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(Failure::invalid(format!("{path}: policy parameter `{n}` is missing or not a finite number"))),
        })
        .collect()
}
