//! A component's Bellman equations packed for fast Gauss–Seidel sweeps.
//!
//! Sweeping a large component through the MDP's own arrays costs an indirection per
//! transition (representative, then value) and, once the sweep order follows the values rather
//! than the state numbering, a cache miss per state. [`Packed`] copies the component once per
//! sweep order: nodes stored in sweep order, successors inside the component renumbered to
//! their positions, and the (fixed) contribution of successors outside the component folded
//! into one constant per choice, separately for the lower and the upper bounds. A sweep then
//! reads its arrays front to back and only the value vectors are accessed at random.
//!
//! The packed layout is checked once when it is built ([`Packed::validate`], in debug builds)
//! and the sweep kernel indexes it directly.

use crate::invariant::{self, IndexError};
use crate::rounding;

/// One component in sweep order.
#[derive(Default)]
pub struct Packed {
    /// Node index (into the component's node list) at each position.
    pub node_at: Vec<u32>,
    /// MDP state of the node at each position.
    state_at: Vec<u32>,
    /// Maximise (else minimise) over choices.
    maximise: bool,
    /// Largest value any position may take (1 for probabilities).
    cap: f64,
    /// Per position, the first packed choice; one extra entry at the end.
    choice_start: Vec<u32>,
    /// Per packed choice, the MDP choice it copies.
    pub choice_id: Vec<u32>,
    /// Per packed choice, the first packed transition; one extra entry at the end.
    trans_start: Vec<u32>,
    /// Per packed choice, its cost plus the exits' contribution at their lower bounds.
    exit_lo: Vec<f64>,
    /// Per packed choice, its cost plus the exits' contribution at their upper bounds.
    exit_hi: Vec<f64>,
    /// Per packed transition, the successor's position.
    succ: Vec<u32>,
    /// Per packed transition, its probability.
    prob: Vec<f64>,
    /// Per packed choice, the number of terms of its value (cost, exits, inner successors),
    /// which bounds the rounding error of its evaluation.
    terms: Vec<u32>,
}

/// What one sweep changed.
#[derive(Debug, Clone, Copy, Default)]
pub struct SweepStats {
    /// Largest increase of a value.
    pub delta: f64,
    /// Largest value after the sweep.
    pub max: f64,
}

/// Builder input for one node: its choices, each as (MDP choice id, cost, transitions), where a
/// transition is either `Ok(position)` inside the component or `Err((lo, hi))`, the exit's
/// fixed lower and upper values.
pub type NodeChoices = Vec<(u32, f64, Vec<(Result<u32, (f64, f64)>, f64)>)>;

impl Packed {
    /// Pack nodes given in sweep order; `node_at[p]` is the node at position `p`, `state_at[p]`
    /// its MDP state and `choices(p)` its choices. Values are optimised in direction
    /// `maximise` and never exceed `cap`.
    ///
    /// Every node needs at least one choice and every inner successor must be a position.
    /// Offsets are `u32`: a packed component has fewer transitions than its MDP, whose
    /// offsets are `u32`.
    pub fn new(node_at: Vec<u32>, state_at: Vec<u32>, maximise: bool, cap: f64, mut choices: impl FnMut(usize) -> NodeChoices) -> Packed {
        let k = node_at.len();
        let mut p = Packed {
            node_at,
            state_at,
            maximise,
            cap,
            choice_start: Vec::with_capacity(k + 1),
            choice_id: Vec::new(),
            trans_start: Vec::new(),
            exit_lo: Vec::new(),
            exit_hi: Vec::new(),
            succ: Vec::new(),
            prob: Vec::new(),
            terms: Vec::new(),
        };
        for pos in 0..k {
            p.choice_start.push(p.choice_id.len() as u32);
            for (id, cost, trans) in choices(pos) {
                p.choice_id.push(id);
                p.trans_start.push(p.succ.len() as u32);
                let (mut lo, mut hi) = (cost, cost);
                p.terms.push(trans.len() as u32 + 1);
                for (t, pr) in trans {
                    match t {
                        Ok(j) => {
                            p.succ.push(j);
                            p.prob.push(pr);
                        }
                        Err((l, h)) => {
                            lo += pr * l;
                            hi += pr * h;
                        }
                    }
                }
                p.exit_lo.push(lo);
                p.exit_hi.push(hi);
            }
        }
        p.choice_start.push(p.choice_id.len() as u32);
        p.trans_start.push(p.succ.len() as u32);
        debug_assert_eq!(p.validate(), Ok(()));
        p
    }

