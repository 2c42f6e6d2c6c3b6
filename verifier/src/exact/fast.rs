//! Rational products and sums with a faster greatest common divisor.
//!
//! `num-rational` reduces every result with `num-bigint`'s binary (Stein) gcd, which shifts
//! the whole number once per step: on the thousand-digit fractions of an exact elimination it
//! is nearly all of the time. [`gcd`] is Lehmer's algorithm (Knuth, TAOCP vol. 2, 4.5.2,
//! Algorithm L): most steps run on the leading 62 bits in machine words, and the big numbers
//! are updated once per batch. Its result is checked (it must divide both inputs) and the
//! library's gcd is used instead when the check fails, so a value is never wrong; the
//! property tests compare it with the library's.
//!
//! Results are in lowest terms with a positive denominator, as `num-rational`'s.

use super::rational::Rational;
use num_bigint::{BigInt, BigUint, Sign};
use num_integer::Integer;
use num_traits::{ToPrimitive, Zero};

/// The greatest common divisor of `x` and `y` (`gcd(0, 0) = 0`).
pub fn gcd(x: &BigUint, y: &BigUint) -> BigUint {
    if x.is_zero() {
        return y.clone();
    }
    if y.is_zero() {
        return x.clone();
    }
    match lehmer(x, y) {
        Some(g) if !g.is_zero() && (x % &g).is_zero() && (y % &g).is_zero() => g,
        _ => x.gcd(y),
    }
}

/// Lehmer's gcd; `None` when an intermediate value would be negative or overflow (never for
/// a correct implementation: the caller then falls back to the library).
fn lehmer(x: &BigUint, y: &BigUint) -> Option<BigUint> {
    let (mut a, mut b) = if x >= y { (x.clone(), y.clone()) } else { (y.clone(), x.clone()) };
    // Every two passes at least halve `a`; more passes than twice its bits means a bug.
    let mut passes = 2 * a.bits() + 4;
    while !b.is_zero() {
        passes = passes.checked_sub(1)?;
        if a.bits() <= 64 {
            let (mut p, mut q) = (a.to_u64()?, b.to_u64()?);
            while q != 0 {
                (p, q) = (q, p % q);
            }
            return Some(BigUint::from(p));
        }
        let n = a.bits();
        if n - b.bits() >= 32 {
            // Far apart: one division step does more than a batch.
            let r = &a % &b;
            (a, b) = (b, r);
            continue;
        }
        // The leading 62 bits: the cosequence stays below 2^62 in magnitude, so every sum
        // below fits an i64 (products are checked).
        let shift = n - 62;
        let mut xh = (&a >> shift).to_i64()?;
        let mut yh = (&b >> shift).to_i64()?;
        let (mut ca, mut cb, mut cc, mut cd): (i64, i64, i64, i64) = (1, 0, 0, 1);
        loop {
            let (Some(den1), Some(den2)) = (yh.checked_add(cc), yh.checked_add(cd)) else { return None };
            if den1 == 0 || den2 == 0 {
                break;
            }
            let q = xh.checked_add(ca)? / den1;
            if q != xh.checked_add(cb)? / den2 {
                break;
            }
            let t = ca.checked_sub(q.checked_mul(cc)?)?;
            (ca, cc) = (cc, t);
            let t = cb.checked_sub(q.checked_mul(cd)?)?;
            (cb, cd) = (cd, t);
            let t = xh.checked_sub(q.checked_mul(yh)?)?;
            (xh, yh) = (yh, t);
        }
        if cb == 0 {
            let r = &a % &b;
            (a, b) = (b, r);
        } else {
            let (ai, bi) = (BigInt::from(a), BigInt::from(b));
            let na = &ai * BigInt::from(ca) + &bi * BigInt::from(cb);
            let nb = &ai * BigInt::from(cc) + &bi * BigInt::from(cd);
            if na.sign() == Sign::Minus || nb.sign() == Sign::Minus {
                return None;
            }
            (a, b) = (na.into_parts().1, nb.into_parts().1);
        }
    }
    Some(a)
}

