//! Declared class regions (`safe NAME: …`, `critical NAME: …`) checked where the checker can
//! see a contradiction without the model's behaviour:
//!
//! - E0418: a `safe` region shares a state with an `unsafe` predicate;
//! - E0419: a state lies in a `safe` and in a `critical` region;
//! - E0420: a region holds no state at all.
//!
//! Discrete specs: every valuation of the state variables is enumerated (up to
//! [`MAX_ENUMERATED`] of them; beyond that the checker says nothing and the verifier decides).
//! Continuous specs: a branch-and-bound search over the state box, pruned by interval
//! arithmetic; an overlap is reported only with a concrete state that the reference evaluator
//! confirms, and a region is called empty only when interval arithmetic proves it false on
//! every box. Predicates that depend on parameters are left to the verifier.

use super::interval::{self, IVal};
use crate::ast::{RegionClass, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::eval::{eval, Env};
use crate::model::{Domain, Expr, Model, ModelKind, Value};

/// Most valuations enumerated for a discrete spec.
pub(super) const MAX_ENUMERATED: u64 = 200_000;
/// Most boxes examined per search in a continuous spec.
const MAX_BOXES: usize = 4096;

/// A region, an unsafe predicate or another region: what a search looks at.
struct Pred<'m> {
    name: &'m str,
    expr: &'m Expr,
    span: Span,
}

/// The overlap and emptiness diagnostics of `model`'s declared regions.
pub(super) fn check(model: &Model) -> Vec<Diagnostic> {
    if model.regions.is_empty() {
        return Vec::new();
    }
    let unsafe_preds: Vec<Pred<'_>> = model
        .unsafe_preds
        .iter()
        .filter(|p| !p.expr.mentions_param())
        .map(|p| Pred { name: &p.name, expr: &p.expr, span: p.span })
        .collect();
    let critical: Vec<Pred<'_>> = model
        .regions
        .iter()
        .filter(|r| r.class == RegionClass::Critical)
        .map(|r| Pred { name: &r.name, expr: &r.expr, span: r.span })
        .collect();
    let Some(space) = Space::of(model) else { return Vec::new() };
    let mut diags = Vec::new();
    for r in &model.regions {
        let region = Pred { name: &r.name, expr: &r.expr, span: r.span };
        let word = r.class.keyword();
        match space.find(&[&region]) {
            Found::Never(how) => {
                diags.push(Diagnostic::new(
                    Code::EmptyRegion,
                    r.span,
                    format!("the declared {word} region `{}` holds no state", r.name),
                    "no state satisfies this predicate",
                    format!("{how}; an empty region claims nothing: fix the predicate or remove the declaration"),
                ));
                continue;
            }
            Found::Unknown | Found::At(_) => {}
        }
        if r.class != RegionClass::Safe {
            continue;
        }
        for u in &unsafe_preds {
            if let Found::At(state) = space.find(&[&region, u]) {
                diags.push(
                    Diagnostic::new(
                        Code::SafeOverlapsUnsafe,
                        r.span,
                        format!("the declared safe region `{}` overlaps the unsafe predicate `{}`", r.name, u.name),
                        format!("the state {} is in this region", space.show(&state)),
                        format!(
                            "the state {} satisfies both, and an unsafe state is never safe: exclude it from `{}` (e.g. `& !({})`), or declare the region `critical`",
                            space.show(&state),
                            r.name,
                            u.name
                        ),
                    )
                    .with_related(u.span, "unsafe here"),
                );
                break;
            }
        }
        for c in &critical {
            if let Found::At(state) = space.find(&[&region, c]) {
                diags.push(
                    Diagnostic::new(
                        Code::SafeOverlapsCritical,
                        r.span,
                        format!("the state {} is declared both safe (`{}`) and critical (`{}`)", space.show(&state), r.name, c.name),
                        "declared safe here",
                        format!("a state is never both safe and critical: narrow `{}` or `{}` so that they share no state", r.name, c.name),
                    )
                    .with_related(c.span, "declared critical here"),
                );
                break;
            }
        }
    }
    diags
}

/// What a search for a state satisfying every predicate found.
enum Found {
    /// This state satisfies all of them.
    At(Vec<Value>),
    /// None does; how that was established.
    Never(String),
    /// The search gave up.
    Unknown,
}

