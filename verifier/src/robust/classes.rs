//! Robust safety classes and shields of an interval MDP: the seed's classes
//! ([`crate::classes`]) against the worst parameters, nature adversarial to safety in the
//! uncoupled semantics (which over-approximates every fixed parameter vector of the box).
//!
//! A state is **unsafe** when it is labelled unsafe or the robust upper bound of
//! `Pmin(F unsafe)` (best scheduler, worst nature) is at least `1 − δ`; **critical** when some
//! action enters an unsafe-class state with worst-case probability `> δ`; **safe** otherwise.
//! Every shield is reported with its robust worst case — `Pmax(F unsafe)` of the interval MDP
//! restricted to its allowed actions, nature maximising — so a shield that meets the bound
//! meets it for every parameter value in the box; the rules only propose candidates.

use super::{inner, robust_reach, IntervalModel, RobustOptions};
use crate::classes::{Class, ShieldReport};
use crate::solve::Reach;
use safespec_compiler::mdp::interval::Intervals;
use safespec_compiler::mdp::{Mdp, OptDir};

/// The interval MDP restricted to the choices with `keep[c]` (a state left without any keeps
/// all of its choices, as [`Mdp::restrict`] does): the structure, its intervals, and how many
/// states kept all choices for that reason.
#[expect(clippy::indexing_slicing, reason = "keep has one flag per choice; transitions index the interval arrays")]
pub fn restrict(m: &IntervalModel<'_>, keep: &[bool]) -> (Mdp, Intervals, usize) {
    let (sub, stranded) = m.mdp.restrict(keep);
    let mut iv = Intervals { lower: Vec::with_capacity(sub.num_transitions()), upper: Vec::with_capacity(sub.num_transitions()) };
    // The same order as `Mdp::restrict`: per state, its kept choices (all when none is kept).
    for s in 0..m.mdp.num_states() {
        let any = m.mdp.choices(s).any(|c| keep[c]);
        for c in m.mdp.choices(s) {
            if any && !keep[c] {
                continue;
            }
            let tr = m.mdp.transitions(c);
            iv.lower.extend_from_slice(&m.intervals.lower[tr.clone()]);
            iv.upper.extend_from_slice(&m.intervals.upper[tr]);
        }
    }
    (sub, iv, stranded)
}

/// A shield's robust report: the worst case over the schedulers it allows and the parameters
/// (uncoupled, nature maximising `Pmax(F unsafe)`), and the best reach-avoid value it leaves
/// against nature minimising it.
#[expect(clippy::too_many_arguments, reason = "mirrors classes::evaluate")]
pub fn evaluate(
    m: &IntervalModel<'_>,
    name: &str,
    rule: String,
    allowed: Vec<bool>,
    unsafe_set: &[bool],
    goal: Option<&[bool]>,
    bound: f64,
    opts: &RobustOptions,
) -> ShieldReport {
    let (sub, iv, stranded) = restrict(m, &allowed);
    let rm = IntervalModel { mdp: &sub, intervals: &iv };
    let worst =
        robust_reach(&rm, &Reach { stay: None, target: unsafe_set, opt: OptDir::Max }, OptDir::Max, None, opts).over_initial(&sub, true);
    let best_ra = goal.map(|g| {
        let stay: Vec<bool> = unsafe_set.iter().map(|u| !u).collect();
        robust_reach(&rm, &Reach { stay: Some(&stay), target: g, opt: OptDir::Max }, OptDir::Min, None, opts).over_initial(&sub, false)
    });
    let n_allowed = allowed.iter().filter(|&&a| a).count();
    ShieldReport {
        name: name.into(),
        rule,
        allowed_choices: n_allowed,
        blocked_choices: allowed.len() - n_allowed,
        stranded_states: stranded,
        meets_bound: worst.upper <= bound,
        worst_pmax_unsafe: worst,
        best_reach_avoid: best_ra,
        threshold: None,
        allowed,
    }
}

/// Robust classes, values and shields.
#[derive(Debug, Clone)]
pub struct RobustClassification {
    /// Class per state.
    pub classes: Vec<Class>,
    /// Per state, the robust upper bound of `Pmin(F unsafe)` (worst nature).
    pub pmin_upper: Vec<f64>,
    /// Per choice, the worst-case probability of entering an unsafe-class state.
    pub one_step_risk: Vec<f64>,
    /// The bound the shields must meet.
    pub bound: f64,
    /// Shields, most restrictive first; the last is the most permissive threshold shield that
    /// meets the bound (if any does).
    pub shields: Vec<ShieldReport>,
    /// The unrestricted model's robust figures.
    pub unshielded: ShieldReport,
}

