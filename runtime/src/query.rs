//! Safety queries on a loaded artifact: what a robot asks before it acts.
//!
//! Every answer errs on the side of "unsafe": a state outside the declared ranges, a state the
//! shield never saw, a non-finite number — none of these is ever called safe. Wrong shapes are
//! errors, not answers.

use crate::artifact::{ActionTable, Artifact, ArtifactError, InvariantTable, Safety, Shield};
use crate::svm::Svm;
use std::collections::HashMap;

/// A query the artifact cannot answer as asked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum QueryError {
    /// Wrong number of state or action values.
    Arity {
        /// What was wrong (`state` or `action`).
        what: &'static str,
        /// Values expected.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// An action index beyond the shield's action list.
    UnknownAction(usize),
    /// The query does not apply to this kind of safety function.
    Unsupported(&'static str),
}

impl std::fmt::Display for QueryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QueryError::Arity { what, expected, got } => write!(f, "{what} has {got} values, expected {expected}"),
            QueryError::UnknownAction(a) => write!(f, "action index {a} is not one of the shield's actions"),
            QueryError::Unsupported(s) => write!(f, "{s}"),
        }
    }
}

impl std::error::Error for QueryError {}

/// The safe actions of one state.
#[derive(Debug, Clone, PartialEq)]
pub enum SafeSet {
    /// Discrete: indices of the allowed actions (into [`Runtime::action_labels`]).
    Labels(Vec<usize>),
    /// One continuous action: disjoint sorted closed intervals.
    Intervals(Vec<[f64; 2]>),
}

enum Function {
    Table(ActionTable),
    Invariant(InvariantTable),
    Classifier(Box<Svm>),
    Shield { labels: Vec<String>, rows: HashMap<Vec<i64>, Vec<usize>> },
}

/// Points on the action range that [`Runtime::nearest_safe`] tries for a classifier.
const CLASSIFIER_GRID: usize = 1025;

/// A loaded artifact, ready for queries.
pub struct Runtime {
    artifact: Artifact,
    function: Function,
    /// A discrete artifact's policy: per state, action indices and their cumulative probabilities.
    policy: Option<HashMap<Vec<i64>, PolicyChoice>>,
}

/// One state's policy: action indices and their cumulative probabilities.
type PolicyChoice = (Vec<usize>, Vec<f64>);

/// The caller's random source for [`Runtime::policy_action`]: SplitMix64 from a seed, so the
/// same seed gives the same sequence of actions on every platform.
#[derive(Debug, Clone)]
pub struct PolicyRng {
    state: u64,
}

impl PolicyRng {
    /// A source seeded with `seed`.
    pub fn new(seed: u64) -> PolicyRng {
        PolicyRng { state: seed }
    }

    /// The next uniform number in `[0, 1)` (53 random bits).
    pub fn next_f64(&mut self) -> f64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        #[expect(clippy::cast_precision_loss, reason = "53 bits fit a double's mantissa exactly")]
        let x = (z >> 11) as f64;
        x / (1u64 << 53) as f64
    }
}

impl Runtime {
    /// Load and verify an artifact file (see [`Artifact::from_json`]).
    pub fn from_json(text: &str) -> Result<Runtime, ArtifactError> {
        // `Artifact::from_json` has validated the content already.
        Runtime::prepare(Artifact::from_json(text)?)
    }

    /// Wrap an artifact built in memory (validated here).
    pub fn new(artifact: Artifact) -> Result<Runtime, ArtifactError> {
        artifact.validate()?;
        Runtime::prepare(artifact)
    }

    /// Precompute the query structures of a validated artifact.
    fn prepare(artifact: Artifact) -> Result<Runtime, ArtifactError> {
        let function = match &artifact.safety {
            Safety::Table(t) => Function::Table(t.clone()),
            Safety::Invariant(t) => Function::Invariant(t.clone()),
            Safety::Classifier { model } => {
                Function::Classifier(Box::new(Svm::from_file((**model).clone()).map_err(ArtifactError::Classifier)?))
            }
            Safety::Shield(Shield { actions, states, .. }) => Function::Shield {
                labels: actions.clone(),
                rows: states
                    .iter()
                    .map(|r| (r.state.clone(), r.allowed.iter().filter_map(|a| usize::try_from(*a).ok()).collect()))
                    .collect(),
            },
        };
        let policy = match &artifact.safety {
            Safety::Shield(Shield { policy: Some(p), .. }) => Some(
                p.rows
                    .iter()
                    .map(|r| {
                        let actions = r.actions.iter().filter_map(|a| usize::try_from(*a).ok()).collect();
                        let cumulative = r
                            .probabilities
                            .iter()
                            .scan(0.0, |acc, q| {
                                *acc += q;
                                Some(*acc)
                            })
                            .collect();
                        (r.state.clone(), (actions, cumulative))
                    })
                    .collect(),
            ),
            _ => None,
        };
        Ok(Runtime { artifact, function, policy })
    }

