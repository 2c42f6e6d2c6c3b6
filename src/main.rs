//! The `safespec` command line: a thin shell over the library crates.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cmd;

/// safespec — safety specs for reinforcement learning.
///
/// Exit codes: 0 all good, 1 a safety property is violated, 2 invalid input or usage.
#[derive(Debug, Parser)]
#[command(name = "safespec", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Parse and check specs; print `ok: FILE` or located diagnostics.
    Check(cmd::check::Args),
    /// Format specs canonically (comments are kept); `--check` only reports.
    Fmt(cmd::fmt::Args),
    /// One step of every plausible parameter instance and the ensemble's cautious verdict.
    Simulate(cmd::simulate::Args),
    /// The safe actions of a state: invariant (the next state stays in the invariant set, so never
    /// unsafe) by default, `--one-step` for the next step only; the largest and nearest one.
    SafeActions(cmd::safe_actions::Args),
    /// Narrow the plausible parameters by observed transitions.
    Prune(cmd::prune::Args),
    /// Play the real system (parameters at their `true` values) and write observations.
    SampleObservations(cmd::sample_observations::Args),
    /// Model-check a discrete spec's properties (exit 1 if one is violated), a PRISM model, or a
    /// compiled artifact against its spec (`--artifact`: the CI gate, JSON or JUnit).
    Verify(cmd::verify::Args),
    /// Parameter regions of a parametric discrete spec: where a property provably holds, is
    /// violated or is unknown over the parameter box (text, JSON or a 2-parameter SVG).
    Regions(cmd::param_regions::Args),
    /// Translate a PRISM model (DTMC/MDP) into a spec.
    Import(cmd::import::Args),
    /// Safety classes (unsafe / critical / safe) per state and shields with verified guarantees;
    /// on a continuous spec, the classes on the invariance grid (JSON, SVG map).
    Classes(cmd::classes::Args),
    /// Ground-truth safety map of a physics-scene spec over a (state, action) grid.
    Map(cmd::map::Args),
    /// Neyman-Pearson safety classifier (FN = 0) on labelled CSV: `train` and `eval`.
    Classifier(cmd::classifier::Args),
    /// Learn the safety function (seed Algorithm 1): real drives + ensemble simulations, held-out figures.
    Learn(cmd::learn::Args),
    /// Safe policy search: QP steps (Clarabel), each re-checked soundly before it is taken.
    Search(cmd::search::Args),
    /// Constrained-optimal policies (occupancy LP, re-checked soundly): the front of reach
    /// against P(F unsafe), or the best policy under `--bound`.
    Pareto(cmd::pareto::Args),
    /// Write the artifact a robot runtime loads: safety function, shield, policy, provenance.
    Compile(cmd::compile::Args),
    /// Write an Ed25519 key pair for signing artifacts that pass `verify --artifact --sign`.
    Keygen(cmd::keygen::Args),
    /// The main job: check, then verify + shield (discrete) or ensemble + safe search + re-check (continuous).
    Run(cmd::run::Args),
    /// Shielded Q-learning over flipper configurations (`simulate traverse` specs) and a
    /// held-out comparison with the spec's fixed rule.
    Train(cmd::train::Args),
    /// The language server (LSP over stdio) for editors: diagnostics, hover, definitions,
    /// references, rename, completion, formatting, outline and `verify` code lenses.
    Lsp(cmd::lsp::Args),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { safespec::exit::INVALID } else { safespec::exit::OK };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let code = match &cli.command {
        Command::Check(a) => cmd::check::run(a),
        Command::Fmt(a) => cmd::fmt::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::SafeActions(a) => cmd::safe_actions::run(a),
        Command::Prune(a) => cmd::prune::run(a),
        Command::SampleObservations(a) => cmd::sample_observations::run(a),
        Command::Verify(a) => cmd::verify::run(a),
        Command::Regions(a) => cmd::param_regions::run(a),
        Command::Import(a) => cmd::import::run(a),
        Command::Classes(a) => cmd::classes::run(a),
        Command::Map(a) => cmd::map::run(a),
        Command::Classifier(a) => cmd::classifier::run(a),
        Command::Learn(a) => cmd::learn::run(a),
        Command::Search(a) => cmd::search::run_cmd(a),
        Command::Pareto(a) => cmd::pareto::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Train(a) => cmd::train::run(a),
        Command::Lsp(a) => cmd::lsp::run(a),
        Command::Compile(a) => cmd::compile::run(a),
        Command::Keygen(a) => cmd::keygen::run(a),
    };
    ExitCode::from(code)
}
