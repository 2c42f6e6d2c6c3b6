//! The grid over the declared state box and the summed-area table that answers "are all
//! elements of this index box in the set?" in `2^d` lookups.
//!
//! Each axis has `n` closed *interval cells* `[edge(k), edge(k + 1)]` with
//! `edge(k) = lo + (hi − lo)·(k / n)` evaluated in `f64` (and `edge(0) = lo`, `edge(n) = hi`
//! exactly), plus two *face* elements: the end points `lo` and `hi` themselves. The cells are
//! *defined* by these `f64` ends, so they cover the box with no rounding gap: adjacent cells
//! share the very same `f64` edge. The faces matter where the dynamics pin a variable to the
//! box's edge (a speed clamped at `max(0, …)`): a successor exactly on the face is then a face
//! element, which does not drift, instead of the first interval cell, which does.
//!
//! Element `e` of an axis: `0` is the face `lo`, `1..=n` the interval cells, `n + 1` the face
//! `hi`. Elements are numbered with axis 0 varying fastest.

use crate::expr::Interval;

/// A uniform grid of closed cells (plus the box's faces) over a box.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Lower corner of the box.
    pub lo: Vec<f64>,
    /// Upper corner of the box.
    pub hi: Vec<f64>,
    /// Interval cells per axis (each ≥ 1).
    pub n: Vec<usize>,
}

/// Per axis, an inclusive range of element indices.
pub type IndexBox = Vec<(u32, u32)>;

impl Grid {
    /// Number of axes.
    pub fn dims(&self) -> usize {
        self.n.len()
    }

    /// Elements per axis: the interval cells and the two faces.
    pub fn extent(&self) -> Vec<usize> {
        self.n.iter().map(|n| n + 2).collect()
    }

    /// Total number of elements (interval cells and faces).
    pub fn len(&self) -> usize {
        self.n.iter().map(|n| n + 2).product()
    }

    /// True for a grid without elements (never built by the analysis).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of interval cells (the full-dimensional ones).
    pub fn cells(&self) -> usize {
        self.n.iter().product()
    }

    /// The `k`-th edge of `axis` (`0 ≤ k ≤ n`), by the runtime's own formula
    /// ([`safespec_runtime::grid::edge`]) so a shipped table is cut exactly as it was proven.
    pub fn edge(&self, axis: usize, k: usize) -> f64 {
        let (Some(&lo), Some(&hi), Some(&n)) = (self.lo.get(axis), self.hi.get(axis), self.n.get(axis)) else { return f64::NAN };
        safespec_runtime::grid::edge(lo, hi, n, k)
    }

    /// The element's coordinates (axis 0 varies fastest).
    pub fn coords(&self, mut index: usize) -> Vec<usize> {
        self.n
            .iter()
            .map(|&n| {
                let c = index % (n + 2);
                index /= n + 2;
                c
            })
            .collect()
    }

    /// The linear index of element coordinates (axis 0 varies fastest).
    pub fn index(&self, coords: &[usize]) -> usize {
        let mut stride = 1;
        let mut i = 0;
        for (c, n) in coords.iter().zip(&self.n) {
            i += c * stride;
            stride *= n + 2;
        }
        i
    }

    /// The interval `axis`'s element `e` covers.
    pub fn element(&self, axis: usize, e: usize) -> Interval {
        let n = self.n.get(axis).copied().unwrap_or(0);
        if e == 0 {
            Interval::point(self.edge(axis, 0))
        } else if e > n {
            Interval::point(self.edge(axis, n))
        } else {
            Interval { lo: self.edge(axis, e - 1), hi: self.edge(axis, e) }
        }
    }

    /// The element with these coordinates as a box.
    pub fn cell_box(&self, coords: &[usize]) -> Vec<Interval> {
        coords.iter().enumerate().map(|(a, &e)| self.element(a, e)).collect()
    }

    /// Whether the element is a full-dimensional interval cell (no face coordinate).
    pub fn is_cell(&self, coords: &[usize]) -> bool {
        coords.iter().zip(&self.n).all(|(e, n)| (1..=*n).contains(e))
    }

