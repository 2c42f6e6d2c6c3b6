//! Breadth-first exploration of a discrete model's reachable states into an [`Mdp`].

use super::expr::{compile_bool, compile_real, compile_stored, BoolFn, IntFn, RealFn};
use super::{BuildError, Label, Mdp, RewardVec, StateLayout, VarKind, VarSlot, NO_ACTION, NO_COMMAND};
use rustc_hash::FxHashMap;
use safespec_lang::ast::{BinOp, Span};
use safespec_lang::model::{Domain, Expr, ExprKind, Model, ModelKind, RewardKind, Value};

/// Limits for exploration.
#[derive(Debug, Clone, Copy)]
pub struct BuildOptions {
    /// Stop with [`BuildError::TooManyStates`] beyond this many reachable states.
    pub max_states: usize,
    /// Tolerance on the sum of a command's branch probabilities.
    pub sum_tolerance: f64,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions { max_states: 200_000_000, sum_tolerance: 1e-6 }
    }
}

/// Codes up to this many are indexed by a dense table instead of a hash map.
const DENSE_LIMIT: u64 = 1 << 25;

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

/// Distinct guard conjuncts, shared between commands. PRISM imports flatten synchronised
/// products into one command per combination of module commands, whose guards are
/// conjunctions of the modules' guards: evaluating each distinct conjunct once per state and
/// skipping whole runs of commands that share a false prefix makes the product cost about
/// the number of enabled combinations instead of all of them.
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

enum Index {
    Dense(Vec<u32>),
    Hash(FxHashMap<u64, u32>),
}

impl Index {
    /// The index of `code`, inserting `next` when it is new. Codes come from
    /// [`StateLayout::encode`], so they are below `layout.space`, the dense table's length.
    #[expect(clippy::indexing_slicing, reason = "codes < layout.space = dense table length")]
    fn get_or_insert(&mut self, code: u64, next: u32) -> (u32, bool) {
        match self {
            Index::Dense(v) => {
                // `code < space <= DENSE_LIMIT` fits `usize`.
                let slot = &mut v[code as usize];
                if *slot == u32::MAX {
                    *slot = next;
                    (next, true)
                } else {
                    (*slot, false)
                }
            }
            Index::Hash(m) => match m.entry(code) {
                std::collections::hash_map::Entry::Occupied(o) => (*o.get(), false),
                std::collections::hash_map::Entry::Vacant(v) => {
                    v.insert(next);
                    (next, true)
                }
            },
        }
    }
}

#[expect(clippy::indexing_slicing, reason = "checked models only name declared enum types")]
fn layout(model: &Model) -> Result<StateLayout, BuildError> {
    let mut vars = Vec::new();
    let mut mult: u64 = 1;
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
        vars.push(VarSlot { name: sv.name.clone(), lo, size: size.max(1), mult, kind });
        mult = mult
            .checked_mul(size.max(1))
            .filter(|m| *m < (1u64 << 63))
            .ok_or_else(|| BuildError::TooLarge("product of variable ranges exceeds 2^63".into()))?;
    }
    Ok(StateLayout { vars, space: mult })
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

