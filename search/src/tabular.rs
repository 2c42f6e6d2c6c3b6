//! Safe policy search for discrete specs (`policy tabular`): a deterministic table state →
//! choice, improved by *safe policy-improvement steps*.
//!
//! The objective is the reach-avoid probability `P(¬unsafe U goal)` of the table from the
//! initial states (their mean), computed on the Markov chain the table induces (value
//! iteration from 0, which converges to the least fixed point, i.e. the true probability).
//! One step is the discrete analogue of the QP step: every state whose best one-step
//! alternative `Q(s, c) = Σ P(c, s') V(s')` beats its current choice by more than 1e-12 is a
//! candidate switch; the switches, ordered by gain, form the step. The caller's *true* safety
//! check (for the CLI: the verifier's exact `Pmax(F unsafe) <= bound` on the induced model)
//! decides; a rejected step is shrunk by keeping the first half of its switches, and so on
//! down to a single switch. A step that fails the check, or does not improve the objective,
//! is never taken.

use super::SearchError;
use safespec_compiler::mdp::Mdp;

/// Settings of a tabular search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TabularSettings {
    /// Improvement steps attempted.
    pub iterations: u32,
}

/// One step.
#[derive(Debug, Clone, PartialEq)]
pub struct TabularIteration {
    /// The objective before the step.
    pub objective: f64,
    /// Candidate switches of the full step.
    pub candidates: usize,
    /// Switches taken (0 when none was).
    pub switched: usize,
    /// Times the step was halved before it passed the check.
    pub halvings: u32,
    /// Whether a step was taken.
    pub accepted: bool,
    /// `step`, `optimal` (no state can improve), or `rejected` (no shrunk step passed).
    pub status: &'static str,
}

/// The result.
#[derive(Debug, Clone, PartialEq)]
pub struct TabularReport {
    /// Per step.
    pub iterations: Vec<TabularIteration>,
    /// Final table: the chosen choice index (into the MDP's choices) per state.
    pub table: Vec<usize>,
    /// Final objective.
    pub objective: f64,
}

/// `P(¬unsafe U goal)` per state under `table` (one choice per state).
pub fn reach_avoid(mdp: &Mdp, table: &[usize], unsafe_set: &[bool], goal: &[bool]) -> Vec<f64> {
    let n = mdp.num_states();
    let mut v: Vec<f64> = (0..n).map(|s| if goal.get(s).copied().unwrap_or(false) { 1.0 } else { 0.0 }).collect();
    for _ in 0..100_000 {
        let mut change = 0.0f64;
        for s in 0..n {
            if goal.get(s).copied().unwrap_or(false) || unsafe_set.get(s).copied().unwrap_or(false) {
                continue;
            }
            let Some(c) = table.get(s) else { continue };
            let new: f64 = mdp.dist(*c).map(|(t, p)| p * v.get(t).copied().unwrap_or(0.0)).sum();
            if let Some(slot) = v.get_mut(s) {
                change = change.max((new - *slot).abs());
                *slot = new;
            }
        }
        if change < 1e-14 {
            break;
        }
    }
    v
}

fn mean_initial(mdp: &Mdp, v: &[f64]) -> f64 {
    let vals: Vec<f64> = mdp.initial.iter().filter_map(|s| v.get(*s as usize).copied()).collect();
    #[expect(clippy::cast_precision_loss, reason = "small counts")]
    let n = vals.len().max(1) as f64;
    vals.iter().sum::<f64>() / n
}

