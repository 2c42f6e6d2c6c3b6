//! Outward rounding: turning floating-point sums into proven bounds.
//!
//! Every number the verifier reports as a bound must contain the exact value of the model's
//! equations, whatever rounding happened on the way. Two tools do that here:
//!
//! - [`down`] / [`up`] widen a computed sum of `n` non-negative terms by a bound on its
//!   rounding error (`γ_n ≤ n·u/(1 − n·u)` relative, `u = 2^-53`; the factor used is
//!   `(2n + 8)·ε = (4n + 16)·u`, which also covers the product with the factor itself and a
//!   possible gradual underflow, via an absolute `10^-300`). They are cheap enough for the sweep kernel.
//! - [`enclose`] computes `c + Σ p_j·v_j` with error-free transformations (TwoProduct by FMA,
//!   TwoSum) and returns the sum itself when no rounding happened at all (so values such as
//!   `0.5·1 + 0.25·0.5` stay exact) and otherwise an enclosure a few ulps wide; [`div_down`] /
//!   [`div_up`] divide with directed rounding, exactly when the quotient is a float.
//!
//! Values are assumed non-negative (probabilities, non-negative rewards), as the solver's
//! sweeps already assume when they clamp at 0.

/// Smallest magnitude below which products and sums may have lost bits to underflow; an
/// absolute slack of this size covers that loss.
const TINY: f64 = 1e-300;

/// The next float above `x` (`x` itself for `+inf` and NaN).
pub fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

/// The next float below `x` (`x` itself for `-inf` and NaN).
pub fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

/// The relative slack for a sum of `terms` non-negative terms.
fn slack(terms: usize) -> f64 {
    (2.0 * terms as f64 + 8.0) * f64::EPSILON
}

/// A proven lower bound for the exact value of a sum of `terms` non-negative terms whose
/// floating-point evaluation (in any order) gave `v`.
pub fn down(v: f64, terms: usize) -> f64 {
    if v <= 0.0 || !v.is_finite() {
        return v;
    }
    (v - v * slack(terms) - TINY).max(0.0)
}

/// A proven upper bound for the exact value of a sum of `terms` non-negative terms whose
/// floating-point evaluation (in any order) gave `v`.
pub fn up(v: f64, terms: usize) -> f64 {
    if !v.is_finite() {
        return v;
    }
    v + v.abs() * slack(terms) + TINY
}

/// `a + b = s + e` exactly (Knuth's TwoSum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// An enclosure `[lo, hi]` of `c + Σ p_j·v_j` (non-negative terms); `lo == hi` when the
/// floating-point evaluation was exact. An infinite term gives `(inf, inf)`.
pub fn enclose(c: f64, terms: impl IntoIterator<Item = (f64, f64)>) -> (f64, f64) {
    let mut s = c;
    let mut err = 0.0f64;
    let mut n = 1usize;
    let mut underflow = false;
    for (p, v) in terms {
        if p == 0.0 || v == 0.0 {
            continue;
        }
        let prod = p * v;
        if !prod.is_finite() {
            return (prod, prod);
        }
        // The FMA residual is exact unless the product is near the underflow range.
        let pe = p.mul_add(v, -prod);
        underflow |= prod.abs() < 1e-290;
        let (t, se) = two_sum(s, prod);
        s = t;
        err += pe.abs() + se.abs();
        n += 1;
    }
    if !s.is_finite() {
        return (s, s);
    }
    if err == 0.0 && !underflow {
        return (s, s);
    }
    // The computed sum of the error magnitudes is itself rounded: widen it.
    let e = up(err, 2 * n) + if underflow { TINY } else { 0.0 };
    (next_down(s - e), next_up(s + e))
}

