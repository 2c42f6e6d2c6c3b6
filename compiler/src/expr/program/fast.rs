//! The fast interpreter: one dispatch per instruction over the flat [`Fast`] code, recording
//! only *whether* some operation failed (see [`Program::eval`]).

use super::instr::Fast;
use super::{truth, Program};
use crate::expr::scalar::Scalar;

impl Program {
    #[expect(
        clippy::indexing_slicing,
        reason = "Program::compile checked every register index against n_regs and every jump target; eval checked regs.len() >= n_regs"
    )]
    #[inline]
    pub(super) fn run_fast<S: Scalar>(&self, r: &mut [S]) -> (S, bool) {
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
}
