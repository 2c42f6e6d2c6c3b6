//! Constant expressions: typed, folded to a literal, and checked against what the slot needs.
//!
//! Constants are evaluated lazily ([`Checker::const_value`], with cycle detection); ranges,
//! counts, positive settings and initial values all go through the helpers here so that the
//! wording of "must be a constant / a number / an integer ≥ n / in range" errors is one place.

use super::{type_name, Checker, Ctx, Lazy};
use crate::ast::{self, Span};
use crate::diagnostics::Code;
use crate::model::*;

impl<'a> Checker<'a> {
    /// The value of constant `i`, evaluated on first use; a constant reached while being evaluated is a cycle.
    pub(super) fn const_value(&mut self, i: usize) -> Option<Value> {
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
                    let (wanted, found) = (type_name(t, &self.enums), type_name(v.ty(), &self.enums));
                    self.error(
                        Code::TypeMismatch,
                        value.span,
                        format!("constant `{}` is declared {wanted} but its value is {found}", name.name),
                        format!("this is {found}"),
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

    /// Type a constant expression and evaluate it.
    pub(super) fn const_expr(&mut self, e: &ast::Expr, what: &'static str) -> Option<Value> {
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

    /// A constant expression that must be a number (ints widen to reals).
    pub(super) fn const_real(&mut self, e: &ast::Expr, what: &'static str) -> Option<f64> {
        let v = self.const_expr(e, what)?;
        match v.as_f64() {
            Some(x) => Some(x),
            None => {
                let found = type_name(v.ty(), &self.enums);
                self.error(
                    Code::TypeMismatch,
                    e.span,
                    format!("{what} must be a number, found {found}"),
                    format!("this is {found}"),
                    "write a number here",
                );
                None
            }
        }
    }

    /// A constant expression that must be an integer.
    pub(super) fn const_int(&mut self, e: &ast::Expr, what: &'static str) -> Option<i64> {
        let v = self.const_expr(e, what)?;
        match v {
            Value::Int(k) => Some(k),
            v => {
                let found = type_name(v.ty(), &self.enums);
                self.error(
                    Code::TypeMismatch,
                    e.span,
                    format!("{what} must be an integer, found {found}"),
                    format!("this is {found}"),
                    "write an integer literal (without a decimal point) or use floor()/ceil()",
                );
                None
            }
        }
    }

    /// A constant expression that must be an integer in `[min, u32::MAX]` (sizes, counts, seeds).
    pub(super) fn const_count(&mut self, e: &ast::Expr, what: &'static str, min: i64) -> Option<u32> {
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

    /// A constant number that must be `> 0` (or `≥ 0` when `allow_zero`).
    pub(super) fn positive(&mut self, e: &ast::Expr, what: &'static str, allow_zero: bool) -> Option<f64> {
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

    /// The bounds of an interval `[lo, hi]`, both constant numbers with `lo ≤ hi`.
    pub(super) fn real_range(&mut self, lo: &ast::Expr, hi: &ast::Expr) -> Option<(f64, f64)> {
        let low = self.const_real(lo, "a range bound");
        let high = self.const_real(hi, "a range bound");
        let (low, high) = (low?, high?);
        if low > high {
            self.empty_interval(lo.span.join(hi.span), low, high);
            return None;
        }
        Some((low, high))
    }

    /// Report an interval whose lower bound exceeds its upper bound.
    pub(super) fn empty_interval(&mut self, span: Span, lo: f64, hi: f64) {
        self.error(
            Code::EmptyInterval,
            span,
            format!("empty interval: lower bound {lo} is greater than upper bound {hi}"),
            "lower end exceeds upper end",
            "write the interval as [low, high]",
        );
    }

    /// Convert a constant value to a variable's type and check it lies in the variable's domain.
    pub(super) fn fit_domain(&mut self, v: Value, domain: &Domain, ty: Type, span: Span, var: &str, what: &str) -> Option<Value> {
        let v = match (ty, v) {
            (Type::Real, Value::Int(k)) => Value::Real(k as f64),
            (t, v) if v.ty() == t => v,
            (t, v) => {
                let (wanted, found) = (type_name(t, &self.enums), type_name(v.ty(), &self.enums));
                self.error(
                    Code::TypeMismatch,
                    span,
                    format!("{what} of `{var}` must be {wanted}, found {found}"),
                    format!("this is {found}"),
                    format!("give `{var}` a value of type {wanted}"),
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
}