#[expect(clippy::indexing_slicing, reason = "checked models only start variables they declare")]
fn initial_states(model: &Model, layout: &StateLayout) -> Result<Vec<Vec<i64>>, BuildError> {
    let base: Vec<i64> = model.states.iter().zip(&layout.vars).map(|(s, slot)| s.init.map_or(slot.lo, stored)).collect();
    if model.starts.is_empty() {
        return Ok(vec![base]);
    }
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
    Ok(out)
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
    let layout = layout(model)?;
    let mut guards = Guards { conjuncts: Vec::new(), memo: Vec::new() };
    let mut conjunct_ids: FxHashMap<String, u32> = FxHashMap::default();
    let mut commands = model
        .commands
        .iter()
        .map(|c| {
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
        })
        .collect::<Result<Vec<_>, BuildError>>()?;
    guards.memo = vec![(usize::MAX, false); guards.conjuncts.len()];
    // skip[d] of command i: the first j > i whose conjuncts 0..=d differ from i's.
    set_skips(&mut commands)?;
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

    let mut index = if layout.space <= DENSE_LIMIT {
        // `space <= DENSE_LIMIT` fits `usize`.
        Index::Dense(vec![u32::MAX; layout.space as usize])
    } else {
        Index::Hash(FxHashMap::default())
    };
    let mut mdp = Mdp {
        choice_start: Vec::new(),
        trans_start: vec![0],
        succ: Vec::new(),
        prob: Vec::new(),
        choice_action: Vec::new(),
        choice_command: Vec::new(),
        actions: model.actions.iter().map(|a| a.name().to_string()).collect(),
        initial: Vec::new(),
        layout,
        codes: Vec::new(),
        labels: label_defs.iter().map(|(n, _)| Label { name: n.clone(), states: Vec::new() }).collect(),
        rewards: rewards.iter().map(|r| RewardVec { name: r.name.clone(), state: Vec::new(), choice: Vec::new() }).collect(),
        deadlocks: 0,
    };
    let show = |layout: &StateLayout, v: &[i64]| layout.show(v);
    for init in initial_states(model, &mdp.layout)? {
        let code = mdp
            .layout
            .encode(&init)
            .ok_or_else(|| BuildError::TooLarge(format!("initial state {} is outside the declared ranges", show(&mdp.layout, &init))))?;
        let next = u32_of(mdp.codes.len(), "states")?;
        let (idx, fresh) = index.get_or_insert(code, next);
        if fresh {
            mdp.codes.push(code);
        }
        if !mdp.initial.contains(&idx) {
            mdp.initial.push(idx);
        }
    }

    let nvars = mdp.layout.vars.len();
    let mut cur = vec![0i64; nvars];
    let mut nxt = vec![0i64; nvars];
    let mut dist: Vec<(u32, f64)> = Vec::new();
    let mut s = 0usize;
    while let Some(&code) = mdp.codes.get(s) {
        mdp.layout.decode_into(code, &mut cur);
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
        let mut ci = 0usize;
        while let Some(cmd) = commands.get(ci) {
            let mut disabled_at = None;
            for (d, &k) in cmd.conjuncts.iter().enumerate() {
                let memo = &mut guards.memo[k as usize];
                let v = if memo.0 == s {
                    memo.1
                } else {
                    let v = guards.conjuncts[k as usize](&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))?;
                    *memo = (s, v);
                    v
                };
                if !v {
                    disabled_at = Some(d);
                    break;
                }
            }
            if let Some(d) = disabled_at {
                ci = (cmd.skip[d] as usize).max(ci + 1);
                continue;
            }
            ci += 1;
            let ci = ci - 1;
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
                let code = match mdp.layout.encode(&nxt) {
                    Some(c) => c,
                    None => {
                        let (var, value) = out_of_range(&mdp.layout, &nxt);
                        return Err(BuildError::OutOfRange { var, value, state: mdp.layout.show(&cur), span: cmd.span });
                    }
                };
                let fresh_idx = u32_of(mdp.codes.len(), "states")?;
                let (t, fresh) = index.get_or_insert(code, fresh_idx);
                if fresh {
                    if mdp.codes.len() >= opts.max_states {
                        return Err(BuildError::TooManyStates { limit: opts.max_states });
                    }
                    mdp.codes.push(code);
                }
                match dist.iter_mut().find(|(u, _)| *u == t) {
                    Some(e) => e.1 += p,
                    None => dist.push((t, p)),
                }
            }
            if (sum - 1.0).abs() > opts.sum_tolerance {
                return Err(BuildError::BadSum { sum, state: mdp.layout.show(&cur), span: cmd.span });
            }
            for &(t, p) in &dist {
                mdp.succ.push(t);
                mdp.prob.push(p);
            }
            mdp.trans_start.push(u32_of(mdp.succ.len(), "transitions")?);
            mdp.choice_action.push(cmd.action);
            mdp.choice_command.push(u32_of(ci, "commands")?);
            for (rv, cr) in mdp.rewards.iter_mut().zip(&rewards) {
                let mut total = 0.0;
                for (a, g, v) in &cr.trans_items {
                    if a.is_none_or(|a| a == cmd.action) && g(&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))? {
                        total += v(&cur).map_err(|e| eval_err(e, &cur, &mdp.layout))?;
                    }
                }
                rv.choice.push(total);
            }
        }
        if mdp.choice_action.len() == first_choice {
            mdp.deadlocks += 1;
            mdp.succ.push(u32_of(s, "states")?);
            mdp.prob.push(1.0);
            mdp.trans_start.push(u32_of(mdp.succ.len(), "transitions")?);
            mdp.choice_action.push(NO_ACTION);
            mdp.choice_command.push(NO_COMMAND);
            for rv in &mut mdp.rewards {
                rv.choice.push(0.0);
            }
        }
        s += 1;
    }
    mdp.choice_start.push(u32_of(mdp.choice_action.len(), "choices")?);
    // A stored probability is a branch (at most `1 + sum_tolerance`) or a sum of branches to
    // one successor (at most the command's sum, plus rounding).
    mdp.validate_with((2.0 * opts.sum_tolerance).max(super::PROB_SLACK))?;
    Ok(mdp)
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
