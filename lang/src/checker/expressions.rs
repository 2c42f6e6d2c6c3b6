//! Typing of expressions: [`ast::Expr`] → typed [`Expr`], with constant folding.
//!
//! Every use site passes a [`Ctx`] saying which kinds of names may appear (state, next state,
//! actions, parameters, policy parameters, `unsafe`/`goal` atoms). Names resolve to literals
//! (constants, enum values), typed leaves, or the inlined body of a formula or predicate (with
//! cycle detection). A node whose children are all literals is evaluated on the spot.

use super::{is_num, lit, type_name, Checker, Ctx, PredKind, Sym};
use crate::ast::{self, BinOp, Span, UnOp};
use crate::diagnostics::{Code, Diagnostic};
use crate::eval::{eval, Env, EvalErrorKind};
use crate::model::*;
use crate::nesting::MAX_TREE_DEPTH;
use crate::suggest::suggest_or;

impl<'a> Checker<'a> {
    /// Report unless `e` has type `want` (an int is accepted where a real is wanted).
    pub(super) fn expect_ty(&mut self, e: &Expr, want: Type, what: &str) -> bool {
        let ok = e.ty == want || (want == Type::Real && e.ty == Type::Int);
        if !ok {
            let (wanted, found) = (type_name(want, &self.enums), type_name(e.ty, &self.enums));
            let help = match (want, e.ty) {
                (Type::Bool, _) => "write a condition, e.g. a comparison like `x > 0`".to_string(),
                (Type::Int, Type::Real) => "round explicitly with floor() or ceil()".to_string(),
                _ => format!("{what} needs a value of type {wanted}"),
            };
            self.error(Code::TypeMismatch, e.span, format!("{what} must be {wanted}, found {found}"), format!("this is {found}"), help);
        }
        ok
    }

    /// Report unless `e` is a number.
    pub(super) fn expect_num(&mut self, e: &Expr, what: &str) -> bool {
        if !is_num(e.ty) {
            let found = type_name(e.ty, &self.enums);
            self.error(
                Code::TypeMismatch,
                e.span,
                format!("{what} must be a number, found {found}"),
                format!("this is {found}"),
                format!("{what} needs a numeric expression"),
            );
            return false;
        }
        true
    }

    /// Report a name whose kind `ctx` does not allow, with the most specific code.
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

    /// Type `e` in context `ctx` and fold it; `None` after an error (already reported).
    ///
    /// Counts its own recursion (which also runs through inlined formulas, predicates and
    /// constants): past [`MAX_TREE_DEPTH`] levels the expression is refused with `E0003`, so that
    /// neither this checker nor any later stage recursing on the typed tree overflows the stack.
    pub(super) fn expr(&mut self, e: &ast::Expr, ctx: Ctx) -> Option<Expr> {
        if self.depth >= MAX_TREE_DEPTH {
            // Once is enough: every formula along a too-long chain would repeat it.
            if std::mem::replace(&mut self.too_deep_reported, true) {
                return None;
            }
            self.error(
                Code::TooDeep,
                e.span,
                format!("expression nested too deeply after inlining formulas, predicates and constants (more than {MAX_TREE_DEPTH} levels)"),
                "the nesting limit is exceeded here",
                "formulas and predicates are inlined where they are used: shorten the chain of definitions, or group long chains in balanced parentheses",
            );
            return None;
        }
        self.depth += 1;
        let typed = self.expr_node(e, ctx);
        self.depth -= 1;
        self.fold(typed?)
    }

    /// One node: a dispatcher with a small frame, since it is on the stack once per level.
    fn expr_node(&mut self, e: &ast::Expr, ctx: Ctx) -> Option<Expr> {
        let span = e.span;
        match &e.kind {
            ast::ExprKind::Number { text, value, is_int } => self.number(text, *value, *is_int, span),
            ast::ExprKind::Bool(b) => Some(lit(Value::Bool(*b), span)),
            ast::ExprKind::Var(name) => self.var(name, span, ctx),
            ast::ExprKind::Primed(name) => self.primed(name, span, ctx),
            ast::ExprKind::UnsafeAtom | ast::ExprKind::GoalAtom => self.atom(&e.kind, span, ctx),
            ast::ExprKind::Unary(op, operand) => self.unary_node(*op, operand, span, ctx),
            ast::ExprKind::Binary(op, lhs, rhs) => self.binary_node(*op, lhs, rhs, span, ctx),
            ast::ExprKind::Call(f, args) => self.call_node(f, args, span, ctx),
            ast::ExprKind::If(cond, then_branch, else_branch) => self.if_node(cond, then_branch, else_branch, span, ctx),
        }
    }

