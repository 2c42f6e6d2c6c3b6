//! Explicit-state MDPs: the reachable state space of a checked discrete model in a compact
//! sparse form, plus its properties lowered to state sets.
//!
//! Layout (CSR twice over): the choices of state `s` are `choice_start[s]..choice_start[s+1]`;
//! the transitions of choice `c` are `trans_start[c]..trans_start[c+1]`, each a successor index
//! (`u32`) and a probability (`f64`) in two parallel arrays — 12 bytes per transition.
//! States are numbered in breadth-first discovery order from the initial states, so a given
//! model always yields the same numbering.

mod build;
pub mod expr;
pub mod interval;
mod props;
mod validate;

pub use build::{
    build, default_memory_budget, parse_bytes, set_default_limits, BuildOptions, BYTES_PER_STATE, DEFAULT_MEMORY_CAP, FALLBACK_MEMORY,
    MEMORY_FRACTION,
};
pub use props::{lower_properties, state_set, Objective, OptDir, PropertyIr, PropertyKindIr, Relation};
pub use validate::{MdpError, PROB_SLACK};

use safespec_lang::ast::Span;
use safespec_lang::eval::EvalError;

/// Marker for a choice without an action label (unlabelled command or deadlock self-loop).
pub const NO_ACTION: u32 = u32::MAX;

/// Why a model could not be turned into an explicit MDP.
#[derive(Debug, Clone, thiserror::Error)]
pub enum BuildError {
    /// The model is continuous.
    #[error("explicit-state building needs a discrete model (this spec is continuous)")]
    NotDiscrete,
    /// An expression form the builder does not compile.
    #[error("unsupported in explicit-state building: {what}")]
    Unsupported {
        /// What was found.
        what: String,
        /// Where.
        span: Span,
    },
    /// Evaluating an expression failed in a reachable state.
    #[error("{error} in state {state}")]
    Eval {
        /// The evaluation error (with its span).
        error: EvalError,
        /// The state, as `x=1, y=2`.
        state: String,
    },
    /// A branch probability outside `[0, 1]` or not finite.
    #[error("branch probability {prob} is not in [0, 1] in state {state}")]
    BadProbability {
        /// The value.
        prob: f64,
        /// The state.
        state: String,
        /// The branch.
        span: Span,
    },
    /// Branch probabilities of a command that do not sum to 1.
    #[error("branch probabilities sum to {sum}, not 1, in state {state}")]
    BadSum {
        /// The sum.
        sum: f64,
        /// The state.
        state: String,
        /// The command.
        span: Span,
    },
    /// An update leaves the variable's declared range.
    #[error("update sets {var} to {value}, outside its range, in state {state}")]
    OutOfRange {
        /// Variable name.
        var: String,
        /// The value.
        value: i64,
        /// The state.
        state: String,
        /// The update's command.
        span: Span,
    },
    /// More reachable states, or more memory, than the limits allow: building stopped.
    #[error(
        "explicit-state building stopped at a limit: {reached} states reached ({explored} fully explored), \
         about {} MiB used; limits: {limit} states, {} MiB",
        bytes >> 20,
        max_memory >> 20
    )]
    TooManyStates {
        /// The state limit.
        limit: usize,
        /// The memory limit in bytes.
        max_memory: u64,
        /// States discovered when building stopped.
        reached: usize,
        /// States whose successors had all been built.
        explored: usize,
        /// Allocated bytes when building stopped.
        bytes: u64,
    },
    /// No valuation satisfies the `init { … }` predicate.
    #[error("no state satisfies the initial-state predicate")]
    NoInitialState,
    /// A size does not fit the explicit representation (a variable range, more than 2^32 states or transitions, too many initial valuations).
    #[error("state space too large to index: {0}")]
    TooLarge(String),
    /// The built MDP breaks a structural invariant (a builder bug, never the model's fault).
    #[error("internal error: the built MDP is malformed: {0}")]
    Malformed(#[from] MdpError),
}

