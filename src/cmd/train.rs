//! `safespec train SPEC --episodes N [--shield on|off]`: shielded Q-learning over flipper
//! configurations on a `simulate traverse` spec (seed 5.4), then a comparison on the held-out
//! courses (`start` blocks) of the learned policy (greedy, shielded) against the spec's fixed
//! rule (`policy { c = … }`, the "manual control" stand-in, unshielded), and optionally an SVG
//! of pitch, roll and configuration along one held-out traversal (the seed's Figure 13).

use super::cautious::{self, Failure, Format};
use super::io;
use safespec::exit;
use safespec_physics::rl::learn::{self, Controller, Evaluation, ShieldStats, TrainOptions};
use safespec_physics::rl::spec::Task;
use safespec_physics::traverse::{Metrics, CONFIGS};
use serde_json::{json, Map, Value};
use std::fmt::Write as _;

/// Shield switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum OnOff {
    /// Filter every choice through the ensemble shield.
    #[default]
    On,
    /// Plain ε-greedy Q-learning.
    Off,
}

/// Arguments of `train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The spec (`simulate traverse { … }`).
    pub spec: String,
    /// Training episodes (one traversal of a course drawn from the course variables' ranges).
    #[arg(long, default_value_t = 50)]
    pub episodes: u32,
    /// Shield the learner's choices (`off`: unsafe exploration is executed and counted).
    #[arg(long, value_enum, default_value_t)]
    pub shield: OnOff,
    /// Seed of exploration and course draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Reward weighting by name (default: the first `reward` of the spec). The shield does not
    /// depend on it.
    #[arg(long, value_name = "NAME")]
    pub reward: Option<String>,
    /// Write a Figure-13-like SVG (pitch, roll, configurations along the first held-out course).
    #[arg(long, value_name = "FILE")]
    pub svg: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    pub format: Format,
}

/// Train and compare; exit 0, or 1 when the shield was on and an unsafe outcome was executed
/// anyway (in learning or in a shielded held-out run), 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn invalid(e: impl std::fmt::Display) -> Failure {
    Failure::invalid(e.to_string())
}

fn metrics_json(m: &Metrics, s: &ShieldStats) -> Value {
    json!({
        "finished": m.finished,
        "unsafe": m.verdict.map(|v| v.reason()),
        "time_s": m.time,
        "mean_abs_pitch_deg": m.mean_abs_pitch.to_degrees(),
        "mean_abs_roll_deg": m.mean_abs_roll.to_degrees(),
        "config_changes": m.config_changes,
        "mean_torque_nm": m.mean_torque,
        "energy_j": m.energy,
        "shield_interventions": s.interventions,
        "shield_fallbacks": s.fallbacks,
    })
}

