//! `safespec prune SPEC --observations obs.csv`: the plausible parameter set after the observed
//! transitions (count of instances and bounding box per parameter).

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use std::fmt::Write as _;

/// Arguments of `prune`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous).
    pub spec: String,
    /// Observed transitions: CSV with header `x,u,x_next` (state, action, next-state columns) or
    /// JSON (`[{"x": 1, "u": 0.5, "x_next": 0.8}, …]`).
    #[arg(long, value_name = "FILE")]
    pub observations: String,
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
    let spec = cautious::load_continuous(&args.spec)?;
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
