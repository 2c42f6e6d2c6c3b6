//! Checked expressions compiled to closures over a packed integer state.
//!
//! The explicit-state builder evaluates guards, probabilities and updates millions of times;
//! walking the [`Expr`] tree with [`safespec_lang::eval`] for each would dominate the build.
//! Here every node becomes a boxed closure specialised for its type: booleans, enum variants
//! and integers are `i64` in the state slice, reals are `f64`. The semantics (checked integer
//! arithmetic, no silent NaN, short-circuit logic, int-to-real promotion) are exactly those of
//! the reference evaluator, which the tests use as the oracle.

use super::BuildError;
use safespec_lang::ast::{BinOp, Span, UnOp};
use safespec_lang::eval::{EvalError, EvalErrorKind};
use safespec_lang::model::{Expr, ExprKind, Func, Type, Value};

type R<T> = Result<T, EvalError>;
/// A compiled integer-valued expression (ints, enum variant indices).
pub type IntFn = Box<dyn Fn(&[i64]) -> R<i64> + Send + Sync>;
/// A compiled real-valued expression.
pub type RealFn = Box<dyn Fn(&[i64]) -> R<f64> + Send + Sync>;
/// A compiled boolean expression.
pub type BoolFn = Box<dyn Fn(&[i64]) -> R<bool> + Send + Sync>;

fn fail<T>(kind: EvalErrorKind, span: Span) -> R<T> {
    Err(EvalError { kind, span })
}

fn unsupported(e: &Expr, what: &str) -> BuildError {
    BuildError::Unsupported { what: what.to_string(), span: e.span }
}

fn finite(v: f64, span: Span) -> R<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        fail(EvalErrorKind::NotFinite, span)
    }
}

fn is_intlike(t: Type) -> bool {
    matches!(t, Type::Int | Type::Enum(_))
}

/// Compile an expression whose value is stored as an integer in the state slice: ints and
/// enums directly, booleans as 0/1.
pub fn compile_stored(e: &Expr) -> Result<IntFn, BuildError> {
    match e.ty {
        Type::Bool => {
            let f = compile_bool(e)?;
            Ok(Box::new(move |s| f(s).map(i64::from)))
        }
        Type::Int | Type::Enum(_) => compile_int(e),
        Type::Real => Err(unsupported(e, "a real-valued state update in a discrete model")),
    }
}

/// Compile an integer- or enum-typed expression.
pub fn compile_int(e: &Expr) -> Result<IntFn, BuildError> {
    let span = e.span;
    if !is_intlike(e.ty) {
        return Err(unsupported(e, "a non-integer expression where an integer is needed"));
    }
    Ok(match &e.kind {
        ExprKind::Lit(Value::Int(i)) => {
            let i = *i;
            Box::new(move |_| Ok(i))
        }
        ExprKind::Lit(Value::Enum(_, v)) => {
            let v = i64::try_from(*v).map_err(|_| unsupported(e, "an enum with too many variants"))?;
            Box::new(move |_| Ok(v))
        }
        ExprKind::State(i) => {
            let i = *i;
            Box::new(move |s| s.get(i).copied().map_or_else(|| fail(EvalErrorKind::Unbound("state variable", i), span), Ok))
        }
        ExprKind::Unary(UnOp::Neg, a) => {
            let a = compile_int(a)?;
            Box::new(move |s| a(s)?.checked_neg().map_or_else(|| fail(EvalErrorKind::Overflow, span), Ok))
        }
        ExprKind::Binary(op @ (BinOp::Add | BinOp::Sub | BinOp::Mul | BinOp::Pow), a, b) => {
            let (fa, fb) = (compile_int(a)?, compile_int(b)?);
            match op {
                BinOp::Add => Box::new(move |s| fa(s)?.checked_add(fb(s)?).map_or_else(|| fail(EvalErrorKind::Overflow, span), Ok)),
                BinOp::Sub => Box::new(move |s| fa(s)?.checked_sub(fb(s)?).map_or_else(|| fail(EvalErrorKind::Overflow, span), Ok)),
                BinOp::Mul => Box::new(move |s| fa(s)?.checked_mul(fb(s)?).map_or_else(|| fail(EvalErrorKind::Overflow, span), Ok)),
                _ => Box::new(move |s| int_pow(fa(s)?, fb(s)?, span)),
            }
        }
        ExprKind::If(c, a, b) => {
            let (fc, fa, fb) = (compile_bool(c)?, compile_int(a)?, compile_int(b)?);
            Box::new(move |s| if fc(s)? { fa(s) } else { fb(s) })
        }
        ExprKind::Call(f, args) => compile_int_call(e, *f, args)?,
        _ => return Err(unsupported(e, "this integer expression form")),
    })
}

