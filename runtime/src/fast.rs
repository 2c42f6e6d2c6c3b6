//! An f32 pre-filter for RBF safety queries that gives the f64 answer exactly.
//!
//! [`Fast::prefilter`] evaluates the expansion `S = Σ_j coef_j exp(−γ ‖z − c_j‖²)` in f32 on
//! standardised features (about twice the SIMD lanes of f64), together with a rigorous bound
//! `B` on `|S_f32 − S_f64|`, where `S_f64` is what [`crate::svm::Svm::decision`] computes. When
//! `S_f32 + bias` lies more than `B` (plus the rounding of the final f64 addition) below the
//! threshold the f64 answer is "safe"; more than that above, "unsafe"; otherwise the pre-filter
//! returns `None` and the caller evaluates in f64. So the answer never differs from the f64
//! one; it is only faster when queries are not within `B` of the threshold.
//!
//! # The bound
//!
//! Write `u = 2⁻²⁴` (the f32 unit roundoff), `D_k = z_k − c_k` for the exact standardised
//! difference, `C_k` for the largest `|c_jk|` over centres, `R_k = (|x_k| + |offset_k|)/scale_k`,
//! `N_k = |z_k| + C_k + 2⁻²⁶ R_k` and `M_k = |z_k| + C_k + R_k`.
//! * Exponent. Converting `z` (computed in f64) and `c` to f32, subtracting, squaring, scaling
//!   by γ and summing the `d` features loses at most `γ (d + 8) u Σ_k N_k²` against the exact
//!   exponent (each conversion and the subtraction `≤ 2.02 u N_k` on `D_k`, the square
//!   `≤ 5.1 u N_k²`, the `d`-term sum and γ's rounding `≤ (d + 2) 1.01 u` relative). The f64
//!   path subtracts raw-unit numbers (`x − (offset + scale · c)`), so it loses at most
//!   `γ (d + 16) 2⁻⁵² Σ_k M_k²`. So `|a_f32 − a_f64| ≤ E_a = γ ((d + 10) u Σ N_k² +
//!   (d + 16) 2⁻⁵² Σ M_k²)`. The pre-filter is used only while `E_a ≤ 2⁻⁸`.
//! * Exponential. [`exp32`] has relative error at most `R32 = 16 u` on `[−80, 0]` (range
//!   reduction with a Cody–Waite split of ln 2, degree-7 Taylor polynomial: truncation
//!   `< 0.1 u`, rounding `≤ 5 u`; tested against `f64::exp`); the f64 path's exponential has
//!   relative error below `10⁻¹⁴`. Hence for an unclamped term
//!   `|e_f32 − e_f64| ≤ e_f32 ρ`, `ρ = (e^{E_a} − 1 + R32 + 10⁻¹⁴ e^{E_a}) / (1 − R32)`.
//!   Exponents below −80 are clamped (`e_f32 = e⁻⁸⁰`, `e_f64 ≤ e^{−80 + E_a}`), which costs at
//!   most `2.02 e⁻⁷⁹ |coef_j|` per clamped term.
//! * Sums. With `T` = the f32 sum of `|coef_j| e_f32_j` (so the exact one is at most
//!   `T / (1 − (n + 2) 1.02 u)` for `n` centres), the f32 sum of `coef_j e_f32_j` (coefficient
//!   rounded, product, `n`-term sum) is within `(n + 3) 1.02 u T̂` of the exact, and the f64
//!   sum within `(n + 2) 2⁻⁵² (1 + ρ) T̂`.
//!
//! Together `B = 2 [T̂ (ρ + (n + 3) 1.02 u + (n + 2) 2⁻⁵² (1 + ρ)) + 2.02 e⁻⁷⁹ Σ|coef|]`; the
//! factor 2 is slack for the rounding of computing `B` itself. A property test compares the
//! pre-filter with the f64 answer on random models and on queries placed at the threshold.

/// Centres per stack chunk.
const CHUNK: usize = 64;

/// The centres are padded with zero coefficients to a multiple of this.
const LANES: usize = 8;

/// f32 unit roundoff, 2⁻²⁴.
const U: f64 = 5.960_464_477_539_063e-8;

/// Weight of `R_k` in the f32 part of the exponent bound (2⁻²⁶): the f64 computation of `z`
/// from raw units errs by about `2⁻⁵² R_k`, which `2.02 u · 2⁻²⁶ R_k` covers.
const R_F32: f64 = 1.490_116_119_384_765_6e-8;

/// Relative error bound of [`exp32`] on `[−80, 0]`.
pub const R32: f64 = 16.0 * U;

/// Exponents are clamped below at this value in f32 (e⁻⁸⁰ ≈ 1.8 · 10⁻³⁵ is a normal f32).
const A_MIN: f32 = -80.0;