impl BuildError {
    /// The source location most relevant to the error, if any.
    pub fn span(&self) -> Option<Span> {
        match self {
            BuildError::Unsupported { span, .. }
            | BuildError::BadProbability { span, .. }
            | BuildError::BadSum { span, .. }
            | BuildError::OutOfRange { span, .. } => Some(*span),
            BuildError::Eval { error, .. } => Some(error.span),
            _ => None,
        }
    }
}

/// One state variable's slot in the packed state code: a bit field of `bits` bits at `shift`
/// in word `word` of the state's code.
#[derive(Debug, Clone, PartialEq)]
pub struct VarSlot {
    /// Variable name.
    pub name: String,
    /// Smallest stored value (ints: the lower bound; bools and enums: 0).
    pub lo: i64,
    /// Number of values.
    pub size: u64,
    /// The code word holding this variable.
    pub word: usize,
    /// Bit offset of the field in its word.
    pub shift: u32,
    /// Width of the field (enough for `size - 1`; 0 when the variable has one value).
    pub bits: u32,
    /// How the stored integer is shown.
    pub kind: VarKind,
}

impl VarSlot {
    fn mask(&self) -> u64 {
        if self.bits >= 64 {
            u64::MAX
        } else {
            (1u64 << self.bits) - 1
        }
    }
}

/// How a stored integer maps back to a value.
#[derive(Debug, Clone, PartialEq)]
pub enum VarKind {
    /// A bounded integer.
    Int,
    /// A boolean (0 = false).
    Bool,
    /// An enum with these variant names.
    Enum(Vec<String>),
}

/// Bit packing of a state (one `i64` per variable) into `words` 64-bit words: each variable
/// takes the bits its range needs, a field never straddles two words. States are identified
/// by their code (a hash table maps codes to state indices while building), so the product
/// of the variable ranges may be far beyond 2^64 as long as the reachable set is small.
#[derive(Debug, Clone, PartialEq)]
pub struct StateLayout {
    /// Slots in declaration order.
    pub vars: Vec<VarSlot>,
    /// Words per state code (at least 1).
    pub words: usize,
}

impl StateLayout {
    /// The layout of variables with these `(name, lo, size, kind)` (sizes at least 1).
    pub fn new(vars: Vec<(String, i64, u64, VarKind)>) -> StateLayout {
        let mut slots = Vec::with_capacity(vars.len());
        let (mut word, mut shift) = (0usize, 0u32);
        for (name, lo, size, kind) in vars {
            let size = size.max(1);
            let bits = 64 - (size - 1).leading_zeros();
            if shift + bits > 64 {
                word += 1;
                shift = 0;
            }
            slots.push(VarSlot { name, lo, size, word, shift, bits, kind });
            shift += bits;
        }
        StateLayout { vars: slots, words: word + 1 }
    }

    /// Pack stored values into `out` (one entry per word); false when a value is out of its
    /// slot's range.
    pub fn encode_into(&self, values: &[i64], out: &mut [u64]) -> bool {
        out.iter_mut().for_each(|w| *w = 0);
        for (slot, v) in self.vars.iter().zip(values) {
            let Some(off) = v.checked_sub(slot.lo).and_then(|o| u64::try_from(o).ok()) else { return false };
            if off >= slot.size {
                return false;
            }
            let Some(w) = out.get_mut(slot.word) else { return false };
            *w |= off << slot.shift;
        }
        true
    }

    /// Pack stored values into a fresh code; `None` when a value is out of its slot's range.
    pub fn encode(&self, values: &[i64]) -> Option<Vec<u64>> {
        let mut out = vec![0; self.words];
        self.encode_into(values, &mut out).then_some(out)
    }