    fn unary_node(&mut self, op: UnOp, operand: &ast::Expr, span: Span, ctx: Ctx) -> Option<Expr> {
        let operand = self.expr(operand, ctx)?;
        self.unary(op, operand, span)
    }

    fn binary_node(&mut self, op: BinOp, lhs: &ast::Expr, rhs: &ast::Expr, span: Span, ctx: Ctx) -> Option<Expr> {
        let lhs = self.expr(lhs, ctx);
        let rhs = self.expr(rhs, ctx);
        self.binary(op, lhs?, rhs?, span)
    }

    fn call_node(&mut self, f: &ast::Ident, args: &[ast::Expr], span: Span, ctx: Ctx) -> Option<Expr> {
        // Every argument is typed (its own errors and uses count) even when the call itself is
        // wrong.
        let typed = args.iter().map(|a| self.expr(a, ctx)).collect();
        self.call(f, typed, span)
    }

    fn if_node(&mut self, cond: &ast::Expr, then_branch: &ast::Expr, else_branch: &ast::Expr, span: Span, ctx: Ctx) -> Option<Expr> {
        let cond = self.expr(cond, ctx);
        let then_branch = self.expr(then_branch, ctx);
        let else_branch = self.expr(else_branch, ctx);
        self.if_expr(cond?, then_branch?, else_branch?, span)
    }

    fn unary(&mut self, op: UnOp, operand: Expr, span: Span) -> Option<Expr> {
        match op {
            UnOp::Neg => {
                if !self.expect_num(&operand, "the operand of `-`") {
                    return None;
                }
                Some(Expr { ty: operand.ty, kind: ExprKind::Unary(UnOp::Neg, Box::new(operand)), span })
            }
            UnOp::Not => {
                if !self.expect_ty(&operand, Type::Bool, "the operand of `!`") {
                    return None;
                }
                Some(Expr { ty: Type::Bool, kind: ExprKind::Unary(UnOp::Not, Box::new(operand)), span })
            }
        }
    }

    // The node kinds below live in their own functions, and those that recurse do so before
    // calling them, so that only small frames sit on the stack per nesting level in unoptimised
    // builds (see `crate::nesting`).

    fn number(&mut self, text: &str, value: f64, is_int: bool, span: Span) -> Option<Expr> {
        Some(if is_int {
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
            lit(Value::Real(value), span)
        } else {
            self.error(Code::ConstEval, span, format!("number {text} is not finite"), "overflows to infinity", "use a smaller number");
            return None;
        })
    }

    fn primed(&mut self, name: &str, span: Span, ctx: Ctx) -> Option<Expr> {
        let sym = self.symbols.get(name).copied();
        match sym {
            None => {
                self.undefined(name, span, "primed variable");
                None
            }
            Some((Sym::State(i), _)) => {
                self.used.insert(name.to_string());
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
                Some(Expr { kind: ExprKind::Next(i), ty: self.states.get(i).map(|s| s.ty).unwrap_or(Type::Real), span })
            }
            Some((sym, _)) => {
                self.error(
                    Code::PrimeNonState,
                    span,
                    format!("`{name}` is {} and has no next value", sym.describe()),
                    "only state variables can be primed",
                    format!("remove the prime: write `{name}`"),
                );
                None
            }
        }
    }

    fn atom(&mut self, kind: &ast::ExprKind, span: Span, ctx: Ctx) -> Option<Expr> {
        let kind = if matches!(kind, ast::ExprKind::UnsafeAtom) { PredKind::Unsafe } else { PredKind::Goal };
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
        Some(d)
    }

