//! Breadth-first exploration of a discrete model's reachable states into an [`Mdp`].

use super::expr::{compile_bool, compile_real, compile_stored, BoolFn, IntFn, RealFn};
use super::{BuildError, Label, Mdp, RewardVec, StateLayout, VarKind, NO_ACTION};
use rustc_hash::FxHashMap;
use safespec_lang::ast::{BinOp, Span};
use safespec_lang::eval::EvalError;
use safespec_lang::model::{Domain, Expr, ExprKind, Model, ModelKind, RewardKind, Value};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// Limits for exploration.
#[derive(Debug, Clone, Copy)]
pub struct BuildOptions {
    /// Stop with [`BuildError::TooManyStates`] beyond this many reachable states.
    pub max_states: usize,
    /// Stop with [`BuildError::TooManyStates`] when the MDP under construction (its arrays'
    /// allocated capacity and the state index) takes more than this many bytes.
    pub max_memory: u64,
    /// Tolerance on the sum of a command's branch probabilities.
    pub sum_tolerance: f64,
}

impl Default for BuildOptions {
    /// The process-wide limits of [`set_default_limits`] where set; otherwise the memory
    /// budget is [`default_memory_budget`] and the state limit as many states as fit it at
    /// [`BYTES_PER_STATE`] each.
    fn default() -> Self {
        let memory = match LIMIT_MEMORY.load(Ordering::Relaxed) {
            0 => default_memory_budget(),
            m => m,
        };
        let mut opts = BuildOptions::for_memory(memory);
        if let n @ 1.. = LIMIT_STATES.load(Ordering::Relaxed) {
            opts.max_states = n;
        }
        opts
    }
}

/// Process-wide state limit (0: derived from the memory budget).
static LIMIT_STATES: AtomicUsize = AtomicUsize::new(0);
/// Process-wide memory budget in bytes (0: [`default_memory_budget`]).
static LIMIT_MEMORY: AtomicU64 = AtomicU64::new(0);

/// Set the limits [`BuildOptions::default`] uses from now on, for the whole process: the
/// CLI's `--max-states` and `--max-memory`, so that every stage that builds an explicit MDP
/// (verify, classes, compile, run, the gate, search) stops at the same limit. `None` (or 0)
/// restores the derived default.
pub fn set_default_limits(max_states: Option<usize>, max_memory: Option<u64>) {
    LIMIT_STATES.store(max_states.unwrap_or(0), Ordering::Relaxed);
    LIMIT_MEMORY.store(max_memory.unwrap_or(0), Ordering::Relaxed);
}

impl BuildOptions {
    /// The limits for a memory budget of `bytes`: `max_memory = bytes` and `max_states =
    /// bytes / BYTES_PER_STATE`.
    pub fn for_memory(bytes: u64) -> BuildOptions {
        let states = usize::try_from(bytes / BYTES_PER_STATE).unwrap_or(usize::MAX);
        BuildOptions { max_states: states.max(1), max_memory: bytes, sum_tolerance: 1e-6 }
    }
}

/// The estimate of bytes per state behind the default state limit: a state's code, index
/// slots and offsets (about 32 bytes) plus a typical few choices and transitions (about 12 bytes
/// per transition and 12 per choice, with room for the solver's per-state vectors).
pub const BYTES_PER_STATE: u64 = 200;

/// The fraction of physical memory explicit building may use by default: one half.
pub const MEMORY_FRACTION: (u64, u64) = (1, 2);

/// The budget when physical memory cannot be read (not Linux, no `/proc/meminfo`): 4 GiB.
pub const FALLBACK_MEMORY: u64 = 4 << 30;

/// The most the default budget grants, whatever the machine: 4 GiB (about 21 million states
/// at [`BYTES_PER_STATE`]), so that no input makes a default run use more; `--max-memory`
/// raises it.
pub const DEFAULT_MEMORY_CAP: u64 = 4 << 30;

/// The default memory budget of explicit building: [`MEMORY_FRACTION`] of physical memory
/// (`MemTotal` of `/proc/meminfo` on Linux), else [`FALLBACK_MEMORY`], and at most
/// [`DEFAULT_MEMORY_CAP`].
pub fn default_memory_budget() -> u64 {
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| mem_total(&t));
    total.map_or(FALLBACK_MEMORY, |t| t / MEMORY_FRACTION.1 * MEMORY_FRACTION.0).min(DEFAULT_MEMORY_CAP)
}

/// `MemTotal` in bytes from the text of `/proc/meminfo`.
fn mem_total(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut it = line.split_whitespace().skip(1);
    let n: u64 = it.next()?.parse().ok()?;
    let unit = match it.next() {
        Some("kB") | Some("KB") => 1024,
        None => 1,
        Some(_) => return None,
    };
    n.checked_mul(unit)
}

