//! The instruction sets: [`Instr`] (what lowering emits and the checked interpreter runs,
//! one source span per instruction), its flat form [`Fast`] for the fast interpreter, and the
//! validation that lets the fast interpreter index registers directly.

/// Unary operations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum UnaryOp {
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

/// Binary operations (comparisons give 0/1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum BinaryOp {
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

/// One register instruction (`dst` ← op(operands), a copy, or a forward jump); lowering emits
/// these and the checked interpreter runs them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Instr {
    Un { dst: u32, op: UnaryOp, a: u32 },
    Bin { dst: u32, op: BinaryOp, a: u32, b: u32 },
    Copy { dst: u32, src: u32 },
    JumpIfZero { cond: u32, to: u32 },
    Jump { to: u32 },
}

/// The flat instruction set of the fast path: `(dst, a, b)` register operands, one dispatch
/// per instruction, no per-instruction error exits (see [`Program::eval`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Fast {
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

/// The fast form of one instruction.
pub(super) fn flatten(i: Instr) -> Fast {
    match i {
        Instr::Un { dst, op, a } => match op {
            UnaryOp::Neg => Fast::Neg(dst, a),
            UnaryOp::Not => Fast::Not(dst, a),
            UnaryOp::Abs => Fast::Abs(dst, a),
            UnaryOp::Ln => Fast::Ln(dst, a),
            UnaryOp::Exp => Fast::Exp(dst, a),
            UnaryOp::Sqrt => Fast::Sqrt(dst, a),
            UnaryOp::Sin => Fast::Sin(dst, a),
            UnaryOp::Cos => Fast::Cos(dst, a),
            UnaryOp::Floor => Fast::Floor(dst, a),
            UnaryOp::Ceil => Fast::Ceil(dst, a),
        },
        Instr::Bin { dst, op, a, b } => match op {
            BinaryOp::Add => Fast::Add(dst, a, b),
            BinaryOp::Sub => Fast::Sub(dst, a, b),
            BinaryOp::Mul => Fast::Mul(dst, a, b),
            BinaryOp::Div => Fast::Div(dst, a, b),
            BinaryOp::Pow => Fast::Pow(dst, a, b),
            BinaryOp::IntPow => Fast::IntPow(dst, a, b),
            BinaryOp::Min => Fast::Min(dst, a, b),
            BinaryOp::Max => Fast::Max(dst, a, b),
            BinaryOp::Mod => Fast::Mod(dst, a, b),
            BinaryOp::Lt => Fast::Lt(dst, a, b),
            BinaryOp::Le => Fast::Le(dst, a, b),
            BinaryOp::Gt => Fast::Gt(dst, a, b),
            BinaryOp::Ge => Fast::Ge(dst, a, b),
            BinaryOp::Eq => Fast::Eq(dst, a, b),
            BinaryOp::Ne => Fast::Ne(dst, a, b),
        },
        Instr::Copy { dst, src } => Fast::Copy(dst, src),
        Instr::JumpIfZero { cond, to } => Fast::JumpIfZero(cond, to),
        Instr::Jump { to } => Fast::Jump(to),
    }
}

/// Whether every register operand is below `n` and every jump goes forward within the code.
pub(super) fn valid(code: &[Instr], n: u32, result: u32) -> bool {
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
