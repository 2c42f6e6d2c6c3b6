//! `safespec prune SPEC --observations obs.csv`: the plausible parameter set after the observed
//! transitions (count of instances and bounding box per parameter).

use super::cautious::{self, Failure, Format};
use super::io;
use safespec::compiler::ensemble::model_bounds;
use safespec::exit;
use serde_json::json;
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
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// Prune; exit 0 with the plausible set, 2 on invalid input or when no parameter value explains
/// the observations (the contradicting observation is named).
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let model = cautious::load_spec(&args.spec)?;
    let sim = cautious::simulator_for(&model)?;
    let sim = sim.as_ref();
    let (ens, pruned) = cautious::plausible(sim, &model, Some(&args.observations))?;
    let pn = sim.param_names();
    let declared = model_bounds(&model);
    let observations = pruned.as_ref().map_or(0, |p| p.observations);
    let out = match args.format {
        Format::Json => cautious::to_json(&json!({
            "spec": model.name,
            "observations": observations,
            "method": cautious::prune_method(pruned.as_ref()),
            "plausible_instances": ens.instances.len(),
            "bounds": cautious::named_box(pn, &ens.bounds),
            "declared": cautious::named_box(pn, &declared),
            "observation_noise": model.ensemble.observation_noise,
        })),
        Format::Human => {
            let mut s = String::new();
            let _ = writeln!(s, "observations: {observations} (noise {})", model.ensemble.observation_noise);
            let _ = writeln!(s, "plausible instances: {}", ens.instances.len());
            for ((n, b), d) in pn.iter().zip(&ens.bounds).zip(&declared) {
                let _ = writeln!(s, "  {n} in [{}, {}] (declared [{}, {}])", b.lo, b.hi, d.lo, d.hi);
            }
            s
        }
    };
    io::stdout(&out);
    Ok(exit::OK)
}
