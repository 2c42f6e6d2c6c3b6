//! Playing the "real" system: the spec's simulator with every parameter at its declared `true`
//! value, to produce observations for pruning experiments and tests.
//!
//! Noise model: each observed next-state variable is the true prediction plus independent noise
//! uniform in `[−σ, σ]` — *bounded*, so with σ ≤ the spec's `observation_noise` the data is
//! always consistent with the true parameters and pruning can never discard them. States are
//! drawn uniformly from their declared domains, actions uniformly from their ranges; a draw the
//! simulator cannot step (an evaluation error) is redrawn. Deterministic for a seed.

use super::{next_column, Observation};
use crate::rng::SplitMix64;
use crate::sim::Simulator;
use safespec_lang::model::{Action, Domain, Model};
use std::fmt::Write as _;
use thiserror::Error;

/// Why observations could not be generated.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum GenerateError {
    /// Parameters without a `true` value: the real system is unknown.
    #[error("parameter(s) {0} have no `true` value, so the real system cannot be played; add `true V` to their declarations")]
    NoTrueValue(String),
    /// The simulator failed on too many draws.
    #[error("the simulator failed on {0} consecutive draws; last error: {1}")]
    Failing(usize, String),
}

/// The parameters' true values.
pub fn true_params(model: &Model) -> Result<Vec<f64>, GenerateError> {
    let missing: Vec<String> = model.params.iter().filter(|p| p.true_value.is_none()).map(|p| format!("`{}`", p.name)).collect();
    if !missing.is_empty() {
        return Err(GenerateError::NoTrueValue(missing.join(", ")));
    }
    Ok(model.params.iter().filter_map(|p| p.true_value).collect())
}

fn draw_state(model: &Model, rng: &mut SplitMix64) -> Vec<f64> {
    model
        .states
        .iter()
        .map(|s| match &s.domain {
            Domain::Real { lo, hi } => lo + (hi - lo) * rng.next_f64(),
            #[expect(clippy::cast_precision_loss, clippy::cast_sign_loss, clippy::cast_possible_wrap, reason = "small ranges")]
            Domain::Int { lo, hi } => (*lo + rng.below((hi - lo) as u64 + 1) as i64) as f64,
            Domain::Bool => f64::from(u8::from(rng.below(2) == 1)),
            #[expect(clippy::cast_precision_loss, reason = "small counts")]
            Domain::Enum(e) => rng.below(model.enums.get(*e).map_or(1, |t| t.variants.len()) as u64) as f64,
        })
        .collect()
}

/// `count` observations of the real system with noise bound `sigma`.
pub fn generate(sim: &dyn Simulator, model: &Model, count: usize, seed: u64, sigma: f64) -> Result<Vec<Observation>, GenerateError> {
    let truth = true_params(model)?;
    let mut rng = SplitMix64::new(seed, 0x0B5E);
    let mut out = Vec::with_capacity(count);
    let mut failures = 0usize;
    while out.len() < count {
        let state = draw_state(model, &mut rng);
        let action: Vec<f64> = model
            .actions
            .iter()
            .map(|a| match a {
                Action::Var { lo, hi, .. } => lo + (hi - lo) * rng.next_f64(),
                Action::Label { .. } => 0.0,
            })
            .collect();
        match sim.step(&state, &action, &truth) {
            Ok(o) => {
                failures = 0;
                let next = o.next.iter().map(|v| v + sigma * (2.0 * rng.next_f64() - 1.0)).collect();
                out.push(Observation { state, action, next, line: out.len() + 2 });
            }
            Err(e) => {
                failures += 1;
                if failures >= 1000 {
                    return Err(GenerateError::Failing(failures, e.to_string()));
                }
            }
        }
    }
    Ok(out)
}

/// Render observations as CSV: header `state…,action…,state_next…`, one transition a row.
/// Numbers use the shortest representation that reads back exactly.
pub fn to_csv(sim: &dyn Simulator, obs: &[Observation]) -> String {
    let mut header: Vec<String> = sim.state_names().to_vec();
    header.extend(sim.action_names().iter().cloned());
    header.extend(sim.state_names().iter().map(|s| next_column(s)));
    let mut s = header.join(",");
    s.push('\n');
    for o in obs {
        let row: Vec<String> = o.state.iter().chain(&o.action).chain(&o.next).map(|v| format!("{v:?}")).collect();
        let _ = writeln!(s, "{}", row.join(","));
    }
    s
}
