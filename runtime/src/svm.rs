//! The learned safety function as robots evaluate it: a kernel expansion
//! `f(x) = Σ_j coef_j · k(c_j, z(x)) + bias` over standardised features `z(x) = (x − offset) / scale`,
//! with a Neyman-Pearson threshold `t`: a state is **safe only if `f(x) < t`** (positive = unsafe).
//! Anything else — `f(x) ≥ t`, a non-finite input, a wrong number of features — is unsafe, so
//! "unknown" is never "safe".
//!
//! The file form ([`SvmFile`], JSON) carries a checksum over every number and name; loading
//! rejects a file whose checksum, shapes or values do not hold, so a hand-edited threshold is an
//! error, not a silently weaker classifier.
//!
//! Evaluation is allocation-free: centres are stored in raw feature units with the scaling and
//! γ folded into per-feature weights, processed in fixed-size stack chunks, and the exponential
//! is a branch-free polynomial that the compiler vectorises. The trainer calibrates its threshold
//! with this very function, so the threshold accounts for its (≤ 1e-14 relative) rounding.

use crate::fast::Fast;
use serde::{Deserialize, Serialize};

/// File-format version written by this crate.
pub const FORMAT_VERSION: u32 = 1;

/// Models with fewer centres answer [`Svm::is_safe_fast`] in f64 directly.
const FAST_MIN_CENTRES: usize = 32;

/// Centres processed per stack chunk during evaluation.
const CHUNK: usize = 32;

/// Kernel of the expansion, on standardised features.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Kernel {
    /// `k(a, b) = exp(−γ ‖a − b‖²)`.
    Rbf {
        /// Width parameter γ > 0.
        gamma: f64,
    },
    /// `k(a, b) = a · b`.
    Linear,
}

/// Per-feature standardisation `z = (x − offset) / scale`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    /// Subtracted from each raw feature.
    pub offset: Vec<f64>,
    /// Divides each centred feature (> 0).
    pub scale: Vec<f64>,
    /// Where the scaling came from: `"spec"` (variable ranges) or `"data"`.
    pub source: String,
}

/// How the threshold was chosen and what it guarantees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Unsafe points the SVM was fitted on.
    pub n_train_unsafe: usize,
    /// Safe points the SVM was fitted on.
    pub n_train_safe: usize,
    /// Unsafe points in the calibration split (not fitted on).
    pub n_calibration_unsafe: usize,
    /// Safe points in the calibration split.
    pub n_calibration_safe: usize,
    /// Lowest decision value of an unsafe training point.
    pub min_unsafe_train: f64,
    /// Lowest decision value of an unsafe calibration point (`None` without a calibration split).
    pub min_unsafe_calibration: Option<f64>,
    /// Distance between the lowest unsafe score and the threshold.
    pub margin: f64,
    /// One-sided 95 % upper bound on the false-negative rate from the calibration split:
    /// `1 − 0.05^(1/n)` with `n` unsafe calibration points, all above the threshold by
    /// construction (`None` without calibration points).
    pub fn_rate_bound_95: Option<f64>,
}

/// Why a model file or a query was rejected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SvmError {
    /// The model does not hold together (shapes, values, checksum, version).
    Invalid(String),
    /// A query had the wrong number of features.
    Dimension {
        /// Features the model expects.
        expected: usize,
        /// Features given.
        got: usize,
    },
    /// A query feature was NaN or infinite.
    NonFinite,
}

impl std::fmt::Display for SvmError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SvmError::Invalid(m) => write!(f, "invalid SVM model: {m}"),
            SvmError::Dimension { expected, got } => write!(f, "expected {expected} features, got {got}"),
            SvmError::NonFinite => write!(f, "a feature is NaN or infinite"),
        }
    }
}

impl std::error::Error for SvmError {}