    /// Check the layout: one state per position, per-position choice offsets (from 0,
    /// non-decreasing, ending at the number of choices) with at least one choice each,
    /// per-choice transition offsets (likewise), the per-choice and per-transition arrays of
    /// matching length, and every successor a position.
    pub fn validate(&self) -> Result<(), IndexError> {
        const S: &str = "packed sweep";
        let (k, choices) = (self.len(), self.choice_id.len());
        invariant::length(S, "state_at", self.state_at.len(), k)?;
        invariant::offsets(S, "choice_start", &self.choice_start, k, choices)?;
        if let Some(at) = self.choice_start.windows(2).position(|w| matches!(w, [a, b] if a == b)) {
            return Err(IndexError::Offsets { structure: S, array: "choice_start (a position without a choice)", at });
        }
        invariant::offsets(S, "trans_start", &self.trans_start, choices, self.succ.len())?;
        invariant::length(S, "exit_lo", self.exit_lo.len(), choices)?;
        invariant::length(S, "exit_hi", self.exit_hi.len(), choices)?;
        invariant::length(S, "prob", self.prob.len(), self.succ.len())?;
        invariant::length(S, "terms", self.terms.len(), choices)?;
        invariant::indices(S, "succ", &self.succ, k)
    }

    /// Number of positions.
    pub fn len(&self) -> usize {
        self.node_at.len()
    }

    /// Whether there are no positions.
    pub fn is_empty(&self) -> bool {
        self.node_at.is_empty()
    }

    #[expect(clippy::indexing_slicing, reason = "offsets checked by Packed::validate; i < rows")]
    fn range(v: &[u32], i: usize) -> std::ops::Range<usize> {
        v[i] as usize..v[i + 1] as usize
    }

    /// The value of packed choice `c` on values `x` (by position), with exits at `lower`
    /// (`upper` when `hi`), rounded outward: down for the lower bound, up for the upper bound
    /// ([`rounding`]), so that it bounds the exact value of the choice on `x`.
    #[expect(clippy::indexing_slicing, reason = "layout checked by Packed::validate; x has one value per position")]
    fn choice_value(&self, c: usize, x: &[f64], hi: bool) -> f64 {
        let base = if hi { &self.exit_hi } else { &self.exit_lo };
        let mut v = base[c];
        let r = Self::range(&self.trans_start, c);
        for (&j, &p) in self.succ[r.clone()].iter().zip(&self.prob[r]) {
            v += p * x[j as usize];
        }
        let n = self.terms[c] as usize;
        if hi {
            rounding::up(v, n)
        } else {
            rounding::down(v, n)
        }
    }

    /// The optimal value at `pos` on values `x` (exits at their upper bounds when `hi`), each
    /// choice rounded outward ([`Packed::choice_value`]), and its packed choice; the first
    /// optimal choice wins ties.
    fn best_choice(&self, pos: usize, x: &[f64], hi: bool) -> (f64, usize) {
        // Every position has a choice (Packed::validate): start from the first.
        let choices = Self::range(&self.choice_start, pos);
        let mut best = (self.choice_value(choices.start, x, hi), choices.start);
        for c in choices.skip(1) {
            let v = self.choice_value(c, x, hi);
            if if self.maximise { v > best.0 } else { v < best.0 } {
                best = (v, c);
            }
        }
        best
    }

    /// The values of `v` (indexed by state, one per MDP state) in position order.
    #[expect(clippy::indexing_slicing, reason = "positions hold MDP states; v has one entry per state")]
    pub fn gather<T: Copy>(&self, v: &[T]) -> Vec<T> {
        self.state_at.iter().map(|&s| v[s as usize]).collect()
    }

    /// Write `x` (in position order) back into `v` (indexed by state, one per MDP state).
    #[expect(clippy::indexing_slicing, reason = "positions hold MDP states; v has one entry per state")]
    pub fn scatter<T: Copy>(&self, x: &[T], v: &mut [T]) {
        debug_assert_eq!(x.len(), self.len());
        for (&s, &value) in self.state_at.iter().zip(x) {
            v[s as usize] = value;
        }
    }