fn stats_json(s: &ShieldStats) -> Value {
    json!({
        "decisions": s.decisions,
        "interventions": s.interventions,
        "fallbacks": s.fallbacks,
        "fallback_plan": s.fallback_plan,
        "fallback_backup": s.fallback_backup,
        "checks": s.checks,
        "executed_rejected": s.executed_rejected,
        "unsafe_after_approved": s.unsafe_approved,
        "unsafe_after_fallback": s.unsafe_fallback,
    })
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

fn go(args: &Args) -> Result<u8, Failure> {
    if args.episodes == 0 {
        return Err(Failure::invalid("--episodes must be at least 1"));
    }
    let model = cautious::load_spec(&args.spec)?;
    let task = Task::from_model(&model).map_err(invalid)?;
    let reward = match &args.reward {
        None => 0,
        Some(name) => task.rewards.iter().position(|(n, _)| n == name).ok_or_else(|| {
            let names: Vec<&str> = task.rewards.iter().map(|(n, _)| n.as_str()).collect();
            Failure::invalid(format!("the spec has no reward `{name}` (it has: {})", names.join(", ")))
        })?,
    };
    if task.heldout.is_empty() {
        return Err(Failure::invalid("the spec has no `start { … }` block: declare at least one held-out course"));
    }
    let shield_on = args.shield == OnOff::On;
    let opts = TrainOptions { episodes: args.episodes, seed: args.seed, reward, shield: shield_on };
    let trained = learn::train(&task, &opts).map_err(invalid)?;

    let mut heldout = Vec::new();
    let mut evals: Vec<(Evaluation, Evaluation)> = Vec::new();
    for course in &task.heldout {
        let learned =
            learn::evaluate(&task, course, Controller::Learned(&trained.q), shield_on.then_some(&task.shield)).map_err(invalid)?;
        let rule = learn::evaluate(&task, course, Controller::Rule, None).map_err(invalid)?;
        let mut named = Map::new();
        for (n, v) in task.course_values(&model, course) {
            named.insert(n.to_string(), json!(v));
        }
        heldout.push(json!({
            "course": named,
            "learned": metrics_json(&learned.metrics, &learned.shield),
            "rule": metrics_json(&rule.metrics, &rule.shield),
        }));
        evals.push((learned, rule));
    }
    let summary = |pick: &dyn Fn(&(Evaluation, Evaluation)) -> &Metrics| {
        let ms: Vec<&Metrics> = evals.iter().map(pick).collect();
        json!({
            "finished": ms.iter().filter(|m| m.finished).count(),
            "unsafe": ms.iter().filter(|m| m.verdict.is_some()).count(),
            "mean_time_s": mean(&ms.iter().map(|m| m.time).collect::<Vec<_>>()),
            "mean_abs_pitch_deg": mean(&ms.iter().map(|m| m.mean_abs_pitch.to_degrees()).collect::<Vec<_>>()),
            "mean_abs_roll_deg": mean(&ms.iter().map(|m| m.mean_abs_roll.to_degrees()).collect::<Vec<_>>()),
            "mean_config_changes": mean(&ms.iter().map(|m| f64::from(m.config_changes)).collect::<Vec<_>>()),
            "mean_torque_nm": mean(&ms.iter().map(|m| m.mean_torque).collect::<Vec<_>>()),
            "mean_energy_j": mean(&ms.iter().map(|m| m.energy).collect::<Vec<_>>()),
        })
    };
    let learned_summary = summary(&|e| &e.0.metrics);
    let rule_summary = summary(&|e| &e.1.metrics);

    let n = trained.episodes.len();
    let half = n / 2;
    let rets: Vec<f64> = trained.episodes.iter().map(|e| e.ret).collect();
    let shield_def = json!({
        "instances": task.shield.instances.len(),
        "verdict": cautious::verdict_name(task.shield.verdict),
        "backup": CONFIGS.get(task.shield.backup).map_or("?", |c| c.name),
        "horizon_periods": task.shield.horizon,
        "plan": "candidate for at least one period, then at most one switch; fallback: pending verified plan, else backup",
        "limits": {
            "clearance_m": task.shield.strict.clearance,
            "pitch_fraction": task.shield.strict.pitch_fraction,
            "min_progress": task.shield.strict.min_progress,
        },
    });
    let doc = json!({
        "spec": model.name,
        "reward": task.rewards.get(reward).map(|(n, _)| n.clone()),
        "shield": if shield_on { "on" } else { "off" },
        "seed": args.seed,
        "episodes": args.episodes,
        "unsafe_events": trained.unsafe_events,
        "unsafe_reasons": trained.reasons,
        "finished_episodes": trained.episodes.iter().filter(|e| e.finished).count(),
        "mean_return_first_half": mean(rets.get(..half).unwrap_or(&[])),
        "mean_return_second_half": mean(rets.get(half..).unwrap_or(&[])),
        "shield_definition": shield_def,
        "shield_stats": stats_json(&trained.shield),
        "heldout": heldout,
        "comparison": { "learned": learned_summary, "rule": rule_summary },
    });

    if let (Some(path), Some((learned, rule))) = (&args.svg, evals.first()) {
        let svg = figure(&learned.trace, &rule.trace);
        io::write_atomic(std::path::Path::new(path), svg.as_bytes()).map_err(Failure::invalid)?;
    }
    match args.format {
        Format::Json => io::stdout(&cautious::to_json(&doc)),
        Format::Human => io::stdout(&human(&doc)),
    }
    let shielded_unsafe = trained.unsafe_events > 0 || evals.iter().any(|(l, _)| l.metrics.verdict.is_some());
    Ok(if shield_on && shielded_unsafe { exit::VIOLATED } else { exit::OK })
}

fn human(doc: &Value) -> String {
    let mut s = String::new();
    let g = |v: &Value, k: &str| v.get(k).cloned().unwrap_or(Value::Null);
    let _ = writeln!(
        s,
        "{}: {} episodes, reward `{}`, shield {}: {} unsafe events during learning {}",
        g(doc, "spec").as_str().unwrap_or("?"),
        g(doc, "episodes"),
        g(doc, "reward").as_str().unwrap_or("?"),
        g(doc, "shield").as_str().unwrap_or("?"),
        g(doc, "unsafe_events"),
        g(doc, "unsafe_reasons"),
    );
    let st = g(doc, "shield_stats");
    let _ = writeln!(
        s,
        "shield: {} decisions, {} interventions, {} fallbacks ({} to a pending verified plan, {} to the backup)",
        g(&st, "decisions"),
        g(&st, "interventions"),
        g(&st, "fallbacks"),
        g(&st, "fallback_plan"),
        g(&st, "fallback_backup")
    );
    let _ = writeln!(
        s,
        "held-out courses (learned = greedy Q{}, rule = the spec's fixed rule, unshielded):",
        if g(doc, "shield") == "on" { " + shield" } else { "" }
    );
    let _ = writeln!(
        s,
        "  {:<16} {:<8} {:>14} {:>7} {:>9} {:>8} {:>9} {:>9}",
        "course", "who", "outcome", "time s", "|pitch|°", "changes", "torque Nm", "energy J"
    );
    for h in g(doc, "heldout").as_array().cloned().unwrap_or_default() {
        let course = g(&h, "course").to_string();
        for who in ["learned", "rule"] {
            let m = g(&h, who);
            let outcome = g(&m, "unsafe")
                .as_str()
                .map_or_else(|| if g(&m, "finished") == true { "finished".to_string() } else { "?".into() }, str::to_string);
            let f = |k: &str| g(&m, k).as_f64().unwrap_or(f64::NAN);
            let _ = writeln!(
                s,
                "  {:<16} {:<8} {:>14} {:>7.1} {:>9.2} {:>8} {:>9.2} {:>9.1}",
                course,
                who,
                outcome,
                f("time_s"),
                f("mean_abs_pitch_deg"),
                g(&m, "config_changes"),
                f("mean_torque_nm"),
                f("energy_j")
            );
        }
    }
    s
}

/// Colours of the configurations I, V, L, U-soft, U-hard.
const COLOURS: [&str; 5] = ["#4e79a7", "#f28e2b", "#59a14f", "#b07aa1", "#e15759"];

/// Pitch (solid) and roll (dashed) in degrees over time for the learned policy (blue) and the
/// rule (red), with one bar of configurations each below (the seed's Figure 13).
fn figure(learned: &[[f64; 4]], rule: &[[f64; 4]]) -> String {
    let (w, h, left, top, plot_h) = (720.0, 380.0, 60.0, 20.0, 220.0);
    let plot_w = w - left - 20.0;
    let t_max = learned.iter().chain(rule).map(|p| p[0]).fold(1.0_f64, f64::max);
    let deg_max = learned.iter().chain(rule).map(|p| p[1].to_degrees().abs().max(p[2].to_degrees().abs())).fold(10.0_f64, f64::max).ceil();
    let x = |t: f64| left + plot_w * t / t_max;
    let y = |d: f64| top + plot_h * (0.5 - d / (2.0 * deg_max));
    let mut s = String::new();
    let _ = writeln!(s, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">"#);
    let _ = writeln!(s, r##"<rect x="{left}" y="{top}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#999"/>"##);
    let _ = writeln!(s, r##"<line x1="{left}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#ccc"/>"##, y(0.0), left + plot_w, y(0.0));
    let _ = writeln!(
        s,
        r#"<text x="5" y="{:.1}">{deg_max}°</text><text x="5" y="{:.1}">-{deg_max}°</text><text x="5" y="{:.1}">0°</text>"#,
        y(deg_max) + 10.0,
        y(-deg_max),
        y(0.0) + 4.0
    );
    for (trace, colour, name) in [(learned, "#1f4e9c", "learned (shielded)"), (rule, "#c0392b", "fixed rule")] {
        for (k, dash) in [(1usize, ""), (2, r#" stroke-dasharray="4 3""#)] {
            let pts: Vec<String> =
                trace.iter().map(|p| format!("{:.1},{:.1}", x(p[0]), y(p.get(k).copied().unwrap_or(0.0).to_degrees()))).collect();
            let _ = writeln!(
                s,
                r#"<polyline fill="none" stroke="{colour}" stroke-width="1.5"{dash} points="{}"><title>{name} {}</title></polyline>"#,
                pts.join(" "),
                if k == 1 { "pitch" } else { "roll" }
            );
        }
    }
    for (row, (trace, name)) in [(learned, "learned"), (rule, "rule")].into_iter().enumerate() {
        let y0 = top + plot_h + 15.0 + 22.0 * row as f64;
        let _ = writeln!(s, r#"<text x="5" y="{:.1}">{name}</text>"#, y0 + 12.0);
        for pair in trace.windows(2) {
            let (Some(a), Some(b)) = (pair.first(), pair.get(1)) else { continue };
            let colour = COLOURS.get(b[3] as usize).copied().unwrap_or("#000");
            let _ = writeln!(
                s,
                r#"<rect x="{:.1}" y="{y0:.1}" width="{:.1}" height="16" fill="{colour}"/>"#,
                x(a[0]),
                (x(b[0]) - x(a[0])).max(0.5)
            );
        }
    }
    let ly = top + plot_h + 70.0;
    for (i, c) in CONFIGS.iter().enumerate() {
        let lx = left + 90.0 * i as f64;
        let _ = writeln!(
            s,
            r#"<rect x="{lx:.1}" y="{ly:.1}" width="12" height="12" fill="{}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            COLOURS.get(i).copied().unwrap_or("#000"),
            lx + 16.0,
            ly + 10.0,
            c.name
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{left}" y="{:.1}">time [s] (0 – {t_max:.1}); pitch solid, roll dashed (0: side-view scene); blue learned, red rule</text>"#,
        ly + 32.0
    );
    s.push_str("</svg>\n");
    s
}
