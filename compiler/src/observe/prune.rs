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
//! An observation matches a prediction when every next-state variable is within
//! `noise · (1 + 1e-9) + 1e-12 · (1 + |observed|)` — the declared noise plus a few ulps of slack
//! for the rounding of the generator and the simulator.

use super::Observation;
use crate::ensemble::{sampling, SamplingError};
use crate::expr::Interval;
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
    let widths: Vec<f64> = bounds.iter().map(Interval::width).collect();
    let mut hull: Option<Vec<Interval>> = None;
    let mut stack = vec![bounds.to_vec()];
    let mut spent = 0usize;
    while let Some(b) = stack.pop() {
        if hull.as_ref().is_some_and(|h| h.iter().zip(&b).all(|(h, x)| h.encloses(x))) {
            continue;
        }
        spent += 1;
        let nb = isim.next_box(&s, &a, &b);
        if nb.as_ref().is_some_and(|nb| nb.iter().zip(&target).any(|(n, t)| n.hi < t.lo || n.lo > t.hi)) {
            continue;
        }
        // Every parameter in `b` explains the observation: keep it whole, no need to split.
        let inside = nb.as_ref().is_some_and(|nb| nb.iter().zip(&target).all(|(n, t)| t.encloses(n)));
        let widest = b
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(i, (x, w0))| (i, if *w0 > 0.0 { x.width() / w0 } else { 0.0 }))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        match widest {
            Some((i, rel)) if !inside && rel > limits.min_rel_width && spent < limits.budget => {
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

/// The plausible set of `model`'s parameters given `observations`, starting from `bounds`
/// (normally the declared ranges).
pub fn prune(sim: &dyn Simulator, model: &Model, bounds: &[Interval], observations: &[Observation]) -> Result<Pruned, PruneError> {
    let noise = model.ensemble.observation_noise;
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
        }
        let instances = sampling::instances(&model.ensemble.sampling, &b, model.ensemble.seed)?;
        return Ok(Pruned { bounds: b, instances, method: PruneMethod::Box, observations: observations.len() });
    }
    let mut instances = sampling::instances(&model.ensemble.sampling, bounds, model.ensemble.seed)?;
    for (k, o) in observations.iter().enumerate() {
        let n = instances.len();
        instances.retain(|p| consistent(sim, o, p, noise));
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
