//! `safespec safe-actions SPEC --state x=1`: the actions the ensemble judges safe in a state —
//! proven intervals for one continuous action, judged grid points for several — and the
//! largest / nearest safe action.

use super::cautious::{self, box_text, named_text, Failure, Format};
use super::io;
use safespec::exit;
use safespec_pipeline::cautious::{safe_action_set, SafeActionSet};
use std::fmt::Write as _;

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
    #[arg(long, value_enum, default_value_t)]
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
        Format::Human => text(&out),
    });
    Ok(if out.set.is_empty() { exit::VIOLATED } else { exit::OK })
}

fn text(out: &SafeActionSet) -> String {
    let (sn, an, pn) = (&out.names.states, &out.names.actions, &out.names.params);
    let set = &out.set;
    let mut s = String::new();
    let _ = writeln!(s, "state: {}", named_text(sn, &out.state));
    let _ = writeln!(
        s,
        "plausible parameters: {} ({} instances, verdict {})",
        box_text(pn, &out.bounds),
        out.report.plausible_instances,
        out.report.verdict_mode
    );
    match &set.intervals {
        Some(iv) if iv.is_empty() => {
            let _ = writeln!(s, "safe {}: none", an.join(","));
        }
        Some(iv) => {
            let parts: Vec<String> = iv.iter().map(|i| format!("[{}, {}]", i.lo, i.hi)).collect();
            let over = if set.over_box { "every plausible parameter" } else { "each instance" };
            let _ = writeln!(s, "safe {}: {} (proven for {over})", an.join(","), parts.join(" ∪ "));
        }
        None => {
            let _ =
                writeln!(s, "safe {}: {} grid points judged safe (sampled, not proven between points)", an.join(","), set.samples.len());
        }
    }
    if let Some(m) = set.max_safe() {
        let _ = writeln!(s, "max safe action: {m}");
    }
    if let Some(a) = &out.nearest {
        let _ = writeln!(s, "nearest safe action: {}", named_text(an, a));
    }
    s
}