/// Both ends at once: a lower bound of `c + Σ p_j·lo_j` and an upper bound of
/// `c + Σ p_j·hi_j` (non-negative terms), each exactly as [`enclose`] computes it (`.0` of
/// `enclose(c, (p, lo))` and `.1` of `enclose(c, (p, hi))`), in one pass over the terms.
pub fn enclose_both(c: f64, terms: impl IntoIterator<Item = (f64, f64, f64)>) -> (f64, f64) {
    let (mut sl, mut sh) = (c, c);
    let (mut el, mut eh) = (0.0f64, 0.0f64);
    let (mut nl, mut nh) = (1usize, 1usize);
    let (mut ul, mut uh) = (false, false);
    let (mut inf_l, mut inf_h) = (None, None);
    for (p, vl, vh) in terms {
        if p == 0.0 {
            continue;
        }
        if vl != 0.0 && inf_l.is_none() {
            let prod = p * vl;
            if prod.is_finite() {
                let pe = p.mul_add(vl, -prod);
                ul |= prod.abs() < 1e-290;
                let (t, se) = two_sum(sl, prod);
                sl = t;
                el += pe.abs() + se.abs();
                nl += 1;
            } else {
                inf_l = Some(prod);
            }
        }
        if vh != 0.0 && inf_h.is_none() {
            let prod = p * vh;
            if prod.is_finite() {
                let pe = p.mul_add(vh, -prod);
                uh |= prod.abs() < 1e-290;
                let (t, se) = two_sum(sh, prod);
                sh = t;
                eh += pe.abs() + se.abs();
                nh += 1;
            } else {
                inf_h = Some(prod);
            }
        }
    }
    let finish = |s: f64, err: f64, n: usize, underflow: bool, inf: Option<f64>, lower: bool| -> f64 {
        if let Some(x) = inf {
            return x;
        }
        if !s.is_finite() || (err == 0.0 && !underflow) {
            return s;
        }
        let e = up(err, 2 * n) + if underflow { TINY } else { 0.0 };
        if lower {
            next_down(s - e)
        } else {
            next_up(s + e)
        }
    };
    (finish(sl, el, nl, ul, inf_l, true), finish(sh, eh, nh, uh, inf_h, false))
}

/// `a / b` rounded down (`b > 0`, `a ≥ 0` finite); exact when the quotient is a float.
pub fn div_down(a: f64, b: f64) -> f64 {
    let q = a / b;
    if !q.is_finite() || q.abs() < 1e-290 {
        return if q.is_finite() { 0.0f64.min(q) } else { q };
    }
    // a − q·b exactly (FMA): positive means q is below the true quotient.
    let r = (-q).mul_add(b, a);
    if r >= 0.0 {
        q
    } else {
        next_down(q)
    }
}

/// `a / b` rounded up (`b > 0`, `a ≥ 0` finite); exact when the quotient is a float.
pub fn div_up(a: f64, b: f64) -> f64 {
    let q = a / b;
    if !q.is_finite() {
        return q;
    }
    if q.abs() < 1e-290 {
        return q + TINY;
    }
    let r = (-q).mul_add(b, a);
    if r <= 0.0 {
        q
    } else {
        next_up(q)
    }
}

