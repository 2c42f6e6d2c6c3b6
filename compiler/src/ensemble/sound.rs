//! The `sound` verdict: decide a step's safety for *every* parameter value in a box by interval
//! arithmetic with bisection. Each sub-box ends proven safe, proven unsafe (then a concrete
//! witness is returned), or too small / over budget — which counts as unsafe (cautious).

use crate::expr::{widest_relative, Interval};
use crate::sim::{BoxSafety, IntervalSimulator, Simulator};

/// Limits of the bisection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoundLimits {
    /// Stop splitting a parameter box once every side is below this fraction of the original.
    pub min_rel_width: f64,
    /// At most this many interval evaluations per decision.
    pub budget: usize,
}

impl Default for SoundLimits {
    fn default() -> Self {
        SoundLimits { min_rel_width: 1e-6, budget: 4096 }
    }
}

/// The outcome of a sound decision.
#[derive(Debug, Clone, PartialEq)]
pub enum SoundVerdict {
    /// Proven safe for every parameter value in the box (and every action in the action box).
    Safe,
    /// Unsafe: a concrete witness (parameters, action) that the point simulator calls unsafe or
    /// cannot simulate, or the midpoint of a sub-box proven unsafe everywhere.
    Unsafe {
        /// Witness parameter values.
        params: Vec<f64>,
        /// Witness action.
        action: Vec<f64>,
        /// True when a whole parameter sub-box is proven unsafe for *every* action in the box.
        everywhere: bool,
    },
    /// Neither proven: treated as unsafe. Carries the undecided sub-box.
    Unknown {
        /// The parameter sub-box that could not be decided.
        params: Vec<Interval>,
    },
}

impl SoundVerdict {
    /// Only [`SoundVerdict::Safe`] is safe.
    pub fn is_safe(&self) -> bool {
        matches!(self, SoundVerdict::Safe)
    }
}

fn mids(b: &[Interval]) -> Vec<f64> {
    b.iter().map(Interval::mid).collect()
}

/// Decide safety of `state` under every action in `action` and every parameter in `bounds`.
pub fn decide(
    isim: &dyn IntervalSimulator,
    sim: &dyn Simulator,
    state: &[f64],
    action: &[Interval],
    bounds: &[Interval],
    limits: SoundLimits,
) -> SoundVerdict {
    let s: Vec<Interval> = state.iter().map(|v| Interval::point(*v)).collect();
    let widths: Vec<f64> = bounds.iter().map(Interval::width).collect();
    let mut stack = vec![bounds.to_vec()];
    let mut spent = 0usize;
    while let Some(b) = stack.pop() {
        spent += 1;
        match isim.classify(&s, action, &b) {
            BoxSafety::Safe => continue,
            BoxSafety::Unsafe => return SoundVerdict::Unsafe { params: mids(&b), action: mids(action), everywhere: true },
            BoxSafety::Unknown => {}
        }
        let (p, a) = (mids(&b), mids(action));
        if !sim.step(state, &a, &p).map(|o| o.is_safe()).unwrap_or(false) {
            return SoundVerdict::Unsafe { params: p, action: a, everywhere: false };
        }
        // Split the widest side relative to the original box.
        let widest = widest_relative(&b, &widths);
        let Some((i, rel)) = widest else { return SoundVerdict::Unknown { params: b } };
        if rel <= limits.min_rel_width || spent >= limits.budget {
            return SoundVerdict::Unknown { params: b };
        }
        let Some(side) = b.get(i) else { return SoundVerdict::Unknown { params: b } };
        let (l, r) = side.split();
        let mut left = b.clone();
        let mut right = b;
        if let (Some(x), Some(y)) = (left.get_mut(i), right.get_mut(i)) {
            *x = l;
            *y = r;
        }
        stack.push(right);
        stack.push(left);
    }
    SoundVerdict::Safe
}
