//! `safespec classes SPEC`: the seed's safety classes per state and the shields, each with its
//! verified worst-case guarantee. On a continuous spec: the classes on the invariance grid
//! (unsafe / critical / safe, proven for every parameter of the plausible box), with an SVG map.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::{discrete, invariance};

/// Arguments of `classes`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec: discrete (model checking) or continuous with expression dynamics (the
    /// invariance grid: unsafe = unsafe or not proven to avoid unsafe forever, critical = some
    /// action may leave the invariant set, safe = every action keeps the state in it).
    pub spec: String,
    /// Continuous specs: observed transitions that prune the plausible parameters first.
    #[arg(long, value_name = "FILE")]
    pub observations: Option<String>,
    /// Continuous specs: write the class map as SVG (1-D and 2-D; more: a slice).
    #[arg(long, value_name = "FILE")]
    pub svg: Option<String>,
    /// Continuous specs: cells per state axis before refinement.
    #[arg(long, value_name = "N")]
    pub cells: Option<usize>,
    /// Invariance grid: refinement levels near the set's boundary.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub refinements: usize,
    /// Invariance successors also by the mean-value form (tighter where a variable occurs
    /// several times in the dynamics; about twice the time).
    #[arg(long)]
    pub mean_value: bool,
    /// Required worst-case `Pmax(F unsafe)` at the initial state for the shields, overriding
    /// the spec's: its `shield { bound: … }`, else the bound of its first `Pmax(F unsafe) <= b`
    /// property, else δ. The report names the bound used and where it came from. A
    /// probability in [0, 1].
    #[arg(long, value_parser = super::args::probability())]
    pub bound: Option<f64>,
    /// Output format.
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
    /// Limits of explicit-state building.
    #[command(flatten)]
    pub limits: super::limits::Limits,
}

/// Run `classes`.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    args.limits.apply()?;
    let spec = cautious::load(&args.spec)?;
    if !spec.is_discrete() {
        return continuous(args, &spec);
    }
    if safespec_compiler::mdp::interval::is_parametric(&spec.model) {
        let opts = safespec_verifier::robust::RobustOptions::default();
        let report = safespec_pipeline::robust::classes(&spec, args.bound, &opts)?;
        match args.format {
            Format::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
            Format::Text | Format::Junit | Format::Csv => io::stdout(&safespec_pipeline::robust::classes_text(&report)),
        }
        // Declared regions are not judged on parametric specs yet: unknown, never "holds".
        return Ok(if report.unchecked_regions.is_empty() { exit::OK } else { exit::VIOLATED });
    }
    let report = discrete::classes(&spec, args.bound)?;
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
        Format::Text | Format::Junit | Format::Csv => io::stdout(&safespec_pipeline::text::classes(&report)),
    }
    // A declared region the derived classes contradict is a violated property.
    Ok(if safespec_pipeline::regions::overall(&report.regions) == Some(true) { exit::OK } else { exit::VIOLATED })
}

fn continuous(args: &Args, spec: &safespec_pipeline::Spec) -> Result<u8, Failure> {
    if args.cells == Some(0) {
        return Err(Failure::invalid("--cells 0: the grid needs at least one cell per axis"));
    }
    let settings = safespec_compiler::invariance::InvarianceSettings {
        cells_per_axis: args.cells,
        refinements: args.refinements,
        mean_value: args.mean_value,
        ..Default::default()
    };
    let out = invariance::classes(spec, args.observations.as_deref(), &settings)?;
    if let Some(path) = &args.svg {
        safespec_pipeline::io::write_atomic(std::path::Path::new(path), invariance::classes_svg(&out).as_bytes())?;
    }
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&out.report).unwrap_or_default())),
        Format::Text | Format::Junit | Format::Csv => io::stdout(&invariance::classes_text(&out.report)),
    }
    // A declared region violated or not proven is exit 1 ("unknown" is never "holds").
    Ok(if safespec_pipeline::regions::overall(&out.report.regions) == Some(true) { exit::OK } else { exit::VIOLATED })
}