/// The serialised form of [`Svm`]: what is written to and read from JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SvmFile {
    /// Always `"safespec-svm"`.
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub version: u32,
    /// Feature names, in query order.
    pub features: Vec<String>,
    /// Standardisation of the raw features.
    pub scaling: Scaling,
    /// Kernel on standardised features.
    pub kernel: Kernel,
    /// Kernel centres (support vectors or landmarks), standardised, one row each.
    pub centres: Vec<Vec<f64>>,
    /// One expansion coefficient per centre.
    pub coef: Vec<f64>,
    /// Bias of the expansion.
    pub bias: f64,
    /// Safe only if the decision value is below this.
    pub threshold: f64,
    /// Calibration figures.
    pub calibration: Calibration,
    /// Training facts worth keeping (solver, costs, seed, sizes); checksummed. No timing: the same
    /// data and seed give a byte-identical model file.
    pub training: Training,
    /// FNV-1a 64 checksum (hex) over all of the above.
    pub checksum: String,
}

/// Training facts recorded in the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Training {
    /// Solver description.
    pub solver: String,
    /// Cost of a misclassified unsafe point (C+).
    pub c_unsafe: f64,
    /// Cost of a misclassified safe point (C−).
    pub c_safe: f64,
    /// Seed of every random choice.
    pub seed: u64,
    /// Support vectors of the lifted problem (points with a non-zero dual variable).
    pub n_support: usize,
}

/// A loaded, validated safety classifier, ready for fast queries.
#[derive(Debug, Clone, PartialEq)]
pub struct Svm {
    file: SvmFile,
    eval: Eval,
}

/// Precomputed evaluation data.
#[derive(Debug, Clone, PartialEq)]
enum Eval {
    /// Centres in raw units, dimension-major (`dims[k][j]` = feature k of centre j), with
    /// per-feature weights γ / scale².
    Rbf { dims: Vec<Vec<f64>>, weight: Vec<f64>, coef: Vec<f64>, bias: f64, fast: Option<Box<Fast>> },
    /// `w · x + b` in raw units.
    Linear { w: Vec<f64>, b: f64 },
}

impl Svm {
    /// Build a model from its parts; computes the checksum and validates everything.
    pub fn from_parts(mut file: SvmFile) -> Result<Svm, SvmError> {
        file.format = "safespec-svm".into();
        file.version = FORMAT_VERSION;
        file.checksum = checksum(&file);
        Svm::from_file(file)
    }

    /// Validate a deserialised file (checksum included) and precompute evaluation data.
    pub fn from_file(file: SvmFile) -> Result<Svm, SvmError> {
        validate(&file)?;
        let eval = precompute(&file);
        Ok(Svm { file, eval })
    }

    /// Parse and validate JSON.
    pub fn from_json(text: &str) -> Result<Svm, SvmError> {
        let file: SvmFile = serde_json::from_str(text).map_err(|e| SvmError::Invalid(format!("not a model file: {e}")))?;
        Svm::from_file(file)
    }