/// Improve `start` (one choice index per state) by safe steps; `check` is the true safety test
/// of a whole table. `start` itself must pass it.
pub fn search(
    mdp: &Mdp,
    unsafe_set: &[bool],
    goal: &[bool],
    start: Vec<usize>,
    check: &mut dyn FnMut(&[usize]) -> Result<bool, SearchError>,
    settings: TabularSettings,
) -> Result<TabularReport, SearchError> {
    let n = mdp.num_states();
    if start.len() != n || start.iter().enumerate().any(|(s, c)| !mdp.choices(s).contains(c)) {
        return Err(SearchError::Unsupported("the start table must pick one of each state's own choices".into()));
    }
    if !check(&start)? {
        return Err(SearchError::UnsafeStart("the start table fails the safety check".into()));
    }
    let mut table = start;
    let mut v = reach_avoid(mdp, &table, unsafe_set, goal);
    let mut iterations = Vec::new();
    for _ in 0..settings.iterations {
        let j0 = mean_initial(mdp, &v);
        let mut it = TabularIteration { objective: j0, candidates: 0, switched: 0, halvings: 0, accepted: false, status: "optimal" };
        // Candidate switches with their gains.
        let mut cands: Vec<(f64, usize, usize)> = Vec::new();
        for s in 0..n {
            if goal.get(s).copied().unwrap_or(false) || unsafe_set.get(s).copied().unwrap_or(false) {
                continue;
            }
            let q = |c: usize| mdp.dist(c).map(|(t, p)| p * v.get(t).copied().unwrap_or(0.0)).sum::<f64>();
            let Some(cur) = table.get(s).copied() else { continue };
            let now = q(cur);
            let best = mdp.choices(s).map(|c| (q(c), c)).fold((now, cur), |b, x| if x.0 > b.0 + 1e-12 { x } else { b });
            if best.1 != cur {
                cands.push((best.0 - now, s, best.1));
            }
        }
        cands.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        it.candidates = cands.len();
        if cands.is_empty() {
            iterations.push(it);
            break;
        }
        it.status = "rejected";
        let mut take = cands.len();
        let mut halvings = 0;
        loop {
            let mut cand = table.clone();
            for (_, s, c) in cands.iter().take(take) {
                if let Some(slot) = cand.get_mut(*s) {
                    *slot = *c;
                }
            }
            let cv = reach_avoid(mdp, &cand, unsafe_set, goal);
            if mean_initial(mdp, &cv) > j0 + 1e-15 && check(&cand)? {
                table = cand;
                v = cv;
                it.switched = take;
                it.halvings = halvings;
                it.accepted = true;
                it.status = "step";
                break;
            }
            if take == 1 {
                break;
            }
            take = take.div_ceil(2);
            halvings += 1;
        }
        let done = !it.accepted;
        iterations.push(it);
        if done {
            break;
        }
    }
    let objective = mean_initial(mdp, &v);
    Ok(TabularReport { iterations, table, objective })
}

#[cfg(test)]
mod tests {
    use super::*;
    use safespec_compiler::mdp::{build, BuildOptions};

    /// Three transient cells; `step` is slow and a little risky, `jump` fast and riskier, `quit`
    /// gives up safely (an absorbing non-goal state).
    const TINY: &str = "spec tiny\ndelta 0.01\nstate x: int in [0, 5] init 0\naction step, jump, quit\n\
        transitions {\n  [step] x < 3 -> 0.9: (x' = x + 1) + 0.05: (x' = x) + 0.05: (x' = 4)\n  \
        [jump] x < 3 -> 0.8: (x' = 3) + 0.2: (x' = 4)\n  [quit] x < 3 -> (x' = 5)\n  [] x >= 3 -> true\n}\n\
        unsafe crash: x == 4\ngoal home: x == 3\n";

    fn tiny() -> Mdp {
        let c = safespec_lang::check_source(TINY);
        let model = c.model.unwrap_or_else(|| panic!("{:?}", c.diagnostics));
        build(&model, &BuildOptions::default()).unwrap()
    }

