//! `safespec classes SPEC`: the seed's safety classes per state and the shields, each with its
//! verified worst-case guarantee.

use super::io;
use super::verify::{build_mdp, load_model, Format};
use safespec::compiler::mdp::Mdp;
use safespec::exit;
use safespec::lang::model::ModelKind;
use safespec::verifier::classes::{classify, recommended, unsafe_and_goal, unsafe_bound, Class, Classification, ShieldReport};
use safespec::verifier::solve::SolveOptions;
use serde::Serialize;
use std::collections::BTreeMap;

/// Arguments of `classes`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The (discrete) spec.
    pub spec: String,
    /// Required worst-case `Pmax(F unsafe)` at the initial state for the shields. Default: the
    /// bound of the spec's first `P…(F unsafe) <= b` property, else δ.
    #[arg(long)]
    pub bound: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

#[derive(Serialize)]
struct StateRow {
    state: BTreeMap<String, serde_json::Value>,
    class: Class,
    pmin_unsafe: f64,
    safe_actions: Vec<String>,
    shield_actions: Vec<String>,
}

#[derive(Serialize)]
struct Report<'a> {
    spec: &'a str,
    states: usize,
    delta: f64,
    bound: f64,
    summary: BTreeMap<&'static str, usize>,
    unshielded: &'a ShieldReport,
    shields: &'a [ShieldReport],
    recommended_shield: Option<&'a str>,
    per_state: Vec<StateRow>,
}

fn state_map(m: &Mdp, s: usize) -> BTreeMap<String, serde_json::Value> {
    let vals = m.values(s);
    m.layout
        .vars
        .iter()
        .enumerate()
        .zip(vals)
        .map(|((i, slot), v)| {
            let shown = m.layout.show_value(i, v);
            let j = match slot.kind {
                safespec::compiler::mdp::VarKind::Int => serde_json::json!(v),
                safespec::compiler::mdp::VarKind::Bool => serde_json::json!(v != 0),
                safespec::compiler::mdp::VarKind::Enum(_) => serde_json::json!(shown),
            };
            (slot.name.clone(), j)
        })
        .collect()
}

fn actions(m: &Mdp, s: usize, allowed: impl Fn(usize) -> bool) -> Vec<String> {
    let mut v: Vec<String> = m.choices(s).filter(|&c| allowed(c)).map(|c| m.action_name(c).to_string()).collect();
    v.dedup();
    v
}

/// Run `classes`.
pub fn run(args: &Args) -> u8 {
    let (src, model) = match load_model(&args.spec) {
        Ok(x) => x,
        Err(c) => return c,
    };
    if model.kind != ModelKind::Discrete {
        io::stderr(&format!("error: {}: classes are not yet supported for continuous specs\n", args.spec));
        return exit::INVALID;
    }
    let m = match build_mdp(&args.spec, &src, &model) {
        Ok(m) => m,
        Err(c) => return c,
    };
    let (unsafe_set, goal) = unsafe_and_goal(&m);
    let spec_bound = safespec::compiler::mdp::lower_properties(&model, &m).ok().and_then(|props| unsafe_bound(&props, &unsafe_set));
    let bound = args.bound.or(spec_bound).unwrap_or(model.delta);
    let c: Classification = classify(&m, &unsafe_set, goal.as_deref(), model.delta, bound, &SolveOptions::default());
    let recommended = recommended(&c);
    let mut summary = BTreeMap::new();
    for k in &c.classes {
        *summary
            .entry(match k {
                Class::Unsafe => "unsafe",
                Class::Critical => "critical",
                Class::Safe => "safe",
            })
            .or_insert(0) += 1;
    }
    let per_state: Vec<StateRow> = (0..m.num_states())
        .map(|s| StateRow {
            state: state_map(&m, s),
            class: c.classes.get(s).copied().unwrap_or(Class::Unsafe),
            pmin_unsafe: c.pmin.at(s).value,
            safe_actions: actions(&m, s, |ch| c.one_step_risk.get(ch).copied().unwrap_or(1.0) <= model.delta),
            shield_actions: recommended.map_or_else(Vec::new, |r| actions(&m, s, |ch| r.allowed.get(ch).copied().unwrap_or(false))),
        })
        .collect();
    let report = Report {
        spec: &model.name,
        states: m.num_states(),
        delta: model.delta,
        bound,
        summary,
        unshielded: &c.unshielded,
        shields: &c.shields,
        recommended_shield: recommended.map(|r| r.name.as_str()),
        per_state,
    };
    match args.format {
        Format::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
        Format::Text => io::stdout(&text(&report)),
    }
    exit::OK
}

fn text(r: &Report<'_>) -> String {
    let mut out = format!("spec {}: {} states, delta {}, bound {}\n", r.spec, r.states, r.delta, r.bound);
    for (k, v) in &r.summary {
        out.push_str(&format!("  {k:<9} {v}\n"));
    }
    out.push_str("shield             allowed  blocked  worst Pmax(F unsafe)  best reach-avoid  meets bound\n");
    for s in std::iter::once(r.unshielded).chain(r.shields) {
        let ra = s.best_reach_avoid.map_or("-".to_string(), |i| format!("{:.6}", i.value));
        out.push_str(&format!(
            "  {:<16} {:>7}  {:>7}  {:>20.6}  {:>16}  {}\n",
            s.name, s.allowed_choices, s.blocked_choices, s.worst_pmax_unsafe.value, ra, s.meets_bound
        ));
    }
    if let Some(n) = r.recommended_shield {
        out.push_str(&format!("recommended: {n}\n"));
    }
    out
}