    /// One Gauss–Seidel sweep of `x = opt_c (b_c + Σ P x)` for the lower bound (exits at
    /// their lower bounds; a value never decreases) or, with `hi`, the upper bound (exits at
    /// their upper bounds; a value never increases and stays at least `floor`, the lower
    /// bound). Every choice value is rounded outward, so a sweep from a proven lower (upper)
    /// bound of the least fixpoint yields one again: by induction each new value is at most
    /// (at least) the exact Bellman update of values that are themselves bounds. Values stay within `[0, cap]`. Records the optimal MDP choice per position in
    /// `policy` when given.
    ///
    /// `x`, `floor` and `policy` have one entry per position.
    #[expect(clippy::indexing_slicing, reason = "layout checked by Packed::validate; the vectors have one entry per position")]
    pub fn sweep(&self, x: &mut [f64], hi: bool, floor: Option<&[f64]>, mut policy: Option<&mut [u32]>) -> SweepStats {
        debug_assert_eq!(x.len(), self.len());
        let mut stats = SweepStats::default();
        for pos in 0..self.len() {
            let (v, c) = self.best_choice(pos, x, hi);
            let old = x[pos];
            let v = if hi { v.min(old) } else { v.max(old) };
            // Without a floor, values are probabilities or costs: at least 0.
            let lo = floor.map_or(0.0, |f| f[pos]);
            let v = v.min(self.cap).max(lo);
            stats.delta = stats.delta.max(v - old);
            stats.max = stats.max.max(v);
            x[pos] = v;
            if let Some(pol) = policy.as_deref_mut() {
                pol[pos] = self.choice_id[c];
            }
        }
        stats
    }