    /// The indices of the interval cells, axis 0 fastest (the order of maps and tables).
    pub fn cell_indices(&self) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.cells());
        let b: IndexBox = self.n.iter().map(|n| (1, u32::try_from(*n).unwrap_or(u32::MAX))).collect();
        super::for_each_cell(&b, &mut |c| out.push(self.index(c)));
        out
    }

    /// An interval cell's volume (product of side widths).
    pub fn cell_volume(&self) -> f64 {
        #[expect(clippy::cast_precision_loss, reason = "cell counts are far below 2^53")]
        self.lo.iter().zip(&self.hi).zip(&self.n).map(|((l, h), n)| (h - l) / *n as f64).product()
    }

    /// The elements of `axis` whose union covers `iv`: `None` when `iv` leaves the box.
    ///
    /// Always returns at least one element, and every point of `iv` lies in one of the returned
    /// elements (exactly, by comparisons with the `f64` edges; the first guess is only a guess).
    /// A point interval on a face is that face alone.
    pub fn axis_range(&self, axis: usize, iv: Interval) -> Option<(u32, u32)> {
        let (&lo, &hi, &n) = (self.lo.get(axis)?, self.hi.get(axis)?, self.n.get(axis)?);
        if !(iv.lo >= lo && iv.hi <= hi && iv.lo <= iv.hi) || n == 0 {
            return None;
        }
        let top = u32::try_from(n + 1).ok()?;
        if iv.hi == lo {
            return Some((0, 0));
        }
        if iv.lo == hi {
            return Some((top, top));
        }
        let guess = |v: f64| -> usize {
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss, reason = "clamped to [0, n-1]")]
            let g = (((v - lo) / (hi - lo)) * n as f64).floor().max(0.0) as usize;
            g.min(n - 1)
        };
        // Lowest cell: the largest k with edge(k) ≤ iv.lo.
        let mut a = guess(iv.lo);
        while a > 0 && self.edge(axis, a) > iv.lo {
            a -= 1;
        }
        while a + 1 < n && self.edge(axis, a + 1) <= iv.lo {
            a += 1;
        }
        // Highest cell: the smallest k with edge(k + 1) ≥ iv.hi.
        let mut b = guess(iv.hi);
        while b + 1 < n && self.edge(axis, b + 1) < iv.hi {
            b += 1;
        }
        while b > 0 && self.edge(axis, b) >= iv.hi {
            b -= 1;
        }
        let b = b.max(a);
        Some((u32::try_from(a + 1).ok()?, u32::try_from(b + 1).ok()?))
    }

    /// The elements covering a box, or `None` when it leaves the grid's box.
    pub fn index_box(&self, b: &[Interval]) -> Option<IndexBox> {
        if b.len() != self.dims() {
            return None;
        }
        b.iter().enumerate().map(|(a, iv)| self.axis_range(a, *iv)).collect()
    }

    /// The elements containing the point (all of them, faces included), or `None` outside.
    pub fn point_box(&self, p: &[f64]) -> Option<IndexBox> {
        if p.len() != self.dims() {
            return None;
        }
        p.iter()
            .enumerate()
            .map(|(a, v)| {
                let (a, b) = safespec_runtime::grid::elements_containing(*self.lo.get(a)?, *self.hi.get(a)?, *self.n.get(a)?, *v)?;
                Some((u32::try_from(a).ok()?, u32::try_from(b).ok()?))
            })
            .collect()
    }
}

/// A d-dimensional summed-area table of a cell set: counts of member cells in any index box in
/// `2^d` lookups.
#[derive(Debug, Clone)]
pub struct Sat {
    /// Dimensions plus one per axis.
    ext: Vec<usize>,
    strides: Vec<usize>,
    sums: Vec<u32>,
}

