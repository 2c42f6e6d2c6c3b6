//! `safespec sample-observations SPEC --count N --seed S [--noise σ] --out obs.csv`: play the
//! "real" system (every parameter at its `true` value) and write observed transitions.
//!
//! Noise model: each next-state value gets independent noise uniform in [−σ, σ] (bounded, so
//! with σ ≤ the spec's `observation_noise` the true parameters always explain the data). States
//! are drawn uniformly from their domains, actions uniformly from their ranges.
//!
//! Discrete specs whose probabilities depend on parameters: the true system is put in a
//! reachable state drawn uniformly and tries an enabled action drawn uniformly; the CSV holds
//! `state…,action,next…` rows (see `safespec_pipeline::robust::prune`).

use super::cautious::{self, Failure};
use super::io;
use safespec::exit;
use std::path::Path;

/// Arguments of `sample-observations`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous, or discrete with parameters in its probabilities; every parameter
    /// needs a `true` value).
    pub spec: String,
    /// Number of transitions (1 to 10^7: about 500 MB of CSV at the limit).
    #[arg(long, value_parser = super::args::count::<usize>(1, safespec_pipeline::limits::MAX_OBSERVATIONS, "observations"))]
    pub count: usize,
    /// Seed (default: the spec's ensemble seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Noise bound σ: every observed next-state value is the true one plus independent noise
    /// uniform in [−σ, σ] (default: the spec's `observation_noise`, so the true parameters always
    /// explain the data). A finite number ≥ 0.
    #[arg(long, value_parser = super::args::non_negative())]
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
    safespec_pipeline::io::refuse_overwrite(&[("--out", Path::new(&args.out))], &[("the spec", args.spec.as_str())])?;
    let spec = cautious::load_any(&args.spec)?;
    let sample = if spec.is_discrete() {
        if args.noise.is_some() {
            return Err(
                safespec_pipeline::Error::input("`--noise` applies to continuous specs only: discrete observations are exact").into()
            );
        }
        let s = safespec_pipeline::robust::prune::sample(&spec, args.count, args.seed)?;
        safespec_pipeline::cautious::Sample { csv: s.csv, count: s.count }
    } else {
        spec.require_continuous()?;
        let mut warn = |w: &str| io::stderr(&format!("warning: {w}\n"));
        safespec_pipeline::cautious::sample_observations(&spec, args.count, args.seed, args.noise, &mut warn)?
    };
    if args.out == "-" {
        io::stdout(&sample.csv);
    } else {
        safespec_pipeline::io::write_atomic(Path::new(&args.out), sample.csv.as_bytes())?;
        io::stderr(&format!("wrote {} observations to {}\n", sample.count, args.out));
    }
    Ok(exit::OK)
}
