//! The exact sign of `Σ p_j · (u_j − g)` for floating-point `p_j`, `u_j`, `g`.
//!
//! A fixpoint check such as "the value of a choice does not exceed the guess" is decided by
//! rounding when the two are equal up to the last bit, and a rounding guard (`× (1 + k·ε)`)
//! then makes values that are exactly stationary creep upwards forever around a cycle. This
//! module decides the inequality in exact arithmetic instead: every difference and product is
//! split into a float and its rounding error (error-free transformations, Knuth's TwoSum and an
//! FMA-based TwoProduct), and the pieces are summed into a nonoverlapping expansion (Shewchuk
//! 1997) whose largest component carries the sign.

/// `a + b = s + e` exactly.
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    (s, e)
}

/// `a · b = p + e` exactly (barring underflow).
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

/// Add `b` to the nonoverlapping expansion `e` (components in increasing magnitude).
#[expect(clippy::indexing_slicing, reason = "out <= i < e.len(): the compacted prefix never overtakes the read position")]
fn grow(e: &mut Vec<f64>, b: f64) {
    let mut q = b;
    let mut out = 0;
    for i in 0..e.len() {
        let (s, h) = two_sum(q, e[i]);
        q = s;
        if h != 0.0 {
            e[out] = h;
            out += 1;
        }
    }
    e.truncate(out);
    if q != 0.0 {
        e.push(q);
    }
}

/// Smallest magnitude at which the products' rounding errors are still exact.
const TINY: f64 = 1e-280;

/// Whether `Σ_j p_j · (u_j − g) ≤ 0` holds exactly, for terms `(p_j, u_j)`. Values so small
/// that the error terms could underflow make the answer a conservative `false` unless every
/// difference is already non-positive.
pub fn weighted_excess_nonpositive(terms: impl Iterator<Item = (f64, f64)>, g: f64, e: &mut Vec<f64>) -> bool {
    e.clear();
    let mut all_nonpositive = true;
    let mut tiny = false;
    for (p, u) in terms {
        if p == 0.0 || u == g {
            continue;
        }
        all_nonpositive &= u <= g;
        let (dh, dl) = two_sum(u, -g);
        for d in [dh, dl] {
            if d == 0.0 {
                continue;
            }
            let (ph, pl) = two_prod(p, d);
            tiny |= ph != 0.0 && ph.abs() < TINY;
            grow(e, pl);
            grow(e, ph);
        }
    }
    if all_nonpositive {
        return true;
    }
    if tiny || e.iter().any(|x| !x.is_finite()) {
        return false;
    }
    e.last().is_none_or(|&top| top <= 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(terms: &[(f64, f64)], g: f64) -> bool {
        weighted_excess_nonpositive(terms.iter().copied(), g, &mut Vec::new())
    }

    #[test]
    fn balanced_terms_are_decided_exactly() {
        // 0.5·(0.75 − 0.5) + 0.5·(0.25 − 0.5) = 0 exactly.
        assert!(check(&[(0.5, 0.75), (0.5, 0.25)], 0.5));
        // Nudge the high value up by one ulp: the excess is positive.
        assert!(!check(&[(0.5, f64::from_bits(0.75f64.to_bits() + 1)), (0.5, 0.25)], 0.5));
        // Nudge the guess up by one ulp: negative.
        assert!(check(&[(0.5, 0.75), (0.5, 0.25)], f64::from_bits(0.5f64.to_bits() + 1)));
    }

    #[test]
    fn rounding_does_not_decide_the_sign() {
        // Guesses within a few ulps of `0.1·0.3 + 0.9·0.7` (rounded): the sign comes from the
        // error terms and must match exact rational arithmetic.
        let terms = [(0.1f64, 0.3f64), (0.9f64, 0.7f64)];
        let g: f64 = 0.1 * 0.3 + 0.9 * 0.7;
        for k in 0..64u64 {
            for gk in [f64::from_bits(g.to_bits() + k), f64::from_bits(g.to_bits() - k)] {
                assert_eq!(check(&terms, gk), rational_excess_nonpositive(&terms, gk), "g = {gk:e}");
            }
        }
        // The sums of the two probabilities is not exactly 1, so the sign flips somewhere in
        // this window: both outcomes occur.
        let outcomes: Vec<bool> = (0..64u64).map(|k| check(&terms, f64::from_bits(g.to_bits() - 32 + k))).collect();
        assert!(outcomes.contains(&true) && outcomes.contains(&false));
    }

    /// Reference: the sign of `Σ p_j (u_j − g)` with every float as an exact binary fraction
    /// on a common exponent (all inputs here lie in [2^-10, 1], so i128 suffices).
    fn rational_excess_nonpositive(terms: &[(f64, f64)], g: f64) -> bool {
        fn fixed(x: f64) -> i128 {
            // x = m · 2^-63 exactly for x in [2^-10, 1] with 53-bit mantissas.
            (x * 2f64.powi(63)) as i128
        }
        let gi = fixed(g);
        let total: i128 = terms.iter().map(|&(p, u)| fixed(p) * (fixed(u) - gi)).sum();
        total <= 0
    }
}
