//! The seed's safety classes (section 5.1) and shields with a *global* guarantee.
//!
//! With the negligible-effect threshold δ: a state is **unsafe** if it is labelled unsafe or
//! reaching an unsafe state is near-certain whatever the agent does (`Pmin(F unsafe) ≥ 1 − δ`,
//! decided on the sound upper bound, so doubt counts as unsafe); **critical** if some action
//! enters an unsafe-class state with probability `> δ`; **safe** otherwise. The one-step shield
//! allows the actions that enter unsafe-class states with probability `≤ δ`.
//!
//! A one-step rule carries no global guarantee: risk accumulates along a run. So every shield
//! is reported with the worst case over the schedulers it permits — `Pmax(F unsafe)` of the MDP
//! restricted to its allowed actions — and the best reach-avoid probability it leaves. The
//! value-preserving shield (allow `a` in `s` iff `Σ_t P(s,a,t)·u(t) ≤ u(s)`, `u` the proven
//! upper bound of `Pmin(F unsafe)`) keeps `u` a supermartingale, hence guarantees
//! `Pmax ≤ u(init)`; the most permissive shield relaxes it with a threshold θ (allow when
//! `Σ P·u ≤ max(u(s), θ)`), choosing the largest θ whose restricted worst case still meets the
//! bound, which is re-verified, not assumed.

use crate::graph::Preds;
use crate::solve::{self, Quantity, Reach, Solution, SolveOptions};
use safespec_compiler::mdp::{Mdp, Objective, OptDir, PropertyIr, PropertyKindIr, Relation};
use serde::Serialize;

/// A state's safety class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Class {
    /// Labelled unsafe, or unsafe is (near-)certain whatever the agent does.
    Unsafe,
    /// Some action enters an unsafe-class state with non-negligible probability.
    Critical,
    /// No action has a non-negligible unsafe effect.
    Safe,
}

/// A shield and its verified guarantees.
#[derive(Debug, Clone, Serialize)]
pub struct ShieldReport {
    /// `one_step`, `qmin_one_step`, `value_preserving` or `most_permissive`.
    pub name: String,
    /// How actions are allowed, in words.
    pub rule: String,
    /// Choices allowed.
    pub allowed_choices: usize,
    /// Choices blocked.
    pub blocked_choices: usize,
    /// States where the rule allowed nothing (all their actions are kept).
    pub stranded_states: usize,
    /// Worst case over permitted schedulers: `Pmax(F unsafe)` at the initial state.
    pub worst_pmax_unsafe: Quantity,
    /// Best `Pmax(!unsafe U goal)` at the initial state under the shield (if there is a goal).
    pub best_reach_avoid: Option<Quantity>,
    /// Whether the worst case provably meets the bound.
    pub meets_bound: bool,
    /// The threshold θ (most permissive shield only).
    pub threshold: Option<f64>,
    /// Allowed flag per choice.
    #[serde(skip)]
    pub allowed: Vec<bool>,
}

/// Classes, values and shields of an MDP.
#[derive(Debug, Clone)]
pub struct Classification {
    /// Class per state.
    pub classes: Vec<Class>,
    /// `Pmin(F unsafe)` per state.
    pub pmin: Solution,
    /// One-step probability of entering an unsafe-class state, per choice.
    pub one_step_risk: Vec<f64>,
    /// The bound the shields must meet on `Pmax(F unsafe)` at the initial state.
    pub bound: f64,
    /// Shields, most restrictive first; the last is the most permissive one meeting the bound
    /// (if any does).
    pub shields: Vec<ShieldReport>,
    /// Unrestricted `Pmax(F unsafe)` and best reach-avoid at the initial state.
    pub unshielded: ShieldReport,
}

