//! Text and JUnit renderings of the reports, the forms the command line prints, kept beside the
//! reports so that every front end prints the same words.

use crate::cautious::{InstanceOutcome, SafeActionSet, Simulation};
use crate::discrete::{ClassesReport, PrismReport, VerifyReport};
use crate::gate::{GateReport, Outcome};
use crate::io::to_json;
use crate::names::{box_text, named_text};
use crate::train::TrainReport;
use crate::Spec;
use safespec_learn::algorithm::LoopReport;
use safespec_verifier::check::PropertyResult;
use safespec_verifier::solve::{Quantity, Status};
use std::fmt::Write as _;

mod numbers;

pub use numbers::{number, numbers, Round, MAX_DIGITS, MIN_DIGITS};

/// A quantity in words, with the digits that tell its value and bounds apart (see
/// [`numbers`]): `0.5 (exact)`, `0.9954589 (converged in [0.9954588, 0.9954590])`, or
/// `unknown [0, 1]` for an undecided one, which never shows a value.
pub fn quantity(q: &Quantity) -> String {
    quantity_against(q, &[])
}

/// [`quantity`], its numbers also told apart from each of `against` (the threshold it is
/// compared with, printed beside it).
pub fn quantity_against(q: &Quantity, against: &[f64]) -> String {
    let bounds = [(q.lower, Round::Down), (q.upper, Round::Up)];
    match (q.status, q.value) {
        (Status::Exact, Some(v)) => format!("{} (exact)", number_against(v, against)),
        (Status::Converged, Some(v)) => match numbers(&[(v, Round::Nearest), bounds[0], bounds[1]], against).as_slice() {
            [v, lo, hi] => format!("{v} (converged in [{lo}, {hi}])"),
            _ => String::new(),
        },
        _ => match numbers(&bounds, against).as_slice() {
            [lo, hi] => format!("unknown [{lo}, {hi}]"),
            _ => String::new(),
        },
    }
}

/// One number told apart from each of `against`.
fn number_against(x: f64, against: &[f64]) -> String {
    numbers(&[(x, Round::Nearest)], against).pop().unwrap_or_default()
}

/// The threshold of a property formula (`Pmax(F unsafe) <= 0.1` → 0.1): its last word.
fn threshold(formula: &str) -> Option<f64> {
    formula.split_whitespace().last()?.parse().ok()
}

/// The `verify SPEC` report as a table.
pub fn verify(r: &VerifyReport) -> String {
    let mut out = format!(
        "spec {}: {} states, {} choices, {} transitions{}\n",
        r.spec,
        r.states,
        r.choices,
        r.transitions,
        if r.deadlocks > 0 { format!(" ({} deadlock states given self-loops)", r.deadlocks) } else { String::new() }
    );
    if !r.properties.is_empty() {
        out.push_str(&format!("{}:\n", r.system.as_str()));
    }
    property_rows(&mut out, &r.properties);
    if let Some(d) = &r.deployed {
        let shield = d.shield.as_ref().map_or("no shield meets the bound".to_string(), |s| format!("shield `{s}`"));
        out.push_str(&format!("{} ({shield}, kind {}, bound {}):\n", d.system.as_str(), d.kind, d.bound.describe()));
        property_rows(&mut out, &d.properties);
    }
    if let Some(pr) = &r.policy {
        let verdict = match pr.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        };
        out.push_str(&format!(
            "  {:<24} {:<9} Pmax(F unsafe) <= {} under the policy  {} ({} states left open)\n",
            "policy",
            verdict,
            r.policy_bound.map_or_else(|| number(pr.bound), |b| b.describe()),
            quantity_against(&pr.pmax_unsafe, &[pr.bound]),
            pr.open_states
        ));
        if let Some(path) = &pr.counterexample {
            out.push_str(&format!(
                "  counterexample (probability {}, replayed {}):\n",
                number(pr.counterexample_probability.unwrap_or(f64::NAN)),
                pr.replayed_probability.map_or("FAILED".to_string(), number)
            ));
            for s in path {
                match &s.action {
                    Some(a) => out.push_str(&format!("    {}  --{a} ({})-->\n", s.state, s.probability)),
                    None => out.push_str(&format!("    {}  (unsafe)\n", s.state)),
                }
            }
        }
    }
    out.push_str(&crate::regions::text(&r.regions));
    out
}