/// `n / d` in lowest terms (`d` nonzero).
fn reduced(n: BigInt, d: BigInt) -> Rational {
    let (n, d) = if d.sign() == Sign::Minus { (-n, -d) } else { (n, d) };
    if n.is_zero() {
        return Rational::new_raw(n, BigInt::from(1));
    }
    let g = gcd(n.magnitude(), d.magnitude());
    if g == BigUint::from(1u32) {
        return Rational::new_raw(n, d);
    }
    let g = BigInt::from(g);
    Rational::new_raw(n / &g, d / &g)
}

/// `x * y`, cancelling across (`gcd(x.n, y.d)` and `gcd(y.n, x.d)`) before multiplying.
pub fn mul(x: &Rational, y: &Rational) -> Rational {
    if x.numer().is_zero() || y.numer().is_zero() {
        return Rational::zero();
    }
    let g1 = BigInt::from(gcd(x.numer().magnitude(), y.denom().magnitude()));
    let g2 = BigInt::from(gcd(y.numer().magnitude(), x.denom().magnitude()));
    let n = (x.numer() / &g1) * (y.numer() / &g2);
    let d = (x.denom() / &g2) * (y.denom() / &g1);
    Rational::new_raw(n, d)
}

/// `x + y`.
pub fn add(x: &Rational, y: &Rational) -> Rational {
    if x.numer().is_zero() {
        return y.clone();
    }
    if y.numer().is_zero() {
        return x.clone();
    }
    if x.denom() == y.denom() {
        return reduced(x.numer() + y.numer(), x.denom().clone());
    }
    reduced(x.numer() * y.denom() + y.numer() * x.denom(), x.denom() * y.denom())
}

/// `a + c * p`.
pub fn mul_add(a: &Rational, c: &Rational, p: &Rational) -> Rational {
    add(a, &mul(c, p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn big(limbs: &[u64]) -> BigUint {
        let mut v = BigUint::zero();
        for &l in limbs {
            v = (v << 64u32) + BigUint::from(l);
        }
        v
    }

    proptest! {
        #[test]
        fn gcd_is_the_library_gcd(a in proptest::collection::vec(any::<u64>(), 0..12),
                                  b in proptest::collection::vec(any::<u64>(), 0..12),
                                  c in proptest::collection::vec(any::<u64>(), 0..6)) {
            // A common factor c makes the gcd nontrivial.
            let (a, b, c) = (big(&a), big(&b), big(&c) + BigUint::from(1u32));
            let (a, b) = (&a * &c, &b * &c);
            prop_assert_eq!(lehmer(&a, &b).unwrap_or_default(), if a.is_zero() && b.is_zero() { BigUint::zero() } else { a.gcd(&b) });
            prop_assert_eq!(gcd(&a, &b), a.gcd(&b));
        }

        #[test]
        fn arithmetic_is_the_library_arithmetic(n1 in any::<i64>(), d1 in 1i64.., n2 in any::<i64>(), d2 in 1i64.., n3 in any::<i64>(), d3 in 1i64..,
                                                 k in 0u32..200) {
            let scale = BigInt::from(3u32).pow(k);
            let q = |n: i64, d: i64| Rational::new(BigInt::from(n) * &scale, BigInt::from(d) * BigInt::from(7u32).pow(k));
            let (x, y, z) = (q(n1, d1), q(n2, -d2), q(n3, d3));
            for r in [mul(&x, &y), add(&x, &y), mul_add(&x, &y, &z)] {
                // Lowest terms, positive denominator: the representation of Ratio::new.
                let canon = Rational::new(r.numer().clone(), r.denom().clone());
                prop_assert_eq!((canon.numer(), canon.denom()), (r.numer(), r.denom()));
                prop_assert!(r.denom().sign() == Sign::Plus);
            }
            prop_assert_eq!(mul(&x, &y), &x * &y);
            prop_assert_eq!(add(&x, &y), &x + &y);
            prop_assert_eq!(mul_add(&x, &y, &z), &x + &y * &z);
        }
    }

    #[test]
    fn zero_and_one() {
        let one = BigUint::from(1u32);
        assert_eq!(gcd(&BigUint::zero(), &one), one);
        assert_eq!(gcd(&BigUint::zero(), &BigUint::zero()), BigUint::zero());
        let x = big(&[u64::MAX, u64::MAX, 5]);
        assert_eq!(gcd(&x, &x), x);
    }
}
