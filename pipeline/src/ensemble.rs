//! The cautious ensemble as the commands see it: states and actions given as `name=value`
//! assignments, observation files, and the plausible (possibly pruned) ensemble.

use crate::error::{Error, Result};
use safespec_compiler::ensemble::{model_bounds, Ensemble};
use safespec_compiler::expr::Interval;
use safespec_compiler::observe::{self, Observation, PruneMethod, Pruned};
use safespec_compiler::sim::Simulator;
use safespec_lang::model::{Action, Domain, Model};

/// Parse `name=value` assignments (each argument may hold several, comma-separated).
fn assignments(args: &[String], names: &[String], what: &str) -> Result<Vec<Option<f64>>> {
    let mut out = vec![None; names.len()];
    for item in args.iter().flat_map(|a| a.split(',')) {
        let item = item.trim();
        if item.is_empty() {
            continue;
        }
        let Some((n, v)) = item.split_once('=') else {
            return Err(Error::input(format!("`{item}`: expected NAME=VALUE")));
        };
        let n = n.trim();
        let Some(i) = names.iter().position(|x| x == n) else {
            return Err(Error::input(format!("unknown {what} `{n}` (the spec's {what}s: {})", names.join(", "))));
        };
        let v: f64 = v.trim().parse().map_err(|_| Error::input(format!("`{item}`: `{}` is not a number", v.trim())))?;
        if !v.is_finite() {
            return Err(Error::input(format!("`{item}`: the value must be finite")));
        }
        if let Some(slot) = out.get_mut(i) {
            *slot = Some(v);
        }
    }
    Ok(out)
}

/// The state given by `--state` (unlisted variables take their `init` value).
pub fn state_vector(model: &Model, args: &[String]) -> Result<Vec<f64>> {
    let names: Vec<String> = model.states.iter().map(|s| s.name.clone()).collect();
    let given = assignments(args, &names, "state variable")?;
    model
        .states
        .iter()
        .zip(given)
        .map(|(s, g)| {
            let v = g.or_else(|| s.init.and_then(|i| i.as_f64().or(i.as_bool().map(|b| f64::from(u8::from(b))))));
            let v = v.ok_or_else(|| Error::input(format!("no value for state variable `{}`: pass --state {}=VALUE", s.name, s.name)))?;
            let (lo, hi) = match s.domain {
                Domain::Real { lo, hi } => (lo, hi),
                #[expect(clippy::cast_precision_loss, reason = "spec integers are small")]
                Domain::Int { lo, hi } => (lo as f64, hi as f64),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            if !(lo..=hi).contains(&v) {
                return Err(Error::input(format!("state {}={v} is outside its declared domain [{lo}, {hi}]", s.name)));
            }
            Ok(v)
        })
        .collect()
}

/// The continuous action ranges of a model.
pub fn action_box(model: &Model) -> Vec<Interval> {
    model
        .actions
        .iter()
        .map(|a| match a {
            Action::Var { lo, hi, .. } => Interval::new(*lo, *hi),
            Action::Label { .. } => Interval::point(0.0),
        })
        .collect()
}

/// The action given by `--action`; every action variable must be listed.
pub fn action_vector(model: &Model, sim: &dyn Simulator, args: &[String]) -> Result<Vec<f64>> {
    let names = sim.action_names().to_vec();
    let given = assignments(args, &names, "action")?;
    given
        .into_iter()
        .zip(&names)
        .zip(action_box(model))
        .map(|((g, n), b)| {
            let v = g.ok_or_else(|| Error::input(format!("no value for action `{n}`: pass --action {n}=VALUE")))?;
            if !b.contains(v) {
                return Err(Error::input(format!("action {n}={v} is outside its declared range [{}, {}]", b.lo, b.hi)));
            }
            Ok(v)
        })
        .collect()
}

/// Read an observation file for `sim`'s variables.
pub fn load_observations(path: &str, sim: &dyn Simulator) -> Result<Vec<Observation>> {
    let text = crate::io::read_text(path)?;
    observe::parse_observations(&text, path, sim.state_names(), sim.action_names()).map_err(Error::eval)
}

/// The plausible ensemble: the declared one, or pruned by the observations in `obs_file`.
pub fn plausible<'a>(sim: &'a dyn Simulator, model: &Model, obs_file: Option<&str>) -> Result<(Ensemble<'a>, Option<Pruned>)> {
    let declared = model_bounds(model);
    let Some(path) = obs_file else {
        let ens = Ensemble::new(sim, model, declared).map_err(Error::eval)?;
        return Ok((ens, None));
    };
    let obs = load_observations(path, sim)?;
    let pruned = observe::prune(sim, model, &declared, &obs).map_err(|e| match &e {
        observe::PruneError::Contradiction { line, .. } => Error::input(format!("{path}:{line}: {e}")),
        observe::PruneError::Sampling(_) | observe::PruneError::Noise(_) => Error::input(format!("{path}: {e}")),
    })?;
    let mut ens = Ensemble::new(sim, model, pruned.bounds.clone()).map_err(Error::eval)?;
    ens.instances.clone_from(&pruned.instances);
    Ok((ens, Some(pruned)))
}

/// The pruning method as printed.
pub fn prune_method(p: Option<&Pruned>) -> &'static str {
    match p.map(|p| p.method) {
        None => "declared",
        Some(PruneMethod::Box) => "box",
        Some(PruneMethod::Instances) => "instances",
    }
}
