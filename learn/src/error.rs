//! Typed errors of the classifier trainer.

use thiserror::Error;

/// Why training data or settings were rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LearnError {
    /// No labelled points at all.
    #[error("no labelled points")]
    Empty,
    /// All points carry one label; a classifier needs both.
    #[error("all {n} points are {label}: a safety classifier needs both safe and unsafe points")]
    OneClass {
        /// The only label present.
        label: &'static str,
        /// Number of points.
        n: usize,
    },
    /// A feature is NaN or infinite.
    #[error("point {row}: feature `{feature}` is {value} (features must be finite)")]
    NonFinite {
        /// 0-based point index.
        row: usize,
        /// Feature name.
        feature: String,
        /// The offending value.
        value: f64,
    },
    /// A point has the wrong number of features.
    #[error("point {row} has {got} features, expected {expected}")]
    Dimension {
        /// 0-based point index.
        row: usize,
        /// Expected feature count.
        expected: usize,
        /// Actual feature count.
        got: usize,
    },
    /// The same feature vector is labelled both safe and unsafe.
    #[error("points {first} and {second} have identical features but different labels")]
    Conflict {
        /// 0-based index of the first occurrence.
        first: usize,
        /// 0-based index of the conflicting one.
        second: usize,
    },
    /// A setting is out of range.
    #[error("invalid setting: {0}")]
    Setting(String),
    /// The model could not be assembled (a bug or a numerically hopeless problem).
    #[error("model assembly failed: {0}")]
    Model(String),
    /// A CSV row could not be read.
    #[error("line {line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}
