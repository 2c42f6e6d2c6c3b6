//! The one place where a model's simulator is built: expression dynamics compile to an
//! [`AnalyticSim`]; physics scenes come from `safespec-physics` (no interval view, so their
//! verdicts are per instance and their safe sets sampled). This is why simulator choice lives
//! in the pipeline: `physics` sits beside `compiler`, not below it.

use crate::error::{Error, Result};
use safespec_compiler::analytic::AnalyticSim;
use safespec_compiler::sim::Simulator;
use safespec_lang::model::{Dynamics, Model};

/// The simulator of a continuous model.
pub fn simulator_for(model: &Model) -> Result<Box<dyn Simulator>> {
    match &model.dynamics {
        Dynamics::Scene(_) => safespec_physics::simulator_for_scene(model).map_err(Error::eval),
        _ => AnalyticSim::new(model).map(|s| Box::new(s) as Box<dyn Simulator>).map_err(Error::eval),
    }
}