    /// A call whose arguments are already typed (`None`: an argument had an error).
    fn call(&mut self, f: &ast::Ident, args: Vec<Option<Expr>>, span: Span) -> Option<Expr> {
        let Some(func) = Func::from_name(&f.name) else {
            let help = suggest_or(&f.name, Func::ALL.iter().map(|(_, n)| *n), || {
                format!("available functions: {}", Func::ALL.iter().map(|(_, n)| *n).collect::<Vec<_>>().join(", "))
            });
            self.error(Code::UnknownFunction, f.span, format!("unknown function `{}`", f.name), "not a built-in function", help);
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
            return None;
        }
        let mut typed = Vec::new();
        let mut ok = true;
        for a in args {
            match a {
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
        Some(Expr { kind: ExprKind::Call(func, typed), ty, span })
    }

    /// An `if` whose branches are already typed.
    fn if_expr(&mut self, cond: Expr, then_branch: Expr, else_branch: Expr, span: Span) -> Option<Expr> {
        if !self.expect_ty(&cond, Type::Bool, "the condition of `if`") {
            return None;
        }
        let ty = if then_branch.ty == else_branch.ty {
            then_branch.ty
        } else if is_num(then_branch.ty) && is_num(else_branch.ty) {
            Type::Real
        } else {
            let (then_type, else_type) = (type_name(then_branch.ty, &self.enums), type_name(else_branch.ty, &self.enums));
            self.error(
                Code::TypeMismatch,
                else_branch.span,
                format!("the branches of `if` have different types: {then_type} and {else_type}"),
                format!("this is {else_type}"),
                format!("make both branches {then_type}"),
            );
            return None;
        };
        Some(Expr { kind: ExprKind::If(Box::new(cond), Box::new(then_branch), Box::new(else_branch)), ty, span })
    }

    /// Type a binary operation from its already typed operands.
    fn binary(&mut self, op: BinOp, lhs: Expr, rhs: Expr, span: Span) -> Option<Expr> {
        let ty = match op {
            BinOp::And | BinOp::Or | BinOp::Implies => {
                let what = format!("an operand of `{}`", op.as_str());
                let ok = self.expect_ty(&lhs, Type::Bool, &what) & self.expect_ty(&rhs, Type::Bool, &what);
                if !ok {
                    return None;
                }
                Type::Bool
            }
            BinOp::Eq | BinOp::Ne => {
                let fine = (is_num(lhs.ty) && is_num(rhs.ty)) || lhs.ty == rhs.ty;
                if !fine {
                    let (lhs_type, rhs_type) = (type_name(lhs.ty, &self.enums), type_name(rhs.ty, &self.enums));
                    self.diags.push(
                        Diagnostic::new(
                            Code::BadOperands,
                            lhs.span,
                            format!("cannot compare {lhs_type} with {rhs_type} using `{}`", op.as_str()),
                            format!("this is {lhs_type}"),
                            "compare values of the same type",
                        )
                        .with_related(rhs.span, format!("this is {rhs_type}")),
                    );
                    return None;
                }
                Type::Bool
            }
            _ => {
                if !(is_num(lhs.ty) && is_num(rhs.ty)) {
                    let (lhs_type, rhs_type) = (type_name(lhs.ty, &self.enums), type_name(rhs.ty, &self.enums));
                    let is_cmp = matches!(op, BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge);
                    let help = if is_cmp {
                        "order comparisons need numbers; use `==` or `!=` for bools and enum values"
                    } else {
                        "arithmetic needs numbers on both sides"
                    };
                    self.diags.push(
                        Diagnostic::new(
                            Code::BadOperands,
                            lhs.span,
                            format!("operator `{}` cannot be applied to {lhs_type} and {rhs_type}", op.as_str()),
                            format!("this is {lhs_type}"),
                            help,
                        )
                        .with_related(rhs.span, format!("this is {rhs_type}")),
                    );
                    return None;
                }
                match op {
                    BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => Type::Bool,
                    BinOp::Div => Type::Real,
                    _ if lhs.ty == Type::Int && rhs.ty == Type::Int => Type::Int,
                    _ => Type::Real,
                }
            }
        };
        Some(Expr { kind: ExprKind::Binary(op, Box::new(lhs), Box::new(rhs)), ty, span })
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

    /// Resolve a name used as a value: check `ctx` allows it, record the use, inline formulas and predicates.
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

    /// The body of predicate `i` typed as a condition, with cycle detection.
    pub(super) fn pred(&mut self, i: usize, ctx: Ctx) -> Option<Expr> {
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
