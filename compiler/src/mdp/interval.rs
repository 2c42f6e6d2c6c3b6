//! Interval MDPs of parametric discrete models: transition probabilities that depend on the
//! unknown parameters (`param slip: real in [0.05, 0.3]`, `1 - slip: (x' = x + 1)`) or are
//! written as PRISM-style intervals (`[0.1, 0.2]: (x' = 1)`).
//!
//! Guards and updates of a discrete model never read parameters (the checker refuses it), so
//! the reachable states, the choices and the successors are the same for every parameter
//! value; only the probabilities move. An [`IntervalMdp`] keeps the plain model's storage
//! ([`Mdp`]: states, choices, successors, labels, rewards) and adds, per transition, a
//! probability interval `[lower, upper]`: the hull over a parameter (sub-)box of the
//! transition's probability, enclosed by outward-rounded interval arithmetic
//! ([`crate::expr::interval`]), so for every parameter value in the box the true probability
//! lies inside. The plain model's `prob` array holds placeholder probabilities (one share per
//! branch of a parametric command) that fix the structure only: read the intervals.
//!
//! The structure is built by the plain builder ([`super::build()`]) on a copy of the model
//! whose parametric probabilities are replaced by those placeholders; the intervals are then
//! evaluated per reachable state ([`IntervalMdp::on_box`] again for any sub-box, which is what
//! parameter-region refinement needs). Every reachable state's parametric distribution is
//! also checked: each interval inside `[0, 1]`, the lower ends summing to at most 1 and the
//! upper ends to at least 1, and the exact sum equal to 1 at the box's two extreme corners and
//! its centre.

use super::expr::{compile_bool, compile_stored, BoolFn, IntFn};
use super::{build, BuildError, BuildOptions, Mdp};
use crate::expr::interval::{self as iv, next_down, next_up, IVal, Interval, IntervalEnv};
use crate::expr::StateRef;
use safespec_lang::ast::Span;
use safespec_lang::eval::{self, Env};
use safespec_lang::model::{Branch, Domain, Expr, ExprKind, Model, Type, Value};

/// Tolerance on the sum of a distribution's probabilities and on interval ends just outside
/// `[0, 1]` (outward rounding widens an exact 1 by a few ulps).
pub const SUM_TOLERANCE: f64 = 1e-6;

/// A parameter's range in a box.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamRange {
    /// The parameter's name.
    pub name: String,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// Why a parametric model could not be turned into an interval MDP.
#[derive(Debug, Clone, thiserror::Error)]
pub enum IntervalError {
    /// The plain builder failed on the model's structure.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// A reachable state's parametric branches are not a distribution for every parameter
    /// value in the box.
    #[error("{what} in state {state}")]
    NotDistribution {
        /// What is wrong.
        what: String,
        /// The state, as `x=1, y=2`.
        state: String,
        /// The command.
        span: Span,
    },
    /// The structure built by the plain builder does not match the model's commands (a
    /// builder bug, never the model's fault).
    #[error("internal error in interval-MDP building: {0}")]
    Internal(String),
    /// A construct the interval builder does not support.
    #[error("unsupported in interval-MDP building: {what}")]
    Unsupported {
        /// What was found.
        what: String,
        /// Where.
        span: Span,
    },
}

impl IntervalError {
    /// The source location most relevant to the error, if any.
    pub fn span(&self) -> Option<Span> {
        match self {
            IntervalError::Build(e) => e.span(),
            IntervalError::NotDistribution { span, .. } | IntervalError::Unsupported { span, .. } => Some(*span),
            IntervalError::Internal(_) => None,
        }
    }
}

/// Per-transition probability intervals of an [`IntervalMdp`] over one parameter box.
#[derive(Debug, Clone, PartialEq)]
pub struct Intervals {
    /// Lower end per transition (aligned with [`Mdp::succ`]).
    pub lower: Vec<f64>,
    /// Upper end per transition.
    pub upper: Vec<f64>,
}

/// A parametric contribution to one transition: branch `branch` of command `command` taken
/// in state `state`, adding its probability to transition `trans`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Term {
    trans: u32,
    state: u32,
    command: u32,
    branch: u32,
}

/// An interval MDP (see the module docs).
#[derive(Debug, Clone)]
pub struct IntervalMdp {
    /// The structure (states, choices, successors, labels, rewards); its `prob` entries are
    /// placeholders.
    pub mdp: Mdp,
    /// The declared parameter box.
    pub params: Vec<ParamRange>,
    /// The intervals over the whole declared box.
    pub intervals: Intervals,
    /// Per transition, the part of its probability that does not depend on parameters.
    base: Vec<f64>,
    /// The parametric contributions, by state.
    terms: Vec<Term>,
    /// The parametric commands' branches (by command index of the model).
    branches: Vec<Vec<Branch>>,
}

