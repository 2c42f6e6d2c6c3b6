//! `safespec verify`: model-check the properties of a spec, or a PRISM model directly.
//!
//! Dispatches on the model kind: discrete specs (and PRISM imports) are built into an
//! explicit MDP and checked exactly; continuous specs take a separate branch.

use super::io;
use safespec::compiler::mdp::{self, BuildOptions, Mdp, Objective, OptDir};
use safespec::exit;
use safespec::lang;
use safespec::lang::model::{Model, ModelKind};
use safespec::verifier::check::{self, PropertyResult};
use safespec::verifier::classes;
use safespec::verifier::graph::Preds;
use safespec::verifier::policy::{self, PolicyReport};
use safespec::verifier::solve::{Interval, SolveOptions};
use serde::Serialize;
use std::time::Instant;

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    /// A table for humans.
    #[default]
    Text,
    /// One JSON object.
    Json,
}

/// Output format of `verify`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum VerifyFormat {
    /// A table for humans.
    #[default]
    Text,
    /// One JSON object.
    Json,
    /// JUnit XML for CI systems (with `--artifact`): one test case per property.
    Junit,
}

/// Arguments of `verify`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec to verify (omit with --prism).
    #[arg(required_unless_present = "prism")]
    pub spec: Option<String>,
    /// Check a PRISM model instead: prints Pmax/Pmin of `F label` (and of `!label U goal`
    /// with --goal) at the initial state.
    #[arg(long, value_name = "MODEL", conflicts_with = "spec", requires = "label")]
    pub prism: Option<String>,
    /// The PRISM label whose states are unsafe (with --prism).
    #[arg(long)]
    pub label: Option<String>,
    /// The PRISM label of goal states (with --prism).
    #[arg(long)]
    pub goal: Option<String>,
    /// PRISM constant values, e.g. `--const N=3,K=2`.
    #[arg(long = "const", value_name = "NAME=VALUE", value_delimiter = ',')]
    pub consts: Vec<String>,
    /// Relative precision of the sound bounds.
    #[arg(long, default_value_t = 1e-6)]
    pub epsilon: f64,
    /// Output format (`junit` needs `--artifact`).
    #[arg(long, value_enum, default_value_t)]
    pub format: VerifyFormat,
    /// Check a compiled artifact (`safespec compile`) against the spec: held-out false
    /// negatives of its safety function, its policy under every plausible parameter, and (discrete
    /// specs) the properties and its shield. A tampered artifact is rejected (exit 2).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["prism", "policy"])]
    pub artifact: Option<String>,
    /// With --artifact: held-out points as CSV (state columns, action columns, then `label`
    /// with `safe` / `unsafe`) instead of a grid labelled by the true-parameter simulator.
    #[arg(long, value_name = "CSV", requires = "artifact")]
    pub heldout: Option<String>,
    /// With --artifact: held-out grid points per state and action axis (default: the
    /// property's `grid`, else 20), labelled by the simulator at the parameters' `true` values.
    #[arg(long, value_name = "N", requires = "artifact", conflicts_with = "heldout")]
    pub heldout_grid: Option<u32>,
    /// With --artifact (continuous specs): actively search for counterexamples — this many
    /// (state, action) points the artifact calls safe, half of them nearest its boundary, judged
    /// by the cautious ensemble over the artifact's plausible box. 0 = no search.
    #[arg(long, value_name = "N", requires = "artifact", default_value_t = 0)]
    pub falsify: usize,
    /// With --prism and --goal: compute only the reach-avoid maximum (the other fields are
    /// printed as null). For benchmarks.
    #[arg(long, requires = "goal")]
    pub reach_avoid_only: bool,
    /// Print build and check times to standard error.
    #[arg(long)]
    pub stats: bool,
    /// Check a policy against the spec's `Pmax(F unsafe) <= b` (else δ) and its `policy safe`
    /// properties (`Pmax(F unsafe) <= δ` under the policy): a JSON table
    /// `[{"state": {...}, "action": "a" | {"a": p, ...}}]`, a CSV table (header: the state
    /// variables, `action`, optionally `probability`), or `shield` for the worst case over
    /// every policy the recommended shield allows. On violation a counterexample (the most
    /// probable path to an unsafe state) is printed and replayed.
    #[arg(long, value_name = "FILE|shield")]
    pub policy: Option<String>,
}

