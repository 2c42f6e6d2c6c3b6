//! `safespec safe-actions SPEC --state x=1`: the actions the ensemble judges safe in a state —
//! proven intervals for one continuous action, judged grid points for several — and the
//! largest / nearest safe action.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::cautious::safe_action_set;

/// Arguments of `safe-actions`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous, expression dynamics).
    pub spec: String,
    /// State values `NAME=VALUE` (repeatable or comma-separated); unlisted variables use `init`.
    #[arg(long, value_name = "NAME=VALUE")]
    pub state: Vec<String>,
    /// Observed transitions (CSV `x,u,x_next` or JSON) that prune the plausible parameters first.
    #[arg(long, value_name = "FILE")]
    pub observations: Option<String>,
    /// Also report the safe action nearest to this one (`NAME=VALUE`, every action variable).
    #[arg(long, value_name = "NAME=VALUE")]
    pub near: Vec<String>,
    /// Output format.
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
}

/// Compute the safe action set; exit 0 when some action is safe, 1 when none is, 2 on invalid
/// input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let spec = cautious::load_continuous(&args.spec)?;
    let out = safe_action_set(&spec, &args.state, &args.near, args.observations.as_deref())?;
    io::stdout(&match args.format {
        Format::Json => cautious::to_json(&out.report),
        Format::Text | Format::Junit | Format::Csv => safespec_pipeline::text::safe_actions(&out),
    });
    Ok(if out.set.is_empty() { exit::VIOLATED } else { exit::OK })
}