/// Parse a byte count with an optional binary suffix: `4G`, `512M`, `64k`, `1T`, `100000`
/// (also `4GB`, `4GiB`). `None` when it is not such a count or overflows.
pub fn parse_bytes(text: &str) -> Option<u64> {
    let t = text.trim();
    let digits = t.find(|c: char| !c.is_ascii_digit()).unwrap_or(t.len());
    let (num, unit) = t.split_at(digits);
    let n: u64 = num.parse().ok()?;
    let unit = unit.trim().to_ascii_lowercase();
    let unit = unit.trim_end_matches("ib").trim_end_matches('b');
    let mult: u64 = match unit {
        "" => 1,
        "k" => 1 << 10,
        "m" => 1 << 20,
        "g" => 1 << 30,
        "t" => 1 << 40,
        _ => return None,
    };
    n.checked_mul(mult)
}

struct CompiledBranch {
    prob: RealFn,
    updates: Vec<(usize, IntFn)>,
}

struct CompiledCommand {
    action: u32,
    /// The guard's top-level conjuncts, as indices into [`Guards::conjuncts`].
    conjuncts: Vec<u32>,
    /// Per conjunct position `d`, the next command whose first `d + 1` conjuncts differ from
    /// this one's: when conjunct `d` is false, every command up to it is disabled too.
    skip: Vec<u32>,
    branches: Vec<CompiledBranch>,
    span: safespec_lang::ast::Span,
}

/// Distinct guard conjuncts, shared between commands (and the commands of products).
/// Specs written as text may spell out synchronised products as one command per combination
/// (an imported model's printed spec does), whose guards are conjunctions of the modules'
/// guards: evaluating each distinct conjunct once per state and skipping whole runs of
/// commands that share a false prefix makes such a list cost about the number of enabled
/// combinations instead of all of them. Imported models keep their products
/// ([`safespec_lang::model::Product`]), whose combinations are formed per state from each
/// part's enabled commands.
struct Guards {
    conjuncts: Vec<BoolFn>,
    /// Per conjunct, the state index it was last evaluated in and the value.
    memo: Vec<(usize, bool)>,
}

fn flatten_and<'e>(e: &'e Expr, out: &mut Vec<&'e Expr>) {
    match &e.kind {
        ExprKind::Binary(BinOp::And, a, b) => {
            flatten_and(a, out);
            flatten_and(b, out);
        }
        _ => out.push(e),
    }
}

/// A span-free structural key of an expression (commands copied by a product have equal
/// guards at different places).
fn expr_key(e: &Expr) -> String {
    fn strip(e: &Expr) -> Expr {
        let kind = match &e.kind {
            ExprKind::Unary(op, a) => ExprKind::Unary(*op, Box::new(strip(a))),
            ExprKind::Binary(op, a, b) => ExprKind::Binary(*op, Box::new(strip(a)), Box::new(strip(b))),
            ExprKind::Call(f, args) => ExprKind::Call(*f, args.iter().map(strip).collect()),
            ExprKind::If(c, a, b) => ExprKind::If(Box::new(strip(c)), Box::new(strip(a)), Box::new(strip(b))),
            k => k.clone(),
        };
        Expr { kind, ty: e.ty, span: Span::default() }
    }
    format!("{:?}", strip(e))
}

struct CompiledReward {
    name: String,
    state_items: Vec<(BoolFn, RealFn)>,
    /// `(action filter: None = any, guard, value)`.
    trans_items: Vec<(Option<u32>, BoolFn, RealFn)>,
}

/// The reachable states found so far: their codes (`words` per state, in discovery order)
/// and an open-addressing hash table of state indices keyed by code. The table holds only
/// `u32` indices; keys are compared against the stored codes, so a state costs its code plus
/// 4–8 bytes of table.
struct StateIndex {
    words: usize,
    codes: Vec<u64>,
    /// `u32::MAX` = empty; length a power of two, at most half full.
    slots: Vec<u32>,
}

/// A full-avalanche hash of a code (MurmurHash3's 64-bit finaliser after each word): the table
/// uses the low bits, so every bit of every word must reach them.
fn hash_code(code: &[u64]) -> u64 {
    let mut h: u64 = 0x9e37_79b9_7f4a_7c15;
    for &w in code {
        h ^= w;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^= h >> 33;
    }
    h
}

impl StateIndex {
    fn new(words: usize) -> StateIndex {
        StateIndex { words, codes: Vec::new(), slots: vec![u32::MAX; 1024] }
    }

    fn len(&self) -> usize {
        self.codes.len() / self.words
    }

    #[expect(clippy::indexing_slicing, reason = "stored indices < len, so their codes are in range")]
    fn code(&self, i: usize) -> &[u64] {
        &self.codes[i * self.words..(i + 1) * self.words]
    }