fn fail(msg: &str) -> u8 {
    io::stderr(&format!("error: {msg}\n"));
    exit::INVALID
}

/// Parse and check a spec file; diagnostics are printed.
pub fn load_model(file: &str) -> Result<(String, Model), u8> {
    let src = io::read_text(file).map_err(|m| fail(&m))?;
    let checked = lang::check_source(&src);
    if !checked.diagnostics.is_empty() {
        io::stderr(&safespec::render::render(&checked.diagnostics, file, &src, safespec::render::ErrorFormat::Human, io::stderr_is_tty()));
    }
    match checked.model {
        Some(m) if !checked.has_errors() => Ok((src, m)),
        _ => Err(exit::INVALID),
    }
}

/// Build the explicit MDP, printing a located error on failure.
pub fn build_mdp(file: &str, src: &str, model: &Model) -> Result<Mdp, u8> {
    mdp::build(model, &BuildOptions::default()).map_err(|e| {
        let at = e.span().map_or(String::new(), |sp| {
            let (l, c) = lang::diagnostics::line_col(src, sp.start);
            format!(":{l}:{c}")
        });
        io::stderr(&format!("{file}{at}: error: {e}\n"));
        exit::INVALID
    })
}

#[derive(Serialize)]
struct SpecReport<'a> {
    spec: &'a str,
    states: usize,
    choices: usize,
    transitions: usize,
    deadlocks: usize,
    properties: &'a [PropertyResult],
    holds: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    policy: Option<PolicyReport>,
}

/// Run `verify`.
pub fn run(args: &Args) -> u8 {
    if !(args.epsilon > 0.0 && args.epsilon < 1.0) {
        return fail("--epsilon must be in (0, 1)");
    }
    if args.format == VerifyFormat::Junit && args.artifact.is_none() {
        return fail("`--format junit` reports the properties of an artifact check: add `--artifact FILE`");
    }
    let opts = SolveOptions { epsilon: args.epsilon, ..SolveOptions::default() };
    if let Some(p) = &args.prism {
        return run_prism(args, p, &opts);
    }
    let Some(file) = &args.spec else { return fail("no spec given") };
    let (src, model) = match load_model(file) {
        Ok(x) => x,
        Err(c) => return c,
    };
    if let Some(artifact) = &args.artifact {
        return super::verify_artifact::run(args, artifact, file, &src, &model);
    }
    match model.kind {
        ModelKind::Discrete => run_discrete(args, file, &src, &model, &opts),
        ModelKind::Continuous => {
            fail(&format!("{file}: verify is not yet supported for continuous specs (only discrete models are model-checked)"))
        }
    }
}