/// The state space the checker can search: the discrete valuations or the continuous box.
enum Space<'m> {
    /// Per state variable, its values in order.
    Discrete { model: &'m Model, values: Vec<Vec<Value>>, total: u64 },
    /// Per state variable, its range.
    Continuous { model: &'m Model, bounds: Vec<(f64, f64)> },
}

impl<'m> Space<'m> {
    fn of(model: &'m Model) -> Option<Space<'m>> {
        match model.kind {
            ModelKind::Discrete => {
                let mut values = Vec::new();
                let mut total: u64 = 1;
                for s in &model.states {
                    let vals: Vec<Value> = match s.domain {
                        Domain::Bool => vec![Value::Bool(false), Value::Bool(true)],
                        Domain::Int { lo, hi } => {
                            let size = u64::try_from(hi.checked_sub(lo)?).ok()?.checked_add(1)?;
                            if size > MAX_ENUMERATED {
                                return None;
                            }
                            (lo..=hi).map(Value::Int).collect()
                        }
                        Domain::Enum(e) => {
                            let n = model.enums.get(e).map_or(0, |t| t.variants.len());
                            (0..n).map(|v| Value::Enum(e, v)).collect()
                        }
                        Domain::Real { .. } => return None,
                    };
                    total = total.checked_mul(vals.len() as u64).filter(|t| *t <= MAX_ENUMERATED)?;
                    values.push(vals);
                }
                Some(Space::Discrete { model, values, total })
            }
            ModelKind::Continuous => {
                let bounds = model
                    .states
                    .iter()
                    .map(|s| match s.domain {
                        Domain::Real { lo, hi } => Some((lo, hi)),
                        _ => None,
                    })
                    .collect::<Option<Vec<_>>>()?;
                Some(Space::Continuous { model, bounds })
            }
        }
    }

    /// A state satisfying every predicate of `preds`, if the search finds one.
    fn find(&self, preds: &[&Pred<'_>]) -> Found {
        let holds = |state: &[Value]| {
            let env = Env { state, ..Env::default() };
            preds.iter().all(|p| matches!(eval(p.expr, &env), Ok(Value::Bool(true))))
        };
        match self {
            Space::Discrete { values, total, .. } => {
                let mut state: Vec<Value> = values.iter().filter_map(|v| v.first().copied()).collect();
                if state.len() != values.len() {
                    return Found::Never("a state variable has no value".into());
                }
                let mut digits = vec![0usize; values.len()];
                loop {
                    if holds(&state) {
                        return Found::At(state);
                    }
                    // Next valuation in mixed-radix order, the last variable fastest.
                    let mut i = values.len();
                    loop {
                        if i == 0 {
                            return Found::Never(format!("none of the {total} valuations of the state variables satisfies it"));
                        }
                        i -= 1;
                        let (Some(d), Some(vals), Some(slot)) = (digits.get_mut(i), values.get(i), state.get_mut(i)) else {
                            return Found::Unknown;
                        };
                        *d += 1;
                        if let Some(v) = vals.get(*d) {
                            *slot = *v;
                            break;
                        }
                        *d = 0;
                        if let Some(v) = vals.first() {
                            *slot = *v;
                        }
                    }
                }
            }
            Space::Continuous { bounds, .. } => {
                let mut stack = vec![bounds.clone()];
                let mut examined = 0usize;
                while let Some(bx) = stack.pop() {
                    examined += 1;
                    if examined > MAX_BOXES {
                        return Found::Unknown;
                    }
                    let surely_false = preds.iter().any(|p| matches!(interval::eval(p.expr, &bx), IVal::Bool(true, false)));
                    if surely_false {
                        continue;
                    }
                    let mid: Vec<Value> = bx.iter().map(|(l, h)| Value::Real(l + (h - l) / 2.0)).collect();
                    if holds(&mid) {
                        return Found::At(mid);
                    }
                    // Split the widest side (relative to the variable's range) in two.
                    let widest = bx
                        .iter()
                        .zip(bounds)
                        .map(|((l, h), (bl, bh))| if bh > bl { (h - l) / (bh - bl) } else { 0.0 })
                        .enumerate()
                        .max_by(|a, b| a.1.total_cmp(&b.1))
                        .map(|(i, _)| i);
                    let Some(i) = widest else { continue };
                    let Some(&(l, h)) = bx.get(i) else { continue };
                    if h <= l {
                        continue;
                    }
                    let m = l + (h - l) / 2.0;
                    let (mut lower, mut upper) = (bx.clone(), bx);
                    if let (Some(a), Some(b)) = (lower.get_mut(i), upper.get_mut(i)) {
                        *a = (l, m);
                        *b = (m, h);
                    }
                    stack.push(upper);
                    stack.push(lower);
                }
                Found::Never("interval arithmetic over the state box proves it false everywhere".into())
            }
        }
    }

    /// A state as `x = 1, mode = on`.
    fn show(&self, state: &[Value]) -> String {
        let model = match self {
            Space::Discrete { model, .. } | Space::Continuous { model, .. } => model,
        };
        let parts: Vec<String> = model.states.iter().zip(state).map(|(s, v)| format!("{} = {}", s.name, show_value(model, *v))).collect();
        format!("`{}`", parts.join(", "))
    }
}

/// A value as written in a spec.
pub(crate) fn show_value(model: &Model, v: Value) -> String {
    match v {
        Value::Bool(b) => b.to_string(),
        Value::Int(i) => i.to_string(),
        Value::Real(r) => format!("{r}"),
        Value::Enum(e, i) => model.enums.get(e).and_then(|t| t.variants.get(i)).cloned().unwrap_or_else(|| format!("#{i}")),
    }
}

#[cfg(test)]
mod tests {
    use crate::Code;

    fn codes(src: &str) -> Vec<Code> {
        crate::check_source(src).diagnostics.into_iter().map(|d| d.code).collect()
    }

    const GRID: &str = "spec g state x: int in [0, 3] state y: int in [0, 3] action l, r
        transitions { [l] x > 0 -> (x' = x - 1)  [r] x < 3 -> (x' = x + 1) }
        unsafe cliff: x == 3 & y == 0 ";

    #[test]
    fn discrete_overlaps_are_found_by_enumeration() {
        assert_eq!(codes(&format!("{GRID} safe bay: x == 0 critical edge: x == 2")), vec![]);
        assert_eq!(codes(&format!("{GRID} safe bay: x >= 2")), vec![Code::SafeOverlapsUnsafe]);
        assert_eq!(codes(&format!("{GRID} safe bay: x <= 1 critical edge: x == 1 & y == 3")), vec![Code::SafeOverlapsCritical]);
        assert_eq!(codes(&format!("{GRID} critical edge: x > 5")), vec![Code::EmptyRegion]);
        // A critical region may reach into the unsafe one: unsafe is "at least critical".
        assert_eq!(codes(&format!("{GRID} critical edge: x >= 2")), vec![]);
    }

    const CART: &str = "spec c state x: real in [0, 10] state v: real in [-2, 2] action a: real in [-1, 1]
        dynamics { x' = x + v  v' = v + a } unsafe wall: x > 9 & v > 0 ";

    #[test]
    fn continuous_overlaps_are_found_by_intervals() {
        assert_eq!(codes(&format!("{CART} safe bay: x < 2 & abs(v) < 0.5")), vec![]);
        assert_eq!(codes(&format!("{CART} safe bay: x > 8.5")), vec![Code::SafeOverlapsUnsafe]);
        assert_eq!(codes(&format!("{CART} safe bay: x < 1 critical edge: x > 0.999 & v > 1.9")), vec![Code::SafeOverlapsCritical]);
        assert_eq!(codes(&format!("{CART} critical edge: x > 11")), vec![Code::EmptyRegion]);
        assert_eq!(codes(&format!("{CART} safe bay: x * x < -1")), vec![Code::EmptyRegion]);
    }

    #[test]
    fn regions_are_names_and_use_state_only() {
        assert!(codes(&format!("{GRID} safe cliff: x == 0")).contains(&Code::Duplicate));
        assert!(codes(&format!("{GRID} safe bay: z == 0")).contains(&Code::Undefined));
        assert!(codes(&format!("{GRID} safe bay: x + 1")).contains(&Code::TypeMismatch));
    }
}