    /// The slot holding `code`, or the empty slot where it belongs.
    #[expect(clippy::indexing_slicing, reason = "positions are masked by slots.len() - 1 (a power of two)")]
    fn probe(&self, code: &[u64]) -> usize {
        let mask = self.slots.len() - 1;
        // Only the low bits matter after masking; `as` keeps them.
        let mut pos = hash_code(code) as usize & mask;
        loop {
            let slot = self.slots[pos];
            if slot == u32::MAX || self.code(slot as usize) == code {
                return pos;
            }
            pos = (pos + 1) & mask;
        }
    }

    /// The index of `code`, inserting it (as the next index) when it is new.
    #[expect(clippy::indexing_slicing, reason = "probe returns a position < slots.len()")]
    fn get_or_insert(&mut self, code: &[u64]) -> Result<(u32, bool), BuildError> {
        let pos = self.probe(code);
        if self.slots[pos] != u32::MAX {
            return Ok((self.slots[pos], false));
        }
        let next = u32_of(self.len(), "states")?;
        if next == u32::MAX - 1 {
            return Err(BuildError::TooLarge("more than 2^32 - 2 states".into()));
        }
        self.codes.extend_from_slice(code);
        self.slots[pos] = next;
        if (self.len() + 1) * 2 > self.slots.len() {
            self.grow();
        }
        Ok((next, true))
    }

    #[expect(clippy::indexing_slicing, reason = "probe returns a position < slots.len()")]
    fn grow(&mut self) {
        self.slots = vec![u32::MAX; self.slots.len() * 2];
        for i in 0..self.len() {
            let pos = self.probe(self.code(i));
            // `i < len < 2^32 - 1` (get_or_insert refuses more).
            self.slots[pos] = i as u32;
        }
    }

    fn heap_bytes(&self) -> u64 {
        (self.codes.capacity() * 8 + self.slots.capacity() * 4) as u64
    }
}

#[expect(clippy::indexing_slicing, reason = "checked models only name declared enum types")]
fn layout(model: &Model) -> Result<StateLayout, BuildError> {
    let mut vars = Vec::new();
    for sv in &model.states {
        let (lo, size, kind) = match &sv.domain {
            Domain::Bool => (0, 2, VarKind::Bool),
            Domain::Int { lo, hi } => {
                let size = hi.checked_sub(*lo).and_then(|d| d.checked_add(1)).and_then(|d| u64::try_from(d).ok());
                let size = size.ok_or_else(|| BuildError::TooLarge(format!("range of {}", sv.name)))?;
                (*lo, size, VarKind::Int)
            }
            Domain::Enum(e) => {
                let variants = model.enums[*e].variants.clone();
                (0, variants.len() as u64, VarKind::Enum(variants))
            }
            Domain::Real { .. } => return Err(BuildError::Unsupported { what: format!("real state variable {}", sv.name), span: sv.span }),
        };
        vars.push((sv.name.clone(), lo, size, kind));
    }
    Ok(StateLayout::new(vars))
}

fn stored(v: Value) -> i64 {
    match v {
        Value::Bool(b) => i64::from(b),
        Value::Int(i) => i,
        // A variant index beyond `i64` cannot be encoded: `i64::MAX` makes `encode` refuse it
        // (an `OutOfRange` error), so this is not a silent default.
        Value::Enum(_, k) => i64::try_from(k).unwrap_or(i64::MAX),
        Value::Real(r) => r as i64,
    }
}

/// Most valuations an `init { pred }` predicate is evaluated on (after the variables that
/// its top-level `x = c` conjuncts fix are taken out).
pub const MAX_INIT_CANDIDATES: u64 = 1 << 32;

#[expect(clippy::indexing_slicing, reason = "checked models only start variables they declare")]
fn initial_states(model: &Model, layout: &StateLayout, opts: &BuildOptions) -> Result<Vec<Vec<i64>>, BuildError> {
    let base: Vec<i64> = model.states.iter().zip(&layout.vars).map(|(s, slot)| s.init.map_or(slot.lo, stored)).collect();
    let mut out = Vec::new();
    for start in &model.starts {
        let mut s = base.clone();
        for (i, v) in start {
            if v.fract() != 0.0 || !v.is_finite() {
                return Err(BuildError::TooLarge(format!("start value {v} is not an integer")));
            }
            s[*i] = *v as i64;
        }
        out.push(s);
    }
    if let Some(pred) = &model.init_pred {
        init_valuations(pred, layout, opts, &mut out)?;
    } else if model.starts.is_empty() {
        out.push(base);
    }
    Ok(out)
}