fn run_discrete(args: &Args, file: &str, src: &str, model: &Model, opts: &SolveOptions) -> u8 {
    let t0 = Instant::now();
    let m = match build_mdp(file, src, model) {
        Ok(m) => m,
        Err(c) => return c,
    };
    let props = match mdp::lower_properties(model, &m) {
        Ok(p) => p,
        Err(e) => return fail(&format!("{file}: {e}")),
    };
    let build_millis = t0.elapsed().as_secs_f64() * 1e3;
    let mut results = check::check_properties(&m, &props, opts);
    let policy = match &args.policy {
        None => None,
        Some(which) => match check_policy(file, which, model, &m, &props, opts) {
            Ok((r, induced)) => {
                let (unsafe_set, _) = classes::unsafe_and_goal(&m);
                check::check_policy_safe(&mut results, &props, &induced, &unsafe_set, model.delta, opts);
                Some(r)
            }
            Err(c) => return c,
        },
    };
    let policy_bad = policy.as_ref().is_some_and(|r| r.holds != Some(true));
    let violated = results.iter().any(|r| r.holds == Some(false)) || policy.as_ref().is_some_and(|r| r.holds == Some(false));
    let undecided = results.iter().any(|r| r.holds.is_none()) || policy_bad;
    let holds = if violated {
        Some(false)
    } else if undecided {
        None
    } else {
        Some(true)
    };
    let report = SpecReport {
        spec: &model.name,
        states: m.num_states(),
        choices: m.num_choices(),
        transitions: m.num_transitions(),
        deadlocks: m.deadlocks,
        properties: &results,
        holds,
        policy,
    };
    match args.format {
        VerifyFormat::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
        VerifyFormat::Text | VerifyFormat::Junit => io::stdout(&text_report(&report)),
    }
    // Timing goes to stderr with --stats, never into the report: same input, same bytes.
    if args.stats {
        io::stderr(&format!("build: {build_millis:.1} ms\n"));
        for r in &results {
            io::stderr(&format!("property {}: {:.1} ms\n", r.name, r.millis));
        }
    }
    if violated || undecided {
        exit::VIOLATED
    } else {
        exit::OK
    }
}

/// Check `--policy`: a JSON or CSV table, or `shield`. Returns the report and the induced model.
fn check_policy(
    file: &str,
    which: &str,
    model: &Model,
    m: &Mdp,
    props: &[mdp::PropertyIr],
    opts: &SolveOptions,
) -> Result<(PolicyReport, Mdp), u8> {
    let (unsafe_set, goal) = classes::unsafe_and_goal(m);
    let bound = classes::unsafe_bound(props, &unsafe_set).unwrap_or(model.delta);
    if which == "shield" {
        let c = classes::classify(m, &unsafe_set, goal.as_deref(), model.delta, bound, opts);
        let Some(best) = classes::recommended(&c) else {
            return Err(fail(&format!("{file}: no shield meets the bound {bound}; there is no shield policy to check")));
        };
        let (sub, stranded) = m.restrict(&best.allowed);
        return Ok((policy::check_induced(&sub, stranded, &unsafe_set, bound, opts), sub));
    }
    let text = io::read_text(which).map_err(|e| fail(&e))?;
    let (table, _) = policy::parse(&text, m).map_err(|e| fail(&format!("{which}: {e}")))?;
    let (induced, open) = policy::induce(m, &table).map_err(|e| fail(&format!("{which}: {e}")))?;
    Ok((policy::check_induced(&induced, open, &unsafe_set, bound, opts), induced))
}

fn text_report(r: &SpecReport<'_>) -> String {
    let mut out = format!(
        "spec {}: {} states, {} choices, {} transitions{}\n",
        r.spec,
        r.states,
        r.choices,
        r.transitions,
        if r.deadlocks > 0 { format!(" ({} deadlock states given self-loops)", r.deadlocks) } else { String::new() }
    );
    for p in r.properties {
        let verdict = match p.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        };
        let val = match (p.value, p.lower, p.upper) {
            (Some(v), Some(l), Some(u)) => format!("{v:.9} in [{l:.9}, {u:.9}]"),
            (Some(v), Some(l), None) => format!("{v:.9} (>= {l:.9})"),
            _ => p.note.clone().unwrap_or_default(),
        };
        out.push_str(&format!("  {:<24} {:<9} {}  {}\n", p.name, verdict, p.formula, val));
    }
    if let Some(pr) = &r.policy {
        let verdict = match pr.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        };
        let iv = &pr.pmax_unsafe;
        out.push_str(&format!(
            "  {:<24} {:<9} Pmax(F unsafe) <= {} under the policy  {:.9} in [{:.9}, {:.9}] ({} states left open)\n",
            "policy", verdict, pr.bound, iv.value, iv.lower, iv.upper, pr.open_states
        ));
        if let Some(path) = &pr.counterexample {
            out.push_str(&format!(
                "  counterexample (probability {:.9}, replayed {}):\n",
                pr.counterexample_probability.unwrap_or(f64::NAN),
                pr.replayed_probability.map_or("FAILED".to_string(), |p| format!("{p:.9}"))
            ));
            for s in path {
                match &s.action {
                    Some(a) => out.push_str(&format!("    {}  --{a} ({})-->\n", s.state, s.probability)),
                    None => out.push_str(&format!("    {}  (unsafe)\n", s.state)),
                }
            }
        }
    }
    out
}

