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

    /// Add `p · x_j` to the current row.
    pub fn push_entry(&mut self, j: usize, p: f64) {
        self.col.push(u32::try_from(j).unwrap_or(u32::MAX));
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

    fn row(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let a = self.row_start.get(i).copied().unwrap_or(0);
        let b = self.row_start.get(i + 1).copied().unwrap_or(a);
        let cols = self.col.get(a..b).unwrap_or(&[]);
        let vals = self.val.get(a..b).unwrap_or(&[]);
        cols.iter().zip(vals).map(|(&j, &v)| (j as usize, v))
    }
}

/// Solve `x = A x + b`. `None` when a component is too large for [`Limits`], a component
/// has no way out (the system is not transient) or a pivot vanishes.
pub fn solve(sys: &System, limits: &Limits) -> Option<Vec<f64>> {
    let n = sys.len();
    let mut x = vec![0.0; n];
    let comps = sccs(sys);
    let mut local = vec![u32::MAX; n];
    for comp in comps {
        if let [i] = comp.as_slice() {
            let i = *i as usize;
            let (mut selfp, mut rest) = (0.0, sys.rhs.get(i).copied().unwrap_or(0.0));
            for (j, p) in sys.row(i) {
                if j == i {
                    selfp += p;
                } else {
                    rest += p * x.get(j).copied().unwrap_or(0.0);
                }
            }
            if selfp >= 1.0 {
                return None;
            }
            if let Some(e) = x.get_mut(i) {
                *e = rest / (1.0 - selfp);
            }
            continue;
        }
        solve_component(sys, &comp, &mut local, &mut x, limits)?;
    }
    Some(x)
}

/// Tarjan's algorithm over the rows' dependency graph (row `i` depends on column `j`),
/// iterative; components come successors first.
fn sccs(sys: &System) -> Vec<Vec<u32>> {
    const UNSEEN: u32 = u32::MAX;
    let n = sys.len();
    let mut index = vec![UNSEEN; n];
    let mut low = vec![0u32; n];
    let mut on_stack = vec![false; n];
    let mut stack: Vec<u32> = Vec::new();
    let mut out = Vec::new();
    let mut counter = 0u32;
    let mut frames: Vec<(usize, usize)> = Vec::new();
    for root in 0..n {
        if index.get(root).copied() != Some(UNSEEN) {
            continue;
        }
        frames.push((root, sys.row_start.get(root).copied().unwrap_or(0)));
        while let Some(frame) = frames.last_mut() {
            let v = frame.0;
            if index.get(v).copied() == Some(UNSEEN) {
                if let (Some(i), Some(l), Some(o)) = (index.get_mut(v), low.get_mut(v), on_stack.get_mut(v)) {
                    *i = counter;
                    *l = counter;
                    *o = true;
                }
                counter += 1;
                stack.push(u32::try_from(v).unwrap_or(u32::MAX));
            }
            let end = sys.row_start.get(v + 1).copied().unwrap_or(0);
            let mut descend = None;
            while frame.1 < end {
                let w = sys.col.get(frame.1).copied().unwrap_or(0) as usize;
                frame.1 += 1;
                let iw = index.get(w).copied().unwrap_or(0);
                if iw == UNSEEN {
                    descend = Some(w);
                    break;
                } else if on_stack.get(w).copied().unwrap_or(false) {
                    if let Some(l) = low.get_mut(v) {
                        *l = (*l).min(iw);
                    }
                }
            }
            if let Some(w) = descend {
                frames.push((w, sys.row_start.get(w).copied().unwrap_or(0)));
                continue;
            }
            frames.pop();
            let lv = low.get(v).copied().unwrap_or(0);
            if let Some(&(p, _)) = frames.last() {
                if let Some(l) = low.get_mut(p) {
                    *l = (*l).min(lv);
                }
            }
            if lv == index.get(v).copied().unwrap_or(0) {
                let mut comp = Vec::new();
                while let Some(w) = stack.pop() {
                    if let Some(o) = on_stack.get_mut(w as usize) {
                        *o = false;
                    }
                    comp.push(w);
                    if w as usize == v {
                        break;
                    }
                }
                comp.sort_unstable();
                out.push(comp);
            }
        }
    }
    out
}

