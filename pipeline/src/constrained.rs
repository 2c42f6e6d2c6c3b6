//! Constrained-optimal policies of discrete specs and their Pareto front: "maximise
//! `P(¬unsafe U goal)` subject to `P(F unsafe) ≤ b`", solved exactly by the occupancy LP of
//! [`safespec_search::constrained`], then **re-verified**: the extracted (possibly randomised)
//! policy induces a chain (built from the LP's choices, so commands sharing an action name stay
//! apart), and the verifier checks `Pmax(F unsafe) ≤ b` and `P(¬unsafe U goal)` there with
//! sound bounds. Where those bounds straddle `b` (a deterministic policy that *attains* the
//! bound, up to rounding) both are solved again in rational arithmetic and `≤ b` is decided
//! exactly. A point is feasible only if the re-check proves the bound; the LP's own figures
//! are reported beside it. The policy is also written as a table by action name, the format
//! `verify --policy` reads.
//!
//! Goal and unsafe states are left to the model (the LP stops the run there; a state that is
//! both counts as unsafe); for specs whose goal states are not absorbing the re-check takes the
//! worst case over their choices, so it can only be more pessimistic than the LP, never less.
//!
//! When the first extraction does not pass the re-check (the LP needed a "stay" share that a
//! stationary policy only approximates, or the solver's tolerance ate the margin), further
//! attempts run with a larger margin and without stay variables; every attempt is reported
//! and the best one that passes (highest proven reach) is taken.

use crate::discrete::{build_mdp, state_map};
use crate::error::{Error, Result};
use crate::spec::Spec;
use safespec_compiler::mdp::{Mdp, OptDir, Relation};
use safespec_search::constrained::{self as lp, ConstrainedError, ConstrainedSettings, ConstrainedSolution, Goal, StatePolicy};
use safespec_verifier::exact::{self, ExactOptions};
use safespec_verifier::graph::Preds;
use safespec_verifier::policy::{self, Choice, PolicyTable};
use safespec_verifier::solve::{self, Quantity, Reach, SolveOptions};
use serde::Serialize;
use std::collections::BTreeMap;

/// What to optimise: the two labels and the solver settings.
#[derive(Debug, Clone)]
pub struct Objectives {
    /// The label whose reach (before `unsafe_label`) is maximised. Default `goal`.
    pub goal: String,
    /// The label whose probability is bounded. Default `unsafe`.
    pub unsafe_label: String,
    /// The LP's settings.
    pub settings: ConstrainedSettings,
    /// The sound checker's settings for the re-check. Default: [`SolveOptions::default`] with
    /// `epsilon = 1e-9`, so the re-check's bounds are tight next to a bound the LP meets with
    /// equality.
    pub solve: SolveOptions,
}

impl Default for Objectives {
    fn default() -> Self {
        Objectives {
            goal: "goal".into(),
            unsafe_label: "unsafe".into(),
            settings: ConstrainedSettings::default(),
            solve: SolveOptions { epsilon: 1e-9, ..SolveOptions::default() },
        }
    }
}

/// The LP's own figures of one solve.
#[derive(Debug, Clone, Serialize)]
pub struct LpFigures {
    /// The LP's `P(¬unsafe U goal)` (mean over the initial states).
    pub reach: f64,
    /// The LP's `P(F unsafe)`.
    pub unsafe_probability: f64,
    /// The bound the LP was solved with (the asked one less the margin).
    pub lp_bound: Option<f64>,
    /// Whether the LP could let runs stay away from both labels forever.
    pub stay_allowed: bool,
    /// Probability mass the LP leaves staying.
    pub stay_mass: f64,
    /// Whether the stationary policy provably attains the LP's figures.
    pub attains: bool,
    /// States whose policy randomises.
    pub randomised_states: usize,
    /// LP rows of flow conservation (live states) and variables.
    pub live_states: usize,
    /// LP variables.
    pub variables: usize,
    /// Interior-point iterations, summed over the LPs of the solve.
    pub iterations: u32,
}

/// The sound re-check of an extracted policy on the chain it induces.
#[derive(Debug, Clone, Serialize)]
pub struct Recheck {
    /// `P(¬unsafe U goal)`, the worst initial state (its lower bound is what is guaranteed).
    pub reach: Quantity,
    /// `Pmax(F unsafe)`, the worst initial state.
    pub unsafe_probability: Quantity,
    /// `true` when the upper bound of `unsafe_probability` is at most the bound, `false`
    /// when the lower bound exceeds it, `null` when undecided.
    pub holds: Option<bool>,
    /// States the policy leaves to the model (goal and unsafe states).
    pub open_states: usize,
    /// `true` when the float bounds of `unsafe_probability` straddled the bound (the policy
    /// attains it, up to rounding) and both figures were then solved in rational arithmetic
    /// on the induced chain (`exact_recheck`); the figures above are then exact.
    pub exact: bool,
}