    /// The action the artifact's policy takes in `state` (an index into
    /// [`Runtime::action_labels`]), drawn from `rng` when the policy randomises there;
    /// `None` when the policy leaves the state open (any action of
    /// [`Runtime::safe_actions`] may be taken). Every action it returns is allowed by the
    /// shield (checked when the artifact was loaded). An artifact without a policy is
    /// [`QueryError::Unsupported`].
    pub fn policy_action(&self, state: &[f64], rng: &mut PolicyRng) -> Result<Option<usize>, QueryError> {
        self.check_state(state)?;
        let Some(policy) = &self.policy else {
            return Err(QueryError::Unsupported("the artifact carries no policy (compile a discrete spec with `--policy FILE`)"));
        };
        let key: Option<Vec<i64>> = state.iter().map(|v| discrete_value(*v)).collect();
        let Some((actions, cumulative)) = key.and_then(|k| policy.get(&k)) else { return Ok(None) };
        let u = rng.next_f64();
        // The first action whose cumulative probability exceeds u; rounding leaves the last.
        let i = cumulative.iter().position(|c| u < *c).unwrap_or(actions.len().saturating_sub(1));
        Ok(actions.get(i).copied())
    }

    /// The artifact.
    pub fn artifact(&self) -> &Artifact {
        &self.artifact
    }

    /// Action labels of a discrete shield (empty otherwise).
    pub fn action_labels(&self) -> &[String] {
        match &self.function {
            Function::Shield { labels, .. } => labels,
            _ => &[],
        }
    }

    fn check_state(&self, state: &[f64]) -> Result<(), QueryError> {
        let expected = self.artifact.variables.states.len();
        if state.len() == expected {
            Ok(())
        } else {
            Err(QueryError::Arity { what: "state", expected, got: state.len() })
        }
    }

    /// Is `action` safe in `state`? Continuous specs take the action values; discrete specs one
    /// value, the action's index in [`Runtime::action_labels`].
    pub fn is_safe(&self, state: &[f64], action: &[f64]) -> Result<bool, QueryError> {
        self.check_state(state)?;
        match &self.function {
            Function::Table(t) => {
                let [a] = action else { return Err(QueryError::Arity { what: "action", expected: 1, got: action.len() }) };
                Ok(a.is_finite() && self.cell(t, state).is_some_and(|iv| iv.iter().any(|[lo, hi]| lo <= a && a <= hi)))
            }
            Function::Invariant(t) => {
                let [a] = action else { return Err(QueryError::Arity { what: "action", expected: 1, got: action.len() }) };
                let mut safe = false;
                if a.is_finite() {
                    self.for_each_element(t, state, &mut |iv| safe |= iv.iter().any(|[lo, hi]| lo <= a && a <= hi));
                }
                Ok(safe)
            }
            Function::Classifier(svm) => {
                let expected = self.artifact.variables.actions.len();
                if action.len() != expected {
                    return Err(QueryError::Arity { what: "action", expected, got: action.len() });
                }
                // Features are the state then the action; small queries use a stack buffer.
                let n = state.len() + action.len();
                let mut buf = [0.0f64; 16];
                if let Some(x) = buf.get_mut(..n) {
                    let (s, a) = x.split_at_mut(state.len());
                    s.copy_from_slice(state);
                    a.copy_from_slice(action);
                    return Ok(svm.is_safe_fast(x));
                }
                Ok(svm.is_safe_fast(&[state, action].concat()))
            }
            Function::Shield { labels, .. } => {
                let [a] = action else { return Err(QueryError::Arity { what: "action", expected: 1, got: action.len() }) };
                let idx = discrete_index(*a)
                    .filter(|i| *i < labels.len())
                    .ok_or(QueryError::UnknownAction(discrete_index(*a).unwrap_or(usize::MAX)))?;
                Ok(self.allowed(state).is_some_and(|al| al.contains(&idx)))
            }
        }
    }

    /// For a classifier: how far below its threshold the decision value lies (positive = safe
    /// side), e.g. to find the boundary; `None` for other safety functions or malformed queries.
    pub fn classifier_margin(&self, state: &[f64], action: &[f64]) -> Option<f64> {
        let Function::Classifier(svm) = &self.function else { return None };
        let d = svm.try_decision(&[state, action].concat()).ok()?;
        Some(svm.threshold() - d)
    }