/// Every valuation satisfying `pred`, in increasing order of the variables (the first
/// varying slowest): variables fixed by a top-level conjunct `x = c` take only that value,
/// the others their whole range.
#[expect(clippy::indexing_slicing, reason = "one range per variable; State(i) names a declared variable")]
fn init_valuations(pred: &Expr, layout: &StateLayout, opts: &BuildOptions, out: &mut Vec<Vec<i64>>) -> Result<(), BuildError> {
    let f = compile_bool(pred)?;
    let mut ranges: Vec<(i64, i64)> = layout.vars.iter().map(|v| (v.lo, v.lo.saturating_add_unsigned(v.size.saturating_sub(1)))).collect();
    let mut parts = Vec::new();
    flatten_and(pred, &mut parts);
    for part in parts {
        if let ExprKind::Binary(BinOp::Eq, a, b) = &part.kind {
            let fixed = match (&a.kind, &b.kind) {
                (ExprKind::State(i), ExprKind::Lit(v)) | (ExprKind::Lit(v), ExprKind::State(i)) => Some((*i, stored(*v))),
                _ => None,
            };
            if let Some((i, v)) = fixed {
                let (lo, hi) = ranges[i];
                // Outside the range (or fixed twice to different values): no valuation at all.
                ranges[i] = (v.max(lo), v.min(hi));
            }
        }
    }
    let mut count: u64 = 1;
    for &(lo, hi) in &ranges {
        if hi < lo {
            return Ok(());
        }
        let n = u64::try_from(i128::from(hi) - i128::from(lo) + 1).unwrap_or(u64::MAX);
        count = count.saturating_mul(n);
    }
    if count > MAX_INIT_CANDIDATES {
        return Err(BuildError::TooLarge(format!(
            "the initial-state predicate ranges over {count} valuations (more than {MAX_INIT_CANDIDATES}); \
             fix more variables with `x = value` conjuncts"
        )));
    }
    let mut cur: Vec<i64> = ranges.iter().map(|r| r.0).collect();
    loop {
        let show = |cur: &[i64]| layout.show(cur);
        if f(&cur).map_err(|error| BuildError::Eval { error, state: show(&cur) })? {
            if out.len() >= opts.max_states {
                return Err(BuildError::TooManyStates {
                    limit: opts.max_states,
                    max_memory: opts.max_memory,
                    reached: out.len(),
                    explored: 0,
                    bytes: (out.len() * cur.len() * 8) as u64,
                });
            }
            out.push(cur.clone());
        }
        // Odometer: the last variable varies fastest.
        let mut k = cur.len();
        loop {
            if k == 0 {
                return Ok(());
            }
            k -= 1;
            if cur[k] < ranges[k].1 {
                cur[k] += 1;
                break;
            }
            cur[k] = ranges[k].0;
        }
    }
}

/// Compile one command, its guard's conjuncts entered into (or found in) `guards`.
fn compile_command(
    c: &safespec_lang::model::Command,
    guards: &mut Guards,
    conjunct_ids: &mut FxHashMap<String, u32>,
) -> Result<CompiledCommand, BuildError> {
    let mut parts = Vec::new();
    flatten_and(&c.guard, &mut parts);
    let mut conjuncts = Vec::with_capacity(parts.len());
    for part in parts {
        let key = expr_key(part);
        let id = match conjunct_ids.get(&key) {
            Some(&id) => id,
            None => {
                let id = u32_of(guards.conjuncts.len(), "guard conjuncts")?;
                guards.conjuncts.push(compile_bool(part)?);
                conjunct_ids.insert(key, id);
                id
            }
        };
        conjuncts.push(id);
    }
    Ok(CompiledCommand {
        // No action means an unlabelled command.
        action: c.action.map(|a| u32_of(a, "actions")).transpose()?.unwrap_or(NO_ACTION),
        conjuncts,
        skip: Vec::new(),
        branches: c
            .branches
            .iter()
            .map(|b| {
                Ok(CompiledBranch {
                    prob: compile_real(&b.prob)?,
                    updates: b.updates.iter().map(|(i, e)| Ok((*i, compile_stored(e)?))).collect::<Result<_, BuildError>>()?,
                })
            })
            .collect::<Result<_, BuildError>>()?,
        span: c.span,
    })
}

fn u32_of(n: usize, what: &str) -> Result<u32, BuildError> {
    u32::try_from(n).map_err(|_| BuildError::TooLarge(format!("more than 2^32 {what}")))
}