/// One solve-and-recheck attempt.
#[derive(Debug, Clone, Serialize)]
pub struct Attempt {
    /// The margin below the bound the LP was solved with.
    pub margin: f64,
    /// The LP's figures.
    pub lp: LpFigures,
    /// The re-check.
    pub recheck: Recheck,
}

/// One state's row of the policy, in the format `verify --policy` reads.
#[derive(Debug, Clone, Serialize)]
pub struct PolicyRow {
    /// The state's variables.
    pub state: BTreeMap<String, serde_json::Value>,
    /// An action name, or an object of action weights.
    pub action: serde_json::Value,
}

/// The answer to one constrained question.
#[derive(Debug, Clone, Serialize)]
pub struct ConstrainedReport {
    /// The spec's name.
    pub spec: String,
    /// Reachable states, choices.
    pub states: usize,
    /// Choices.
    pub choices: usize,
    /// The maximised label.
    pub goal: String,
    /// The bounded label.
    pub unsafe_label: String,
    /// The bound `b` on `P(F unsafe)` and where it came from.
    pub bound: f64,
    /// Where the bound came from (`--bound`, or `sweep` in a Pareto front).
    pub bound_source: String,
    /// The smallest achievable `P(F unsafe)` when the bound is below it (no policy exists).
    pub infeasible_minimum: Option<f64>,
    /// `true` when a policy was found whose sound re-check proves `P(F unsafe) ≤ b`.
    pub feasible: bool,
    /// The chosen attempt (the feasible one with the best proven reach, else the last).
    pub chosen: Option<Attempt>,
    /// Every attempt, in order.
    pub attempts: Vec<Attempt>,
    /// The chosen policy (states that are neither goal nor unsafe), for `verify --policy`.
    pub policy: Vec<PolicyRow>,
    /// States where an action the policy takes names several commands (an imported PRISM
    /// model's unlabelled commands, say). The re-check follows the LP's choices themselves;
    /// `policy` names actions only, so `verify --policy` on it takes the worst case over such
    /// commands and may prove less. 0 when every chosen action is one command.
    pub ambiguous_states: usize,
}

/// A label's state set, or a located input error naming the labels there are.
fn label(spec: &Spec, m: &Mdp, name: &str) -> Result<Vec<bool>> {
    match m.label(name) {
        Some(s) => Ok(s.to_vec()),
        None => {
            let names: Vec<&str> = m.labels.iter().map(|l| l.name.as_str()).collect();
            Err(Error::ConstrainedLabel { file: spec.file.clone(), label: name.to_string(), known: names.join(", ") })
        }
    }
}

/// The policy table of an LP solution (goal and unsafe states left open), by action name
/// (the format `verify --policy` reads), and the number of states where a chosen action names
/// several commands (an imported PRISM model's unlabelled commands): there the table cannot
/// say which command the policy takes, and a table reader takes the worst case over them.
fn table(m: &Mdp, sol: &ConstrainedSolution) -> (PolicyTable, usize) {
    let mut t = PolicyTable::default();
    let mut ambiguous = 0;
    for (s, p) in sol.policy.iter().enumerate() {
        let Some(dist) = p else { continue };
        let mut by_action: Vec<(String, f64)> = Vec::new();
        for &(c, w) in dist {
            let a = m.action_name(c).to_string();
            match by_action.iter_mut().find(|x| x.0 == a) {
                Some(x) => x.1 += w,
                None => by_action.push((a, w)),
            }
        }
        if by_action.iter().any(|(a, _)| m.choices(s).filter(|&c| m.action_name(c) == a).count() > 1) {
            ambiguous += 1;
        }
        let choice = match by_action.as_slice() {
            [(a, _)] => Choice::Action(a.clone()),
            _ => Choice::Dist(by_action),
        };
        t.entries.insert(s, choice);
    }
    (t, ambiguous)
}

/// The chain the LP's policy induces on `m`, built from its choice numbers (not its action
/// names, which several commands of a state may share): a state the policy decides keeps one
/// choice, its chosen one or the mix of its chosen ones; goal and unsafe states keep all of
/// theirs. Returns the chain, the number of states left open, and whether the policy is
/// deterministic (then the chain has the model's own probabilities, which the exact mode
/// reads as the fractions they were written as; a mix's probabilities are float products).
fn induce_choices(m: &Mdp, sol: &ConstrainedSolution) -> Result<(Mdp, usize, bool)> {
    let mut out = m.without_choices();
    let (mut open, mut deterministic) = (0, true);
    let too_big = || Error::input("internal error: the induced chain's offsets do not fit u32".to_string());
    for s in 0..m.num_states() {
        out.choice_start.push(u32::try_from(out.choice_action.len()).map_err(|_| too_big())?);
        let push = |out: &mut Mdp, dist: Vec<(usize, f64)>, c: usize| -> Result<()> {
            for (t, p) in dist {
                out.succ.push(u32::try_from(t).map_err(|_| too_big())?);
                out.prob.push(p);
            }
            out.trans_start.push(u32::try_from(out.succ.len()).map_err(|_| too_big())?);
            out.choice_action.push(m.choice_action.get(c).copied().unwrap_or_default());
            Ok(())
        };
        match sol.policy.get(s).and_then(Option::as_ref).filter(|d| !d.is_empty()) {
            None => {
                open += 1;
                for c in m.choices(s) {
                    push(&mut out, m.dist(c).collect(), c)?;
                }
            }
            Some(dist) => {
                if let [(c, _)] = dist.as_slice() {
                    push(&mut out, m.dist(*c).collect(), *c)?;
                } else {
                    deterministic = false;
                    let mut mixed: BTreeMap<usize, f64> = BTreeMap::new();
                    for &(c, w) in dist {
                        for (t, p) in m.dist(c) {
                            *mixed.entry(t).or_insert(0.0) += w * p;
                        }
                    }
                    let first = dist.first().map_or(m.choices(s).start, |d| d.0);
                    push(&mut out, mixed.into_iter().filter(|(_, p)| *p > 0.0).collect(), first)?;
                }
            }
        }
    }
    out.choice_start.push(u32::try_from(out.choice_action.len()).map_err(|_| too_big())?);
    out.validate().map_err(|e| Error::input(format!("internal error: the LP's policy does not induce a chain: {e}")))?;
    Ok((out, open, deterministic))
}

