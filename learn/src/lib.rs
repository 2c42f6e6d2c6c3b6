//! Learning the safety function: a Neyman-Pearson 2C-SVM (cost C+ on unsafe, C− on safe
//! points, RBF or linear kernel) whose threshold is moved so that **no unsafe point is called
//! safe** — on the training data always, and on held-out data with a calibrated margin and a
//! finite-sample certificate ([`threshold`]). The result is a [`safespec_runtime::svm::Svm`],
//! which robots evaluate with the runtime crate alone.
//!
//! # Solver
//! - [`nystrom`]: greedy pivoted Cholesky of the RBF kernel matrix (deterministic landmarks,
//!   rank chosen by the residual tolerance, ~75 for γ = "scale" on a 2-D box), `O(n m²)`;
//! - [`newton`]: the primal finite Newton method for the cost-sensitive **L2-loss** (squared
//!   hinge) SVM with an unregularised bias — exact optimum in ~10 iterations, no randomness,
//!   and a by-product: closed-form leave-one-out scores (weighted-ridge leverage formula on the
//!   final active set) that [`threshold`] can add to its tail sample (`MarginRule::loo`);
//! - the weights are mapped back to a kernel expansion over the landmarks, so the runtime model
//!   is the usual "centres, coefficients, bias" form with `rank` centres.
//!
//! Why this solver (timings against scikit-learn, linfa-svm and Clarabel, and precision against
//! scikit-learn under the same threshold rule): `bench/notes/learn.md`.
//!
//! The loss is the squared hinge (LIBLINEAR's `-s 2`), not libsvm's hinge: same 2C-SVM
//! structure (C+ on unsafe, C− on safe points), smooth objective, and the NP threshold step
//! sits on top of either.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod algorithm;
pub mod data;
pub mod dataset;
pub mod error;
pub mod newton;
pub mod nystrom;
pub mod real;
pub mod threshold;

#[cfg(test)]
mod tests;

pub use data::Labelled;
pub use error::LearnError;
pub use threshold::MarginRule;

use safespec_compiler::rng::SplitMix64;
use safespec_runtime::svm::{self, Calibration, Scaling, Svm, SvmFile, Training};
use serde::Serialize;

/// Kernel choice for training.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KernelChoice {
    /// RBF; `None` = automatic γ = 1 / (d · mean feature variance) on standardised features.
    Rbf(Option<f64>),
    /// Linear.
    Linear,
}

/// Training settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Kernel.
    pub kernel: KernelChoice,
    /// Cost of a misclassified unsafe point (C+).
    pub c_unsafe: f64,
    /// Cost of a misclassified safe point (C−).
    pub c_safe: f64,
    /// Fraction of each class held out to calibrate the threshold, in [0, 0.9].
    pub calibration: f64,
    /// Seed of the calibration split (the solver is deterministic).
    pub seed: u64,
    /// Standardisation from the spec's variable ranges (`offset`, `scale` per feature);
    /// `None` = from the data (mid-range and half-range).
    pub scaling: Option<(Vec<f64>, Vec<f64>)>,
    /// Largest Nyström rank (kernel centres in the model).
    pub max_rank: usize,
    /// Nyström stops once every residual kernel diagonal is below this.
    pub rank_tol: f64,
    /// Solver tolerance (gradient norm relative to the initial one).
    pub eps: f64,
    /// Newton iteration cap.
    pub max_iter: usize,
    /// Margin rule of the threshold.
    pub margin: MarginRule,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            kernel: KernelChoice::Rbf(None),
            c_unsafe: 50.0,
            c_safe: 1.0,
            calibration: 0.2,
            seed: 0,
            scaling: None,
            max_rank: 300,
            rank_tol: 1e-6,
            eps: 1e-10,
            max_iter: 100,
            margin: MarginRule::default(),
        }
    }
}

impl TrainConfig {
    /// Settings from a spec's `classifier` block.
    pub fn from_settings(s: &safespec_lang::model::Classifier, seed: u64) -> TrainConfig {
        let kernel = match s.kernel {
            safespec_lang::model::Kernel::Rbf { gamma } => KernelChoice::Rbf(gamma),
            safespec_lang::model::Kernel::Linear => KernelChoice::Linear,
        };
        TrainConfig { kernel, c_unsafe: s.c_unsafe, c_safe: s.c_safe, calibration: s.calibration, seed, ..TrainConfig::default() }
    }