    /// Unpack a code into stored values (`out` must have one entry per variable).
    pub fn decode_into(&self, code: &[u64], out: &mut [i64]) {
        debug_assert_eq!(out.len(), self.vars.len());
        for (slot, o) in self.vars.iter().zip(out.iter_mut()) {
            let off = (code.get(slot.word).copied().unwrap_or(0) >> slot.shift) & slot.mask();
            // `off < slot.size`, the size of an `i64` range, so `lo + off` is back in range.
            *o = slot.lo.wrapping_add_unsigned(off);
        }
    }

    /// Unpack a code into a fresh vector.
    pub fn decode(&self, code: &[u64]) -> Vec<i64> {
        let mut v = vec![0; self.vars.len()];
        self.decode_into(code, &mut v);
        v
    }

    /// Show a stored value of variable `i` as written in specs.
    pub fn show_value(&self, i: usize, v: i64) -> String {
        match self.vars.get(i).map(|s| &s.kind) {
            Some(VarKind::Bool) => (v != 0).to_string(),
            // Display only: a value outside the variant list is shown as its number.
            Some(VarKind::Enum(names)) => usize::try_from(v).ok().and_then(|k| names.get(k)).cloned().unwrap_or_else(|| v.to_string()),
            _ => v.to_string(),
        }
    }

    /// Show a whole state as `x=1, y=true`.
    pub fn show(&self, values: &[i64]) -> String {
        let parts: Vec<String> =
            self.vars.iter().zip(values).enumerate().map(|(i, (slot, v))| format!("{}={}", slot.name, self.show_value(i, *v))).collect();
        parts.join(", ")
    }
}

/// A named set of states.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// The name (`unsafe`, `goal`, or a declared predicate or label).
    pub name: String,
    /// Membership per state.
    pub states: Vec<bool>,
}

/// A reward structure evaluated on the explicit MDP.
#[derive(Debug, Clone, PartialEq)]
pub struct RewardVec {
    /// The reward's name (`reward_N` when it had none).
    pub name: String,
    /// Reward collected in each state (per step spent there).
    pub state: Vec<f64>,
    /// Reward collected when taking each choice.
    pub choice: Vec<f64>,
}

/// An explicit MDP (see the module docs for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Mdp {
    /// Per state, the first choice index; one extra entry at the end.
    pub choice_start: Vec<u32>,
    /// Per choice, the first transition index; one extra entry at the end.
    pub trans_start: Vec<u32>,
    /// Successor state of each transition.
    pub succ: Vec<u32>,
    /// Probability of each transition (positive; a choice's probabilities sum to 1).
    pub prob: Vec<f64>,
    /// Action label index of each choice (into `actions`), or [`NO_ACTION`].
    pub choice_action: Vec<u32>,
    /// Action label names.
    pub actions: Vec<String>,
    /// Initial state indices.
    pub initial: Vec<u32>,
    /// State packing.
    pub layout: StateLayout,
    /// Packed state codes, `layout.words` words per state (see [`Mdp::code`]).
    pub codes: Vec<u64>,
    /// `unsafe`, `goal`, then every named unsafe/goal predicate and label.
    pub labels: Vec<Label>,
    /// Reward structures (`reward { … }` forms).
    pub rewards: Vec<RewardVec>,
    /// States without an enabled command (given a self-loop, like PRISM and Storm do).
    pub deadlocks: usize,
}

impl Mdp {
    /// Number of states.
    pub fn num_states(&self) -> usize {
        self.codes.len() / self.layout.words.max(1)
    }

    /// The packed code of state `s` (`layout.words` words).
    #[expect(clippy::indexing_slicing, reason = "layout.words words per state (Mdp::validate); s < num_states")]
    pub fn code(&self, s: usize) -> &[u64] {
        let w = self.layout.words;
        &self.codes[s * w..(s + 1) * w]
    }

    /// A map from packed codes to state indices (for looking states up by their values).
    pub fn code_index(&self) -> std::collections::HashMap<&[u64], usize> {
        (0..self.num_states()).map(|s| (self.code(s), s)).collect()
    }

    /// Number of choices.
    pub fn num_choices(&self) -> usize {
        self.choice_action.len()
    }

