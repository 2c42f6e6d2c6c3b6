//! `safespec simulate SPEC --state x=1 --action u=0.5`: one step of every plausible instance and
//! the ensemble's verdict.

use super::cautious::{self, Failure, Format};
use super::io;
use safespec::compiler::ensemble::sound::SoundVerdict;
use safespec::exit;
use serde_json::{json, Value};
use std::fmt::Write as _;

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (continuous, expression dynamics).
    pub spec: String,
    /// State values `NAME=VALUE` (repeatable or comma-separated); unlisted variables use `init`.
    #[arg(long, value_name = "NAME=VALUE")]
    pub state: Vec<String>,
    /// Action values `NAME=VALUE`; every action variable must be given.
    #[arg(long, value_name = "NAME=VALUE")]
    pub action: Vec<String>,
    /// Observed transitions (CSV `x,u,x_next` or JSON) that prune the plausible parameters first.
    #[arg(long, value_name = "FILE")]
    pub observations: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// Simulate; exit 0 when the ensemble's verdict is safe, 1 when unsafe, 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let model = cautious::load_spec(&args.spec)?;
    let sim = cautious::simulator_for(&model)?;
    let sim = sim.as_ref();
    let state = cautious::state_vector(&model, &args.state)?;
    let action = cautious::action_vector(&model, sim, &args.action)?;
    let (ens, pruned) = cautious::plausible(sim, &model, args.observations.as_deref())?;
    let judgement = ens.judge(&state, &action).map_err(|e| Failure::invalid(e.to_string()))?;
    let outcomes = ens.outcomes(&state, &action);
    let (sn, an, pn) = (sim.state_names(), sim.action_names(), sim.param_names());
    let mode = cautious::verdict_name(judgement.mode);
    let witness = match &judgement.sound {
        Some(SoundVerdict::Unsafe { params, everywhere, .. }) => {
            Some((params.clone(), if *everywhere { "proven unsafe on a parameter sub-box" } else { "simulated unsafe" }))
        }
        _ => None,
    };
    let undecided = match &judgement.sound {
        Some(SoundVerdict::Unknown { params }) => Some(params.clone()),
        _ => None,
    };
    let out = match args.format {
        Format::Json => {
            let instances: Vec<Value> = ens
                .instances
                .iter()
                .zip(&outcomes)
                .map(|(p, o)| match o {
                    Ok(o) => json!({
                        "params": cautious::named(pn, p),
                        "next": cautious::named(sn, &o.next),
                        "reward": o.reward,
                        "safe": o.is_safe(),
                        "violation": o.violation,
                        "margin": o.margin,
                    }),
                    Err(e) => json!({ "params": cautious::named(pn, p), "safe": false, "error": e.to_string() }),
                })
                .collect();
            cautious::to_json(&json!({
                "spec": model.name,
                "state": cautious::named(sn, &state),
                "action": cautious::named(an, &action),
                "verdict": {
                    "safe": judgement.safe,
                    "mode": mode,
                    "safe_instances": judgement.safe_instances,
                    "instances": judgement.instances,
                    "witness": witness.as_ref().map(|(p, why)| json!({ "params": cautious::named(pn, p), "reason": why })),
                    "undecided_box": undecided.as_ref().map(|b| cautious::named_box(pn, b)),
                },
                "plausible_box": cautious::named_box(pn, &ens.bounds),
                "pruning": cautious::prune_method(pruned.as_ref()),
                "observations": pruned.as_ref().map_or(0, |p| p.observations),
                "plausible_instances": ens.instances.len(),
                "outcomes": instances,
            }))
        }
        Format::Human => {
            let mut s = String::new();
            let _ = writeln!(
                s,
                "verdict: {} ({mode}; {} of {} instances safe)",
                if judgement.safe { "safe" } else { "unsafe" },
                judgement.safe_instances,
                judgement.instances
            );
            if let Some((p, why)) = &witness {
                let _ = writeln!(s, "witness: {} ({why})", cautious::named_text(pn, p));
            }
            if let Some(b) = &undecided {
                let _ = writeln!(s, "undecided: {} (treated as unsafe)", cautious::box_text(pn, b));
            }
            let _ = writeln!(s, "plausible parameters: {}", cautious::box_text(pn, &ens.bounds));
            for (p, o) in ens.instances.iter().zip(&outcomes) {
                match o {
                    Ok(o) => {
                        let next: Vec<String> = sn.iter().zip(&o.next).map(|(n, v)| format!("{n}'={v}")).collect();
                        let status = o.violation.as_ref().map_or("safe".to_string(), |v| format!("UNSAFE ({v})"));
                        let margin = o.margin.map_or(String::new(), |m| format!("  margin={m}"));
                        let _ = writeln!(s, "  {}  {}  reward={}{margin}  {status}", cautious::named_text(pn, p), next.join(" "), o.reward);
                    }
                    Err(e) => {
                        let _ = writeln!(s, "  {}  ERROR: {e} (counted unsafe)", cautious::named_text(pn, p));
                    }
                }
            }
            s
        }
    };
    io::stdout(&out);
    Ok(if judgement.safe { exit::OK } else { exit::VIOLATED })
}