    fn check(&self, d: usize) -> Result<(), LearnError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(self.c_unsafe) || !pos(self.c_safe) {
            return Err(LearnError::Setting(format!(
                "costs must be finite and positive (c_unsafe {}, c_safe {})",
                self.c_unsafe, self.c_safe
            )));
        }
        if !(0.0..=0.9).contains(&self.calibration) {
            return Err(LearnError::Setting(format!("calibration fraction {} is outside [0, 0.9]", self.calibration)));
        }
        if let KernelChoice::Rbf(Some(g)) = self.kernel {
            if !pos(g) {
                return Err(LearnError::Setting(format!("gamma {g} must be finite and positive")));
            }
        }
        if let Some((o, s)) = &self.scaling {
            if o.len() != d || s.len() != d || !o.iter().all(|v| v.is_finite()) || !s.iter().all(|v| pos(*v)) {
                return Err(LearnError::Setting("scaling needs a finite offset and a positive scale per feature".into()));
            }
        }
        if self.max_rank == 0
            || !pos(self.eps)
            || self.max_iter == 0
            || self.margin.k < 2
            || self.margin.factor.is_nan()
            || self.margin.factor < 0.0
        {
            return Err(LearnError::Setting("max_rank, eps, max_iter must be positive, margin k ≥ 2 and factor ≥ 0".into()));
        }
        Ok(())
    }
}

/// What training did, besides the model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// Points fitted on.
    pub n_train: usize,
    /// Points held out for calibration.
    pub n_calibration: usize,
    /// γ used (RBF).
    pub gamma: Option<f64>,
    /// Kernel centres in the model (Nyström rank; feature count for linear).
    pub n_centres: usize,
    /// Largest residual kernel diagonal of the Nyström factor.
    pub kernel_residual: f64,
    /// Support vectors of the lifted problem.
    pub n_support: usize,
    /// Newton iterations.
    pub iterations: usize,
    /// Final gradient norm relative to the initial one.
    pub solver_gap: f64,
    /// Unsafe training points classified safe (always 0: checked).
    pub train_fn: usize,
    /// Wall-clock seconds of the whole fit. Reported here only, never stored in the model file,
    /// which must be byte-identical for the same data and seed.
    pub fit_seconds: f64,
}

/// A trained model and its report.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The runtime model.
    pub model: Svm,
    /// Training figures.
    pub report: TrainReport,
}