    /// Pretty JSON with a trailing newline (deterministic).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(&self.file).unwrap_or_default();
        s.push('\n');
        s
    }

    /// The file form.
    pub fn file(&self) -> &SvmFile {
        &self.file
    }

    /// Number of features a query must have.
    pub fn dim(&self) -> usize {
        self.file.features.len()
    }

    /// The Neyman-Pearson threshold.
    pub fn threshold(&self) -> f64 {
        self.file.threshold
    }

    /// Decision value (positive side = unsafe). NaN for a query of the wrong length or with a
    /// non-finite feature; NaN is never below the threshold, so such a query is unsafe.
    pub fn decision(&self, x: &[f64]) -> f64 {
        self.try_decision(x).unwrap_or(f64::NAN)
    }

    /// Decision value, or why the query cannot be answered.
    pub fn try_decision(&self, x: &[f64]) -> Result<f64, SvmError> {
        if x.len() != self.dim() {
            return Err(SvmError::Dimension { expected: self.dim(), got: x.len() });
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(SvmError::NonFinite);
        }
        Ok(match &self.eval {
            Eval::Linear { w, b } => w.iter().zip(x).fold(*b, |acc, (wk, xk)| acc + wk * xk),
            Eval::Rbf { dims, weight, coef, bias, .. } => rbf_sum(dims, weight, coef, x) + bias,
        })
    }

    /// Whether the classifier calls `x` safe: `decision(x) < threshold`, strictly; a malformed
    /// query is never safe.
    pub fn is_safe(&self, x: &[f64]) -> bool {
        self.decision(x) < self.file.threshold
    }

    /// The same answer as [`Svm::is_safe`], always, computed faster for an RBF kernel: an f32
    /// evaluation with a rigorous error bound decides every query that is not within the bound
    /// of the threshold, and only those near it are evaluated in f64 (see [`Svm::prefilter`]).
    pub fn is_safe_fast(&self, x: &[f64]) -> bool {
        // Below a few dozen centres the f64 sum is as quick as the pre-filter's set-up.
        if self.file.coef.len() < FAST_MIN_CENTRES {
            return self.is_safe(x);
        }
        self.prefilter(x).unwrap_or_else(|| self.is_safe(x))
    }

    /// The f32 pre-filter alone: `Some(answer of is_safe)` when the f32 evaluation and its
    /// error bound decide the query, `None` when the query lies too near the threshold (or the
    /// kernel is linear, or the model's numbers do not suit f32) and f64 must decide. A
    /// malformed query (wrong length, non-finite feature) is `Some(false)`, as in `is_safe`.
    pub fn prefilter(&self, x: &[f64]) -> Option<bool> {
        if x.len() != self.dim() || !x.iter().all(|v| v.is_finite()) {
            return Some(false);
        }
        match &self.eval {
            Eval::Rbf { fast: Some(f), .. } => f.prefilter(x),
            _ => None,
        }
    }
}

/// `Σ_j coef_j exp(−Σ_k weight_k (x_k − dims[k][j])²)`, in stack chunks of [`CHUNK`] centres.
fn rbf_sum(dims: &[Vec<f64>], weight: &[f64], coef: &[f64], x: &[f64]) -> f64 {
    let mut total = 0.0;
    let mut start = 0;
    let mut acc = [0.0f64; CHUNK];
    for cchunk in coef.chunks(CHUNK) {
        let len = cchunk.len();
        let acc = acc.get_mut(..len).unwrap_or_default();
        acc.fill(0.0);
        for ((col, wk), xk) in dims.iter().zip(weight).zip(x) {
            let col = col.get(start..start + len).unwrap_or_default();
            for (a, c) in acc.iter_mut().zip(col) {
                let d = xk - c;
                *a -= wk * d * d;
            }
        }
        for a in acc.iter_mut() {
            *a = exp_nonpositive(*a);
        }
        total += acc.iter().zip(cchunk).map(|(e, c)| e * c).sum::<f64>();
        start += len;
    }
    total
}

/// `exp(a)` for `a ≤ 0` (clamped below at −700, where the value is < 1e-304 anyway): range
/// reduction `a = k ln2 + r`, `|r| ≤ ln2 / 2`, then `exp(r) = exp(r/8)^8` with a degree-7
/// Taylor polynomial (relative error < 1e-14 in all, tested against `f64::exp`), and `2^k` built
/// from the exponent bits. Branch-free so that loops over it vectorise.
#[inline(always)]
fn exp_nonpositive(a: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const SHIFTER: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52: adding it rounds to an integer
    let a = a.clamp(-700.0, 0.0);
    let shifted = a * LOG2E + SHIFTER;
    let k = shifted - SHIFTER;
    let r = (a - k * LN2_HI) - k * LN2_LO;
    // exp(r) = exp(r / 8)^8: a degree-7 Taylor polynomial on |r / 8| ≤ ln2 / 16 (truncation
    // < 4e-16 relative, 8× after the three squarings), fewer operations than degree 12 on |r|.
    let q = r * 0.125;
    let mut p = 1.0 / 5_040.0;
    for c in [1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
        p = p * q + c;
    }
    let p = p * p;
    let p = p * p;
    let p = p * p;
    // The low mantissa bits of `shifted` hold k (two's complement); k ∈ [−1010, 0].
    let ki = (shifted.to_bits() as i64).wrapping_sub(SHIFTER.to_bits() as i64);
    let scale = f64::from_bits((ki.wrapping_add(1023) as u64) << 52);
    p * scale
}