impl Sat {
    /// The table of `member` (one flag per grid cell, in grid order).
    pub fn build(grid: &Grid, member: &[bool]) -> Sat {
        let counts = grid.extent();
        let ext: Vec<usize> = counts.iter().map(|n| n + 1).collect();
        let mut strides = Vec::with_capacity(ext.len());
        let mut s = 1;
        for e in &ext {
            strides.push(s);
            s *= e;
        }
        let mut sums = vec![0u32; s];
        let mut c = vec![0usize; counts.len()];
        for m in member {
            if *m {
                let j: usize = c.iter().zip(&strides).map(|(c, st)| (c + 1) * st).sum();
                if let Some(x) = sums.get_mut(j) {
                    *x = 1;
                }
            }
            // Odometer over the cell coordinates, axis 0 fastest.
            for (k, n) in c.iter_mut().zip(&counts) {
                *k += 1;
                if *k < *n {
                    break;
                }
                *k = 0;
            }
        }
        // Prefix sums along each axis in turn: index j = (outer·e + k)·st + i, summed over k.
        for (&e, &st) in ext.iter().zip(&strides) {
            let block = st * e;
            for outer in (0..sums.len()).step_by(block.max(1)) {
                for k in 1..e {
                    let row = outer + k * st;
                    for i in row..row + st {
                        let prev = sums.get(i - st).copied().unwrap_or(0);
                        if let Some(x) = sums.get_mut(i) {
                            *x += prev;
                        }
                    }
                }
            }
        }
        Sat { ext, strides, sums }
    }

    /// Members in the index box.
    pub fn count(&self, b: &[(u32, u32)]) -> u64 {
        let d = self.ext.len();
        if b.len() != d {
            return 0;
        }
        let mut total: i64 = 0;
        for corner in 0..(1usize << d) {
            let mut j = 0;
            let mut neg = false;
            for (a, ((lo, hi), st)) in b.iter().zip(&self.strides).enumerate() {
                let k = if corner >> a & 1 == 1 {
                    neg = !neg;
                    *lo as usize
                } else {
                    *hi as usize + 1
                };
                j += k * st;
            }
            let v = i64::from(self.sums.get(j).copied().unwrap_or(0));
            total += if neg { -v } else { v };
        }
        u64::try_from(total).unwrap_or(0)
    }

    /// Whether every cell of the index box is a member.
    pub fn all(&self, b: &[(u32, u32)]) -> bool {
        let vol: u64 = b.iter().map(|(lo, hi)| u64::from(hi.saturating_sub(*lo)) + 1).product();
        b.iter().all(|(lo, hi)| lo <= hi) && self.count(b) == vol
    }
}

/// A d-dimensional Fenwick tree of element counts over a grid's elements: point insertions and
/// counts in any index box in `2^d · ∏ log(extent)` steps. The fixpoint's worklist phase counts
/// the elements removed since its summed-area table was built with it, so that a membership
/// test stays exact without rebuilding the table after every removal.
#[derive(Debug, Clone)]
pub struct Fenwick {
    ext: Vec<usize>,
    strides: Vec<usize>,
    tree: Vec<u32>,
    total: u64,
}

impl Fenwick {
    /// An empty tree over the grid's elements.
    pub fn new(grid: &Grid) -> Fenwick {
        let ext = grid.extent();
        let mut strides = Vec::with_capacity(ext.len());
        let mut s = 1;
        for e in &ext {
            strides.push(s);
            s *= e;
        }
        Fenwick { ext, strides, tree: vec![0; s], total: 0 }
    }

    /// Count the element with these coordinates once more.
    pub fn insert(&mut self, coords: &[usize]) {
        if coords.len() != self.ext.len() || coords.iter().zip(&self.ext).any(|(c, e)| c >= e) {
            return;
        }
        self.total += 1;
        self.bump(0, 0, coords);
    }

    fn bump(&mut self, axis: usize, base: usize, coords: &[usize]) {
        let (Some(&c), Some(&e), Some(&st)) = (coords.get(axis), self.ext.get(axis), self.strides.get(axis)) else {
            if let Some(x) = self.tree.get_mut(base) {
                *x += 1;
            }
            return;
        };
        let mut i = c + 1;
        while i <= e {
            self.bump(axis + 1, base + (i - 1) * st, coords);
            i += i & i.wrapping_neg();
        }
    }

    /// Counted elements with coordinates below `upto` on every axis.
    fn prefix(&self, axis: usize, base: usize, upto: &[usize]) -> u64 {
        let (Some(&u), Some(&st)) = (upto.get(axis), self.strides.get(axis)) else {
            return u64::from(self.tree.get(base).copied().unwrap_or(0));
        };
        let mut s = 0;
        let mut i = u;
        while i > 0 {
            s += self.prefix(axis + 1, base + (i - 1) * st, upto);
            i &= i - 1;
        }
        s
    }

