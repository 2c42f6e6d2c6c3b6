//! `safespec classes SPEC`: the seed's safety classes per state and the shields, each with its
//! verified worst-case guarantee.

use super::cautious::{self, Failure};
use super::io;
use super::verify::Format;
use safespec::exit;
use safespec_pipeline::discrete::{self, ClassesReport};

/// Arguments of `classes`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The (discrete) spec.
    pub spec: String,
    /// Required worst-case `Pmax(F unsafe)` at the initial state for the shields. Default: the
    /// bound of the spec's first `P…(F unsafe) <= b` property, else δ.
    #[arg(long)]
    pub bound: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// Run `classes`.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let spec = cautious::load(&args.spec)?;
    let report = discrete::classes(&spec, args.bound)?;
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
        Format::Text => io::stdout(&text(&report)),
    }
    Ok(exit::OK)
}

fn text(r: &ClassesReport) -> String {
    let mut out = format!("spec {}: {} states, delta {}, bound {}\n", r.spec, r.states, r.delta, r.bound);
    for (k, v) in &r.summary {
        out.push_str(&format!("  {k:<9} {v}\n"));
    }
    out.push_str("shield             allowed  blocked  worst Pmax(F unsafe)  best reach-avoid  meets bound\n");
    for s in std::iter::once(&r.unshielded).chain(&r.shields) {
        let ra = s.best_reach_avoid.map_or("-".to_string(), |i| format!("{:.6}", i.value));
        out.push_str(&format!(
            "  {:<16} {:>7}  {:>7}  {:>20.6}  {:>16}  {}\n",
            s.name, s.allowed_choices, s.blocked_choices, s.worst_pmax_unsafe.value, ra, s.meets_bound
        ));
    }
    if let Some(n) = &r.recommended_shield {
        out.push_str(&format!("recommended: {n}\n"));
    }
    out
}