fn precompute(file: &SvmFile) -> Eval {
    let d = file.features.len();
    let inv: Vec<f64> = file.scaling.scale.iter().map(|s| 1.0 / s).collect();
    match file.kernel {
        Kernel::Linear => {
            // f = Σ_k v_k (x_k − o_k)/s_k + bias, v = Σ_j coef_j c_j.
            let mut v = vec![0.0; d];
            for (c, a) in file.centres.iter().zip(&file.coef) {
                for (vk, ck) in v.iter_mut().zip(c) {
                    *vk += a * ck;
                }
            }
            let w: Vec<f64> = v.iter().zip(&inv).map(|(vk, ik)| vk * ik).collect();
            let b = file.bias - w.iter().zip(&file.scaling.offset).map(|(wk, ok)| wk * ok).sum::<f64>();
            Eval::Linear { w, b }
        }
        Kernel::Rbf { gamma } => {
            // ((x − o)/s − c)² = ((x − (o + s c)) / s)².
            let dims = (0..d)
                .map(|k| {
                    let o = file.scaling.offset.get(k).copied().unwrap_or(0.0);
                    let s = file.scaling.scale.get(k).copied().unwrap_or(1.0);
                    file.centres.iter().map(|c| o + s * c.get(k).copied().unwrap_or(0.0)).collect()
                })
                .collect();
            let weight = inv.iter().map(|i| gamma * i * i).collect();
            let fast = Fast::new(&file.centres, &file.coef, gamma, &file.scaling.offset, &file.scaling.scale, file.bias, file.threshold)
                .map(Box::new);
            Eval::Rbf { dims, weight, coef: file.coef.clone(), bias: file.bias, fast }
        }
    }
}

fn invalid(msg: impl Into<String>) -> SvmError {
    SvmError::Invalid(msg.into())
}

fn validate(f: &SvmFile) -> Result<(), SvmError> {
    if f.format != "safespec-svm" {
        return Err(invalid(format!("format is `{}`, expected `safespec-svm`", f.format)));
    }
    if f.version != FORMAT_VERSION {
        return Err(invalid(format!("version {} is not supported (expected {FORMAT_VERSION})", f.version)));
    }
    let d = f.features.len();
    if d == 0 {
        return Err(invalid("no features"));
    }
    if f.scaling.offset.len() != d || f.scaling.scale.len() != d {
        return Err(invalid(format!("scaling has {}/{} entries for {d} features", f.scaling.offset.len(), f.scaling.scale.len())));
    }
    if !f.scaling.offset.iter().all(|v| v.is_finite()) || !f.scaling.scale.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(invalid("scaling offsets must be finite and scales finite and positive"));
    }
    if let Kernel::Rbf { gamma } = f.kernel {
        if !(gamma.is_finite() && gamma > 0.0) {
            return Err(invalid(format!("RBF gamma must be finite and positive, got {gamma}")));
        }
    }
    if f.centres.len() != f.coef.len() {
        return Err(invalid(format!("{} centres but {} coefficients", f.centres.len(), f.coef.len())));
    }
    if let Some((i, c)) = f.centres.iter().enumerate().find(|(_, c)| c.len() != d) {
        return Err(invalid(format!("centre {i} has {} entries, expected {d}", c.len())));
    }
    let finite = f.centres.iter().flatten().chain(&f.coef).all(|v| v.is_finite());
    if !finite || !f.bias.is_finite() || !f.threshold.is_finite() {
        return Err(invalid("centres, coefficients, bias and threshold must be finite"));
    }
    let want = checksum(f);
    if f.checksum != want {
        return Err(invalid(format!("checksum mismatch (file says {}, contents give {want}): the file was edited or damaged", f.checksum)));
    }
    Ok(())
}

