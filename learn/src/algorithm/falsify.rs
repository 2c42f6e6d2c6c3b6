//! Simulated training data: perturbations of real points labelled by the cautious ensemble,
//! and falsification (points a model calls safe that the ensemble calls unsafe).

use super::{Learner, LoopError, Settings};
use crate::Labelled;
use safespec_compiler::rng::SplitMix64;
use safespec_runtime::svm::Svm;

impl Learner<'_> {
    /// Perturb `points` (each `count` times within `radius`, clamped to the box) and label the
    /// perturbations with the ensemble.
    pub(super) fn simulate_around(&self, points: &[Vec<f64>], settings: &Settings, seed: u64) -> Result<Vec<(Vec<f64>, bool)>, LoopError> {
        let mut rng = SplitMix64::new(seed, 0x51u64);
        let mut out = Vec::new();
        for p in points {
            for _ in 0..settings.perturb_count {
                let x: Vec<f64> = p
                    .iter()
                    .zip(&settings.radius)
                    .zip(self.lo.iter().zip(&self.hi))
                    .map(|((v, r), (l, h))| (v + r * (2.0 * rng.next_f64() - 1.0)).clamp(*l, *h))
                    .collect();
                let safe = self.ensemble_safe(&x)?;
                out.push((x, !safe));
            }
        }
        Ok(out)
    }

    /// Falsification: among `pool` random points near the data and near the real points, those
    /// `s_i` calls safe are candidates; half the budget goes to the ones with the smallest
    /// margin below the threshold (the boundary), half to the ones farthest from every safe
    /// training point (where the classifier generalises without evidence). The ones the
    /// ensemble calls unsafe are counterexamples. Returns them and the number of ensemble calls.
    pub(super) fn falsify(
        &self,
        s_i: &Svm,
        real: &[Vec<f64>],
        data: &Labelled,
        settings: &Settings,
        seed: u64,
    ) -> Result<(Vec<Vec<f64>>, usize), LoopError> {
        if settings.falsify_budget == 0 {
            return Ok((Vec::new(), 0));
        }
        let mut rng = SplitMix64::new(seed, 0xFA15);
        // Near the data: the training set's bounding box grown by three perturbation radii.
        let (mut plo, mut phi) = (vec![f64::INFINITY; self.lo.len()], vec![f64::NEG_INFINITY; self.lo.len()]);
        for x in &data.x {
            for ((l, h), v) in plo.iter_mut().zip(phi.iter_mut()).zip(x) {
                *l = l.min(*v);
                *h = h.max(*v);
            }
        }
        let grow = |v: f64, k: usize, sign: f64| {
            let r = settings.radius.get(k).copied().unwrap_or(0.0);
            (v + sign * 3.0 * r).clamp(self.lo.get(k).copied().unwrap_or(v), self.hi.get(k).copied().unwrap_or(v))
        };
        let plo: Vec<f64> = plo.iter().enumerate().map(|(k, v)| grow(*v, k, -1.0)).collect();
        let phi: Vec<f64> = phi.iter().enumerate().map(|(k, v)| grow(*v, k, 1.0)).collect();
        // Half the pool there, half over the whole box: far from the data an RBF classifier's
        // verdict is its bias, which may be "safe" — the far field must be searched too.
        let (lo, hi) = (&self.lo, &self.hi);
        let mut pool: Vec<Vec<f64>> = (0..settings.falsify_pool)
            .map(|k| {
                let (l, h) = if k % 2 == 0 { (&plo, &phi) } else { (lo, hi) };
                l.iter().zip(h).map(|(l, h)| l + (h - l) * rng.next_f64()).collect()
            })
            .collect();
        for p in real {
            let x = p
                .iter()
                .zip(&settings.radius)
                .zip(self.lo.iter().zip(&self.hi))
                .map(|((v, r), (l, h))| (v + 3.0 * r * (2.0 * rng.next_f64() - 1.0)).clamp(*l, *h))
                .collect();
            pool.push(x);
        }
        let t = s_i.threshold();
        let mut safe: Vec<(f64, Vec<f64>)> = pool.into_iter().map(|x| (t - s_i.decision(&x), x)).filter(|(m, _)| *m > 0.0).collect();
        safe.sort_by(|a, b| a.0.total_cmp(&b.0));
        let near = settings.falsify_budget.div_ceil(2);
        let rest = safe.split_off(near.min(safe.len()));
        let inv: Vec<f64> = self.lo.iter().zip(&self.hi).map(|(l, h)| if h > l { 1.0 / (h - l) } else { 1.0 }).collect();
        let evidence: Vec<&Vec<f64>> = data.x.iter().zip(&data.unsafe_).filter(|(_, u)| !**u).map(|(x, _)| x).collect();
        let gap = |x: &[f64]| {
            evidence
                .iter()
                .map(|q| q.iter().zip(x).zip(&inv).map(|((a, b), w)| ((a - b) * w).powi(2)).sum::<f64>())
                .fold(f64::INFINITY, f64::min)
        };
        let mut far: Vec<(f64, Vec<f64>)> = rest.into_iter().map(|(_, x)| (gap(&x), x)).collect();
        far.sort_by(|a, b| b.0.total_cmp(&a.0));
        let judged: Vec<Vec<f64>> =
            safe.into_iter().map(|(_, x)| x).chain(far.into_iter().take(settings.falsify_budget - near).map(|(_, x)| x)).collect();
        let calls = judged.len();
        let mut found = Vec::new();
        for x in judged {
            if !self.ensemble_safe(&x)? {
                found.push(x);
            }
        }
        Ok((found, calls))
    }
}
