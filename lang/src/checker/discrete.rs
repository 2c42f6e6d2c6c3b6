//! Discrete behaviour: guarded commands with probabilistic branches, and the updates `x' = e`.
//!
//! [`Checker::updates`] is shared with continuous `dynamics`, which are updates of every state
//! variable; guards and updates of discrete models may not use the unknown parameters.

use super::interval::{self, IVal};
use super::{lit, type_name, Checker, Ctx, Sym};
use crate::ast::{self, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use crate::suggest::suggest_or;
use std::collections::HashMap;

/// Slack on proven probability bounds and sums (outward rounding makes an exact 1 look like
/// `1 + 4ε`), the checker's tolerance on constant sums as well.
const PROB_TOLERANCE: f64 = 1e-9;

/// A bound for a message: six decimals, trailing zeros dropped (outward rounding shows as
/// `0.19999999999999984` otherwise).
fn short(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

impl<'a> Checker<'a> {
    /// One guarded command `[a] guard -> p1: updates + …`: the label, the guard, the branch probabilities (constant ones in [0, 1] summing to 1) and the updates.
    pub(super) fn command(&mut self, cmd: &ast::Command) -> Option<Command> {
        let discrete = self.kind == ModelKind::Discrete;
        let action = self.action_label(cmd.action.as_ref());
        let mut guard_ctx = Ctx::new("a command guard").state();
        guard_ctx.discrete_params = discrete;
        let guard = self.expr(&cmd.guard, guard_ctx).filter(|g| self.expect_ty(g, Type::Bool, "a guard"));
        let mut branches = Vec::new();
        let mut const_sum = Some(0.0);
        let mut ok = guard.is_some();
        for b in &cmd.branches {
            let prob = match &b.prob {
                None => Some(lit(Value::Real(1.0), b.span)),
                Some(p) => self.expr(p, Ctx::new("a branch probability").state().param()).filter(|p| self.expect_num(p, "a probability")),
            };
            match prob.as_ref().map(|p| &p.kind) {
                Some(ExprKind::Lit(v)) => {
                    let x = v.as_f64().unwrap_or(f64::NAN);
                    if !(0.0..=1.0).contains(&x) {
                        let span = b.prob.as_ref().map(|p| p.span).unwrap_or(b.span);
                        self.error(
                            Code::ProbabilityRange,
                            span,
                            format!("probability {x} is outside [0, 1]"),
                            "not a probability",
                            "branch probabilities must lie between 0 and 1",
                        );
                        ok = false;
                    }
                    const_sum = const_sum.map(|s| s + x);
                }
                Some(_) => const_sum = None,
                None => ok = false,
            }
            let upper = match &b.upper {
                None => None,
                Some(u) => {
                    const_sum = None;
                    let upper =
                        self.expr(u, Ctx::new("a branch probability").state().param()).filter(|p| self.expect_num(p, "a probability"));
                    match upper.as_ref().map(|p| &p.kind) {
                        Some(ExprKind::Lit(v)) => {
                            let x = v.as_f64().unwrap_or(f64::NAN);
                            if !(0.0..=1.0).contains(&x) {
                                self.error(
                                    Code::ProbabilityRange,
                                    u.span,
                                    format!("probability {x} is outside [0, 1]"),
                                    "not a probability",
                                    "branch probabilities must lie between 0 and 1",
                                );
                                ok = false;
                            }
                        }
                        Some(_) => {}
                        None => ok = false,
                    }
                    upper
                }
            };
            let mut update_ctx = Ctx::new("an update").state();
            update_ctx.discrete_params = discrete;
            let updates = self.updates(&b.updates, update_ctx);
            ok &= updates.is_some();
            if let (Some(prob), Some(updates)) = (prob, updates) {
                branches.push(Branch { prob, upper, updates, span: b.span });
            }
        }
        if ok && discrete && branches.iter().any(|b| b.upper.is_some() || b.prob.mentions_param()) {
            ok &= self.parametric_distribution(cmd, &branches);
        }
        if let Some(s) = const_sum {
            if (s - 1.0).abs() > 1e-9 && ok {
                let span =
                    cmd.branches.first().map(|b| b.span).unwrap_or(cmd.span).join(cmd.branches.last().map(|b| b.span).unwrap_or(cmd.span));
                self.error(
                    Code::ProbabilitySum,
                    span,
                    format!("branch probabilities sum to {s}, not 1"),
                    format!("sum = {s}"),
                    "adjust the probabilities so they add up to 1 (e.g. write the last one as `1 - p`)",
                );
                ok = false;
            }
        }
        if !ok {
            return None;
        }
        Some(Command { action, guard: guard?, branches, span: cmd.span })
    }

    /// A product of commands on one action: each part's commands checked as commands (the
    /// combinations need no check of their own: a conjunction of guards is a guard, products
    /// of probabilities summing to 1 sum to 1). `None` when any of them does not check.
    pub(super) fn product(&mut self, product: &ast::Product) -> Option<Product> {
        let action = self.action_label(Some(&product.action));
        let mut parts = Vec::with_capacity(product.parts.len());
        let mut ok = true;
        for part in &product.parts {
            let checked: Vec<Command> = part.iter().filter_map(|c| self.command(c)).collect();
            ok &= checked.len() == part.len();
            parts.push(checked);
        }
        // The joined updates of a combination assign each variable once: the parts write
        // disjoint variables.
        let mut written: HashMap<usize, usize> = HashMap::new();
        for (k, part) in parts.iter().enumerate() {
            let mut mine: Vec<usize> =
                part.iter().flat_map(|c| c.branches.iter().flat_map(|b| b.updates.iter().map(|(i, _)| *i))).collect();
            mine.sort_unstable();
            mine.dedup();
            for i in mine {
                if let Some(&first) = written.get(&i) {
                    let name = self.states.get(i).map_or_else(String::new, |s| s.name.clone());
                    self.error(
                        Code::DoubleAssignment,
                        product.span,
                        format!("`{name}'` is assigned by parts {} and {} of a synchronised product", first + 1, k + 1),
                        "assigned twice here",
                        "synchronising components must update disjoint variables",
                    );
                    ok = false;
                }
                written.insert(i, k);
            }
        }
        ok.then_some(Product { action, parts, span: product.span })
    }

    /// Prove by interval arithmetic over the declared parameter box that the branches of a
    /// command whose probabilities depend on parameters (or are intervals `[lo, hi]`) form a
    /// distribution for every parameter value: each probability in `[0, 1]` (E0601) and the
    /// sum's interval containing 1 (E0602); an interval's lower end not above its upper end
    /// (E0603). Probabilities that also depend on the state are bounded over the whole
    /// declared state domain, which may be much wider than the reachable states: for them
    /// only a certain failure is reported here, and the robust builder checks each reachable
    /// state.
    fn parametric_distribution(&mut self, cmd: &ast::Command, branches: &[Branch]) -> bool {
        let state_box: Vec<(f64, f64)> = self
            .states
            .iter()
            .map(|s| match s.domain {
                Domain::Int { lo, hi } => (lo as f64, hi as f64),
                Domain::Real { lo, hi } => (lo, hi),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            })
            .collect();
        let params: Vec<(f64, f64)> = self.params.iter().map(|p| (p.lo, p.hi)).collect();
        let bounds = |e: &Expr| match interval::eval_with(e, &state_box, &params) {
            IVal::Num(l, h) => (l, h),
            IVal::Bool(..) => (f64::NEG_INFINITY, f64::INFINITY),
        };
        let mut ok = true;
        let (mut sum_lo, mut sum_hi) = (0.0f64, 0.0f64);
        for (b, ab) in branches.iter().zip(&cmd.branches) {
            let (lo, lo_hi) = bounds(&b.prob);
            let (hi_lo, hi) = b.upper.as_ref().map_or((lo, lo_hi), bounds);
            let span = ab.prob.as_ref().map_or(ab.span, |p| ab.upper.as_ref().map_or(p.span, |u| p.span.join(u.span)));
            let state_dependent = b.prob.mentions_state() || b.upper.as_ref().is_some_and(Expr::mentions_state);
            if b.upper.is_some() && lo > hi_lo.max(hi) + PROB_TOLERANCE {
                self.error(
                    Code::ProbabilityInterval,
                    span,
                    format!("the interval's lower end ({}) exceeds its upper end ({})", short(lo), short(hi)),
                    "empty probability interval",
                    "write the interval as `[lo, hi]` with lo <= hi",
                );
                ok = false;
                continue;
            }
            let proven = lo >= -PROB_TOLERANCE && hi <= 1.0 + PROB_TOLERANCE;
            let surely_bad = lo_hi.max(hi) < -PROB_TOLERANCE || lo.min(hi_lo) > 1.0 + PROB_TOLERANCE;
            if !proven && (!state_dependent || surely_bad) {
                self.error(
                    Code::ParamProbabilityRange,
                    span,
                    format!(
                        "this probability is not proven to lie in [0, 1] for every parameter value: over the box it ranges over [{}, {}]",
                        short(lo),
                        short(hi)
                    ),
                    "may leave [0, 1]",
                    "narrow the parameter ranges or clamp the probability (e.g. `min(1, max(0, …))`)",
                );
                ok = false;
            }
            sum_lo += lo.max(0.0);
            sum_hi += hi.min(1.0);
        }
        if ok && (sum_lo > 1.0 + PROB_TOLERANCE || sum_hi < 1.0 - PROB_TOLERANCE) {
            let span = cmd.branches.first().map_or(cmd.span, |b| b.span).join(cmd.branches.last().map_or(cmd.span, |b| b.span));
            self.error(
                Code::ParamProbabilitySum,
                span,
                format!(
                    "the branch probabilities cannot sum to 1 for any parameter value: their sum lies in [{}, {}]",
                    short(sum_lo),
                    short(sum_hi)
                ),
                "not a distribution",
                "make the probabilities add up to 1 (e.g. write the last one as `1 - p`)",
            );
            ok = false;
        }
        ok
    }

    /// The index of an action label (`None`: unlabelled, or an error reported).
    fn action_label(&mut self, action: Option<&ast::Ident>) -> Option<usize> {
        match action {
            None => None,
            Some(a) => match self.symbols.get(&a.name).copied() {
                Some((Sym::ActionLabel(i), _)) => {
                    self.used.insert(a.name.clone());
                    Some(i)
                }
                Some((sym, _)) => {
                    self.error(
                        Code::WrongKind,
                        a.span,
                        format!("`{}` is {}, not an action label", a.name, sym.describe()),
                        "not an action label",
                        format!("declare it with `action {}`", a.name),
                    );
                    None
                }
                None => {
                    let labels: Vec<String> =
                        self.actions.iter().filter(|x| matches!(x, Action::Label { .. })).map(|x| x.name().to_string()).collect();
                    let help = suggest_or(&a.name, labels.iter().map(String::as_str), || format!("declare it with `action {}`", a.name));
                    self.error(Code::Undefined, a.span, format!("action `{}` is not declared", a.name), "unknown action", help);
                    None
                }
            },
        }
    }

    /// Check assignments `x' = e`: targets are state variables, assigned once, types fit.
    pub(super) fn updates(&mut self, assigns: &[ast::Assignment], ctx: Ctx) -> Option<Vec<(usize, Expr)>> {
        let mut out: Vec<(usize, Expr)> = Vec::new();
        let mut seen: HashMap<usize, Span> = HashMap::new();
        let mut ok = true;
        for a in assigns {
            let value = self.expr(&a.value, ctx);
            let target = match self.symbols.get(&a.target.name).copied() {
                Some((Sym::State(i), _)) => {
                    self.used.insert(a.target.name.clone());
                    Some(i)
                }
                Some((sym, _)) => {
                    self.error(
                        Code::PrimeNonState,
                        a.target.span,
                        format!("`{}` is {} and cannot be assigned", a.target.name, sym.describe()),
                        "only state variables have next values",
                        "assign to a state variable (declared with `state`)",
                    );
                    None
                }
                None => {
                    self.undefined(&a.target.name, a.target.span, "assigned here");
                    None
                }
            };
            let (Some(i), Some(value)) = (target, value) else {
                ok = false;
                continue;
            };
            if let Some(prev) = seen.get(&i) {
                self.diags.push(
                    Diagnostic::new(
                        Code::DoubleAssignment,
                        a.span,
                        format!("`{}'` is assigned twice", a.target.name),
                        "assigned again here",
                        "assign each variable at most once",
                    )
                    .with_related(*prev, "first assigned here"),
                );
                ok = false;
                continue;
            }
            seen.insert(i, a.span);
            let Some(state) = self.states.get(i).cloned() else { continue };
            let fits = match (state.ty, value.ty) {
                (Type::Real, Type::Int | Type::Real) => true,
                (t, v) => t == v,
            };
            if !fits {
                let (wanted, found) = (type_name(state.ty, &self.enums), type_name(value.ty, &self.enums));
                let help = if state.ty == Type::Int && value.ty == Type::Real {
                    "integer variables need integer values: round with floor() or ceil()".to_string()
                } else {
                    format!("give `{}` a value of type {wanted}", state.name)
                };
                self.error(
                    Code::TypeMismatch,
                    value.span,
                    format!("`{}` is {wanted} but is assigned {found}", state.name),
                    format!("this is {found}"),
                    help,
                );
                ok = false;
                continue;
            }
            if let (ExprKind::Lit(v), Domain::Int { .. } | Domain::Real { .. }) = (&value.kind, &state.domain) {
                if self.fit_domain(*v, &state.domain, state.ty, value.span, &state.name, "assigned value").is_none() {
                    ok = false;
                    continue;
                }
            }
            out.push((i, value));
        }
        ok.then_some(out)
    }
}
