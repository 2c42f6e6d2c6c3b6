//! Parameter pruning from observations (seed 6.1).
//!
//! For expression dynamics the plausible set is kept as a *box* per parameter and narrowed by
//! each observation with interval arithmetic: the box is bisected, sub-boxes whose predicted
//! next state provably misses the observation by more than the observation noise are dropped,
//! and the new box is the hull of what remains (undecidable or tiny sub-boxes are kept —
//! cautious). Because a sub-box is dropped only when *no* parameter in it explains the
//! observation, a parameter value consistent with every observation (the true one, when the
//! noise bound holds) is never lost, whatever the ensemble's sampling resolution; instances are
//! then re-sampled inside the box. Each observation can only shrink the box, so pruning is
//! monotone. For simulators without an interval view (physics scenes) the ensemble's sampled
//! instances are filtered point by point instead.
//!
//! Under Gaussian noise ([`prune_with`] with [`NoiseModel::Gaussian`]) the tolerance is k·σ at a
//! stated confidence and a second, joint test bounds the sum of the residuals (see
//! [`super::noise`]); the true parameter then survives with that probability rather than surely.
//!
//! An observation matches a prediction when every next-state variable is within
//! `noise · (1 + 1e-9) + 1e-12 · (1 + |observed|)` — the declared noise plus a few ulps of slack
//! for the rounding of the generator and the simulator.

use super::noise::{GaussianNoise, NoiseModel};
use super::Observation;
use crate::ensemble::{sampling, SamplingError};
use crate::expr::{widest_relative, Interval};
use crate::sim::{IntervalSimulator, Simulator};
use safespec_lang::model::Model;
use thiserror::Error;

/// Why pruning failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PruneError {
    /// No plausible parameter explains this observation together with the earlier ones.
    #[error("observation {index} ({values}) contradicts the model: no parameter value in {region} predicts it within the observation noise {noise}")]
    Contradiction {
        /// 1-based position in the observation list.
        index: usize,
        /// Its line in the file.
        line: usize,
        /// The observation, rendered `x=…, u=… → x_next=…`.
        values: String,
        /// The plausible region before it.
        region: String,
        /// The declared noise.
        noise: f64,
    },
    /// Instances could not be re-sampled.
    #[error(transparent)]
    Sampling(#[from] SamplingError),
    /// The noise model is unusable.
    #[error("{0}")]
    Noise(String),
}

/// How the plausible set was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PruneMethod {
    /// A box narrowed by interval arithmetic, instances re-sampled inside it.
    Box,
    /// Point checks of the sampled instances (no interval view available).
    Instances,
}

/// The plausible parameter set after pruning.
#[derive(Debug, Clone, PartialEq)]
pub struct Pruned {
    /// Bounding box of the plausible set, per parameter.
    pub bounds: Vec<Interval>,
    /// Plausible instances.
    pub instances: Vec<Vec<f64>>,
    /// How it was computed.
    pub method: PruneMethod,
    /// Observations used.
    pub observations: usize,
}

/// Limits of the box narrowing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PruneLimits {
    /// Sub-boxes with every side below this fraction of the starting box are kept as they are.
    pub min_rel_width: f64,
    /// At most this many interval evaluations per observation (the rest is kept).
    pub budget: usize,
}

impl Default for PruneLimits {
    fn default() -> Self {
        PruneLimits { min_rel_width: 1e-7, budget: 8192 }
    }
}

fn tolerance(noise: f64, observed: f64) -> f64 {
    noise * (1.0 + 1e-9) + 1e-12 * (1.0 + observed.abs())
}

/// Whether the point simulator with `params` reproduces `o` within `noise`.
pub fn consistent(sim: &dyn Simulator, o: &Observation, params: &[f64], noise: f64) -> bool {
    sim.step(&o.state, &o.action, params).is_ok_and(|out| out.next.iter().zip(&o.next).all(|(p, y)| (p - y).abs() <= tolerance(noise, *y)))
}

/// Narrow `bounds` by one observation; `None` when no parameter in `bounds` explains it.
pub fn narrow(
    isim: &dyn IntervalSimulator,
    o: &Observation,
    bounds: &[Interval],
    noise: f64,
    limits: PruneLimits,
) -> Option<Vec<Interval>> {
    let s: Vec<Interval> = o.state.iter().map(|v| Interval::point(*v)).collect();
    let a: Vec<Interval> = o.action.iter().map(|v| Interval::point(*v)).collect();
    let target: Vec<Interval> = o.next.iter().map(|y| Interval { lo: y - tolerance(noise, *y), hi: y + tolerance(noise, *y) }).collect();
    bisect_hull(bounds, limits, |b| {
        let nb = isim.next_box(&s, &a, b);
        if nb.as_ref().is_some_and(|nb| nb.iter().zip(&target).any(|(n, t)| n.hi < t.lo || n.lo > t.hi)) {
            return Some(false);
        }
        // Every parameter in `b` explains the observation: keep it whole, no need to split.
        nb.as_ref().is_some_and(|nb| nb.iter().zip(&target).all(|(n, t)| t.encloses(n))).then_some(true)
    })
}

