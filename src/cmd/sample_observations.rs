//! `safespec sample-observations SPEC --count N --seed S [--noise σ] --out obs.csv`: play the
//! "real" system (every parameter at its `true` value) and write observed transitions.
//!
//! Noise model: each next-state value gets independent noise uniform in [−σ, σ] (bounded, so
//! with σ ≤ the spec's `observation_noise` the true parameters always explain the data). States
//! are drawn uniformly from their domains, actions uniformly from their ranges.

use super::cautious::{self, Failure};
use super::io;
use safespec::compiler::observe::generate;
use safespec::exit;
use std::path::Path;

/// Arguments of `sample-observations`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous; every parameter needs a `true` value).
    pub spec: String,
    /// Number of transitions.
    #[arg(long)]
    pub count: usize,
    /// Seed (default: the spec's ensemble seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Noise bound σ: every observed next-state value is the true one plus independent noise
    /// uniform in [−σ, σ] (default: the spec's `observation_noise`, so the true parameters always
    /// explain the data).
    #[arg(long)]
    pub noise: Option<f64>,
    /// Output CSV file, written atomically (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    pub out: String,
}

/// Generate and write; exit 0, or 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let model = cautious::load_spec(&args.spec)?;
    let sim = cautious::simulator_for(&model)?;
    let sim = sim.as_ref();
    let declared = model.ensemble.observation_noise;
    let sigma = args.noise.unwrap_or(declared);
    if !(sigma.is_finite() && sigma >= 0.0) {
        return Err(Failure::invalid(format!("--noise {sigma}: expected a finite value ≥ 0")));
    }
    if sigma > declared {
        io::stderr(&format!(
            "warning: --noise {sigma} exceeds the spec's observation_noise {declared}: the data may contradict the true parameters\n"
        ));
    }
    let seed = args.seed.unwrap_or(model.ensemble.seed);
    let obs = generate::generate(sim, &model, args.count, seed, sigma).map_err(|e| Failure::invalid(e.to_string()))?;
    let csv = generate::to_csv(sim, &obs);
    if args.out == "-" {
        io::stdout(&csv);
    } else {
        io::write_atomic(Path::new(&args.out), csv.as_bytes()).map_err(Failure::invalid)?;
        io::stderr(&format!("wrote {} observations to {}\n", obs.len(), args.out));
    }
    Ok(exit::OK)
}
