//! `safespec run SPEC`: the main job in one command — check the spec, then, by model kind:
//! discrete specs are built, model-checked and shielded; continuous specs get their cautious
//! ensemble's safe actions, a safe policy search (with real executions and pruning where the
//! parameters have `true` values), and an independent re-check of the final policy. Progress
//! goes to stderr, the summary (or `--format json`) to stdout; `--out DIR` keeps the report and
//! the policy.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::limits as L;
use safespec_pipeline::run::{self as pipeline, RunOptions, RunOutput};
use std::path::Path;
use std::time::Instant;

/// Arguments of `run`.
///
/// With `--out DIR` the directory receives `report.json`, `artifact.json` (the compiled
/// artifact, re-verified before it is written), `policy.json` (continuous specs) and
/// `observations.csv` (the `--observations` rows and the real executions that narrowed the
/// plausible box; give it to
/// `verify --artifact DIR/artifact.json --observations DIR/observations.csv`).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec to run.
    pub spec: String,
    /// Keep the report (`report.json`), the artifact (`artifact.json`) and the policy
    /// (`policy.json`) in this directory.
    #[arg(long)]
    pub out: Option<String>,
    /// Policy-search iterations (default: the spec's `search { iterations }`; at most 10 000).
    #[arg(long, short = 'n', value_parser = super::args::count::<u32>(1, L::MAX_SEARCH_ITERATIONS, "policy-search iterations"))]
    pub iterations: Option<u32>,
    /// Operator trajectories for learning the safety function (seed Algorithm 1) on physics
    /// scenes; default: `<spec>_operator.csv` next to the spec, when it exists.
    #[arg(long, value_name = "CSV")]
    pub real: Option<String>,
    /// Learning-loop iterations after S0 (with operator data; at most 1 000).
    #[arg(long, default_value_t = 3, value_parser = super::args::count::<usize>(0, L::MAX_LEARN_ITERATIONS, "learning iterations"))]
    pub learn_iterations: usize,
    /// Held-out grid points per axis for the artifact gate on physics scenes (at least 2; at
    /// most 10^6 points over all state and action axes).
    #[arg(long, default_value_t = 12, value_parser = super::args::count::<u32>(2, L::MAX_GRID_PER_AXIS, "held-out points per axis"))]
    pub gate_grid: u32,
    /// Which action table to ship (as `compile`): invariant by default, `--one-step` for the
    /// one-step table.
    #[command(flatten)]
    pub table: super::table::Table,
    /// Observations of the real system (CSV: state columns, action columns, `NAME_next`
    /// columns; as `prune` and `compile --observations` read) that prune the plausible box
    /// before the run (continuous specs; discrete specs with parameters in their probabilities
    /// read `sample-observations`' `state…,action,next…` CSV, pruned after 1/8, 1/4, 1/2 and
    /// all of the rows to show the robust shield growing). With `--out DIR`, DIR/observations.csv holds
    /// this file's rows (its exact bytes when the search executes nothing, else followed by
    /// the real executions' rows), the file whose SHA-256 the artifact's provenance records.
    #[arg(long, value_name = "CSV")]
    pub observations: Option<String>,
    /// Discrete specs: the shield's bound on the worst-case `Pmax(F unsafe)`, overriding the
    /// spec's (its `shield { bound: … }`, else its `Pmax(F unsafe) <= b`, else δ); the
    /// artifact gate holds the shield to the same bound. A probability in [0, 1].
    #[arg(long, value_parser = super::args::probability())]
    pub bound: Option<f64>,
    /// Output format.
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
    /// Limits of explicit-state building.
    #[command(flatten)]
    pub limits: super::limits::Limits,
}

fn progress(msg: &str) {
    io::stderr(&format!("[run] {msg}\n"));
}