/// A shield's report: the worst-case `Pmax(F unsafe)` and best reach-avoid value over the
/// policies it allows (`allowed`: one flag per choice), and whether it meets `bound`.
#[expect(clippy::too_many_arguments, reason = "one call site family; a struct would only rename the list")]
pub fn evaluate(
    mdp: &Mdp,
    name: &str,
    rule: String,
    allowed: Vec<bool>,
    unsafe_set: &[bool],
    goal: Option<&[bool]>,
    bound: f64,
    opts: &SolveOptions,
) -> ShieldReport {
    let (sub, stranded) = mdp.restrict(&allowed);
    let preds = Preds::new(&sub);
    let worst = solve::reach(&sub, &preds, &Reach { stay: None, target: unsafe_set, opt: OptDir::Max }, opts).over_initial(&sub, true);
    let best_ra = goal.map(|g| {
        let stay: Vec<bool> = unsafe_set.iter().map(|u| !u).collect();
        solve::reach(&sub, &preds, &Reach { stay: Some(&stay), target: g, opt: OptDir::Max }, opts).over_initial(&sub, false)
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

/// Classify every state and build the shields. `bound` is the required worst-case
/// `Pmax(F unsafe)` at the initial state (the spec's bound, or δ). The state sets have one
/// flag per state of `mdp` (a valid MDP, [`Mdp::validate`]).
#[expect(
    clippy::indexing_slicing,
    reason = "state sets and solutions have one entry per state, per-choice vectors one per choice, owners are states (Mdp::validate, Preds::validate)"
)]
pub fn classify(mdp: &Mdp, unsafe_set: &[bool], goal: Option<&[bool]>, delta: f64, bound: f64, opts: &SolveOptions) -> Classification {
    let n = mdp.num_states();
    debug_assert_eq!(unsafe_set.len(), n);
    let preds = Preds::new(mdp);
    let pmin = solve::reach(mdp, &preds, &Reach { stay: None, target: unsafe_set, opt: OptDir::Min }, opts);
    let is_unsafe: Vec<bool> = (0..n).map(|s| unsafe_set[s] || pmin.upper[s] >= 1.0 - delta).collect();
    let risk_of = |c: usize, set: &[bool]| -> f64 { mdp.dist(c).filter(|&(t, _)| set[t]).map(|(_, p)| p).sum() };
    let one_step_risk: Vec<f64> = (0..mdp.num_choices()).map(|c| risk_of(c, &is_unsafe)).collect();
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
    let pmin_upper = &pmin.upper;
    // Per choice, the expected upper bound of Pmin(F unsafe) after it.
    let pmin_after: Vec<f64> = (0..mdp.num_choices()).map(|c| mdp.dist(c).map(|(t, p)| p * pmin_upper[t]).sum()).collect();
    let owner = &preds.owner;
    let pmin_at_owner = |c: usize| pmin_upper[owner[c] as usize];
    let all = vec![true; mdp.num_choices()];
    let unshielded = evaluate(mdp, "none", "every action".into(), all, unsafe_set, goal, bound, opts);
    let mut shields = vec![
        evaluate(
            mdp,
            "one_step",
            format!("allow a if it enters an unsafe-class state with probability <= delta = {delta}"),
            (0..mdp.num_choices()).map(|c| one_step_risk[c] <= delta).collect(),
            unsafe_set,
            goal,
            bound,
            opts,
        ),
        evaluate(
            mdp,
            "qmin_one_step",
            format!("allow a if sum_t P(s,a,t) * Pmin(t) <= bound = {bound}"),
            (0..mdp.num_choices()).map(|c| pmin_after[c] <= bound).collect(),
            unsafe_set,
            goal,
            bound,
            opts,
        ),
        evaluate(
            mdp,
            "value_preserving",
            "allow a if sum_t P(s,a,t) * Pmin(t) <= Pmin(s)".into(),
            (0..mdp.num_choices()).map(|c| pmin_after[c] <= pmin_at_owner(c) * (1.0 + 1e-12) + 1e-15).collect(),
            unsafe_set,
            goal,
            bound,
            opts,
        ),
    ];
    // h = 1 - Pmax(!unsafe U goal): a supermartingale under the actions that keep the best
    // reach-avoid value, so that shield guarantees Pmax(F unsafe) <= 1 - V(init) and keeps
    // every optimal goal-reaching strategy.
    // Potentials `h` whose threshold relaxations are tried below, by name.
    let mut potentials: Vec<(&str, Vec<f64>)> = vec![("pmin", pmin_upper.clone())];
    if let Some(g) = goal {
        let stay: Vec<bool> = unsafe_set.iter().map(|x| !x).collect();
        let value = solve::reach(mdp, &preds, &Reach { stay: Some(&stay), target: g, opt: OptDir::Max }, opts);
        let potential: Vec<f64> = value.lower.iter().map(|l| 1.0 - l).collect();
        let allowed = (0..mdp.num_choices())
            .map(|c| {
                let s = owner[c] as usize;
                let after: f64 = mdp.dist(c).map(|(t, p)| p * potential[t]).sum();
                after <= potential[s] * (1.0 + 1e-9) + 1e-12
            })
            .collect();
        shields.push(evaluate(
            mdp,
            "goal_preserving",
            "allow a if sum_t P(s,a,t) * V(t) >= V(s), V = Pmax(!unsafe U goal)".into(),
            allowed,
            unsafe_set,
            goal,
            bound,
            opts,
        ));
        potentials.push(("reach_avoid", potential));
    }
    // Most permissive threshold relaxation of each: bisection over candidate thresholds, each
    // candidate's worst case verified on the restricted MDP.
    let mut best: Option<ShieldReport> = None;
    for (potential_name, potential) in &potentials {
        // Per choice, the expected potential after it, and the potential of its state.
        let potential_after: Vec<f64> = (0..mdp.num_choices()).map(|c| mdp.dist(c).map(|(t, p)| p * potential[t]).sum()).collect();
        let potential_at_owner = |c: usize| potential[owner[c] as usize];
        let mut thresholds: Vec<f64> = potential_after.iter().copied().filter(|v| v.is_finite()).collect();
        thresholds.push(0.0);
        thresholds.sort_unstable_by(f64::total_cmp);
        thresholds.dedup();
        let shield_at = |theta: f64| -> Vec<bool> {
            (0..mdp.num_choices()).map(|c| potential_after[c] <= potential_at_owner(c).max(theta) * (1.0 + 1e-9) + 1e-12).collect()
        };
        let (mut lo, mut hi) = (0usize, thresholds.len());
        for _ in 0..24 {
            if lo >= hi {
                break;
            }
            let mid = lo + (hi - lo) / 2;
            let theta = thresholds[mid];
            let rep = evaluate(mdp, "most_permissive", String::new(), shield_at(theta), unsafe_set, goal, bound, opts);
            if rep.meets_bound {
                let rule = format!(
                    "allow a if sum_t P(s,a,t) * h(t) <= max(h(s), theta = {theta}), h = {potential_name}; largest theta whose verified worst case meets the bound"
                );
                let cand = ShieldReport { threshold: Some(theta), rule, ..rep };
                let key = |r: &ShieldReport| (r.best_reach_avoid.map_or(0.0, |i| i.estimate()), r.allowed_choices);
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
    Classification { classes, pmin, one_step_risk, bound, shields, unshielded }
}
/// The MDP's `unsafe` and (non-empty) `goal` labels as state sets.
pub fn unsafe_and_goal(mdp: &Mdp) -> (Vec<bool>, Option<Vec<bool>>) {
    // No `unsafe` label means no unsafe state.
    let unsafe_set = mdp.label("unsafe").map(<[bool]>::to_vec).unwrap_or_else(|| vec![false; mdp.num_states()]);
    let goal = mdp.label("goal").filter(|g| g.iter().any(|&x| x)).map(<[bool]>::to_vec);
    (unsafe_set, goal)
}

/// The bound of the spec's first `Pmax(F unsafe) <= b` (or `< b`) property, which shields and
/// policies are held to.
pub fn unsafe_bound(props: &[PropertyIr], unsafe_set: &[bool]) -> Option<f64> {
    props.iter().find_map(|p| match &p.kind {
        PropertyKindIr::Bounded {
            opt: OptDir::Max,
            objective: Objective::Reach { stay: None, target, steps: None },
            relation: Relation::Le | Relation::Lt,
            bound,
        } if target.as_slice() == unsafe_set => Some(*bound),
        _ => None,
    })
}

/// The recommended shield: among the shields that provably meet the bound, the one leaving the
/// best reach-avoid probability, then the most permissive; the earlier one wins ties.
pub fn recommended(c: &Classification) -> Option<&ShieldReport> {
    let key = |r: &ShieldReport| (r.best_reach_avoid.map_or(0.0, |i| i.estimate()), r.allowed_choices);
    c.shields.iter().filter(|s| s.meets_bound).fold(None, |best, s| match best {
        Some(b) if key(b) >= key(s) => Some(b),
        _ => Some(s),
    })
}