/// One line per property: name, verdict, formula, value.
fn property_rows(out: &mut String, props: &[PropertyResult]) {
    for p in props {
        let verdict = match p.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        };
        let val = match &p.quantity {
            Some(q) => quantity_against(q, threshold(&p.formula).as_slice()),
            None => p.note.clone().unwrap_or_default(),
        };
        let exact = p.exact.as_ref().map_or(String::new(), |q| format!(" = {q} exactly"));
        out.push_str(&format!("  {:<24} {:<9} {}  {}{exact}\n", p.name, verdict, p.formula, val));
    }
}

/// The `classes SPEC` report as a table.
pub fn classes(r: &ClassesReport) -> String {
    let mut out = format!(
        "spec {}: {} states, delta {}, bound {} ({}), shield kind {}\n",
        r.spec,
        r.states,
        r.delta,
        r.bound,
        r.bound_source.as_str(),
        r.shield_kind
    );
    for (k, v) in &r.summary {
        out.push_str(&format!("  {k:<9} {v}\n"));
    }
    out.push_str("shield             allowed  blocked  worst Pmax(F unsafe)  best reach-avoid  meets bound\n");
    // A known quantity shows its value; an unknown one its bounds, never a value.
    let cell = |q: &Quantity| {
        if q.is_known() {
            number_against(q.estimate(), &[r.bound])
        } else {
            match numbers(&[(q.lower, Round::Down), (q.upper, Round::Up)], &[]).as_slice() {
                [lo, hi] => format!("unknown [{lo}, {hi}]"),
                _ => String::new(),
            }
        }
    };
    for s in std::iter::once(&r.unshielded).chain(&r.shields) {
        let ra = s.best_reach_avoid.as_ref().map_or("-".to_string(), cell);
        out.push_str(&format!(
            "  {:<16} {:>7}  {:>7}  {:>20}  {:>16}  {}\n",
            s.name,
            s.allowed_choices,
            s.blocked_choices,
            cell(&s.worst_pmax_unsafe),
            ra,
            s.meets_bound
        ));
    }
    match (&r.recommended_shield, r.shield_kind) {
        (Some(n), "recommended") => out.push_str(&format!("recommended: {n}\n")),
        (Some(n), kind) => out.push_str(&format!("chosen (shield kind {kind}): {n}\n")),
        (None, "recommended") => {}
        (None, kind) => out.push_str(&format!("chosen: none (no shield of kind {kind} meets the bound)\n")),
    }
    out.push_str(&crate::regions::text(&r.regions));
    out
}

/// The `verify --prism` report as text: the model's size, then each computed quantity named
/// with the PRISM labels (`label` the unsafe one, `goal` the goal), e.g.
/// `Pmax(F "crash")  0.250000000 (exact)`.
pub fn prism(r: &PrismReport, label: &str, goal: Option<&str>) -> String {
    let mut out = format!("{} states, {} choices, {} transitions\n", r.states, r.choices, r.transitions);
    let g = goal.unwrap_or("goal");
    // The report's own formula names key its `--exact` fractions.
    let rows = [
        (format!("Pmax(F \"{label}\")"), "Pmax(F unsafe)", &r.pmax),
        (format!("Pmin(F \"{label}\")"), "Pmin(F unsafe)", &r.pmin),
        (format!("Pmax(!\"{label}\" U \"{g}\")"), "Pmax(!unsafe U goal)", &r.reach_avoid_max),
        (format!("Pmin(!\"{label}\" U \"{g}\")"), "Pmin(!unsafe U goal)", &r.reach_avoid_min),
    ];
    for (name, key, q) in rows {
        if let Some(q) = q {
            let exact = r.fractions.get(key).map_or(String::new(), |f| format!(" = {f} exactly"));
            let _ = writeln!(out, "  {name:<28} {}{exact}", quantity(q));
        }
    }
    out
}