/// FNV-1a 64 over names and the bit patterns of every number (everything but `checksum`).
fn checksum(f: &SvmFile) -> String {
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    h.str(&f.format);
    h.u64(u64::from(f.version));
    h.u64(f.features.len() as u64);
    for name in &f.features {
        h.str(name);
    }
    h.f64s(&f.scaling.offset);
    h.f64s(&f.scaling.scale);
    h.str(&f.scaling.source);
    match f.kernel {
        Kernel::Rbf { gamma } => {
            h.str("rbf");
            h.f64(gamma);
        }
        Kernel::Linear => h.str("linear"),
    }
    h.u64(f.centres.len() as u64);
    for c in &f.centres {
        h.f64s(c);
    }
    h.f64s(&f.coef);
    h.f64(f.bias);
    h.f64(f.threshold);
    let c = &f.calibration;
    for n in [c.n_train_unsafe, c.n_train_safe, c.n_calibration_unsafe, c.n_calibration_safe] {
        h.u64(n as u64);
    }
    h.f64(c.min_unsafe_train);
    h.opt(c.min_unsafe_calibration);
    h.f64(c.margin);
    h.opt(c.fn_rate_bound_95);
    let t = &f.training;
    h.str(&t.solver);
    h.f64(t.c_unsafe);
    h.f64(t.c_safe);
    h.u64(t.seed);
    h.u64(t.n_support as u64);
    format!("{:016x}", h.0)
}

struct Fnv(u64);

impl Fnv {
    fn byte(&mut self, b: u8) {
        self.0 ^= u64::from(b);
        self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
    }
    fn u64(&mut self, v: u64) {
        for b in v.to_le_bytes() {
            self.byte(b);
        }
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(*x);
        }
    }
    fn opt(&mut self, v: Option<f64>) {
        match v {
            Some(x) => {
                self.byte(1);
                self.f64(x);
            }
            None => self.byte(0),
        }
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        for b in s.bytes() {
            self.byte(b);
        }
    }
}

/// One-sided 95 % upper bound on a rate after observing 0 events in `n` independent trials:
/// `1 − 0.05^(1/n)` (≈ 3/n); 1 for `n = 0`.
pub fn zero_event_bound_95(n: usize) -> f64 {
    if n == 0 {
        return 1.0;
    }
    -(0.05f64.ln() / n as f64).exp_m1()
}