    /// Counted elements in the index box (clamped to the grid).
    pub fn count(&self, b: &[(u32, u32)]) -> u64 {
        let d = self.ext.len();
        if self.total == 0 || b.len() != d || b.iter().any(|(lo, hi)| lo > hi) {
            return 0;
        }
        let mut total: i64 = 0;
        let mut upto = vec![0usize; d];
        for corner in 0..(1usize << d) {
            let mut neg = false;
            for (a, ((lo, hi), (u, e))) in b.iter().zip(upto.iter_mut().zip(&self.ext)).enumerate() {
                *u = if corner >> a & 1 == 1 {
                    neg = !neg;
                    (*lo as usize).min(*e)
                } else {
                    (*hi as usize + 1).min(*e)
                };
            }
            let v = i64::try_from(self.prefix(0, 0, &upto)).unwrap_or(i64::MAX);
            total += if neg { -v } else { v };
        }
        u64::try_from(total).unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid { lo: vec![0.0, -1.0], hi: vec![1.0, 2.0], n: vec![7, 5] }
    }

    #[test]
    fn edges_cover_and_ranges_contain_points() {
        let g = grid();
        for a in 0..2 {
            for k in 0..g.n[a] {
                assert!(g.edge(a, k) < g.edge(a, k + 1));
            }
        }
        for i in 0..=1000 {
            let v = f64::from(i) / 1000.0;
            let (e, _) = g.axis_range(0, Interval::point(v)).unwrap();
            assert!(g.element(0, e as usize).contains(v));
        }
        assert_eq!(g.axis_range(0, Interval::point(0.0)), Some((0, 0)));
        assert_eq!(g.axis_range(0, Interval::point(1.0)), Some((8, 8)));
        assert_eq!(g.axis_range(0, Interval::new(0.0, 0.1)), Some((1, 1)));
        assert_eq!(g.axis_range(0, Interval::new(-1e-12, 0.5)), None);
        assert_eq!(g.axis_range(0, Interval::new(0.5, 1.0 + 1e-12)), None);
        // An interior edge point: one cell that contains it.
        let e = g.edge(0, 3);
        let (a, b) = g.axis_range(0, Interval::point(e)).unwrap();
        assert!(a <= b && g.element(0, a as usize).contains(e));
        assert_eq!(g.point_box(&[e, 2.0]), Some(vec![(3, 4), (5, 6)]));
        assert_eq!(g.len(), 9 * 7);
        assert_eq!(g.cell_indices().len(), 35);
    }

    #[test]
    fn sat_counts_match_brute_force() {
        let g = grid();
        let member: Vec<bool> = (0..g.len()).map(|i| (i * 7919) % 3 != 0).collect();
        let sat = Sat::build(&g, &member);
        for x0 in 0..9u32 {
            for x1 in x0..9 {
                for y0 in 0..7u32 {
                    for y1 in y0..7 {
                        let mut n = 0;
                        for x in x0..=x1 {
                            for y in y0..=y1 {
                                n += u64::from(member[g.index(&[x as usize, y as usize])]);
                            }
                        }
                        assert_eq!(sat.count(&[(x0, x1), (y0, y1)]), n);
                    }
                }
            }
        }
    }

    #[test]
    fn fenwick_counts_match_brute_force() {
        let g = grid();
        let mut f = Fenwick::new(&g);
        let mut counted = vec![0u64; g.len()];
        for i in (0..g.len()).filter(|i| (i * 7919) % 5 < 2) {
            f.insert(&g.coords(i));
            counted[i] += 1;
        }
        f.insert(&g.coords(10));
        counted[10] += 1;
        for x0 in 0..9u32 {
            for x1 in x0..9 {
                for y0 in 0..7u32 {
                    for y1 in y0..7 {
                        let mut n = 0;
                        for x in x0..=x1 {
                            for y in y0..=y1 {
                                n += counted[g.index(&[x as usize, y as usize])];
                            }
                        }
                        assert_eq!(f.count(&[(x0, x1), (y0, y1)]), n);
                    }
                }
            }
        }
    }
}
