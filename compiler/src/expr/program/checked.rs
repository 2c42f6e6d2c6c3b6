//! The checked interpreter: runs the [`Instr`] code step by step and stops at the first failing
//! operation with its source span. [`Program::eval`] falls back to it only after the fast
//! path saw a failure.

use super::instr::{BinaryOp, Instr, UnaryOp};
use super::{truth, Program, RunError, RunErrorKind};
use crate::expr::scalar::Scalar;
use safespec_lang::ast::Span;

/// Register `i`, or a dimension error at `span`.
#[inline(always)]
fn read_reg<S: Copy>(regs: &[S], i: u32, span: Span) -> Result<S, RunError> {
    regs.get(i as usize).copied().ok_or(RunError { kind: RunErrorKind::Dimension, span })
}

/// `v` if finite, else a not-finite error at `span`.
#[inline(always)]
fn finite<S: Scalar>(v: S, span: Span) -> Result<S, RunError> {
    if v.value().is_finite() {
        Ok(v)
    } else {
        Err(RunError { kind: RunErrorKind::NotFinite, span })
    }
}

/// A comparison as 0/1; comparing with NaN is an error at `span`.
#[inline(always)]
fn compare<S: Scalar>(a: S, b: S, span: Span, f: fn(f64, f64) -> bool) -> Result<S, RunError> {
    let (x, y) = (a.value(), b.value());
    if x.is_nan() || y.is_nan() {
        return Err(RunError { kind: RunErrorKind::NotFinite, span });
    }
    Ok(truth(f(x, y)))
}

impl Program {
    /// The checked interpreter: stops at the first failing operation with its location.
    pub(super) fn eval_checked<S: Scalar>(&self, inputs: &[S], regs: &mut [S]) -> Result<S, RunError> {
        let n_in = self.layout.len();
        let span0 = Span::default();
        let (Some(ins), true) = (inputs.get(..n_in), regs.len() >= self.n_regs) else {
            return Err(RunError { kind: RunErrorKind::Dimension, span: span0 });
        };
        let (head, rest) = regs.split_at_mut(n_in);
        head.copy_from_slice(ins);
        for (r, c) in rest.iter_mut().zip(self.consts.iter()) {
            *r = S::constant(*c);
        }
        let mut pc = 0usize;
        while let Some(instr) = self.code.get(pc) {
            pc += 1;
            let span = || self.spans.get(pc - 1).copied().unwrap_or_default();
            match *instr {
                Instr::Un { dst, op, a } => {
                    let x = read_reg(regs, a, span0)?;
                    let v = match op {
                        UnaryOp::Neg => -x,
                        UnaryOp::Not => truth(x.value() == 0.0),
                        UnaryOp::Abs => x.abs(),
                        UnaryOp::Ln => finite(x.ln(), span())?,
                        UnaryOp::Exp => finite(x.exp(), span())?,
                        UnaryOp::Sqrt => finite(x.sqrt(), span())?,
                        UnaryOp::Sin => finite(x.sin(), span())?,
                        UnaryOp::Cos => finite(x.cos(), span())?,
                        UnaryOp::Floor | UnaryOp::Ceil => {
                            let r = if op == UnaryOp::Floor { x.floor() } else { x.ceil() };
                            if !(r.value().is_finite() && r.value().abs() < 9.0e15) {
                                return Err(RunError { kind: RunErrorKind::Overflow, span: span() });
                            }
                            r
                        }
                    };
                    *regs.get_mut(dst as usize).ok_or(RunError { kind: RunErrorKind::Dimension, span: span0 })? = v;
                }
                Instr::Bin { dst, op, a, b } => {
                    let x = read_reg(regs, a, span0)?;
                    let y = read_reg(regs, b, span0)?;
                    let v = match op {
                        BinaryOp::Add => finite(x + y, span())?,
                        BinaryOp::Sub => finite(x - y, span())?,
                        BinaryOp::Mul => finite(x * y, span())?,
                        BinaryOp::Div => {
                            if y.value() == 0.0 {
                                return Err(RunError { kind: RunErrorKind::DivisionByZero, span: span() });
                            }
                            finite(x / y, span())?
                        }
                        BinaryOp::Pow => finite(x.powf(y), span())?,
                        BinaryOp::IntPow => {
                            if y.value() < 0.0 || y.value() > f64::from(u32::MAX) {
                                return Err(RunError { kind: RunErrorKind::Overflow, span: span() });
                            }
                            let r = x.powf(y);
                            if !(r.value().is_finite() && r.value().abs() < 9.2e18) {
                                return Err(RunError { kind: RunErrorKind::Overflow, span: span() });
                            }
                            r
                        }
                        BinaryOp::Min => x.min(y),
                        BinaryOp::Max => x.max(y),
                        BinaryOp::Mod => {
                            if y.value() == 0.0 {
                                return Err(RunError { kind: RunErrorKind::DivisionByZero, span: span() });
                            }
                            S::constant(x.value().rem_euclid(y.value()))
                        }
                        BinaryOp::Lt => compare(x, y, span(), |p, q| p < q)?,
                        BinaryOp::Le => compare(x, y, span(), |p, q| p <= q)?,
                        BinaryOp::Gt => compare(x, y, span(), |p, q| p > q)?,
                        BinaryOp::Ge => compare(x, y, span(), |p, q| p >= q)?,
                        BinaryOp::Eq => truth(x.value() == y.value()),
                        BinaryOp::Ne => truth(x.value() != y.value()),
                    };
                    *regs.get_mut(dst as usize).ok_or(RunError { kind: RunErrorKind::Dimension, span: span0 })? = v;
                }
                Instr::Copy { dst, src } => {
                    let v = read_reg(regs, src, span0)?;
                    *regs.get_mut(dst as usize).ok_or(RunError { kind: RunErrorKind::Dimension, span: span0 })? = v;
                }
                Instr::JumpIfZero { cond, to } => {
                    if read_reg(regs, cond, span0)?.value() == 0.0 {
                        pc = to as usize;
                    }
                }
                Instr::Jump { to } => pc = to as usize,
            }
        }
        read_reg(regs, self.result, span0)
    }
}