/// Re-check the chain a policy induces (see [`induce_choices`]): sound float bounds, and
/// where they straddle the bound and the policy is deterministic, the exact answer
/// ([`exact_recheck`]). Reach is `P(¬unsafe U (goal ∧ ¬unsafe))`: as in the LP, a state that
/// is both goal and unsafe counts as unsafe.
fn recheck(
    induced: &Mdp,
    open: usize,
    deterministic: bool,
    goal: &[bool],
    unsafe_set: &[bool],
    bound: f64,
    opts: &SolveOptions,
) -> Recheck {
    let report = policy::check_induced(induced, open, unsafe_set, bound, opts);
    let preds = Preds::new(induced);
    let safe: Vec<bool> = unsafe_set.iter().map(|u| !u).collect();
    let target: Vec<bool> = goal.iter().zip(&safe).map(|(g, s)| *g && *s).collect();
    let reach =
        solve::reach(induced, &preds, &Reach { stay: Some(&safe), target: &target, opt: OptDir::Min }, opts).over_initial(induced, false);
    let float = Recheck { reach, unsafe_probability: report.pmax_unsafe, holds: report.holds, open_states: open, exact: false };
    if float.holds.is_none() && deterministic {
        if let Some(exact) = exact_recheck(induced, &preds, &target, unsafe_set, &safe, bound, open) {
            return exact;
        }
    }
    float
}

/// The re-check in rational arithmetic, for a policy whose `Pmax(F unsafe)` the float bounds
/// place on both sides of `bound`: the optimum often *attains* the bound (a deterministic
/// policy with unsafe probability exactly `b`), and an outward-rounded upper bound then
/// exceeds `b` by rounding alone. The exact value decides `≤ b` without rounding; `None` when
/// the exact mode refuses (too large, budget), so the float answer (undecided) stands.
fn exact_recheck(
    induced: &Mdp,
    preds: &Preds,
    goal: &[bool],
    unsafe_set: &[bool],
    safe: &[bool],
    bound: f64,
    open: usize,
) -> Option<Recheck> {
    let opts = ExactOptions::default();
    let worst = exact::reach(induced, preds, &Reach { stay: None, target: unsafe_set, opt: OptDir::Max }, &opts).ok()?;
    let unsafe_value = worst.over_initial(induced, true);
    let reach = exact::reach(induced, preds, &Reach { stay: Some(safe), target: goal, opt: OptDir::Min }, &opts).ok()?;
    let reach_value = reach.over_initial(induced, false);
    Some(Recheck {
        reach: exact::quantity(&reach_value),
        unsafe_probability: exact::quantity(&unsafe_value),
        holds: Some(exact::decide(&unsafe_value, Relation::Le, bound)),
        open_states: open,
        exact: true,
    })
}

fn figures(sol: &ConstrainedSolution, stay: bool) -> LpFigures {
    LpFigures {
        reach: sol.reach,
        unsafe_probability: sol.unsafe_prob,
        lp_bound: sol.lp_bound,
        stay_allowed: stay,
        stay_mass: sol.stay_mass,
        attains: sol.attains,
        randomised_states: sol.randomised_states,
        live_states: sol.live_states,
        variables: sol.variables,
        iterations: sol.iterations,
    }
}

fn lp_error(spec: &Spec, e: &ConstrainedError) -> Error {
    Error::ConstrainedSolver { file: spec.file.clone(), message: e.to_string() }
}

/// The policy rows of a table, in state order.
fn rows(m: &Mdp, t: &PolicyTable) -> Vec<PolicyRow> {
    let mut keys: Vec<&usize> = t.entries.keys().collect();
    keys.sort();
    keys.into_iter()
        .filter_map(|&s| {
            let action = match t.entries.get(&s)? {
                Choice::Action(a) => serde_json::Value::String(a.clone()),
                Choice::Dist(d) => serde_json::Value::Object(d.iter().map(|(a, w)| (a.clone(), serde_json::Value::from(*w))).collect()),
            };
            Some(PolicyRow { state: state_map(m, s), action })
        })
        .collect()
}

