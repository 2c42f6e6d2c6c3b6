//! `classifier train|eval`: the Neyman-Pearson safety classifier (FN = 0 on calibration data)
//! on labelled CSV data that does not come from a spec's simulator, with typed reports.

use crate::error::{Error, Result};
use crate::names::Confusion;
use safespec_learn::{self as learn, Evaluation, Labelled, LearnError, TrainConfig, TrainReport};
use safespec_runtime::svm::{samples_for_bound_95, Svm};
use serde::Serialize;

/// Read labelled points (CSV; `-` for standard input).
pub fn load_data(path: &str) -> Result<Labelled> {
    let text = crate::io::read_text(path)?;
    Labelled::from_csv(&text).map_err(|e| locate(path, &Labelled::default(), e))
}

/// `file:line: message` for errors that point at rows.
fn locate(path: &str, data: &Labelled, e: LearnError) -> Error {
    let line = |i: usize| data.line_of(i).map(|l| l.to_string()).unwrap_or_else(|| format!("point {i}"));
    Error::input(match e {
        LearnError::Csv { line, message } => format!("{path}:{line}: {message}"),
        LearnError::Conflict { first, second } => {
            format!("{path}:{}: same features as line {} but the other label", line(second), line(first))
        }
        LearnError::NonFinite { row, feature, value } => format!("{path}:{}: feature `{feature}` is {value}", line(row)),
        other => format!("{path}: {other}"),
    })
}

/// What `classifier train` reports.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    /// Where the model was written.
    pub out: String,
    /// The fit's report.
    pub report: TrainReport,
    /// Fit time (the only timing: the model file holds none).
    pub fit_seconds: f64,
    /// The decision threshold.
    pub threshold: f64,
    /// The threshold's margin below the lowest unsafe calibration score.
    pub margin: f64,
    /// Unsafe calibration points.
    pub n_calibration_unsafe: usize,
    /// The 95 % FN-rate bound from calibration.
    pub calibration_fn_rate_bound_95: Option<f64>,
}

/// A trained classifier: the model and its summary.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The model (write it with [`Svm::to_json`]).
    pub model: Svm,
    /// The summary.
    pub summary: TrainSummary,
}

/// Fit a classifier on the labelled points in `data_path`; `out` names the model file in the
/// summary (the caller writes it).
pub fn train(data_path: &str, cfg: &TrainConfig, out: &str) -> Result<Fit> {
    let data = load_data(data_path)?;
    let trained = learn::train(&data, cfg).map_err(|e| locate(data_path, &data, e))?;
    let cal = &trained.model.file().calibration;
    let summary = TrainSummary {
        out: out.to_string(),
        fit_seconds: trained.report.fit_seconds,
        threshold: trained.model.threshold(),
        margin: cal.margin,
        n_calibration_unsafe: cal.n_calibration_unsafe,
        calibration_fn_rate_bound_95: cal.fn_rate_bound_95,
        report: trained.report,
    };
    Ok(Fit { model: trained.model, summary })
}

/// The finite-sample certificate of an evaluation.
#[derive(Debug, Clone, Serialize)]
pub struct Certificate {
    /// 0 FN among the held-out unsafe points: the 95 % FN-rate bound.
    pub heldout_fn_rate_bound_95: Option<f64>,
    /// The model's calibration bound.
    pub calibration_fn_rate_bound_95: Option<f64>,
    /// Unsafe calibration points.
    pub n_calibration_unsafe: usize,
    /// The FN-rate bound asked for.
    pub requested_bound: Option<f64>,
    /// Unsafe samples with 0 FN that bound needs.
    pub unsafe_samples_needed: Option<u64>,
}

/// What `classifier eval` reports.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// The confusion counts and rates (positive = unsafe).
    #[serde(flatten)]
    pub confusion: Confusion,
    /// Points.
    pub n: usize,
    /// Unsafe points.
    pub n_unsafe: usize,
    /// Support vectors.
    pub n_support: usize,
    /// Kernel centres.
    pub n_centres: usize,
    /// Always `null`: the model file holds no timing (determinism); `classifier train`
    /// reports it.
    pub fit_seconds: Option<f64>,
    /// The certificate.
    pub certificate: Certificate,
}

/// An evaluation: the report and the figures behind it.
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// The report.
    pub report: EvalReport,
    /// The confusion figures.
    pub evaluation: Evaluation,
}

/// Evaluate the model in `model_path` on the labelled points in `data_path`; with
/// `fn_bound`, also how many unsafe samples with 0 FN that FN-rate bound needs.
pub fn eval(model_path: &str, data_path: &str, fn_bound: Option<f64>) -> Result<Evaluated> {
    let text = crate::io::read_text(model_path)?;
    let model = Svm::from_json(&text).map_err(|e| Error::input(format!("{model_path}: {e}")))?;
    let data = load_data(data_path)?;
    let ev = learn::evaluate(&model, &data).map_err(|e| locate(data_path, &data, e))?;
    let f = model.file();
    let needed = match fn_bound {
        Some(b) => Some(samples_for_bound_95(b).ok_or_else(|| Error::input(format!("--fn-bound {b} must be in (0, 1)")))?),
        None => None,
    };
    let report = EvalReport {
        confusion: Confusion::from(&ev),
        n: ev.n,
        n_unsafe: ev.n_unsafe,
        n_support: f.training.n_support,
        n_centres: f.centres.len(),
        fit_seconds: None,
        certificate: Certificate {
            heldout_fn_rate_bound_95: ev.fn_rate_bound_95,
            calibration_fn_rate_bound_95: f.calibration.fn_rate_bound_95,
            n_calibration_unsafe: f.calibration.n_calibration_unsafe,
            requested_bound: fn_bound,
            unsafe_samples_needed: needed,
        },
    };
    Ok(Evaluated { report, evaluation: ev })
}
