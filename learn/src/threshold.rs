//! The Neyman-Pearson step: where to put the threshold so that no unsafe point is called safe.
//!
//! A point is safe only if `f(x) < t`. Training FN = 0 needs `t ≤ min f` over unsafe training
//! points; that alone does not carry over to new points (the fitted boundary bulges between
//! training points, and training points are fitted, not sampled, so their scores are
//! optimistic). So `t` is also put below every unsafe point of a calibration split the SVM never
//! saw, and then lowered further by a margin that extrapolates the lower tail of the
//! calibration scores: the gap between the lowest and the k-th lowest unsafe calibration score
//! estimates how far below the lowest observed score the unseen unsafe scores reach
//! (default k = 20, factor 1: measured, see [`MarginRule::loo`]).
//!
//! Certificate: the threshold lies below all `n` unsafe calibration scores, which are
//! exchangeable with those of new unsafe points from the same distribution, so with probability
//! ≥ 95 % the false-negative rate is at most `1 − 0.05^(1/n)` ([`zero_event_bound_95`]).

use safespec_runtime::svm::zero_event_bound_95;

/// Margin rule parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarginRule {
    /// Order statistic used for the tail gap (k-th lowest unsafe calibration score, k ≥ 2).
    pub k: usize,
    /// The margin is `factor · (s_(k) − s_(1))`.
    pub factor: f64,
    /// Add the leave-one-out scores of the unsafe training points to the tail sample. Off by
    /// default: the LOO scores are pessimistic and held-out FN = 0 held less often than with the
    /// calibration-only rule (measurements: `bench/notes/learn.md`).
    pub loo: bool,
}

impl Default for MarginRule {
    fn default() -> Self {
        MarginRule { k: 20, factor: 1.0, loo: false }
    }
}

/// The chosen threshold and its figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Threshold {
    /// Safe only if `f(x) < value`.
    pub value: f64,
    /// Lowest unsafe training score.
    pub min_unsafe_train: f64,
    /// Lowest unsafe calibration score.
    pub min_unsafe_calibration: Option<f64>,
    /// `min(all unsafe scores, LOO included) − value`.
    pub margin: f64,
    /// 95 % FN-rate bound from the calibration split.
    pub fn_rate_bound_95: Option<f64>,
}

/// Choose the threshold from the unsafe training scores (hard constraint), the unsafe
/// calibration scores, and the leave-one-out scores of the unsafe training points (estimates of
/// held-out scores that enlarge the tail sample). NaN scores count as −∞, i.e. they push the
/// threshold down.
pub fn choose(train_unsafe: &[f64], calibration_unsafe: &[f64], loo_unsafe: &[f64], rule: MarginRule) -> Threshold {
    let clean = |v: &f64| if v.is_nan() { f64::NEG_INFINITY } else { *v };
    let min_train = train_unsafe.iter().map(clean).fold(f64::INFINITY, f64::min);
    let cal: Vec<f64> = calibration_unsafe.iter().map(clean).collect();
    let min_cal = cal.iter().copied().reduce(f64::min);
    let loo = if rule.loo { loo_unsafe } else { &[] };
    let mut pool: Vec<f64> = cal.iter().copied().chain(loo.iter().map(clean)).collect();
    pool.sort_by(f64::total_cmp);
    let base = min_train.min(pool.first().copied().unwrap_or(f64::INFINITY));
    let tail = match (pool.first(), pool.get(rule.k.max(2).min(pool.len()).saturating_sub(1))) {
        (Some(lo), Some(hi)) if pool.len() >= 2 => rule.factor * (hi - lo),
        _ => 0.0,
    };
    // Strictly below: also a tiny relative step so rounding can never put an unsafe point on
    // the safe side.
    let floor = 1e-9 * (1.0 + base.abs());
    let value = base - tail.max(floor);
    Threshold {
        value,
        min_unsafe_train: min_train,
        min_unsafe_calibration: min_cal,
        margin: base - value,
        fn_rate_bound_95: if cal.is_empty() { None } else { Some(zero_event_bound_95(cal.len())) },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_is_below_every_unsafe_score() {
        let t = choose(&[0.5, 2.0], &[0.9, 0.7, 3.0, 0.8], &[], MarginRule { k: 3, factor: 1.0, loo: false });
        assert!(t.value < 0.5);
        assert_eq!(t.min_unsafe_calibration, Some(0.7));
        let t = choose(&[0.5, 2.0], &[0.3, 0.4, 0.6], &[], MarginRule { k: 2, factor: 2.0, loo: false });
        assert!((t.value - 0.1).abs() < 1e-8, "{}", t.value);
        let t = choose(&[0.5, 2.0], &[0.6], &[0.2, 0.3], MarginRule { k: 2, factor: 1.0, loo: true });
        assert!((t.value - 0.1).abs() < 1e-8, "{}", t.value);
        let t = choose(&[1.0, f64::NAN], &[], &[], MarginRule::default());
        assert_eq!(t.value, f64::NEG_INFINITY);
        assert_eq!(t.fn_rate_bound_95, None);
    }
}