/// Solve "maximise `P(¬unsafe U goal)` subject to `P(F unsafe) ≤ bound`" on a discrete spec and
/// re-check the policy soundly. An unmeetable bound is an outcome (`feasible: false` with
/// `infeasible_minimum`), not an error.
pub fn constrained(spec: &Spec, objectives: &Objectives, bound: f64, bound_source: &str) -> Result<ConstrainedReport> {
    let m = discrete_mdp(spec)?;
    solve_on(spec, &m, objectives, bound, bound_source)
}

fn discrete_mdp(spec: &Spec) -> Result<Mdp> {
    if !spec.is_discrete() {
        return Err(Error::input(format!("{}: constrained-optimal policies need a discrete spec", spec.file)));
    }
    build_mdp(spec)
}

fn solve_on(spec: &Spec, m: &Mdp, objectives: &Objectives, bound: f64, bound_source: &str) -> Result<ConstrainedReport> {
    solve_table(spec, m, objectives, bound, bound_source).map(|(r, _)| r)
}

/// The choices the constrained-optimal policy uses (every choice of the states it leaves
/// open), with its report; `None` when no re-checked policy meets `bound`. This is the shield
/// of kind `best`.
pub fn best_allowed(spec: &Spec, m: &Mdp, bound: f64, bound_source: &str) -> Result<(ConstrainedReport, Option<Vec<bool>>)> {
    let (report, chosen) = solve_table(spec, m, &Objectives::default(), bound, bound_source)?;
    let Some((_, policy)) = chosen else { return Ok((report, None)) };
    let mut allowed = vec![true; m.num_choices()];
    for (s, dist) in policy.iter().enumerate() {
        let Some(dist) = dist.as_ref().filter(|d| !d.is_empty()) else { continue };
        for c in m.choices(s) {
            if let Some(flag) = allowed.get_mut(c) {
                *flag = dist.iter().any(|&(x, w)| x == c && w > 0.0);
            }
        }
    }
    Ok((report, Some(allowed)))
}

/// The chosen policy: its table (by action name) and the LP's choices per state.
type Chosen = (PolicyTable, Vec<Option<StatePolicy>>);

fn solve_table(
    spec: &Spec,
    m: &Mdp,
    objectives: &Objectives,
    bound: f64,
    bound_source: &str,
) -> Result<(ConstrainedReport, Option<Chosen>)> {
    if !(bound.is_finite() && (0.0..=1.0).contains(&bound)) {
        return Err(Error::ConstrainedInput {
            file: spec.file.clone(),
            message: format!("the bound {bound} is not a probability in [0, 1]"),
        });
    }
    let goal = label(spec, m, &objectives.goal)?;
    let unsafe_set = label(spec, m, &objectives.unsafe_label)?;
    let mut report = ConstrainedReport {
        spec: spec.model.name.clone(),
        states: m.num_states(),
        choices: m.num_choices(),
        goal: objectives.goal.clone(),
        unsafe_label: objectives.unsafe_label.clone(),
        bound,
        bound_source: bound_source.to_string(),
        infeasible_minimum: None,
        feasible: false,
        chosen: None,
        attempts: Vec::new(),
        policy: Vec::new(),
        ambiguous_states: 0,
    };
    let base = objectives.settings;
    let plan =
        [(true, base.margin), (true, (base.margin * 100.0).max(1e-4)), (false, base.margin), (false, (base.margin * 100.0).max(1e-4))];
    let mut best: Option<(usize, Chosen, usize)> = None;
    for (stay, margin) in plan {
        if !stay && report.attempts.iter().any(|a| !a.lp.stay_allowed && a.lp.attains && a.recheck.holds == Some(true)) {
            break;
        }
        let settings = ConstrainedSettings { stay, margin, ..base };
        let sol = match lp::solve(m, &goal, &unsafe_set, Goal::MaxReach { bound }, &settings) {
            Ok(s) => s,
            Err(ConstrainedError::Infeasible { minimum, .. }) => {
                if stay {
                    // With stay variables the LP is exact over all policies: nothing meets it.
                    report.infeasible_minimum = Some(minimum);
                    break;
                }
                continue;
            }
            Err(e) => return Err(lp_error(spec, &e)),
        };
        let (t, ambiguous) = table(m, &sol);
        let (induced, open, deterministic) = induce_choices(m, &sol)?;
        let check = recheck(&induced, open, deterministic, &goal, &unsafe_set, bound, &objectives.solve);
        let attempt = Attempt { margin, lp: figures(&sol, stay), recheck: check };
        let passes = attempt.recheck.holds == Some(true);
        let exact = attempt.lp.attains;
        report.attempts.push(attempt);
        let k = report.attempts.len() - 1;
        if passes {
            let better = match &best {
                None => true,
                Some((j, _, _)) => report
                    .attempts
                    .get(*j)
                    .is_none_or(|b| report.attempts.get(k).is_some_and(|a| a.recheck.reach.lower > b.recheck.reach.lower)),
            };
            if better {
                best = Some((k, (t, sol.policy.clone()), ambiguous));
            }
            // A policy that attains the (exact) LP optimum cannot be beaten by later attempts.
            if exact && stay {
                break;
            }
        }
    }
    if let Some((k, chosen, ambiguous)) = best {
        report.feasible = true;
        report.chosen = report.attempts.get(k).cloned();
        report.policy = rows(m, &chosen.0);
        report.ambiguous_states = ambiguous;
        Ok((report, Some(chosen)))
    } else {
        report.chosen = report.attempts.last().cloned();
        Ok((report, None))
    }
}

