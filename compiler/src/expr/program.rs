//! Lowering checked expressions to a compact register program and running it without allocation.
//!
//! A [`Program`] is a flat list of register instructions. The register file starts with the
//! inputs (laid out by a [`Layout`]), then the constant pool, then one register per
//! instruction result. Branches (`if`, `&`, `|`, `=>`) compile to jumps so that, exactly like
//! [`safespec_lang::eval`], only the taken branch is evaluated and can fail. Booleans are `0.0`
//! / `1.0`; integers are exact `f64` values. A non-finite real result, a division by zero, or a
//! comparison with NaN is an error, as in the reference evaluator (which the tests use as the
//! oracle).

use super::scalar::Scalar;
use safespec_lang::ast::{BinOp, Span, UnOp};
use safespec_lang::model::{Expr, ExprKind, Func, Type, Value};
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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum U {
    Neg,
    Not,
    Abs,
    Ln,
    Exp,
    Sqrt,
    Sin,
    Cos,
    Floor,
    Ceil,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum B {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    IntPow,
    Min,
    Max,
    Mod,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Instr {
    Un { dst: u32, op: U, a: u32 },
    Bin { dst: u32, op: B, a: u32, b: u32 },
    Copy { dst: u32, src: u32 },
    JumpIfZero { cond: u32, to: u32 },
    Jump { to: u32 },
}

/// The flat instruction set of the fast path: `(dst, a, b)` register operands, one dispatch
/// per instruction, no per-instruction error exits (see [`Program::eval`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fast {
    Neg(u32, u32),
    Not(u32, u32),
    Abs(u32, u32),
    Ln(u32, u32),
    Exp(u32, u32),
    Sqrt(u32, u32),
    Sin(u32, u32),
    Cos(u32, u32),
    Floor(u32, u32),
    Ceil(u32, u32),
    Add(u32, u32, u32),
    Sub(u32, u32, u32),
    Mul(u32, u32, u32),
    Div(u32, u32, u32),
    Pow(u32, u32, u32),
    IntPow(u32, u32, u32),
    Min(u32, u32, u32),
    Max(u32, u32, u32),
    Mod(u32, u32, u32),
    Lt(u32, u32, u32),
    Le(u32, u32, u32),
    Gt(u32, u32, u32),
    Ge(u32, u32, u32),
    Eq(u32, u32, u32),
    Ne(u32, u32, u32),
    Copy(u32, u32),
    JumpIfZero(u32, u32),
    Jump(u32),
}

fn flatten(i: Instr) -> Fast {
    match i {
        Instr::Un { dst, op, a } => match op {
            U::Neg => Fast::Neg(dst, a),
            U::Not => Fast::Not(dst, a),
            U::Abs => Fast::Abs(dst, a),
            U::Ln => Fast::Ln(dst, a),
            U::Exp => Fast::Exp(dst, a),
            U::Sqrt => Fast::Sqrt(dst, a),
            U::Sin => Fast::Sin(dst, a),
            U::Cos => Fast::Cos(dst, a),
            U::Floor => Fast::Floor(dst, a),
            U::Ceil => Fast::Ceil(dst, a),
        },
        Instr::Bin { dst, op, a, b } => match op {
            B::Add => Fast::Add(dst, a, b),
            B::Sub => Fast::Sub(dst, a, b),
            B::Mul => Fast::Mul(dst, a, b),
            B::Div => Fast::Div(dst, a, b),
            B::Pow => Fast::Pow(dst, a, b),
            B::IntPow => Fast::IntPow(dst, a, b),
            B::Min => Fast::Min(dst, a, b),
            B::Max => Fast::Max(dst, a, b),
            B::Mod => Fast::Mod(dst, a, b),
            B::Lt => Fast::Lt(dst, a, b),
            B::Le => Fast::Le(dst, a, b),
            B::Gt => Fast::Gt(dst, a, b),
            B::Ge => Fast::Ge(dst, a, b),
            B::Eq => Fast::Eq(dst, a, b),
            B::Ne => Fast::Ne(dst, a, b),
        },
        Instr::Copy { dst, src } => Fast::Copy(dst, src),
        Instr::JumpIfZero { cond, to } => Fast::JumpIfZero(cond, to),
        Instr::Jump { to } => Fast::Jump(to),
    }
}

/// Whether every register operand is below `n` and every jump goes forward within the code.
fn valid(code: &[Instr], n: u32, result: u32) -> bool {
    let len = u32::try_from(code.len()).unwrap_or(u32::MAX);
    result < n
        && code.iter().enumerate().all(|(pc, i)| {
            let fwd = |to: u32| usize::try_from(to).is_ok_and(|t| t > pc) && to <= len;
            match *i {
                Instr::Un { dst, a, .. } => dst < n && a < n,
                Instr::Bin { dst, a, b, .. } => dst < n && a < n && b < n,
                Instr::Copy { dst, src } => dst < n && src < n,
                Instr::JumpIfZero { cond, to } => cond < n && fwd(to),
                Instr::Jump { to } => fwd(to),
            }
        })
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

const TEMP_BASE: u32 = 1 << 30;

struct Lowerer {
    layout: Layout,
    state_ref: StateRef,
    code: Vec<Instr>,
    spans: Vec<Span>,
    consts: Vec<f64>,
    next_temp: u32,
}

fn reg(i: usize) -> Result<u32, CompileError> {
    u32::try_from(i).map_err(|_| CompileError::TooLarge)
}

impl Lowerer {
    fn emit(&mut self, i: Instr, span: Span) {
        self.code.push(i);
        self.spans.push(span);
    }

    /// Temporaries are numbered from [`TEMP_BASE`] while lowering and renumbered to follow
    /// the constant pool once its size is known.
    fn temp(&mut self) -> u32 {
        let t = TEMP_BASE + self.next_temp;
        self.next_temp += 1;
        t
    }

    /// Constants get their own register numbers `layout.len() + k`, re-numbered after lowering.
    fn constant(&mut self, v: f64) -> Result<u32, CompileError> {
        let k = match self.consts.iter().position(|c| c.to_bits() == v.to_bits()) {
            Some(k) => k,
            None => {
                self.consts.push(v);
                self.consts.len() - 1
            }
        };
        reg(self.layout.len() + k)
    }

    fn input(&self, what: &'static str, i: usize, n: usize, off: usize, span: Span) -> Result<u32, CompileError> {
        if i < n {
            reg(off)
        } else {
            Err(CompileError::Unbound { what, index: i, span })
        }
    }

    fn un(&mut self, op: U, a: u32, span: Span) -> u32 {
        let dst = self.temp();
        self.emit(Instr::Un { dst, op, a }, span);
        dst
    }

    fn bin(&mut self, op: B, a: u32, b: u32, span: Span) -> u32 {
        let dst = self.temp();
        self.emit(Instr::Bin { dst, op, a, b }, span);
        dst
    }

    fn here(&self) -> Result<u32, CompileError> {
        reg(self.code.len())
    }

    fn patch(&mut self, at: usize, target: u32) {
        if let Some(Instr::JumpIfZero { to, .. } | Instr::Jump { to }) = self.code.get_mut(at) {
            *to = target;
        }
    }

    /// `if c then (then_) else (else_)` where the branches are lowered by closures.
    fn branch(
        &mut self,
        cond: u32,
        span: Span,
        then_: &mut dyn FnMut(&mut Self) -> Result<u32, CompileError>,
        else_: &mut dyn FnMut(&mut Self) -> Result<u32, CompileError>,
    ) -> Result<u32, CompileError> {
        let dst = self.temp();
        let jz = self.code.len();
        self.emit(Instr::JumpIfZero { cond, to: 0 }, span);
        let a = then_(self)?;
        self.emit(Instr::Copy { dst, src: a }, span);
        let jmp = self.code.len();
        self.emit(Instr::Jump { to: 0 }, span);
        let else_at = self.here()?;
        self.patch(jz, else_at);
        let b = else_(self)?;
        self.emit(Instr::Copy { dst, src: b }, span);
        let end = self.here()?;
        self.patch(jmp, end);
        Ok(dst)
    }

    fn lower(&mut self, e: &Expr) -> Result<u32, CompileError> {
        let span = e.span;
        let l = self.layout;
        match &e.kind {
            ExprKind::Lit(v) => self.constant(literal(*v)),
            ExprKind::State(i) => match self.state_ref {
                StateRef::Current => self.input("state variable", *i, l.states, l.state(*i), span),
                StateRef::Next => self.input("state variable", *i, l.states, l.next(*i), span),
            },
            ExprKind::Next(i) => self.input("next-state variable", *i, l.states, l.next(*i), span),
            ExprKind::Action(i) => self.input("action", *i, l.actions, l.action(*i), span),
            ExprKind::Param(i) => self.input("parameter", *i, l.params, l.param(*i), span),
            ExprKind::Theta(i) => self.input("policy parameter", *i, l.thetas, l.theta(*i), span),
            ExprKind::Unary(op, a) => {
                let ra = self.lower(a)?;
                Ok(self.un(if *op == UnOp::Neg { U::Neg } else { U::Not }, ra, span))
            }
            ExprKind::Binary(op, a, b) => self.lower_binary(*op, a, b, span),
            ExprKind::If(c, a, b) => {
                let rc = self.lower(c)?;
                self.branch(rc, span, &mut |s| s.lower(a), &mut |s| s.lower(b))
            }
            ExprKind::Call(f, args) => self.lower_call(*f, args, span),
        }
    }

    fn lower_binary(&mut self, op: BinOp, a: &Expr, b: &Expr, span: Span) -> Result<u32, CompileError> {
        match op {
            BinOp::And => {
                let ra = self.lower(a)?;
                return self.branch(ra, span, &mut |s| s.lower(b), &mut |s| s.constant(0.0));
            }
            BinOp::Or => {
                let ra = self.lower(a)?;
                return self.branch(ra, span, &mut |s| s.constant(1.0), &mut |s| s.lower(b));
            }
            BinOp::Implies => {
                let ra = self.lower(a)?;
                return self.branch(ra, span, &mut |s| s.lower(b), &mut |s| s.constant(1.0));
            }
            _ => {}
        }
        let ra = self.lower(a)?;
        let rb = self.lower(b)?;
        let code = match op {
            BinOp::Eq => B::Eq,
            BinOp::Ne => B::Ne,
            BinOp::Lt => B::Lt,
            BinOp::Le => B::Le,
            BinOp::Gt => B::Gt,
            BinOp::Ge => B::Ge,
            BinOp::Add => B::Add,
            BinOp::Sub => B::Sub,
            BinOp::Mul => B::Mul,
            BinOp::Div => B::Div,
            BinOp::Pow if a.ty == Type::Int && b.ty == Type::Int => B::IntPow,
            _ => B::Pow,
        };
        Ok(self.bin(code, ra, rb, span))
    }

    fn lower_call(&mut self, f: Func, args: &[Expr], span: Span) -> Result<u32, CompileError> {
        let mut regs = Vec::with_capacity(args.len());
        for a in args {
            regs.push(self.lower(a)?);
        }
        let first = regs.first().copied();
        let Some(r0) = first else { return self.constant(f64::NAN) };
        let second = regs.get(1).copied().unwrap_or(r0);
        Ok(match f {
            Func::Min | Func::Max => {
                let op = if f == Func::Min { B::Min } else { B::Max };
                let mut acc = r0;
                for r in regs.iter().skip(1) {
                    acc = self.bin(op, acc, *r, span);
                }
                acc
            }
            Func::Pow => {
                let int = args.iter().all(|a| a.ty == Type::Int);
                self.bin(if int { B::IntPow } else { B::Pow }, r0, second, span)
            }
            Func::Mod => self.bin(B::Mod, r0, second, span),
            Func::Abs => self.un(U::Abs, r0, span),
            Func::Ln => self.un(U::Ln, r0, span),
            Func::Exp => self.un(U::Exp, r0, span),
            Func::Sqrt => self.un(U::Sqrt, r0, span),
            Func::Sin => self.un(U::Sin, r0, span),
            Func::Cos => self.un(U::Cos, r0, span),
            Func::Floor => self.un(U::Floor, r0, span),
            Func::Ceil => self.un(U::Ceil, r0, span),
        })
    }
}

/// A literal as the number a program stores (booleans 0/1, enum variants by index).
pub fn literal(v: Value) -> f64 {
    match v {
        Value::Bool(b) => f64::from(u8::from(b)),
        #[expect(clippy::cast_precision_loss, reason = "integers in specs are far below 2^53")]
        Value::Int(i) => i as f64,
        Value::Real(r) => r,
        #[expect(clippy::cast_precision_loss, reason = "variant indices are tiny")]
        Value::Enum(_, v) => v as f64,
    }
}

#[inline(always)]
fn rd<S: Copy>(regs: &[S], i: u32, span: Span) -> Result<S, RunError> {
    regs.get(i as usize).copied().ok_or(RunError { kind: RunErrorKind::Dimension, span })
}

#[inline(always)]
fn finite<S: Scalar>(v: S, span: Span) -> Result<S, RunError> {
    if v.value().is_finite() {
        Ok(v)
    } else {
        Err(RunError { kind: RunErrorKind::NotFinite, span })
    }
}

#[inline(always)]
fn truth<S: Scalar>(b: bool) -> S {
    S::constant(if b { 1.0 } else { 0.0 })
}

#[inline(always)]
fn compare<S: Scalar>(a: S, b: S, span: Span, f: fn(f64, f64) -> bool) -> Result<S, RunError> {
    let (x, y) = (a.value(), b.value());
    if x.is_nan() || y.is_nan() {
        return Err(RunError { kind: RunErrorKind::NotFinite, span });
    }
    Ok(truth(f(x, y)))
}

impl Program {
    /// Compile `e` for inputs laid out by `layout`; `state_ref` says whether `State(i)` reads
    /// the current or the next state.
    pub fn compile(e: &Expr, layout: Layout, state_ref: StateRef) -> Result<Program, CompileError> {
        let mut l = Lowerer { layout, state_ref, code: Vec::new(), spans: Vec::new(), consts: Vec::new(), next_temp: 0 };
        let result = l.lower(e)?;
        if l.next_temp >= TEMP_BASE / 2 || layout.len() + l.consts.len() >= (TEMP_BASE / 2) as usize {
            return Err(CompileError::TooLarge);
        }
        let base = reg(layout.len() + l.consts.len())?;
        let map = |r: u32| if r >= TEMP_BASE { r - TEMP_BASE + base } else { r };
        for i in &mut l.code {
            *i = match *i {
                Instr::Un { dst, op, a } => Instr::Un { dst: map(dst), op, a: map(a) },
                Instr::Bin { dst, op, a, b } => Instr::Bin { dst: map(dst), op, a: map(a), b: map(b) },
                Instr::Copy { dst, src } => Instr::Copy { dst: map(dst), src: map(src) },
                Instr::JumpIfZero { cond, to } => Instr::JumpIfZero { cond: map(cond), to },
                j @ Instr::Jump { .. } => j,
            };
        }
        let n_regs = base + l.next_temp;
        if !valid(&l.code, n_regs, map(result)) {
            return Err(CompileError::TooLarge);
        }
        Ok(Program {
            fast: l.code.iter().copied().map(flatten).collect(),
            code: l.code,
            spans: l.spans,
            consts: l.consts,
            n_regs: n_regs as usize,
            result: map(result),
            layout,
            ty: e.ty,
        })
    }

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

    #[expect(
        clippy::indexing_slicing,
        reason = "Program::compile checked every register index against n_regs and every jump target; eval checked regs.len() >= n_regs"
    )]
    #[inline]
    fn run_fast<S: Scalar>(&self, r: &mut [S]) -> (S, bool) {
        let r = &mut r[..self.n_regs];
        let code = self.fast.as_slice();
        let mut ok = true;
        let mut pc = 0usize;
        let fin = |v: S| v.value().is_finite();
        let nan2 = |x: S, y: S| !(x.value().is_nan() || y.value().is_nan());
        while pc < code.len() {
            let ins = code[pc];
            pc += 1;
            match ins {
                Fast::Neg(d, a) => r[d as usize] = -r[a as usize],
                Fast::Not(d, a) => r[d as usize] = truth(r[a as usize].value() == 0.0),
                Fast::Abs(d, a) => r[d as usize] = r[a as usize].abs(),
                Fast::Ln(d, a) => {
                    let v = r[a as usize].ln();
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Exp(d, a) => {
                    let v = r[a as usize].exp();
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Sqrt(d, a) => {
                    let v = r[a as usize].sqrt();
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Sin(d, a) => {
                    let v = r[a as usize].sin();
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Cos(d, a) => {
                    let v = r[a as usize].cos();
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Floor(d, a) | Fast::Ceil(d, a) => {
                    let x = r[a as usize];
                    let v = if matches!(ins, Fast::Floor(..)) { x.floor() } else { x.ceil() };
                    ok &= fin(v) && v.value().abs() < 9.0e15;
                    r[d as usize] = v;
                }
                Fast::Add(d, a, b) => {
                    let v = r[a as usize] + r[b as usize];
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Sub(d, a, b) => {
                    let v = r[a as usize] - r[b as usize];
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Mul(d, a, b) => {
                    let v = r[a as usize] * r[b as usize];
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::Div(d, a, b) => {
                    let y = r[b as usize];
                    let v = r[a as usize] / y;
                    ok &= y.value() != 0.0 && fin(v);
                    r[d as usize] = v;
                }
                Fast::Pow(d, a, b) => {
                    let v = r[a as usize].powf(r[b as usize]);
                    ok &= fin(v);
                    r[d as usize] = v;
                }
                Fast::IntPow(d, a, b) => {
                    let y = r[b as usize].value();
                    let v = r[a as usize].powf(r[b as usize]);
                    ok &= (0.0..=f64::from(u32::MAX)).contains(&y) && fin(v) && v.value().abs() < 9.2e18;
                    r[d as usize] = v;
                }
                Fast::Min(d, a, b) => r[d as usize] = r[a as usize].min(r[b as usize]),
                Fast::Max(d, a, b) => r[d as usize] = r[a as usize].max(r[b as usize]),
                Fast::Mod(d, a, b) => {
                    let y = r[b as usize].value();
                    ok &= y != 0.0;
                    r[d as usize] = S::constant(r[a as usize].value().rem_euclid(y));
                }
                Fast::Lt(d, a, b) | Fast::Le(d, a, b) | Fast::Gt(d, a, b) | Fast::Ge(d, a, b) => {
                    let (x, y) = (r[a as usize], r[b as usize]);
                    ok &= nan2(x, y);
                    let (p, q) = (x.value(), y.value());
                    r[d as usize] = truth(match ins {
                        Fast::Lt(..) => p < q,
                        Fast::Le(..) => p <= q,
                        Fast::Gt(..) => p > q,
                        _ => p >= q,
                    });
                }
                Fast::Eq(d, a, b) => r[d as usize] = truth(r[a as usize].value() == r[b as usize].value()),
                Fast::Ne(d, a, b) => r[d as usize] = truth(r[a as usize].value() != r[b as usize].value()),
                Fast::Copy(d, a) => r[d as usize] = r[a as usize],
                Fast::JumpIfZero(c, to) => {
                    if r[c as usize].value() == 0.0 {
                        pc = to as usize;
                    }
                }
                Fast::Jump(to) => pc = to as usize,
            }
        }
        (r[self.result as usize], ok)
    }

    /// The checked interpreter: stops at the first failing operation with its location.
    fn eval_checked<S: Scalar>(&self, inputs: &[S], regs: &mut [S]) -> Result<S, RunError> {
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
                    let x = rd(regs, a, span0)?;
                    let v = match op {
                        U::Neg => -x,
                        U::Not => truth(x.value() == 0.0),
                        U::Abs => x.abs(),
                        U::Ln => finite(x.ln(), span())?,
                        U::Exp => finite(x.exp(), span())?,
                        U::Sqrt => finite(x.sqrt(), span())?,
                        U::Sin => finite(x.sin(), span())?,
                        U::Cos => finite(x.cos(), span())?,
                        U::Floor | U::Ceil => {
                            let r = if op == U::Floor { x.floor() } else { x.ceil() };
                            if !(r.value().is_finite() && r.value().abs() < 9.0e15) {
                                return Err(RunError { kind: RunErrorKind::Overflow, span: span() });
                            }
                            r
                        }
                    };
                    *regs.get_mut(dst as usize).ok_or(RunError { kind: RunErrorKind::Dimension, span: span0 })? = v;
                }
                Instr::Bin { dst, op, a, b } => {
                    let x = rd(regs, a, span0)?;
                    let y = rd(regs, b, span0)?;
                    let v = match op {
                        B::Add => finite(x + y, span())?,
                        B::Sub => finite(x - y, span())?,
                        B::Mul => finite(x * y, span())?,
                        B::Div => {
                            if y.value() == 0.0 {
                                return Err(RunError { kind: RunErrorKind::DivisionByZero, span: span() });
                            }
                            finite(x / y, span())?
                        }
                        B::Pow => finite(x.powf(y), span())?,
                        B::IntPow => {
                            if y.value() < 0.0 || y.value() > f64::from(u32::MAX) {
                                return Err(RunError { kind: RunErrorKind::Overflow, span: span() });
                            }
                            let r = x.powf(y);
                            if !(r.value().is_finite() && r.value().abs() < 9.2e18) {
                                return Err(RunError { kind: RunErrorKind::Overflow, span: span() });
                            }
                            r
                        }
                        B::Min => x.min(y),
                        B::Max => x.max(y),
                        B::Mod => {
                            if y.value() == 0.0 {
                                return Err(RunError { kind: RunErrorKind::DivisionByZero, span: span() });
                            }
                            S::constant(x.value().rem_euclid(y.value()))
                        }
                        B::Lt => compare(x, y, span(), |p, q| p < q)?,
                        B::Le => compare(x, y, span(), |p, q| p <= q)?,
                        B::Gt => compare(x, y, span(), |p, q| p > q)?,
                        B::Ge => compare(x, y, span(), |p, q| p >= q)?,
                        B::Eq => truth(x.value() == y.value()),
                        B::Ne => truth(x.value() != y.value()),
                    };
                    *regs.get_mut(dst as usize).ok_or(RunError { kind: RunErrorKind::Dimension, span: span0 })? = v;
                }
                Instr::Copy { dst, src } => {
                    let v = rd(regs, src, span0)?;
                    *regs.get_mut(dst as usize).ok_or(RunError { kind: RunErrorKind::Dimension, span: span0 })? = v;
                }
                Instr::JumpIfZero { cond, to } => {
                    if rd(regs, cond, span0)?.value() == 0.0 {
                        pc = to as usize;
                    }
                }
                Instr::Jump { to } => pc = to as usize,
            }
        }
        rd(regs, self.result, span0)
    }
}
