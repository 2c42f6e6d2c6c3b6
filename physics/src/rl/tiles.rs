//! The Q-function approximator: tile coding (Sutton & Barto, ch. 9.5) over pairs of scalar
//! features, one weight table per configuration.
//!
//! # Why tile coding
//! The agent sees a dozen numbers (binned elevation, pitch, configuration) and has a few
//! thousand decisions to learn from; tile coding is linear in its weights (a Q-learning update
//! touches a handful of them and cannot diverge the way a neural net can on so little data),
//! generalises locally (nearby terrain shares tiles, far terrain does not interfere) and is
//! deterministic and cheap. Pairs rather than the full vector keep the table small: each
//! [`PAIRS`] entry is a 2-D grid of [`CELLS`]² cells, laid [`TILINGS`] times with offsets of
//! 1/[`TILINGS`] cell along the diagonal; a state activates one cell per (pair, tiling).
//! The current configuration enters as its own one-hot tiling (staying versus switching).

use safespec_compiler::rng::SplitMix64;

/// Scalar inputs of the approximator, each scaled to [0, 1] (see [`inputs`]).
pub const INPUTS: usize = 6;
/// Input pairs that get a 2-D tiling: (near, mid), (mid, far), (near, pitch), (behind, pitch),
/// (under, near), (far, pitch). Inputs: 0 behind, 1 under, 2 near ahead, 3 mid ahead, 4 far
/// ahead, 5 pitch.
pub const PAIRS: [(usize, usize); 6] = [(2, 3), (3, 4), (2, 5), (0, 5), (1, 2), (4, 5)];
/// Cells per axis of one tiling.
pub const CELLS: usize = 10;
/// Offset tilings per pair.
pub const TILINGS: usize = 4;
/// Weights per (pair, tiling): one more cell per axis for the offsets.
const PER_TILING: usize = (CELLS + 1) * (CELLS + 1);
/// Active tiles per state: pairs × tilings, plus the configuration tile.
pub const ACTIVE: usize = PAIRS.len() * TILINGS + 1;
/// Weights per action.
const PER_ACTION: usize = PAIRS.len() * TILINGS * PER_TILING + crate::traverse::N_CONFIGS;

/// The approximator's scaled inputs from the scene's features: the highest relative terrain
/// behind (bins 0–2: 0.3 m behind to the centre), under (3–5), near ahead (6–7), mid ahead
/// (8–9) and far ahead (10–11, to 0.9 m) of the body centre, over ±0.4 m, and pitch over
/// ±0.8 rad; all clamped to [0, 1].
pub fn inputs(f: &crate::traverse::Features) -> [f64; INPUTS] {
    let e = &f.elevation;
    let max = |a: usize, b: usize| e.iter().skip(a).take(b - a + 1).fold(f64::NEG_INFINITY, |m, &v| m.max(v));
    let sc = |v: f64, r: f64| ((v + r) / (2.0 * r)).clamp(0.0, 1.0);
    [sc(max(0, 2), 0.4), sc(max(3, 5), 0.4), sc(max(6, 7), 0.4), sc(max(8, 9), 0.4), sc(max(10, 11), 0.4), sc(f.pitch, 0.8)]
}

/// The active tile indices (within one action's table) of a state.
pub fn active(x: &[f64; INPUTS], config: usize) -> [usize; ACTIVE] {
    let mut out = [0; ACTIVE];
    let mut k = 0;
    for (p, &(i, j)) in PAIRS.iter().enumerate() {
        let (a, b) = (x.get(i).copied().unwrap_or(0.0), x.get(j).copied().unwrap_or(0.0));
        for t in 0..TILINGS {
            let off = t as f64 / TILINGS as f64;
            let ca = ((a * CELLS as f64 + off).floor() as usize).min(CELLS);
            let cb = ((b * CELLS as f64 + off).floor() as usize).min(CELLS);
            if let Some(slot) = out.get_mut(k) {
                *slot = (p * TILINGS + t) * PER_TILING + ca * (CELLS + 1) + cb;
            }
            k += 1;
        }
    }
    if let Some(slot) = out.get_mut(k) {
        *slot = PAIRS.len() * TILINGS * PER_TILING + config.min(crate::traverse::N_CONFIGS - 1);
    }
    out
}

/// A linear Q-function over tile features: `Q(s, a) = Σ_{active tiles} w[a][tile]`.
#[derive(Debug, Clone, PartialEq)]
pub struct QFunction {
    weights: Vec<f64>,
    actions: usize,
}

impl QFunction {
    /// All-zero weights for `actions` actions.
    pub fn new(actions: usize) -> Self {
        QFunction { weights: vec![0.0; actions * PER_ACTION], actions }
    }

    /// Number of actions.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// Q(s, a) for the active tiles of s.
    pub fn value(&self, tiles: &[usize; ACTIVE], action: usize) -> f64 {
        let base = action * PER_ACTION;
        tiles.iter().map(|&t| self.weights.get(base + t).copied().unwrap_or(0.0)).sum()
    }

    /// The largest Q(s, a) over the actions.
    pub fn max(&self, tiles: &[usize; ACTIVE]) -> f64 {
        (0..self.actions).map(|a| self.value(tiles, a)).fold(f64::NEG_INFINITY, f64::max)
    }

    /// Move Q(s, a) toward `target` by `alpha` (split over the active tiles).
    pub fn update(&mut self, tiles: &[usize; ACTIVE], action: usize, target: f64, alpha: f64) {
        let err = target - self.value(tiles, action);
        let step = alpha * err / ACTIVE as f64;
        let base = action * PER_ACTION;
        for &t in tiles {
            if let Some(w) = self.weights.get_mut(base + t) {
                *w += step;
            }
        }
    }
}

/// A small deterministic generator (the project's SplitMix64, seeded apart from the learner's
/// streams): exploration and course draws.
#[derive(Debug, Clone)]
pub struct Rng(SplitMix64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64::unmixed(seed ^ 0x5DEE_CE66_D1CE_4E5B))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in 0..n (n ≥ 1).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_are_in_range_and_distinct_per_tiling() {
        let mut rng = Rng::new(1);
        for _ in 0..500 {
            let x: [f64; INPUTS] = std::array::from_fn(|_| rng.unit() * 1.2 - 0.1);
            let x = x.map(|v| v.clamp(0.0, 1.0));
            let t = active(&x, rng.below(5));
            assert!(t.iter().all(|&i| i < PER_ACTION));
            let mut s = t.to_vec();
            s.sort_unstable();
            s.dedup();
            assert_eq!(s.len(), ACTIVE, "each tiling owns its own block");
        }
    }

    #[test]
    fn updates_move_toward_the_target_and_generalise_locally() {
        let mut q = QFunction::new(2);
        let a = active(&[0.5; INPUTS], 0);
        for _ in 0..200 {
            q.update(&a, 1, 3.0, 0.5);
        }
        assert!((q.value(&a, 1) - 3.0).abs() < 1e-6);
        assert_eq!(q.value(&a, 0), 0.0);
        let near = active(&[0.52; INPUTS], 0);
        let far = active(&[0.0; INPUTS], 0);
        assert!(q.value(&near, 1) > 1.0 && q.value(&far, 1) < q.value(&near, 1));
    }
}