/// Classify every state of the interval MDP against the worst parameters and build the
/// shields (see the module docs).
#[expect(clippy::indexing_slicing, reason = "per-state and per-choice vectors of the model; owners are states")]
pub fn classify(
    m: &IntervalModel<'_>,
    unsafe_set: &[bool],
    goal: Option<&[bool]>,
    delta: f64,
    bound: f64,
    opts: &RobustOptions,
) -> RobustClassification {
    let mdp = m.mdp;
    let n = mdp.num_states();
    let pmin = robust_reach(m, &Reach { stay: None, target: unsafe_set, opt: OptDir::Min }, OptDir::Max, None, opts);
    let is_unsafe: Vec<bool> = (0..n).map(|s| unsafe_set[s] || pmin.upper[s] >= 1.0 - delta).collect();
    let mut order = Vec::new();
    // Worst case (nature maximising) of the expected `v` after choice `c`, proven above.
    let mut after = |c: usize, v: &[f64]| {
        let tr = mdp.transitions(c);
        let vals: Vec<f64> = mdp.succ[tr.clone()].iter().map(|&t| v[t as usize]).collect();
        inner(&m.intervals.lower[tr.clone()], &m.intervals.upper[tr], &vals, OptDir::Max, &mut order).upper
    };
    let unsafe_v: Vec<f64> = is_unsafe.iter().map(|&u| if u { 1.0 } else { 0.0 }).collect();
    let one_step_risk: Vec<f64> = (0..mdp.num_choices()).map(|c| after(c, &unsafe_v)).collect();
    let classes: Vec<Class> = (0..n)
        .map(|s| {
            if is_unsafe[s] {
                Class::Unsafe
            } else if mdp.choices(s).any(|c| one_step_risk[c] > delta) {
                Class::Critical
            } else {
                Class::Safe
            }
        })
        .collect();
    let owner: Vec<usize> = (0..n).flat_map(|s| mdp.choices(s).map(move |_| s)).collect();
    let u = pmin.upper.clone();
    let u_after: Vec<f64> = (0..mdp.num_choices()).map(|c| after(c, &u)).collect();
    let all = vec![true; mdp.num_choices()];
    let unshielded = evaluate(m, "none", "every action".into(), all, unsafe_set, goal, bound, opts);
    let mut shields = vec![
        evaluate(
            m,
            "one_step",
            format!("allow a if it enters an unsafe-class state with worst-case probability <= delta = {delta}"),
            (0..mdp.num_choices()).map(|c| one_step_risk[c] <= delta).collect(),
            unsafe_set,
            goal,
            bound,
            opts,
        ),
        evaluate(
            m,
            "value_preserving",
            "allow a if max over nature of sum_t P(s,a,t) * Pmin(t) <= Pmin(s), Pmin against the worst parameters".into(),
            (0..mdp.num_choices()).map(|c| u_after[c] <= u[owner[c]] * (1.0 + 1e-12) + 1e-15).collect(),
            unsafe_set,
            goal,
            bound,
            opts,
        ),
    ];
    // h = 1 - Pmax(!unsafe U goal) against the worst parameters: allowing the actions that
    // keep it (worst nature) keeps the best reach-avoid value.
    let mut potentials: Vec<(&str, Vec<f64>, Vec<f64>)> = vec![("pmin", u.clone(), u_after.clone())];
    if let Some(g) = goal {
        let stay: Vec<bool> = unsafe_set.iter().map(|x| !x).collect();
        let value = robust_reach(m, &Reach { stay: Some(&stay), target: g, opt: OptDir::Max }, OptDir::Min, None, opts);
        let h: Vec<f64> = value.lower.iter().map(|l| 1.0 - l).collect();
        let h_after: Vec<f64> = (0..mdp.num_choices()).map(|c| after(c, &h)).collect();
        shields.push(evaluate(
            m,
            "goal_preserving",
            "allow a if min over nature of sum_t P(s,a,t) * V(t) >= V(s), V = Pmax(!unsafe U goal) against the worst parameters".into(),
            (0..mdp.num_choices()).map(|c| h_after[c] <= h[owner[c]] * (1.0 + 1e-9) + 1e-12).collect(),
            unsafe_set,
            goal,
            bound,
            opts,
        ));
        potentials.push(("reach_avoid", h, h_after));
    }
    // The most permissive threshold relaxation of each potential's rule whose robust worst
    // case still meets the bound (bisection over the candidate thresholds).
    let mut best: Option<ShieldReport> = None;
    for (potential_name, pot, pot_after) in &potentials {
        let mut thresholds: Vec<f64> = pot_after.iter().copied().filter(|v| v.is_finite()).collect();
        thresholds.push(0.0);
        thresholds.sort_unstable_by(f64::total_cmp);
        thresholds.dedup();
        let shield_at = |theta: f64| -> Vec<bool> {
            (0..mdp.num_choices()).map(|c| pot_after[c] <= pot[owner[c]].max(theta) * (1.0 + 1e-9) + 1e-12).collect()
        };
        let (mut lo, mut hi) = (0usize, thresholds.len());
        for _ in 0..24 {
            if lo >= hi {
                break;
            }
            let mid = lo + (hi - lo) / 2;
            let theta = thresholds[mid];
            let rep = evaluate(m, "most_permissive", String::new(), shield_at(theta), unsafe_set, goal, bound, opts);
            if rep.meets_bound {
                let rule = format!(
                    "allow a if max over nature of sum_t P(s,a,t) * h(t) <= max(h(s), theta = {theta}), h = {potential_name} against the worst parameters; largest theta whose robust worst case meets the bound"
                );
                let cand = ShieldReport { threshold: Some(theta), rule, ..rep };
                let key = |r: &ShieldReport| (r.best_reach_avoid.map_or(0.0, |q| q.lower), r.allowed_choices);
                if best.as_ref().is_none_or(|b| key(&cand).0 > key(b).0 || (key(&cand).0 == key(b).0 && key(&cand).1 > key(b).1)) {
                    best = Some(cand);
                }
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
    }
    if let Some(b) = best {
        shields.push(b);
    }
    RobustClassification { classes, pmin_upper: pmin.upper, one_step_risk, bound, shields, unshielded }
}

/// The recommended shield: among those meeting the bound, the best reach-avoid lower bound,
/// then the most allowed choices (the first on ties).
pub fn recommended(c: &RobustClassification) -> Option<&ShieldReport> {
    let key = |r: &ShieldReport| r.best_reach_avoid.map_or(0.0, |q| q.lower);
    c.shields.iter().filter(|s| s.meets_bound).fold(None, |best: Option<&ShieldReport>, s| match best {
        Some(b) if key(s) < key(b) || (key(s) == key(b) && s.allowed_choices <= b.allowed_choices) => Some(b),
        _ => Some(s),
    })
}
