//! `safespec safe-actions SPEC --state x=1`: the actions the ensemble judges safe in a state —
//! proven intervals for one continuous action, judged grid points for several — and the
//! largest / nearest safe action.

use super::cautious::{self, Failure, Format};
use super::io;
use safespec::compiler::ensemble::actions::{safe_actions, ActionSettings, Method};
use safespec::exit;
use serde_json::json;
use std::fmt::Write as _;

/// Arguments of `safe-actions`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous, expression dynamics).
    pub spec: String,
    /// State values `NAME=VALUE` (repeatable or comma-separated); unlisted variables use `init`.
    #[arg(long, value_name = "NAME=VALUE")]
    pub state: Vec<String>,
    /// Observed transitions (CSV `x,u,x_next` or JSON) that prune the plausible parameters first.
    #[arg(long, value_name = "FILE")]
    pub observations: Option<String>,
    /// Also report the safe action nearest to this one (`NAME=VALUE`, every action variable).
    #[arg(long, value_name = "NAME=VALUE")]
    pub near: Vec<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// Compute the safe action set; exit 0 when some action is safe, 1 when none is, 2 on invalid
/// input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let model = cautious::load_spec(&args.spec)?;
    let sim = cautious::simulator_for(&model)?;
    let sim = sim.as_ref();
    let state = cautious::state_vector(&model, &args.state)?;
    let near = if args.near.is_empty() { None } else { Some(cautious::action_vector(&model, sim, &args.near)?) };
    let (ens, pruned) = cautious::plausible(sim, &model, args.observations.as_deref())?;
    let set = safe_actions(&ens, &state, &cautious::action_box(&model), ActionSettings::default())
        .map_err(|e| Failure::invalid(e.to_string()))?;
    let (sn, an, pn) = (sim.state_names(), sim.action_names(), sim.param_names());
    let mode = cautious::verdict_name(set.verdict);
    let method = match set.method {
        Method::Intervals => "intervals",
        Method::Sampled => "sampled",
    };
    let nearest = near.as_ref().and_then(|t| set.nearest(t));
    let out = match args.format {
        Format::Json => cautious::to_json(&json!({
            "spec": model.name,
            "state": cautious::named(sn, &state),
            "actions": an,
            "verdict_mode": mode,
            "method": method,
            "proven_for": match (set.method, set.over_box) {
                (Method::Intervals, true) => "every parameter in the plausible box",
                (Method::Intervals, false) => "each instance separately (fraction verdict)",
                (Method::Sampled, _) => "the sampled actions only",
            },
            "plausible_instances": ens.instances.len(),
            "plausible_box": cautious::named_box(pn, &ens.bounds),
            "pruning": cautious::prune_method(pruned.as_ref()),
            "observations": pruned.as_ref().map_or(0, |p| p.observations),
            "safe_intervals": set.intervals.as_ref().map(|iv| iv.iter().map(|i| [i.lo, i.hi]).collect::<Vec<_>>()),
            "safe_samples": if set.intervals.is_some() { None } else { Some(&set.samples) },
            "max_safe_action": set.max_safe(),
            "nearest_safe_action": nearest.as_ref().map(|a| cautious::named(an, a)),
        })),
        Format::Human => {
            let mut s = String::new();
            let _ = writeln!(s, "state: {}", cautious::named_text(sn, &state));
            let _ = writeln!(
                s,
                "plausible parameters: {} ({} instances, verdict {mode})",
                cautious::box_text(pn, &ens.bounds),
                ens.instances.len()
            );
            match &set.intervals {
                Some(iv) if iv.is_empty() => {
                    let _ = writeln!(s, "safe {}: none", an.join(","));
                }
                Some(iv) => {
                    let parts: Vec<String> = iv.iter().map(|i| format!("[{}, {}]", i.lo, i.hi)).collect();
                    let over = if set.over_box { "every plausible parameter" } else { "each instance" };
                    let _ = writeln!(s, "safe {}: {} (proven for {over})", an.join(","), parts.join(" ∪ "));
                }
                None => {
                    let _ = writeln!(
                        s,
                        "safe {}: {} grid points judged safe (sampled, not proven between points)",
                        an.join(","),
                        set.samples.len()
                    );
                }
            }
            if let Some(m) = set.max_safe() {
                let _ = writeln!(s, "max safe action: {m}");
            }
            if let Some(a) = &nearest {
                let _ = writeln!(s, "nearest safe action: {}", cautious::named_text(an, a));
            }
            s
        }
    };
    io::stdout(&out);
    Ok(if set.is_empty() { exit::VIOLATED } else { exit::OK })
}
