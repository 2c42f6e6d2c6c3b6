//! Low-rank RBF feature map by greedy pivoted Cholesky (Nyström with deterministically chosen
//! landmarks): `K ≈ L Lᵀ` with `L` of rank `m`, the pivots being the points whose kernel row is
//! worst explained so far. Deterministic (ties go to the lowest index) and exact on the chosen
//! landmarks; stops when the largest residual diagonal falls below `tol` or at `max_rank`.

/// `exp(−γ‖a − b‖²)`.
pub fn rbf(gamma: f64, a: &[f64], b: &[f64]) -> f64 {
    (-gamma * a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>()).exp()
}

/// The factor: landmark indices and the rows of `L` for every point.
#[derive(Debug, Clone)]
pub struct Factor {
    /// Indices (into the input points) of the landmarks, in pivot order.
    pub pivots: Vec<usize>,
    /// Row-major `n × m`: row `i` is the feature vector of point `i`.
    pub rows: Vec<f64>,
    /// Rank `m`.
    pub rank: usize,
    /// Largest residual diagonal when stopping (kernel approximation error on the diagonal).
    pub residual: f64,
}

/// Pivoted Cholesky of the RBF kernel matrix of `points`.
pub fn factor(points: &[Vec<f64>], gamma: f64, max_rank: usize, tol: f64) -> Factor {
    let n = points.len();
    let mut diag = vec![1.0f64; n];
    // Column-major while building: cols[j][i] = L[i][j].
    let mut cols: Vec<Vec<f64>> = Vec::new();
    let mut pivots = Vec::new();
    let mut residual = if n == 0 { 0.0 } else { 1.0 };
    while pivots.len() < max_rank.min(n) {
        let (p, dp) = diag.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |best, (i, v)| if v > best.1 { (i, v) } else { best });
        residual = dp;
        if dp <= tol {
            break;
        }
        let Some(xp) = points.get(p) else { break };
        let lp: Vec<f64> = cols.iter().map(|c| c.get(p).copied().unwrap_or(0.0)).collect();
        let inv = 1.0 / dp.sqrt();
        let mut col: Vec<f64> = points.iter().map(|x| rbf(gamma, x, xp)).collect();
        for (c, l) in cols.iter().zip(&lp) {
            for (v, ci) in col.iter_mut().zip(c) {
                *v -= ci * l;
            }
        }
        for (v, d) in col.iter_mut().zip(diag.iter_mut()) {
            *v *= inv;
            *d -= *v * *v;
        }
        // The pivot is now exactly explained.
        if let Some(d) = diag.get_mut(p) {
            *d = 0.0;
        }
        cols.push(col);
        pivots.push(p);
        residual = diag.iter().copied().fold(0.0, f64::max);
    }
    let m = cols.len();
    let mut rows = vec![0.0; n * m];
    for (j, c) in cols.iter().enumerate() {
        for (i, v) in c.iter().enumerate() {
            if let Some(r) = rows.get_mut(i * m + j) {
                *r = *v;
            }
        }
    }
    Factor { pivots, rows, rank: m, residual }
}

impl Factor {
    /// Kernel-expansion coefficients `β` with `Σ_j β_j k(landmark_j, x) = w · z(x)`:
    /// solves `L_ppᵀ β = w`, where `L_pp` is the (lower-triangular) landmark block of `L`.
    pub fn expansion(&self, w: &[f64]) -> Vec<f64> {
        let m = self.rank;
        let lpp = |j: usize, q: usize| -> f64 {
            let i = self.pivots.get(j).copied().unwrap_or(0);
            self.rows.get(i * m + q).copied().unwrap_or(0.0)
        };
        let mut beta = vec![0.0; m];
        for q in (0..m).rev() {
            let mut s = w.get(q).copied().unwrap_or(0.0);
            for j in q + 1..m {
                s -= lpp(j, q) * beta.get(j).copied().unwrap_or(0.0);
            }
            let diag = lpp(q, q);
            if let Some(b) = beta.get_mut(q) {
                *b = s / diag;
            }
        }
        beta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_rank_factor_reproduces_kernel_and_expansion() {
        let pts: Vec<Vec<f64>> = (0..12).map(|i| vec![(i as f64 * 0.7).sin(), (i as f64 * 0.3).cos()]).collect();
        let f = factor(&pts, 2.0, 100, 1e-12);
        let m = f.rank;
        for (i, a) in pts.iter().enumerate() {
            for (j, b) in pts.iter().enumerate() {
                let dot: f64 = (0..m).map(|q| f.rows[i * m + q] * f.rows[j * m + q]).sum();
                assert!((dot - rbf(2.0, a, b)).abs() < 1e-6, "{i},{j}");
            }
        }
        let w: Vec<f64> = (0..m).map(|q| (q as f64 * 0.9).sin()).collect();
        let beta = f.expansion(&w);
        for (i, x) in pts.iter().enumerate() {
            let lhs: f64 = (0..m).map(|q| w[q] * f.rows[i * m + q]).sum();
            let rhs: f64 = f.pivots.iter().zip(&beta).map(|(p, b)| b * rbf(2.0, &pts[*p], x)).sum();
            assert!((lhs - rhs).abs() < 1e-6, "{lhs} vs {rhs}");
        }
    }
}
