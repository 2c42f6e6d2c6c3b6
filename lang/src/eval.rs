//! A reference evaluator for checked expressions: simple, allocation-free per node, and
//! strict (no silent NaN: a non-finite result is an error). The checker folds constants with
//! it; the discrete state-space builder uses it for guards and updates; compiled expression
//! programs are tested against it.

use crate::ast::{BinOp, Span, UnOp};
use crate::model::{Expr, ExprKind, Func, Value};
use std::fmt;

/// Values for everything an expression may refer to. Missing entries are evaluation errors.
#[derive(Debug, Clone, Copy, Default)]
pub struct Env<'a> {
    /// Current state, indexed like [`crate::model::Model::states`].
    pub state: &'a [Value],
    /// Next state (for rewards over `x'`).
    pub next: &'a [Value],
    /// Continuous action values.
    pub action: &'a [f64],
    /// Parameter values.
    pub param: &'a [f64],
    /// Policy parameters.
    pub theta: &'a [f64],
}

/// Why an evaluation failed.
#[derive(Debug, Clone, PartialEq)]
pub enum EvalErrorKind {
    /// Integer or real division by zero.
    DivisionByZero,
    /// Integer overflow.
    Overflow,
    /// A real result that is NaN or infinite (e.g. `ln(0)`, `sqrt(-1)`).
    NotFinite,
    /// A reference the environment does not provide.
    Unbound(&'static str, usize),
    /// Operand values of an unexpected type (a checker bug, reported rather than panicking).
    Type,
}

/// An evaluation error at a location.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalError {
    /// What went wrong.
    pub kind: EvalErrorKind,
    /// The sub-expression where it happened.
    pub span: Span,
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            EvalErrorKind::DivisionByZero => write!(f, "division by zero"),
            EvalErrorKind::Overflow => write!(f, "integer overflow"),
            EvalErrorKind::NotFinite => write!(f, "result is not a finite number"),
            EvalErrorKind::Unbound(what, i) => write!(f, "no value for {what} #{i}"),
            EvalErrorKind::Type => write!(f, "operand of unexpected type"),
        }
    }
}

impl std::error::Error for EvalError {}

fn err<T>(kind: EvalErrorKind, span: Span) -> Result<T, EvalError> {
    Err(EvalError { kind, span })
}

fn real(v: f64, span: Span) -> Result<Value, EvalError> {
    if v.is_finite() {
        Ok(Value::Real(v))
    } else {
        err(EvalErrorKind::NotFinite, span)
    }
}

fn num(v: Value, span: Span) -> Result<f64, EvalError> {
    v.as_f64().map_or_else(|| err(EvalErrorKind::Type, span), Ok)
}

fn boolean(v: Value, span: Span) -> Result<bool, EvalError> {
    v.as_bool().map_or_else(|| err(EvalErrorKind::Type, span), Ok)
}

fn lookup<T: Copy>(slice: &[T], i: usize, what: &'static str, span: Span) -> Result<T, EvalError> {
    slice.get(i).copied().map_or_else(|| err(EvalErrorKind::Unbound(what, i), span), Ok)
}

/// Evaluate `e` in `env`.
pub fn eval(e: &Expr, env: &Env<'_>) -> Result<Value, EvalError> {
    let span = e.span;
    match &e.kind {
        ExprKind::Lit(v) => Ok(*v),
        ExprKind::State(i) => lookup(env.state, *i, "state variable", span),
        ExprKind::Next(i) => lookup(env.next, *i, "next-state variable", span),
        ExprKind::Action(i) => lookup(env.action, *i, "action", span).map(Value::Real),
        ExprKind::Param(i) => lookup(env.param, *i, "parameter", span).map(Value::Real),
        ExprKind::Theta(i) => lookup(env.theta, *i, "policy parameter", span).map(Value::Real),
        ExprKind::Unary(op, a) => {
            let v = eval(a, env)?;
            match (op, v) {
                (UnOp::Not, Value::Bool(b)) => Ok(Value::Bool(!b)),
                (UnOp::Neg, Value::Int(i)) => i.checked_neg().map(Value::Int).map_or_else(|| err(EvalErrorKind::Overflow, span), Ok),
                (UnOp::Neg, Value::Real(r)) => Ok(Value::Real(-r)),
                _ => err(EvalErrorKind::Type, span),
            }
        }
        ExprKind::Binary(op, a, b) => eval_binary(*op, a, b, env, span),
        ExprKind::If(c, a, b) => {
            if boolean(eval(c, env)?, c.span)? {
                eval(a, env)
            } else {
                eval(b, env)
            }
        }
        ExprKind::Call(f, args) => eval_call(*f, args, env, span),
    }
}

