//! `safespec pareto SPEC`: what is achievable between reaching the goal and risking unsafe
//! states. With `--bound B` (or, without it, the bound of the spec's `shield { bound: B }`
//! block), the one constrained-optimal policy for "maximise reach subject to
//! `P(F unsafe) ≤ B`", the report naming where B came from; with `--points N`, or when
//! neither gives a bound, the two-objective front `P(¬unsafe U goal)` against `P(F unsafe)`
//! (text, JSON or SVG). Every point is solved exactly by the occupancy LP and re-checked on
//! the chain its policy induces with the sound checker (in rational arithmetic when the
//! policy attains the bound); only re-checked figures are called feasible.

use super::cautious::{self, Failure};
use super::io;
use safespec::exit;
use safespec_pipeline::constrained::{self, ConstrainedReport, Objectives, ParetoReport};
use safespec_pipeline::shield::BoundSource;
use safespec_pipeline::text::{number, numbers, Round};
use safespec_verifier::solve::Quantity;
use std::fmt::Write;

/// What `pareto` writes on stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ParetoFormat {
    /// Readable text.
    Text,
    /// One JSON document.
    Json,
    /// An SVG picture of the front (not with `--bound`; the shield block's bound is not used).
    Svg,
}

/// Arguments of `pareto`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The (discrete) spec.
    pub spec: String,
    /// The two objectives as `GOAL,UNSAFE`: the label whose reach (before UNSAFE) is
    /// maximised and the label whose probability `P(F UNSAFE)` is bounded. `goal` and `unsafe`
    /// stand for all of the spec's goal and unsafe predicates; any declared predicate or label
    /// name works.
    #[arg(long, value_name = "GOAL,UNSAFE", value_delimiter = ',', default_values_t = ["goal".to_string(), "unsafe".to_string()])]
    pub objectives: Vec<String>,
    /// Draw the front with N points, spread evenly from the smallest achievable `P(F unsafe)`
    /// to that of the unconstrained optimum [default: 11, used when neither --bound nor the
    /// spec's shield block gives a bound].
    #[arg(long, value_name = "N", conflicts_with = "bound")]
    pub points: Option<usize>,
    /// Answer one question instead of sweeping: the best policy with `P(F unsafe) <= B`
    /// (exit 0 when a re-checked policy meets it, 1 when none does). Without it, the bound of
    /// the spec's `shield { bound: B }` block is used (unless --points asks for the front).
    #[arg(long, value_name = "B")]
    pub bound: Option<f64>,
    /// With a bound: also require the re-checked reach probability's lower bound to be at
    /// least R (exit 1 otherwise).
    #[arg(long, value_name = "R", conflicts_with = "points")]
    pub min_reach: Option<f64>,
    /// With a bound: write the policy (JSON, the format `verify --policy` reads) to FILE.
    #[arg(long, value_name = "FILE", conflicts_with = "points")]
    pub policy_out: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value = "text")]
    pub format: ParetoFormat,
}

/// Run `pareto`.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let [goal, unsafe_label] = args.objectives.as_slice() else {
        return Err(Failure::invalid("--objectives takes two labels: GOAL,UNSAFE"));
    };
    for (flag, v) in [("--bound", args.bound), ("--min-reach", args.min_reach)] {
        if let Some(b) = v.filter(|b| !(0.0..=1.0).contains(b)) {
            return Err(Failure::invalid(format!("{flag} {b}: a probability must be a number in [0, 1]")));
        }
    }
    let spec = cautious::load(&args.spec)?;
    let objectives = Objectives { goal: goal.clone(), unsafe_label: unsafe_label.clone(), ..Objectives::default() };
    let block = spec.model.shield.as_ref().and_then(|s| s.bound).filter(|_| args.points.is_none() && args.format != ParetoFormat::Svg);
    let question = match (args.bound, block) {
        (Some(b), _) => Some((b, BoundSource::Flag)),
        (None, Some(b)) => Some((b, BoundSource::ShieldBlock)),
        (None, None) => None,
    };
    if question.is_none() && (args.min_reach.is_some() || args.policy_out.is_some()) {
        return Err(Failure::invalid(
            "--min-reach and --policy-out answer one question: give --bound B (the spec has no shield block bound)",
        ));
    }
    match question {
        Some((bound, source)) => {
            if args.format == ParetoFormat::Svg {
                return Err(Failure::invalid("--format svg draws the front: drop --bound"));
            }
            let report = constrained::constrained(&spec, &objectives, bound, source.as_str())?;
            if let Some(path) = &args.policy_out {
                if report.feasible {
                    let text = format!("{}\n", serde_json::to_string_pretty(&report.policy).unwrap_or_default());
                    let out = std::path::Path::new(path);
                    safespec_pipeline::io::refuse_overwrite(&[("--policy-out", out)], &[("the spec", args.spec.as_str())])?;
                    safespec_pipeline::io::write_atomic(out, text.as_bytes())?;
                }
            }
            let yes = report.feasible && args.min_reach.is_none_or(|r| report.chosen.as_ref().is_some_and(|a| a.recheck.reach.lower >= r));
            match args.format {
                ParetoFormat::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
                _ => io::stdout(&text_point(&report, args.min_reach, yes)),
            }
            Ok(if yes { exit::OK } else { exit::VIOLATED })
        }
        None => {
            let report = constrained::pareto(&spec, &objectives, args.points.unwrap_or(11))?;
            match args.format {
                ParetoFormat::Json => io::stdout(&format!("{}\n", serde_json::to_string_pretty(&report).unwrap_or_default())),
                ParetoFormat::Svg => io::stdout(&constrained::svg(&report)),
                ParetoFormat::Text => io::stdout(&text_front(&report)),
            }
            Ok(exit::OK)
        }
    }
}

