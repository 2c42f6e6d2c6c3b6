//! What the subcommands share: the one failure type and its path to exit codes, loading a spec
//! with its warnings printed, and the pipeline's cautious-ensemble helpers with CLI errors.

use super::io;
use safespec::exit;
use safespec::lang::model::Model;
use safespec::render::{self, ErrorFormat};
use safespec_compiler::ensemble::Ensemble;
use safespec_compiler::observe::{Observation, Pruned};
use safespec_compiler::sim::Simulator;
pub use safespec_pipeline::ensemble::{action_box, prune_method};
pub use safespec_pipeline::io::to_json;
pub use safespec_pipeline::names::{box_text, named, named_box, named_text, verdict_name};
use safespec_pipeline::{Error, Spec};

/// Output format of the data written to stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    /// Readable text.
    #[default]
    Human,
    /// One JSON document.
    Json,
}

/// A failure that ends the command: a pipeline error (exit 2), or an exit code whose cause was
/// already reported.
#[derive(Debug)]
pub enum Failure {
    /// An input error, printed by [`Failure::report`].
    Error(Error),
    /// Already reported on stderr; just the exit code.
    Reported(u8),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Error(e)
    }
}

impl Failure {
    /// An invalid-input failure (exit 2).
    pub fn invalid(message: impl Into<String>) -> Self {
        Failure::Error(Error::input(message))
    }

    /// The exit code of a command's outcome, reporting a failure on stderr.
    pub fn exit_code(outcome: Result<u8, Failure>) -> u8 {
        outcome.unwrap_or_else(Failure::report)
    }

    /// Print and return the exit code: spec diagnostics rendered with their snippets, located
    /// build errors as `file:line:col: error: …`, everything else as `error: …`.
    pub fn report(self) -> u8 {
        match self {
            Failure::Reported(code) => code,
            Failure::Error(Error::Spec(s)) => {
                io::stderr(&render::render(&s.diagnostics, &s.file, &s.source, ErrorFormat::Human, io::stderr_is_tty()));
                exit::INVALID
            }
            Failure::Error(e @ Error::Build { .. }) => {
                io::stderr(&format!("{e}\n"));
                exit::INVALID
            }
            Failure::Error(e) => {
                io::stderr(&format!("error: {e}\n"));
                exit::INVALID
            }
        }
    }
}

/// Read and check a spec; warnings go to stderr, errors become a [`Failure`].
pub fn load(file: &str) -> Result<Spec, Failure> {
    let spec = Spec::load(file)?;
    if !spec.warnings.is_empty() {
        io::stderr(&render::render(&spec.warnings, file, &spec.source, ErrorFormat::Human, io::stderr_is_tty()));
    }
    Ok(spec)
}

/// Read and check a spec; only continuous specs are accepted.
pub fn load_spec(file: &str) -> Result<Model, Failure> {
    let spec = load(file).map_err(|f| match f {
        Failure::Error(Error::Read { message, .. }) => {
            io::stderr(&render::file_error(file, &message, ErrorFormat::Human));
            Failure::Reported(exit::INVALID)
        }
        other => other,
    })?;
    spec.require_continuous()?;
    Ok(spec.model)
}

/// The simulator of a continuous model.
pub fn simulator_for(model: &Model) -> Result<Box<dyn Simulator>, Failure> {
    Ok(safespec_pipeline::simulator::simulator_for(model)?)
}

/// The state given by `--state` (unlisted variables take their `init` value).
pub fn state_vector(model: &Model, args: &[String]) -> Result<Vec<f64>, Failure> {
    Ok(safespec_pipeline::ensemble::state_vector(model, args)?)
}

/// The action given by `--action`; every action variable must be listed.
pub fn action_vector(model: &Model, sim: &dyn Simulator, args: &[String]) -> Result<Vec<f64>, Failure> {
    Ok(safespec_pipeline::ensemble::action_vector(model, sim, args)?)
}

/// Read an observation file for `sim`'s variables.
pub fn load_observations(path: &str, sim: &dyn Simulator) -> Result<Vec<Observation>, Failure> {
    Ok(safespec_pipeline::ensemble::load_observations(path, sim)?)
}

/// The plausible ensemble: the declared one, or pruned by the observations in `obs_file`.
pub fn plausible<'a>(sim: &'a dyn Simulator, model: &Model, obs_file: Option<&str>) -> Result<(Ensemble<'a>, Option<Pruned>), Failure> {
    Ok(safespec_pipeline::ensemble::plausible(sim, model, obs_file)?)
}

/// The model's state, action and parameter names, in model order.
pub fn var_names(model: &Model) -> (Vec<String>, Vec<String>, Vec<String>) {
    let n = safespec_pipeline::names::VarNames::of(model);
    (n.states, n.actions, n.params)
}