/// Run the whole pipeline. Exit 0 when every check holds, 1 when a property is violated or
/// undecided or a real execution was unsafe, 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    args.limits.apply()?;
    let t0 = Instant::now();
    progress(&format!("checking {}", args.spec));
    let spec = cautious::load(&args.spec)?;
    refuse_overwrite(args, &spec)?;
    if !spec.is_discrete() {
        let axes = spec.model.states.len() + spec.model.actions.len();
        L::heldout_grid("--gate-grid", args.gate_grid, axes)?;
    }
    let opts = RunOptions {
        iterations: args.iterations,
        real: args.real.clone(),
        learn_iterations: args.learn_iterations,
        gate_grid: args.gate_grid,
        table: args.table.kind(),
        observations: args.observations.clone(),
        bound: args.bound,
    };
    let out = pipeline::run(&spec, &opts, &mut progress).map_err(|e| Failure::from(e.context(&args.spec)))?;
    if let Some(dir) = &args.out {
        write_outputs(dir, &out)?;
        progress(&format!("wrote {dir}/report.json"));
        if out.artifact.is_some() {
            let obs =
                if out.observations.is_some() { format!(" --observations {dir}/{}", pipeline::OBSERVATIONS_FILE) } else { String::new() };
            progress(&format!("gate it in CI with: safespec verify {} --artifact {dir}/artifact.json{obs}", args.spec));
        }
    }
    let all_ok = out.all_ok();
    match args.format {
        Format::Json => io::stdout(&cautious::to_json(&out.report)),
        Format::Text | Format::Junit | Format::Csv => {
            let mut s = format!("safespec run {}\n", args.spec);
            for r in &out.report.stages {
                s.push_str(&format!("  {:<10} {:<9} {}\n", r.stage, if r.ok { "ok" } else { "VIOLATED" }, r.summary));
            }
            s.push_str(&format!(
                "verdict: {} ({:.2} s)\n",
                if all_ok { "all checks hold" } else { "a check failed" },
                t0.elapsed().as_secs_f64()
            ));
            io::stdout(&s);
        }
    }
    Ok(if all_ok { exit::OK } else { exit::VIOLATED })
}

/// The files `--out DIR` writes, none of which may be an input (the spec, the operator data,
/// the observations).
const OUTPUTS: [&str; 5] = ["report.json", "artifact.json", "safe_actions.svg", "policy.json", pipeline::OBSERVATIONS_FILE];

/// Refuse an `--out DIR` whose files would replace the spec or the operator data.
fn refuse_overwrite(args: &Args, spec: &safespec_pipeline::Spec) -> Result<(), Failure> {
    let Some(dir) = &args.out else { return Ok(()) };
    // The operator data `run` reads by default (`<spec>_operator.csv` beside the spec).
    let default_real = Path::new(&spec.file).with_extension("").to_string_lossy().into_owned() + "_operator.csv";
    let mut inputs = vec![("the spec", args.spec.as_str()), ("--real", args.real.as_deref().unwrap_or(&default_real))];
    if let Some(o) = &args.observations {
        inputs.push(("--observations", o.as_str()));
    }
    let paths: Vec<std::path::PathBuf> = OUTPUTS.iter().map(|n| Path::new(dir).join(n)).collect();
    let outputs: Vec<(&str, &Path)> = paths.iter().map(|p| ("--out", p.as_path())).collect();
    Ok(safespec_pipeline::io::refuse_overwrite(&outputs, &inputs)?)
}

/// `report.json`, `artifact.json`, `safe_actions.svg` and `policy.json` into `dir`, each
/// written atomically.
fn write_outputs(dir: &str, out: &RunOutput) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure::invalid(format!("cannot create `{dir}`: {e}")))?;
    let mut files = vec![("report.json", cautious::to_json(&out.report))];
    if let Some(a) = &out.artifact {
        files.push(("artifact.json", a.clone()));
    }
    if let Some(svg) = &out.picture {
        files.push(("safe_actions.svg", svg.clone()));
    }
    if let Some(p) = &out.policy {
        files.push(("policy.json", cautious::to_json(p)));
    }
    if let Some(o) = &out.observations {
        files.push((pipeline::OBSERVATIONS_FILE, o.clone()));
    }
    for (name, text) in files {
        safespec_pipeline::io::write_atomic(&Path::new(dir).join(name), text.as_bytes())?;
    }
    Ok(())
}