/// An outcome's figures as `key=value` pairs, keys sorted (as in the JSON).
fn figures(o: &Outcome) -> Vec<String> {
    match serde_json::to_value(&o.figures) {
        Ok(serde_json::Value::Object(m)) => m.iter().map(|(k, v)| format!("{k}={v}")).collect(),
        _ => Vec::new(),
    }
}

/// The gate report as text (`verify --artifact`), naming the spec file.
pub fn gate(spec: &Spec, r: &GateReport) -> String {
    let mut s = format!("verify {} against {} (sha256 {})\n", spec.file, r.artifact, r.content_sha256);
    for o in &r.properties {
        let status = match o.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "UNKNOWN",
        };
        let system = o.system.map_or(String::new(), |x| format!("[{}] ", x.as_str()));
        s.push_str(&format!("  {:<24} {:<9} {system}{} {}\n", o.name, status, figures(o).join(" "), o.note));
        if let Some(c) = &o.counterexample {
            let c = serde_json::to_value(c).unwrap_or_default();
            s.push_str(&format!("    counterexample: {c}\n"));
        }
    }
    s.push_str(&format!("verdict: {}\n", r.verdict.as_str()));
    s
}

/// JUnit XML: one test case per property; violated and unknown ones are failures.
pub fn junit(r: &GateReport) -> String {
    let (spec, outcomes) = (&r.spec, &r.properties);
    let failures = outcomes.iter().filter(|o| o.holds != Some(true)).count();
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<testsuites name=\"safespec verify\" tests=\"{}\" failures=\"{failures}\">\n  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"0\">\n",
        outcomes.len(),
        xml(spec),
        outcomes.len()
    ));
    for o in outcomes {
        s.push_str(&format!("    <testcase classname=\"safespec.{}\" name=\"{}\"", xml(spec), xml(&o.name)));
        match o.holds {
            Some(true) => s.push_str("/>\n"),
            h => {
                let what = if h == Some(false) { "violated" } else { "unknown (not proven)" };
                s.push_str(&format!(
                    ">\n      <failure message=\"{}: {what}\" type=\"{}\">{}</failure>\n    </testcase>\n",
                    xml(&o.name),
                    o.kind.as_str(),
                    xml(&to_json(o))
                ));
            }
        }
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;").replace('\'', "&apos;")
}

/// The `learn` report: one line per model.
pub fn learn(r: &LoopReport) -> String {
    let mut s =
        format!("held-out: {} points ({} unsafe) labelled by the true-parameter simulator\n", r.heldout.len(), r.heldout.n_unsafe());
    for it in &r.iterations {
        let e = &it.heldout;
        let prec = e.precision.map_or_else(|| "-".into(), |p| format!("{p:.3}"));
        let pol = it.policy.as_ref().map_or_else(
            || "operator data".into(),
            |p| {
                let th: Vec<String> = p.theta.iter().map(|(n, v)| format!("{n}={v:.3}")).collect();
                format!("policy {} (reach {:.2}, {} visited)", th.join(" "), p.reach, p.visited.len())
            },
        );
        s.push_str(&format!(
            "S{}: FN {} FP {} TP {} TN {}  accuracy {:.3}  precision {prec}  | train {} (real {}, sim safe {}, sim unsafe {}), {} SV, falsified {} | {pol}\n",
            it.iteration,
            e.fn_,
            e.fp,
            e.tp,
            e.tn,
            e.accuracy,
            it.n_train,
            it.sizes.real,
            it.sizes.sim_safe,
            it.sizes.sim_unsafe,
            it.n_support,
            it.falsified
        ));
    }
    s
}

