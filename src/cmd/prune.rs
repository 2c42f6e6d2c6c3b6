//! `safespec prune SPEC --observations obs.csv`: the plausible parameter set after the observed
//! transitions (count of instances and bounding box per parameter). On a discrete spec whose
//! probabilities depend on parameters: the box narrowed at `--confidence` from transition
//! counts (see `safespec_pipeline::robust::prune`).

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use std::fmt::Write as _;

/// Arguments of `prune`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous, or discrete with parameters in its probabilities).
    pub spec: String,
    /// Observed transitions: CSV with header `x,u,x_next` (state, action, next-state columns) or
    /// JSON (`[{"x": 1, "u": 0.5, "x_next": 0.8}, …]`).
    #[arg(long, value_name = "FILE")]
    pub observations: String,
    /// Discrete specs: the confidence of the pruned box (default 0.99): per observed
    /// transition a Clopper–Pearson interval, Bonferroni-split over the transitions used, mapped
    /// back to the parameters by interval inversion. Strictly between 0 and 1.
    #[arg(long)]
    pub confidence: Option<f64>,
    /// Output format.
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
}

/// Prune; exit 0 with the plausible set, 2 on invalid input or when no parameter value explains
/// the observations (the contradicting observation is named).
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let spec = cautious::load_any(&args.spec)?;
    if spec.is_discrete() {
        let text = safespec_pipeline::io::read_text(&args.observations)?;
        let r = safespec_pipeline::robust::prune::prune_text(
            &spec,
            &args.observations,
            &text,
            args.confidence.unwrap_or(safespec_pipeline::robust::prune::DEFAULT_CONFIDENCE),
        )?;
        io::stdout(&match args.format {
            Format::Json => cautious::to_json(&r),
            Format::Text | Format::Junit | Format::Csv => safespec_pipeline::robust::prune::text(&r),
        });
        return Ok(exit::OK);
    }
    if args.confidence.is_some() {
        return Err(safespec_pipeline::Error::input(
            "`--confidence` applies to discrete specs only: continuous pruning keeps every instance the noise bound allows",
        )
        .into());
    }
    spec.require_continuous()?;
    let out = safespec_pipeline::cautious::prune(&spec, &args.observations)?;
    let r = &out.report;
    io::stdout(&match args.format {
        Format::Json => cautious::to_json(r),
        Format::Text | Format::Junit | Format::Csv => {
            let mut s = String::new();
            let _ = writeln!(s, "observations: {} (noise {})", r.observations, r.observation_noise);
            let _ = writeln!(s, "plausible instances: {}", r.plausible_instances);
            for ((n, b), d) in out.params.iter().zip(&out.bounds).zip(&out.declared) {
                let _ = writeln!(s, "  {n} in {} (declared [{}, {}])", safespec_pipeline::names::interval_text(*b), d.lo, d.hi);
            }
            s
        }
    });
    Ok(exit::OK)
}
