//! Direct solution of the linear systems of a fixed policy: `x = A x + b` with `A`
//! substochastic and *transient* (from every unknown the process leaves the unknowns with
//! positive probability), so `I − A` is a nonsingular M-matrix.
//!
//! The system is split into strongly connected components and solved one component at a time
//! in topological order (successors first), so each component sees final values of the
//! unknowns it depends on. A one-unknown component is solved in closed form; a larger one is
//! renumbered by reverse Cuthill–McKee, which keeps the nonzeros of the spatial models this
//! tool meets (gridworlds, counters, protocols) in a narrow band, and factorised by banded LU
//! without pivoting — stable for M-matrices, whose Gaussian elimination keeps diagonal
//! dominance. Fill stays inside the band, so work is `n · lower_bw · upper_bw` and memory
//! `n · (lower_bw + upper_bw + 1)`; a component whose band exceeds [`Limits`] is refused
//! (`None`), and the caller keeps its iterative bounds.
//!
//! The components come from the crate's one Tarjan routine ([`crate::scc::SccScratch::tarjan`]);
//! the row layout is checked once per solve ([`System::validate`]) and the kernels index it
//! directly.

use crate::invariant::{self, IndexError};
use crate::scc::SccScratch;

/// Size limits for one banded factorisation.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Largest band storage (entries) of one component.
    pub max_band_entries: usize,
    /// Largest elimination work (multiply-adds) of one component.
    pub max_work: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_band_entries: 24_000_000, max_work: 3_000_000_000 }
    }
}

/// A sparse system `x = A x + b` in compressed rows.
#[derive(Debug, Clone, Default)]
pub struct System {
    /// Per unknown, the first entry of its row; one extra entry at the end.
    pub row_start: Vec<usize>,
    /// Column (unknown) of each entry.
    pub col: Vec<u32>,
    /// Coefficient of each entry (`A[row][col]`, a probability).
    pub val: Vec<f64>,
    /// Constant part `b` of each row.
    pub rhs: Vec<f64>,
}

impl System {
    /// An empty system with room for `n` unknowns.
    pub fn with_capacity(n: usize) -> Self {
        System { row_start: Vec::with_capacity(n + 1), col: Vec::new(), val: Vec::new(), rhs: Vec::with_capacity(n) }
    }

    /// Clear the system for reuse.
    pub fn clear(&mut self) {
        self.row_start.clear();
        self.col.clear();
        self.val.clear();
        self.rhs.clear();
    }

    /// Start a new row with constant part `b`.
    pub fn push_row(&mut self, b: f64) {
        self.row_start.push(self.col.len());
        self.rhs.push(b);
    }

    /// Add `p · x_j` to the current row (`j` an unknown, so below `u32::MAX`: unknowns are
    /// states or positions of a component of an MDP, whose states are `u32`).
    pub fn push_entry(&mut self, j: usize, p: f64) {
        debug_assert!(u32::try_from(j).is_ok());
        self.col.push(j as u32);
        self.val.push(p);
    }

    /// Close the last row.
    pub fn finish(&mut self) {
        self.row_start.push(self.col.len());
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.rhs.len()
    }

    /// Whether there are no unknowns.
    pub fn is_empty(&self) -> bool {
        self.rhs.is_empty()
    }

    /// Check the layout: `row_start` has one entry per unknown plus one, from 0,
    /// non-decreasing, ending at the number of entries; one value per column entry; every
    /// column an unknown.
    pub fn validate(&self) -> Result<(), IndexError> {
        const S: &str = "linear system";
        invariant::offsets(S, "row_start", &self.row_start, self.len(), self.col.len())?;
        invariant::length(S, "val", self.val.len(), self.col.len())?;
        invariant::indices(S, "col", &self.col, self.len())
    }

    #[expect(clippy::indexing_slicing, reason = "layout checked by System::validate at the start of solve; i < len")]
    fn row(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (self.row_start[i], self.row_start[i + 1]);
        self.col[a..b].iter().zip(&self.val[a..b]).map(|(&j, &v)| (j as usize, v))
    }
}