/// The `train` report as text.
pub fn train(r: &TrainReport) -> String {
    let mut s = String::new();
    let reasons = serde_json::to_value(&r.unsafe_reasons).unwrap_or_default();
    let _ = writeln!(
        s,
        "{}: {} episodes, reward `{}`, shield {}: {} unsafe events during learning {reasons}",
        r.spec,
        r.episodes,
        r.reward.as_deref().unwrap_or("?"),
        r.shield,
        r.unsafe_events
    );
    let st = &r.shield_stats;
    let _ = writeln!(
        s,
        "shield: {} decisions, {} interventions, {} fallbacks ({} to a pending verified plan, {} to the backup)",
        st.decisions, st.interventions, st.fallbacks, st.fallback_plan, st.fallback_backup
    );
    if let Some(c) = &r.shield_definition.certificate {
        let _ = writeln!(s, "shield approvals: each on all {} i.i.d. uniform instances; {c}", r.shield_definition.instances);
    }
    let shielded = if r.shield == "on" { " + shield" } else { "" };
    let _ = writeln!(s, "held-out courses (learned = greedy Q{shielded}, rule = the spec's fixed rule, unshielded):");
    let _ = writeln!(
        s,
        "  {:<16} {:<8} {:>14} {:>7} {:>9} {:>8} {:>9} {:>9}",
        "course", "who", "outcome", "time s", "|pitch|°", "changes", "torque Nm", "energy J"
    );
    for h in &r.heldout {
        let course = serde_json::to_value(&h.course).unwrap_or_default().to_string();
        for (who, m) in [("learned", &h.learned), ("rule", &h.rule)] {
            let outcome = m.unsafe_reason.clone().unwrap_or_else(|| if m.finished { "finished".into() } else { "?".into() });
            // `changes` is printed unpadded, as the report's JSON value always was.
            let _ = writeln!(
                s,
                "  {:<16} {:<8} {:>14} {:>7.1} {:>9.2} {} {:>9.2} {:>9.1}",
                course, who, outcome, m.time_s, m.mean_abs_pitch_deg, m.config_changes, m.mean_torque_nm, m.energy_j
            );
        }
    }
    s
}

/// The `simulate` report as text.
pub fn simulation(out: &Simulation) -> String {
    let (sn, pn) = (&out.names.states, &out.names.params);
    let v = &out.report.verdict;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "verdict: {} ({}; {} of {} instances safe)",
        if v.safe { "safe" } else { "unsafe" },
        v.mode,
        v.safe_instances,
        v.instances
    );
    if let Some((p, why)) = &out.witness {
        let _ = writeln!(s, "witness: {} ({why})", named_text(pn, p));
    }
    if let Some(b) = &out.undecided {
        let _ = writeln!(s, "undecided: {} (treated as unsafe)", box_text(pn, b));
    }
    let _ = writeln!(s, "plausible parameters: {}", box_text(pn, &out.bounds));
    for ((p, o), reported) in out.instances.iter().zip(&out.outcomes).zip(&out.report.outcomes) {
        match o {
            Ok(o) => {
                let next: Vec<String> = sn.iter().zip(&o.next).map(|(n, v)| format!("{n}'={v}")).collect();
                let status = o.violation.as_ref().map_or("safe".to_string(), |v| format!("UNSAFE ({v})"));
                let margin = o.margin.map_or(String::new(), |m| format!("  margin={m}"));
                let _ = writeln!(s, "  {}  {}  reward={}{margin}  {status}", named_text(pn, p), next.join(" "), o.reward);
            }
            Err(e) => {
                let error = match reported {
                    InstanceOutcome::Failed { error, .. } => error.clone(),
                    InstanceOutcome::Step { .. } => e.to_string(),
                };
                let _ = writeln!(s, "  {}  ERROR: {error} (counted unsafe)", named_text(pn, p));
            }
        }
    }
    s
}

/// The `safe-actions` report as text.
pub fn safe_actions(out: &SafeActionSet) -> String {
    let (sn, an, pn) = (&out.names.states, &out.names.actions, &out.names.params);
    let set = &out.set;
    let mut s = String::new();
    let _ = writeln!(s, "state: {}", named_text(sn, &out.state));
    let _ = writeln!(
        s,
        "plausible parameters: {} ({} instances, verdict {})",
        box_text(pn, &out.bounds),
        out.report.plausible_instances,
        out.report.verdict_mode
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
            let _ =
                writeln!(s, "safe {}: {} grid points judged safe (sampled, not proven between points)", an.join(","), set.samples.len());
        }
    }
    if let Some(m) = set.max_safe() {
        let _ = writeln!(s, "max safe action: {m}");
    }
    if let Some(a) = &out.nearest {
        let _ = writeln!(s, "nearest safe action: {}", named_text(an, a));
    }
    s
}
