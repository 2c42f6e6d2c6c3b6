//! The closure of a shipped invariant action table, re-proved from the stored intervals alone
//! ([`safespec_compiler::invariance::check_table`]): the set is "the elements that list an
//! action"; each of them must hold no unsafe state, and each stored interval must map its whole
//! element, for every parameter of the justified plausible box, into that set. One failing
//! interval is a violated `invariant_closure` property (exit 1) with the element as
//! counterexample; a table that does not fit the spec is [`Error::ArtifactMismatch`] (exit 2).

use super::table::MAX_TABLE_CELLS;
use super::{Counterexample, Figures, Outcome, OutcomeKind};
use crate::error::{Error, Result};
use crate::names::{named_box, VarNames};
use crate::spec::Spec;
use safespec_compiler::ensemble::Ensemble;
use safespec_compiler::expr::Interval;
use safespec_compiler::invariance::{check_table, InvarianceSettings};
use safespec_runtime::artifact::InvariantTable;

/// The property's name.
pub const INVARIANT_PROPERTY: &str = "invariant_closure";

/// Re-prove the table's closure over the ensemble's plausible box (see the module doc).
pub(crate) fn invariant_closure(spec: &Spec, path: &str, table: &InvariantTable, ens: &Ensemble<'_>) -> Result<Outcome> {
    let mismatch = |what: String| Error::ArtifactMismatch { path: path.into(), what };
    let Some(isim) = ens.sim.interval() else {
        return Err(mismatch(
            "it ships an invariant table, but the spec's simulator has no interval form (physics scene): no table can be proven for it"
                .into(),
        ));
    };
    if table.elements.len() > MAX_TABLE_CELLS {
        return Err(mismatch(format!(
            "the invariant table has {} elements, more than the gate re-proves ({MAX_TABLE_CELLS})",
            table.elements.len()
        )));
    }
    let intervals = InvarianceSettings::default().action_intervals;
    let checked = check_table(&spec.model, isim, &ens.bounds, table, intervals)
        .map_err(|e| mismatch(format!("its invariant table cannot be re-proved: {e}")))?;
    let mut o = Outcome::new(INVARIANT_PROPERTY, OutcomeKind::Invariant);
    let listed: usize = table.elements.iter().map(Vec::len).sum();
    match checked {
        Ok(c) => {
            o.figures = Figures::Table { cells: table.elements.len(), intervals: c.intervals, reproved: c.intervals, unproven: 0 };
            o.holds = Some(true);
            o.note = format!(
                "closure re-proved from the stored intervals: each of the {} elements in the set holds no unsafe state and each of its intervals maps it into the set for the whole plausible box (safe forever, not one step)",
                c.elements
            );
        }
        Err(u) => {
            let names = VarNames::of(&spec.model);
            o.figures = Figures::Table { cells: table.elements.len(), intervals: listed, reproved: 0, unproven: 1 };
            o.holds = Some(false);
            let action = u.action.unwrap_or(Interval::point(f64::NAN));
            o.counterexample = Some(Counterexample::Cell {
                cell: u.element,
                state: named_box(&names.states, &u.state),
                action: named_box(&names.actions, &[action]),
                proven: Vec::new(),
            });
            o.note = match u.action {
                None => format!("element {} is in the set but may hold an unsafe state", u.element),
                Some(a) => format!(
                    "element {}: the interval [{}, {}] is not proven to keep it in the set for the whole plausible box",
                    u.element, a.lo, a.hi
                ),
            };
        }
    }
    Ok(o)
}
