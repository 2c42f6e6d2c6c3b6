//! Primal finite Newton method (Keerthi & DeCoste, JMLR 2005) for the cost-sensitive
//! **L2-loss** linear SVM on the lifted (Nyström) features, with an unregularised bias:
//!
//! `min_{w,b} ½‖w‖² + Σ_i C_i · max(0, 1 − y_i (w·z_i + b))²`
//!
//! The objective is convex, piecewise quadratic and C¹, so Newton steps on the current active
//! set (points with `y_i f_i < 1`) plus an exact line search reach the exact optimum in a
//! handful of iterations (the active set stops changing). Each iteration costs
//! `O(n_active · m²)` for the Hessian and `O(m³)` for its Cholesky factor (nalgebra) — cheap for the
//! ranks (≤ a few hundred) that a smooth low-dimensional boundary needs. No randomness: the
//! result depends only on the data.

use nalgebra::{Cholesky, DMatrix, DVector};

/// Solver output.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Weights on `z` (length `m`).
    pub w: Vec<f64>,
    /// Bias.
    pub b: f64,
    /// Points with `y_i f_i < 1` at the optimum (the support vectors of the L2-loss SVM).
    pub n_support: usize,
    /// Newton iterations run.
    pub iterations: usize,
    /// Final gradient norm relative to the initial one.
    pub gap: f64,
    /// Approximate leave-one-out decision value of every point: for active points the exact
    /// weighted-ridge formula on the final active set, `y_i − (y_i − f_i) / (1 − h_ii)` with
    /// leverage `h_ii = 2C_i x̃_iᵀ H⁻¹ x̃_i`; inactive points do not move the optimum, so their
    /// LOO value is `f_i`.
    pub loo: Vec<f64>,
}

/// Solve on row-major features `rows` (`n × m`), labels `y` (±1), costs `c`.
pub fn solve(rows: &[f64], m: usize, y: &[f64], c: &[f64], tol: f64, max_iter: usize) -> Solution {
    let n = y.len();
    let p = m + 1; // weights then bias
    let x = |i: usize| rows.get(i * m..i * m + m).unwrap_or_default();
    let mut v = vec![0.0; p];
    let mut out = vec![0.0; n];
    let mut iterations = 0;
    let mut g0 = 0.0;
    let mut gap = f64::INFINITY;
    let mut prev_active: Vec<bool> = Vec::new();
    while iterations < max_iter {
        // Outputs and active set.
        let (wz, wb) = v.split_at(m);
        let b = wb.first().copied().unwrap_or(0.0);
        for (i, o) in out.iter_mut().enumerate() {
            *o = dot(wz, x(i)) + b;
        }
        let active: Vec<bool> = out.iter().zip(y).map(|(o, yi)| yi * o < 1.0).collect();
        // Gradient: R v − 2 Σ_active C_i (y_i − o_i) x̃_i.
        let mut grad: Vec<f64> = v.iter().take(m).copied().chain(std::iter::once(0.0)).collect();
        for i in (0..n).filter(|&i| active.get(i) == Some(&true)) {
            let (Some(yi), Some(ci), Some(oi)) = (y.get(i), c.get(i), out.get(i)) else { continue };
            let r = 2.0 * ci * (yi - oi);
            axpy(&mut grad, -r, x(i));
            if let Some(gb) = grad.get_mut(m) {
                *gb -= r;
            }
        }
        let gnorm = dot(&grad, &grad).sqrt();
        if iterations == 0 {
            g0 = gnorm.max(f64::MIN_POSITIVE);
        }
        gap = gnorm / g0;
        if gap <= tol || (active == prev_active && gap <= tol.sqrt()) {
            break;
        }
        iterations += 1;
        let Some(d) = factor(&hessian(rows, m, c, &active), p).and_then(|l| cholesky_solve(&l, &grad)) else { break };
        let d: Vec<f64> = d.iter().map(|g| -g).collect();
        // Exact line search on φ(t) = objective(v + t d).
        let delta: Vec<f64> = (0..n).map(|i| dot(d.get(..m).unwrap_or_default(), x(i)) + d.get(m).copied().unwrap_or(0.0)).collect();
        let t = line_search(&v, &d, m, &out, &delta, y, c);
        axpy(&mut v, t, &d);
        prev_active = active;
    }
    let (wz, wb) = v.split_at(m);
    let b = wb.first().copied().unwrap_or(0.0);
    for (i, o) in out.iter_mut().enumerate() {
        *o = dot(wz, x(i)) + b;
    }
    let active: Vec<bool> = out.iter().zip(y).map(|(o, yi)| yi * o < 1.0).collect();
    let n_support = active.iter().filter(|a| **a).count();
    let loo = leave_one_out(rows, m, y, c, &out, &active);
    v.truncate(m);
    Solution { w: v, b, n_support, iterations, gap, loo }
}