#[derive(Serialize)]
struct Bounds {
    value: f64,
    lower: f64,
    upper: f64,
}

impl From<Interval> for Bounds {
    fn from(i: Interval) -> Self {
        Bounds { value: i.value, lower: i.lower, upper: i.upper }
    }
}

#[derive(Serialize)]
struct PrismReport {
    states: usize,
    choices: usize,
    transitions: usize,
    pmax: Option<Bounds>,
    pmin: Option<Bounds>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reach_avoid_max: Option<Bounds>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reach_avoid_min: Option<Bounds>,
}

fn run_prism(args: &Args, file: &str, opts: &SolveOptions) -> u8 {
    let t0 = Instant::now();
    let (text, _imported, model) = match super::import::import_file(file, &args.consts, args.label.as_deref(), args.goal.as_deref()) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let m = match build_mdp(file, &text, &model) {
        Ok(m) => m,
        Err(c) => return c,
    };
    let t_build = t0.elapsed().as_secs_f64();
    let unsafe_set = m.label("unsafe").map(<[bool]>::to_vec).unwrap_or_default();
    let preds = Preds::new(&m);
    let solve = |opt: OptDir, obj: &Objective| {
        let t = Instant::now();
        let sol = check::solve_objective(&m, &preds, opt, obj, opts);
        if args.stats {
            io::stderr(&format!(
                "objective {opt:?}: {:.3} s, maybe {} states, {} sweeps, {} exact / {} unknown components\n",
                t.elapsed().as_secs_f64(),
                sol.maybe_states,
                sol.sweeps,
                sol.exact_components,
                sol.unknown_components
            ));
        }
        sol.at_initial(&m)
    };
    let f = Objective::Reach { stay: None, target: unsafe_set.clone(), steps: None };
    let only = args.reach_avoid_only;
    let pmax = (!only).then(|| solve(OptDir::Max, &f));
    let pmin = (!only).then(|| solve(OptDir::Min, &f));
    let (mut ra_max, mut ra_min) = (None, None);
    if let Some(g) = &args.goal {
        let _ = g;
        let goal = m.label("goal").map(<[bool]>::to_vec).unwrap_or_default();
        let stay: Vec<bool> = unsafe_set.iter().map(|u| !u).collect();
        let ra = Objective::Reach { stay: Some(stay), target: goal, steps: None };
        ra_max = Some(solve(OptDir::Max, &ra).into());
        if !only {
            ra_min = Some(solve(OptDir::Min, &ra).into());
        }
    }
    let t_check = t0.elapsed().as_secs_f64() - t_build;
    let report = PrismReport {
        states: m.num_states(),
        choices: m.num_choices(),
        transitions: m.num_transitions(),
        pmax: pmax.map(Into::into),
        pmin: pmin.map(Into::into),
        reach_avoid_max: ra_max,
        reach_avoid_min: ra_min,
    };
    if args.stats {
        io::stderr(&format!("build_seconds {t_build:.3}\ncheck_seconds {t_check:.3}\nmdp_bytes {}\n", m.heap_bytes()));
    }
    match args.format {
        VerifyFormat::Json => io::stdout(&format!("{}\n", serde_json::to_string(&report).unwrap_or_default())),
        VerifyFormat::Text | VerifyFormat::Junit => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
    }
    exit::OK
}