/// Train a Neyman-Pearson SVM on `data`.
pub fn train(data: &Labelled, cfg: &TrainConfig) -> Result<Trained, LearnError> {
    let start = std::time::Instant::now();
    data.validate_for_training()?;
    let d = data.features.len();
    cfg.check(d)?;
    let (offset, scale, source) = match &cfg.scaling {
        Some((o, s)) => (o.clone(), s.clone(), "spec"),
        None => {
            let (o, s) = data_scaling(data, d);
            (o, s, "data")
        }
    };
    let z: Vec<Vec<f64>> = data.x.iter().map(|x| x.iter().zip(&offset).zip(&scale).map(|((v, o), s)| (v - o) / s).collect()).collect();
    let (train_idx, cal_idx) = split(data, cfg.calibration, cfg.seed);
    let ztrain: Vec<Vec<f64>> = train_idx.iter().filter_map(|&i| z.get(i).cloned()).collect();
    let label = |i: usize| data.unsafe_.get(i).copied().unwrap_or(false);
    let y: Vec<f64> = train_idx.iter().map(|&i| if label(i) { 1.0 } else { -1.0 }).collect();
    let c: Vec<f64> = train_idx.iter().map(|&i| if label(i) { cfg.c_unsafe } else { cfg.c_safe }).collect();

    let (kernel, centres, coef, bias, sol, residual, gamma) = match cfg.kernel {
        KernelChoice::Linear => {
            let rows: Vec<f64> = ztrain.iter().flatten().copied().collect();
            let sol = newton::solve(&rows, d, &y, &c, cfg.eps, cfg.max_iter);
            let centres: Vec<Vec<f64>> = (0..d).map(|k| (0..d).map(|j| if j == k { 1.0 } else { 0.0 }).collect()).collect();
            let (coef, bias) = (sol.w.clone(), sol.b);
            (svm::Kernel::Linear, centres, coef, bias, sol, 0.0, None)
        }
        KernelChoice::Rbf(g) => {
            let gamma = g.unwrap_or_else(|| auto_gamma(&ztrain, d));
            let f = nystrom::factor(&ztrain, gamma, cfg.max_rank, cfg.rank_tol);
            let sol = newton::solve(&f.rows, f.rank, &y, &c, cfg.eps, cfg.max_iter);
            let coef = f.expansion(&sol.w);
            let centres: Vec<Vec<f64>> = f.pivots.iter().filter_map(|&p| ztrain.get(p).cloned()).collect();
            let bias = sol.b;
            (svm::Kernel::Rbf { gamma }, centres, coef, bias, sol, f.residual, Some(gamma))
        }
    };
    let n_support = sol.n_support;
    let n_centres = centres.len();
    let count = |idx: &[usize], u: bool| idx.iter().filter(|&&i| label(i) == u).count();
    let mut file = SvmFile {
        format: String::new(),
        version: 0,
        features: data.features.clone(),
        scaling: Scaling { offset, scale, source: source.into() },
        kernel,
        centres,
        coef,
        bias,
        threshold: 0.0,
        calibration: Calibration {
            n_train_unsafe: count(&train_idx, true),
            n_train_safe: count(&train_idx, false),
            n_calibration_unsafe: count(&cal_idx, true),
            n_calibration_safe: count(&cal_idx, false),
            min_unsafe_train: 0.0,
            min_unsafe_calibration: None,
            margin: 0.0,
            fn_rate_bound_95: None,
        },
        training: Training {
            solver: format!("nystrom-pivoted-cholesky + l2-svm primal newton ({} iterations, gradient {:.1e})", sol.iterations, sol.gap),
            c_unsafe: cfg.c_unsafe,
            c_safe: cfg.c_safe,
            seed: cfg.seed,
            n_support,
        },
        checksum: String::new(),
    };
    // Scores with the runtime's own evaluation, so the threshold covers its rounding too.
    let provisional = Svm::from_parts(file.clone()).map_err(|e| LearnError::Model(e.to_string()))?;
    let scores = |idx: &[usize]| -> Vec<f64> {
        idx.iter().filter(|&&i| label(i)).filter_map(|&i| data.x.get(i)).map(|x| provisional.decision(x)).collect()
    };
    let loo: Vec<f64> = sol.loo.iter().zip(&y).filter(|(_, yi)| **yi > 0.0).map(|(l, _)| *l).collect();
    let t = threshold::choose(&scores(&train_idx), &scores(&cal_idx), &loo, cfg.margin);
    if !t.value.is_finite() {
        return Err(LearnError::Model("no finite threshold puts every unsafe point on the unsafe side".into()));
    }
    file.threshold = t.value;
    file.calibration.min_unsafe_train = t.min_unsafe_train;
    file.calibration.min_unsafe_calibration = t.min_unsafe_calibration;
    file.calibration.margin = t.margin;
    file.calibration.fn_rate_bound_95 = t.fn_rate_bound_95;
    let fit_seconds = start.elapsed().as_secs_f64();
    let model = Svm::from_parts(file).map_err(|e| LearnError::Model(e.to_string()))?;
    let train_fn =
        train_idx.iter().chain(&cal_idx).filter(|&&i| label(i)).filter_map(|&i| data.x.get(i)).filter(|x| model.is_safe(x)).count();
    if train_fn != 0 {
        return Err(LearnError::Model(format!("{train_fn} unsafe points classified safe after thresholding")));
    }
    let report = TrainReport {
        n_train: train_idx.len(),
        n_calibration: cal_idx.len(),
        gamma,
        n_centres,
        kernel_residual: residual,
        n_support,
        iterations: sol.iterations,
        solver_gap: sol.gap,
        train_fn,
        fit_seconds,
    };
    Ok(Trained { model, report })
}