/// e⁻⁷⁹, the largest value a clamped term can have on either path (up to `e^{E_a}`).
const E_M79: f64 = 4.906_094_730_649_281e-35;

/// The pre-filter's data: standardised centres in f32, dimension-major.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fast {
    /// `cols[k][j]`: feature `k` of centre `j`, standardised, in f32.
    cols: Vec<Vec<f32>>,
    /// Coefficients in f32.
    coef: Vec<f32>,
    /// Their absolute values.
    abs_coef: Vec<f32>,
    /// γ in f32.
    gamma32: f32,
    /// γ in f64 (for the bound).
    gamma: f64,
    /// Per-feature offset, scale and largest |c_jk|.
    offset: Vec<f64>,
    scale: Vec<f64>,
    c_max: Vec<f64>,
    /// Σ |coef_j| (f64).
    abs_sum: f64,
    bias: f64,
    threshold: f64,
}

impl Fast {
    /// Pre-filter data for an RBF expansion with standardised `centres`, or `None` when the
    /// numbers do not fit f32 comfortably (then every query is answered in f64).
    pub(crate) fn new(
        centres: &[Vec<f64>],
        coef: &[f64],
        gamma: f64,
        offset: &[f64],
        scale: &[f64],
        bias: f64,
        threshold: f64,
    ) -> Option<Fast> {
        let d = offset.len();
        let n = coef.len();
        let fits = |v: f64| v.is_finite() && v.abs() < 1e30;
        if n == 0 || n > 1 << 20 || !fits(gamma) || !centres.iter().flatten().chain(coef).all(|v| fits(*v)) {
            return None;
        }
        #[expect(clippy::cast_possible_truncation, reason = "values below 1e30 (checked): f32 rounding is intended")]
        let to32 = |v: f64| v as f32;
        let padded = n.div_ceil(LANES) * LANES;
        let pad = |mut v: Vec<f32>| {
            v.resize(padded, 0.0);
            v
        };
        let cols: Vec<Vec<f32>> = (0..d).map(|k| pad(centres.iter().map(|c| to32(c.get(k).copied().unwrap_or(0.0))).collect())).collect();
        let c_max = (0..d).map(|k| centres.iter().map(|c| c.get(k).copied().unwrap_or(0.0).abs()).fold(0.0, f64::max)).collect();
        let coef32: Vec<f32> = pad(coef.iter().map(|v| to32(*v)).collect());
        Some(Fast {
            abs_coef: coef32.iter().map(|c| c.abs()).collect(),
            cols,
            coef: coef32,
            gamma32: to32(gamma),
            gamma,
            offset: offset.to_vec(),
            scale: scale.to_vec(),
            c_max,
            abs_sum: coef.iter().map(|c| c.abs()).sum(),
            bias,
            threshold,
        })
    }

    /// `Some(safe)` when the f32 evaluation decides `decision(x) < threshold` with certainty,
    /// `None` when the query lies within the error bound of the threshold (or the bound is too
    /// loose for this query). `x` must have the model's length and be finite (checked by the
    /// caller).
    pub(crate) fn prefilter(&self, x: &[f64]) -> Option<bool> {
        let d = self.offset.len();
        let mut z = [0.0f32; 16];
        if d > z.len() {
            return None;
        }
        let (mut n2, mut m2) = (0.0f64, 0.0f64);
        for (k, zk) in z.iter_mut().take(d).enumerate() {
            let (xk, o, s, c) = (*x.get(k)?, *self.offset.get(k)?, *self.scale.get(k)?, *self.c_max.get(k)?);
            let zf = (xk - o) / s;
            let r = (xk.abs() + o.abs()) / s;
            let nk = zf.abs() + c + R_F32 * r;
            let mk = zf.abs() + c + r;
            n2 += nk * nk;
            m2 += mk * mk;
            #[expect(clippy::cast_possible_truncation, reason = "f32 rounding is intended; its error is in the bound")]
            let z32 = zf as f32;
            *zk = z32;
        }
        let ea = self.gamma * ((d as f64 + 10.0) * U * n2 + (d as f64 + 16.0) * f64::EPSILON * m2);
        if ea.is_nan() || ea > 1.0 / 256.0 || !z.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (s32, t32) = self.sums(z.get(..d)?);
        let n = self.coef.len() as f64;
        let t_hat = f64::from(t32) / (1.0 - (n + 2.0) * 1.02 * U);
        // e^x − 1 ≤ x + x² for 0 ≤ x ≤ 1.
        let g = ea * (1.0 + ea);
        let rho = (g + R32 + 1e-14 * (1.0 + g)) / (1.0 - R32);
        let b = 2.0 * (t_hat * (rho + (n + 3.0) * 1.02 * U + (n + 2.0) * f64::EPSILON * (1.0 + rho)) + 2.02 * E_M79 * self.abs_sum);
        let v = f64::from(s32) + self.bias;
        // The f64 path rounds `S + bias` once more; 4 ulp-sized margins cover it and the
        // rounding of `v ± b` here.
        let margin = 4.0 * f64::EPSILON * (f64::from(s32).abs() + b + self.bias.abs() + self.threshold.abs());
        if !(b.is_finite() && v.is_finite()) {
            return None;
        }
        if v + b + margin < self.threshold {
            Some(true)
        } else if v - b - margin >= self.threshold {
            Some(false)
        } else {
            None
        }
    }