/// `R + 2 Σ_active C_i x̃_i x̃_iᵀ`, lower triangle of a row-major `(m+1)²`.
fn hessian(rows: &[f64], m: usize, c: &[f64], active: &[bool]) -> Vec<f64> {
    let p = m + 1;
    let mut h = vec![0.0; p * p];
    for k in 0..m {
        if let Some(e) = h.get_mut(k * p + k) {
            *e = 1.0;
        }
    }
    if let Some(e) = h.get_mut(m * p + m) {
        *e = 1e-10; // keeps H definite if nothing is active
    }
    let mut xt = vec![1.0; p];
    for (i, _) in active.iter().enumerate().filter(|(_, a)| **a) {
        let ci = 2.0 * c.get(i).copied().unwrap_or(0.0);
        xt.get_mut(..m).unwrap_or_default().copy_from_slice(rows.get(i * m..i * m + m).unwrap_or_default());
        for (r, xr) in xt.iter().enumerate() {
            let s = ci * xr;
            let row = h.get_mut(r * p..r * p + r + 1).unwrap_or_default();
            axpy(row, s, xt.get(..r + 1).unwrap_or_default());
        }
    }
    h
}

fn leave_one_out(rows: &[f64], m: usize, y: &[f64], c: &[f64], out: &[f64], active: &[bool]) -> Vec<f64> {
    let p = m + 1;
    let factor = factor(&hessian(rows, m, c, active), p);
    let mut u = DVector::zeros(p);
    out.iter()
        .enumerate()
        .map(|(i, &f)| {
            let (Some(&yi), Some(&ci), Some(&a), Some(l)) = (y.get(i), c.get(i), active.get(i), factor.as_ref()) else { return f };
            if !a {
                return f;
            }
            // u = L⁻¹ x̃_i, h_ii = 2 C_i ‖u‖².
            for (k, slot) in u.iter_mut().enumerate() {
                *slot = if k < m { rows.get(i * m + k).copied().unwrap_or(0.0) } else { 1.0 };
            }
            if !l.solve_lower_triangular_mut(&mut u) {
                return f;
            }
            let leverage = 2.0 * ci * dot(u.as_slice(), u.as_slice());
            // leverage < 1 in exact arithmetic (H ⪰ I + 2C_i x̃_i x̃_iᵀ); guard rounding.
            yi - (yi - f) / (1.0 - leverage).max(1e-9)
        })
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Minimise the convex piecewise quadratic `φ(t)` along `d` by safeguarded Newton on `φ'`.
fn line_search(v: &[f64], d: &[f64], m: usize, out: &[f64], delta: &[f64], y: &[f64], c: &[f64]) -> f64 {
    let vd = dot(v.get(..m).unwrap_or_default(), d.get(..m).unwrap_or_default());
    let dd = dot(d.get(..m).unwrap_or_default(), d.get(..m).unwrap_or_default());
    let deriv = |t: f64| -> (f64, f64) {
        let (mut g, mut h) = (vd + t * dd, dd);
        for (((o, dl), yi), ci) in out.iter().zip(delta).zip(y).zip(c) {
            let f = o + t * dl;
            if yi * f < 1.0 {
                g -= 2.0 * ci * (yi - f) * dl;
                h += 2.0 * ci * dl * dl;
            }
        }
        (g, h)
    };
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    let mut t = 1.0;
    for _ in 0..60 {
        let (g, h) = deriv(t);
        if g.abs() <= 1e-12 * (1.0 + vd.abs()) {
            return t;
        }
        if g > 0.0 {
            hi = t;
        } else {
            lo = t;
        }
        let newton = if h > 0.0 { t - g / h } else { f64::NAN };
        t = if newton.is_finite() && newton > lo && newton < hi {
            newton
        } else if hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            2.0 * t
        };
    }
    t
}

/// The Cholesky factor `L` (in the lower triangle; the upper one is left over) of the
/// symmetric positive definite `H`, given by the lower triangle of a row-major `p × p`. `None`
/// if `H` is not numerically definite.
fn factor(h: &[f64], p: usize) -> Option<DMatrix<f64>> {
    Cholesky::new(DMatrix::from_row_slice(p, p, h)).map(Cholesky::unpack_dirty)
}