/// Whether a branch's probability depends on the parameters or is an interval.
fn parametric_branch(b: &Branch) -> bool {
    b.upper.is_some() || b.prob.mentions_param()
}

/// Whether the model has a transition probability that depends on a parameter or is an
/// interval: then it is checked as an interval MDP ([`build_interval`]) instead of a plain one.
pub fn is_parametric(model: &Model) -> bool {
    parametric_span(model).is_some()
}

/// Where the first parametric or interval branch probability of `model` is written.
pub fn parametric_span(model: &Model) -> Option<Span> {
    let cmds = model.commands.iter().chain(model.products.iter().flat_map(|p| p.parts.iter().flatten()));
    cmds.flat_map(|c| &c.branches).find(|b| parametric_branch(b)).map(|b| b.span)
}

/// The declared parameter box of `model`.
pub fn declared_box(model: &Model) -> Vec<ParamRange> {
    model.params.iter().map(|p| ParamRange { name: p.name.clone(), lo: p.lo, hi: p.hi }).collect()
}

fn lit(v: f64) -> Expr {
    Expr { kind: ExprKind::Lit(Value::Real(v)), ty: Type::Real, span: Span::default() }
}

/// `e` with every parameter replaced by its value in `point` (one per declared parameter):
/// the plain model at that parameter point. Interval branches keep their lower end.
pub fn substitute_expr(e: &Expr, point: &[f64]) -> Expr {
    let kind = match &e.kind {
        ExprKind::Param(i) => return point.get(*i).map_or_else(|| e.clone(), |v| Expr { span: e.span, ..lit(*v) }),
        ExprKind::Unary(op, a) => ExprKind::Unary(*op, Box::new(substitute_expr(a, point))),
        ExprKind::Binary(op, a, b) => ExprKind::Binary(*op, Box::new(substitute_expr(a, point)), Box::new(substitute_expr(b, point))),
        ExprKind::If(c, a, b) => {
            ExprKind::If(Box::new(substitute_expr(c, point)), Box::new(substitute_expr(a, point)), Box::new(substitute_expr(b, point)))
        }
        ExprKind::Call(f, args) => ExprKind::Call(*f, args.iter().map(|a| substitute_expr(a, point)).collect()),
        k => k.clone(),
    };
    Expr { kind, ty: e.ty, span: e.span }
}

/// The plain model at parameter point `point` (one value per declared parameter): every
/// branch probability with the parameters substituted. Interval branches are left as they
/// are (the plain builder refuses them).
pub fn at_point(model: &Model, point: &[f64]) -> Model {
    let mut m = model.clone();
    for c in &mut m.commands {
        for b in &mut c.branches {
            if b.upper.is_none() {
                b.prob = substitute_expr(&b.prob, point);
            }
        }
    }
    m
}

/// A compiled parametric command: its guard and each branch's update functions.
struct Compiled {
    guard: BoolFn,
    updates: Vec<Vec<(usize, IntFn)>>,
    /// Whether any branch is parametric (else its choice's probabilities are the plain ones).
    parametric: bool,
}

/// The stored state values as reference-evaluator values.
fn values_of(model: &Model, stored: &[i64]) -> Vec<Value> {
    model
        .states
        .iter()
        .zip(stored)
        .map(|(sv, &v)| match sv.domain {
            Domain::Bool => Value::Bool(v != 0),
            Domain::Enum(e) => Value::Enum(e, usize::try_from(v).unwrap_or(0)),
            _ => Value::Int(v),
        })
        .collect()
}

