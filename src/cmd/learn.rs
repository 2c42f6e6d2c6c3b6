//! `safespec learn SPEC --real trajectories.csv`: the seed's Algorithm 1 — learn the safety
//! function from real drives plus cautious-ensemble simulations, with per-iteration held-out
//! figures. The loop lives in `safespec_learn::algorithm`; this is the shell.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::learn::{learn, LearnOptions};
use safespec_pipeline::limits as L;
use std::path::PathBuf;

/// Feature standardisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scaling {
    /// Mid-range and half-range of the spec's declared variable ranges.
    Spec,
    /// Mid-range and half-range of each training set.
    Data,
}

/// Arguments of `learn`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "Seed Algorithm 1. X_real starts as the rows of --real (every row a visited, hence safe, \
(state, action) pair; header: the spec's state and action names in any order, optionally a `trajectory` column). \
The operator's points are perturbed and labelled by the cautious ensemble, S0 is trained; then each iteration picks \
the best policy S_i calls safe along its trajectory among random candidates, drives it on the \"real\" system (the \
simulator at the parameters' `true` values, asking S_i before every action), adds the visited points to X_real, \
perturbs them, and retrains. After every training, falsification looks for points the classifier calls safe and \
the ensemble calls unsafe and adds them as unsafe training points.\n\n\
Every model is evaluated on a held-out grid over the state × action box labelled by the true-parameter simulator \
(never used for training); positive = unsafe. Exit 1 if any model has a held-out false negative or a real drive \
hit an unsafe state, 2 on invalid input. Progress goes to stderr.")]
pub struct Args {
    /// The spec file (continuous, with a `policy` and `true` parameter values).
    pub spec: String,
    /// Operator trajectories (CSV; `-` for standard input).
    #[arg(long)]
    pub real: String,
    /// Loop iterations after S0 (K + 1 models are trained and reported; at most 1 000).
    #[arg(long, default_value_t = 3, value_parser = super::args::count::<usize>(0, L::MAX_LEARN_ITERATIONS, "learning iterations"))]
    pub iterations: usize,
    /// Write the final model (runtime SVM JSON) here, atomically.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Draw the seed's Figure 9 view of every iteration into this SVG file.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Held-out grid points per axis (default: the spec's `heldout … grid N`, else 40; at
    /// most 10^6 points over all state and action axes).
    #[arg(long, value_parser = super::args::count::<usize>(2, L::MAX_GRID_PER_AXIS, "held-out points per axis"))]
    pub grid: Option<usize>,
    /// Random candidate policies per iteration (at most 100 000).
    #[arg(long, value_parser = super::args::count::<usize>(1, L::MAX_LEARN_COUNT, "candidate policies per iteration"))]
    pub candidates: Option<usize>,
    /// Perturbations per new real point (default: the spec's `perturb N`, else 20; at most
    /// 100 000).
    #[arg(long, value_parser = super::args::count::<usize>(0, L::MAX_LEARN_COUNT, "perturbations per point"))]
    pub perturb: Option<usize>,
    /// Points of a sweep drive (physics scenes; at most 100 000).
    #[arg(long, value_parser = super::args::count::<usize>(1, L::MAX_LEARN_COUNT, "points of a sweep drive"))]
    pub sweep_points: Option<usize>,
    /// Points the ensemble judges per falsification round (0 = no falsification; at most 10^6).
    #[arg(long, value_parser = super::args::count::<usize>(0, L::MAX_FALSIFY, "falsification points"))]
    pub falsify: Option<usize>,
    /// Perturbation half-width of a variable, NAME=VALUE in its units (repeatable; default: the
    /// spec's `perturb … radius`, else 5 % of the variable's range).
    #[arg(long, value_name = "NAME=VALUE")]
    pub radius: Vec<String>,
    /// Standardise features by the spec's variable ranges (`spec`) or by the training data's
    /// (`data`: better when the interesting region is a sliver of a wide range, e.g. egg
    /// curling's push u ∈ [0.1, 100] with safe pushes below 1).
    #[arg(long, value_enum, default_value_t = Scaling::Spec)]
    pub scaling: Scaling,
    /// RBF width on standardised features, > 0 (default: the spec's `gamma`, else automatic).
    #[arg(long, value_parser = super::args::positive())]
    pub gamma: Option<f64>,
    /// Fraction of each class held out to calibrate the threshold, in [0, 0.9] (default: the
    /// spec's).
    #[arg(long, value_parser = super::args::calibration())]
    pub calibration: Option<f64>,
    /// Threshold margin: factor × (k-th lowest − lowest unsafe calibration score); k ≥ 2.
    #[arg(long, value_parser = super::args::count::<usize>(2, L::MAX_SOLVER_COUNT, "the margin's order statistic"))]
    pub margin_k: Option<usize>,
    /// See `--margin-k` (a finite number ≥ 0).
    #[arg(long, value_parser = super::args::non_negative())]
    pub margin_factor: Option<f64>,
    /// Do not simulate perturbations of the operator's points before S0.
    #[arg(long)]
    pub no_initial_sim: bool,
    /// Use the spec's declared `safe NAME: pred` regions as known-safe training points (each
    /// region state of a 16-per-axis state grid, at most 64 per region, with every action of
    /// a 5-per-axis action grid); the report counts them (`declared_safe_points`). The
    /// held-out FN = 0 check is unchanged, so a wrong region shows there.
    #[arg(long)]
    pub regions: bool,
    /// Output format (stdout).
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
}

