//! `safespec regions SPEC --property NAME`: the parameter space of a parametric discrete spec
//! split into regions where the property provably holds, is provably violated, or is unknown
//! (parameter lifting), with the covered fraction; `--format svg` draws a two-parameter box.

use super::cautious::{self, Failure};
use super::io;
use safespec::exit;
use safespec_pipeline::param_regions::{self, Target, MAX_DEPTH};
use safespec_verifier::robust::RobustOptions;
use safespec_verifier::solve::SolveOptions;

/// Output formats of `regions`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RegionsFormat {
    /// One line per region, then the fractions.
    Text,
    /// The report as JSON.
    Json,
    /// An SVG picture (one or two parameters).
    Svg,
}

/// Arguments of `regions`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A discrete spec whose transition probabilities depend on parameters.
    pub spec: String,
    /// The property (its name in `verify { … }`): a `Pmax` / `Pmin` probability bound.
    #[arg(long, value_name = "NAME")]
    pub property: String,
    /// Bisect undecided regions up to this depth (default 6; at most 16).
    #[arg(long, value_name = "D", conflicts_with = "coverage",
          value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_DEPTH)))]
    pub depth: Option<u32>,
    /// Bisect undecided regions (breadth first, up to depth 16) until this fraction of the box
    /// is decided, a number in [0, 1].
    #[arg(long, value_name = "F", value_parser = super::args::probability())]
    pub coverage: Option<f64>,
    /// Relative precision of the sound bounds (strictly between 0 and 1).
    #[arg(long, default_value_t = 1e-6, value_parser = super::args::open_unit())]
    pub epsilon: f64,
    /// Output format.
    #[arg(long, value_enum, default_value = "text")]
    pub format: RegionsFormat,
    /// Limits of explicit-state building.
    #[command(flatten)]
    pub limits: super::limits::Limits,
}

/// Run `regions`: exit 0 when the property holds on the whole box, 1 otherwise.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    args.limits.apply()?;
    let spec = cautious::load(&args.spec)?;
    if !spec.is_discrete() || !safespec_compiler::mdp::interval::is_parametric(&spec.model) {
        return Err(safespec_pipeline::Error::Parametric {
            file: args.spec.clone(),
            message: "`regions` splits the parameter box of a discrete spec whose transition probabilities depend on parameters; this spec has none\n  help: declare `param p: real in [lo, hi]` and use `p` in a branch probability".into(),
        }
        .into());
    }
    let target = match (args.depth, args.coverage) {
        (_, Some(f)) => Target::Coverage(f),
        (d, None) => Target::Depth(d.unwrap_or(6)),
    };
    let opts = RobustOptions { solve: SolveOptions { epsilon: args.epsilon, ..SolveOptions::default() }, ..RobustOptions::default() };
    let report = param_regions::regions(&spec, &args.property, target, &opts)?;
    match args.format {
        RegionsFormat::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
        RegionsFormat::Text => io::stdout(&param_regions::text(&report)),
        RegionsFormat::Svg => match param_regions::svg(&report) {
            Some(s) => io::stdout(&s),
            None => return Err(Failure::invalid("--format svg draws one or two parameters; this spec has more (use --format json)")),
        },
    }
    Ok(if report.holds == Some(true) { exit::OK } else { exit::VIOLATED })
}
