//! What the cautious-simulator subcommands (`simulate`, `safe-actions`, `prune`,
//! `sample-observations`) share: loading a continuous spec, building its simulator in one
//! place, parsing `name=value` assignments, and building the (possibly pruned) ensemble.

use super::io;
use safespec::compiler::analytic::AnalyticSim;
use safespec::compiler::ensemble::{model_bounds, Ensemble};
use safespec::compiler::expr::Interval;
use safespec::compiler::observe::{self, Observation, PruneMethod, Pruned};
use safespec::compiler::sim::Simulator;
use safespec::exit;
use safespec::lang::model::{Action, Domain, Dynamics, Model, Verdict};
use safespec::render::{self, ErrorFormat};
use serde_json::{json, Map, Value};

/// Output format of the data written to stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    /// Readable text.
    #[default]
    Human,
    /// One JSON document.
    Json,
}

/// A failure that ends the command: the message for stderr and the exit code.
pub struct Failure {
    /// Printed as `error: MESSAGE`.
    pub message: String,
    /// Exit code.
    pub code: u8,
}

impl Failure {
    /// An invalid-input failure (exit 2).
    pub fn invalid(message: impl Into<String>) -> Self {
        Failure { message: message.into(), code: exit::INVALID }
    }

    /// The exit code of a command's outcome, reporting a failure on stderr.
    pub fn exit_code(outcome: Result<u8, Failure>) -> u8 {
        outcome.unwrap_or_else(Failure::report)
    }

    /// Print and return the exit code.
    pub fn report(self) -> u8 {
        if !self.message.is_empty() {
            io::stderr(&format!("error: {}\n", self.message));
        }
        self.code
    }
}

/// Read and check a spec; diagnostics go to stderr. Only continuous specs are accepted.
pub fn load_spec(file: &str) -> Result<Model, Failure> {
    let src = io::read_text(file).map_err(|m| {
        io::stderr(&render::file_error(file, &m, ErrorFormat::Human));
        Failure { message: String::new(), code: exit::INVALID }
    })?;
    let checked = safespec::lang::check_source(&src);
    if !checked.diagnostics.is_empty() {
        io::stderr(&render::render(&checked.diagnostics, file, &src, ErrorFormat::Human, io::stderr_is_tty()));
    }
    let model = checked.model.ok_or(Failure { message: String::new(), code: exit::INVALID })?;
    if matches!(model.dynamics, Dynamics::None) {
        return Err(Failure::invalid(format!("`{file}` is a discrete spec; this command needs continuous `dynamics` or `simulate`")));
    }
    Ok(model)
}

/// The one place where a model's simulator is built: expression dynamics compile to an
/// [`AnalyticSim`]; physics scenes come from `safespec-physics` (no interval view, so their
/// verdicts are per instance and their safe sets sampled).
pub fn simulator_for(model: &Model) -> Result<Box<dyn Simulator>, Failure> {
    match &model.dynamics {
        Dynamics::Scene(_) => safespec_physics::simulator_for_scene(model).map_err(|e| Failure::invalid(e.to_string())),
        _ => AnalyticSim::new(model).map(|s| Box::new(s) as Box<dyn Simulator>).map_err(|e| Failure::invalid(e.to_string())),
    }
}

/// Parse `name=value` assignments (each argument may hold several, comma-separated).
fn assignments(args: &[String], names: &[String], what: &str) -> Result<Vec<Option<f64>>, Failure> {
    let mut out = vec![None; names.len()];
    for item in args.iter().flat_map(|a| a.split(',')) {
        let item = item.trim();
        if item.is_empty() {
            continue;
        }
        let Some((n, v)) = item.split_once('=') else {
            return Err(Failure::invalid(format!("`{item}`: expected NAME=VALUE")));
        };
        let n = n.trim();
        let Some(i) = names.iter().position(|x| x == n) else {
            return Err(Failure::invalid(format!("unknown {what} `{n}` (the spec's {what}s: {})", names.join(", "))));
        };
        let v: f64 = v.trim().parse().map_err(|_| Failure::invalid(format!("`{item}`: `{}` is not a number", v.trim())))?;
        if !v.is_finite() {
            return Err(Failure::invalid(format!("`{item}`: the value must be finite")));
        }
        if let Some(slot) = out.get_mut(i) {
            *slot = Some(v);
        }
    }
    Ok(out)
}