/// Mid-range offset and half-range scale per feature (scale 1 for a constant feature).
pub(crate) fn data_scaling(data: &Labelled, d: usize) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![f64::INFINITY; d];
    let mut hi = vec![f64::NEG_INFINITY; d];
    for x in &data.x {
        for ((l, h), v) in lo.iter_mut().zip(hi.iter_mut()).zip(x) {
            *l = l.min(*v);
            *h = h.max(*v);
        }
    }
    let offset = lo.iter().zip(&hi).map(|(l, h)| 0.5 * (l + h)).collect();
    let scale = lo.iter().zip(&hi).map(|(l, h)| if h > l { 0.5 * (h - l) } else { 1.0 }).collect();
    (offset, scale)
}

/// scikit-learn's `gamma = "scale"`: 1 / (d · variance of all standardised feature values).
fn auto_gamma(z: &[Vec<f64>], d: usize) -> f64 {
    let n = (z.len() * d) as f64;
    let mean = z.iter().flatten().sum::<f64>() / n;
    let var = z.iter().flatten().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    if var > 0.0 && var.is_finite() {
        1.0 / (d as f64 * var)
    } else {
        1.0
    }
}

/// Stratified seeded split: `fraction` of each class to calibration, keeping ≥ 1 of each class
/// for training. Returns `(training, calibration)` indices, both sorted. [`train`] uses exactly
/// this split.
pub fn split(data: &Labelled, fraction: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut rng = SplitMix64::unmixed(seed);
    let (mut train, mut cal) = (Vec::new(), Vec::new());
    for class in [true, false] {
        let mut idx: Vec<usize> = (0..data.len()).filter(|&i| data.unsafe_.get(i).copied() == Some(class)).collect();
        rng.shuffle_by_index(&mut idx);
        let k = ((idx.len() as f64 * fraction).round() as usize).min(idx.len().saturating_sub(1));
        let (c, t) = idx.split_at(k);
        cal.extend_from_slice(c);
        train.extend_from_slice(t);
    }
    train.sort_unstable();
    cal.sort_unstable();
    (train, cal)
}

/// Confusion figures on labelled data (positive = unsafe).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Unsafe points classified safe.
    #[serde(rename = "fn")]
    pub fn_: usize,
    /// Safe points classified unsafe.
    pub fp: usize,
    /// Unsafe points classified unsafe.
    pub tp: usize,
    /// Safe points classified safe.
    pub tn: usize,
    /// (TP + TN) / all.
    pub accuracy: f64,
    /// TP / (TP + FP); `None` when nothing was classified unsafe.
    pub precision: Option<f64>,
    /// Points evaluated.
    pub n: usize,
    /// Unsafe points evaluated.
    pub n_unsafe: usize,
    /// With FN = 0: one-sided 95 % upper bound on the FN rate, `1 − 0.05^(1/n_unsafe)`.
    pub fn_rate_bound_95: Option<f64>,
}

/// Evaluate `model` on `data` (feature names must match the model's, in order).
pub fn evaluate(model: &Svm, data: &Labelled) -> Result<Evaluation, LearnError> {
    data.validate()?;
    if data.features != model.file().features {
        return Err(LearnError::Setting(format!(
            "data features [{}] differ from the model's [{}]",
            data.features.join(", "),
            model.file().features.join(", ")
        )));
    }
    let (mut tp, mut tn, mut fp, mut fn_) = (0, 0, 0, 0);
    for (x, u) in data.x.iter().zip(&data.unsafe_) {
        match (*u, model.is_safe(x)) {
            (true, true) => fn_ += 1,
            (true, false) => tp += 1,
            (false, true) => tn += 1,
            (false, false) => fp += 1,
        }
    }
    let n = data.len();
    Ok(Evaluation {
        fn_,
        fp,
        tp,
        tn,
        accuracy: if n == 0 { 0.0 } else { (tp + tn) as f64 / n as f64 },
        precision: if tp + fp == 0 { None } else { Some(tp as f64 / (tp + fp) as f64) },
        n,
        n_unsafe: tp + fn_,
        fn_rate_bound_95: if fn_ == 0 && tp > 0 { Some(svm::zero_event_bound_95(tp)) } else { None },
    })
}