/// One point of a Pareto front.
#[derive(Debug, Clone, Serialize)]
pub struct ParetoPoint {
    /// The bound on `P(F unsafe)`.
    pub bound: f64,
    /// Whether a re-checked policy meets it.
    pub feasible: bool,
    /// The LP's optimal `P(¬unsafe U goal)` at this bound (an upper bound on every policy's).
    pub lp_reach: Option<f64>,
    /// The chosen policy's proven `P(¬unsafe U goal)` (re-checked).
    pub reach: Option<Quantity>,
    /// The chosen policy's proven `Pmax(F unsafe)` (re-checked).
    pub unsafe_probability: Option<Quantity>,
    /// States where the chosen policy randomises.
    pub randomised_states: Option<usize>,
}

/// The two-objective front `P(¬unsafe U goal)` against `P(F unsafe)`.
#[derive(Debug, Clone, Serialize)]
pub struct ParetoReport {
    /// The spec's name.
    pub spec: String,
    /// Reachable states.
    pub states: usize,
    /// The maximised label.
    pub goal: String,
    /// The bounded label.
    pub unsafe_label: String,
    /// The smallest achievable `P(F unsafe)` (the LP's).
    pub min_unsafe: f64,
    /// `P(F unsafe)` of the unconstrained optimum (beyond it the front is flat).
    pub max_useful_bound: f64,
    /// The points, by increasing bound.
    pub points: Vec<ParetoPoint>,
}

/// Sweep the bound over `points` values from the smallest achievable `P(F unsafe)` to that of
/// the unconstrained optimum (each the proven upper bound of the LP's extreme policy, so both
/// ends are feasible), solving and re-checking each.
pub fn pareto(spec: &Spec, objectives: &Objectives, points: usize) -> Result<ParetoReport> {
    if points < 2 {
        return Err(Error::ConstrainedInput { file: spec.file.clone(), message: format!("a front needs at least 2 points, got {points}") });
    }
    let m = discrete_mdp(spec)?;
    let goal = label(spec, &m, &objectives.goal)?;
    let unsafe_set = label(spec, &m, &objectives.unsafe_label)?;
    let s = objectives.settings;
    let lo = lp::solve(&m, &goal, &unsafe_set, Goal::MinUnsafe, &s).map_err(|e| lp_error(spec, &e))?;
    let hi = lp::solve(&m, &goal, &unsafe_set, Goal::MaxReach { bound: 1.0 }, &s).map_err(|e| lp_error(spec, &e))?;
    // The ends are the proven unsafe probabilities of the two extreme policies (exact for a
    // deterministic one), so each end's own policy meets its bound:
    // the LP's float figure can sit a rounding error below the true value (0.0999… for 0.1).
    let proven = |sol: &ConstrainedSolution| -> Result<Option<f64>> {
        let (induced, open, deterministic) = induce_choices(&m, sol)?;
        let preds = Preds::new(&induced);
        let safe: Vec<bool> = unsafe_set.iter().map(|u| !u).collect();
        let target: Vec<bool> = goal.iter().zip(&safe).map(|(g, s)| *g && *s).collect();
        let exact = if deterministic { exact_recheck(&induced, &preds, &target, &unsafe_set, &safe, 1.0, open) } else { None };
        let r = match exact {
            Some(r) => r,
            None => recheck(&induced, open, deterministic, &goal, &unsafe_set, 1.0, &objectives.solve),
        };
        Ok(r.unsafe_probability.upper.is_finite().then_some(r.unsafe_probability.upper.clamp(0.0, 1.0)))
    };
    let start = proven(&lo)?.unwrap_or((lo.unsafe_prob + 2.0 * s.margin).min(1.0));
    let end = proven(&hi)?.unwrap_or(hi.unsafe_prob).max(start);
    let mut out = Vec::with_capacity(points);
    for i in 0..points {
        #[expect(clippy::cast_precision_loss, reason = "a small count of points")]
        let f = i as f64 / (points - 1) as f64;
        let bound = (start + f * (end - start)).clamp(0.0, 1.0);
        let r = solve_on(spec, &m, objectives, bound, "sweep")?;
        let chosen = r.chosen.as_ref().filter(|_| r.feasible);
        out.push(ParetoPoint {
            bound,
            feasible: r.feasible,
            lp_reach: r.attempts.first().map(|a| a.lp.reach),
            reach: chosen.map(|a| a.recheck.reach),
            unsafe_probability: chosen.map(|a| a.recheck.unsafe_probability),
            randomised_states: chosen.map(|a| a.lp.randomised_states),
        });
    }
    Ok(ParetoReport {
        spec: spec.model.name.clone(),
        states: m.num_states(),
        goal: objectives.goal.clone(),
        unsafe_label: objectives.unsafe_label.clone(),
        min_unsafe: lo.unsafe_prob,
        max_useful_bound: hi.unsafe_prob,
        points: out,
    })
}