/// Solve `x = A x + b`. `None` when a component is too large for [`Limits`], a component
/// has no way out (the system is not transient) or a pivot vanishes.
///
/// A system with a broken layout ([`System::validate`], checked in debug builds) is a bug in
/// the caller, not a system to refuse: it panics on an out-of-range index.
#[expect(clippy::indexing_slicing, reason = "unknowns i < len (System::validate); components partition 0..len")]
pub fn solve(sys: &System, limits: &Limits) -> Option<Vec<f64>> {
    debug_assert_eq!(sys.validate(), Ok(()));
    let n = sys.len();
    let mut x = vec![0.0; n];
    let comps = sccs(sys);
    let mut local = vec![u32::MAX; n];
    for comp in comps {
        if let [i] = comp.as_slice() {
            let i = *i as usize;
            let (mut selfp, mut rest) = (0.0, sys.rhs[i]);
            for (j, p) in sys.row(i) {
                if j == i {
                    selfp += p;
                } else {
                    rest += p * x[j];
                }
            }
            if selfp >= 1.0 {
                return None;
            }
            x[i] = rest / (1.0 - selfp);
            continue;
        }
        solve_component(sys, &comp, &mut local, &mut x, limits)?;
    }
    Some(x)
}

/// Strongly connected components of the rows' dependency graph (row `i` depends on column
/// `j`), successors first, each sorted.
#[expect(clippy::indexing_slicing, reason = "layout checked by System::validate; v < len")]
fn sccs(sys: &System) -> Vec<Vec<u32>> {
    let next = |v: usize, cursor: &mut crate::scc::Cursor| {
        let at = sys.row_start[v] + cursor[0];
        (at < sys.row_start[v + 1]).then(|| {
            cursor[0] += 1;
            sys.col[at] as usize
        })
    };
    let mut out = SccScratch::new(sys.len()).tarjan(0..sys.len(), next);
    for comp in &mut out {
        comp.sort_unstable();
    }
    out
}

/// Reverse Cuthill–McKee order of a component (local indices `0..m`), from a pseudo-peripheral
/// start found by two breadth-first searches; ties broken by index, so it is deterministic.
#[expect(clippy::indexing_slicing, reason = "adj_start: m + 1 offsets into adj, entries < m (built by solve_component)")]
fn rcm(adj_start: &[usize], adj: &[u32], m: usize) -> Vec<u32> {
    let deg = |v: usize| adj_start[v + 1] - adj_start[v];
    let nbrs = |v: usize| &adj[adj_start[v]..adj_start[v + 1]];
    let mut order: Vec<u32> = Vec::with_capacity(m);
    let mut seen = vec![false; m];
    let mut level = vec![0u32; m];
    let bfs_far = |start: usize, seen: &mut Vec<bool>, level: &mut Vec<u32>| -> usize {
        seen.iter_mut().for_each(|s| *s = false);
        let mut queue = vec![start];
        seen[start] = true;
        let mut head = 0;
        while let Some(&v) = queue.get(head) {
            head += 1;
            let lv = level[v];
            for &w in nbrs(v) {
                let w = w as usize;
                if !seen[w] {
                    seen[w] = true;
                    level[w] = lv + 1;
                    queue.push(w);
                }
            }
        }
        // The queue holds `start`, so the maximum and the minimum exist (the fallbacks are
        // never taken).
        let maxl = queue.iter().map(|&v| level[v]).max().unwrap_or(0);
        queue.into_iter().filter(|&v| level[v] == maxl).min_by_key(|&v| (deg(v), v)).unwrap_or(start)
    };
    // A component has at least two unknowns, so the minimum exists.
    let mut start = (0..m).min_by_key(|&v| (deg(v), v)).unwrap_or(0);
    level[start] = 0;
    start = bfs_far(start, &mut seen, &mut level);
    level[start] = 0;
    start = bfs_far(start, &mut seen, &mut level);
    seen.iter_mut().for_each(|s| *s = false);
    let mut scratch: Vec<u32> = Vec::new();
    for root in std::iter::once(start).chain(0..m) {
        if seen[root] {
            continue;
        }
        seen[root] = true;
        let mut head = order.len();
        // Local indices `< m` fit `u32` (they index `u32` unknowns).
        order.push(root as u32);
        while let Some(&v) = order.get(head) {
            head += 1;
            scratch.clear();
            scratch.extend(nbrs(v as usize).iter().copied().filter(|&w| !seen[w as usize]));
            scratch.sort_unstable_by_key(|&w| (deg(w as usize), w));
            scratch.dedup();
            for &w in &scratch {
                seen[w as usize] = true;
                order.push(w);
            }
        }
    }
    order.reverse();
    order
}

