//! The regular grid with faces that invariant action tables ([`crate::artifact::InvariantTable`])
//! are stored on, shared with the compiler that proves them so both cut the box identically.
//!
//! Each axis `[lo, hi]` has `n` closed interval cells `[edge(k − 1), edge(k)]` (`k = 1..=n`) and
//! two *face* elements, the points `lo` (element 0) and `hi` (element `n + 1`). Edges are
//! evaluated in `f64` by one formula ([`edge`]), so adjacent cells share the very same edge and
//! the cells cover the box without a rounding gap.

/// The `k`-th edge of `[lo, hi]` cut into `n` equal cells: `lo` for `k = 0`, `hi` for `k ≥ n`,
/// else `lo + (hi − lo)·(k / n)` in `f64`.
pub fn edge(lo: f64, hi: f64, n: usize, k: usize) -> f64 {
    if k == 0 {
        lo
    } else if k >= n {
        hi
    } else {
        #[expect(clippy::cast_precision_loss, reason = "cell counts are far below 2^53")]
        let t = k as f64 / n as f64;
        lo + (hi - lo) * t
    }
}

/// The closed interval of element `e` of an axis: the face `lo` (`e = 0`), the interval cell
/// `[edge(e − 1), edge(e)]` (`1 ≤ e ≤ n`) or the face `hi` (`e > n`).
pub fn element_bounds(lo: f64, hi: f64, n: usize, e: usize) -> (f64, f64) {
    if e == 0 {
        (lo, lo)
    } else if e > n {
        (hi, hi)
    } else {
        (edge(lo, hi, n, e - 1), edge(lo, hi, n, e))
    }
}

/// Every element of the axis that contains `v`, as an inclusive range of element indices
/// (faces included: `v = lo` gives element 0 too, a point on an interior edge both neighbouring
/// cells); `None` when `v` lies outside `[lo, hi]`, is NaN, or `n = 0`.
///
/// The first cell is only a guess from arithmetic; it is corrected by comparisons with the edges
/// themselves, so rounding can never report an element that misses `v` or omit one that holds it.
pub fn elements_containing(lo: f64, hi: f64, n: usize, v: f64) -> Option<(usize, usize)> {
    if !(lo <= v && v <= hi) || n == 0 {
        return None;
    }
    let e = |k: usize| edge(lo, hi, n, k);
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "clamped to [0, n - 1]")]
    let mut c = if hi > lo { ((((v - lo) / (hi - lo)) * n as f64).floor().max(0.0) as usize).min(n - 1) } else { 0 };
    // Find one 0-based cell c with edge(c) ≤ v ≤ edge(c + 1).
    while c > 0 && e(c) > v {
        c -= 1;
    }
    while c + 1 < n && e(c + 1) < v {
        c += 1;
    }
    let (mut first, mut last) = (c, c);
    while first > 0 && e(first) >= v {
        first -= 1;
    }
    while last + 1 < n && e(last + 1) <= v {
        last += 1;
    }
    // Elements are 1-based for cells; faces at 0 and n + 1.
    let first = if v == lo { 0 } else { first + 1 };
    let last = if v == hi { n + 1 } else { last + 1 };
    Some((first, last))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contains(lo: f64, hi: f64, n: usize, e: usize, v: f64) -> bool {
        let (a, b) = element_bounds(lo, hi, n, e);
        a <= v && v <= b
    }

    #[test]
    fn containing_elements_match_brute_force() {
        let boxes = [(0.0, 10.0, 7usize), (-1.0, 2.0, 256), (0.1, 0.3, 3), (5.0, 5.0 + 1e-12, 9), (0.0, 1.0, 1)];
        for (lo, hi, n) in boxes {
            let mut points: Vec<f64> = (0..=n).map(|k| edge(lo, hi, n, k)).collect();
            points.extend((0..200).map(|i| lo + (hi - lo) * f64::from(i) / 199.0));
            points.extend(points.clone().iter().flat_map(|p| [p.next_up(), p.next_down()]));
            for v in points {
                let want: Vec<usize> = (0..n + 2).filter(|e| contains(lo, hi, n, *e, v)).collect();
                let got = elements_containing(lo, hi, n, v).map(|(a, b)| (a..=b).collect::<Vec<_>>()).unwrap_or_default();
                assert_eq!(got, want, "lo {lo} hi {hi} n {n} v {v}");
            }
        }
        assert_eq!(elements_containing(0.0, 1.0, 4, f64::NAN), None);
        assert_eq!(elements_containing(0.0, 1.0, 4, 1.5), None);
        assert_eq!(elements_containing(0.0, 1.0, 0, 0.5), None);
    }
}
