//! A discrete shield's structure re-derived from the spec's model: its action labels are the
//! spec's (same order), every row is a reachable state of the model, no state appears twice,
//! every allowed index names an action. A difference is [`Error::ArtifactMismatch`] (exit 2).
//! (The shield's safety is checked separately, on the model it induces, against the spec's own
//! bound.)

use crate::error::{Error, Result};
use safespec_compiler::mdp::Mdp;
use safespec_runtime::artifact::{Shield, TablePolicy};
use safespec_verifier::policy::{Choice, PolicyTable};
use std::collections::{HashMap, HashSet};

/// Check the shield's labels and rows against the model `m` built from the spec.
pub(crate) fn shield_matches(path: &str, m: &Mdp, shield: &Shield) -> Result<()> {
    let mismatch = |what: String| Err(Error::ArtifactMismatch { path: path.into(), what });
    if shield.actions != m.actions {
        return mismatch(format!("its shield's actions are ({}), the spec's are ({})", shield.actions.join(", "), m.actions.join(", ")));
    }
    let reachable: HashSet<Vec<i64>> = (0..m.num_states()).map(|s| m.values(s)).collect();
    let mut seen: HashSet<&[i64]> = HashSet::with_capacity(shield.states.len());
    for row in &shield.states {
        if !reachable.contains(&row.state) {
            return mismatch(format!("its shield has a row for {:?}, which is not a reachable state of the spec's model", row.state));
        }
        if !seen.insert(row.state.as_slice()) {
            return mismatch(format!("its shield lists the state {:?} twice", row.state));
        }
        if let Some(bad) = row.allowed.iter().find(|a| usize::try_from(**a).map_or(true, |a| a >= shield.actions.len())) {
            return mismatch(format!(
                "its shield allows action index {bad} in {:?}; there are {} actions",
                row.state,
                shield.actions.len()
            ));
        }
    }
    Ok(())
}

/// The artifact's policy as a verifier table over `m`'s states (the runtime's loader has
/// checked it against the shield's rows); a row for a state `m` does not reach is a mismatch.
pub(crate) fn policy_table(path: &str, m: &Mdp, shield: &Shield, p: &TablePolicy) -> Result<PolicyTable> {
    let mismatch = |what: String| Error::ArtifactMismatch { path: path.into(), what };
    let index: HashMap<Vec<i64>, usize> = (0..m.num_states()).map(|s| (m.values(s), s)).collect();
    let label = |a: u32| usize::try_from(a).ok().and_then(|i| shield.actions.get(i)).cloned();
    let mut table = PolicyTable::default();
    for row in &p.rows {
        let Some(&s) = index.get(&row.state) else {
            return Err(mismatch(format!("its policy decides {:?}, which is not a reachable state of the spec's model", row.state)));
        };
        let mut dist = Vec::with_capacity(row.actions.len());
        for (a, w) in row.actions.iter().zip(&row.probabilities) {
            let Some(l) = label(*a) else { return Err(mismatch(format!("its policy names action index {a}"))) };
            dist.push((l, *w));
        }
        let choice = match dist.as_slice() {
            [(a, _)] => Choice::Action(a.clone()),
            _ => Choice::Dist(dist),
        };
        table.entries.insert(s, choice);
    }
    Ok(table)
}