/// Solve one strongly connected component of at least two unknowns by banded LU.
/// `local` maps unknowns to their index in the component (`u32::MAX` outside); it is all
/// `u32::MAX` again on return. `None` refuses the component (no exit, too wide a band, a
/// vanishing pivot or a non-finite value).
#[expect(
    clippy::indexing_slicing,
    reason = "unknowns < len (System::validate); local, newpos and order index 0..m; band offsets stay inside the m × width band"
)]
fn solve_component(sys: &System, comp: &[u32], local: &mut [u32], x: &mut [f64], limits: &Limits) -> Option<()> {
    let m = comp.len();
    for (k, &i) in comp.iter().enumerate() {
        // `k < m <= len`, and unknowns fit `u32`.
        local[i as usize] = k as u32;
    }
    // Symmetrised adjacency inside the component, for the ordering.
    let mut deg = vec![0usize; m + 1];
    let mut exits = false;
    for (k, &i) in comp.iter().enumerate() {
        let mut inside = 0.0;
        for (j, p) in sys.row(i as usize) {
            let lj = local[j];
            if lj != u32::MAX && lj as usize != k {
                deg[k + 1] += 1;
                deg[lj as usize + 1] += 1;
            }
            if lj != u32::MAX {
                inside += p;
            }
        }
        exits |= inside < 1.0 - 1e-12;
    }
    let reset = |local: &mut [u32]| {
        for &i in comp {
            local[i as usize] = u32::MAX;
        }
    };
    if !exits {
        reset(local);
        return None;
    }
    for k in 0..m {
        deg[k + 1] += deg[k];
    }
    let mut fill = deg.clone();
    let mut adj = vec![0u32; deg[m]];
    for (k, &i) in comp.iter().enumerate() {
        for (j, _) in sys.row(i as usize) {
            let lj = local[j];
            if lj != u32::MAX && lj as usize != k {
                adj[fill[k]] = lj;
                fill[k] += 1;
                adj[fill[lj as usize]] = k as u32;
                fill[lj as usize] += 1;
            }
        }
    }
    let order = rcm(&deg, &adj, m);
    drop(adj);
    let mut newpos = vec![0u32; m];
    for (p, &k) in order.iter().enumerate() {
        newpos[k as usize] = p as u32;
    }
    let pos_of = |j: usize, local: &[u32]| -> Option<usize> {
        let lj = local[j];
        (lj != u32::MAX).then(|| newpos[lj as usize] as usize)
    };
    let (mut bl, mut bu) = (0usize, 0usize);
    for &i in comp {
        // Every member of the component has a position.
        let pi = pos_of(i as usize, local)?;
        for (j, _) in sys.row(i as usize) {
            if let Some(pj) = pos_of(j, local) {
                bl = bl.max(pi.saturating_sub(pj));
                bu = bu.max(pj.saturating_sub(pi));
            }
        }
    }
    let width = bl + bu + 1;
    let work = (m as u64).saturating_mul(bl as u64).saturating_mul(bu.max(1) as u64);
    if m.saturating_mul(width) > limits.max_band_entries || work > limits.max_work {
        reset(local);
        return None;
    }
    // Band storage of I − A: row p holds columns p − bl ..= p + bu at offsets 0..width.
    let mut band = vec![0.0f64; m * width];
    let mut rhs = vec![0.0f64; m];
    for &i in comp {
        let pi = pos_of(i as usize, local)?;
        band[pi * width + bl] += 1.0;
        let mut b = sys.rhs[i as usize];
        for (j, p) in sys.row(i as usize) {
            match pos_of(j, local) {
                Some(pj) => band[pi * width + bl + pj - pi] -= p,
                None => b += p * x[j],
            }
        }
        rhs[pi] = b;
    }
    reset(local);
    // Elimination: for each pivot row k, rows k+1 ..= k+bl.
    for k in 0..m {
        let piv = band[k * width + bl];
        if piv.partial_cmp(&1e-300) != Some(std::cmp::Ordering::Greater) || !piv.is_finite() {
            return None;
        }
        let hi = (k + bu).min(m - 1);
        for i in (k + 1)..=(k + bl).min(m - 1) {
            // A[i][k] sits at offset bl + k − i.
            let off_ik = i * width + bl + k - i;
            let lik = band[off_ik] / piv;
            if lik == 0.0 {
                continue;
            }
            band[off_ik] = lik;
            let (top, bottom) = band.split_at_mut(i * width);
            let krow = &top[k * width + bl + 1..k * width + bl + 1 + (hi - k)];
            // A[i][j] for j in k+1..=hi sits at offset bl + j − i.
            let start = bl + k + 1 - i;
            let irow = &mut bottom[start..start + (hi - k)];
            for (a, &b) in irow.iter_mut().zip(krow) {
                *a -= lik * b;
            }
            let rk = rhs[k];
            rhs[i] -= lik * rk;
        }
    }
    // Back substitution.
    let mut y = vec![0.0f64; m];
    for k in (0..m).rev() {
        let mut s = rhs[k];
        let hi = (k + bu).min(m - 1);
        for j in (k + 1)..=hi {
            s -= band[k * width + bl + j - k] * y[j];
        }
        let v = s / band[k * width + bl];
        if !v.is_finite() {
            return None;
        }
        y[k] = v;
    }
    for (p, &k) in order.iter().enumerate() {
        x[comp[k as usize] as usize] = y[p];
    }
    Some(())
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn dense_reference(n: usize, rows: &[Vec<(usize, f64)>], b: &[f64]) -> Option<Vec<f64>> {
        let mut a = nalgebra::DMatrix::<f64>::identity(n, n);
        for (i, row) in rows.iter().enumerate() {
            for &(j, p) in row {
                a[(i, j)] -= p;
            }
        }
        a.lu().solve(&nalgebra::DVector::from_column_slice(b)).map(|v| v.iter().copied().collect())
    }

    proptest! {
        #[test]
        fn matches_dense_lu(n in 1usize..25, seed in proptest::collection::vec((0usize..25, 0usize..25, 0.05f64..1.0), 0..80), leak in proptest::collection::vec(0.01f64..0.5, 25)) {
            // Random transient rows: each row keeps a leak so I − A is nonsingular.
            let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
            for &(i, j, w) in &seed {
                rows[i % n].push((j % n, w));
            }
            let mut b = vec![0.0; n];
            for (i, row) in rows.iter_mut().enumerate() {
                let total: f64 = row.iter().map(|e| e.1).sum::<f64>();
                let keep = 1.0 - leak[i];
                if total > 0.0 {
                    for e in row.iter_mut() {
                        e.1 *= keep / total;
                    }
                }
                b[i] = leak[i] * 0.5;
            }
            let mut sys = System::with_capacity(n);
            for (i, row) in rows.iter().enumerate() {
                sys.push_row(b[i]);
                for &(j, p) in row {
                    sys.push_entry(j, p);
                }
            }
            sys.finish();
            let got = solve(&sys, &Limits::default()).unwrap();
            let want = dense_reference(n, &rows, &b).unwrap();
            for (g, w) in got.iter().zip(&want) {
                prop_assert!((g - w).abs() <= 1e-10 * w.abs().max(1.0), "{g} vs {w}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        #[test]
        fn grid_like_systems_match_dense_lu(w in 2usize..40, h in 2usize..8, seed in 0u64..1000) {
            // A lazy random walk on a w×h grid, leaking at a few cells, numbered in a scrambled order.
            let n = w * h;
            let mut rng = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let mut next = || { rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (rng >> 33) as usize };
            let mut perm: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() { let j = next() % (i + 1); perm.swap(i, j); }
            let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
            let mut b = vec![0.0; n];
            for y in 0..h {
                for x in 0..w {
                    let i = perm[y * w + x];
                    let leak = if next() % 7 == 0 { 0.3 } else { 0.0 };
                    let stay = (next() % 10) as f64 / 10.0 * (1.0 - leak);
                    let moves = [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)];
                    let inside: Vec<usize> = moves.iter().filter(|(a, c)| *a < w && *c < h).map(|(a, c)| perm[c * w + a]).collect();
                    let each = (1.0 - leak - stay) / inside.len() as f64;
                    rows[i].push((i, stay));
                    for j in inside { rows[i].push((j, each)); }
                    b[i] = leak * (next() % 3) as f64 / 2.0;
                }
            }
            if b.iter().all(|&v| v == 0.0) { b[0] = 0.1; }
            // Make sure something leaks.
            rows[perm[0]].iter_mut().for_each(|e| e.1 *= 0.5);
            let mut sys = System::with_capacity(n);
            for (i, row) in rows.iter().enumerate() {
                sys.push_row(b[i]);
                for &(j, p) in row { sys.push_entry(j, p); }
            }
            sys.finish();
            let want = dense_reference(n, &rows, &b);
            let got = solve(&sys, &Limits::default());
            if let (Some(got), Some(want)) = (got, want) {
                for (g, w) in got.iter().zip(&want) {
                    prop_assert!((g - w).abs() <= 1e-8 * w.abs().max(1.0), "{g} vs {w}");
                }
            }
        }
    }

    proptest! {
        #[test]
        fn sccs_match_reachability(n in 1usize..30, edges in proptest::collection::vec((0usize..30, 0usize..30), 0..90)) {
            let mut rows: Vec<Vec<usize>> = vec![Vec::new(); n];
            for &(i, j) in &edges { rows[i % n].push(j % n); }
            let mut sys = System::with_capacity(n);
            for row in &rows { sys.push_row(0.0); for &j in row { sys.push_entry(j, 0.1); } }
            sys.finish();
            let mut reach = vec![vec![false; n]; n];
            for i in 0..n {
                let mut stack = vec![i];
                reach[i][i] = true;
                while let Some(v) = stack.pop() { for &w in &rows[v] { if !reach[i][w] { reach[i][w] = true; stack.push(w); } } }
            }
            let comps = sccs(&sys);
            let mut seen = vec![usize::MAX; n];
            for (k, c) in comps.iter().enumerate() { for &v in c { prop_assert_eq!(seen[v as usize], usize::MAX); seen[v as usize] = k; } }
            for i in 0..n { for j in 0..n {
                prop_assert_eq!(seen[i] == seen[j], reach[i][j] && reach[j][i]);
                // Successors first: an edge i -> j never points to a later component.
                if reach[i][j] { prop_assert!(seen[j] <= seen[i]); }
            } }
        }
    }

    #[test]
    fn closed_class_is_refused() {
        let mut sys = System::with_capacity(2);
        sys.push_row(0.0);
        sys.push_entry(1, 1.0);
        sys.push_row(0.0);
        sys.push_entry(0, 1.0);
        sys.finish();
        assert!(solve(&sys, &Limits::default()).is_none());
    }

    #[test]
    fn chain_in_topological_order() {
        // x0 = 0.5 x1 + 0.5, x1 = 0.5 x0 + 0.25 x2, x2 = 0.5 (x2 depends on nothing).
        let mut sys = System::with_capacity(3);
        sys.push_row(0.5);
        sys.push_entry(1, 0.5);
        sys.push_row(0.0);
        sys.push_entry(0, 0.5);
        sys.push_entry(2, 0.25);
        sys.push_row(0.5);
        sys.finish();
        let x = solve(&sys, &Limits::default()).unwrap();
        // x2 = 0.5; x1 = 0.5 x0 + 0.125; x0 = 0.5 (0.5 x0 + 0.125) + 0.5 => 0.75 x0 = 0.5625.
        assert!((x[0] - 0.75).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12 && (x[2] - 0.5).abs() < 1e-12);
    }
}