    /// Number of transitions.
    pub fn num_transitions(&self) -> usize {
        self.succ.len()
    }

    /// Choice indices of state `s`.
    #[expect(clippy::indexing_slicing, reason = "offsets validated by Mdp::validate at construction; s < num_states")]
    pub fn choices(&self, s: usize) -> std::ops::Range<usize> {
        self.choice_start[s] as usize..self.choice_start[s + 1] as usize
    }

    /// Transition indices of choice `c`.
    #[expect(clippy::indexing_slicing, reason = "offsets validated by Mdp::validate at construction; c < num_choices")]
    pub fn transitions(&self, c: usize) -> std::ops::Range<usize> {
        self.trans_start[c] as usize..self.trans_start[c + 1] as usize
    }

    /// `(successor, probability)` pairs of choice `c`.
    #[expect(clippy::indexing_slicing, reason = "offsets validated by Mdp::validate at construction; c < num_choices")]
    pub fn dist(&self, c: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.transitions(c);
        self.succ[r.clone()].iter().zip(&self.prob[r]).map(|(&t, &p)| (t as usize, p))
    }

    /// The state set of a label by name.
    pub fn label(&self, name: &str) -> Option<&[bool]> {
        self.labels.iter().find(|l| l.name == name).map(|l| l.states.as_slice())
    }

    /// Stored variable values of state `s`.
    pub fn values(&self, s: usize) -> Vec<i64> {
        self.layout.decode(self.code(s))
    }

    /// State `s` shown as `x=1, y=2`.
    pub fn show_state(&self, s: usize) -> String {
        self.layout.show(&self.values(s))
    }

    /// The action name of choice `c` (`""` when unlabelled).
    #[expect(clippy::indexing_slicing, reason = "one action per choice (Mdp::validate); c < num_choices")]
    pub fn action_name(&self, c: usize) -> &str {
        // Absent means unlabelled: `NO_ACTION` is the only action index past the list.
        self.actions.get(self.choice_action[c] as usize).map_or("", String::as_str)
    }

    /// Approximate heap bytes used by the structure.
    pub fn heap_bytes(&self) -> usize {
        self.choice_start.len() * 4
            + self.trans_start.len() * 4
            + self.succ.len() * 4
            + self.prob.len() * 8
            + self.choice_action.len() * 4
            + self.codes.len() * 8
            + self.labels.iter().map(|l| l.states.len()).sum::<usize>()
            + self.rewards.iter().map(|r| (r.state.len() + r.choice.len()) * 8).sum::<usize>()
    }

    /// The DTMC of this model under PRISM's and Storm's rule for DTMCs: in a state where
    /// several choices (enabled commands, or synchronised combinations of them) exist, each is
    /// taken with equal probability, so the state's one choice is the average of their
    /// distributions (and of their transition rewards). Returns the DTMC and the number of
    /// states where choices were merged (where guards really overlap).
    #[expect(clippy::indexing_slicing, reason = "per-choice arrays validated by Mdp::validate; c < num_choices")]
    pub fn merge_choices_uniformly(&self) -> (Mdp, usize) {
        let mut out = Mdp {
            choice_start: Vec::with_capacity(self.choice_start.len()),
            trans_start: vec![0],
            succ: Vec::with_capacity(self.succ.len()),
            prob: Vec::with_capacity(self.prob.len()),
            choice_action: Vec::with_capacity(self.num_states()),
            actions: self.actions.clone(),
            initial: self.initial.clone(),
            layout: self.layout.clone(),
            codes: self.codes.clone(),
            labels: self.labels.clone(),
            rewards: self.rewards.iter().map(|r| RewardVec { name: r.name.clone(), state: r.state.clone(), choice: Vec::new() }).collect(),
            deadlocks: self.deadlocks,
        };
        let mut merged = 0;
        let mut dist: Vec<(u32, f64)> = Vec::new();
        // As in `restrict`: no more choices or transitions than `self`, so `as u32` is exact.
        for s in 0..self.num_states() {
            out.choice_start.push(out.choice_action.len() as u32);
            let choices = self.choices(s);
            let k = choices.len();
            if k > 1 {
                merged += 1;
            }
            let w = 1.0 / k as f64;
            dist.clear();
            for c in choices.clone() {
                for (t, p) in self.dist(c) {
                    match dist.iter_mut().find(|(u, _)| *u as usize == t) {
                        Some(e) => e.1 += w * p,
                        None => dist.push((t as u32, w * p)),
                    }
                }
            }
            for &(t, p) in &dist {
                out.succ.push(t);
                out.prob.push(p);
            }
            out.trans_start.push(out.succ.len() as u32);
            let first = choices.start;
            let same_action = choices.clone().all(|c| self.choice_action[c] == self.choice_action[first]);
            out.choice_action.push(if same_action { self.choice_action[first] } else { NO_ACTION });
            for (r, o) in self.rewards.iter().zip(out.rewards.iter_mut()) {
                o.choice.push(choices.clone().map(|c| r.choice[c]).sum::<f64>() * w);
            }
        }
        out.choice_start.push(out.choice_action.len() as u32);
        debug_assert_eq!(out.validate(), Ok(()));
        (out, merged)
    }