/// The front as an SVG picture: `P(F unsafe)` across, reach up; the LP's optimum per bound as
/// a line, each re-checked policy as a dot at (its proven unsafe upper bound, its proven reach
/// lower bound). Byte-stable for the same report.
pub fn svg(r: &ParetoReport) -> String {
    use crate::svg::canvas::{self, Canvas, Fixed};
    let (w, h, left, bottom, top, right) = (520.0, 380.0, 60.0, 50.0, 30.0, 20.0);
    let x_max = r.points.iter().map(|p| p.bound).fold(r.max_useful_bound, f64::max).max(1e-9);
    let sx = |x: f64| left + (x / x_max).clamp(0.0, 1.0) * (w - left - right);
    let sy = |y: f64| h - bottom - y.clamp(0.0, 1.0) * (h - bottom - top);
    let mut c = Canvas::new(&[
        ("width", &w),
        ("height", &h),
        ("viewBox", &format!("0 0 {w} {h}")),
        ("font-family", &"sans-serif"),
        ("font-size", &11),
    ]);
    c.line(&canvas::rect(&0, &0, &w, &h, &[("fill", &"white")]));
    let title = format!("{}: P(!{u} U {g}) against P(F {u})", r.spec, u = r.unsafe_label, g = r.goal);
    c.line(&canvas::text(&left, &18, &[], &canvas::escape(&title)));
    let axis = canvas::points([(left, top), (left, h - bottom), (w - right, h - bottom)], 1);
    c.line(&canvas::element("polyline", &[("points", &axis), ("fill", &"none"), ("stroke", &"black")]));
    for k in 0..=4 {
        let f = f64::from(k) / 4.0;
        let (x, y) = (sx(f * x_max), sy(f));
        c.line(&canvas::text(&Fixed(x - 12.0, 1), &Fixed(h - bottom + 16.0, 1), &[], &format!("{:.3}", f * x_max)));
        c.line(&canvas::text(&Fixed(left - 40.0, 1), &Fixed(y + 4.0, 1), &[], &format!("{f:.2}")));
    }
    c.line(&canvas::text(&Fixed(w / 2.0 - 40.0, 1), &Fixed(h - 12.0, 1), &[], &canvas::escape(&format!("P(F {})", r.unsafe_label))));
    c.line(&canvas::text(&12, &Fixed(top - 8.0, 1), &[], &canvas::escape(&format!("P(!{} U {})", r.unsafe_label, r.goal))));
    let lp_line = canvas::points(r.points.iter().filter_map(|p| p.lp_reach.map(|v| (sx(p.bound), sy(v)))), 2);
    c.line(&canvas::element("polyline", &[("points", &lp_line), ("fill", &"none"), ("stroke", &"#1f77b4"), ("stroke-width", &1.5)]));
    for p in &r.points {
        if let (Some(reach), Some(u)) = (&p.reach, &p.unsafe_probability) {
            let (cx, cy) = (Fixed(sx(u.upper), 2), Fixed(sy(reach.lower), 2));
            c.line(&canvas::element("circle", &[("cx", &cx), ("cy", &cy), ("r", &3), ("fill", &"#d62728")]));
        }
    }
    c.line(&canvas::text(&Fixed(w - 210.0, 1), &Fixed(h - bottom - 30.0, 1), &[("fill", &"#1f77b4")], "line: LP optimum per bound"));
    c.line(&canvas::text(&Fixed(w - 210.0, 1), &Fixed(h - bottom - 16.0, 1), &[("fill", &"#d62728")], "dots: re-checked policies"));
    c.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "spec tiny\ndelta 0.01\nstate x: int in [0, 5] init 0\naction step, jump, quit\n\
        transitions {\n  [step] x < 3 -> 0.9: (x' = x + 1) + 0.05: (x' = x) + 0.05: (x' = 4)\n  \
        [jump] x < 3 -> 0.8: (x' = 3) + 0.2: (x' = 4)\n  [quit] x < 3 -> (x' = 5)\n  [] x >= 3 -> true\n}\n\
        unsafe crash: x == 4\ngoal home: x == 3\n";

    fn spec() -> Spec {
        Spec::from_source("tiny.safe", TINY.to_string()).unwrap()
    }

    #[test]
    fn a_constrained_optimum_is_rechecked_soundly() {
        let s = spec();
        for bound in [0.0, 0.05, 0.1, 0.15, 0.2, 1.0] {
            let r = constrained(&s, &Objectives::default(), bound, "--bound").unwrap();
            assert!(r.feasible, "bound {bound}: {r:?}");
            let a = r.chosen.as_ref().unwrap();
            assert!(a.recheck.unsafe_probability.upper <= bound, "bound {bound}: {a:?}");
            assert!((a.recheck.reach.estimate() - a.lp.reach).abs() < 1e-5, "bound {bound}: {a:?}");
            // The LP's reach is an upper bound on any policy's, the re-checked one a lower.
            assert!(a.recheck.reach.lower <= a.lp.reach + 1e-6, "bound {bound}: {a:?}");
            assert!(!r.policy.is_empty());
        }
        // Unconstrained: step three times, each 0.9 forward (0.05 retry), risk 0.05 per try.
        let r = constrained(&s, &Objectives::default(), 1.0, "--bound").unwrap();
        let reach = r.chosen.unwrap().recheck.reach.estimate();
        assert!((reach - (0.9f64 / 0.95).powi(3)).abs() < 1e-6, "{reach}");
    }

    /// A shortcut that crashes with probability 0.1, a slow route that gets stuck half the
    /// time, and waiting: the front is exactly `0.5 + 4b` for `b ≤ 0.1`, and at `b = 0.1` the
    /// optimum is the deterministic shortcut, whose unsafe probability is exactly the bound.
    const SHORTCUT: &str = "spec shortcut\ndelta 0.01\nstate s: int in [0, 3] init 0\naction risky, slow, wait\n\
        transitions {\n  [risky] s == 0 -> 0.9: (s' = 1) + 0.1: (s' = 2)\n  [slow] s == 0 -> 0.5: (s' = 1) + 0.5: (s' = 3)\n  \
        [wait] s == 0 -> true\n  [] s > 0 -> true\n}\nunsafe crash: s == 2\ngoal home: s == 1\n";

    #[test]
    fn an_attained_bound_is_proven_exactly() {
        let s = Spec::from_source("shortcut.safe", SHORTCUT.to_string()).unwrap();
        let r = constrained(&s, &Objectives::default(), 0.1, "--bound").unwrap();
        assert!(r.feasible, "{r:?}");
        let a = r.chosen.as_ref().unwrap();
        // The optimum itself, not the retry with a larger margin (0.8996).
        assert!(a.recheck.exact, "{a:?}");
        assert_eq!(a.margin, ConstrainedSettings::default().margin, "{r:?}");
        assert_eq!(a.recheck.reach.status, safespec_verifier::solve::Status::Exact);
        assert_eq!(a.recheck.reach.value, Some(0.9));
        assert!(a.recheck.reach.lower <= 0.9 && 0.9 <= a.recheck.reach.upper);
        assert_eq!(a.recheck.unsafe_probability.value, Some(0.1));
        assert_eq!(a.recheck.holds, Some(true));
        let start = r.policy.iter().find(|row| row.state.get("s") == Some(&serde_json::Value::from(0))).unwrap();
        assert_eq!(start.action, serde_json::Value::String("risky".into()));
        // The float re-check alone cannot prove it: its outward-rounded bound is above 0.1.
        let m = build_mdp(&s).unwrap();
        let unsafe_set = m.label("unsafe").unwrap().to_vec();
        let (t, _) = policy::parse_json(&serde_json::to_string(&r.policy).unwrap(), &m).unwrap();
        let float = policy::check(&m, &t, &unsafe_set, 0.1, &Objectives::default().solve).unwrap();
        assert_ne!(float.holds, Some(true), "{float:?}");
        // A bound just below the attained one is not proven by the exact check (it is exact,
        // not lenient): the LP's randomised policy below it is taken instead.
        let r = constrained(&s, &Objectives::default(), 0.099_999_9, "--bound").unwrap();
        assert!(r.feasible);
        let a = r.chosen.as_ref().unwrap();
        assert!(a.recheck.unsafe_probability.upper <= 0.099_999_9, "{a:?}");
        // The front's ends are the extreme policies' proven figures: 0 and exactly 0.1, with
        // reach 0.5 and 0.9 (not the LP's 0.0999… and a retry's 0.8996).
        let front = pareto(&s, &Objectives::default(), 3).unwrap();
        let ends = [front.points.first().unwrap(), front.points.last().unwrap()];
        assert_eq!(ends.map(|p| p.bound), [0.0, 0.1], "{front:?}");
        let reach = ends.map(|p| p.reach.unwrap());
        assert!((reach[0].lower - 0.5).abs() < 1e-9, "{front:?}");
        assert_eq!((reach[1].status, reach[1].value), (safespec_verifier::solve::Status::Exact, Some(0.9)), "{front:?}");
        // Against the exact front 0.5 + 4b elsewhere; the float re-check decides those.
        for b in [0.0, 0.01, 0.05] {
            let r = constrained(&s, &Objectives::default(), b, "--bound").unwrap();
            let a = r.chosen.as_ref().unwrap();
            assert!(!a.recheck.exact, "bound {b}: {a:?}");
            assert!(a.recheck.reach.lower <= 0.5 + 4.0 * b + 1e-9, "bound {b}: {a:?}");
            assert!(a.recheck.reach.lower >= 0.5 + 4.0 * b - 1e-5, "bound {b}: {a:?}");
        }
    }

    #[test]
    fn the_recheck_follows_the_lps_commands_when_actions_share_a_name() {
        // The shortcut's two routes as two commands of one action `go` (an imported PRISM
        // model's unlabelled commands look like this): by name a policy cannot tell them apart,
        // so the re-check is built from the LP's choices.
        let src = "spec shared\ndelta 0.01\nstate s: int in [0, 3] init 0\naction go\ntransitions {\n  \
            [go] s == 0 -> 0.9: (s' = 1) + 0.1: (s' = 2)\n  [go] s == 0 -> 0.5: (s' = 1) + 0.5: (s' = 3)\n  [] s > 0 -> true\n}\n\
            unsafe crash: s == 2\ngoal home: s == 1\n";
        let s = Spec::from_source("shared.safe", src.to_string()).unwrap();
        for (b, reach) in [(0.05, 0.7), (0.1, 0.9)] {
            let r = constrained(&s, &Objectives::default(), b, "--bound").unwrap();
            assert!(r.feasible, "bound {b}: {r:?}");
            assert_eq!(r.ambiguous_states, 1, "bound {b}");
            let a = r.chosen.as_ref().unwrap();
            assert!((a.recheck.reach.lower - reach).abs() < 1e-5, "bound {b}: {a:?}");
            assert!(a.recheck.unsafe_probability.upper <= b, "bound {b}: {a:?}");
        }
    }

    #[test]
    fn a_policy_file_round_trips_through_verify() {
        let s = spec();
        let r = constrained(&s, &Objectives::default(), 0.1, "--bound").unwrap();
        let text = serde_json::to_string(&r.policy).unwrap();
        let m = build_mdp(&s).unwrap();
        let (t, unreachable) = policy::parse_json(&text, &m).unwrap();
        assert_eq!(unreachable, 0);
        let unsafe_set = m.label("unsafe").unwrap().to_vec();
        let check = policy::check(&m, &t, &unsafe_set, 0.1, &SolveOptions::default()).unwrap();
        assert_eq!(check.holds, Some(true));
    }

    #[test]
    fn risk_after_a_non_absorbing_goal_is_caught_by_the_recheck() {
        // The LP stops runs at the goal (reach 0.9, unsafe 0.1 before it), but the goal state
        // x = 1 goes on to crash with probability 0.5: Pmax(F unsafe) = 0.55 on the model.
        let src = "spec leaky\ndelta 0.01\nstate x: int in [0, 3] init 0\naction a, b\ntransitions {\n  \
            [a] x == 0 -> 0.9: (x' = 1) + 0.1: (x' = 2)\n  [b] x == 1 -> 0.5: (x' = 2) + 0.5: (x' = 3)\n  [] x >= 2 -> true\n}\n\
            unsafe crash: x == 2\ngoal home: x == 1\n";
        let s = Spec::from_source("leaky.safe", src.to_string()).unwrap();
        let r = constrained(&s, &Objectives::default(), 0.2, "--bound").unwrap();
        assert!(!r.feasible, "{r:?}");
        let a = r.attempts.first().unwrap();
        assert!((a.lp.unsafe_probability - 0.1).abs() < 1e-6);
        assert!((a.recheck.unsafe_probability.lower - 0.55).abs() < 1e-6, "{a:?}");
        assert_eq!(a.recheck.holds, Some(false));
        assert!(r.policy.is_empty(), "no policy is offered when none is proven");
    }

    #[test]
    fn bad_labels_and_bounds_are_errors_and_unmeetable_bounds_outcomes() {
        let s = spec();
        let o = Objectives { goal: "nowhere".into(), ..Objectives::default() };
        assert!(matches!(constrained(&s, &o, 0.1, "--bound"), Err(Error::ConstrainedLabel { .. })));
        assert!(constrained(&s, &Objectives::default(), 1.5, "--bound").is_err());
        let front = pareto(&s, &Objectives::default(), 5).unwrap();
        assert_eq!(front.points.len(), 5);
        assert!(front.points.iter().all(|p| p.feasible));
        let reach: Vec<f64> = front.points.iter().map(|p| p.lp_reach.unwrap()).collect();
        assert!(reach.windows(2).all(|w| w[1] >= w[0] - 1e-9), "{reach:?}");
        let picture = svg(&front);
        assert!(picture.starts_with("<svg") && picture.contains("circle"));
        assert_eq!(picture, svg(&pareto(&s, &Objectives::default(), 5).unwrap()), "deterministic");
    }
}