/// Branch and bound over sub-boxes of `bounds`: `test` drops a box (`Some(false)`), keeps it
/// whole (`Some(true)`) or leaves it undecided (`None`), and undecided boxes are split along
/// their relatively widest axis until `limits` stop it (then kept, cautiously). Returns the hull
/// of the kept boxes; `None` when every box was dropped.
fn bisect_hull(bounds: &[Interval], limits: PruneLimits, mut test: impl FnMut(&[Interval]) -> Option<bool>) -> Option<Vec<Interval>> {
    let widths: Vec<f64> = bounds.iter().map(Interval::width).collect();
    let mut hull: Option<Vec<Interval>> = None;
    let mut stack = vec![bounds.to_vec()];
    let mut spent = 0usize;
    while let Some(b) = stack.pop() {
        if hull.as_ref().is_some_and(|h| h.iter().zip(&b).all(|(h, x)| h.encloses(x))) {
            continue;
        }
        spent += 1;
        let verdict = test(&b);
        if verdict == Some(false) {
            continue;
        }
        let widest = widest_relative(&b, &widths);
        match widest {
            Some((i, rel)) if verdict.is_none() && rel > limits.min_rel_width && spent < limits.budget => {
                let Some((l, r)) = b.get(i).map(Interval::split) else { continue };
                let mut left = b.clone();
                let mut right = b;
                if let (Some(x), Some(y)) = (left.get_mut(i), right.get_mut(i)) {
                    *x = l;
                    *y = r;
                }
                stack.push(right);
                stack.push(left);
            }
            _ => {
                hull = Some(match hull {
                    None => b,
                    Some(h) => h.iter().zip(&b).map(|(p, q)| p.hull(q)).collect(),
                });
            }
        }
    }
    hull
}

fn render(o: &Observation, sim: &dyn Simulator) -> String {
    let mut parts: Vec<String> = Vec::new();
    for (n, v) in sim.state_names().iter().zip(&o.state) {
        parts.push(format!("{n}={v}"));
    }
    for (n, v) in sim.action_names().iter().zip(&o.action) {
        parts.push(format!("{n}={v}"));
    }
    let next: Vec<String> = sim.state_names().iter().zip(&o.next).map(|(n, v)| format!("{}={v}", super::next_column(n))).collect();
    format!("{} -> {}", parts.join(", "), next.join(", "))
}

fn render_box(sim: &dyn Simulator, b: &[Interval]) -> String {
    let v: Vec<String> = sim.param_names().iter().zip(b).map(|(n, i)| format!("{n} in [{}, {}]", i.lo, i.hi)).collect();
    if v.is_empty() {
        "the model (it has no parameters)".into()
    } else {
        v.join(", ")
    }
}

/// The residual-sum test of a Gaussian noise model over a parameter box: `Some(false)` when
/// every parameter in `b` fails it for some state variable (drop the box), `Some(true)` when
/// every parameter passes it (and the per-observation test) for every variable, `None` when
/// undecided.
fn sum_test(isim: &dyn IntervalSimulator, obs: &[Observation], b: &[Interval], g: &GaussianNoise) -> Option<bool> {
    let dims = obs.first().map_or(0, |o| o.next.len());
    let mut lo = vec![0.0; dims];
    let mut hi = vec![0.0; dims];
    let single = g.single_tolerance();
    let mut all_inside = true;
    for o in obs {
        let s: Vec<Interval> = o.state.iter().map(|v| Interval::point(*v)).collect();
        let a: Vec<Interval> = o.action.iter().map(|v| Interval::point(*v)).collect();
        let Some(nb) = isim.next_box(&s, &a, b) else {
            // Cannot evaluate somewhere in the box: no residual bound from this observation.
            for (l, h) in lo.iter_mut().zip(hi.iter_mut()) {
                *l = f64::NEG_INFINITY;
                *h = f64::INFINITY;
            }
            all_inside = false;
            continue;
        };
        for (j, (n, y)) in nb.iter().zip(&o.next).enumerate() {
            // residual y − f(θ) over the box: [y − n.hi, y − n.lo].
            if let (Some(l), Some(h)) = (lo.get_mut(j), hi.get_mut(j)) {
                *l += y - n.hi;
                *h += y - n.lo;
            }
            if (y - n.lo).abs().max((y - n.hi).abs()) > tolerance(single, *y) {
                all_inside = false;
            }
        }
    }
    let t = g.sum_tolerance(obs.len());
    let slack = |v: f64| tolerance(t, v);
    if lo.iter().zip(&hi).any(|(l, h)| *l > slack(*l) || *h < -slack(*h)) {
        return Some(false);
    }
    if all_inside && lo.iter().zip(&hi).all(|(l, h)| *l >= -t && *h <= t) {
        return Some(true);
    }
    None
}