/// Reverse Cuthill–McKee order of a component (local indices `0..m`), from a pseudo-peripheral
/// start found by two breadth-first searches; ties broken by index, so it is deterministic.
fn rcm(adj_start: &[usize], adj: &[u32], m: usize) -> Vec<u32> {
    let deg = |v: usize| adj_start.get(v + 1).copied().unwrap_or(0) - adj_start.get(v).copied().unwrap_or(0);
    let nbrs = |v: usize| adj.get(adj_start.get(v).copied().unwrap_or(0)..adj_start.get(v + 1).copied().unwrap_or(0)).unwrap_or(&[]);
    let mut order: Vec<u32> = Vec::with_capacity(m);
    let mut seen = vec![false; m];
    let mut level = vec![0u32; m];
    let bfs_far = |start: usize, seen: &mut Vec<bool>, level: &mut Vec<u32>| -> usize {
        seen.iter_mut().for_each(|s| *s = false);
        let mut queue = vec![start];
        if let Some(s) = seen.get_mut(start) {
            *s = true;
        }
        let mut head = 0;
        while let Some(&v) = queue.get(head) {
            head += 1;
            let lv = level.get(v).copied().unwrap_or(0);
            for &w in nbrs(v) {
                let w = w as usize;
                if !seen.get(w).copied().unwrap_or(true) {
                    if let (Some(s), Some(l)) = (seen.get_mut(w), level.get_mut(w)) {
                        *s = true;
                        *l = lv + 1;
                    }
                    queue.push(w);
                }
            }
        }
        let maxl = queue.iter().map(|&v| level.get(v).copied().unwrap_or(0)).max().unwrap_or(0);
        queue.into_iter().filter(|&v| level.get(v).copied() == Some(maxl)).min_by_key(|&v| (deg(v), v)).unwrap_or(start)
    };
    let mut start = (0..m).min_by_key(|&v| (deg(v), v)).unwrap_or(0);
    if let Some(l) = level.get_mut(start) {
        *l = 0;
    }
    start = bfs_far(start, &mut seen, &mut level);
    if let Some(l) = level.get_mut(start) {
        *l = 0;
    }
    start = bfs_far(start, &mut seen, &mut level);
    seen.iter_mut().for_each(|s| *s = false);
    let mut scratch: Vec<u32> = Vec::new();
    for root in std::iter::once(start).chain(0..m) {
        if seen.get(root).copied().unwrap_or(true) {
            continue;
        }
        if let Some(s) = seen.get_mut(root) {
            *s = true;
        }
        let mut head = order.len();
        order.push(u32::try_from(root).unwrap_or(0));
        while let Some(&v) = order.get(head) {
            head += 1;
            scratch.clear();
            scratch.extend(nbrs(v as usize).iter().copied().filter(|&w| !seen.get(w as usize).copied().unwrap_or(true)));
            scratch.sort_unstable_by_key(|&w| (deg(w as usize), w));
            scratch.dedup();
            for &w in &scratch {
                if let Some(s) = seen.get_mut(w as usize) {
                    *s = true;
                }
                order.push(w);
            }
        }
    }
    order.reverse();
    order
}