/// Unsafe samples with 0 false negatives needed for the 95 % bound to reach `rate`
/// (`⌈ln 0.05 / ln(1 − rate)⌉`); `None` for a rate outside (0, 1).
pub fn samples_for_bound_95(rate: f64) -> Option<u64> {
    if !(rate > 0.0 && rate < 1.0) {
        return None;
    }
    let n = (0.05f64.ln() / (-rate).ln_1p()).ceil();
    // A bound computed from exactly n must not exceed the request (guard rounding).
    let mut n = n.max(1.0) as u64;
    while zero_event_bound_95(n as usize) > rate {
        n += 1;
    }
    Some(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(kernel: Kernel) -> Svm {
        let centres = vec![vec![0.1, -0.3], vec![-0.5, 0.2], vec![0.7, 0.7]];
        let file = SvmFile {
            format: String::new(),
            version: 0,
            features: vec!["a".into(), "b".into()],
            scaling: Scaling { offset: vec![1.0, -2.0], scale: vec![2.0, 0.5], source: "data".into() },
            kernel,
            centres,
            coef: vec![1.5, -2.0, 0.25],
            bias: -0.1,
            threshold: -0.2,
            calibration: Calibration {
                n_train_unsafe: 1,
                n_train_safe: 2,
                n_calibration_unsafe: 0,
                n_calibration_safe: 0,
                min_unsafe_train: 0.0,
                min_unsafe_calibration: None,
                margin: 0.2,
                fn_rate_bound_95: None,
            },
            training: Training { solver: "test".into(), c_unsafe: 1.0, c_safe: 1.0, seed: 0, n_support: 3 },
            checksum: String::new(),
        };
        Svm::from_parts(file).unwrap()
    }

    fn reference(m: &Svm, x: &[f64]) -> f64 {
        let f = m.file();
        let z: Vec<f64> = x.iter().zip(&f.scaling.offset).zip(&f.scaling.scale).map(|((x, o), s)| (x - o) / s).collect();
        let k = |c: &Vec<f64>| match f.kernel {
            Kernel::Rbf { gamma } => (-gamma * c.iter().zip(&z).map(|(a, b)| (a - b) * (a - b)).sum::<f64>()).exp(),
            Kernel::Linear => c.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>(),
        };
        f.centres.iter().zip(&f.coef).map(|(c, a)| a * k(c)).sum::<f64>() + f.bias
    }

    #[test]
    fn fast_exp_matches_std() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let a = -(i as f64) * 7.0e-4;
            let rel = ((exp_nonpositive(a) - a.exp()) / a.exp()).abs();
            worst = worst.max(rel);
        }
        assert!(worst < 1e-14, "worst relative error {worst}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert!(exp_nonpositive(-1e6) < 1e-300);
    }

    #[test]
    fn decision_matches_reference() {
        for kernel in [Kernel::Rbf { gamma: 1.3 }, Kernel::Linear] {
            let m = model(kernel);
            for i in 0..50 {
                let x = [(i as f64) * 0.13 - 3.0, 1.0 - (i as f64) * 0.21];
                let (a, b) = (m.decision(&x), reference(&m, &x));
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{kernel:?} {x:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn many_centres_cross_chunks() {
        let mut m = model(Kernel::Rbf { gamma: 0.7 }).file().clone();
        m.centres = (0..77).map(|j| vec![(j as f64 * 0.37).sin(), (j as f64 * 0.11).cos()]).collect();
        m.coef = (0..77).map(|j| (j as f64 * 0.5).sin()).collect();
        let m = Svm::from_parts(m).unwrap();
        for i in 0..20 {
            let x = [(i as f64) * 0.3 - 3.0, 0.5 - (i as f64) * 0.2];
            let (a, b) = (m.decision(&x), reference(&m, &x));
            assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()));
        }
    }

    #[test]
    fn malformed_queries_are_unsafe() {
        let m = model(Kernel::Rbf { gamma: 1.0 });
        assert!(!m.is_safe(&[0.0]));
        assert!(!m.is_safe(&[f64::NAN, 0.0]));
        assert!(!m.is_safe(&[f64::INFINITY, 0.0]));
        assert_eq!(m.try_decision(&[1.0, 2.0, 3.0]), Err(SvmError::Dimension { expected: 2, got: 3 }));
    }

    #[test]
    fn json_round_trip_and_tamper_detection() {
        let m = model(Kernel::Rbf { gamma: 1.0 });
        let json = m.to_json();
        let back = Svm::from_json(&json).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.to_json(), json);
        let tampered = json.replace("\"threshold\": -0.2", "\"threshold\": 5.0");
        assert_ne!(tampered, json);
        let err = Svm::from_json(&tampered).unwrap_err();
        assert!(err.to_string().contains("checksum"), "{err}");
        assert!(Svm::from_json("{}").is_err());
        assert!(Svm::from_json("not json").is_err());
    }

    #[test]
    fn awkward_floats_survive_the_json_round_trip() {
        let mut f = model(Kernel::Rbf { gamma: 0.1 + 0.2 }).file().clone();
        f.centres = (1..60).map(|j| vec![(j as f64).sqrt() * 1e-7 / 3.0, -(j as f64).ln() / 7.0]).collect();
        f.coef = (1..60).map(|j| 1.0 / (j as f64 * 0.7) - 0.3).collect();
        f.threshold = -1.0 / 3.0;
        let m = Svm::from_parts(f).unwrap();
        let back = Svm::from_json(&m.to_json()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn certificate_figures() {
        assert_eq!(zero_event_bound_95(0), 1.0);
        let b = zero_event_bound_95(1000);
        assert!((b - 0.002_991_5).abs() < 1e-6, "{b}");
        let n = samples_for_bound_95(0.001).unwrap();
        assert!(zero_event_bound_95(n as usize) <= 0.001 && zero_event_bound_95(n as usize - 1) > 0.001);
        assert_eq!(n, 2995);
        assert_eq!(samples_for_bound_95(0.0), None);
    }
}