/// Narrow `bounds` by the residual-sum test of `g` over all `obs` jointly (bisection as in
/// [`narrow`]); `None` when no parameter in `bounds` passes it.
pub fn narrow_sum(
    isim: &dyn IntervalSimulator,
    obs: &[Observation],
    bounds: &[Interval],
    g: &GaussianNoise,
    limits: PruneLimits,
) -> Option<Vec<Interval>> {
    if obs.is_empty() {
        return Some(bounds.to_vec());
    }
    bisect_hull(bounds, limits, |b| sum_test(isim, obs, b, g))
}

/// Whether the point simulator with `params` passes both tests of `g` on `obs`.
pub fn consistent_gaussian(sim: &dyn Simulator, obs: &[Observation], params: &[f64], g: &GaussianNoise) -> bool {
    let single = g.single_tolerance();
    let mut sums: Vec<f64> = Vec::new();
    for o in obs {
        let Ok(out) = sim.step(&o.state, &o.action, params) else { return false };
        if sums.is_empty() {
            sums = vec![0.0; out.next.len()];
        }
        for ((p, y), s) in out.next.iter().zip(&o.next).zip(sums.iter_mut()) {
            if (p - y).abs() > tolerance(single, *y) {
                return false;
            }
            *s += y - p;
        }
    }
    let t = g.sum_tolerance(obs.len());
    sums.iter().all(|s| s.abs() <= tolerance(t, *s))
}

/// The plausible set of `model`'s parameters given `observations`, starting from `bounds`
/// (normally the declared ranges), under the spec's bounded `observation_noise`.
pub fn prune(sim: &dyn Simulator, model: &Model, bounds: &[Interval], observations: &[Observation]) -> Result<Pruned, PruneError> {
    prune_with(sim, model, bounds, observations, &NoiseModel::Bounded(model.ensemble.observation_noise))
}

/// [`prune`] under an explicit noise model. For [`NoiseModel::Gaussian`], each observation is
/// first applied on its own with the tolerance k·σ, then the box is narrowed by the
/// residual-sum test of the observations seen so far, after each one (every prefix is one test
/// of the union bound in [`super::noise`]).
pub fn prune_with(
    sim: &dyn Simulator,
    model: &Model,
    bounds: &[Interval],
    observations: &[Observation],
    noise_model: &NoiseModel,
) -> Result<Pruned, PruneError> {
    let noise = noise_model.single_tolerance();
    let gaussian = match noise_model {
        NoiseModel::Gaussian(g) => {
            g.validate().map_err(|e| PruneError::Noise(e.to_string()))?;
            Some(*g)
        }
        NoiseModel::Bounded(_) => None,
    };
    let contradiction = |k: usize, o: &Observation, region: String| PruneError::Contradiction {
        index: k + 1,
        line: o.line,
        values: render(o, sim),
        region,
        noise,
    };
    if let Some(isim) = sim.interval() {
        let mut b = bounds.to_vec();
        for (k, o) in observations.iter().enumerate() {
            b = narrow(isim, o, &b, noise, PruneLimits::default()).ok_or_else(|| contradiction(k, o, render_box(sim, &b)))?;
            if let (Some(g), Some(seen)) = (&gaussian, observations.get(..=k)) {
                b = narrow_sum(isim, seen, &b, g, PruneLimits { budget: 2048, ..PruneLimits::default() })
                    .ok_or_else(|| contradiction(k, o, render_box(sim, &b)))?;
            }
        }
        let instances = sampling::model_instances(&model.ensemble, &b)?;
        return Ok(Pruned { bounds: b, instances, method: PruneMethod::Box, observations: observations.len() });
    }
    let mut instances = sampling::model_instances(&model.ensemble, bounds)?;
    for (k, o) in observations.iter().enumerate() {
        let n = instances.len();
        match (&gaussian, observations.get(..=k)) {
            (Some(g), Some(seen)) => instances.retain(|p| consistent_gaussian(sim, seen, p, g)),
            _ => instances.retain(|p| consistent(sim, o, p, noise)),
        }
        if instances.is_empty() {
            return Err(contradiction(k, o, format!("any of the {n} remaining instances")));
        }
    }
    let bounds = bounding_box(&instances).unwrap_or_else(|| bounds.to_vec());
    Ok(Pruned { bounds, instances, method: PruneMethod::Instances, observations: observations.len() })
}

/// The bounding box of a non-empty set of points.
pub fn bounding_box(points: &[Vec<f64>]) -> Option<Vec<Interval>> {
    let first = points.first()?;
    Some(
        (0..first.len())
            .map(|i| {
                let vals = points.iter().filter_map(|p| p.get(i).copied());
                let lo = vals.clone().fold(f64::INFINITY, f64::min);
                let hi = vals.fold(f64::NEG_INFINITY, f64::max);
                Interval::new(lo, hi)
            })
            .collect(),
    )
}