/// Solve one strongly connected component of at least two unknowns by banded LU.
fn solve_component(sys: &System, comp: &[u32], local: &mut [u32], x: &mut [f64], limits: &Limits) -> Option<()> {
    let m = comp.len();
    for (k, &i) in comp.iter().enumerate() {
        *local.get_mut(i as usize)? = u32::try_from(k).ok()?;
    }
    // Symmetrised adjacency inside the component, for the ordering.
    let mut deg = vec![0usize; m + 1];
    let mut exits = false;
    for (k, &i) in comp.iter().enumerate() {
        let mut inside = 0.0;
        for (j, p) in sys.row(i as usize) {
            let lj = local.get(j).copied().unwrap_or(u32::MAX);
            if lj != u32::MAX && lj as usize != k {
                *deg.get_mut(k + 1)? += 1;
                *deg.get_mut(lj as usize + 1)? += 1;
            }
            if lj != u32::MAX {
                inside += p;
            }
        }
        exits |= inside < 1.0 - 1e-12;
    }
    if !exits {
        for &i in comp {
            *local.get_mut(i as usize)? = u32::MAX;
        }
        return None;
    }
    for k in 0..m {
        let prev = deg.get(k).copied()?;
        *deg.get_mut(k + 1)? += prev;
    }
    let mut fill = deg.clone();
    let mut adj = vec![0u32; deg.get(m).copied()?];
    for (k, &i) in comp.iter().enumerate() {
        for (j, _) in sys.row(i as usize) {
            let lj = local.get(j).copied().unwrap_or(u32::MAX);
            if lj != u32::MAX && lj as usize != k {
                let f = fill.get_mut(k)?;
                *adj.get_mut(*f)? = lj;
                *f += 1;
                let f = fill.get_mut(lj as usize)?;
                *adj.get_mut(*f)? = u32::try_from(k).ok()?;
                *f += 1;
            }
        }
    }
    let order = rcm(&deg, &adj, m);
    drop(adj);
    let mut newpos = vec![0u32; m];
    for (p, &k) in order.iter().enumerate() {
        *newpos.get_mut(k as usize)? = u32::try_from(p).ok()?;
    }
    let pos_of = |j: usize, local: &[u32]| -> Option<usize> {
        let lj = local.get(j).copied().filter(|&l| l != u32::MAX)?;
        newpos.get(lj as usize).map(|&p| p as usize)
    };
    let (mut bl, mut bu) = (0usize, 0usize);
    for &i in comp {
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
        for &i in comp {
            *local.get_mut(i as usize)? = u32::MAX;
        }
        return None;
    }
    // Band storage of I − A: row p holds columns p − bl ..= p + bu at offsets 0..width.
    let mut band = vec![0.0f64; m * width];
    let mut rhs = vec![0.0f64; m];
    for &i in comp {
        let pi = pos_of(i as usize, local)?;
        *band.get_mut(pi * width + bl)? += 1.0;
        let mut b = sys.rhs.get(i as usize).copied().unwrap_or(0.0);
        for (j, p) in sys.row(i as usize) {
            match pos_of(j, local) {
                Some(pj) => *band.get_mut(pi * width + bl + pj - pi)? -= p,
                None => b += p * x.get(j).copied().unwrap_or(0.0),
            }
        }
        *rhs.get_mut(pi)? = b;
    }
    for &i in comp {
        *local.get_mut(i as usize)? = u32::MAX;
    }
    // Elimination: for each pivot row k, rows k+1 ..= k+bl.
    for k in 0..m {
        let piv = band.get(k * width + bl).copied()?;
        if piv.partial_cmp(&1e-300) != Some(std::cmp::Ordering::Greater) || !piv.is_finite() {
            return None;
        }
        let hi = (k + bu).min(m - 1);
        for i in (k + 1)..=(k + bl).min(m - 1) {
            // A[i][k] sits at offset bl + k − i.
            let off_ik = i * width + bl + k - i;
            let lik = band.get(off_ik).copied()? / piv;
            if lik == 0.0 {
                continue;
            }
            *band.get_mut(off_ik)? = lik;
            let (top, bottom) = band.split_at_mut(i * width);
            let krow = top.get(k * width + bl + 1..k * width + bl + 1 + (hi - k))?;
            // A[i][j] for j in k+1..=hi sits at offset bl + j − i.
            let start = bl + k + 1 - i;
            let irow = bottom.get_mut(start..start + (hi - k))?;
            for (a, &b) in irow.iter_mut().zip(krow) {
                *a -= lik * b;
            }
            let rk = rhs.get(k).copied()?;
            *rhs.get_mut(i)? -= lik * rk;
        }
    }
    // Back substitution.
    let mut y = vec![0.0f64; m];
    for k in (0..m).rev() {
        let mut s = rhs.get(k).copied()?;
        let hi = (k + bu).min(m - 1);
        for j in (k + 1)..=hi {
            s -= band.get(k * width + bl + j - k).copied()? * y.get(j).copied()?;
        }
        let v = s / band.get(k * width + bl).copied()?;
        if !v.is_finite() {
            return None;
        }
        *y.get_mut(k)? = v;
    }
    for (p, &k) in order.iter().enumerate() {
        let i = comp.get(k as usize).copied()? as usize;
        *x.get_mut(i)? = y.get(p).copied()?;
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
