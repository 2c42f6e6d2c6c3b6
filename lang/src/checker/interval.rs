//! Interval evaluation of checked state predicates over a box of real state values: the
//! checker's way to see, without sampling, that a predicate is false everywhere on a box.
//!
//! Only used to *prune* a search for a concrete state (see `regions`): a box is dropped when a
//! predicate is certainly false on it. Results are widened by a few ulps per operation so that
//! rounding never makes a predicate look certainly false where it holds; anything this module
//! does not bound tightly evaluates to "any value", which never prunes.

use crate::ast::{BinOp, UnOp};
use crate::model::{Expr, ExprKind, Func, Value};

/// A real interval `[lo, hi]` (possibly infinite), or a three-valued boolean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum IVal {
    /// Numbers in `[lo, hi]`.
    Num(f64, f64),
    /// `(may be false, may be true)`.
    Bool(bool, bool),
}

const ANY: IVal = IVal::Num(f64::NEG_INFINITY, f64::INFINITY);
const UNKNOWN: IVal = IVal::Bool(true, true);

/// Widen `[lo, hi]` outward by a few ulps (and a tiny absolute amount).
fn widen(lo: f64, hi: f64) -> IVal {
    if lo.is_nan() || hi.is_nan() {
        return ANY;
    }
    let pad = |v: f64| v.abs() * 4.0 * f64::EPSILON + f64::MIN_POSITIVE;
    IVal::Num(lo - pad(lo), hi + pad(hi))
}

fn num(v: IVal) -> Option<(f64, f64)> {
    match v {
        IVal::Num(l, h) => Some((l, h)),
        IVal::Bool(..) => None,
    }
}

fn truth(v: IVal) -> (bool, bool) {
    match v {
        IVal::Bool(f, t) => (f, t),
        IVal::Num(..) => (true, true),
    }
}