    /// Batched [`Runtime::is_safe`]: `states` and `actions` are row-major, one row per query;
    /// `out` receives one answer per row.
    pub fn is_safe_batch(&self, states: &[f64], actions: &[f64], out: &mut [bool]) -> Result<(), QueryError> {
        let ds = self.artifact.variables.states.len().max(1);
        let da = match &self.function {
            Function::Classifier(_) => self.artifact.variables.actions.len().max(1),
            _ => 1,
        };
        if states.len() != out.len() * ds || actions.len() != out.len() * da {
            return Err(QueryError::Arity { what: "batch", expected: out.len() * (ds + da), got: states.len() + actions.len() });
        }
        for ((s, a), o) in states.chunks(ds).zip(actions.chunks(da)).zip(out.iter_mut()) {
            *o = self.is_safe(s, a)?;
        }
        Ok(())
    }

    /// The safe actions of `state`: allowed labels (discrete), proven intervals (action
    /// table). A classifier has no closed form; it answers with the safe points of a grid over
    /// the action range, as one-point intervals.
    pub fn safe_actions(&self, state: &[f64]) -> Result<SafeSet, QueryError> {
        self.check_state(state)?;
        match &self.function {
            Function::Table(t) => Ok(SafeSet::Intervals(self.cell(t, state).map(<[[f64; 2]]>::to_vec).unwrap_or_default())),
            Function::Invariant(t) => {
                let mut all = Vec::new();
                self.for_each_element(t, state, &mut |iv| all.extend_from_slice(iv));
                Ok(SafeSet::Intervals(union(all)))
            }
            Function::Shield { .. } => Ok(SafeSet::Labels(self.allowed(state).map(<[usize]>::to_vec).unwrap_or_default())),
            Function::Classifier(_) => {
                let grid = self.action_grid()?;
                let mut out = Vec::new();
                for a in grid {
                    if self.is_safe(state, &[a])? {
                        out.push([a, a]);
                    }
                }
                Ok(SafeSet::Intervals(out))
            }
        }
    }

    /// The safe action nearest to `proposed` (the projection a shield applies to an agent's
    /// action): `proposed` itself when it is safe, `None` when nothing is safe. Discrete specs:
    /// the proposed index if allowed, else the lowest allowed index.
    pub fn nearest_safe(&self, state: &[f64], proposed: &[f64]) -> Result<Option<Vec<f64>>, QueryError> {
        if self.is_safe(state, proposed)? {
            return Ok(Some(proposed.to_vec()));
        }
        let [p] = proposed else {
            return Err(QueryError::Unsupported("nearest_safe projects one action variable; this classifier has several"));
        };
        match self.safe_actions(state)? {
            SafeSet::Labels(l) =>
            {
                #[expect(clippy::cast_precision_loss, reason = "action indices are small")]
                Ok(l.first().map(|i| vec![*i as f64]))
            }
            SafeSet::Intervals(iv) => Ok(iv
                .iter()
                .map(|[lo, hi]| if p.is_nan() { *lo } else { p.clamp(*lo, *hi) })
                .min_by(|a, b| (a - p).abs().total_cmp(&(b - p).abs()))
                .map(|v| vec![v])),
        }
    }

    /// Batched [`Runtime::nearest_safe`] for one action variable: `None` rows have no safe action.
    pub fn nearest_safe_batch(&self, states: &[f64], proposed: &[f64]) -> Result<Vec<Option<f64>>, QueryError> {
        let ds = self.artifact.variables.states.len().max(1);
        if states.len() != proposed.len() * ds {
            return Err(QueryError::Arity { what: "batch", expected: proposed.len() * ds, got: states.len() });
        }
        states.chunks(ds).zip(proposed).map(|(s, p)| Ok(self.nearest_safe(s, &[*p])?.and_then(|v| v.first().copied()))).collect()
    }

    fn action_grid(&self) -> Result<Vec<f64>, QueryError> {
        let [r] = self.artifact.variables.actions.as_slice() else {
            return Err(QueryError::Unsupported("safe_actions of a classifier needs exactly one action variable"));
        };
        #[expect(clippy::cast_precision_loss, reason = "small grid")]
        Ok((0..CLASSIFIER_GRID).map(|k| r.lo + (r.hi - r.lo) * k as f64 / (CLASSIFIER_GRID - 1) as f64).collect())
    }