/// Build the interval MDP of a parametric discrete model over its declared parameter box.
pub fn build_interval(model: &Model, opts: &BuildOptions) -> Result<IntervalMdp, IntervalError> {
    for p in &model.products {
        if let Some(c) = p.parts.iter().flatten().find(|c| c.branches.iter().any(parametric_branch)) {
            return Err(IntervalError::Unsupported {
                what: "a parametric probability in a synchronised product (write the combined commands out)".into(),
                span: c.span,
            });
        }
    }
    // The structure: parametric commands get one placeholder share per branch (a branch
    // written as a constant 0 stays 0: the plain model never takes it either).
    let mut structural = model.clone();
    for c in &mut structural.commands {
        if !c.branches.iter().any(parametric_branch) {
            continue;
        }
        let zero = |b: &Branch| b.upper.is_none() && matches!(b.prob.kind, ExprKind::Lit(v) if v.as_f64() == Some(0.0));
        let live = c.branches.iter().filter(|b| !zero(b)).count().max(1);
        for b in &mut c.branches {
            let share = if zero(b) { 0.0 } else { 1.0 / live as f64 };
            b.prob = lit(share);
            b.upper = None;
        }
        // Shares of `live` branches sum to 1 within a few ulps (the builder's tolerance).
    }
    let plain = build::build(&structural, opts)?;
    let compiled: Vec<Compiled> = model
        .commands
        .iter()
        .map(|c| {
            Ok(Compiled {
                guard: compile_bool(&c.guard)?,
                updates: c
                    .branches
                    .iter()
                    .map(|b| b.updates.iter().map(|(i, e)| Ok((*i, compile_stored(e)?))).collect::<Result<Vec<_>, BuildError>>())
                    .collect::<Result<_, _>>()?,
                parametric: c.branches.iter().any(parametric_branch),
            })
        })
        .collect::<Result<_, BuildError>>()?;
    let index = plain.code_index();
    let mut base = vec![0.0; plain.num_transitions()];
    let mut terms = Vec::new();
    let params = declared_box(model);
    let corners = check_points(&params);
    let mut nxt: Vec<i64> = Vec::new();
    for s in 0..plain.num_states() {
        let cur = plain.values(s);
        let mut choices = plain.choices(s);
        for (k, (cmd, comp)) in model.commands.iter().zip(&compiled).enumerate() {
            let eval_err = |error| BuildError::Eval { error, state: plain.layout.show(&cur) };
            if !(comp.guard)(&cur).map_err(eval_err)? {
                continue;
            }
            let Some(c) = choices.next() else {
                return Err(IntervalError::Internal("fewer choices than enabled commands".into()));
            };
            if !comp.parametric {
                for t in plain.transitions(c) {
                    if let (Some(b), Some(p)) = (base.get_mut(t), plain.prob.get(t)) {
                        *b = *p;
                    }
                }
                continue;
            }
            let values = values_of(model, &cur);
            let show = || plain.layout.show(&cur);
            for (j, (b, ups)) in cmd.branches.iter().zip(&comp.updates).enumerate() {
                let zero = b.upper.is_none() && matches!(b.prob.kind, ExprKind::Lit(v) if v.as_f64() == Some(0.0));
                if zero {
                    continue;
                }
                nxt.clear();
                nxt.extend_from_slice(&cur);
                for (var, f) in ups {
                    let v = f(&cur).map_err(eval_err)?;
                    if let Some(slot) = nxt.get_mut(*var) {
                        *slot = v;
                    }
                }
                let code = plain.layout.encode(&nxt).unwrap_or_default();
                let succ = index.get(code.as_slice()).copied();
                let trans = plain.transitions(c).find(|&t| plain.succ.get(t).is_some_and(|&u| Some(u as usize) == succ));
                let Some(trans) = trans else {
                    return Err(IntervalError::Internal("a branch's successor is not among its choice's transitions".into()));
                };
                let as_u32 = |x: usize| u32::try_from(x).map_err(|_| BuildError::TooLarge("more than 2^32 transitions".into()));
                if parametric_branch(b) {
                    terms.push(Term { trans: as_u32(trans)?, state: as_u32(s)?, command: as_u32(k)?, branch: as_u32(j)? });
                } else {
                    let env = Env { state: &values, ..Default::default() };
                    let p = eval::eval(&b.prob, &env).map_err(eval_err)?.as_f64().unwrap_or(f64::NAN);
                    if let Some(x) = base.get_mut(trans) {
                        *x += p;
                    }
                }
            }
            // The exact sum at the check points (interval branches: their ends bracket 1).
            for point in &corners {
                let env = Env { state: &values, param: point, ..Default::default() };
                let (mut lo, mut hi) = (0.0, 0.0);
                for b in &cmd.branches {
                    let p = eval::eval(&b.prob, &env).map_err(eval_err)?.as_f64().unwrap_or(f64::NAN);
                    let q = match &b.upper {
                        Some(u) => eval::eval(u, &env).map_err(eval_err)?.as_f64().unwrap_or(f64::NAN),
                        None => p,
                    };
                    lo += p;
                    hi += q;
                }
                if !(lo <= 1.0 + SUM_TOLERANCE && hi >= 1.0 - SUM_TOLERANCE) {
                    let at: Vec<String> = params.iter().zip(point).map(|(r, v)| format!("{}={v}", r.name)).collect();
                    return Err(IntervalError::NotDistribution {
                        what: format!("the branch probabilities sum to {lo} (not 1) at {}", at.join(", ")),
                        state: show(),
                        span: cmd.span,
                    });
                }
            }
        }
        // Product and deadlock choices are never parametric: their plain probabilities.
        for c in choices {
            for t in plain.transitions(c) {
                if let (Some(b), Some(p)) = (base.get_mut(t), plain.prob.get(t)) {
                    *b = *p;
                }
            }
        }
    }
    let branches =
        model.commands.iter().map(|c| if c.branches.iter().any(parametric_branch) { c.branches.clone() } else { Vec::new() }).collect();
    let mut imdp = IntervalMdp {
        mdp: plain,
        params: params.clone(),
        intervals: Intervals { lower: Vec::new(), upper: Vec::new() },
        base,
        terms,
        branches,
    };
    imdp.intervals = imdp.on_box(&params)?;
    Ok(imdp)
}