/// Explore the reachable state space of a checked discrete model. The result passes
/// [`Mdp::validate_with`] (checked here, once).
#[expect(
    clippy::indexing_slicing,
    reason = "conjunct ids index guards.conjuncts = guards.memo (same length); skip has one entry per conjunct; updates name declared variables"
)]
pub fn build(model: &Model, opts: &BuildOptions) -> Result<Mdp, BuildError> {
    if model.kind != ModelKind::Discrete {
        return Err(BuildError::NotDiscrete);
    }
    if let Some(span) = super::interval::parametric_span(model) {
        return Err(BuildError::Unsupported {
            what: "a probability that depends on parameters or is an interval (an interval MDP: mdp::interval::build_interval)".into(),
            span,
        });
    }
    let layout = layout(model)?;
    let mut guards = Guards { conjuncts: Vec::new(), memo: Vec::new() };
    let mut conjunct_ids: FxHashMap<String, u32> = FxHashMap::default();
    let mut compile = |c: &safespec_lang::model::Command| compile_command(c, &mut guards, &mut conjunct_ids);
    // The commands, then the products in order; a product of one part is that part's
    // commands (nothing to combine), explored like commands.
    let mut commands = model.commands.iter().map(&mut compile).collect::<Result<Vec<_>, BuildError>>()?;
    set_skips(&mut commands)?;
    let mut blocks = vec![Block::Commands(commands)];
    for p in &model.products {
        let mut parts = Vec::with_capacity(p.parts.len());
        for part in &p.parts {
            let mut cmds = part.iter().map(&mut compile).collect::<Result<Vec<_>, BuildError>>()?;
            set_skips(&mut cmds)?;
            parts.push(cmds);
        }
        let action = p.action.map(|a| u32_of(a, "actions")).transpose()?.unwrap_or(NO_ACTION);
        blocks.push(match <[_; 1]>::try_from(parts) {
            Ok([mut cmds]) => {
                for c in &mut cmds {
                    c.action = action;
                }
                Block::Commands(cmds)
            }
            Err(parts) => Block::Product(CompiledProduct { action, parts, span: p.span }),
        });
    }
    guards.memo = vec![(usize::MAX, false); guards.conjuncts.len()];
    let mut label_defs = vec![("unsafe".to_string(), model.unsafe_expr()), ("goal".to_string(), model.goal_expr())];
    for p in model.unsafe_preds.iter().chain(&model.goals).chain(&model.labels) {
        if !label_defs.iter().any(|(n, _)| *n == p.name) {
            label_defs.push((p.name.clone(), p.expr.clone()));
        }
    }
    let label_fns = label_defs.iter().map(|(_, e)| compile_bool(e)).collect::<Result<Vec<_>, _>>()?;
    let mut rewards = Vec::new();
    for (k, r) in model.rewards.iter().enumerate() {
        let RewardKind::Struct(items) = &r.body else { continue };
        let mut cr = CompiledReward {
            name: r.name.clone().unwrap_or_else(|| format!("reward_{}", k + 1)),
            state_items: Vec::new(),
            trans_items: Vec::new(),
        };
        for it in items {
            let (g, v) = (compile_bool(&it.guard)?, compile_real(&it.value)?);
            match it.action {
                None => cr.state_items.push((g, v)),
                Some(a) => cr.trans_items.push((a.and_then(|a| u32::try_from(a).ok()), g, v)),
            }
        }
        rewards.push(cr);
    }

    let mut index = StateIndex::new(layout.words);
    let mut mdp = Mdp {
        choice_start: Vec::new(),
        trans_start: vec![0],
        succ: Vec::new(),
        prob: Vec::new(),
        choice_action: Vec::new(),
        actions: model.actions.iter().map(|a| a.name().to_string()).collect(),
        initial: Vec::new(),
        layout,
        codes: Vec::new(),
        labels: label_defs.iter().map(|(n, _)| Label { name: n.clone(), states: Vec::new() }).collect(),
        rewards: rewards.iter().map(|r| RewardVec { name: r.name.clone(), state: Vec::new(), choice: Vec::new() }).collect(),
        deadlocks: 0,
    };
    let mut key = vec![0u64; mdp.layout.words];
    for init in initial_states(model, &mdp.layout, opts)? {
        if !mdp.layout.encode_into(&init, &mut key) {
            return Err(BuildError::TooLarge(format!("initial state {} is outside the declared ranges", mdp.layout.show(&init))));
        }
        let (idx, fresh) = index.get_or_insert(&key)?;
        if index.len() > opts.max_states {
            return Err(too_many(opts, index.len(), 0, index.heap_bytes()));
        }
        // Only initial states are indexed so far: a known one is already in the list.
        if fresh {
            mdp.initial.push(idx);
        }
    }

    if mdp.initial.is_empty() {
        return Err(BuildError::NoInitialState);
    }
    let nvars = mdp.layout.vars.len();
    let mut cur = vec![0i64; nvars];
    let mut nxt = vec![0i64; nvars];
    let mut dist: Vec<(u32, f64)> = Vec::new();
    let mut scratch = ProductScratch::default();
    let mut s = 0usize;
    while s < index.len() {
        mdp.layout.decode_into(index.code(s), &mut cur);
        let eval_err = |error, cur: &[i64], layout: &StateLayout| BuildError::Eval { error, state: layout.show(cur) };
        mdp.choice_start.push(u32_of(mdp.choice_action.len(), "choices")?);
        for (l, f) in mdp.labels.iter_mut().zip(&label_fns) {
            l.states.push(f(&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))?);
        }
        for (rv, cr) in mdp.rewards.iter_mut().zip(&rewards) {
            let mut total = 0.0;
            for (g, v) in &cr.state_items {
                if g(&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))? {
                    total += v(&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))?;
                }
            }
            rv.state.push(total);
        }
        let first_choice = mdp.choice_action.len();
        for block in &blocks {
            let prod = match block {
                Block::Commands(commands) => {
                    let mut ci = 0usize;
                    while let Some(cmd) = commands.get(ci) {
                        if let Some(d) = guards.disabled_at(cmd, s, &cur).map_err(|e| eval_err(e, &cur, &mdp.layout))? {
                            ci = (cmd.skip[d] as usize).max(ci + 1);
                            continue;
                        }
                        ci += 1;
                        dist.clear();
                        let mut sum = 0.0;
                        for br in &cmd.branches {
                            let p = (br.prob)(&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))?;
                            if !(0.0..=1.0 + opts.sum_tolerance).contains(&p) {
                                return Err(BuildError::BadProbability { prob: p, state: mdp.layout.show(&cur), span: cmd.span });
                            }
                            sum += p;
                            if p == 0.0 {
                                continue;
                            }
                            nxt.copy_from_slice(&cur);
                            for (var, f) in &br.updates {
                                let v = f(&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))?;
                                nxt[*var] = v;
                            }
                            let t = successor(&mdp, &mut index, &nxt, &mut key, (&cur, s, cmd.span), opts)?;
                            match dist.iter_mut().find(|(u, _)| *u == t) {
                                Some(e) => e.1 += p,
                                None => dist.push((t, p)),
                            }
                        }
                        if (sum - 1.0).abs() > opts.sum_tolerance {
                            return Err(BuildError::BadSum { sum, state: mdp.layout.show(&cur), span: cmd.span });
                        }
                        push_choice(&mut mdp, &dist, cmd.action, &rewards, &cur)?;
                    }
                    continue;
                }
                Block::Product(prod) => prod,
            };
            scratch.clear();
            if !scratch.enable(prod, &mut guards, s, &cur).map_err(|e| eval_err(e, &cur, &mdp.layout))? {
                continue;
            }
            // Every combination of enabled commands, the first part varying slowest.
            scratch.combo.clear();
            scratch.combo.extend(scratch.parts.iter().map(|r| r.0));
            loop {
                dist.clear();
                let mut sum = 0.0;
                // A command without branches (none in PRISM) makes the sum 0: refused below.
                let mut more = scratch.combo.iter().all(|&c| scratch.enabled[c].0 < scratch.enabled[c].1);
                scratch.branch.clear();
                scratch.branch.extend(scratch.combo.iter().map(|&c| scratch.enabled[c].0));
                while more {
                    // Probabilities multiplied left to right, as the expanded command's
                    // `p1 * p2 * …` (an omitted one is 1, exact in floating point).
                    let mut p = 1.0;
                    for (k, &b) in scratch.branch.iter().enumerate() {
                        p = if k == 0 { scratch.branches[b].0 } else { p * scratch.branches[b].0 };
                    }
                    if !(0.0..=1.0 + opts.sum_tolerance).contains(&p) {
                        return Err(BuildError::BadProbability { prob: p, state: mdp.layout.show(&cur), span: prod.span });
                    }
                    sum += p;
                    if p != 0.0 {
                        nxt.copy_from_slice(&cur);
                        for &b in &scratch.branch {
                            let (_, from, to) = scratch.branches[b];
                            for &(var, v) in &scratch.updates[from..to] {
                                nxt[var] = v;
                            }
                        }
                        let t = successor(&mdp, &mut index, &nxt, &mut key, (&cur, s, prod.span), opts)?;
                        match dist.iter_mut().find(|(u, _)| *u == t) {
                            Some(e) => e.1 += p,
                            None => dist.push((t, p)),
                        }
                    }
                    more = scratch.next_branches();
                }
                if (sum - 1.0).abs() > opts.sum_tolerance {
                    return Err(BuildError::BadSum { sum, state: mdp.layout.show(&cur), span: prod.span });
                }
                push_choice(&mut mdp, &dist, prod.action, &rewards, &cur)?;
                if !scratch.next_combo() {
                    break;
                }
            }
        }
        if mdp.choice_action.len() == first_choice {
            mdp.deadlocks += 1;
            mdp.succ.push(u32_of(s, "states")?);
            mdp.prob.push(1.0);
            mdp.trans_start.push(u32_of(mdp.succ.len(), "transitions")?);
            mdp.choice_action.push(NO_ACTION);
            for rv in &mut mdp.rewards {
                rv.choice.push(0.0);
            }
        }
        s += 1;
        if s.is_multiple_of(1024) {
            let bytes = heap_bytes(&mdp, &index);
            if bytes > opts.max_memory {
                return Err(too_many(opts, index.len(), s, bytes));
            }
        }
    }
    mdp.choice_start.push(u32_of(mdp.choice_action.len(), "choices")?);
    mdp.codes = index.codes;
    // A stored probability is a branch (at most `1 + sum_tolerance`) or a sum of branches to
    // one successor (at most the command's sum, plus rounding).
    mdp.validate_with((2.0 * opts.sum_tolerance).max(super::PROB_SLACK))?;
    Ok(mdp)
}