/// Run `learn`.
pub fn run(a: &Args) -> u8 {
    Failure::exit_code(go(a))
}

fn go(a: &Args) -> Result<u8, Failure> {
    let outputs: Vec<(&str, &std::path::Path)> =
        [a.out.as_deref().map(|p| ("--out", p)), a.svg.as_deref().map(|p| ("--svg", p))].into_iter().flatten().collect();
    safespec_pipeline::io::refuse_overwrite(&outputs, &[("the spec", a.spec.as_str()), ("--real", a.real.as_str())])?;
    let spec = cautious::load_continuous(&a.spec)?;
    if let Some(g) = a.grid {
        let axes = spec.model.states.len() + spec.model.actions.len();
        L::heldout_grid("--grid", u32::try_from(g).unwrap_or(u32::MAX), axes)?;
    }
    let opts = LearnOptions {
        iterations: a.iterations,
        seed: a.seed,
        grid: a.grid,
        candidates: a.candidates,
        perturb: a.perturb,
        sweep_points: a.sweep_points,
        falsify: a.falsify,
        radius: a.radius.clone(),
        data_scaling: a.scaling == Scaling::Data,
        gamma: a.gamma,
        calibration: a.calibration,
        margin_k: a.margin_k,
        margin_factor: a.margin_factor,
        initial_sim: !a.no_initial_sim,
        regions: a.regions,
    };
    let start = std::time::Instant::now();
    let mut progress = |line: &str| io::stderr(&format!("learn [{:>6.1} s] {line}\n", start.elapsed().as_secs_f64()));
    let learned = learn(&spec, &a.real, &opts, &mut progress)?;
    if let Some(path) = &a.svg {
        let picture = safespec_pipeline::svg::learning::render(&learned.raw)?;
        safespec_pipeline::io::write_atomic(path, picture.as_bytes())?;
    }
    if let (Some(path), Some(m)) = (&a.out, learned.raw.final_model()) {
        safespec_pipeline::io::write_atomic(path, m.to_json().as_bytes())?;
    }
    io::stderr(&format!("learn: done in {:.1} s\n", start.elapsed().as_secs_f64()));
    match a.format {
        Format::Json => io::stdout(&cautious::to_json(&learned.report)),
        Format::Text | Format::Junit | Format::Csv => {
            let n = learned.report.declared_safe_points;
            let regions =
                if n > 0 { format!("declared safe regions: {n} known-safe training points (among sim safe)\n") } else { String::new() };
            let cert = learned
                .report
                .certificate
                .map(|c| format!("simulated labels: safe only on all {} i.i.d. uniform instances; {c}\n", c.instances))
                .unwrap_or_default();
            io::stdout(&format!("{regions}{cert}{}", safespec_pipeline::text::learn(&learned.raw)))
        }
    }
    Ok(if learned.violated() { exit::VIOLATED } else { exit::OK })
}