/// The points where the exact sum of a parametric distribution is checked: the box's lower
/// and upper corners and its centre.
fn check_points(params: &[ParamRange]) -> Vec<Vec<f64>> {
    vec![params.iter().map(|p| p.lo).collect(), params.iter().map(|p| p.hi).collect(), params.iter().map(|p| 0.5 * (p.lo + p.hi)).collect()]
}

impl IntervalMdp {
    /// Whether the model has any parametric transition at all (an interval model of a
    /// plain model has none).
    pub fn has_parametric(&self) -> bool {
        !self.terms.is_empty()
    }

    /// The probability intervals over the parameter box `bx` (one range per declared
    /// parameter, inside the declared box): every transition's probability, for every
    /// parameter value in `bx`, lies in its interval. A reachable state whose intervals leave
    /// `[0, 1]` or cannot sum to 1 is an error.
    pub fn on_box(&self, bx: &[ParamRange]) -> Result<Intervals, IntervalError> {
        let mut lower = self.base.clone();
        let mut upper = self.base.clone();
        let param: Vec<Interval> = bx.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
        let mut state_iv: Vec<Interval> = Vec::new();
        let mut cur_state = u32::MAX;
        for term in &self.terms {
            if term.state != cur_state {
                cur_state = term.state;
                state_iv.clear();
                state_iv.extend(self.mdp.values(term.state as usize).iter().map(|&v| Interval::point(v as f64)));
            }
            let Some(b) = self.branches.get(term.command as usize).and_then(|bs| bs.get(term.branch as usize)) else { continue };
            let env = IntervalEnv { state: &state_iv, param: &param, ..Default::default() };
            let bad = |what: String| IntervalError::NotDistribution { what, state: self.mdp.show_state(term.state as usize), span: b.span };
            let num = |e: &Expr| match iv::eval(e, &env, StateRef::Current) {
                Ok(IVal::Num(x)) => Ok(x),
                _ => Err(bad("a branch probability cannot be bounded over the parameter box (it may be undefined there)".into())),
            };
            let lo_iv = num(&b.prob)?;
            let (lo, hi) = match &b.upper {
                Some(u) => (lo_iv.lo, num(u)?.hi),
                None => (lo_iv.lo, lo_iv.hi),
            };
            if lo < -SUM_TOLERANCE || hi > 1.0 + SUM_TOLERANCE || lo > hi {
                return Err(bad(format!("a branch probability ranges over [{lo}, {hi}] on the parameter box, not inside [0, 1]")));
            }
            let t = term.trans as usize;
            if let (Some(l), Some(h)) = (lower.get_mut(t), upper.get_mut(t)) {
                *l = next_down(*l + lo.max(0.0));
                *h = next_up(*h + hi.min(1.0));
            }
        }
        for l in &mut lower {
            *l = l.clamp(0.0, 1.0);
        }
        for h in &mut upper {
            *h = h.clamp(0.0, 1.0);
        }
        for c in 0..self.mdp.num_choices() {
            let tr = self.mdp.transitions(c);
            let lo: f64 = lower.get(tr.clone()).map_or(0.0, |x| x.iter().sum());
            let hi: f64 = upper.get(tr).map_or(0.0, |x| x.iter().sum());
            if lo > 1.0 + SUM_TOLERANCE || hi < 1.0 - SUM_TOLERANCE {
                let owner = (0..self.mdp.num_states()).find(|&s| self.mdp.choices(s).contains(&c)).unwrap_or(0);
                return Err(IntervalError::NotDistribution {
                    what: format!("a choice's probability intervals cannot sum to 1 (lower ends sum to {lo}, upper ends to {hi})"),
                    state: self.mdp.show_state(owner),
                    span: Span::default(),
                });
            }
        }
        Ok(Intervals { lower, upper })
    }
}

/// Split box `bx` in two halves along parameter `axis`.
pub fn split_box(bx: &[ParamRange], axis: usize) -> (Vec<ParamRange>, Vec<ParamRange>) {
    let (mut a, mut b) = (bx.to_vec(), bx.to_vec());
    if let (Some(x), Some(y)) = (a.get_mut(axis), b.get_mut(axis)) {
        let mid = 0.5 * (x.lo + x.hi);
        x.hi = mid;
        y.lo = mid;
    }
    (a, b)
}
