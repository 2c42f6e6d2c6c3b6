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
mod props;
mod validate;

pub use build::{build, BuildOptions};
pub use props::{lower_properties, state_set, Objective, OptDir, PropertyIr, PropertyKindIr, Relation};
pub use validate::{MdpError, PROB_SLACK};

use safespec_lang::ast::Span;
use safespec_lang::eval::EvalError;

/// Marker for a choice without an action label (unlabelled command or deadlock self-loop).
pub const NO_ACTION: u32 = u32::MAX;
/// Marker for a choice not produced by a command (the self-loop added to a deadlock state).
pub const NO_COMMAND: u32 = u32::MAX;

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
    /// More reachable states than allowed.
    #[error("more than {limit} reachable states (raise the limit or shrink the model)")]
    TooManyStates {
        /// The limit.
        limit: usize,
    },
    /// The product of variable ranges does not fit a 64-bit state code, or indices overflow.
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

/// One state variable's slot in the packed state code.
#[derive(Debug, Clone, PartialEq)]
pub struct VarSlot {
    /// Variable name.
    pub name: String,
    /// Smallest stored value (ints: the lower bound; bools and enums: 0).
    pub lo: i64,
    /// Number of values.
    pub size: u64,
    /// Mixed-radix multiplier of this variable in the code.
    pub mult: u64,
    /// How the stored integer is shown.
    pub kind: VarKind,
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

/// Mixed-radix packing of a state (one `i64` per variable) into a `u64` code.
#[derive(Debug, Clone, PartialEq)]
pub struct StateLayout {
    /// Slots in declaration order.
    pub vars: Vec<VarSlot>,
    /// Product of all slot sizes (number of possible codes).
    pub space: u64,
}

impl StateLayout {
    /// Pack stored values; `None` when a value is out of its slot's range.
    pub fn encode(&self, values: &[i64]) -> Option<u64> {
        let mut code = 0u64;
        for (slot, v) in self.vars.iter().zip(values) {
            let off = u64::try_from(v.checked_sub(slot.lo)?).ok()?;
            if off >= slot.size {
                return None;
            }
            code += off * slot.mult;
        }
        Some(code)
    }

    /// Unpack a code into stored values (`out` must have one entry per variable).
    pub fn decode_into(&self, code: u64, out: &mut [i64]) {
        debug_assert_eq!(out.len(), self.vars.len());
        for (slot, o) in self.vars.iter().zip(out.iter_mut()) {
            let off = (code / slot.mult) % slot.size.max(1);
            // `off < slot.size <= space < 2^63` (the builder's layout refuses larger spaces),
            // so the conversion is exact.
            debug_assert!(off < 1 << 63);
            *o = slot.lo + off as i64;
        }
    }

    /// Unpack a code into a fresh vector.
    pub fn decode(&self, code: u64) -> Vec<i64> {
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
    /// Command index of each choice (into the model's commands), or [`NO_COMMAND`].
    pub choice_command: Vec<u32>,
    /// Action label names.
    pub actions: Vec<String>,
    /// Initial state indices.
    pub initial: Vec<u32>,
    /// State packing.
    pub layout: StateLayout,
    /// Packed state code of each state.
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
        self.codes.len()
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
    #[expect(clippy::indexing_slicing, reason = "one code per state (Mdp::validate); s < num_states")]
    pub fn values(&self, s: usize) -> Vec<i64> {
        self.layout.decode(self.codes[s])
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
            + self.choice_command.len() * 4
            + self.codes.len() * 8
            + self.labels.iter().map(|l| l.states.len()).sum::<usize>()
            + self.rewards.iter().map(|r| (r.state.len() + r.choice.len()) * 8).sum::<usize>()
    }

    /// The sub-MDP keeping only choices with `keep[c]` (one flag per choice); a state left
    /// without any choice keeps all of its choices (a shield never strands a state). Returns
    /// the MDP and how many states kept all choices for that reason.
    #[expect(clippy::indexing_slicing, reason = "per-choice arrays validated by Mdp::validate; keep has one flag per choice")]
    pub fn restrict(&self, keep: &[bool]) -> (Mdp, usize) {
        assert_eq!(keep.len(), self.num_choices(), "restrict needs one flag per choice");
        let mut out = Mdp {
            choice_start: Vec::with_capacity(self.choice_start.len()),
            trans_start: vec![0],
            succ: Vec::new(),
            prob: Vec::new(),
            choice_action: Vec::new(),
            choice_command: Vec::new(),
            actions: self.actions.clone(),
            initial: self.initial.clone(),
            layout: self.layout.clone(),
            codes: self.codes.clone(),
            labels: self.labels.clone(),
            rewards: Vec::new(),
            deadlocks: self.deadlocks,
        };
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
                out.choice_command.push(self.choice_command[c]);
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
