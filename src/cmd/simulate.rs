//! `safespec simulate SPEC --state x=1 --action u=0.5`: one step of every plausible instance and
//! the ensemble's verdict.

use super::cautious::{self, box_text, named_text, Failure, Format};
use super::io;
use safespec::exit;
use safespec_pipeline::cautious::{simulate, Simulation};
use std::fmt::Write as _;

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
    #[arg(long, value_enum, default_value_t)]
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
        Format::Human => text(&out),
    });
    Ok(if out.report.verdict.safe { exit::OK } else { exit::VIOLATED })
}

fn text(out: &Simulation) -> String {
    let (sn, pn) = (&out.names.states, &out.names.params);
    let v = &out.report.verdict;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "verdict: {} ({}; {} of {} instances safe)",
        if v.safe { "safe" } else { "unsafe" },
        v.mode,
        v.safe_instances,
        v.instances
    );
    if let Some((p, why)) = &out.witness {
        let _ = writeln!(s, "witness: {} ({why})", named_text(pn, p));
    }
    if let Some(b) = &out.undecided {
        let _ = writeln!(s, "undecided: {} (treated as unsafe)", box_text(pn, b));
    }
    let _ = writeln!(s, "plausible parameters: {}", box_text(pn, &out.bounds));
    for (p, o) in out.instances.iter().zip(&out.outcomes) {
        match o {
            Ok(o) => {
                let next: Vec<String> = sn.iter().zip(&o.next).map(|(n, v)| format!("{n}'={v}")).collect();
                let status = o.violation.as_ref().map_or("safe".to_string(), |v| format!("UNSAFE ({v})"));
                let margin = o.margin.map_or(String::new(), |m| format!("  margin={m}"));
                let _ = writeln!(s, "  {}  {}  reward={}{margin}  {status}", named_text(pn, p), next.join(" "), o.reward);
            }
            Err(e) => {
                let _ = writeln!(s, "  {}  ERROR: {e} (counted unsafe)", named_text(pn, p));
            }
        }
    }
    s
}