/// The state given by `--state` (unlisted variables take their `init` value).
pub fn state_vector(model: &Model, args: &[String]) -> Result<Vec<f64>, Failure> {
    let names: Vec<String> = model.states.iter().map(|s| s.name.clone()).collect();
    let given = assignments(args, &names, "state variable")?;
    model
        .states
        .iter()
        .zip(given)
        .map(|(s, g)| {
            let v = g.or_else(|| s.init.and_then(|i| i.as_f64().or(i.as_bool().map(|b| f64::from(u8::from(b))))));
            let v =
                v.ok_or_else(|| Failure::invalid(format!("no value for state variable `{}`: pass --state {}=VALUE", s.name, s.name)))?;
            let (lo, hi) = match s.domain {
                Domain::Real { lo, hi } => (lo, hi),
                #[expect(clippy::cast_precision_loss, reason = "spec integers are small")]
                Domain::Int { lo, hi } => (lo as f64, hi as f64),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            if !(lo..=hi).contains(&v) {
                return Err(Failure::invalid(format!("state {}={v} is outside its declared domain [{lo}, {hi}]", s.name)));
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
pub fn action_vector(model: &Model, sim: &dyn Simulator, args: &[String]) -> Result<Vec<f64>, Failure> {
    let names = sim.action_names().to_vec();
    let given = assignments(args, &names, "action")?;
    given
        .into_iter()
        .zip(&names)
        .zip(action_box(model))
        .map(|((g, n), b)| {
            let v = g.ok_or_else(|| Failure::invalid(format!("no value for action `{n}`: pass --action {n}=VALUE")))?;
            if !b.contains(v) {
                return Err(Failure::invalid(format!("action {n}={v} is outside its declared range [{}, {}]", b.lo, b.hi)));
            }
            Ok(v)
        })
        .collect()
}

/// Read an observation file for `sim`'s variables.
pub fn load_observations(path: &str, sim: &dyn Simulator) -> Result<Vec<Observation>, Failure> {
    let text = io::read_text(path).map_err(Failure::invalid)?;
    observe::parse_observations(&text, path, sim.state_names(), sim.action_names()).map_err(|e| Failure::invalid(e.to_string()))
}

/// The plausible ensemble: the declared one, or pruned by the observations in `obs_file`.
pub fn plausible<'a>(sim: &'a dyn Simulator, model: &Model, obs_file: Option<&str>) -> Result<(Ensemble<'a>, Option<Pruned>), Failure> {
    let declared = model_bounds(model);
    let Some(path) = obs_file else {
        let ens = Ensemble::new(sim, model, declared).map_err(|e| Failure::invalid(e.to_string()))?;
        return Ok((ens, None));
    };
    let obs = load_observations(path, sim)?;
    let pruned = observe::prune(sim, model, &declared, &obs).map_err(|e| match &e {
        observe::PruneError::Contradiction { line, .. } => Failure::invalid(format!("{path}:{line}: {e}")),
        observe::PruneError::Sampling(_) | observe::PruneError::Noise(_) => Failure::invalid(format!("{path}: {e}")),
    })?;
    let mut ens = Ensemble::new(sim, model, pruned.bounds.clone()).map_err(|e| Failure::invalid(e.to_string()))?;
    ens.instances.clone_from(&pruned.instances);
    Ok((ens, Some(pruned)))
}

/// The verdict rule as printed: `all`, `fraction >= S`, `sound`.
pub fn verdict_name(v: Verdict) -> String {
    match v {
        Verdict::All => "all".into(),
        Verdict::Fraction(s) => format!("fraction >= {s}"),
        Verdict::Sound => "sound".into(),
    }
}

/// `{name: value}` for parallel name and value lists.
pub fn named(names: &[String], values: &[f64]) -> Value {
    let mut m = Map::new();
    for (n, v) in names.iter().zip(values) {
        m.insert(n.clone(), json!(v));
    }
    Value::Object(m)
}

/// `{name: [lo, hi]}` for a box.
pub fn named_box(names: &[String], b: &[Interval]) -> Value {
    let mut m = Map::new();
    for (n, i) in names.iter().zip(b) {
        m.insert(n.clone(), json!([i.lo, i.hi]));
    }
    Value::Object(m)
}

/// `name=value, …` for humans.
pub fn named_text(names: &[String], values: &[f64]) -> String {
    names.iter().zip(values).map(|(n, v)| format!("{n}={v}")).collect::<Vec<_>>().join(", ")
}

/// `name in [lo, hi], …` for humans.
pub fn box_text(names: &[String], b: &[Interval]) -> String {
    if names.is_empty() {
        return "(no parameters)".into();
    }
    names.iter().zip(b).map(|(n, i)| format!("{n} in [{}, {}]", i.lo, i.hi)).collect::<Vec<_>>().join(", ")
}

/// The pruning method as printed.
pub fn prune_method(p: Option<&Pruned>) -> &'static str {
    match p.map(|p| p.method) {
        None => "declared",
        Some(PruneMethod::Box) => "box",
        Some(PruneMethod::Instances) => "instances",
    }
}

/// The model's state, action and parameter names, in model order.
pub fn var_names(model: &Model) -> (Vec<String>, Vec<String>, Vec<String>) {
    (
        model.states.iter().map(|s| s.name.clone()).collect(),
        model.actions.iter().map(|a| a.name().to_string()).collect(),
        model.params.iter().map(|p| p.name.clone()).collect(),
    )
}

/// Serialise `v` as pretty JSON plus a newline.
pub fn to_json(v: &Value) -> String {
    let mut s = serde_json::to_string_pretty(v).unwrap_or_default();
    s.push('\n');
    s
}
