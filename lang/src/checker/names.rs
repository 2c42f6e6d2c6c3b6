//! Pass 1 of the checker: the model kind and every declared name.
//!
//! [`Checker::determine_kind`] decides discrete versus continuous from the behaviour items,
//! [`Checker::declare_all`] enters every constant, formula, state, action, parameter, predicate,
//! policy parameter and enum value into the symbol table (reporting duplicates), and
//! [`Checker::declare_types`] then resolves state domains, action and parameter ranges and
//! initial values, which may refer to constants and so must wait until all names are known.

use super::{Checker, Lazy, PredKind, Sym};
use crate::ast::{self, ItemKind, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;

impl<'a> Checker<'a> {
    /// Decide discrete versus continuous from the behaviour items (and report mixing them or having none).
    pub(super) fn determine_kind(&mut self) {
        let mut discrete: Option<Span> = None;
        let mut continuous: Option<Span> = None;
        for item in &self.spec.items {
            match &item.kind {
                ItemKind::Transitions { .. } => {
                    discrete.get_or_insert(item.span);
                }
                ItemKind::Dynamics { .. } | ItemKind::Simulate { .. } => {
                    continuous.get_or_insert(item.span);
                }
                _ => {}
            }
        }
        match (discrete, continuous) {
            (Some(discrete_at), Some(continuous_at)) => {
                let (first, second) =
                    if discrete_at.start < continuous_at.start { (discrete_at, continuous_at) } else { (continuous_at, discrete_at) };
                let head = |s: Span| Span::new(s.start, s.start + 8.min(s.len()));
                self.diags.push(
                    Diagnostic::new(
                        Code::MixedModel,
                        head(second),
                        "a spec cannot have both discrete `transitions` and continuous `dynamics`/`simulate`",
                        "second kind of behaviour here",
                        "split the spec in two: one discrete MDP, one continuous model",
                    )
                    .with_related(head(first), "first kind of behaviour here"),
                );
                self.kind = if discrete_at.start < continuous_at.start { ModelKind::Discrete } else { ModelKind::Continuous };
            }
            (Some(_), None) => self.kind = ModelKind::Discrete,
            (None, Some(_)) => self.kind = ModelKind::Continuous,
            (None, None) => {
                self.kind_known = false;
                self.error(
                    Code::NoBehaviour,
                    self.spec.name.span,
                    "the spec has no behaviour",
                    "this spec",
                    "add `transitions { … }` (discrete), `dynamics { x' = … }` or `simulate SCENE { … }` (continuous)",
                );
            }
        }
    }

    /// Enter every declared name into the symbol table, then the enum values.
    pub(super) fn declare_all(&mut self) {
        let spec = self.spec;
        let (mut unsafe_n, mut goal_n) = (0, 0);
        for item in &spec.items {
            match &item.kind {
                ItemKind::Const { name, ty, value } => {
                    if !self.declare(name, Sym::Const(self.consts.len())) {
                        continue;
                    }
                    self.consts.push((name, *ty, value));
                    self.const_vals.push(Lazy::Todo);
                }
                ItemKind::Formula { name, value } => {
                    if !self.declare(name, Sym::Formula(self.formulas.len())) {
                        continue;
                    }
                    self.formulas.push((name, value));
                    self.formula_state.push(false);
                }
                ItemKind::State { name, .. } => {
                    // Types are resolved in `declare_types` (ranges may use constants).
                    if !self.declare(name, Sym::State(self.states.len())) {
                        continue;
                    }
                    self.states.push(StateVar {
                        name: name.name.clone(),
                        domain: Domain::Bool,
                        ty: Type::Bool,
                        init: None,
                        unit: None,
                        span: name.span,
                    });
                }
                ItemKind::ActionLabels { names } => {
                    for n in names {
                        if self.declare(n, Sym::ActionLabel(self.actions.len())) {
                            self.actions.push(Action::Label { name: n.name.clone(), span: n.span });
                        }
                    }
                }
                ItemKind::ActionVar { name, unit, .. } => {
                    if !self.declare(name, Sym::ActionVar(self.actions.len())) {
                        continue;
                    }
                    self.actions.push(Action::Var { name: name.name.clone(), lo: 0.0, hi: 0.0, unit: unit.clone(), span: name.span });
                }
                ItemKind::Param { name, unit, .. } => {
                    if !self.declare(name, Sym::Param(self.params.len())) {
                        continue;
                    }
                    self.params.push(Param {
                        name: name.name.clone(),
                        lo: 0.0,
                        hi: 0.0,
                        true_value: None,
                        unit: unit.clone(),
                        span: name.span,
                    });
                }
                ItemKind::Unsafe { name, pred } | ItemKind::Goal { name, pred } => {
                    let kind = if matches!(item.kind, ItemKind::Unsafe { .. }) { PredKind::Unsafe } else { PredKind::Goal };
                    let counter = if kind == PredKind::Unsafe { &mut unsafe_n } else { &mut goal_n };
                    *counter += 1;
                    let idx = self.preds.len();
                    if let Some(n) = name {
                        if !self.declare(n, Sym::Pred(kind, idx)) {
                            continue;
                        }
                    }
                    self.preds.push((kind, name.as_ref(), pred, item.span));
                    self.pred_busy.push(false);
                }
                ItemKind::Label { name, pred } => {
                    let idx = self.preds.len();
                    if self.declare(name, Sym::Pred(PredKind::Label, idx)) {
                        self.preds.push((PredKind::Label, Some(name), pred, item.span));
                        self.pred_busy.push(false);
                    }
                }
                ItemKind::Region { class, name, pred } => {
                    let idx = self.preds.len();
                    if self.declare(name, Sym::Pred(PredKind::Region(*class), idx)) {
                        self.preds.push((PredKind::Region(*class), Some(name), pred, item.span));
                        self.pred_busy.push(false);
                    }
                }
                ItemKind::Policy { body: ast::PolicyBody::Params(items) } => {
                    for pi in items {
                        if let ast::PolicyItem::Theta(settings) = pi {
                            for s in settings {
                                if self.declare(&s.key, Sym::Theta(self.thetas.len())) {
                                    self.thetas.push(s.key.name.clone());
                                }
                            }
                        }
                    }
                }
                _ => {}
            }
        }
        // Enum variants are names too.
        for item in &spec.items {
            if let ItemKind::State { ty: ast::VarType::Enum { variants }, name, .. } = &item.kind {
                let enum_index = self.enums.len();
                let mut seen: Vec<String> = Vec::new();
                for (variant_index, v) in variants.iter().enumerate() {
                    if seen.contains(&v.name) {
                        self.error(
                            Code::Duplicate,
                            v.span,
                            format!("enum value `{}` is listed twice", v.name),
                            "listed again here",
                            "remove the repeated value",
                        );
                        continue;
                    }
                    seen.push(v.name.clone());
                    self.declare(v, Sym::Variant(enum_index, variant_index));
                }
                self.enums.push(EnumType { name: name.name.clone(), variants: seen });
            }
        }
    }

    /// Resolve state domains and initial values, action ranges and parameter ranges (they may use constants).
    pub(super) fn declare_types(&mut self) {
        let spec = self.spec;
        let mut enum_i = 0usize;
        for item in &spec.items {
            match &item.kind {
                ItemKind::State { name, ty, init, unit } => {
                    let Some(idx) = self.state_sym(&name.name, name.span) else {
                        if matches!(ty, ast::VarType::Enum { .. }) {
                            enum_i += 1;
                        }
                        continue;
                    };
                    let domain = match ty {
                        ast::VarType::Bool => Some(Domain::Bool),
                        ast::VarType::Int { lo, hi } => {
                            let low = self.const_int(lo, "a range bound");
                            let high = self.const_int(hi, "a range bound");
                            match (low, high) {
                                (Some(low), Some(high)) => {
                                    if low > high {
                                        self.empty_interval(lo.span.join(hi.span), low as f64, high as f64);
                                    }
                                    Some(Domain::Int { lo: low, hi: high })
                                }
                                _ => None,
                            }
                        }
                        ast::VarType::Real { lo, hi } => self.real_range(lo, hi).map(|(lo, hi)| Domain::Real { lo, hi }),
                        ast::VarType::Enum { .. } => {
                            enum_i += 1;
                            Some(Domain::Enum(enum_i - 1))
                        }
                    };
                    // A failed range (already reported) becomes unbounded so that it causes no
                    // follow-on errors.
                    let domain = domain.unwrap_or(match ty {
                        ast::VarType::Int { .. } => Domain::Int { lo: i64::MIN, hi: i64::MAX },
                        _ => Domain::Real { lo: f64::NEG_INFINITY, hi: f64::INFINITY },
                    });
                    let ty = match domain {
                        Domain::Bool => Type::Bool,
                        Domain::Int { .. } => Type::Int,
                        Domain::Real { .. } => Type::Real,
                        Domain::Enum(e) => Type::Enum(e),
                    };
                    if let Some(state) = self.states.get_mut(idx) {
                        state.domain = domain.clone();
                        state.ty = ty;
                        state.unit = unit.clone();
                    }
                    let init_v = match init {
                        Some(e) => self
                            .const_expr(e, "an initial value")
                            .and_then(|v| self.fit_domain(v, &domain, ty, e.span, &name.name, "initial value")),
                        None if self.kind == ModelKind::Discrete => Some(match domain {
                            Domain::Bool => Value::Bool(false),
                            Domain::Int { lo, .. } => Value::Int(lo),
                            Domain::Enum(e) => Value::Enum(e, 0),
                            Domain::Real { lo, .. } => Value::Real(lo),
                        }),
                        None => None,
                    };
                    if let Some(state) = self.states.get_mut(idx) {
                        state.init = init_v;
                    }
                }
                ItemKind::ActionVar { name, lo, hi, .. } => {
                    if let Some((Sym::ActionVar(i), _)) = self.symbols.get(&name.name).copied() {
                        if let Some((low, high)) = self.real_range(lo, hi) {
                            if let Some(Action::Var { lo, hi, .. }) = self.actions.get_mut(i) {
                                *lo = low;
                                *hi = high;
                            }
                        }
                    }
                }
                ItemKind::Param { name, lo, hi, true_value, .. } => {
                    let Some((Sym::Param(i), _)) = self.symbols.get(&name.name).copied() else { continue };
                    let Some((low, high)) = self.real_range(lo, hi) else { continue };
                    let truth = true_value.as_ref().and_then(|e| {
                        let v = self.const_real(e, "a true value")?;
                        if v < low || v > high {
                            self.error(
                                Code::OutOfRange,
                                e.span,
                                format!("true value {v} of `{}` lies outside its range [{low}, {high}]", name.name),
                                "outside the declared range",
                                "the true value must be one of the plausible values: widen the range or fix the value",
                            );
                        }
                        Some(v)
                    });
                    if let Some(param) = self.params.get_mut(i) {
                        param.lo = low;
                        param.hi = high;
                        param.true_value = truth;
                    }
                }
                _ => {}
            }
        }
    }

    /// The index of state variable `name` if it is the declaration at `span` (not a duplicate).
    fn state_sym(&self, name: &str, span: Span) -> Option<usize> {
        match self.symbols.get(name) {
            Some((Sym::State(i), s)) if s.start == span.start => Some(*i),
            _ => None,
        }
    }
}