    /// Reference: absorption probabilities into `target` by Gaussian elimination on the
    /// transient states of the chain `table` induces (independent of value iteration).
    fn absorb(m: &Mdp, table: &[usize], target: &[bool], stop: &[bool]) -> f64 {
        let n = m.num_states();
        let transient: Vec<usize> = (0..n).filter(|s| !target[*s] && !stop[*s]).collect();
        let k = transient.len();
        let idx = |s: usize| transient.iter().position(|t| *t == s);
        let mut a = vec![vec![0.0; k + 1]; k];
        for (i, s) in transient.iter().enumerate() {
            a[i][i] += 1.0;
            for (t, p) in m.dist(table[*s]) {
                if target[t] {
                    a[i][k] += p;
                } else if let Some(j) = idx(t) {
                    a[i][j] -= p;
                }
            }
        }
        for c in 0..k {
            let piv = (c..k).max_by(|x, y| a[*x][c].abs().total_cmp(&a[*y][c].abs())).unwrap();
            a.swap(c, piv);
            if a[c][c].abs() < 1e-300 {
                continue; // a closed class of non-target states: probability 0
            }
            let pivot = a[c].clone();
            for (r, row) in a.iter_mut().enumerate() {
                if r != c {
                    let f = row[c] / pivot[c];
                    for (x, p) in row.iter_mut().zip(&pivot).skip(c) {
                        *x -= f * p;
                    }
                }
            }
        }
        let s0 = m.initial[0] as usize;
        match idx(s0) {
            Some(i) if a[i][i].abs() > 1e-300 => a[i][k] / a[i][i],
            Some(_) => 0.0,
            None => f64::from(u8::from(target[s0])),
        }
    }

    fn all_tables(m: &Mdp) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new()];
        for s in 0..m.num_states() {
            out = out.into_iter().flat_map(|t| m.choices(s).map(move |c| [t.clone(), vec![c]].concat())).collect();
        }
        out
    }

    #[test]
    fn safe_steps_match_brute_force_on_a_tiny_mdp() {
        let m = tiny();
        let unsafe_set = m.label("unsafe").unwrap().to_vec();
        let goal = m.label("goal").unwrap().to_vec();
        let none = vec![false; m.num_states()];
        let quit: Vec<usize> =
            (0..m.num_states()).map(|s| m.choices(s).find(|c| m.action_name(*c) == "quit").unwrap_or(m.choices(s).start)).collect();
        for bound in [0.0, 0.06, 0.1, 0.15, 0.25, 1.0] {
            let mut accepted = Vec::new();
            let mut check = |t: &[usize]| -> Result<bool, SearchError> {
                let ok = absorb(&m, t, &unsafe_set, &none) <= bound + 1e-12;
                if ok {
                    accepted.push(t.to_vec());
                }
                Ok(ok)
            };
            let r = search(&m, &unsafe_set, &goal, quit.clone(), &mut check, TabularSettings { iterations: 20 }).unwrap();
            for t in &accepted {
                assert!(absorb(&m, t, &unsafe_set, &none) <= bound + 1e-12, "bound {bound}: accepted an unsafe table");
            }
            assert!(absorb(&m, &r.table, &unsafe_set, &none) <= bound + 1e-12);
            let got = absorb(&m, &r.table, &goal, &unsafe_set);
            assert!((got - r.objective).abs() < 1e-9, "objective {} vs reference {got}", r.objective);
            let best = all_tables(&m)
                .iter()
                .filter(|t| absorb(&m, t, &unsafe_set, &none) <= bound + 1e-12)
                .map(|t| absorb(&m, t, &goal, &unsafe_set))
                .fold(0.0, f64::max);
            assert!(got <= best + 1e-9, "bound {bound}: {got} above the brute-force optimum {best}");
            if bound >= 1.0 {
                assert!((got - best).abs() < 1e-9, "unconstrained: {got} vs optimum {best}");
            }
            let objectives: Vec<f64> = r.iterations.iter().map(|i| i.objective).collect();
            assert!(objectives.windows(2).all(|w| w[1] > w[0]), "bound {bound}: {objectives:?}");
        }
    }

    #[test]
    fn unsafe_start_and_bad_tables_are_errors() {
        let m = tiny();
        let u = m.label("unsafe").unwrap().to_vec();
        let g = m.label("goal").unwrap().to_vec();
        let start: Vec<usize> = (0..m.num_states()).map(|s| m.choices(s).start).collect();
        let mut never = |_: &[usize]| -> Result<bool, SearchError> { Ok(false) };
        assert!(matches!(search(&m, &u, &g, start, &mut never, TabularSettings { iterations: 3 }), Err(SearchError::UnsafeStart(_))));
        let mut always = |_: &[usize]| -> Result<bool, SearchError> { Ok(true) };
        assert!(matches!(
            search(&m, &u, &g, vec![usize::MAX; m.num_states()], &mut always, TabularSettings { iterations: 3 }),
            Err(SearchError::Unsupported(_))
        ));
    }
}
