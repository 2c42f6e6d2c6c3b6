//! Lowering checked expressions to a compact register program and running it without allocation.
//!
//! A [`Program`] is a flat list of register instructions. The register file starts with the
//! inputs (laid out by a [`Layout`]), then the constant pool, then one register per
//! instruction result. Branches (`if`, `&`, `|`, `=>`) compile to jumps so that, exactly like
//! [`safespec_lang::eval`], only the taken branch is evaluated and can fail. Booleans are `0.0`
//! / `1.0`; integers are exact `f64` values. A non-finite real result, a division by zero, or a
//! comparison with NaN is an error, as in the reference evaluator (which the tests use as the
//! oracle).
//!
//! Layout: `instr` (the instruction sets and their validation), `lower` (expression →
//! program), `fast` (the fast interpreter), `checked` (the checked interpreter that locates a
//! failure).

mod checked;
mod fast;
mod instr;
mod lower;

pub use lower::literal;

use super::scalar::Scalar;
use instr::{Fast, Instr};
use safespec_lang::ast::Span;
use safespec_lang::model::Type;
use thiserror::Error;

/// Where each kind of input lives in a program's flat input vector:
/// `[state…, next state…, action…, param…, θ…]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Layout {
    /// Number of state variables (also the number of next-state variables).
    pub states: usize,
    /// Number of continuous action variables.
    pub actions: usize,
    /// Number of unknown parameters.
    pub params: usize,
    /// Number of policy parameters θ.
    pub thetas: usize,
}

impl Layout {
    /// Total number of inputs.
    pub fn len(&self) -> usize {
        2 * self.states + self.actions + self.params + self.thetas
    }
    /// True when the layout has no inputs at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Offset of current-state variable `i`.
    pub fn state(&self, i: usize) -> usize {
        i
    }
    /// Offset of next-state variable `i`.
    pub fn next(&self, i: usize) -> usize {
        self.states + i
    }
    /// Offset of action `i`.
    pub fn action(&self, i: usize) -> usize {
        2 * self.states + i
    }
    /// Offset of parameter `i`.
    pub fn param(&self, i: usize) -> usize {
        2 * self.states + self.actions + i
    }
    /// Offset of policy parameter `i`.
    pub fn theta(&self, i: usize) -> usize {
        2 * self.states + self.actions + self.params + i
    }
}

/// Which inputs `State(i)` refers to when lowering.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateRef {
    /// The current state (dynamics, rewards, policies).
    Current,
    /// The next state: unsafe predicates are state predicates checked on the state reached.
    Next,
}

/// Why an expression could not be compiled.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CompileError {
    /// The expression refers to an input the layout does not have.
    #[error("the expression refers to {what} #{index}, which this context does not provide")]
    Unbound {
        /// Kind of input.
        what: &'static str,
        /// Its index.
        index: usize,
        /// Where.
        span: Span,
    },
    /// Too many registers for the compact encoding.
    #[error("expression too large to compile")]
    TooLarge,
}

/// Why running a program failed (mirrors [`safespec_lang::eval::EvalErrorKind`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunErrorKind {
    /// A real result that is NaN or infinite.
    NotFinite,
    /// Division (or `mod`) by zero.
    DivisionByZero,
    /// Integer overflow (`floor`/`ceil` out of range, negative integer power).
    Overflow,
    /// The input vector or scratch buffer is too short.
    Dimension,
}

/// A run-time failure at a source location.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error("{}", match .kind {
    RunErrorKind::NotFinite => "result is not a finite number",
    RunErrorKind::DivisionByZero => "division by zero",
    RunErrorKind::Overflow => "integer overflow",
    RunErrorKind::Dimension => "input vector or scratch buffer too short",
})]
pub struct RunError {
    /// What went wrong.
    pub kind: RunErrorKind,
    /// The sub-expression where it happened.
    pub span: Span,
}

/// A compiled expression. Build with [`Program::compile`], run with [`Program::eval`].
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    code: Vec<Instr>,
    fast: Vec<Fast>,
    spans: Vec<Span>,
    consts: Vec<f64>,
    n_regs: usize,
    result: u32,
    layout: Layout,
    ty: Type,
}

/// A boolean as the number a program stores.
#[inline(always)]
fn truth<S: Scalar>(b: bool) -> S {
    S::constant(if b { 1.0 } else { 0.0 })
}

impl Program {
    /// The input layout the program was compiled for.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The expression's type (booleans come out as 0/1).
    pub fn ty(&self) -> Type {
        self.ty
    }

    /// Registers needed by [`Program::eval`] (inputs included).
    pub fn scratch_len(&self) -> usize {
        self.n_regs
    }

    /// Number of instructions (for diagnostics and benchmarks).
    pub fn len(&self) -> usize {
        self.code.len()
    }

    /// True for a program that is a bare input or constant.
    pub fn is_empty(&self) -> bool {
        self.code.is_empty()
    }

    /// A scratch buffer of the right size.
    pub fn scratch<S: Scalar>(&self) -> Vec<S> {
        vec![S::constant(0.0); self.n_regs]
    }

    /// Convenience: evaluate over `f64` with a freshly allocated scratch buffer.
    pub fn eval_f64(&self, inputs: &[f64]) -> Result<f64, RunError> {
        let mut regs = self.scratch::<f64>();
        self.eval(inputs, &mut regs)
    }

    /// Evaluate with `inputs` (laid out by [`Program::layout`]) using `regs` as scratch
    /// (at least [`Program::scratch_len`] long). Does not allocate.
    ///
    /// Runs a fast path that only records *whether* some operation failed (a non-finite result,
    /// a zero divisor, a comparison with NaN); only then is the program re-run step by step to
    /// report the first failure and where it happened. Both runs execute the same operations on
    /// the same values up to that failure, so the result is exactly the checked semantics.
    #[inline]
    pub fn eval<S: Scalar>(&self, inputs: &[S], regs: &mut [S]) -> Result<S, RunError> {
        let n_in = self.layout.len();
        let (Some(ins), true) = (inputs.get(..n_in), regs.len() >= self.n_regs) else {
            return Err(RunError { kind: RunErrorKind::Dimension, span: Span::default() });
        };
        // Element loops rather than `copy_from_slice`: these slices are a handful of values,
        // where a `memmove` call costs more than the copy.
        for (r, x) in regs.iter_mut().zip(ins) {
            *r = *x;
        }
        for (r, c) in regs.iter_mut().skip(n_in).zip(self.consts.iter()) {
            *r = S::constant(*c);
        }
        let (v, ok) = self.run_fast(regs);
        if ok {
            Ok(v)
        } else {
            self.eval_checked(inputs, regs)
        }
    }
}