    /// `(Σ coef_j e_j, Σ |coef_j| e_j)` in f32 with `e_j = exp32(−γ ‖z − c_j‖²)`. Chunks of
    /// [`CHUNK`] centres; each position of a chunk has its own accumulator (elementwise, so the
    /// loops vectorise), summed at the end. Padding centres have coefficient 0 and add exact
    /// zeros.
    fn sums(&self, z: &[f32]) -> (f32, f32) {
        let mut s = [0.0f32; CHUNK];
        let mut t = [0.0f32; CHUNK];
        let mut acc = [0.0f32; CHUNK];
        let g = self.gamma32;
        let mut start = 0;
        for (cchunk, achunk) in self.coef.chunks(CHUNK).zip(self.abs_coef.chunks(CHUNK)) {
            let len = cchunk.len();
            let acc = acc.get_mut(..len).unwrap_or_default();
            acc.fill(0.0);
            for (col, zk) in self.cols.iter().zip(z) {
                let col = col.get(start..start + len).unwrap_or_default();
                for (a, c) in acc.iter_mut().zip(col) {
                    let dd = zk - c;
                    *a += dd * dd;
                }
            }
            for ((((a, c), ac), sl), tl) in acc.iter().zip(cchunk).zip(achunk).zip(s.iter_mut()).zip(t.iter_mut()) {
                let e = exp32(-g * a);
                *sl += c * e;
                *tl += ac * e;
            }
            start += len;
        }
        (fold(&s), fold(&t))
    }
}

/// The sum of the [`CHUNK`] accumulators: first [`LANES`]-wide partial sums (elementwise,
/// vectorised), then those.
fn fold(v: &[f32; CHUNK]) -> f32 {
    let mut lanes = [0.0f32; LANES];
    for group in v.chunks_exact(LANES) {
        for (l, x) in lanes.iter_mut().zip(group) {
            *l += x;
        }
    }
    lanes.iter().sum()
}

/// `exp(a)` in f32 for `a ≤ 0`, clamped below at −80: `a = k ln2 + r` (Cody–Waite split of ln 2,
/// so `k · LN2_HI` is exact), `|r| ≤ ln2/2`, degree-7 Taylor polynomial for `exp(r)`, `2^k` from
/// the exponent bits. Relative error at most [`R32`] (tested against `f64::exp`). Branch-free.
#[inline(always)]
pub(crate) fn exp32(a: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = f32::from_bits(0x3f31_7200); // 0.693145751953125: 15 significant bits
    const LN2_LO: f32 = f32::from_bits(0x35bf_be8e); // 1.4286068e-6 = ln 2 − LN2_HI, rounded
    const SHIFTER: f32 = 12_582_912.0; // 1.5 · 2^23: adding it rounds to an integer
    let a = a.clamp(A_MIN, 0.0);
    let shifted = a * LOG2E + SHIFTER;
    let k = shifted - SHIFTER;
    let r = (a - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0 / 5_040.0;
    for c in [1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
        p = p * r + c;
    }
    // The low mantissa bits of `shifted` hold k (two's complement); k ∈ [−116, 0].
    let ki = (shifted.to_bits() as i32).wrapping_sub(SHIFTER.to_bits() as i32);
    let scale = f32::from_bits((ki.wrapping_add(127) as u32) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp32_is_within_its_bound() {
        let mut worst = 0.0f64;
        let n = 400_000;
        for i in 0..=n {
            let a = -80.0 * f64::from(i) / f64::from(n);
            #[expect(clippy::cast_possible_truncation, reason = "test input")]
            let a32 = a as f32;
            let want = f64::from(a32).exp();
            let got = f64::from(exp32(a32));
            worst = worst.max((got - want).abs() / want);
        }
        for a32 in [0.0f32, -0.0, -1e-30, -0.346_573_6, -0.346_573_64, -79.999, -80.0] {
            let want = f64::from(a32).exp();
            worst = worst.max((f64::from(exp32(a32)) - want).abs() / want);
        }
        assert!(worst <= R32 / 2.0, "exp32 relative error {worst:e} > R32/2 = {:e}", R32 / 2.0);
        assert_eq!(f64::from(exp32(-200.0)), f64::from(exp32(A_MIN)));
        assert!(f64::from(exp32(A_MIN)) <= E_M79);
    }
}
