//! The number types a compiled [`super::Program`] can run on: plain `f64` for simulation and
//! forward-mode [`Dual`] numbers for derivatives with respect to chosen inputs (actions, policy
//! parameters θ) — what the safe policy-search QP linearises with.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Arithmetic a program needs from its number type. Booleans are encoded as `0.0` / `1.0`
/// values with zero derivative.
pub trait Scalar: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    /// A constant (zero derivative).
    fn constant(v: f64) -> Self;
    /// The value part.
    fn value(self) -> f64;
    /// `self ^ e`.
    fn powf(self, e: Self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Exponential.
    fn exp(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Floor (zero derivative).
    fn floor(self) -> Self {
        Self::constant(self.value().floor())
    }
    /// Ceiling (zero derivative).
    fn ceil(self) -> Self {
        Self::constant(self.value().ceil())
    }
    /// The smaller of two (ties pick `self`, like `f64::min` on the values).
    fn min(self, o: Self) -> Self {
        if o.value() < self.value() || self.value().is_nan() {
            o
        } else {
            self
        }
    }
    /// The larger of two (ties pick `self`).
    fn max(self, o: Self) -> Self {
        if o.value() > self.value() || self.value().is_nan() {
            o
        } else {
            self
        }
    }
}

impl Scalar for f64 {
    #[inline]
    fn constant(v: f64) -> Self {
        v
    }
    #[inline]
    fn value(self) -> f64 {
        self
    }
    #[inline]
    fn powf(self, e: Self) -> Self {
        f64::powf(self, e)
    }
    #[inline]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
}

/// A forward-mode dual number: a value and its partial derivatives with respect to `N` seeded
/// inputs. Seed input `k` with [`Dual::variable`]`(v, k)`; everything else with
/// [`Scalar::constant`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: f64,
    /// ∂value/∂input_k.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The `k`-th seeded variable with value `v` (derivative 1 in slot `k`; `k ≥ N` seeds nothing).
    pub fn variable(v: f64, k: usize) -> Self {
        let mut d = [0.0; N];
        if let Some(slot) = d.get_mut(k) {
            *slot = 1.0;
        }
        Dual { v, d }
    }

    /// Apply the chain rule for a unary function with value `v` and derivative `dv`.
    #[inline]
    fn chain(self, v: f64, dv: f64) -> Self {
        let mut d = self.d;
        for x in &mut d {
            *x *= dv;
        }
        Dual { v, d }
    }

    #[inline]
    fn zip(self, o: Self, v: f64, a: f64, b: f64) -> Self {
        let mut d = self.d;
        for (x, y) in d.iter_mut().zip(o.d.iter()) {
            *x = a * *x + b * *y;
        }
        Dual { v, d }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        self.zip(o, self.v + o.v, 1.0, 1.0)
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        self.zip(o, self.v - o.v, 1.0, -1.0)
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        self.zip(o, self.v * o.v, o.v, self.v)
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        self.zip(o, q, 1.0 / o.v, -q / o.v)
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.chain(-self.v, -1.0)
    }
}

impl<const N: usize> Scalar for Dual<N> {
    fn constant(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }
    fn value(self) -> f64 {
        self.v
    }
    fn powf(self, e: Self) -> Self {
        let v = self.v.powf(e.v);
        // d(a^b) = b·a^(b−1)·da + a^b·ln(a)·db; the second term only where db ≠ 0.
        let da = if self.v == 0.0 && e.v >= 1.0 {
            if e.v == 1.0 {
                1.0
            } else {
                0.0
            }
        } else {
            e.v * self.v.powf(e.v - 1.0)
        };
        let db_used = e.d.iter().any(|x| *x != 0.0);
        let db = if db_used { v * self.v.ln() } else { 0.0 };
        self.zip(e, v, da, db)
    }
    fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s)
    }
    fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }
    fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }
    fn abs(self) -> Self {
        if self.v < 0.0 {
            -self
        } else {
            self
        }
    }
}
