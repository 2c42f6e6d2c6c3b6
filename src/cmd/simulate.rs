//! `safespec simulate SPEC --state x=1 --action u=0.5`: one step of every plausible instance and
//! the ensemble's verdict.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::cautious::simulate;

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous, expression dynamics).
    pub spec: String,
    /// State values `NAME=VALUE` (repeatable or comma-separated); unlisted variables use `init`.
    #[arg(long, value_name = "NAME=VALUE")]
    pub state: Vec<String>,
    /// Action values `NAME=VALUE`; every action variable must be given.
    #[arg(long, value_name = "NAME=VALUE")]
    pub action: Vec<String>,
    /// Observed transitions (CSV `x,u,x_next` or JSON) that prune the plausible parameters first.
    #[arg(long, value_name = "FILE")]
    pub observations: Option<String>,
    /// Output format.
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
}

/// Simulate; exit 0 when the ensemble's verdict is safe, 1 when unsafe, 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let spec = cautious::load_continuous(&args.spec)?;
    let out = simulate(&spec, &args.state, &args.action, args.observations.as_deref())?;
    io::stdout(&match args.format {
        Format::Json => cautious::to_json(&out.report),
        Format::Text | Format::Junit | Format::Csv => safespec_pipeline::text::simulation(&out),
    });
    Ok(if out.report.verdict.safe { exit::OK } else { exit::VIOLATED })
}