/// What the builder explores in each state, in order: plain commands, or a product of
/// several parts whose combinations it forms.
enum Block {
    Commands(Vec<CompiledCommand>),
    Product(CompiledProduct),
}

/// A compiled synchronised product ([`safespec_lang::model::Product`]).
struct CompiledProduct {
    action: u32,
    parts: Vec<Vec<CompiledCommand>>,
    span: Span,
}

impl Guards {
    /// The first conjunct position of `cmd` that is false in state `s` (`None`: enabled);
    /// each distinct conjunct is evaluated once per state.
    #[expect(clippy::indexing_slicing, reason = "conjunct ids index conjuncts and memo (same length)")]
    #[inline(always)]
    fn disabled_at(&mut self, cmd: &CompiledCommand, s: usize, cur: &[i64]) -> Result<Option<usize>, EvalError> {
        for (d, &k) in cmd.conjuncts.iter().enumerate() {
            let memo = &mut self.memo[k as usize];
            let v = if memo.0 == s {
                memo.1
            } else {
                let v = self.conjuncts[k as usize](cur)?;
                *memo = (s, v);
                v
            };
            if !v {
                return Ok(Some(d));
            }
        }
        Ok(None)
    }
}

/// Per state, a product's enabled commands with their branches evaluated once, and the
/// current combination: the builder forms each combination's branches from these.
#[derive(Default)]
struct ProductScratch {
    /// Per part, its range in `enabled`.
    parts: Vec<(usize, usize)>,
    /// Per enabled command, its range in `branches`.
    enabled: Vec<(usize, usize)>,
    /// Per branch of an enabled command: its probability and its range in `updates` (empty
    /// when the probability is 0: the branch is never taken).
    branches: Vec<(f64, usize, usize)>,
    /// `(variable, new value)` of the branches.
    updates: Vec<(usize, i64)>,
    /// The chosen enabled command of each part.
    combo: Vec<usize>,
    /// The chosen branch of each chosen command.
    branch: Vec<usize>,
}