    /// Optimistic value iteration's verification on the packed copy (Hartmanns & Kaminski
    /// 2020): guess `hi` just above the lower bound `lo` (relative `eps`, never above the
    /// known `hi`), then sweep `hi ← T(hi)` with every choice rounded up. A sweep in which no
    /// value rises proves `T(U) ≤ U`, so `U` bounds the least fixpoint from above
    /// (Knaster–Tarski); then `hi` keeps the new bounds (never above the old ones) and the
    /// result is whether every position `met` its lower bound. Otherwise, after `max_sweeps`
    /// sweeps, after 16 sweeps without a new low in the number of rising values, or at once
    /// when an exit's upper bound is infinite, `hi` is restored and the result is false.
    #[expect(clippy::indexing_slicing, reason = "layout checked by Packed::validate; the vectors have one entry per position")]
    pub fn optimistic(&self, lo: &[f64], hi: &mut [f64], eps: f64, max_sweeps: u64, met: impl Fn(f64, f64) -> bool) -> bool {
        debug_assert_eq!(lo.len(), self.len());
        // An exit without a finite upper bound makes every guess fail: don't try.
        if self.exit_hi.iter().any(|v| !v.is_finite()) {
            return false;
        }
        let saved = hi.to_vec();
        for (h, &l) in hi.iter_mut().zip(lo) {
            *h = (l + eps * l + 1e-15).min(*h).max(l);
        }
        // Positions that rose in the sweep with the fewest so far, and when that was: a guess
        // whose rising set stops shrinking for `STALL` sweeps is given up early.
        const STALL: u64 = 16;
        let (mut fewest, mut fewest_at) = (usize::MAX, 0u64);
        for sweep in 0..max_sweeps {
            let (mut all_met, mut rising) = (true, 0usize);
            for pos in 0..self.len() {
                let (best, _) = self.best_choice(pos, hi, true);
                rising += usize::from(best > hi[pos]);
                all_met &= met(lo[pos], best);
                hi[pos] = best;
            }
            if rising == 0 {
                for ((h, &old), &l) in hi.iter_mut().zip(&saved).zip(lo) {
                    *h = h.min(old).max(l);
                }
                return all_met;
            }
            if rising < fewest {
                (fewest, fewest_at) = (rising, sweep);
            } else if sweep - fewest_at >= STALL {
                break;
            }
        }
        hi.copy_from_slice(&saved);
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two positions: 0 moves to 1 with 0.5 and to an exit valued [0.2, 0.4] with 0.5; 1 has
    /// a choice staying in 1 with 0.5 and exiting to [1, 1] with 0.5, and a worse one.
    fn small() -> Packed {
        Packed::new(vec![0, 1], vec![5, 7], true, 1.0, |p| match p {
            0 => vec![(10, 0.0, vec![(Ok(1), 0.5), (Err((0.2, 0.4)), 0.5)])],
            _ => vec![(20, 0.0, vec![(Ok(1), 0.5), (Err((1.0, 1.0)), 0.5)]), (21, 0.0, vec![(Err((0.0, 0.0)), 1.0)])],
        })
    }

    #[test]
    fn sweeps_converge_to_the_fixpoint_of_each_bound() {
        let p = small();
        let mut lo = vec![0.0; 2];
        let mut pol = vec![0u32; 2];
        for _ in 0..200 {
            p.sweep(&mut lo, false, None, Some(&mut pol));
        }
        // x1 = 0.5 x1 + 0.5 -> 1; x0 = 0.5 x1 + 0.5 * 0.2 = 0.6.
        assert!((lo[1] - 1.0).abs() < 1e-12 && (lo[0] - 0.6).abs() < 1e-12, "{lo:?}");
        assert_eq!(pol, vec![10, 20]);
        let mut hi = vec![1.0; 2];
        for _ in 0..200 {
            p.sweep(&mut hi, true, Some(&lo), None);
        }
        assert!((hi[0] - 0.7).abs() < 1e-12, "{hi:?}");
    }

    /// A reward chain: position 0 costs 1 and moves to 1 or exits (to 0) with 1/2 each;
    /// position 1 costs 2 and returns to 0 or exits (to `exit`) with 1/2 each. Exact values:
    /// x0 = 1 + x1/2, x1 = 2 + x0/2 + exit/2, so x0 = (8 + exit)/3, x1 = (10 + 2·exit)/3.
    fn reward_chain(exit: f64) -> Packed {
        Packed::new(vec![0, 1], vec![0, 1], true, f64::INFINITY, move |p| match p {
            0 => vec![(0, 1.0, vec![(Ok(1), 0.5), (Err((0.0, 0.0)), 0.5)])],
            _ => vec![(1, 2.0, vec![(Ok(0), 0.5), (Err((exit, exit)), 0.5)])],
        })
    }

    #[test]
    fn an_optimistic_guess_bounds_the_value_from_above_or_fails() {
        let eps = 1e-6;
        let met = |l: f64, h: f64| h.is_finite() && h - l <= eps * (h + l);
        let p = reward_chain(3.0);
        let exact = [11.0 / 3.0, 16.0 / 3.0];
        // A lower bound still far from the value: the bounds cannot meet; whatever the
        // sweeps left in `hi` is still an upper bound.
        let far = vec![1.0, 1.0];
        let mut hi = vec![f64::INFINITY; 2];
        assert!(!p.optimistic(&far, &mut hi, eps, 256, met));
        assert!(hi.iter().zip(exact).all(|(&h, e)| h >= e), "{hi:?}");
        // Too few sweeps to get anywhere: the bounds are restored.
        let mut hi = vec![f64::INFINITY; 2];
        assert!(!p.optimistic(&far, &mut hi, eps, 1, met));
        assert_eq!(hi, vec![f64::INFINITY; 2]);
        let mut hi = vec![f64::INFINITY; 2];
        // A converged lower bound: the guess passes and bounds the exact values.
        let mut lo = vec![0.0; 2];
        for _ in 0..200 {
            p.sweep(&mut lo, false, None, None);
        }
        assert!(p.optimistic(&lo, &mut hi, eps, 256, met), "{lo:?} {hi:?}");
        for i in 0..2 {
            assert!(lo[i] <= exact[i] && exact[i] <= hi[i] && met(lo[i], hi[i]), "{i}: [{}, {}]", lo[i], hi[i]);
        }
        // An exit without a finite upper bound: never verified.
        let p = reward_chain(f64::INFINITY);
        let mut hi = vec![f64::INFINITY; 2];
        assert!(!p.optimistic(&lo, &mut hi, eps, 256, met));
    }

    #[test]
    fn monotone_sweeps_never_move_the_wrong_way() {
        let p = small();
        let mut lo = vec![0.9, 1.0];
        p.sweep(&mut lo, false, None, None);
        assert!(lo[0] >= 0.9);
        let mut hi = vec![0.1, 0.2];
        p.sweep(&mut hi, true, None, None);
        assert!(hi[0] <= 0.1 && hi[1] <= 0.2);
    }

    #[test]
    fn a_broken_layout_is_named() {
        let mut p = small();
        assert_eq!(p.validate(), Ok(()));
        p.succ[0] = 2;
        assert!(matches!(p.validate(), Err(IndexError::Index { array: "succ", value: 2, .. })));
        let mut p = small();
        p.choice_start[1] = 0;
        assert!(matches!(p.validate(), Err(IndexError::Offsets { .. })));
        let mut p = small();
        p.prob.pop();
        assert!(matches!(p.validate(), Err(IndexError::Length { array: "prob", .. })));
    }

    #[test]
    fn gather_and_scatter_follow_the_states() {
        let p = small();
        let v: Vec<f64> = (0..8).map(f64::from).collect();
        assert_eq!(p.gather(&v), vec![5.0, 7.0]);
        let mut w = vec![0.0; 8];
        p.scatter(&[1.5, 2.5], &mut w);
        assert_eq!((w[5], w[7], w.iter().sum::<f64>()), (1.5, 2.5, 4.0));
    }
}