    /// The same states (layout, codes, initial states, labels, action names) with no choices,
    /// transitions or rewards yet: the start of a model built choice by choice from this one
    /// (`trans_start` holds its leading 0), without copying this one's transition arrays.
    pub fn without_choices(&self) -> Mdp {
        Mdp {
            choice_start: Vec::with_capacity(self.choice_start.len()),
            trans_start: vec![0],
            succ: Vec::new(),
            prob: Vec::new(),
            choice_action: Vec::new(),
            actions: self.actions.clone(),
            initial: self.initial.clone(),
            layout: self.layout.clone(),
            codes: self.codes.clone(),
            labels: self.labels.clone(),
            rewards: Vec::new(),
            deadlocks: self.deadlocks,
        }
    }

    /// The sub-MDP keeping only choices with `keep[c]` (one flag per choice); a state left
    /// without any choice keeps all of its choices (a shield never strands a state). Returns
    /// the MDP and how many states kept all choices for that reason.
    #[expect(clippy::indexing_slicing, reason = "per-choice arrays validated by Mdp::validate; keep has one flag per choice")]
    pub fn restrict(&self, keep: &[bool]) -> (Mdp, usize) {
        assert_eq!(keep.len(), self.num_choices(), "restrict needs one flag per choice");
        let mut out = self.without_choices();
        let mut stranded = 0;
        let mut rewards: Vec<Vec<f64>> = vec![Vec::new(); self.rewards.len()];
        // The restriction never has more choices or transitions than `self`, whose counts fit
        // `u32` (its offsets are `u32`), so the `as u32` conversions below are exact.
        for s in 0..self.num_states() {
            out.choice_start.push(out.choice_action.len() as u32);
            let any = self.choices(s).any(|c| keep[c]);
            if !any {
                stranded += 1;
            }
            for c in self.choices(s) {
                if any && !keep[c] {
                    continue;
                }
                for (t, p) in self.dist(c) {
                    out.succ.push(t as u32);
                    out.prob.push(p);
                }
                out.trans_start.push(out.succ.len() as u32);
                out.choice_action.push(self.choice_action[c]);
                for (r, acc) in self.rewards.iter().zip(rewards.iter_mut()) {
                    acc.push(r.choice[c]);
                }
            }
        }
        out.choice_start.push(out.choice_action.len() as u32);
        out.rewards = self
            .rewards
            .iter()
            .zip(rewards)
            .map(|(r, choice)| RewardVec { name: r.name.clone(), state: r.state.clone(), choice })
            .collect();
        debug_assert_eq!(out.validate(), Ok(()));
        (out, stranded)
    }
}