impl ProductScratch {
    fn clear(&mut self) {
        self.parts.clear();
        self.enabled.clear();
        self.branches.clear();
        self.updates.clear();
    }

    /// Evaluate the enabled commands of each part of `prod` in state `s`, part by part;
    /// `false` (and the rest not evaluated) as soon as a part has none.
    #[expect(clippy::indexing_slicing, reason = "skip has one entry per conjunct")]
    fn enable(&mut self, prod: &CompiledProduct, guards: &mut Guards, s: usize, cur: &[i64]) -> Result<bool, EvalError> {
        for part in &prod.parts {
            let first = self.enabled.len();
            let mut ci = 0usize;
            while let Some(cmd) = part.get(ci) {
                if let Some(d) = guards.disabled_at(cmd, s, cur)? {
                    ci = (cmd.skip[d] as usize).max(ci + 1);
                    continue;
                }
                ci += 1;
                let from = self.branches.len();
                for br in &cmd.branches {
                    let p = (br.prob)(cur)?;
                    let start = self.updates.len();
                    if p != 0.0 {
                        for (var, f) in &br.updates {
                            self.updates.push((*var, f(cur)?));
                        }
                    }
                    self.branches.push((p, start, self.updates.len()));
                }
                self.enabled.push((from, self.branches.len()));
            }
            if self.enabled.len() == first {
                return Ok(false);
            }
            self.parts.push((first, self.enabled.len()));
        }
        Ok(true)
    }

    /// Step `branch` to the next combination of the chosen commands' branches (the last
    /// part fastest); `false` after the last.
    #[expect(clippy::indexing_slicing, reason = "one chosen command and branch per part")]
    fn next_branches(&mut self) -> bool {
        for k in (0..self.branch.len()).rev() {
            let (from, to) = self.enabled[self.combo[k]];
            self.branch[k] += 1;
            if self.branch[k] < to {
                return true;
            }
            self.branch[k] = from;
        }
        false
    }