/// An enclosure `[lo, hi]` of `1 − x` for `x` in `[0, 1]` (the complement of a probability,
/// e.g. `P(G φ) = 1 − P(F ¬φ)`); `lo == hi` when the subtraction was exact. The rounded
/// `s = 1 − x` lies in `[0.5, 1]` when `x ≤ 0.5`, so `1 − s` is exact (Sterbenz) and says on
/// which side of the true value `s` fell; for `x ≥ 0.5` the subtraction itself is exact.
pub fn one_minus(x: f64) -> (f64, f64) {
    if !(0.0..=1.0).contains(&x) {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    let s = 1.0 - x;
    if x >= 0.5 {
        return (s, s);
    }
    let back = 1.0 - s;
    if back == x {
        (s, s)
    } else if back > x {
        // s = 1 − back < 1 − x: s is below the true value.
        (s, next_up(s))
    } else {
        (next_down(s), s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        #[test]
        fn enclose_both_is_two_encloses(c in 0.0f64..2.0,
                                        terms in proptest::collection::vec((0.0f64..1.0, 0.0f64..1e3, 0.0f64..1e3), 0..8),
                                        specials in proptest::collection::vec(0usize..4, 0..8)) {
            // Some exact zeros, tiny values and infinities among the values.
            let terms: Vec<(f64, f64, f64)> = terms.iter().zip(specials.iter().chain(std::iter::repeat(&0))).map(|(&(p, l, h), &k)| match k {
                1 => (p, 0.0, h),
                2 => (p, l * 1e-300, f64::INFINITY),
                3 => (0.0, l, h),
                _ => (p, l, h),
            }).collect();
            let (lo, _) = enclose(c, terms.iter().map(|&(p, l, _)| (p, l)));
            let (_, hi) = enclose(c, terms.iter().map(|&(p, _, h)| (p, h)));
            let (blo, bhi) = enclose_both(c, terms.iter().copied());
            proptest::prop_assert_eq!(lo.to_bits(), blo.to_bits());
            proptest::prop_assert_eq!(hi.to_bits(), bhi.to_bits());
        }
    }

    #[test]
    fn complements_enclose_the_exact_difference() {
        assert_eq!(one_minus(0.25), (0.75, 0.75));
        assert_eq!(one_minus(1.0), (0.0, 0.0));
        assert_eq!(one_minus(0.0), (1.0, 1.0));
        // 1 − 1e-20 is not a float: the enclosure is the two floats around it.
        let (lo, hi) = one_minus(1e-20);
        assert!(lo < 1.0 && hi == 1.0 && lo == next_down(1.0));
        // 1 − 0.1: check both ends by exact residuals ((1 − lo) − 0.1 ≥ 0 ≥ (1 − hi) − 0.1,
        // each difference of floats near 1 computed exactly).
        let (lo, hi) = one_minus(0.1);
        assert!(lo <= hi && hi - lo <= f64::EPSILON);
        assert!((1.0 - lo) >= 0.1 && (1.0 - hi) <= 0.1);
        for k in 1..1000 {
            let x = f64::from(k) * 1e-3 / 7.0;
            let (lo, hi) = one_minus(x);
            assert!(1.0 - lo >= x && 1.0 - hi <= x, "{x}");
        }
    }

    #[test]
    fn neighbours_are_one_ulp_away() {
        assert_eq!(next_up(1.0), 1.0 + f64::EPSILON);
        assert_eq!(next_down(1.0), 1.0 - f64::EPSILON / 2.0);
        assert!(next_up(0.0) > 0.0 && next_down(0.0) < 0.0);
        assert_eq!(next_up(-f64::MIN_POSITIVE), -f64::MIN_POSITIVE + f64::from_bits(1));
    }

    #[test]
    fn exact_sums_stay_exact_and_inexact_ones_are_enclosed() {
        assert_eq!(enclose(0.0, [(0.5, 1.0), (0.25, 0.5)]), (0.625, 0.625));
        // 0.1 + 0.2 is not 0.3 in floating point; the enclosure holds the exact sum of the two
        // floats, which lies strictly between the neighbours of the rounded sum.
        let (lo, hi) = enclose(0.1, [(1.0, 0.2)]);
        assert!(lo < hi && lo <= 0.1 + 0.2 && 0.1 + 0.2 <= hi);
        assert!(hi - lo < 1e-15);
    }

    #[test]
    fn directed_division_brackets_the_quotient() {
        assert_eq!((div_down(1.0, 4.0), div_up(1.0, 4.0)), (0.25, 0.25));
        let (d, u) = (div_down(1.0, 3.0), div_up(1.0, 3.0));
        assert!(d < u && 3.0 * d <= 1.0 && u == next_up(d));
        // The exact third lies between: d·3 < 1 < u·3 exactly (checked by FMA residuals).
        assert!(d.mul_add(3.0, -1.0) < 0.0 && u.mul_add(3.0, -1.0) > 0.0);
    }

    #[test]
    fn factor_bounds_contain_the_exact_sum() {
        // Σ 0.1 (ten times) rounds to 0.9999999999999999; the exact sum of ten copies of the
        // float 0.1 is 10 · 0.1f = 1.0000000000000000555…, just above 1.
        let v: f64 = std::iter::repeat_n(0.1f64, 10).sum();
        assert!(v < 1.0);
        assert!(down(v, 10) < 1.0 && up(v, 10) > 1.0);
    }
}