    /// The intervals of the cell holding `state`; `None` outside the state box or for NaN.
    /// A state on a cell border lies in both closed cells; either answer is proven, the lower
    /// cell is used.
    fn cell<'a>(&self, t: &'a ActionTable, state: &[f64]) -> Option<&'a [[f64; 2]]> {
        let mut idx = 0usize;
        for ((v, r), n) in state.iter().zip(&self.artifact.variables.states).zip(&t.cells_per_axis) {
            if !(r.lo <= *v && *v <= r.hi) {
                return None;
            }
            let k = cell_of(r.lo, r.hi, *n, *v)?;
            let n = usize::try_from(*n).ok()?;
            let k = usize::try_from(k).ok()?;
            idx = idx * n + k;
        }
        t.cells.get(idx).map(Vec::as_slice)
    }

    /// Call `f` with the intervals of every element of an invariant table that contains `state`
    /// (faces and both cells on a shared edge included: each element's intervals are proven for
    /// all of its closed points, so any of them is a sound answer). Nothing outside the box.
    fn for_each_element(&self, t: &InvariantTable, state: &[f64], f: &mut dyn FnMut(&[[f64; 2]])) {
        let mut ranges = Vec::with_capacity(state.len());
        let mut strides = Vec::with_capacity(state.len());
        let mut stride = 1usize;
        for ((v, r), n) in state.iter().zip(&self.artifact.variables.states).zip(&t.cells_per_axis) {
            let Ok(n) = usize::try_from(*n) else { return };
            let Some(range) = crate::grid::elements_containing(r.lo, r.hi, n, *v) else { return };
            ranges.push(range);
            strides.push(stride);
            stride = stride.saturating_mul(n + 2);
        }
        if ranges.len() != state.len() {
            return;
        }
        let mut at: Vec<usize> = ranges.iter().map(|(a, _)| *a).collect();
        loop {
            let index: usize = at.iter().zip(&strides).map(|(c, s)| c * s).sum();
            if let Some(iv) = t.elements.get(index) {
                f(iv);
            }
            let mut axis = 0;
            loop {
                let (Some(c), Some((a, b))) = (at.get_mut(axis), ranges.get(axis)) else { return };
                if *c < *b {
                    *c += 1;
                    break;
                }
                *c = *a;
                axis += 1;
            }
        }
    }

    fn allowed(&self, state: &[f64]) -> Option<&[usize]> {
        let Function::Shield { rows, .. } = &self.function else { return None };
        // Small states are keyed from a stack buffer: no allocation per query.
        let mut buf = [0i64; 16];
        if let Some(slots) = buf.get_mut(..state.len()) {
            for (slot, v) in slots.iter_mut().zip(state) {
                *slot = discrete_value(*v)?;
            }
            return rows.get(&*slots).map(Vec::as_slice);
        }
        let key: Option<Vec<i64>> = state.iter().map(|v| discrete_value(*v)).collect();
        rows.get(&key?).map(Vec::as_slice)
    }
}

/// Sorted disjoint closed intervals covering the union of `all` (overlapping or touching ones
/// joined): how the runtime answers from several elements, and how compilers store intervals.
pub fn union(mut all: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    all.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(all.len());
    for iv in all {
        match out.last_mut() {
            Some(last) if iv[0] <= last[1] => last[1] = last[1].max(iv[1]),
            _ => out.push(iv),
        }
    }
    out
}

/// `v` as an integer state value, if it is one exactly.
fn discrete_value(v: f64) -> Option<i64> {
    #[expect(clippy::cast_possible_truncation, reason = "checked to round-trip exactly")]
    let i = v as i64;
    #[expect(clippy::cast_precision_loss, reason = "checked to round-trip exactly")]
    (v.is_finite() && i as f64 == v).then_some(i)
}

fn discrete_index(v: f64) -> Option<usize> {
    discrete_value(v).and_then(|i| usize::try_from(i).ok())
}

/// The closed bounds `[a, b]` of cell `k` of `n` equal cells of `[lo, hi]`; the last cell ends
/// exactly at `hi`. Compilers prove a table cell over these very bounds.
pub fn cell_bounds(lo: f64, hi: f64, n: u32, k: u32) -> (f64, f64) {
    let w = hi - lo;
    let (nf, kf) = (f64::from(n), f64::from(k));
    let a = if k == 0 { lo } else { lo + w * kf / nf };
    let b = if k + 1 >= n { hi } else { lo + w * (kf + 1.0) / nf };
    (a, b)
}

/// The cell of `[lo, hi]` cut into `n` that contains `v` by [`cell_bounds`] (the lower one on
/// a shared border), or `None` when `v` is outside or NaN. The index is estimated arithmetically
/// and then corrected against the bounds, so rounding can never pick a cell that misses `v`.
pub fn cell_of(lo: f64, hi: f64, n: u32, v: f64) -> Option<u32> {
    if !(lo <= v && v <= hi) || n == 0 {
        return None;
    }
    let w = hi - lo;
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "clamped to [0, n - 1]")]
    let mut k = if w > 0.0 { (((v - lo) / w * f64::from(n)).ceil().max(1.0) as u32 - 1).min(n - 1) } else { 0 };
    loop {
        let (a, b) = cell_bounds(lo, hi, n, k);
        if v < a && k > 0 {
            k -= 1;
        } else if v > b && k + 1 < n {
            k += 1;
        } else {
            return (a <= v && v <= b).then_some(k);
        }
    }
}