fn interval(q: &Quantity) -> String {
    let bounds = [(q.lower, Round::Down), (q.upper, Round::Up)];
    match q.value {
        Some(v) => match numbers(&[(v, Round::Nearest), bounds[0], bounds[1]], &[]).as_slice() {
            [v, lo, hi] => format!("{v} [{lo}, {hi}]"),
            _ => String::new(),
        },
        None => match numbers(&bounds, &[]).as_slice() {
            [lo, hi] => format!("unknown [{lo}, {hi}]"),
            _ => String::new(),
        },
    }
}

/// A bound rounded outwards (`Round::Down` for a lower bound, `Round::Up` for an upper one).
fn bound(x: f64, r: Round) -> String {
    numbers(&[(x, r)], &[]).concat()
}

fn text_point(r: &ConstrainedReport, min_reach: Option<f64>, yes: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: maximise P(!{} U {}) subject to P(F {}) <= {} (bound from {}); {} states, {} choices",
        r.spec, r.unsafe_label, r.goal, r.unsafe_label, r.bound, r.bound_source, r.states, r.choices
    );
    if let Some(m) = r.infeasible_minimum {
        let _ = writeln!(s, "no: no policy keeps P(F {}) <= {}; the smallest achievable is {}", r.unsafe_label, r.bound, number(m));
        return s;
    }
    if let Some(a) = &r.chosen {
        let _ = writeln!(
            s,
            "LP optimum: reach {}, unsafe {} (bound used {}; {} randomised states{})",
            number(a.lp.reach),
            number(a.lp.unsafe_probability),
            number(a.lp.lp_bound.unwrap_or(r.bound)),
            a.lp.randomised_states,
            if a.lp.attains { "" } else { "; the LP stays in places a stationary policy only approximates" }
        );
        let how = if a.recheck.exact {
            "exact, in rational arithmetic: the float bounds straddled the bound the policy attains"
        } else {
            "sound bounds"
        };
        let _ = writeln!(s, "re-checked on the induced chain ({how}):");
        let _ = writeln!(s, "  P(!{} U {}) = {}", r.unsafe_label, r.goal, interval(&a.recheck.reach));
        let _ = writeln!(s, "  Pmax(F {}) = {}", r.unsafe_label, interval(&a.recheck.unsafe_probability));
        if r.ambiguous_states > 0 {
            let _ = writeln!(
                s,
                "note: in {} states an action the policy takes names several commands; the re-check follows the LP's commands, the written policy names actions only (`verify --policy` takes the worst case over them)",
                r.ambiguous_states
            );
        }
    }
    let verdict = if yes {
        "yes"
    } else if r.feasible {
        "no (the reach requirement is not met)"
    } else {
        "no (no extracted policy passes the sound re-check)"
    };
    match min_reach {
        Some(m) => {
            let _ = writeln!(s, "{verdict}: P(F {}) <= {} with reach >= {m}", r.unsafe_label, r.bound);
        }
        None => {
            let _ = writeln!(s, "{verdict}: P(F {}) <= {}", r.unsafe_label, r.bound);
        }
    }
    s
}

fn text_front(r: &ParetoReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: P(!{u} U {g}) against P(F {u}); {} states; achievable P(F {u}) from {}, unconstrained optimum at {}",
        r.spec,
        r.states,
        number(r.min_unsafe),
        number(r.max_useful_bound),
        u = r.unsafe_label,
        g = r.goal
    );
    let _ = writeln!(
        s,
        "{:>10}  {:>10}  {:>22}  {:>22}  {:>4}",
        "bound", "LP reach", "re-checked reach (lo)", "re-checked unsafe (hi)", "rand"
    );
    for p in &r.points {
        match (&p.reach, &p.unsafe_probability) {
            (Some(reach), Some(u)) => {
                let _ = writeln!(
                    s,
                    "{:>10}  {:>10}  {:>22}  {:>22}  {:>4}",
                    number(p.bound),
                    p.lp_reach.map_or("-".into(), number),
                    bound(reach.lower, Round::Down),
                    bound(u.upper, Round::Up),
                    p.randomised_states.unwrap_or(0)
                );
            }
            _ => {
                let _ = writeln!(s, "{:>10}  {:>10}  not re-verified", number(p.bound), p.lp_reach.map_or("-".into(), number));
            }
        }
    }
    s
}