fn monotone(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> IVal {
    widen(f(lo), f(hi))
}

/// Bounds of `e` when every state variable `i` lies in `state[i]`. `Enum` and other
/// non-numeric values are not expected here (continuous models have real states only).
pub(super) fn eval(e: &Expr, state: &[(f64, f64)]) -> IVal {
    eval_with(e, state, &[])
}

/// Bounds of `e` when every state variable `i` lies in `state[i]` and every parameter `j` in
/// `params[j]` (a parameter without an entry is unbounded).
pub(super) fn eval_with(e: &Expr, state: &[(f64, f64)], params: &[(f64, f64)]) -> IVal {
    let eval = |x: &Expr, state: &[(f64, f64)]| eval_with(x, state, params);
    match &e.kind {
        ExprKind::Lit(Value::Bool(b)) => IVal::Bool(!b, *b),
        ExprKind::Lit(v) => v.as_f64().map_or(ANY, |x| IVal::Num(x, x)),
        ExprKind::State(i) => state.get(*i).map_or(ANY, |(l, h)| IVal::Num(*l, *h)),
        ExprKind::Param(j) if e.ty != crate::model::Type::Bool => params.get(*j).map_or(ANY, |(l, h)| IVal::Num(*l, *h)),
        ExprKind::Next(_) | ExprKind::Action(_) | ExprKind::Param(_) | ExprKind::Theta(_) => match e.ty {
            crate::model::Type::Bool => UNKNOWN,
            _ => ANY,
        },
        ExprKind::Unary(UnOp::Not, a) => {
            let (f, t) = truth(eval(a, state));
            IVal::Bool(t, f)
        }
        ExprKind::Unary(UnOp::Neg, a) => num(eval(a, state)).map_or(ANY, |(l, h)| IVal::Num(-h, -l)),
        ExprKind::Binary(op, a, b) => binary(*op, eval(a, state), eval(b, state)),
        ExprKind::If(c, a, b) => match truth(eval(c, state)) {
            (false, true) => eval(a, state),
            (true, false) => eval(b, state),
            _ => hull(eval(a, state), eval(b, state)),
        },
        ExprKind::Call(f, args) => {
            let vals: Vec<IVal> = args.iter().map(|a| eval(a, state)).collect();
            call(*f, &vals)
        }
    }
}

fn hull(a: IVal, b: IVal) -> IVal {
    match (a, b) {
        (IVal::Num(l1, h1), IVal::Num(l2, h2)) => IVal::Num(l1.min(l2), h1.max(h2)),
        (IVal::Bool(f1, t1), IVal::Bool(f2, t2)) => IVal::Bool(f1 || f2, t1 || t2),
        _ => ANY,
    }
}

fn binary(op: BinOp, a: IVal, b: IVal) -> IVal {
    match op {
        BinOp::And | BinOp::Or | BinOp::Implies => {
            let ((af, at), (bf, bt)) = (truth(a), truth(b));
            match op {
                BinOp::And => IVal::Bool(af || bf, at && bt),
                BinOp::Or => IVal::Bool(af && bf, at || bt),
                _ => IVal::Bool(at && bf, af || bt),
            }
        }
        BinOp::Eq | BinOp::Ne => {
            let r = match (a, b) {
                (IVal::Num(l1, h1), IVal::Num(l2, h2)) => {
                    let may_equal = l1 <= h2 && l2 <= h1;
                    let surely_equal = l1 == h1 && l2 == h2 && l1 == l2;
                    IVal::Bool(!surely_equal, may_equal)
                }
                (IVal::Bool(f1, t1), IVal::Bool(f2, t2)) => {
                    let may_equal = (f1 && f2) || (t1 && t2);
                    let may_differ = (f1 && t2) || (t1 && f2);
                    IVal::Bool(may_differ, may_equal)
                }
                _ => UNKNOWN,
            };
            match (op, r) {
                (BinOp::Ne, IVal::Bool(f, t)) => IVal::Bool(t, f),
                _ => r,
            }
        }
        BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge => {
            let (Some((l1, h1)), Some((l2, h2))) = (num(a), num(b)) else { return UNKNOWN };
            // a < b surely when h1 < l2; possibly when l1 < h2.
            match op {
                BinOp::Lt => IVal::Bool(h1 >= l2, l1 < h2),
                BinOp::Le => IVal::Bool(h1 > l2, l1 <= h2),
                BinOp::Gt => IVal::Bool(l1 <= h2, h1 > l2),
                _ => IVal::Bool(l1 < h2, h1 >= l2),
            }
        }
        BinOp::Add | BinOp::Sub | BinOp::Mul | BinOp::Div | BinOp::Pow => {
            let (Some((l1, h1)), Some((l2, h2))) = (num(a), num(b)) else { return ANY };
            match op {
                BinOp::Add => widen(l1 + l2, h1 + h2),
                BinOp::Sub => widen(l1 - h2, h1 - l2),
                BinOp::Mul => product(l1, h1, l2, h2),
                BinOp::Div => {
                    if l2 <= 0.0 && h2 >= 0.0 {
                        ANY
                    } else {
                        product(l1, h1, 1.0 / h2, 1.0 / l2)
                    }
                }
                _ => power(l1, h1, l2, h2),
            }
        }
    }
}

fn product(l1: f64, h1: f64, l2: f64, h2: f64) -> IVal {
    let c = [l1 * l2, l1 * h2, h1 * l2, h1 * h2];
    if c.iter().any(|v| v.is_nan()) {
        return ANY;
    }
    widen(c.iter().copied().fold(f64::INFINITY, f64::min), c.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// `x ^ n` for a constant non-negative integer exponent; anything else is unbounded.
fn power(l: f64, h: f64, el: f64, eh: f64) -> IVal {
    if el != eh || el.fract() != 0.0 || !(0.0..=64.0).contains(&el) {
        return ANY;
    }
    let n = el;
    let (pl, ph) = (l.powf(n), h.powf(n));
    if n == 0.0 {
        return IVal::Num(1.0, 1.0);
    }
    let even = (n / 2.0).fract() == 0.0;
    if even && l < 0.0 && h > 0.0 {
        widen(0.0, pl.max(ph))
    } else if even && h <= 0.0 {
        widen(ph, pl)
    } else {
        widen(pl, ph)
    }
}

fn call(f: Func, args: &[IVal]) -> IVal {
    let nums: Option<Vec<(f64, f64)>> = args.iter().map(|a| num(*a)).collect();
    let Some(nums) = nums else { return ANY };
    let first = nums.first().copied();
    match (f, first) {
        (Func::Min, Some(_)) => {
            IVal::Num(nums.iter().map(|v| v.0).fold(f64::INFINITY, f64::min), nums.iter().map(|v| v.1).fold(f64::INFINITY, f64::min))
        }
        (Func::Max, Some(_)) => IVal::Num(
            nums.iter().map(|v| v.0).fold(f64::NEG_INFINITY, f64::max),
            nums.iter().map(|v| v.1).fold(f64::NEG_INFINITY, f64::max),
        ),
        (Func::Abs, Some((l, h))) => {
            if l >= 0.0 {
                IVal::Num(l, h)
            } else if h <= 0.0 {
                IVal::Num(-h, -l)
            } else {
                IVal::Num(0.0, h.max(-l))
            }
        }
        (Func::Exp, Some((l, h))) => monotone(f64::exp, l, h),
        (Func::Ln, Some((l, h))) if l > 0.0 => monotone(f64::ln, l, h),
        (Func::Sqrt, Some((l, h))) if l >= 0.0 => monotone(f64::sqrt, l, h),
        (Func::Sin | Func::Cos, Some(_)) => IVal::Num(-1.0, 1.0),
        (Func::Floor, Some((l, h))) => IVal::Num(l.floor(), h.floor()),
        (Func::Ceil, Some((l, h))) => IVal::Num(l.ceil(), h.ceil()),
        (Func::Pow, Some((l, h))) => nums.get(1).map_or(ANY, |(el, eh)| power(l, h, *el, *eh)),
        _ => ANY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pred(src: &str) -> Expr {
        let full = format!("spec s state x: real in [-10, 10] state y: real in [-10, 10] action u: real in [0, 1] dynamics {{ x' = x + u  y' = y }} unsafe {src}");
        let m = crate::check_source(&full).model.expect("checks");
        m.unsafe_preds[0].expr.clone()
    }

    /// On random sub-boxes, a predicate found certainly false (true) is false (true) at random
    /// points of the box, evaluated by the reference evaluator.
    #[test]
    fn bounds_contain_point_values() {
        let preds = [
            "x * y > 3",
            "abs(x - y) <= 1 & x > 0",
            "x ^ 2 + y ^ 2 < 4",
            "min(x, y) >= 1 | max(x, y) < -2",
            "sqrt(abs(x)) > y / 3",
            "if x > 0 then y > 1 else y < -1",
        ];
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for p in preds {
            let e = pred(p);
            for _ in 0..300 {
                let (a, b, c, d) = (rnd() * 20.0 - 10.0, rnd() * 20.0 - 10.0, rnd() * 20.0 - 10.0, rnd() * 20.0 - 10.0);
                let bx = [(a.min(b), a.max(b)), (c.min(d), c.max(d))];
                let (may_false, may_true) = truth(eval(&e, &bx));
                for _ in 0..20 {
                    let pt = [bx[0].0 + rnd() * (bx[0].1 - bx[0].0), bx[1].0 + rnd() * (bx[1].1 - bx[1].0)];
                    let vals = [Value::Real(pt[0]), Value::Real(pt[1])];
                    let Ok(Value::Bool(v)) = crate::eval::eval(&e, &crate::eval::Env { state: &vals, ..Default::default() }) else {
                        continue;
                    };
                    assert!(if v { may_true } else { may_false }, "{p} on {bx:?} at {pt:?}");
                }
            }
        }
    }
}