fn int_pow(p: i64, q: i64, span: Span) -> R<i64> {
    let Ok(q) = u32::try_from(q) else { return fail(EvalErrorKind::Overflow, span) };
    p.checked_pow(q).map_or_else(|| fail(EvalErrorKind::Overflow, span), Ok)
}

fn compile_int_call(e: &Expr, f: Func, args: &[Expr]) -> Result<IntFn, BuildError> {
    let span = e.span;
    let first = args.first().ok_or_else(|| unsupported(e, "a call without arguments"))?;
    Ok(match f {
        Func::Min | Func::Max => {
            let fs = args.iter().map(compile_int).collect::<Result<Vec<_>, _>>()?;
            let is_min = f == Func::Min;
            Box::new(move |s| {
                let mut acc: Option<i64> = None;
                for g in &fs {
                    let v = g(s)?;
                    acc = Some(match acc {
                        None => v,
                        Some(a) if is_min => a.min(v),
                        Some(a) => a.max(v),
                    });
                }
                acc.map_or_else(|| fail(EvalErrorKind::Type, span), Ok)
            })
        }
        Func::Abs => {
            let a = compile_int(first)?;
            Box::new(move |s| a(s)?.checked_abs().map_or_else(|| fail(EvalErrorKind::Overflow, span), Ok))
        }
        Func::Floor | Func::Ceil => {
            if is_intlike(first.ty) {
                compile_int(first)?
            } else {
                let a = compile_real(first)?;
                let is_floor = f == Func::Floor;
                Box::new(move |s| {
                    let r = a(s)?;
                    let r = if is_floor { r.floor() } else { r.ceil() };
                    if r.is_finite() && r.abs() < 9.0e15 {
                        Ok(r as i64)
                    } else {
                        fail(EvalErrorKind::Overflow, span)
                    }
                })
            }
        }
        Func::Pow => {
            let b = args.get(1).ok_or_else(|| unsupported(e, "pow with one argument"))?;
            let (fa, fb) = (compile_int(first)?, compile_int(b)?);
            Box::new(move |s| int_pow(fa(s)?, fb(s)?, span))
        }
        Func::Mod => {
            let b = args.get(1).ok_or_else(|| unsupported(e, "mod with one argument"))?;
            let (fa, fb) = (compile_int(first)?, compile_int(b)?);
            Box::new(move |s| {
                let (p, q) = (fa(s)?, fb(s)?);
                if q == 0 {
                    fail(EvalErrorKind::DivisionByZero, span)
                } else {
                    Ok(p.rem_euclid(q))
                }
            })
        }
        _ => return Err(unsupported(e, "this function in an integer context")),
    })
}

/// Compile a numeric expression as a real (integers widen, like the reference evaluator).
pub fn compile_real(e: &Expr) -> Result<RealFn, BuildError> {
    let span = e.span;
    if is_intlike(e.ty) {
        if matches!(e.ty, Type::Enum(_)) {
            return Err(unsupported(e, "an enum value used as a number"));
        }
        let f = compile_int(e)?;
        return Ok(Box::new(move |s| f(s).map(|i| i as f64)));
    }
    if e.ty != Type::Real {
        return Err(unsupported(e, "a non-numeric expression where a number is needed"));
    }
    Ok(match &e.kind {
        ExprKind::Lit(Value::Real(r)) => {
            let r = *r;
            Box::new(move |_| Ok(r))
        }
        ExprKind::Unary(UnOp::Neg, a) => {
            let a = compile_real(a)?;
            Box::new(move |s| a(s).map(|v| -v))
        }
        ExprKind::Binary(op, a, b) => {
            let (fa, fb) = (compile_real(a)?, compile_real(b)?);
            match op {
                BinOp::Add => Box::new(move |s| finite(fa(s)? + fb(s)?, span)),
                BinOp::Sub => Box::new(move |s| finite(fa(s)? - fb(s)?, span)),
                BinOp::Mul => Box::new(move |s| finite(fa(s)? * fb(s)?, span)),
                BinOp::Div => Box::new(move |s| {
                    let (p, q) = (fa(s)?, fb(s)?);
                    if q == 0.0 {
                        fail(EvalErrorKind::DivisionByZero, span)
                    } else {
                        finite(p / q, span)
                    }
                }),
                BinOp::Pow => Box::new(move |s| finite(fa(s)?.powf(fb(s)?), span)),
                _ => return Err(unsupported(e, "this operator in a numeric context")),
            }
        }
        ExprKind::If(c, a, b) => {
            let (fc, fa, fb) = (compile_bool(c)?, compile_real(a)?, compile_real(b)?);
            Box::new(move |s| if fc(s)? { fa(s) } else { fb(s) })
        }
        ExprKind::Call(f, args) => {
            let fs = args.iter().map(compile_real).collect::<Result<Vec<_>, _>>()?;
            let f = *f;
            match f {
                Func::Min | Func::Max => Box::new(move |s| {
                    let mut acc: Option<f64> = None;
                    for g in &fs {
                        let v = g(s)?;
                        acc = Some(match acc {
                            None => v,
                            Some(a) if f == Func::Min => a.min(v),
                            Some(a) => a.max(v),
                        });
                    }
                    acc.map_or_else(|| fail(EvalErrorKind::Type, span), Ok)
                }),
                Func::Abs | Func::Ln | Func::Exp | Func::Sqrt | Func::Sin | Func::Cos | Func::Pow => Box::new(move |s| {
                    let a = fs.first().map_or_else(|| fail(EvalErrorKind::Type, span), |g| g(s))?;
                    let r = match f {
                        Func::Abs => return Ok(a.abs()),
                        Func::Ln => a.ln(),
                        Func::Exp => a.exp(),
                        Func::Sqrt => a.sqrt(),
                        Func::Sin => a.sin(),
                        Func::Cos => a.cos(),
                        _ => {
                            let b = fs.get(1).map_or_else(|| fail(EvalErrorKind::Type, span), |g| g(s))?;
                            a.powf(b)
                        }
                    };
                    finite(r, span)
                }),
                _ => return Err(unsupported(e, "this function in a real context")),
            }
        }
        _ => return Err(unsupported(e, "this expression form in a discrete model")),
    })
}