/// Solve `H x = g` from the Cholesky factor `l` of `H`: `L y = g` by nalgebra, then `Lᵀ x = y`
/// by back substitution summing in ascending order. (nalgebra's transposed solve sums with an
/// unrolled dot product, which changes the last bits of the learned models; this order keeps
/// them identical to the hand-written solver it replaced.)
fn cholesky_solve(l: &DMatrix<f64>, g: &[f64]) -> Option<Vec<f64>> {
    let mut y = DVector::from_column_slice(g);
    if !l.solve_lower_triangular_mut(&mut y) {
        return None;
    }
    let p = y.len();
    let mut x: Vec<f64> = y.iter().copied().collect();
    for i in (0..p).rev() {
        let mut s = *x.get(i)?;
        for k in i + 1..p {
            s -= l.get((k, i))? * x.get(k)?;
        }
        *x.get_mut(i)? = s / l.get((i, i))?;
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn objective(rows: &[f64], m: usize, y: &[f64], c: &[f64], w: &[f64], b: f64) -> f64 {
        let mut f = 0.5 * dot(w, w);
        for ((z, yi), ci) in rows.chunks(m).zip(y).zip(c) {
            f += ci * (1.0 - yi * (dot(w, z) + b)).max(0.0).powi(2);
        }
        f
    }

    #[test]
    fn separates_a_separable_1d_problem() {
        let xs = [-2.0, -1.5, -1.0, 1.0, 1.5, 2.0];
        let y = [-1.0, -1.0, -1.0, 1.0, 1.0, 1.0];
        let s = solve(&xs, 1, &y, &[100.0; 6], 1e-10, 100);
        for (x, yi) in xs.iter().zip(y) {
            assert!((s.w[0] * x + s.b) * yi >= 1.0 - 1e-2, "{s:?}");
        }
    }

    #[test]
    fn is_a_minimum_against_perturbations() {
        // Non-separable 2-D data: the solution must beat every nearby point (independent check
        // of optimality by brute-force probing).
        let mut rows = Vec::new();
        let mut y = Vec::new();
        for i in 0..40 {
            let a = (i as f64 * 0.77).sin();
            let b = (i as f64 * 1.31).cos();
            rows.extend_from_slice(&[a, b]);
            y.push(if a + 0.3 * b + 0.2 * (i as f64 * 2.1).sin() > 0.0 { 1.0 } else { -1.0 });
        }
        let c: Vec<f64> = y.iter().map(|v| if *v > 0.0 { 5.0 } else { 1.0 }).collect();
        let s = solve(&rows, 2, &y, &c, 1e-12, 100);
        let f0 = objective(&rows, 2, &y, &c, &s.w, s.b);
        for k in 0..3 {
            for h in [-1e-3, 1e-3] {
                let mut w = s.w.clone();
                let mut b = s.b;
                if k < 2 {
                    w[k] += h;
                } else {
                    b += h;
                }
                assert!(objective(&rows, 2, &y, &c, &w, b) >= f0 - 1e-9);
            }
        }
    }

    /// The hand-written solver the nalgebra one replaced (row-oriented Cholesky, forward and
    /// back substitution): the reference for bit-identity.
    fn reference_solve(h: &mut [f64], p: usize, g: &[f64]) -> Option<Vec<f64>> {
        for j in 0..p {
            let mut s = *h.get(j * p + j)?;
            for k in 0..j {
                let l = *h.get(j * p + k)?;
                s -= l * l;
            }
            if s.is_nan() || s <= 0.0 {
                return None;
            }
            let ljj = s.sqrt();
            *h.get_mut(j * p + j)? = ljj;
            for i in j + 1..p {
                let mut s = *h.get(i * p + j)?;
                for k in 0..j {
                    s -= h.get(i * p + k)? * h.get(j * p + k)?;
                }
                *h.get_mut(i * p + j)? = s / ljj;
            }
        }
        let mut x = g.to_vec();
        for i in 0..p {
            let mut s = *x.get(i)?;
            for k in 0..i {
                s -= h.get(i * p + k)? * x.get(k)?;
            }
            *x.get_mut(i)? = s / h.get(i * p + i)?;
        }
        for i in (0..p).rev() {
            let mut s = *x.get(i)?;
            for k in i + 1..p {
                s -= h.get(k * p + i)? * x.get(k)?;
            }
            *x.get_mut(i)? = s / h.get(i * p + i)?;
        }
        Some(x)
    }

    #[test]
    fn nalgebra_solve_is_bit_identical_to_the_hand_written_one() {
        // Random SPD Hessians of the solver's own form, sizes 2 … 61: the learned models must
        // not change in their last bits.
        let mut state = 7u64;
        let mut next = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for trial in 0..120 {
            let p = 2 + trial % 60;
            let m = p - 1;
            let n = 3 * p;
            let rows: Vec<f64> = (0..n * m).map(|_| next()).collect();
            let c: Vec<f64> = (0..n).map(|_| 1.0 + 10.0 * next().abs()).collect();
            let active: Vec<bool> = (0..n).map(|_| next() > -0.2).collect();
            let g: Vec<f64> = (0..p).map(|_| next()).collect();
            let h = hessian(&rows, m, &c, &active);
            let mut reference = h.clone();
            let want = reference_solve(&mut reference, p, &g).unwrap();
            let l = factor(&h, p).unwrap();
            let got = cholesky_solve(&l, &g).unwrap();
            for (a, b) in want.iter().zip(&got) {
                assert_eq!(a.to_bits(), b.to_bits(), "p = {p}");
            }
            for i in 0..p {
                for j in 0..=i {
                    assert_eq!(reference[i * p + j].to_bits(), l[(i, j)].to_bits(), "factor ({i}, {j}), p = {p}");
                }
            }
        }
    }
}
