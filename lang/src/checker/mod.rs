//! The checker: [`ast::Spec`] → [`model::Model`](crate::model::Model), collecting *every* semantic error.
//!
//! Work proceeds in passes: declare names, type and fold expressions, then check per-item rules.
//! On an error the offending sub-expression is dropped (`None`) so that one mistake does not
//! cascade into many.
//!
//! The passes are split by concern: `names` (pass 1: the model kind and the symbol table),
//! `constants` (constant folding and range checks), `expressions` (typing in a context),
//! `assemble` (pass 2: the model), and one module per kind of item: `discrete`,
//! `continuous`, `rewards`, `settings`, `policy`, `properties`. This module holds the entry
//! point [`check`] and the state they share: the symbol table and the `Checker` context.

mod assemble;
mod constants;
mod continuous;
mod discrete;
mod expressions;
mod interval;
mod names;
mod policy;
mod properties;
mod regions;
mod rewards;
mod settings;
mod shield;

use crate::ast::{self, Ident, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use crate::suggest::suggest_or;
use std::collections::{BTreeSet, HashMap};

/// Default δ when the spec does not set one.
pub const DEFAULT_DELTA: f64 = 1e-6;
/// Default per-parameter grid size.
pub const DEFAULT_GRID: u32 = 16;

/// Check a parsed spec. Returns the model when there are no errors, and every diagnostic
/// (errors and warnings) in source order.
pub fn check(spec: &ast::Spec) -> (Option<Model>, Vec<Diagnostic>) {
    let d = check_detailed(spec);
    (d.model, d.diagnostics)
}

/// The keys a `classifier { … }` block accepts.
pub const CLASSIFIER_KEYS: [&str; 7] = ["kernel", "gamma", "c_unsafe", "c_safe", "fn_target", "exclusion_radius", "calibration"];
/// The keys a `search { … }` block accepts.
pub const SEARCH_KEYS: [&str; 5] = ["iterations", "trust_region", "regularization", "margin", "samples"];

/// What [`check_detailed`] finds: [`check`]'s model and diagnostics, and the folded value of
/// every constant that folded (for editors; the model has constants substituted).
#[derive(Debug, Clone)]
pub struct Detailed {
    /// The model, present exactly when there are no errors.
    pub model: Option<Model>,
    /// Every diagnostic, as [`check`] returns them.
    pub diagnostics: Vec<Diagnostic>,
    /// `(name, value)` of each constant whose value folded, in declaration order; present even
    /// when other parts of the spec have errors.
    pub constants: Vec<(String, Value)>,
}

/// [`check`], keeping the folded constants too.
pub fn check_detailed(spec: &ast::Spec) -> Detailed {
    let mut checker = Checker::new(spec);
    let model = checker.run();
    let constants = checker
        .consts
        .iter()
        .zip(&checker.const_vals)
        .filter_map(|((name, _, _), v)| match v {
            Lazy::Done(Some(v)) => Some((name.name.clone(), *v)),
            _ => None,
        })
        .collect();
    let mut diags = checker.diags;
    diags.sort_by(|a, b| (a.span.start, a.code, &a.message).cmp(&(b.span.start, b.code, &b.message)));
    diags.dedup_by(|a, b| a.code == b.code && a.span.start == b.span.start && a.message == b.message);
    let ok = !diags.iter().any(Diagnostic::is_error);
    Detailed { model: if ok { model } else { None }, diagnostics: diags, constants }
}

/// What a declared name stands for, with its index in the matching `Checker` list.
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

/// The kinds of state predicate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PredKind {
    Unsafe,
    Goal,
    Label,
    Region(ast::RegionClass),
}

impl Sym {
    /// The kind of name, with its article, as used in messages ("a constant").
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
            Sym::Pred(PredKind::Region(ast::RegionClass::Safe), _) => "a declared safe region",
            Sym::Pred(PredKind::Region(ast::RegionClass::Critical), _) => "a declared critical region",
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
    /// An empty checker for `spec`.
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

/// A lazily evaluated value: not started, being evaluated (a cycle if reached again), or done.
enum Lazy<T> {
    Todo,
    Busy,
    Done(Option<T>),
}

/// The checker's shared state: the symbol table, the declarations collected in pass 1, and the
/// diagnostics so far. Each pass lives in its own module as an `impl Checker` block.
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
    /// Current recursion depth of expression typing (bounded by `nesting::MAX_TREE_DEPTH`).
    depth: usize,
    /// Whether an `E0003` has been reported (it is reported once).
    too_deep_reported: bool,
}

/// A type as named in messages (`real`, enum `mode`).
fn type_name(t: Type, enums: &[EnumType]) -> String {
    match t {
        Type::Bool => "bool".into(),
        Type::Int => "int".into(),
        Type::Real => "real".into(),
        Type::Enum(e) => format!("enum `{}`", enums.get(e).map(|x| x.name.as_str()).unwrap_or("?")),
    }
}

/// Int or real.
fn is_num(t: Type) -> bool {
    matches!(t, Type::Int | Type::Real)
}

/// A literal expression node.
fn lit(v: Value, span: Span) -> Expr {
    Expr { kind: ExprKind::Lit(v), ty: v.ty(), span }
}

impl<'a> Checker<'a> {
    /// An empty checker for `spec`.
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
            depth: 0,
            too_deep_reported: false,
        }
    }

    /// Record an error with a label and a help line.
    fn error(&mut self, code: Code, span: Span, msg: impl Into<String>, label: impl Into<String>, help: impl Into<String>) {
        self.diags.push(Diagnostic::new(code, span, msg, label, help));
    }

    /// Enter a name into the symbol table; a duplicate is reported and returns `false`.
    fn declare(&mut self, id: &Ident, sym: Sym) -> bool {
        if let Some((prev, prev_span)) = self.symbols.get(&id.name) {
            let duplicate = Diagnostic::new(
                Code::Duplicate,
                id.span,
                format!("`{}` is declared twice", id.name),
                "declared again here",
                format!("rename one of them; the first declaration is {}", prev.describe()),
            )
            .with_related(*prev_span, "first declared here");
            self.diags.push(duplicate);
            return false;
        }
        self.symbols.insert(id.name.clone(), (sym, id.span));
        true
    }

    /// Every declared name, sorted (for "did you mean" suggestions).
    fn names(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self.symbols.keys().map(String::as_str).collect();
        names.sort_unstable();
        names
    }

    /// Report an undeclared name, with a suggestion when one is close.
    fn undefined(&mut self, name: &str, span: Span, what: &str) {
        let mut names = self.names();
        // `unsafe` and `goal` are predicates usable in expressions: `gaol` means `goal`.
        if what == "used here" {
            names.extend(["goal", "unsafe"]);
        }
        let discrete = self.kind == ModelKind::Discrete;
        let help = suggest_or(name, names.iter().copied(), || {
            if discrete {
                format!("declare `{name}` first, e.g. `state {name}: int in [0, 10]` or `const {name} = 1`")
            } else {
                format!("declare `{name}` first, e.g. `state {name}: real in [0, 1]`, `param {name}: real in [0, 1]` or `const {name} = 1`")
            }
        });
        self.error(Code::Undefined, span, format!("cannot find `{name}` in this spec"), format!("not declared ({what})"), help);
    }

    /// All passes in order; the model is returned even when errors were found (the caller drops it).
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

    /// Warn about parameters, constants and formulas that are declared but never used.
    fn warn_unused(&mut self) {
        // Past the nesting limit the rest of a chain of definitions was never visited: its
        // names would be reported as unused although they are not.
        if self.too_deep_reported {
            return;
        }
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