/// Compile a boolean expression.
pub fn compile_bool(e: &Expr) -> Result<BoolFn, BuildError> {
    let span = e.span;
    if e.ty != Type::Bool {
        return Err(unsupported(e, "a non-boolean expression where a condition is needed"));
    }
    Ok(match &e.kind {
        ExprKind::Lit(Value::Bool(b)) => {
            let b = *b;
            Box::new(move |_| Ok(b))
        }
        ExprKind::State(i) => {
            let i = *i;
            Box::new(move |s| s.get(i).map_or_else(|| fail(EvalErrorKind::Unbound("state variable", i), span), |v| Ok(*v != 0)))
        }
        ExprKind::Unary(UnOp::Not, a) => {
            let a = compile_bool(a)?;
            Box::new(move |s| a(s).map(|v| !v))
        }
        ExprKind::If(c, a, b) => {
            let (fc, fa, fb) = (compile_bool(c)?, compile_bool(a)?, compile_bool(b)?);
            Box::new(move |s| if fc(s)? { fa(s) } else { fb(s) })
        }
        ExprKind::Binary(op, a, b) => compile_bool_binary(e, *op, a, b)?,
        _ => return Err(unsupported(e, "this boolean expression form")),
    })
}

fn compile_bool_binary(e: &Expr, op: BinOp, a: &Expr, b: &Expr) -> Result<BoolFn, BuildError> {
    let span = e.span;
    match op {
        BinOp::And | BinOp::Or | BinOp::Implies => {
            let (fa, fb) = (compile_bool(a)?, compile_bool(b)?);
            return Ok(match op {
                BinOp::And => Box::new(move |s| Ok(fa(s)? && fb(s)?)),
                BinOp::Or => Box::new(move |s| Ok(fa(s)? || fb(s)?)),
                _ => Box::new(move |s| Ok(!fa(s)? || fb(s)?)),
            });
        }
        BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {}
        _ => return Err(unsupported(e, "this operator in a condition")),
    }
    let exact = (a.ty == Type::Bool && b.ty == Type::Bool) || (is_intlike(a.ty) && a.ty == b.ty);
    if exact {
        let (fa, fb) = (compile_stored(a)?, compile_stored(b)?);
        return Ok(match op {
            BinOp::Eq => Box::new(move |s| Ok(fa(s)? == fb(s)?)),
            BinOp::Ne => Box::new(move |s| Ok(fa(s)? != fb(s)?)),
            BinOp::Lt => Box::new(move |s| Ok(fa(s)? < fb(s)?)),
            BinOp::Le => Box::new(move |s| Ok(fa(s)? <= fb(s)?)),
            BinOp::Gt => Box::new(move |s| Ok(fa(s)? > fb(s)?)),
            _ => Box::new(move |s| Ok(fa(s)? >= fb(s)?)),
        });
    }
    let (fa, fb) = (compile_real(a)?, compile_real(b)?);
    Ok(Box::new(move |s| {
        let (x, y) = (fa(s)?, fb(s)?);
        let Some(ord) = x.partial_cmp(&y) else { return fail(EvalErrorKind::NotFinite, span) };
        Ok(match op {
            BinOp::Eq => ord.is_eq(),
            BinOp::Ne => !ord.is_eq(),
            BinOp::Lt => ord.is_lt(),
            BinOp::Le => ord.is_le(),
            BinOp::Gt => ord.is_gt(),
            _ => ord.is_ge(),
        })
    }))
}
