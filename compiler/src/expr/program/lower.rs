//! Lowering a checked [`Expr`] to a [`Program`]: registers for inputs, a deduplicated
//! constant pool and one temporary per instruction result; `if`, `&`, `|` and `=>` become
//! forward jumps so only the taken branch runs.

use super::instr::{flatten, valid, BinaryOp, Instr, UnaryOp};
use super::{CompileError, Layout, Program, StateRef};
use safespec_lang::ast::{BinOp, Span, UnOp};
use safespec_lang::model::{Expr, ExprKind, Func, Type, Value};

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

    fn un(&mut self, op: UnaryOp, a: u32, span: Span) -> u32 {
        let dst = self.temp();
        self.emit(Instr::Un { dst, op, a }, span);
        dst
    }

    fn bin(&mut self, op: BinaryOp, a: u32, b: u32, span: Span) -> u32 {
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
                Ok(self.un(if *op == UnOp::Neg { UnaryOp::Neg } else { UnaryOp::Not }, ra, span))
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
            BinOp::Eq => BinaryOp::Eq,
            BinOp::Ne => BinaryOp::Ne,
            BinOp::Lt => BinaryOp::Lt,
            BinOp::Le => BinaryOp::Le,
            BinOp::Gt => BinaryOp::Gt,
            BinOp::Ge => BinaryOp::Ge,
            BinOp::Add => BinaryOp::Add,
            BinOp::Sub => BinaryOp::Sub,
            BinOp::Mul => BinaryOp::Mul,
            BinOp::Div => BinaryOp::Div,
            BinOp::Pow if a.ty == Type::Int && b.ty == Type::Int => BinaryOp::IntPow,
            _ => BinaryOp::Pow,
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
                let op = if f == Func::Min { BinaryOp::Min } else { BinaryOp::Max };
                let mut acc = r0;
                for r in regs.iter().skip(1) {
                    acc = self.bin(op, acc, *r, span);
                }
                acc
            }
            Func::Pow => {
                let int = args.iter().all(|a| a.ty == Type::Int);
                self.bin(if int { BinaryOp::IntPow } else { BinaryOp::Pow }, r0, second, span)
            }
            Func::Mod => self.bin(BinaryOp::Mod, r0, second, span),
            Func::Abs => self.un(UnaryOp::Abs, r0, span),
            Func::Ln => self.un(UnaryOp::Ln, r0, span),
            Func::Exp => self.un(UnaryOp::Exp, r0, span),
            Func::Sqrt => self.un(UnaryOp::Sqrt, r0, span),
            Func::Sin => self.un(UnaryOp::Sin, r0, span),
            Func::Cos => self.un(UnaryOp::Cos, r0, span),
            Func::Floor => self.un(UnaryOp::Floor, r0, span),
            Func::Ceil => self.un(UnaryOp::Ceil, r0, span),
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
}
