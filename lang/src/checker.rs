//! The checker: [`ast::Spec`] → [`model::Model`], collecting *every* semantic error.
//!
//! Work proceeds in passes: declare names, type and fold expressions, then check per-item rules.
//! On an error the offending sub-expression is dropped (`None`) so that one mistake does not
//! cascade into many.

use crate::ast::{self, BinOp, Ident, ItemKind, Span, UnOp};
use crate::diagnostics::{Code, Diagnostic};
use crate::eval::{eval, Env, EvalErrorKind};
use crate::model::*;
use crate::scenes;
use crate::suggest::suggest_or;
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// Default δ when the spec does not set one.
pub const DEFAULT_DELTA: f64 = 1e-6;
/// Default per-parameter grid size.
pub const DEFAULT_GRID: u32 = 16;

/// Check a parsed spec. Returns the model when there are no errors, and every diagnostic
/// (errors and warnings) in source order.
pub fn check(spec: &ast::Spec) -> (Option<Model>, Vec<Diagnostic>) {
    let mut c = Checker::new(spec);
    let model = c.run();
    let mut diags = c.diags;
    diags.sort_by(|a, b| (a.span.start, a.code, &a.message).cmp(&(b.span.start, b.code, &b.message)));
    diags.dedup_by(|a, b| a.code == b.code && a.span.start == b.span.start && a.message == b.message);
    let ok = !diags.iter().any(Diagnostic::is_error);
    (if ok { model } else { None }, diags)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sym {
    Const(usize),
    Formula(usize),
    State(usize),
    ActionLabel(usize),
    ActionVar(usize),
    Param(usize),
    Variant(usize, usize),
    Pred(PredKind, usize),
    Theta(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PredKind {
    Unsafe,
    Goal,
    Label,
}

impl Sym {
    fn describe(self) -> &'static str {
        match self {
            Sym::Const(_) => "a constant",
            Sym::Formula(_) => "a formula",
            Sym::State(_) => "a state variable",
            Sym::ActionLabel(_) => "an action label",
            Sym::ActionVar(_) => "an action variable",
            Sym::Param(_) => "a parameter",
            Sym::Variant(_, _) => "an enum value",
            Sym::Pred(PredKind::Unsafe, _) => "an unsafe predicate",
            Sym::Pred(PredKind::Goal, _) => "a goal predicate",
            Sym::Pred(PredKind::Label, _) => "a label",
            Sym::Theta(_) => "a policy parameter",
        }
    }
}

/// What an expression may refer to.
#[derive(Debug, Clone, Copy)]
struct Ctx {
    what: &'static str,
    constant: bool,
    state: bool,
    next: bool,
    action: bool,
    param: bool,
    theta: bool,
    atoms: bool,
    discrete_params: bool,
}

impl Ctx {
    const fn constant(what: &'static str) -> Ctx {
        Ctx {
            what,
            constant: true,
            state: false,
            next: false,
            action: false,
            param: false,
            theta: false,
            atoms: false,
            discrete_params: false,
        }
    }
    const fn new(what: &'static str) -> Ctx {
        Ctx { constant: false, ..Ctx::constant(what) }
    }
    const fn state(mut self) -> Ctx {
        self.state = true;
        self
    }
    const fn next(mut self) -> Ctx {
        self.next = true;
        self
    }
    const fn action(mut self) -> Ctx {
        self.action = true;
        self
    }
    const fn param(mut self) -> Ctx {
        self.param = true;
        self
    }
    const fn theta(mut self) -> Ctx {
        self.theta = true;
        self
    }
    const fn atoms(mut self) -> Ctx {
        self.atoms = true;
        self
    }
}

enum Lazy<T> {
    Todo,
    Busy,
    Done(Option<T>),
}

struct Checker<'a> {
    spec: &'a ast::Spec,
    diags: Vec<Diagnostic>,
    symbols: HashMap<String, (Sym, Span)>,
    used: BTreeSet<String>,
    consts: Vec<(&'a Ident, Option<ast::ScalarType>, &'a ast::Expr)>,
    const_vals: Vec<Lazy<Value>>,
    formulas: Vec<(&'a Ident, &'a ast::Expr)>,
    formula_state: Vec<bool>,
    preds: Vec<(PredKind, Option<&'a Ident>, &'a ast::Expr, Span)>,
    pred_busy: Vec<bool>,
    states: Vec<StateVar>,
    enums: Vec<EnumType>,
    actions: Vec<Action>,
    params: Vec<Param>,
    thetas: Vec<String>,
    kind: ModelKind,
    kind_known: bool,
}

fn type_name(t: Type, enums: &[EnumType]) -> String {
    match t {
        Type::Bool => "bool".into(),
        Type::Int => "int".into(),
        Type::Real => "real".into(),
        Type::Enum(e) => format!("enum `{}`", enums.get(e).map(|x| x.name.as_str()).unwrap_or("?")),
    }
}

fn is_num(t: Type) -> bool {
    matches!(t, Type::Int | Type::Real)
}

fn lit(v: Value, span: Span) -> Expr {
    Expr { kind: ExprKind::Lit(v), ty: v.ty(), span }
}

impl<'a> Checker<'a> {
    fn new(spec: &'a ast::Spec) -> Self {
        Checker {
            spec,
            diags: Vec::new(),
            symbols: HashMap::new(),
            used: BTreeSet::new(),
            consts: Vec::new(),
            const_vals: Vec::new(),
            formulas: Vec::new(),
            formula_state: Vec::new(),
            preds: Vec::new(),
            pred_busy: Vec::new(),
            states: Vec::new(),
            enums: Vec::new(),
            actions: Vec::new(),
            params: Vec::new(),
            thetas: Vec::new(),
            kind: ModelKind::Discrete,
            kind_known: true,
        }
    }

    fn error(&mut self, code: Code, span: Span, msg: impl Into<String>, label: impl Into<String>, help: impl Into<String>) {
        self.diags.push(Diagnostic::new(code, span, msg, label, help));
    }

    fn declare(&mut self, id: &Ident, sym: Sym) -> bool {
        if let Some((prev, prev_span)) = self.symbols.get(&id.name) {
            let d = Diagnostic::new(
                Code::Duplicate,
                id.span,
                format!("`{}` is declared twice", id.name),
                "declared again here",
                format!("rename one of them; the first declaration is {}", prev.describe()),
            )
            .with_related(*prev_span, "first declared here");
            self.diags.push(d);
            return false;
        }
        self.symbols.insert(id.name.clone(), (sym, id.span));
        true
    }

    fn names(&self) -> Vec<&str> {
        let mut v: Vec<&str> = self.symbols.keys().map(String::as_str).collect();
        v.sort_unstable();
        v
    }

    fn undefined(&mut self, name: &str, span: Span, what: &str) {
        let names = self.names();
        let help = suggest_or(name, names.iter().copied(), || {
            format!("declare `{name}` first, e.g. `state {name}: real in [0, 1]` or `const {name} = 1`")
        });
        self.error(Code::Undefined, span, format!("cannot find `{name}` in this spec"), format!("not declared ({what})"), help);
    }

    // ------------------------------------------------------------------ pass 1: declarations

    fn run(&mut self) -> Option<Model> {
        let spec = self.spec;
        self.determine_kind();
        self.declare_all();
        // Constants are evaluated lazily; force them all now so errors appear even if unused.
        for i in 0..self.consts.len() {
            self.const_value(i);
        }
        self.declare_types();
        let model = self.build(spec);
        self.warn_unused();
        model
    }

    fn determine_kind(&mut self) {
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
            (Some(d), Some(c)) => {
                let (first, second) = if d.start < c.start { (d, c) } else { (c, d) };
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
                self.kind = if d.start < c.start { ModelKind::Discrete } else { ModelKind::Continuous };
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

    fn declare_all(&mut self) {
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
                let eidx = self.enums.len();
                let mut seen: Vec<String> = Vec::new();
                for (vi, v) in variants.iter().enumerate() {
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
                    self.declare(v, Sym::Variant(eidx, vi));
                }
                self.enums.push(EnumType { name: name.name.clone(), variants: seen });
            }
        }
    }

    fn const_value(&mut self, i: usize) -> Option<Value> {
        match self.const_vals.get(i) {
            Some(Lazy::Done(v)) => return *v,
            Some(Lazy::Busy) => {
                let (name, _, value) = self.consts.get(i).copied()?;
                self.error(
                    Code::Cycle,
                    value.span,
                    format!("constant `{}` depends on itself", name.name),
                    "this refers back to the constant",
                    "break the cycle: define the constant from literals or other constants",
                );
                return None;
            }
            Some(Lazy::Todo) => {}
            None => return None,
        }
        let (name, ty, value) = self.consts.get(i).copied()?;
        if let Some(slot) = self.const_vals.get_mut(i) {
            *slot = Lazy::Busy;
        }
        let v = self.const_expr(value, "a constant").and_then(|v| {
            let want = match ty {
                Some(ast::ScalarType::Int) => Some(Type::Int),
                Some(ast::ScalarType::Real) => Some(Type::Real),
                Some(ast::ScalarType::Bool) => Some(Type::Bool),
                None => None,
            };
            match (want, v) {
                (None, v) => Some(v),
                (Some(Type::Real), Value::Int(k)) => Some(Value::Real(k as f64)),
                (Some(t), v) if v.ty() == t => Some(v),
                (Some(t), v) => {
                    let (tn, vn) = (type_name(t, &self.enums), type_name(v.ty(), &self.enums));
                    self.error(
                        Code::TypeMismatch,
                        value.span,
                        format!("constant `{}` is declared {tn} but its value is {vn}", name.name),
                        format!("this is {vn}"),
                        format!("change the value or the declared type of `{}`", name.name),
                    );
                    None
                }
            }
        });
        if let Some(slot) = self.const_vals.get_mut(i) {
            *slot = Lazy::Done(v);
        }
        v
    }

    fn declare_types(&mut self) {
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
                            let l = self.const_int(lo, "a range bound");
                            let h = self.const_int(hi, "a range bound");
                            match (l, h) {
                                (Some(l), Some(h)) => {
                                    if l > h {
                                        self.empty_interval(lo.span.join(hi.span), l as f64, h as f64);
                                    }
                                    Some(Domain::Int { lo: l, hi: h })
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
                    if let Some(sv) = self.states.get_mut(idx) {
                        sv.domain = domain.clone();
                        sv.ty = ty;
                        sv.unit = unit.clone();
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
                    if let Some(sv) = self.states.get_mut(idx) {
                        sv.init = init_v;
                    }
                }
                ItemKind::ActionVar { name, lo, hi, .. } => {
                    if let Some((Sym::ActionVar(i), _)) = self.symbols.get(&name.name).copied() {
                        if let Some((l, h)) = self.real_range(lo, hi) {
                            if let Some(Action::Var { lo, hi, .. }) = self.actions.get_mut(i) {
                                *lo = l;
                                *hi = h;
                            }
                        }
                    }
                }
                ItemKind::Param { name, lo, hi, true_value, .. } => {
                    let Some((Sym::Param(i), _)) = self.symbols.get(&name.name).copied() else { continue };
                    let Some((l, h)) = self.real_range(lo, hi) else { continue };
                    let tv = true_value.as_ref().and_then(|e| {
                        let v = self.const_real(e, "a true value")?;
                        if v < l || v > h {
                            self.error(
                                Code::OutOfRange,
                                e.span,
                                format!("true value {v} of `{}` lies outside its range [{l}, {h}]", name.name),
                                "outside the declared range",
                                "the true value must be one of the plausible values: widen the range or fix the value",
                            );
                        }
                        Some(v)
                    });
                    if let Some(p) = self.params.get_mut(i) {
                        p.lo = l;
                        p.hi = h;
                        p.true_value = tv;
                    }
                }
                _ => {}
            }
        }
    }

    fn state_sym(&self, name: &str, span: Span) -> Option<usize> {
        match self.symbols.get(name) {
            Some((Sym::State(i), s)) if s.start == span.start => Some(*i),
            _ => None,
        }
    }

    fn empty_interval(&mut self, span: Span, lo: f64, hi: f64) {
        self.error(
            Code::EmptyInterval,
            span,
            format!("empty interval: lower bound {lo} is greater than upper bound {hi}"),
            "lower end exceeds upper end",
            "write the interval as [low, high]",
        );
    }

    fn real_range(&mut self, lo: &ast::Expr, hi: &ast::Expr) -> Option<(f64, f64)> {
        let l = self.const_real(lo, "a range bound");
        let h = self.const_real(hi, "a range bound");
        let (l, h) = (l?, h?);
        if l > h {
            self.empty_interval(lo.span.join(hi.span), l, h);
            return None;
        }
        Some((l, h))
    }

    fn fit_domain(&mut self, v: Value, domain: &Domain, ty: Type, span: Span, var: &str, what: &str) -> Option<Value> {
        let v = match (ty, v) {
            (Type::Real, Value::Int(k)) => Value::Real(k as f64),
            (t, v) if v.ty() == t => v,
            (t, v) => {
                let (tn, vn) = (type_name(t, &self.enums), type_name(v.ty(), &self.enums));
                self.error(
                    Code::TypeMismatch,
                    span,
                    format!("{what} of `{var}` must be {tn}, found {vn}"),
                    format!("this is {vn}"),
                    format!("give `{var}` a value of type {tn}"),
                );
                return None;
            }
        };
        let inside = match (domain, v) {
            (Domain::Int { lo, hi }, Value::Int(k)) => (*lo..=*hi).contains(&k),
            (Domain::Real { lo, hi }, Value::Real(r)) => r >= *lo && r <= *hi,
            _ => true,
        };
        if !inside {
            let range = match domain {
                Domain::Int { lo, hi } => format!("[{lo}, {hi}]"),
                Domain::Real { lo, hi } => format!("[{lo}, {hi}]"),
                _ => String::new(),
            };
            let shown = v.as_f64().map(|x| x.to_string()).unwrap_or_default();
            self.error(
                Code::OutOfRange,
                span,
                format!("{what} {shown} of `{var}` lies outside its range {range}"),
                "outside the declared range",
                format!("use a value in {range} or widen the range of `{var}`"),
            );
            return None;
        }
        Some(v)
    }

    // ------------------------------------------------------------------ expressions

    /// Type a constant expression and evaluate it.
    fn const_expr(&mut self, e: &ast::Expr, what: &'static str) -> Option<Value> {
        let typed = self.expr(e, Ctx::constant(what))?;
        match typed.kind {
            ExprKind::Lit(v) => Some(v),
            _ => {
                self.error(
                    Code::NotConstant,
                    e.span,
                    format!("{what} must be a constant"),
                    "not constant",
                    "use literals and constants only",
                );
                None
            }
        }
    }

    fn const_real(&mut self, e: &ast::Expr, what: &'static str) -> Option<f64> {
        let v = self.const_expr(e, what)?;
        match v.as_f64() {
            Some(x) => Some(x),
            None => {
                let vn = type_name(v.ty(), &self.enums);
                self.error(
                    Code::TypeMismatch,
                    e.span,
                    format!("{what} must be a number, found {vn}"),
                    format!("this is {vn}"),
                    "write a number here",
                );
                None
            }
        }
    }

    fn const_int(&mut self, e: &ast::Expr, what: &'static str) -> Option<i64> {
        let v = self.const_expr(e, what)?;
        match v {
            Value::Int(k) => Some(k),
            v => {
                let vn = type_name(v.ty(), &self.enums);
                self.error(
                    Code::TypeMismatch,
                    e.span,
                    format!("{what} must be an integer, found {vn}"),
                    format!("this is {vn}"),
                    "write an integer literal (without a decimal point) or use floor()/ceil()",
                );
                None
            }
        }
    }

    fn const_count(&mut self, e: &ast::Expr, what: &'static str, min: i64) -> Option<u32> {
        let v = self.const_expr(e, what)?;
        match v {
            Value::Int(k) if k >= min && k <= i64::from(u32::MAX) => u32::try_from(k).ok(),
            _ => {
                let shown = match v {
                    Value::Int(k) => k.to_string(),
                    Value::Real(r) => r.to_string(),
                    _ => type_name(v.ty(), &self.enums),
                };
                self.error(
                    Code::BadCount,
                    e.span,
                    format!("{what} must be an integer ≥ {min}, found {shown}"),
                    "not a valid count",
                    format!("write a whole number ≥ {min}"),
                );
                None
            }
        }
    }

    fn expect_ty(&mut self, e: &Expr, want: Type, what: &str) -> bool {
        let ok = e.ty == want || (want == Type::Real && e.ty == Type::Int);
        if !ok {
            let (wn, fnm) = (type_name(want, &self.enums), type_name(e.ty, &self.enums));
            let help = match (want, e.ty) {
                (Type::Bool, _) => "write a condition, e.g. a comparison like `x > 0`".to_string(),
                (Type::Int, Type::Real) => "round explicitly with floor() or ceil()".to_string(),
                _ => format!("{what} needs a value of type {wn}"),
            };
            self.error(Code::TypeMismatch, e.span, format!("{what} must be {wn}, found {fnm}"), format!("this is {fnm}"), help);
        }
        ok
    }

    fn expect_num(&mut self, e: &Expr, what: &str) -> bool {
        if !is_num(e.ty) {
            let fnm = type_name(e.ty, &self.enums);
            self.error(
                Code::TypeMismatch,
                e.span,
                format!("{what} must be a number, found {fnm}"),
                format!("this is {fnm}"),
                format!("{what} needs a numeric expression"),
            );
            return false;
        }
        true
    }

    fn not_allowed(&mut self, ctx: Ctx, sym: Sym, name: &str, span: Span) {
        if ctx.constant {
            self.error(
                Code::NotConstant,
                span,
                format!("{} must be a constant, but `{name}` is {}", ctx.what, sym.describe()),
                "not a constant",
                "use literals and `const` values only",
            );
        } else if matches!(sym, Sym::Param(_)) && ctx.discrete_params {
            self.error(
                Code::ParamInDiscrete,
                span,
                format!("parameter `{name}` cannot be used in {}", ctx.what),
                "unknown parameter in a discrete guard or update",
                "guards and updates must be decidable without the unknown parameters; parameters may appear in branch probabilities",
            );
        } else {
            self.error(
                Code::WrongKind,
                span,
                format!("`{name}` is {} and cannot be used in {}", sym.describe(), ctx.what),
                format!("{} not allowed here", sym.describe()),
                allowed_help(ctx),
            );
        }
    }

    fn expr(&mut self, e: &ast::Expr, ctx: Ctx) -> Option<Expr> {
        let span = e.span;
        let typed = match &e.kind {
            ast::ExprKind::Number { text, value, is_int } => {
                if *is_int {
                    match text.parse::<i64>() {
                        Ok(k) => lit(Value::Int(k), span),
                        Err(_) => {
                            self.error(
                                Code::ConstEval,
                                span,
                                format!("integer literal {text} is too large"),
                                "too large",
                                "use a real literal (with a decimal point)",
                            );
                            return None;
                        }
                    }
                } else if value.is_finite() {
                    lit(Value::Real(*value), span)
                } else {
                    self.error(
                        Code::ConstEval,
                        span,
                        format!("number {text} is not finite"),
                        "overflows to infinity",
                        "use a smaller number",
                    );
                    return None;
                }
            }
            ast::ExprKind::Bool(b) => lit(Value::Bool(*b), span),
            ast::ExprKind::Var(name) => return self.var(name, span, ctx),
            ast::ExprKind::Primed(name) => {
                let sym = self.symbols.get(name).copied();
                match sym {
                    None => {
                        self.undefined(name, span, "primed variable");
                        return None;
                    }
                    Some((Sym::State(i), _)) => {
                        self.used.insert(name.clone());
                        if !ctx.next {
                            self.error(
                                Code::PrimeNotAllowed,
                                span,
                                format!("next-state value `{name}'` cannot be used in {}", ctx.what),
                                "primed variable not allowed here",
                                "primes mark next-state values: they appear on the left of updates and dynamics, and in rewards of continuous models",
                            );
                            return None;
                        }
                        Expr { kind: ExprKind::Next(i), ty: self.states.get(i).map(|s| s.ty).unwrap_or(Type::Real), span }
                    }
                    Some((sym, _)) => {
                        self.error(
                            Code::PrimeNonState,
                            span,
                            format!("`{name}` is {} and has no next value", sym.describe()),
                            "only state variables can be primed",
                            format!("remove the prime: write `{name}`"),
                        );
                        return None;
                    }
                }
            }
            ast::ExprKind::UnsafeAtom | ast::ExprKind::GoalAtom => {
                let kind = if matches!(e.kind, ast::ExprKind::UnsafeAtom) { PredKind::Unsafe } else { PredKind::Goal };
                let word = if kind == PredKind::Unsafe { "unsafe" } else { "goal" };
                if !ctx.atoms {
                    self.error(
                        Code::WrongKind,
                        span,
                        format!("`{word}` as a value can only be used in properties"),
                        "not allowed here",
                        format!("refer to a named {word} predicate instead, or move this into `verify {{ … }}`"),
                    );
                    return None;
                }
                let idxs: Vec<usize> = self.preds.iter().enumerate().filter(|(_, p)| p.0 == kind).map(|(i, _)| i).collect();
                if idxs.is_empty() {
                    self.error(
                        Code::Undefined,
                        span,
                        format!("the spec declares no `{word}` predicate"),
                        format!("no {word} declared"),
                        format!("add e.g. `{word} x > 1` to the spec"),
                    );
                    return None;
                }
                let mut parts = Vec::new();
                for i in idxs {
                    parts.push(self.pred(i, ctx)?);
                }
                let mut d = disjunction(parts);
                d.span = span;
                d
            }
            ast::ExprKind::Unary(op, a) => {
                let a = self.expr(a, ctx)?;
                match op {
                    UnOp::Neg => {
                        if !self.expect_num(&a, "the operand of `-`") {
                            return None;
                        }
                        Expr { ty: a.ty, kind: ExprKind::Unary(UnOp::Neg, Box::new(a)), span }
                    }
                    UnOp::Not => {
                        if !self.expect_ty(&a, Type::Bool, "the operand of `!`") {
                            return None;
                        }
                        Expr { ty: Type::Bool, kind: ExprKind::Unary(UnOp::Not, Box::new(a)), span }
                    }
                }
            }
            ast::ExprKind::Binary(op, a, b) => {
                let a = self.expr(a, ctx);
                let b = self.expr(b, ctx);
                let (a, b) = (a?, b?);
                self.binary(*op, a, b, span)?
            }
            ast::ExprKind::Call(f, args) => {
                let Some(func) = Func::from_name(&f.name) else {
                    let help = suggest_or(&f.name, Func::ALL.iter().map(|(_, n)| *n), || {
                        format!("available functions: {}", Func::ALL.iter().map(|(_, n)| *n).collect::<Vec<_>>().join(", "))
                    });
                    self.error(Code::UnknownFunction, f.span, format!("unknown function `{}`", f.name), "not a built-in function", help);
                    // Still check the arguments: their own errors and uses count.
                    for a in args {
                        let _ = self.expr(a, ctx);
                    }
                    return None;
                };
                let (min, max) = func.arity();
                if args.len() < min || max.is_some_and(|m| args.len() > m) {
                    let want = match max {
                        Some(m) if m == min => format!("{min}"),
                        Some(m) => format!("{min} to {m}"),
                        None => format!("at least {min}"),
                    };
                    self.error(
                        Code::Arity,
                        span,
                        format!("`{}` takes {want} argument(s) but {} were given", f.name, args.len()),
                        format!("{} argument(s)", args.len()),
                        format!("call it as `{}` with {want} argument(s)", f.name),
                    );
                    for a in args {
                        let _ = self.expr(a, ctx);
                    }
                    return None;
                }
                let mut typed = Vec::new();
                let mut ok = true;
                for a in args {
                    match self.expr(a, ctx) {
                        Some(t) => {
                            ok &= self.expect_num(&t, &format!("an argument of `{}`", f.name));
                            typed.push(t);
                        }
                        None => ok = false,
                    }
                }
                if !ok {
                    return None;
                }
                let all_int = typed.iter().all(|t| t.ty == Type::Int);
                let ty = match func {
                    Func::Min | Func::Max | Func::Abs | Func::Pow => {
                        if all_int {
                            Type::Int
                        } else {
                            Type::Real
                        }
                    }
                    Func::Floor | Func::Ceil => Type::Int,
                    Func::Mod => {
                        if !all_int {
                            self.error(
                                Code::TypeMismatch,
                                span,
                                "`mod` needs integer arguments",
                                "non-integer argument",
                                "round the arguments with floor() first",
                            );
                            return None;
                        }
                        Type::Int
                    }
                    _ => Type::Real,
                };
                Expr { kind: ExprKind::Call(func, typed), ty, span }
            }
            ast::ExprKind::If(c, a, b) => {
                let c = self.expr(c, ctx);
                let a = self.expr(a, ctx);
                let b = self.expr(b, ctx);
                let (c, a, b) = (c?, a?, b?);
                if !self.expect_ty(&c, Type::Bool, "the condition of `if`") {
                    return None;
                }
                let ty = if a.ty == b.ty {
                    a.ty
                } else if is_num(a.ty) && is_num(b.ty) {
                    Type::Real
                } else {
                    let (an, bn) = (type_name(a.ty, &self.enums), type_name(b.ty, &self.enums));
                    self.error(
                        Code::TypeMismatch,
                        b.span,
                        format!("the branches of `if` have different types: {an} and {bn}"),
                        format!("this is {bn}"),
                        format!("make both branches {an}"),
                    );
                    return None;
                };
                Expr { kind: ExprKind::If(Box::new(c), Box::new(a), Box::new(b)), ty, span }
            }
        };
        self.fold(typed)
    }

    fn binary(&mut self, op: BinOp, a: Expr, b: Expr, span: Span) -> Option<Expr> {
        let ty = match op {
            BinOp::And | BinOp::Or | BinOp::Implies => {
                let what = format!("an operand of `{}`", op.as_str());
                let ok = self.expect_ty(&a, Type::Bool, &what) & self.expect_ty(&b, Type::Bool, &what);
                if !ok {
                    return None;
                }
                Type::Bool
            }
            BinOp::Eq | BinOp::Ne => {
                let fine = (is_num(a.ty) && is_num(b.ty)) || a.ty == b.ty;
                if !fine {
                    let (an, bn) = (type_name(a.ty, &self.enums), type_name(b.ty, &self.enums));
                    self.diags.push(
                        Diagnostic::new(
                            Code::BadOperands,
                            a.span,
                            format!("cannot compare {an} with {bn} using `{}`", op.as_str()),
                            format!("this is {an}"),
                            "compare values of the same type",
                        )
                        .with_related(b.span, format!("this is {bn}")),
                    );
                    return None;
                }
                Type::Bool
            }
            _ => {
                if !(is_num(a.ty) && is_num(b.ty)) {
                    let (an, bn) = (type_name(a.ty, &self.enums), type_name(b.ty, &self.enums));
                    let is_cmp = matches!(op, BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge);
                    let help = if is_cmp {
                        "order comparisons need numbers; use `==` or `!=` for bools and enum values"
                    } else {
                        "arithmetic needs numbers on both sides"
                    };
                    self.diags.push(
                        Diagnostic::new(
                            Code::BadOperands,
                            a.span,
                            format!("operator `{}` cannot be applied to {an} and {bn}", op.as_str()),
                            format!("this is {an}"),
                            help,
                        )
                        .with_related(b.span, format!("this is {bn}")),
                    );
                    return None;
                }
                match op {
                    BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => Type::Bool,
                    BinOp::Div => Type::Real,
                    _ if a.ty == Type::Int && b.ty == Type::Int => Type::Int,
                    _ => Type::Real,
                }
            }
        };
        Some(Expr { kind: ExprKind::Binary(op, Box::new(a), Box::new(b)), ty, span })
    }

    /// Evaluate a node whose children are all literals.
    fn fold(&mut self, e: Expr) -> Option<Expr> {
        let all_lit = match &e.kind {
            ExprKind::Lit(_) => return Some(e),
            ExprKind::Unary(_, a) => matches!(a.kind, ExprKind::Lit(_)),
            ExprKind::Binary(_, a, b) => matches!(a.kind, ExprKind::Lit(_)) && matches!(b.kind, ExprKind::Lit(_)),
            ExprKind::Call(_, args) => args.iter().all(|a| matches!(a.kind, ExprKind::Lit(_))),
            ExprKind::If(c, a, b) => {
                matches!(c.kind, ExprKind::Lit(_)) && matches!(a.kind, ExprKind::Lit(_)) && matches!(b.kind, ExprKind::Lit(_))
            }
            _ => false,
        };
        if !all_lit {
            return Some(e);
        }
        match eval(&e, &Env::default()) {
            Ok(v) => {
                // Keep the static type (an int branch of a real `if` stays real).
                let v = match (e.ty, v) {
                    (Type::Real, Value::Int(k)) => Value::Real(k as f64),
                    (_, v) => v,
                };
                Some(Expr { kind: ExprKind::Lit(v), ty: e.ty, span: e.span })
            }
            Err(err) => {
                let help = match err.kind {
                    EvalErrorKind::DivisionByZero => "the divisor evaluates to zero",
                    EvalErrorKind::Overflow => "the integer result does not fit in 64 bits",
                    EvalErrorKind::NotFinite => "the result is NaN or infinite (e.g. ln of a non-positive number, sqrt of a negative one)",
                    _ => "check the operands",
                };
                self.error(Code::ConstEval, err.span, format!("cannot evaluate constant expression: {err}"), err.to_string(), help);
                None
            }
        }
    }

    fn var(&mut self, name: &str, span: Span, ctx: Ctx) -> Option<Expr> {
        let Some((sym, _)) = self.symbols.get(name).copied() else {
            self.undefined(name, span, "used here");
            return None;
        };
        self.used.insert(name.to_string());
        let allowed = match sym {
            Sym::Const(_) | Sym::Variant(_, _) => true,
            Sym::Formula(_) | Sym::Pred(_, _) => !ctx.constant,
            Sym::State(_) => ctx.state,
            Sym::ActionVar(_) => ctx.action,
            Sym::Param(_) => ctx.param,
            Sym::Theta(_) => ctx.theta,
            Sym::ActionLabel(_) => false,
        };
        if !allowed {
            if let Sym::ActionLabel(_) = sym {
                self.error(
                    Code::WrongKind,
                    span,
                    format!("`{name}` is an action label, not a value"),
                    "action label used as a value",
                    "action labels go in brackets before a command's guard: `[name] guard -> …`",
                );
            } else {
                self.not_allowed(ctx, sym, name, span);
            }
            return None;
        }
        Some(match sym {
            Sym::Const(i) => lit(self.const_value(i)?, span),
            Sym::Variant(e, v) => lit(Value::Enum(e, v), span),
            Sym::State(i) => Expr { kind: ExprKind::State(i), ty: self.states.get(i).map(|s| s.ty).unwrap_or(Type::Real), span },
            Sym::ActionVar(i) => Expr { kind: ExprKind::Action(i), ty: Type::Real, span },
            Sym::Param(i) => Expr { kind: ExprKind::Param(i), ty: Type::Real, span },
            Sym::Theta(i) => Expr { kind: ExprKind::Theta(i), ty: Type::Real, span },
            Sym::Formula(i) => {
                let (fname, body) = self.formulas.get(i).copied()?;
                if self.formula_state.get(i).copied().unwrap_or(false) {
                    self.error(
                        Code::Cycle,
                        body.span,
                        format!("formula `{}` depends on itself", fname.name),
                        "refers back to the formula",
                        "break the cycle",
                    );
                    return None;
                }
                if let Some(s) = self.formula_state.get_mut(i) {
                    *s = true;
                }
                let r = self.expr(body, ctx);
                if let Some(s) = self.formula_state.get_mut(i) {
                    *s = false;
                }
                r?
            }
            Sym::Pred(_, i) => self.pred(i, ctx)?,
            Sym::ActionLabel(_) => return None,
        })
    }

    fn pred(&mut self, i: usize, ctx: Ctx) -> Option<Expr> {
        let (_, name, body, _) = self.preds.get(i).copied()?;
        if self.pred_busy.get(i).copied().unwrap_or(false) {
            let n = name.map(|n| n.name.as_str()).unwrap_or("predicate");
            self.error(Code::Cycle, body.span, format!("`{n}` depends on itself"), "refers back to the predicate", "break the cycle");
            return None;
        }
        if let Some(b) = self.pred_busy.get_mut(i) {
            *b = true;
        }
        let r = self.expr(body, ctx);
        if let Some(b) = self.pred_busy.get_mut(i) {
            *b = false;
        }
        let r = r?;
        if !self.expect_ty(&r, Type::Bool, "a predicate") {
            return None;
        }
        Some(r)
    }

    // ------------------------------------------------------------------ pass 2: the model

    fn build(&mut self, spec: &'a ast::Spec) -> Option<Model> {
        let kind = self.kind;
        let discrete = kind == ModelKind::Discrete;
        let mut delta: Option<(f64, Span)> = None;
        let mut commands = Vec::new();
        let mut dynamics = Dynamics::None;
        let mut rewards: Vec<Reward> = Vec::new();
        let mut ensemble = Ensemble {
            sampling: vec![Sampling::Grid(DEFAULT_GRID); self.params.len()],
            verdict: Verdict::All,
            perturb_count: 0,
            perturb_radius: vec![0.0; self.states.len()],
            observation_noise: 0.0,
            seed: 0,
        };
        let mut classifier = Classifier {
            kernel: Kernel::Rbf { gamma: None },
            c_unsafe: 50.0,
            c_safe: 1.0,
            fn_target: 0.0,
            exclusion_radius: 0.0,
            calibration: 0.2,
        };
        let mut search = Search { iterations: 10, trust_region: 0.5, regularization: 1.0, margin: 0.0, samples: 32 };
        let mut once: BTreeMap<&'static str, Span> = BTreeMap::new();
        let mut policy = None;
        let mut objective = None;
        let mut starts = Vec::new();
        let mut properties: Vec<ast::Property> = Vec::new();
        let mut has_scene = false;

        for item in &spec.items {
            let block_name = match &item.kind {
                ItemKind::Delta { .. } => Some("delta"),
                ItemKind::Dynamics { .. } => Some("dynamics"),
                ItemKind::Simulate { .. } => Some("simulate"),
                ItemKind::Ensemble { .. } => Some("ensemble"),
                ItemKind::Classifier { .. } => Some("classifier"),
                ItemKind::Search { .. } => Some("search"),
                ItemKind::Policy { .. } => Some("policy"),
                ItemKind::Objective { .. } => Some("objective"),
                _ => None,
            };
            if let Some(b) = block_name {
                let head = Span::new(item.span.start, item.span.start + b.len());
                // `dynamics` and `simulate` exclude each other too.
                let key = if b == "simulate" { "dynamics" } else { b };
                if let Some(prev) = once.get(key) {
                    self.diags.push(
                        Diagnostic::new(
                            Code::DuplicateBlock,
                            head,
                            format!("`{b}` may appear only once"),
                            "appears again here",
                            format!("merge the two into one `{b}`"),
                        )
                        .with_related(*prev, "first here"),
                    );
                    continue;
                }
                once.insert(key, head);
            }
            match &item.kind {
                ItemKind::Delta { value } => {
                    if let Some(d) = self.const_real(value, "δ") {
                        if !(d > 0.0 && d < 1.0) {
                            self.error(
                                Code::DeltaRange,
                                value.span,
                                format!("the negligible-effect threshold δ = {d} must lie strictly between 0 and 1"),
                                "outside (0, 1)",
                                "effects rarer than δ are ignored; typical values are 1e-6 to 0.05",
                            );
                        } else {
                            delta = Some((d, value.span));
                        }
                    }
                }
                ItemKind::Transitions { commands: cmds } => {
                    for cmd in cmds {
                        if let Some(c) = self.command(cmd) {
                            commands.push(c);
                        }
                    }
                }
                ItemKind::Dynamics { assignments } => {
                    dynamics = self.dynamics(assignments, item.span);
                }
                ItemKind::Simulate { scene, args } => {
                    has_scene = true;
                    if let Some(s) = self.scene(scene, args, item.span) {
                        dynamics = Dynamics::Scene(s);
                    }
                }
                ItemKind::Reward { name, body } => {
                    if let Some(r) = self.reward(name.as_ref(), body, item.span, &rewards) {
                        rewards.push(r);
                    }
                }
                ItemKind::Ensemble { items } => {
                    self.ensemble(items, &mut ensemble);
                }
                ItemKind::Classifier { settings } => self.classifier(settings, &mut classifier),
                ItemKind::Search { settings } => self.search(settings, &mut search),
                ItemKind::Policy { body } => policy = self.policy(body, item.span),
                ItemKind::Objective { sense, body } => objective = self.objective(*sense, body),
                ItemKind::Start { values } => {
                    if let Some(s) = self.start(values, item.span) {
                        starts.push(s);
                    }
                }
                ItemKind::Verify { properties: ps } => properties.extend(ps.iter().cloned()),
                _ => {}
            }
        }

        // Whole-model rules.
        if self.states.is_empty() {
            self.error(
                Code::NoState,
                spec.name.span,
                "the spec declares no state variables",
                "no state",
                "add e.g. `state x: real in [0, 1]`",
            );
        }
        for sv in self.states.clone() {
            if !self.kind_known {
                break;
            }
            let bad = match (kind, &sv.domain) {
                (ModelKind::Discrete, Domain::Real { .. }) => {
                    Some(("a real state variable", "discrete models need bool, bounded int or enum state variables"))
                }
                (ModelKind::Continuous, Domain::Bool | Domain::Int { .. } | Domain::Enum(_)) => {
                    Some(("a discrete state variable", "continuous models need `real in [a, b]` state variables"))
                }
                _ => None,
            };
            if let Some((what, help)) = bad {
                let kn = if discrete { "discrete" } else { "continuous" };
                self.error(Code::VarKindMismatch, sv.span, format!("`{}` is {what} in a {kn} model", sv.name), what.to_string(), help);
            }
        }
        for a in self.actions.clone() {
            if !self.kind_known {
                break;
            }
            if let (ModelKind::Discrete, Action::Var { name, span, .. }) = (kind, &a) {
                self.error(
                    Code::VarKindMismatch,
                    *span,
                    format!("`{name}` is a continuous action in a discrete model"),
                    "continuous action",
                    "discrete models use action labels: `action a, b, c`",
                );
            }
        }
        let unsafe_count = self.preds.iter().filter(|p| p.0 == PredKind::Unsafe).count();
        if unsafe_count == 0 && !has_scene {
            self.error(
                Code::NoUnsafe,
                spec.name.span,
                "the spec never says what is unsafe",
                "no `unsafe` predicate in this spec",
                "add at least one, e.g. `unsafe fallen: x < 0`",
            );
        }
        if kind == ModelKind::Continuous && !self.actions.iter().any(|a| matches!(a, Action::Var { .. })) && !has_scene {
            self.error(
                Code::NoActions,
                spec.name.span,
                "the continuous model has no action variable",
                "no actions",
                "add e.g. `action u: real in [0, 1]`",
            );
        }

        // Predicates.
        let pred_ctx = Ctx::new("a state predicate").state().param();
        let mut unsafe_preds = Vec::new();
        let mut goals = Vec::new();
        let mut labels = Vec::new();
        let (mut nu, mut ng) = (0, 0);
        for i in 0..self.preds.len() {
            let Some((pk, name, _, span)) = self.preds.get(i).copied() else { continue };
            let generated = match pk {
                PredKind::Unsafe => {
                    nu += 1;
                    format!("unsafe_{nu}")
                }
                PredKind::Goal => {
                    ng += 1;
                    format!("goal_{ng}")
                }
                PredKind::Label => String::new(),
            };
            let Some(expr) = self.pred(i, pred_ctx) else { continue };
            let p = Predicate { name: name.map(|n| n.name.clone()).unwrap_or(generated), expr, span };
            match pk {
                PredKind::Unsafe => unsafe_preds.push(p),
                PredKind::Goal => goals.push(p),
                PredKind::Label => labels.push(p),
            }
        }

        let properties = self.properties(&properties, &rewards);

        Some(Model {
            name: spec.name.name.clone(),
            kind,
            delta: delta.map(|d| d.0).unwrap_or(DEFAULT_DELTA),
            consts: self
                .consts
                .iter()
                .zip(&self.const_vals)
                .filter_map(|((n, _, _), v)| match v {
                    Lazy::Done(Some(v)) => Some((n.name.clone(), *v)),
                    _ => None,
                })
                .collect(),
            enums: self.enums.clone(),
            states: self.states.clone(),
            actions: self.actions.clone(),
            params: self.params.clone(),
            commands,
            dynamics,
            rewards,
            unsafe_preds,
            goals,
            labels,
            ensemble,
            classifier,
            search,
            policy,
            objective,
            starts,
            properties,
        })
    }

    fn command(&mut self, cmd: &ast::Command) -> Option<Command> {
        let discrete = self.kind == ModelKind::Discrete;
        let action = match &cmd.action {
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
        };
        let mut g_ctx = Ctx::new("a command guard").state();
        g_ctx.discrete_params = discrete;
        let guard = self.expr(&cmd.guard, g_ctx).filter(|g| self.expect_ty(g, Type::Bool, "a guard"));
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
            let mut u_ctx = Ctx::new("an update").state();
            u_ctx.discrete_params = discrete;
            let updates = self.updates(&b.updates, u_ctx);
            ok &= updates.is_some();
            if let (Some(prob), Some(updates)) = (prob, updates) {
                branches.push(Branch { prob, updates, span: b.span });
            }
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

    /// Check assignments `x' = e`: targets are state variables, assigned once, types fit.
    fn updates(&mut self, assigns: &[ast::Assignment], ctx: Ctx) -> Option<Vec<(usize, Expr)>> {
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
            let Some(sv) = self.states.get(i).cloned() else { continue };
            let fits = match (sv.ty, value.ty) {
                (Type::Real, Type::Int | Type::Real) => true,
                (t, v) => t == v,
            };
            if !fits {
                let (tn, vn) = (type_name(sv.ty, &self.enums), type_name(value.ty, &self.enums));
                let help = if sv.ty == Type::Int && value.ty == Type::Real {
                    "integer variables need integer values: round with floor() or ceil()".to_string()
                } else {
                    format!("give `{}` a value of type {tn}", sv.name)
                };
                self.error(
                    Code::TypeMismatch,
                    value.span,
                    format!("`{}` is {tn} but is assigned {vn}", sv.name),
                    format!("this is {vn}"),
                    help,
                );
                ok = false;
                continue;
            }
            if let (ExprKind::Lit(v), Domain::Int { .. } | Domain::Real { .. }) = (&value.kind, &sv.domain) {
                if self.fit_domain(*v, &sv.domain, sv.ty, value.span, &sv.name, "assigned value").is_none() {
                    ok = false;
                    continue;
                }
            }
            out.push((i, value));
        }
        ok.then_some(out)
    }

    fn dynamics(&mut self, assigns: &[ast::Assignment], span: Span) -> Dynamics {
        let ctx = Ctx::new("dynamics").state().action().param();
        let Some(updates) = self.updates(assigns, ctx) else { return Dynamics::None };
        let mut next: Vec<Option<Expr>> = vec![None; self.states.len()];
        for (i, e) in updates {
            if let Some(slot) = next.get_mut(i) {
                *slot = Some(e);
            }
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (i, e) in next.into_iter().enumerate() {
            match e {
                Some(e) => out.push(e),
                None => {
                    let Some(sv) = self.states.get(i) else { continue };
                    if self.kind == ModelKind::Continuous {
                        let name = sv.name.clone();
                        let sspan = sv.span;
                        self.diags.push(
                            Diagnostic::new(
                                Code::MissingDynamics,
                                Span::new(span.start, span.start + "dynamics".len()),
                                format!("state variable `{name}` has no dynamics"),
                                format!("no `{name}' = …` here"),
                                format!("add `{name}' = …` (write `{name}' = {name}` if it never changes)"),
                            )
                            .with_related(sspan, "declared here"),
                        );
                    }
                    ok = false;
                }
            }
        }
        if ok {
            Dynamics::Expr(out)
        } else {
            Dynamics::None
        }
    }

    fn scene(&mut self, scene: &Ident, args: &[ast::Setting], span: Span) -> Option<Scene> {
        let Some(sig) = scenes::scene(&scene.name) else {
            let help = suggest_or(&scene.name, scenes::SCENES.iter().map(|s| s.name), || {
                format!("built-in scenes: {}", scenes::SCENES.iter().map(|s| s.name).collect::<Vec<_>>().join(", "))
            });
            self.error(Code::UnknownScene, scene.span, format!("unknown physics scene `{}`", scene.name), "no such scene", help);
            return None;
        };
        let ctx = Ctx::new("a scene argument").state().action().param();
        let mut out = Vec::new();
        let mut ok = true;
        let mut seen: HashMap<&str, Span> = HashMap::new();
        for a in args {
            if sig.args.iter().all(|s| s.name != a.key.name) {
                let help = suggest_or(&a.key.name, sig.args.iter().map(|s| s.name), || {
                    format!("`{}` takes: {}", sig.name, sig.args.iter().map(|s| s.name).collect::<Vec<_>>().join(", "))
                });
                self.error(
                    Code::SceneArgument,
                    a.key.span,
                    format!("scene `{}` has no argument `{}`", sig.name, a.key.name),
                    "unknown argument",
                    help,
                );
                ok = false;
                continue;
            }
            if let Some(prev) = seen.get(a.key.name.as_str()) {
                self.diags.push(
                    Diagnostic::new(
                        Code::SceneArgument,
                        a.key.span,
                        format!("argument `{}` is given twice", a.key.name),
                        "given again here",
                        "give each argument once",
                    )
                    .with_related(*prev, "first given here"),
                );
                ok = false;
                continue;
            }
            seen.insert(&a.key.name, a.key.span);
            match self.expr(&a.value, ctx) {
                Some(v) if self.expect_num(&v, "a scene argument") => out.push((a.key.name.clone(), v)),
                _ => ok = false,
            }
        }
        for req in sig.args.iter().filter(|a| a.required) {
            if !seen.contains_key(req.name) {
                self.error(
                    Code::SceneArgument,
                    scene.span,
                    format!("scene `{}` needs argument `{}`", sig.name, req.name),
                    format!("`{}` missing", req.name),
                    format!("add `{} = …` ({})", req.name, req.doc),
                );
                ok = false;
            }
        }
        ok.then(|| Scene { name: sig.name.to_string(), args: out, span })
    }

    fn reward(&mut self, name: Option<&Ident>, body: &ast::RewardBody, span: Span, existing: &[Reward]) -> Option<Reward> {
        if let Some(n) = name {
            if let Some(prev) = existing.iter().find(|r| r.name.as_deref() == Some(n.name.as_str())) {
                self.diags.push(
                    Diagnostic::new(
                        Code::Duplicate,
                        n.span,
                        format!("reward `{}` is declared twice", n.name),
                        "declared again here",
                        "rename one of the rewards",
                    )
                    .with_related(prev.span, "first declared here"),
                );
                return None;
            }
        }
        let body = match body {
            ast::RewardBody::Expr(e) => {
                let ctx = if self.kind == ModelKind::Discrete {
                    Ctx::new("a reward").state()
                } else {
                    Ctx::new("a reward").state().action().next().param()
                };
                let e = self.expr(e, ctx)?;
                if !self.expect_num(&e, "a reward") {
                    return None;
                }
                RewardKind::Expr(e)
            }
            ast::RewardBody::Struct(items) => {
                if self.kind == ModelKind::Continuous {
                    self.error(
                        Code::WrongModelKind,
                        span,
                        "reward structures `{ [a] guard : value }` are for discrete models",
                        "reward structure in a continuous model",
                        "write the reward as one expression, e.g. `reward 1 / (x' + 0.05)`",
                    );
                    return None;
                }
                let mut out = Vec::new();
                let mut ok = true;
                for it in items {
                    let action = match &it.action {
                        None => None,
                        Some(None) => Some(None),
                        Some(Some(a)) => match self.symbols.get(&a.name).copied() {
                            Some((Sym::ActionLabel(i), _)) => {
                                self.used.insert(a.name.clone());
                                Some(Some(i))
                            }
                            _ => {
                                self.undefined(&a.name, a.span, "action label");
                                ok = false;
                                None
                            }
                        },
                    };
                    let g = self
                        .expr(&it.guard, Ctx::new("a reward guard").state())
                        .filter(|g| self.expect_ty(g, Type::Bool, "a reward guard"));
                    let v = self.expr(&it.value, Ctx::new("a reward value").state()).filter(|v| self.expect_num(v, "a reward value"));
                    match (g, v) {
                        (Some(guard), Some(value)) => out.push(RewardItem { action, guard, value }),
                        _ => ok = false,
                    }
                }
                if !ok {
                    return None;
                }
                RewardKind::Struct(out)
            }
        };
        Some(Reward { name: name.map(|n| n.name.clone()), body, span })
    }

    fn positive(&mut self, e: &ast::Expr, what: &'static str, allow_zero: bool) -> Option<f64> {
        let v = self.const_real(e, what)?;
        let ok = if allow_zero { v >= 0.0 } else { v > 0.0 };
        if !ok {
            let bound = if allow_zero { "≥ 0" } else { "> 0" };
            self.error(
                Code::OutOfRange,
                e.span,
                format!("{what} must be {bound}, found {v}"),
                format!("must be {bound}"),
                format!("use a value {bound}"),
            );
            return None;
        }
        Some(v)
    }

    fn ensemble(&mut self, items: &[ast::EnsembleItem], ens: &mut Ensemble) {
        let mut seen: HashMap<String, Span> = HashMap::new();
        for it in items {
            match it {
                ast::EnsembleItem::Sample { param, sampling, span } => {
                    let idx = match self.symbols.get(&param.name).copied() {
                        Some((Sym::Param(i), _)) => {
                            self.used.insert(param.name.clone());
                            Some(i)
                        }
                        Some((sym, _)) => {
                            self.error(
                                Code::WrongKind,
                                param.span,
                                format!("`{}` is {}, not a parameter", param.name, sym.describe()),
                                "only parameters are sampled",
                                format!("declare it with `param {}: real in [a, b]`", param.name),
                            );
                            None
                        }
                        None => {
                            let names: Vec<String> = self.params.iter().map(|p| p.name.clone()).collect();
                            let help = suggest_or(&param.name, names.iter().map(String::as_str), || {
                                "only declared parameters can be sampled".to_string()
                            });
                            self.error(
                                Code::Undefined,
                                param.span,
                                format!("parameter `{}` is not declared", param.name),
                                "unknown parameter",
                                help,
                            );
                            None
                        }
                    };
                    let key = format!("sample:{}", param.name);
                    if let Some(prev) = seen.get(&key) {
                        self.diags.push(
                            Diagnostic::new(
                                Code::DuplicateBlock,
                                *span,
                                format!("sampling of `{}` is given twice", param.name),
                                "given again here",
                                "give one sampling per parameter",
                            )
                            .with_related(*prev, "first given here"),
                        );
                        continue;
                    }
                    seen.insert(key, *span);
                    let s = match sampling {
                        ast::Sampling::Corners => Some(Sampling::Corners),
                        ast::Sampling::Grid(n) => self.const_count(n, "a grid size", 1).map(Sampling::Grid),
                        ast::Sampling::Latin(n) => self.const_count(n, "a sample count", 1).map(Sampling::Latin),
                        ast::Sampling::Sobol(n) => self.const_count(n, "a sample count", 1).map(Sampling::Sobol),
                    };
                    if let (Some(i), Some(s)) = (idx, s) {
                        if let Some(slot) = ens.sampling.get_mut(i) {
                            *slot = s;
                        }
                    }
                }
                ast::EnsembleItem::Verdict { verdict, span } => {
                    if self.once_in(&mut seen, "verdict", *span) {
                        ens.verdict = match verdict {
                            ast::VerdictSyntax::All => Verdict::All,
                            ast::VerdictSyntax::Sound => Verdict::Sound,
                            ast::VerdictSyntax::Fraction(e) => match self.const_real(e, "a verdict fraction") {
                                Some(s) if s > 0.0 && s <= 1.0 => Verdict::Fraction(s),
                                Some(s) => {
                                    self.error(
                                        Code::OutOfRange,
                                        e.span,
                                        format!("verdict fraction {s} must lie in (0, 1]"),
                                        "not in (0, 1]",
                                        "s_min is the fraction of instances that must agree the state is safe, e.g. 0.7",
                                    );
                                    Verdict::All
                                }
                                None => Verdict::All,
                            },
                        };
                    }
                }
                ast::EnsembleItem::Perturb { count, radii, span } => {
                    if !self.once_in(&mut seen, "perturb", *span) {
                        continue;
                    }
                    if let Some(n) = self.const_count(count, "a perturbation count", 0) {
                        ens.perturb_count = n;
                    }
                    for r in radii {
                        match self.symbols.get(&r.key.name).copied() {
                            Some((Sym::State(i), _)) => {
                                if let Some(v) = self.positive(&r.value, "a perturbation radius", true) {
                                    if let Some(slot) = ens.perturb_radius.get_mut(i) {
                                        *slot = v;
                                    }
                                }
                            }
                            Some((sym, _)) => self.error(
                                Code::WrongKind,
                                r.key.span,
                                format!("`{}` is {}; perturbation radii are per state variable", r.key.name, sym.describe()),
                                "not a state variable",
                                "list state variables only",
                            ),
                            None => self.undefined(&r.key.name, r.key.span, "perturbation radius"),
                        }
                    }
                }
                ast::EnsembleItem::ObservationNoise { value, span } => {
                    if self.once_in(&mut seen, "observation_noise", *span) {
                        if let Some(v) = self.positive(value, "observation noise", true) {
                            ens.observation_noise = v;
                        }
                    }
                }
                ast::EnsembleItem::Seed { value, span } => {
                    if self.once_in(&mut seen, "seed", *span) {
                        if let Some(v) = self.const_count(value, "a seed", 0) {
                            ens.seed = u64::from(v);
                        }
                    }
                }
            }
        }
    }

    fn once_in(&mut self, seen: &mut HashMap<String, Span>, key: &str, span: Span) -> bool {
        if let Some(prev) = seen.get(key) {
            self.diags.push(
                Diagnostic::new(Code::DuplicateBlock, span, format!("`{key}` is set twice"), "set again here", format!("set `{key}` once"))
                    .with_related(*prev, "first set here"),
            );
            return false;
        }
        seen.insert(key.to_string(), span);
        true
    }

    fn settings_keys(&mut self, settings: &'a [ast::Setting], block: &str, keys: &[&str]) -> Vec<&'a ast::Setting> {
        let mut seen: HashMap<String, Span> = HashMap::new();
        let mut out = Vec::new();
        for s in settings {
            if !keys.contains(&s.key.name.as_str()) {
                let help = suggest_or(&s.key.name, keys.iter().copied(), || format!("`{block}` settings: {}", keys.join(", ")));
                self.error(Code::UnknownSetting, s.key.span, format!("unknown {block} setting `{}`", s.key.name), "unknown setting", help);
                continue;
            }
            if self.once_in(&mut seen, &s.key.name, s.key.span) {
                out.push(s);
            }
        }
        out
    }

    fn classifier(&mut self, settings: &'a [ast::Setting], cl: &mut Classifier) {
        let keys = ["kernel", "gamma", "c_unsafe", "c_safe", "fn_target", "exclusion_radius", "calibration"];
        let mut gamma = None;
        let mut linear = false;
        for s in self.settings_keys(settings, "classifier", &keys) {
            match s.key.name.as_str() {
                "kernel" => match &s.value.kind {
                    ast::ExprKind::Var(w) if w == "rbf" => linear = false,
                    ast::ExprKind::Var(w) if w == "linear" => linear = true,
                    _ => self.error(
                        Code::BadSettingValue,
                        s.value.span,
                        "kernel must be `rbf` or `linear`",
                        "unknown kernel",
                        "write `kernel = rbf` or `kernel = linear`",
                    ),
                },
                "gamma" => gamma = self.positive(&s.value, "γ", false),
                "c_unsafe" => {
                    if let Some(v) = self.positive(&s.value, "c_unsafe", false) {
                        cl.c_unsafe = v;
                    }
                }
                "c_safe" => {
                    if let Some(v) = self.positive(&s.value, "c_safe", false) {
                        cl.c_safe = v;
                    }
                }
                "fn_target" => {
                    if let Some(v) = self.const_real(&s.value, "fn_target") {
                        if (0.0..1.0).contains(&v) {
                            cl.fn_target = v;
                        } else {
                            self.error(
                                Code::OutOfRange,
                                s.value.span,
                                format!("fn_target {v} must lie in [0, 1)"),
                                "not in [0, 1)",
                                "the false-negative target is a rate; safespec's default is 0",
                            );
                        }
                    }
                }
                "exclusion_radius" => {
                    if let Some(v) = self.positive(&s.value, "exclusion_radius", true) {
                        cl.exclusion_radius = v;
                    }
                }
                _ => {
                    if let Some(v) = self.const_real(&s.value, "calibration") {
                        if v > 0.0 && v < 1.0 {
                            cl.calibration = v;
                        } else {
                            self.error(
                                Code::OutOfRange,
                                s.value.span,
                                format!("calibration fraction {v} must lie in (0, 1)"),
                                "not in (0, 1)",
                                "the share of data held out to set the threshold, e.g. 0.2",
                            );
                        }
                    }
                }
            }
        }
        cl.kernel = if linear { Kernel::Linear } else { Kernel::Rbf { gamma } };
    }

    fn search(&mut self, settings: &'a [ast::Setting], se: &mut Search) {
        let keys = ["iterations", "trust_region", "regularization", "margin", "samples"];
        for s in self.settings_keys(settings, "search", &keys) {
            match s.key.name.as_str() {
                "iterations" => {
                    if let Some(n) = self.const_count(&s.value, "iterations", 1) {
                        se.iterations = n;
                    }
                }
                "samples" => {
                    if let Some(n) = self.const_count(&s.value, "samples", 1) {
                        se.samples = n;
                    }
                }
                "trust_region" => {
                    if let Some(v) = self.positive(&s.value, "trust_region", false) {
                        se.trust_region = v;
                    }
                }
                "regularization" => {
                    if let Some(v) = self.positive(&s.value, "regularization", true) {
                        se.regularization = v;
                    }
                }
                _ => {
                    if let Some(v) = self.const_real(&s.value, "margin") {
                        se.margin = v;
                    }
                }
            }
        }
    }

    fn policy(&mut self, body: &ast::PolicyBody, span: Span) -> Option<Policy> {
        let head = Span::new(span.start, span.start + "policy".len());
        match body {
            ast::PolicyBody::Tabular => {
                if self.kind == ModelKind::Continuous {
                    self.error(
                        Code::WrongModelKind,
                        head,
                        "`policy tabular` needs a discrete model",
                        "tabular policy in a continuous model",
                        "write `policy { theta …; u = expr }` for continuous actions",
                    );
                    return None;
                }
                Some(Policy::Tabular)
            }
            ast::PolicyBody::Params(items) => {
                if self.kind == ModelKind::Discrete {
                    self.error(
                        Code::WrongModelKind,
                        head,
                        "parameterised policies need continuous actions",
                        "expression policy in a discrete model",
                        "use `policy tabular` for discrete models",
                    );
                    return None;
                }
                let mut theta = Vec::new();
                let mut actions: Vec<(usize, Expr)> = Vec::new();
                let mut noise = Vec::new();
                let mut assigned: HashMap<usize, Span> = HashMap::new();
                let mut ok = true;
                for it in items {
                    match it {
                        ast::PolicyItem::Theta(ss) => {
                            for s in ss {
                                let v = self.const_real(&s.value, "an initial θ value");
                                if self
                                    .symbols
                                    .get(&s.key.name)
                                    .is_some_and(|(sym, sp)| matches!(sym, Sym::Theta(_)) && sp.start == s.key.span.start)
                                {
                                    theta.push((s.key.name.clone(), v.unwrap_or(0.0)));
                                }
                                ok &= v.is_some();
                            }
                        }
                        ast::PolicyItem::Action(s) | ast::PolicyItem::Noise(s) => {
                            let is_noise = matches!(it, ast::PolicyItem::Noise(_));
                            let idx = match self.symbols.get(&s.key.name).copied() {
                                Some((Sym::ActionVar(i), _)) => Some(i),
                                Some((sym, _)) => {
                                    self.error(
                                        Code::PolicyAction,
                                        s.key.span,
                                        format!("`{}` is {}; a policy assigns action variables", s.key.name, sym.describe()),
                                        "not an action variable",
                                        "assign each continuous action, e.g. `u = th0 + th1 * x`",
                                    );
                                    None
                                }
                                None => {
                                    self.undefined(&s.key.name, s.key.span, "policy output");
                                    None
                                }
                            };
                            let Some(i) = idx else {
                                ok = false;
                                continue;
                            };
                            if is_noise {
                                if let Some(v) = self.positive(&s.value, "exploration noise σ", true) {
                                    noise.push((i, v));
                                }
                                continue;
                            }
                            if let Some(prev) = assigned.get(&i) {
                                self.diags.push(
                                    Diagnostic::new(
                                        Code::DoubleAssignment,
                                        s.key.span,
                                        format!("policy assigns `{}` twice", s.key.name),
                                        "assigned again here",
                                        "assign each action once",
                                    )
                                    .with_related(*prev, "first assigned here"),
                                );
                                ok = false;
                                continue;
                            }
                            assigned.insert(i, s.key.span);
                            match self.expr(&s.value, Ctx::new("a policy").state().theta()) {
                                Some(e) if self.expect_num(&e, "a policy action") => actions.push((i, e)),
                                _ => ok = false,
                            }
                        }
                    }
                }
                for (i, a) in self.actions.clone().iter().enumerate() {
                    if let Action::Var { name, .. } = a {
                        if !assigned.contains_key(&i) && ok {
                            self.error(
                                Code::PolicyAction,
                                head,
                                format!("the policy does not set action `{name}`"),
                                format!("`{name}` missing"),
                                format!("add `{name} = …` inside the policy block"),
                            );
                            ok = false;
                        }
                    }
                }
                ok.then_some(Policy::Expr { theta, actions, noise })
            }
        }
    }

    fn objective(&mut self, sense: ast::Sense, body: &ast::ObjectiveBody) -> Option<Objective> {
        let kind = match body {
            ast::ObjectiveBody::Expr(e) => {
                let t = self.expr(e, Ctx::new("a closed-form objective").theta())?;
                if !self.expect_num(&t, "an objective") {
                    return None;
                }
                ObjectiveKind::Expr(t)
            }
            ast::ObjectiveBody::Return { horizon, discount } => {
                let h = match horizon {
                    Some(h) => self.const_count(h, "a horizon", 1)?,
                    None => 1,
                };
                let d = match discount {
                    Some(d) => {
                        let v = self.const_real(d, "a discount factor")?;
                        if !(v > 0.0 && v <= 1.0) {
                            self.error(
                                Code::OutOfRange,
                                d.span,
                                format!("discount factor {v} must lie in (0, 1]"),
                                "not in (0, 1]",
                                "typical values are 0.9 to 1",
                            );
                            return None;
                        }
                        v
                    }
                    None => 1.0,
                };
                ObjectiveKind::Return { horizon: h, discount: d }
            }
        };
        Some(Objective { sense, kind })
    }

    fn start(&mut self, values: &[ast::Setting], span: Span) -> Option<Vec<(usize, f64)>> {
        let mut out: Vec<(usize, f64)> = Vec::new();
        let mut ok = true;
        for s in values {
            let Some((Sym::State(i), _)) = self.symbols.get(&s.key.name).copied() else {
                let names: Vec<String> = self.states.iter().map(|s| s.name.clone()).collect();
                let help = suggest_or(&s.key.name, names.iter().map(String::as_str), || format!("state variables: {}", names.join(", ")));
                self.error(Code::BadStart, s.key.span, format!("`{}` is not a state variable", s.key.name), "not a state variable", help);
                ok = false;
                continue;
            };
            if out.iter().any(|(j, _)| *j == i) {
                self.error(
                    Code::BadStart,
                    s.key.span,
                    format!("`{}` is given twice in one start state", s.key.name),
                    "given again",
                    "give each variable once",
                );
                ok = false;
                continue;
            }
            let Some(v) = self.const_real(&s.value, "a start value") else {
                ok = false;
                continue;
            };
            if let Some(sv) = self.states.get(i) {
                let (lo, hi) = match sv.domain {
                    Domain::Real { lo, hi } => (lo, hi),
                    Domain::Int { lo, hi } => (lo as f64, hi as f64),
                    _ => (f64::NEG_INFINITY, f64::INFINITY),
                };
                if v < lo || v > hi {
                    let name = sv.name.clone();
                    self.error(
                        Code::BadStart,
                        s.value.span,
                        format!("start value {v} of `{name}` lies outside its range [{lo}, {hi}]"),
                        "outside the range",
                        format!("use a value in [{lo}, {hi}]"),
                    );
                    ok = false;
                    continue;
                }
            }
            out.push((i, v));
        }
        if values.is_empty() {
            self.error(Code::BadStart, span, "empty start state", "no values", "write e.g. `start { x = 1.0 }`");
            ok = false;
        }
        ok.then_some(out)
    }

    fn properties(&mut self, props: &[ast::Property], rewards: &[Reward]) -> Vec<Property> {
        let mut out = Vec::new();
        let mut names: HashMap<String, Span> = HashMap::new();
        let ctx = Ctx::new("a property").state().atoms();
        for (n, p) in props.iter().enumerate() {
            let name = match &p.name {
                Some(id) => {
                    if let Some(prev) = names.get(&id.name) {
                        self.diags.push(
                            Diagnostic::new(
                                Code::Duplicate,
                                id.span,
                                format!("property `{}` is declared twice", id.name),
                                "declared again here",
                                "give each property its own name",
                            )
                            .with_related(*prev, "first declared here"),
                        );
                        continue;
                    }
                    names.insert(id.name.clone(), id.span);
                    id.name.clone()
                }
                None => format!("property_{}", n + 1),
            };
            let head = Span::new(p.span.start, p.span.start + 4.min(p.span.len()));
            let discrete = self.kind == ModelKind::Discrete;
            let kind = match &p.kind {
                ast::PropertyKind::Prob { opt, path, cmp, bound } => {
                    let b = self.prob_bound(bound);
                    let path = match path {
                        ast::PathFormula::Eventually { bound: k, target } => {
                            let k = match k {
                                Some(k) => self.const_count(k, "a step bound", 0).map(Some),
                                None => Some(None),
                            };
                            let t = self.expr(target, ctx).filter(|t| self.expect_ty(t, Type::Bool, "a path target"));
                            match (k, t) {
                                (Some(bound), Some(target)) => Some(Path::Eventually { bound, target }),
                                _ => None,
                            }
                        }
                        ast::PathFormula::Until { stay, target } => {
                            let s = self.expr(stay, ctx).filter(|t| self.expect_ty(t, Type::Bool, "the left side of `U`"));
                            let t = self.expr(target, ctx).filter(|t| self.expect_ty(t, Type::Bool, "the right side of `U`"));
                            match (s, t) {
                                (Some(stay), Some(target)) => Some(Path::Until { stay, target }),
                                _ => None,
                            }
                        }
                    };
                    if !discrete {
                        self.error(
                            Code::WrongModelKind,
                            head,
                            "probability properties need a discrete model",
                            "Pmax/Pmin in a continuous model",
                            "continuous specs check `heldout fn == 0` and `policy safe`",
                        );
                        continue;
                    }
                    match (path, b) {
                        (Some(path), Some(bound)) => PropertyKind::Prob { opt: *opt, path, cmp: *cmp, bound },
                        _ => continue,
                    }
                }
                ast::PropertyKind::Reward { opt, reward, target, cmp, bound } => {
                    let idx = match reward {
                        Some(r) => match rewards.iter().position(|x| x.name.as_deref() == Some(r.name.as_str())) {
                            Some(i) => Some(i),
                            None => {
                                let names: Vec<String> = rewards.iter().filter_map(|x| x.name.clone()).collect();
                                let help = suggest_or(&r.name, names.iter().map(String::as_str), || {
                                    format!("declare it with `reward {}: {{ … }}`", r.name)
                                });
                                self.error(Code::Undefined, r.span, format!("reward `{}` is not declared", r.name), "unknown reward", help);
                                None
                            }
                        },
                        None if rewards.is_empty() => {
                            self.error(
                                Code::Undefined,
                                head,
                                "the property needs a reward but the spec declares none",
                                "no reward",
                                "add `reward …` to the spec",
                            );
                            None
                        }
                        None => Some(0),
                    };
                    let t = self.expr(target, ctx).filter(|t| self.expect_ty(t, Type::Bool, "a reward target"));
                    let b = self.const_real(bound, "a reward bound");
                    if !discrete {
                        self.error(
                            Code::WrongModelKind,
                            head,
                            "expected-reward properties need a discrete model",
                            "Rmax/Rmin in a continuous model",
                            "use an `objective` for continuous models",
                        );
                        continue;
                    }
                    match (idx, t, b) {
                        (Some(reward), Some(target), Some(bound)) => PropertyKind::Reward { opt: *opt, reward, target, cmp: *cmp, bound },
                        _ => continue,
                    }
                }
                ast::PropertyKind::Heldout { cmp, bound, grid } => {
                    let b = self.positive(bound, "a false-negative bound", true);
                    let g = match grid {
                        Some(g) => self.const_count(g, "a held-out grid size", 2).map(Some),
                        None => Some(None),
                    };
                    if discrete {
                        self.error(
                            Code::WrongModelKind,
                            head,
                            "`heldout` properties need a continuous model",
                            "held-out check in a discrete model",
                            "discrete models are verified exactly: use `Pmax(F unsafe) <= b`",
                        );
                        continue;
                    }
                    match (b, g) {
                        (Some(bound), Some(grid)) => PropertyKind::Heldout { cmp: *cmp, bound, grid },
                        _ => continue,
                    }
                }
                ast::PropertyKind::PolicySafe { horizon } => {
                    let h = match horizon {
                        Some(h) => match self.const_count(h, "a horizon", 1) {
                            Some(h) => Some(h),
                            None => continue,
                        },
                        None => None,
                    };
                    PropertyKind::PolicySafe { horizon: h }
                }
            };
            out.push(Property { name, kind, span: p.span });
        }
        out
    }

    fn prob_bound(&mut self, bound: &ast::Expr) -> Option<f64> {
        let b = self.const_real(bound, "a probability bound")?;
        if !(0.0..=1.0).contains(&b) {
            self.error(
                Code::BoundRange,
                bound.span,
                format!("probability bound {b} is outside [0, 1]"),
                "not a probability",
                "probability bounds lie between 0 and 1",
            );
            return None;
        }
        Some(b)
    }

    fn warn_unused(&mut self) {
        let mut unused = Vec::new();
        for (name, (sym, span)) in &self.symbols {
            if matches!(sym, Sym::Param(_) | Sym::Const(_) | Sym::Formula(_)) && !self.used.contains(name) {
                unused.push((name.clone(), *sym, *span));
            }
        }
        unused.sort_by_key(|u| u.2.start);
        for (name, sym, span) in unused {
            self.error(
                Code::Unused,
                span,
                format!("{} `{name}` is never used", sym.describe()),
                "declared but never used",
                "remove it, or use it; unused parameters still multiply the ensemble's size",
            );
        }
    }
}

fn allowed_help(ctx: Ctx) -> String {
    let mut parts = Vec::new();
    if ctx.state {
        parts.push("state variables");
    }
    if ctx.next {
        parts.push("next-state values");
    }
    if ctx.action {
        parts.push("action variables");
    }
    if ctx.param {
        parts.push("parameters");
    }
    if ctx.theta {
        parts.push("policy parameters");
    }
    parts.push("constants");
    format!("{} may use {}", ctx.what, parts.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn codes(src: &str) -> Vec<Code> {
        let spec = crate::parser::parse(src).expect("parses");
        let (_, d) = check(&spec);
        d.into_iter().map(|d| d.code).collect()
    }

    #[test]
    fn all_errors_reported() {
        let c = codes("spec s state x: real in [2, 1] action u: real in [0, 1] dynamics { x' = y + z } unsafe x < 0");
        assert!(c.contains(&Code::EmptyInterval));
        assert_eq!(c.iter().filter(|c| **c == Code::Undefined).count(), 2);
    }

    #[test]
    fn constants_fold_and_cycles_are_caught() {
        let c = codes("spec s const a = b + 1 const b = a state x: bool action go transitions { [go] true -> (x' = true) } unsafe x");
        assert!(c.contains(&Code::Cycle), "{c:?}");
    }

    #[test]
    fn good_discrete_model() {
        let spec = crate::parser::parse(
            "spec egg const eps = 0.01 delta 0.05 state egg: {on_table, broken} init on_table action gently, hard
             transitions { [gently] egg == on_table -> eps: (egg' = broken) + 1 - eps: true  [hard] egg == on_table -> (egg' = broken) }
             unsafe broken_egg: egg == broken
             verify { Pmax(F unsafe) <= 0.5 }",
        )
        .expect("parses");
        let (m, d) = check(&spec);
        assert!(d.is_empty(), "{d:?}");
        let m = m.expect("model");
        assert_eq!(m.commands.len(), 2);
        assert_eq!(m.delta, 0.05);
        let ExprKind::Lit(Value::Real(p)) = m.commands[0].branches[1].prob.kind else { panic!("folded") };
        assert!((p - 0.99).abs() < 1e-12);
    }
}