    /// Step `combo` to the next combination of enabled commands (the last part fastest);
    /// `false` after the last.
    #[expect(clippy::indexing_slicing, reason = "one range and one chosen command per part")]
    fn next_combo(&mut self) -> bool {
        for k in (0..self.combo.len()).rev() {
            let (from, to) = self.parts[k];
            self.combo[k] += 1;
            if self.combo[k] < to {
                return true;
            }
            self.combo[k] = from;
        }
        false
    }
}

/// The index of successor `nxt` of state `s` (`cur`), reached by the command at `span`,
/// inserting it when new (refused beyond the state limit or outside the declared ranges).
#[inline(always)]
fn successor(
    mdp: &Mdp,
    index: &mut StateIndex,
    nxt: &[i64],
    key: &mut [u64],
    (cur, s, span): (&[i64], usize, Span),
    opts: &BuildOptions,
) -> Result<u32, BuildError> {
    let layout = &mdp.layout;
    if !layout.encode_into(nxt, key) {
        let (var, value) = out_of_range(layout, nxt);
        return Err(BuildError::OutOfRange { var, value, state: layout.show(cur), span });
    }
    let (t, fresh) = index.get_or_insert(key)?;
    if fresh && index.len() > opts.max_states {
        return Err(too_many(opts, index.len() - 1, s, heap_bytes(mdp, index)));
    }
    Ok(t)
}

/// Append one choice of the state being explored: its distribution, action and transition
/// rewards (evaluated in `cur`).
#[inline(always)]
fn push_choice(mdp: &mut Mdp, dist: &[(u32, f64)], action: u32, rewards: &[CompiledReward], cur: &[i64]) -> Result<(), BuildError> {
    for &(t, p) in dist {
        mdp.succ.push(t);
        mdp.prob.push(p);
    }
    mdp.trans_start.push(u32_of(mdp.succ.len(), "transitions")?);
    mdp.choice_action.push(action);
    let eval_err = |error, layout: &StateLayout| BuildError::Eval { error, state: layout.show(cur) };
    for (rv, cr) in mdp.rewards.iter_mut().zip(rewards) {
        let mut total = 0.0;
        for (a, g, v) in &cr.trans_items {
            if a.is_none_or(|a| a == action) && g(cur).map_err(|e| eval_err(e, &mdp.layout))? {
                total += v(cur).map_err(|e| eval_err(e, &mdp.layout))?;
            }
        }
        rv.choice.push(total);
    }
    Ok(())
}

/// Allocated bytes of the MDP under construction and its state index.
fn heap_bytes(mdp: &Mdp, index: &StateIndex) -> u64 {
    let per_choice = mdp.trans_start.capacity() * 4 + mdp.choice_action.capacity() * 4;
    let per_trans = mdp.succ.capacity() * 4 + mdp.prob.capacity() * 8;
    let labels: usize = mdp.labels.iter().map(|l| l.states.capacity()).sum();
    let rewards: usize = mdp.rewards.iter().map(|r| (r.state.capacity() + r.choice.capacity()) * 8).sum();
    index.heap_bytes() + (mdp.choice_start.capacity() * 4 + per_choice + per_trans + labels + rewards) as u64
}

fn too_many(opts: &BuildOptions, reached: usize, explored: usize, bytes: u64) -> BuildError {
    BuildError::TooManyStates { limit: opts.max_states, max_memory: opts.max_memory, reached, explored, bytes }
}

/// `skip[d]` of command `i`: the first `j > i` whose conjuncts `0..=d` differ from `i`'s.
#[expect(clippy::indexing_slicing, reason = "d < both commands' conjunct counts; a command's skip has one entry per conjunct")]
fn set_skips(commands: &mut [CompiledCommand]) -> Result<(), BuildError> {
    for i in (0..commands.len()).rev() {
        let after = u32_of(i + 1, "commands")?;
        let (mine, rest) = commands.split_at_mut(i + 1);
        let Some(cmd) = mine.last_mut() else { continue };
        let next = rest.first();
        cmd.skip = (0..cmd.conjuncts.len())
            .map(|d| match next {
                // `next.skip` is already set (the loop runs backwards).
                Some(n) if n.conjuncts.len() > d && n.conjuncts[..=d] == cmd.conjuncts[..=d] => n.skip[d],
                _ => after,
            })
            .collect();
    }
    Ok(())
}

fn out_of_range(layout: &StateLayout, values: &[i64]) -> (String, i64) {
    for (slot, v) in layout.vars.iter().zip(values) {
        let ok = v.checked_sub(slot.lo).and_then(|o| u64::try_from(o).ok()).is_some_and(|o| o < slot.size);
        if !ok {
            return (slot.name.clone(), *v);
        }
    }
    (String::new(), 0)
}
