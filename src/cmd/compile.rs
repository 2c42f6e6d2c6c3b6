//! `safespec compile SPEC`: write the artifact a robot runtime loads — the spec's hash, the
//! plausible parameter set, the safety function (sound action table, NP-SVM classifier or
//! discrete shield), the policy parameters and provenance — content-hashed and versioned.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::compile::{build, Compilation, Options};
use serde::Serialize;
use std::path::Path;

/// Action-table cells per state axis when `--cells` is not given.
const DEFAULT_CELLS: u32 = 256;

/// Arguments of `compile`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec to compile.
    pub spec: String,
    /// Narrow the plausible parameters by these observed transitions first (CSV or JSON; a
    /// parametric discrete spec: `sample-observations`' CSV, pruned at confidence 0.99).
    #[arg(long, value_name = "FILE")]
    pub observations: Option<String>,
    /// Use this NP-SVM model (`safespec classifier train` / `learn --out`) as the safety
    /// function; its features must be the spec's state then action variables. Without it a
    /// continuous spec with one action gets a sound action table.
    #[arg(long, value_name = "MODEL")]
    pub classifier: Option<String>,
    /// Policy to ship. Continuous specs: parameters (`search --out` / `run --out` writes
    /// `{"theta": {...}}`; default: the spec's declared initial θ). Discrete specs: a policy
    /// table in the format of `verify --policy` (deterministic or randomised, e.g. `pareto
    /// --policy-out`), which must only take actions the shield allows (`safespec::E0600`) and
    /// meet the bound on the chain shield + policy induce; it ships inside the shield.
    #[arg(long, value_name = "FILE")]
    pub policy: Option<String>,
    /// Action-table cells per state axis (default 256; one state variable; several share
    /// 16 384 cells), at most `--max-cells` in all. For the invariant table it is the coarse
    /// grid, refined once near the set's boundary (each axis doubled): left out, it is lowered
    /// until the refined grid fits `--max-cells`; given, a refined grid that does not fit is
    /// refused.
    #[arg(long, value_parser = super::args::count::<u32>(1, u64::from(u32::MAX), "cells per axis"))]
    pub cells: Option<u32>,
    /// The limit on action-table cells in all (default 2^16 = 65 536: each cell is an interval
    /// proof of milliseconds and about 80 bytes of the artifact, so the default limit already
    /// stands for minutes of work). Raise it for a finer table when you have the time.
    #[arg(long, value_name = "N", default_value_t = safespec_pipeline::limits::DEFAULT_MAX_TABLE_CELLS,
          value_parser = super::args::count::<usize>(1, u64::MAX, "cells"))]
    pub max_cells: usize,
    /// Which action table to ship (continuous specs without `--classifier`).
    #[command(flatten)]
    pub table: super::table::Table,
    /// Discrete specs: the shield's bound on the worst-case `Pmax(F unsafe)`, overriding the
    /// spec's (its `shield { bound: … }`, else its `Pmax(F unsafe) <= b`, else δ). The summary
    /// names the bound used and where it came from. A probability in [0, 1].
    #[arg(long, value_parser = super::args::probability())]
    pub bound: Option<f64>,
    /// Write the artifact here (atomically); without it the artifact goes to stdout.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub out: Option<String>,
    /// Summary format: `text` (one line on stderr) or `json` (on stdout; needs `--out`).
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
    /// Limits of explicit-state building.
    #[command(flatten)]
    pub limits: super::limits::Limits,
}

/// Run `compile`: exit 0 with an artifact, 1 when no shield meets a discrete spec's bound (or
/// the invariant table's set is empty), 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

/// The `--format json` summary.
#[derive(Serialize)]
struct Summary<'a> {
    artifact: &'a str,
    content_sha256: &'a str,
    spec: &'a str,
    summary: &'a str,
    /// Discrete specs: the shield bound and where it came from.
    #[serde(skip_serializing_if = "Option::is_none")]
    bound: Option<safespec_pipeline::shield::ShieldBound>,
}

fn go(args: &Args) -> Result<u8, Failure> {
    args.limits.apply()?;
    if args.format == Format::Json && args.out.is_none() {
        return Err(Failure::invalid("`--format json` prints a summary on stdout, so it needs `--out FILE` for the artifact"));
    }
    if let Some(out) = &args.out {
        let inputs = [
            Some(("the spec", args.spec.as_str())),
            args.observations.as_deref().map(|p| ("--observations", p)),
            args.classifier.as_deref().map(|p| ("--classifier", p)),
            args.policy.as_deref().map(|p| ("--policy", p)),
        ];
        let inputs: Vec<(&str, &str)> = inputs.into_iter().flatten().collect();
        safespec_pipeline::io::refuse_overwrite(&[("--out", Path::new(out))], &inputs)?;
    }
    let spec = cautious::load(&args.spec)?;
    let opts = Options {
        observations: args.observations.clone(),
        observations_data: None,
        plausible: None,
        classifier: args.classifier.clone(),
        classifier_model: None,
        policy_file: args.policy.clone(),
        theta: None,
        cells: args.cells.unwrap_or(DEFAULT_CELLS),
        cells_given: args.cells.is_some(),
        max_cells: args.max_cells,
        table: args.table.kind(),
        bound: args.bound,
    };
    let (art, text, summary, bound) = match build(&spec, &opts)? {
        Compilation::Sealed(c) => {
            let c = *c;
            (c.artifact, c.text, c.summary, c.bound)
        }
        Compilation::NoShield { reason, .. } => {
            io::stderr(&format!("error: {}: {reason}; nothing safe to compile\n", args.spec));
            return Ok(exit::VIOLATED);
        }
        Compilation::NoInvariantSet { cells_per_axis } => {
            io::stderr(&format!(
                "error: {}: no state is proven invariant on a {cells_per_axis:?} grid: no action is proven to keep any state safe forever, so there is nothing safe to compile\n  help: a finer grid (`--cells`) may find a set; `--one-step` ships the one-step table, which proves only the next step\n",
                args.spec
            ));
            return Ok(exit::VIOLATED);
        }
    };
    match &args.out {
        Some(out) => {
            safespec_pipeline::io::write_atomic(Path::new(out), text.as_bytes())?;
            let doc = Summary { artifact: out, content_sha256: &art.content_sha256, spec: &art.spec.name, summary: &summary, bound };
            match args.format {
                Format::Json => io::stdout(&cautious::to_json(&doc)),
                Format::Text | Format::Junit | Format::Csv => {
                    io::stderr(&format!("wrote {out}: {summary} (sha256 {})\n", art.content_sha256))
                }
            }
        }
        None => {
            io::stdout(&text);
            io::stderr(&format!("{summary}\n"));
        }
    }
    Ok(exit::OK)
}