fn eval_binary(op: BinOp, a: &Expr, b: &Expr, env: &Env<'_>, span: Span) -> Result<Value, EvalError> {
    // Logical operators short-circuit.
    match op {
        BinOp::And => return Ok(Value::Bool(boolean(eval(a, env)?, a.span)? && boolean(eval(b, env)?, b.span)?)),
        BinOp::Or => return Ok(Value::Bool(boolean(eval(a, env)?, a.span)? || boolean(eval(b, env)?, b.span)?)),
        BinOp::Implies => return Ok(Value::Bool(!boolean(eval(a, env)?, a.span)? || boolean(eval(b, env)?, b.span)?)),
        _ => {}
    }
    let x = eval(a, env)?;
    let y = eval(b, env)?;
    match op {
        BinOp::Eq | BinOp::Ne => {
            let same = match (x, y) {
                (Value::Bool(p), Value::Bool(q)) => p == q,
                (Value::Enum(e1, v1), Value::Enum(e2, v2)) => e1 == e2 && v1 == v2,
                (Value::Int(p), Value::Int(q)) => p == q,
                _ => num(x, a.span)? == num(y, b.span)?,
            };
            Ok(Value::Bool(if op == BinOp::Eq { same } else { !same }))
        }
        BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {
            let ord = match (x, y) {
                (Value::Int(p), Value::Int(q)) => p.partial_cmp(&q),
                _ => num(x, a.span)?.partial_cmp(&num(y, b.span)?),
            };
            let Some(ord) = ord else { return err(EvalErrorKind::NotFinite, span) };
            let r = match op {
                BinOp::Lt => ord.is_lt(),
                BinOp::Le => ord.is_le(),
                BinOp::Gt => ord.is_gt(),
                _ => ord.is_ge(),
            };
            Ok(Value::Bool(r))
        }
        BinOp::Add | BinOp::Sub | BinOp::Mul => match (x, y) {
            (Value::Int(p), Value::Int(q)) => {
                let r = match op {
                    BinOp::Add => p.checked_add(q),
                    BinOp::Sub => p.checked_sub(q),
                    _ => p.checked_mul(q),
                };
                r.map(Value::Int).map_or_else(|| err(EvalErrorKind::Overflow, span), Ok)
            }
            _ => {
                let (p, q) = (num(x, a.span)?, num(y, b.span)?);
                real(
                    match op {
                        BinOp::Add => p + q,
                        BinOp::Sub => p - q,
                        _ => p * q,
                    },
                    span,
                )
            }
        },
        BinOp::Div => {
            let (p, q) = (num(x, a.span)?, num(y, b.span)?);
            if q == 0.0 {
                return err(EvalErrorKind::DivisionByZero, span);
            }
            real(p / q, span)
        }
        BinOp::Pow => power(x, y, span),
        BinOp::And | BinOp::Or | BinOp::Implies => err(EvalErrorKind::Type, span),
    }
}

fn power(x: Value, y: Value, span: Span) -> Result<Value, EvalError> {
    match (x, y) {
        (Value::Int(p), Value::Int(q)) => {
            let Ok(q) = u32::try_from(q) else { return err(EvalErrorKind::Overflow, span) };
            p.checked_pow(q).map(Value::Int).map_or_else(|| err(EvalErrorKind::Overflow, span), Ok)
        }
        _ => real(num(x, span)?.powf(num(y, span)?), span),
    }
}

fn eval_call(f: Func, args: &[Expr], env: &Env<'_>, span: Span) -> Result<Value, EvalError> {
    let arg = |i: usize| -> Result<Value, EvalError> {
        match args.get(i) {
            Some(a) => eval(a, env),
            None => err(EvalErrorKind::Type, span),
        }
    };
    match f {
        Func::Min | Func::Max => {
            let mut acc = arg(0)?;
            for a in args.iter().skip(1) {
                let v = eval(a, env)?;
                acc = match (acc, v) {
                    (Value::Int(p), Value::Int(q)) => Value::Int(if f == Func::Min { p.min(q) } else { p.max(q) }),
                    _ => {
                        let (p, q) = (num(acc, span)?, num(v, a.span)?);
                        Value::Real(if f == Func::Min { p.min(q) } else { p.max(q) })
                    }
                };
            }
            Ok(acc)
        }
        Func::Abs => match arg(0)? {
            Value::Int(i) => i.checked_abs().map(Value::Int).map_or_else(|| err(EvalErrorKind::Overflow, span), Ok),
            v => Ok(Value::Real(num(v, span)?.abs())),
        },
        Func::Floor | Func::Ceil => match arg(0)? {
            Value::Int(i) => Ok(Value::Int(i)),
            v => {
                let r = num(v, span)?;
                let r = if f == Func::Floor { r.floor() } else { r.ceil() };
                if r.is_finite() && r.abs() < 9.0e15 {
                    #[expect(clippy::cast_possible_truncation, reason = "range checked just above")]
                    Ok(Value::Int(r as i64))
                } else {
                    err(EvalErrorKind::Overflow, span)
                }
            }
        },
        Func::Pow => power(arg(0)?, arg(1)?, span),
        Func::Mod => match (arg(0)?, arg(1)?) {
            (Value::Int(_), Value::Int(0)) => err(EvalErrorKind::DivisionByZero, span),
            (Value::Int(p), Value::Int(q)) => Ok(Value::Int(p.rem_euclid(q))),
            _ => err(EvalErrorKind::Type, span),
        },
        Func::Ln | Func::Exp | Func::Sqrt | Func::Sin | Func::Cos => {
            let r = num(arg(0)?, span)?;
            real(
                match f {
                    Func::Ln => r.ln(),
                    Func::Exp => r.exp(),
                    Func::Sqrt => r.sqrt(),
                    Func::Sin => r.sin(),
                    _ => r.cos(),
                },
                span,
            )
        }
    }
}
