//! Parsing: source text → [`ast::Spec`](crate::ast::Spec). Syntax errors become `E0001` diagnostics.

use crate::ast::*;
use crate::diagnostics::{Code, Diagnostic};
use crate::nesting;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser;
use std::sync::OnceLock;

mod syntax;

pub use syntax::KEYWORDS;

mod generated {
    /// The pest parser generated from `grammar.pest`.
    #[derive(pest_derive::Parser)]
    #[grammar = "grammar.pest"]
    pub struct SpecParser;
}
use generated::{Rule, SpecParser};

/// Parse a whole spec. On a syntax error, returns the single `E0001` diagnostic
/// (pest stops at the first syntax error).
///
/// The text is first [scanned](crate::nesting::scan) for nesting deeper than the stages after
/// the parser can take (`E0003`), so that no input overflows the stack.
pub fn parse(src: &str) -> Result<Spec, Diagnostic> {
    let scanned = nesting::checked_scan(src)?;
    pest::set_error_detail(true);
    let mut pairs = SpecParser::parse(Rule::spec, src).map_err(|e| match scanned.unterminated_comment {
        Some(at) if error_start(&e) >= at => nesting::unterminated_comment(at),
        _ => syntax::syntax_error(src, &e),
    })?;
    let spec = pairs.next().ok_or_else(|| internal(src))?;
    build_spec(spec).map_err(|_| internal(src))
}

/// Parse a single expression (used by the CLI for `--state x=1.0` style values and by tests).
pub fn parse_expr(src: &str) -> Result<Expr, Diagnostic> {
    let trimmed = src.trim();
    let scanned = nesting::checked_scan(trimmed)?;
    if let Some(at) = scanned.unterminated_comment {
        return Err(nesting::unterminated_comment(at));
    }
    pest::set_error_detail(true);
    let mut pairs = SpecParser::parse(Rule::expr, trimmed).map_err(|e| syntax::syntax_error(trimmed, &e))?;
    let pair = pairs.next().ok_or_else(|| internal(trimmed))?;
    if pair.as_str().len() != trimmed.len() {
        let at = pair.as_str().len();
        return Err(Diagnostic::new(
            Code::Syntax,
            Span::new(at, trimmed.len()),
            "unexpected text after expression",
            "not part of the expression",
            "write a single expression",
        ));
    }
    build_expr(pair).map_err(|_| internal(trimmed))
}

fn error_start(e: &pest::error::Error<Rule>) -> usize {
    match e.location {
        pest::error::InputLocation::Pos(p) => p,
        pest::error::InputLocation::Span((a, _)) => a,
    }
}

/// Marker for "the parse tree did not have the shape the grammar promises" — a bug, reported
/// as a diagnostic rather than a panic.
struct Shape;

type R<T> = Result<T, Shape>;

fn internal(src: &str) -> Diagnostic {
    Diagnostic::new(
        Code::Syntax,
        Span::new(0, src.len().min(1)),
        "internal parser error: unexpected parse tree",
        "here",
        "please report this spec to the safespec developers",
    )
}

/// Keyword tokens are atomic (so `!ident_char` sees the very next character) and therefore
/// appear in the parse tree; the builders skip them.
fn is_kw(rule: Rule) -> bool {
    matches!(
        rule,
        Rule::kw_spec
            | Rule::kw_const
            | Rule::kw_formula
            | Rule::kw_state
            | Rule::kw_action
            | Rule::kw_param
            | Rule::kw_delta
            | Rule::kw_transitions
            | Rule::kw_dynamics
            | Rule::kw_simulate
            | Rule::kw_reward
            | Rule::kw_unsafe
            | Rule::kw_goal
            | Rule::kw_label
            | Rule::kw_ensemble
            | Rule::kw_classifier
            | Rule::kw_search
            | Rule::kw_policy
            | Rule::kw_objective
            | Rule::kw_start
            | Rule::kw_verify
            | Rule::kw_init
            | Rule::kw_in
            | Rule::kw_unit
            | Rule::kw_true
            | Rule::kw_if
            | Rule::kw_then
            | Rule::kw_else
            | Rule::kw_theta
            | Rule::kw_noise
            | Rule::kw_return
            | Rule::kw_horizon
            | Rule::kw_discount
            | Rule::kw_int
            | Rule::kw_real
            | Rule::kw_latin
            | Rule::kw_sobol
            | Rule::kw_verdict
            | Rule::kw_fraction
            | Rule::kw_perturb
            | Rule::kw_radius
            | Rule::kw_obs_noise
            | Rule::kw_seed
            | Rule::kw_F
            | Rule::kw_U
            | Rule::kw_heldout
            | Rule::kw_fn
            | Rule::kw_safe
            | Rule::kw_grid
            | Rule::kw_shield
            | Rule::kw_under
            | Rule::kw_bound
            | Rule::kw_kind
            | Rule::kw_require
            | Rule::kw_scenario
            | Rule::kw_eps
            | Rule::kw_confidence
    )
}

/// The children of a pair, without keyword tokens.
fn inner<'i>(p: Pair<'i, Rule>) -> impl Iterator<Item = Pair<'i, Rule>> {
    p.into_inner().filter(|q| !is_kw(q.as_rule()))
}

/// The span of a pair without the whitespace and comments pest's implicit skipping leaves at
/// its end (a rule ending in `x*` or `x?` swallows the skip before the failed repetition).
fn span_of(p: &Pair<'_, Rule>) -> Span {
    let s = p.as_span();
    Span::new(s.start(), trim_end(s.get_input(), s.start(), s.end()))
}

fn trim_end(src: &str, start: usize, mut end: usize) -> usize {
    loop {
        let text = src.get(start..end).unwrap_or("");
        let trimmed = text.trim_end();
        let mut e = start + trimmed.len();
        let line_start = trimmed.rfind('\n').map(|i| i + 1).unwrap_or(0);
        let last_line = trimmed.get(line_start..).unwrap_or("");
        if let Some(pos) = line_comment_start(last_line) {
            e = start + line_start + pos;
        } else if trimmed.ends_with("*/") {
            if let Some(pos) = trimmed.rfind("/*") {
                e = start + pos;
            }
        }
        if e >= end {
            return end;
        }
        end = e;
    }
}

/// Byte offset of a `//` outside string literals in one line.
fn line_comment_start(line: &str) -> Option<usize> {
    let mut in_string = false;
    let bytes = line.as_bytes();
    for (i, b) in bytes.iter().enumerate() {
        match b {
            b'"' => in_string = !in_string,
            b'/' if !in_string && bytes.get(i + 1) == Some(&b'/') => return Some(i),
            _ => {}
        }
    }
    None
}

fn ident(p: Pair<'_, Rule>) -> Ident {
    Ident { span: span_of(&p), name: p.as_str().to_string() }
}

fn next<'i>(it: &mut impl Iterator<Item = Pair<'i, Rule>>) -> R<Pair<'i, Rule>> {
    it.next().ok_or(Shape)
}

/// An optional leading name (`NAME:` before a predicate or property, `[NAME]` in `Rmin[NAME]`),
/// then the pair after it.
fn optional_name<'i>(it: &mut impl Iterator<Item = Pair<'i, Rule>>) -> R<(Option<Ident>, Pair<'i, Rule>)> {
    let q = next(it)?;
    if q.as_rule() == Rule::ident {
        Ok((Some(ident(q)), next(it)?))
    } else {
        Ok((None, q))
    }
}

fn string_lit(p: Pair<'_, Rule>) -> String {
    let s = p.as_str();
    s.get(1..s.len().saturating_sub(1)).unwrap_or("").to_string()
}

fn build_spec(p: Pair<'_, Rule>) -> R<Spec> {
    let mut items_it = inner(p);
    let header = next(&mut items_it)?;
    let name = ident(next(&mut inner(header))?);
    let mut items = Vec::new();
    for pair in items_it {
        if pair.as_rule() == Rule::EOI {
            break;
        }
        items.push(build_item(pair)?);
    }
    Ok(Spec { name, items })
}

fn build_item(p: Pair<'_, Rule>) -> R<Item> {
    let span = span_of(&p);
    let rule = p.as_rule();
    let mut it = inner(p);
    let kind = match rule {
        Rule::const_decl => {
            let name = ident(next(&mut it)?);
            let mut nx = next(&mut it)?;
            let ty = if nx.as_rule() == Rule::scalar_type {
                let t = match next(&mut inner(nx))?.as_rule() {
                    Rule::ty_int => ScalarType::Int,
                    Rule::ty_real => ScalarType::Real,
                    _ => ScalarType::Bool,
                };
                nx = next(&mut it)?;
                Some(t)
            } else {
                None
            };
            ItemKind::Const { name, ty, value: build_expr(nx)? }
        }
        Rule::formula_decl => ItemKind::Formula { name: ident(next(&mut it)?), value: build_expr(next(&mut it)?)? },
        Rule::state_decl => {
            let name = ident(next(&mut it)?);
            let ty = build_var_type(next(&mut it)?)?;
            let mut init = None;
            let mut unit = None;
            for q in it {
                match q.as_rule() {
                    Rule::unit_note => unit = Some(string_lit(next(&mut inner(q))?)),
                    _ => init = Some(build_expr(q)?),
                }
            }
            ItemKind::State { name, ty, init, unit }
        }
        Rule::action_decl => {
            let q = next(&mut it)?;
            match q.as_rule() {
                Rule::action_typed => {
                    let mut qi = inner(q);
                    let name = ident(next(&mut qi)?);
                    let (lo, hi) = build_range(next(&mut qi)?)?;
                    let unit = match qi.next() {
                        Some(u) => Some(string_lit(next(&mut inner(u))?)),
                        None => None,
                    };
                    ItemKind::ActionVar { name, lo, hi, unit }
                }
                _ => ItemKind::ActionLabels { names: inner(q).map(ident).collect() },
            }
        }
        Rule::param_decl => {
            let name = ident(next(&mut it)?);
            let (lo, hi) = build_range(next(&mut it)?)?;
            let mut true_value = None;
            let mut unit = None;
            for q in it {
                match q.as_rule() {
                    Rule::unit_note => unit = Some(string_lit(next(&mut inner(q))?)),
                    _ => true_value = Some(build_expr(q)?),
                }
            }
            ItemKind::Param { name, lo, hi, true_value, unit }
        }
        Rule::delta_decl => ItemKind::Delta { value: build_expr(next(&mut it)?)? },
        Rule::transitions => ItemKind::Transitions { commands: it.map(build_command).collect::<R<_>>()?, products: Vec::new() },
        Rule::dynamics => ItemKind::Dynamics { assignments: it.map(build_assignment).collect::<R<_>>()? },
        Rule::simulate => {
            let scene = ident(next(&mut it)?);
            ItemKind::Simulate { scene, args: it.map(build_setting).collect::<R<_>>()? }
        }
        Rule::reward_decl => {
            let (name, q) = optional_name(&mut it)?;
            let body = if q.as_rule() == Rule::reward_struct {
                RewardBody::Struct(inner(q).map(build_reward_item).collect::<R<_>>()?)
            } else {
                RewardBody::Expr(build_expr(q)?)
            };
            ItemKind::Reward { name, body }
        }
        Rule::unsafe_decl | Rule::goal_decl => {
            let (name, q) = optional_name(&mut it)?;
            let pred = build_expr(q)?;
            if rule == Rule::unsafe_decl {
                ItemKind::Unsafe { name, pred }
            } else {
                ItemKind::Goal { name, pred }
            }
        }
        Rule::region_decl => {
            let class = if next(&mut it)?.as_rule() == Rule::region_safe { RegionClass::Safe } else { RegionClass::Critical };
            ItemKind::Region { class, name: ident(next(&mut it)?), pred: build_expr(next(&mut it)?)? }
        }
        Rule::label_decl => ItemKind::Label { name: ident(next(&mut it)?), pred: build_expr(next(&mut it)?)? },
        Rule::init_decl => ItemKind::Init { pred: build_expr(next(&mut it)?)? },
        Rule::ensemble => ItemKind::Ensemble { items: it.map(build_ensemble_item).collect::<R<_>>()? },
        Rule::classifier => ItemKind::Classifier { settings: build_settings(next(&mut it)?)? },
        Rule::search_block => ItemKind::Search { settings: build_settings(next(&mut it)?)? },
        Rule::policy => {
            let q = next(&mut it)?;
            let body = if q.as_rule() == Rule::policy_tabular {
                PolicyBody::Tabular
            } else {
                let mut items = Vec::new();
                for r in inner(q) {
                    items.push(match r.as_rule() {
                        Rule::theta_decl => PolicyItem::Theta(inner(r).map(build_setting).collect::<R<_>>()?),
                        Rule::noise_decl => PolicyItem::Noise(build_setting(next(&mut inner(r))?)?),
                        _ => PolicyItem::Action(build_setting(r)?),
                    });
                }
                PolicyBody::Params(items)
            };
            ItemKind::Policy { body }
        }
        Rule::objective => {
            let s = next(&mut it)?;
            let sense = if s.as_str().starts_with("min") { Sense::Minimize } else { Sense::Maximize };
            let q = next(&mut it)?;
            let body = if q.as_rule() == Rule::objective_return {
                let mut horizon = None;
                let mut discount = None;
                for e in inner(q) {
                    let is_horizon = e.as_rule() == Rule::ret_horizon;
                    let value = build_expr(next(&mut inner(e))?)?;
                    if is_horizon {
                        horizon = Some(value);
                    } else {
                        discount = Some(value);
                    }
                }
                ObjectiveBody::Return { horizon, discount }
            } else {
                ObjectiveBody::Expr(build_expr(q)?)
            };
            ItemKind::Objective { sense, body }
        }
        Rule::start_decl => ItemKind::Start { values: it.map(build_setting).collect::<R<_>>()? },
        Rule::verify => ItemKind::Verify { properties: it.map(build_property).collect::<R<_>>()? },
        Rule::verify_under => ItemKind::VerifyUnderShield { properties: it.map(build_property).collect::<R<_>>()? },
        Rule::shield_block => ItemKind::Shield { items: it.map(build_shield_item).collect::<R<_>>()? },
        _ => return Err(Shape),
    };
    Ok(Item { kind, span })
}

fn build_range(p: Pair<'_, Rule>) -> R<(Expr, Expr)> {
    let mut it = inner(p);
    Ok((build_expr(next(&mut it)?)?, build_expr(next(&mut it)?)?))
}

fn build_var_type(p: Pair<'_, Rule>) -> R<VarType> {
    Ok(match p.as_rule() {
        Rule::ty_bool => VarType::Bool,
        Rule::int_range => {
            let (lo, hi) = build_range(p)?;
            VarType::Int { lo, hi }
        }
        Rule::real_range => {
            let (lo, hi) = build_range(p)?;
            VarType::Real { lo, hi }
        }
        Rule::enum_type => VarType::Enum { variants: inner(p).map(ident).collect() },
        _ => return Err(Shape),
    })
}

fn build_command(p: Pair<'_, Rule>) -> R<Command> {
    let span = span_of(&p);
    let mut it = inner(p).peekable();
    let action = match it.peek() {
        Some(q) if q.as_rule() == Rule::ident => it.next().map(ident),
        _ => None,
    };
    let guard = build_expr(it.next().ok_or(Shape)?)?;
    let branches = it.map(build_branch).collect::<R<_>>()?;
    Ok(Command { action, guard, branches, span })
}

fn build_branch(p: Pair<'_, Rule>) -> R<Branch> {
    let span = span_of(&p);
    let mut prob = None;
    let mut upper = None;
    let mut updates = Vec::new();
    for q in inner(p) {
        match q.as_rule() {
            Rule::expr => prob = Some(build_expr(q)?),
            Rule::prob_interval => {
                let mut ends = inner(q);
                prob = Some(build_expr(ends.next().ok_or(Shape)?)?);
                upper = Some(build_expr(ends.next().ok_or(Shape)?)?);
            }
            Rule::updates => {
                for u in inner(q) {
                    if u.as_rule() == Rule::update {
                        updates.push(build_assignment(u)?);
                    }
                }
            }
            _ => return Err(Shape),
        }
    }
    Ok(Branch { prob, upper, updates, span })
}

fn build_assignment(p: Pair<'_, Rule>) -> R<Assignment> {
    let span = span_of(&p);
    let mut it = inner(p);
    let primed = next(&mut it)?;
    let target = ident(next(&mut inner(primed))?);
    Ok(Assignment { target, value: build_expr(next(&mut it)?)?, span })
}

fn build_setting(p: Pair<'_, Rule>) -> R<Setting> {
    let mut it = inner(p);
    Ok(Setting { key: ident(next(&mut it)?), value: build_expr(next(&mut it)?)? })
}

fn build_settings(p: Pair<'_, Rule>) -> R<Vec<Setting>> {
    inner(p).map(build_setting).collect()
}

fn build_reward_item(p: Pair<'_, Rule>) -> R<RewardItem> {
    let span = span_of(&p);
    let has_brackets = p.as_str().trim_start().starts_with('[');
    let mut it = inner(p).peekable();
    let action = if has_brackets {
        match it.peek() {
            Some(q) if q.as_rule() == Rule::ident => Some(it.next().map(ident)),
            _ => Some(None),
        }
    } else {
        None
    };
    let guard = build_expr(it.next().ok_or(Shape)?)?;
    let value = build_expr(it.next().ok_or(Shape)?)?;
    Ok(RewardItem { action, guard, value, span })
}

fn build_ensemble_item(p: Pair<'_, Rule>) -> R<EnsembleItem> {
    let span = span_of(&p);
    let rule = p.as_rule();
    let mut it = inner(p);
    Ok(match rule {
        Rule::sample => {
            let param = ident(next(&mut it)?);
            let s = next(&mut it)?;
            let sampling = match s.as_rule() {
                Rule::s_corners => Sampling::Corners,
                Rule::s_grid => Sampling::Grid(build_expr(next(&mut inner(s))?)?),
                Rule::s_latin => Sampling::Latin(build_expr(next(&mut inner(s))?)?),
                Rule::s_sobol => Sampling::Sobol(build_expr(next(&mut inner(s))?)?),
                _ => return Err(Shape),
            };
            EnsembleItem::Sample { param, sampling, span }
        }
        Rule::verdict => {
            let v = next(&mut it)?;
            let verdict = match v.as_rule() {
                Rule::v_all => VerdictSyntax::All,
                Rule::v_sound => VerdictSyntax::Sound,
                Rule::v_scenario => {
                    let mut vi = inner(v);
                    let eps = build_expr(next(&mut vi)?)?;
                    let confidence = build_expr(next(&mut vi)?)?;
                    VerdictSyntax::Scenario { eps, confidence }
                }
                _ => VerdictSyntax::Fraction(build_expr(next(&mut inner(v))?)?),
            };
            EnsembleItem::Verdict { verdict, span }
        }
        Rule::perturb => {
            let count = build_expr(next(&mut it)?)?;
            EnsembleItem::Perturb { count, radii: it.map(build_setting).collect::<R<_>>()?, span }
        }
        Rule::obs_noise => EnsembleItem::ObservationNoise { value: build_expr(next(&mut it)?)?, span },
        Rule::seed => EnsembleItem::Seed { value: build_expr(next(&mut it)?)?, span },
        _ => return Err(Shape),
    })
}

fn build_cmp(p: Pair<'_, Rule>) -> Cmp {
    match p.as_str() {
        "<" => Cmp::Lt,
        "<=" => Cmp::Le,
        ">" => Cmp::Gt,
        ">=" => Cmp::Ge,
        _ => Cmp::Eq,
    }
}

fn build_shield_item(p: Pair<'_, Rule>) -> R<ShieldItem> {
    let span = span_of(&p);
    let rule = p.as_rule();
    let mut it = inner(p);
    Ok(match rule {
        Rule::shield_bound => ShieldItem::Bound { value: build_expr(next(&mut it)?)?, span },
        Rule::shield_kind => ShieldItem::Kind { name: ident(next(&mut it)?), span },
        Rule::shield_require => ShieldItem::Require { property: Box::new(build_property(next(&mut it)?)?), span },
        _ => return Err(Shape),
    })
}

fn build_property(p: Pair<'_, Rule>) -> R<Property> {
    let span = span_of(&p);
    let mut it = inner(p);
    let (name, q) = optional_name(&mut it)?;
    let rule = q.as_rule();
    let mut qi = inner(q);
    let kind = match rule {
        Rule::prob_prop => {
            let opt = if next(&mut qi)?.as_str() == "Pmax" { Opt::Max } else { Opt::Min };
            let path_pair = next(&mut qi)?;
            let path = match path_pair.as_rule() {
                Rule::eventually => {
                    let exprs: Vec<Pair<'_, Rule>> = inner(path_pair).collect();
                    match exprs.len() {
                        1 => PathFormula::Eventually { bound: None, target: build_expr(exprs.into_iter().next().ok_or(Shape)?)? },
                        _ => {
                            let mut ei = exprs.into_iter();
                            let bound = Some(build_expr(ei.next().ok_or(Shape)?)?);
                            PathFormula::Eventually { bound, target: build_expr(ei.next().ok_or(Shape)?)? }
                        }
                    }
                }
                _ => {
                    let mut pi = inner(path_pair);
                    PathFormula::Until { stay: build_expr(next(&mut pi)?)?, target: build_expr(next(&mut pi)?)? }
                }
            };
            let cmp = build_cmp(next(&mut qi)?);
            PropertyKind::Prob { opt, path, cmp, bound: build_expr(next(&mut qi)?)? }
        }
        Rule::reward_prop => {
            let opt = if next(&mut qi)?.as_str() == "Rmax" { Opt::Max } else { Opt::Min };
            let (reward, r) = optional_name(&mut qi)?;
            let target = build_expr(r)?;
            let cmp = build_cmp(next(&mut qi)?);
            PropertyKind::Reward { opt, reward, target, cmp, bound: build_expr(next(&mut qi)?)? }
        }
        Rule::heldout_prop => {
            let cmp = build_cmp(next(&mut qi)?);
            let bound = build_expr(next(&mut qi)?)?;
            let grid = match qi.next() {
                Some(g) => Some(build_expr(g)?),
                None => None,
            };
            PropertyKind::Heldout { cmp, bound, grid }
        }
        Rule::policy_prop => PropertyKind::PolicySafe {
            horizon: match qi.next() {
                Some(h) => Some(build_expr(h)?),
                None => None,
            },
        },
        _ => return Err(Shape),
    };
    Ok(Property { name, kind, span })
}

fn pratt() -> &'static PrattParser<Rule> {
    static PRATT: OnceLock<PrattParser<Rule>> = OnceLock::new();
    PRATT.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::op_implies, Assoc::Right))
            .op(Op::infix(Rule::op_or, Assoc::Left))
            .op(Op::infix(Rule::op_and, Assoc::Left))
            .op(Op::prefix(Rule::op_not))
            .op(Op::infix(Rule::op_eq, Assoc::Left)
                | Op::infix(Rule::op_ne, Assoc::Left)
                | Op::infix(Rule::op_lt, Assoc::Left)
                | Op::infix(Rule::op_le, Assoc::Left)
                | Op::infix(Rule::op_gt, Assoc::Left)
                | Op::infix(Rule::op_ge, Assoc::Left))
            .op(Op::infix(Rule::op_add, Assoc::Left) | Op::infix(Rule::op_sub, Assoc::Left))
            .op(Op::infix(Rule::op_mul, Assoc::Left) | Op::infix(Rule::op_div, Assoc::Left))
            .op(Op::prefix(Rule::op_neg))
            .op(Op::infix(Rule::op_pow, Assoc::Right))
    })
}

/// Build an expression from an `expr` pair.
fn build_expr(p: Pair<'_, Rule>) -> R<Expr> {
    pratt()
        .map_primary(build_primary)
        .map_prefix(|op, rhs| {
            let rhs = rhs?;
            let span = span_of(&op).join(rhs.span);
            let u = if op.as_rule() == Rule::op_not { UnOp::Not } else { UnOp::Neg };
            Ok(Expr { kind: ExprKind::Unary(u, Box::new(rhs)), span })
        })
        .map_infix(|lhs, op, rhs| {
            let (lhs, rhs) = (lhs?, rhs?);
            let b = match op.as_rule() {
                Rule::op_implies => BinOp::Implies,
                Rule::op_or => BinOp::Or,
                Rule::op_and => BinOp::And,
                Rule::op_eq => BinOp::Eq,
                Rule::op_ne => BinOp::Ne,
                Rule::op_lt => BinOp::Lt,
                Rule::op_le => BinOp::Le,
                Rule::op_gt => BinOp::Gt,
                Rule::op_ge => BinOp::Ge,
                Rule::op_add => BinOp::Add,
                Rule::op_sub => BinOp::Sub,
                Rule::op_mul => BinOp::Mul,
                Rule::op_div => BinOp::Div,
                Rule::op_pow => BinOp::Pow,
                _ => return Err(Shape),
            };
            let span = lhs.span.join(rhs.span);
            Ok(Expr { kind: ExprKind::Binary(b, Box::new(lhs), Box::new(rhs)), span })
        })
        .parse(inner(p))
}

fn build_primary(p: Pair<'_, Rule>) -> R<Expr> {
    let span = span_of(&p);
    let kind = match p.as_rule() {
        Rule::expr => {
            // Parenthesised sub-expression.
            return build_expr(p);
        }
        Rule::number => {
            let text = p.as_str().to_string();
            let is_int = !text.contains(['.', 'e', 'E']);
            let value = text.parse::<f64>().map_err(|_| Shape)?;
            ExprKind::Number { text, value, is_int }
        }
        Rule::lit_true => ExprKind::Bool(true),
        Rule::lit_false => ExprKind::Bool(false),
        Rule::atom_unsafe => ExprKind::UnsafeAtom,
        Rule::atom_goal => ExprKind::GoalAtom,
        Rule::primed => ExprKind::Primed(next(&mut inner(p))?.as_str().to_string()),
        Rule::ident => ExprKind::Var(p.as_str().to_string()),
        Rule::if_expr => {
            let mut it = inner(p);
            let c = build_expr(next(&mut it)?)?;
            let a = build_expr(next(&mut it)?)?;
            let b = build_expr(next(&mut it)?)?;
            ExprKind::If(Box::new(c), Box::new(a), Box::new(b))
        }
        Rule::call => {
            let mut it = inner(p);
            let f = ident(next(&mut next(&mut it)?.into_inner())?);
            ExprKind::Call(f, it.map(build_expr).collect::<R<_>>()?)
        }
        _ => return Err(Shape),
    };
    Ok(Expr { kind, span })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precedence_of_not_and_neg() {
        let e = parse_expr("!x == 1 & -a ^ 2 < 3").expect("parses");
        // (!(x == 1)) & ((-(a ^ 2)) < 3)
        let ExprKind::Binary(BinOp::And, l, r) = e.kind else { panic!("top is &") };
        assert!(matches!(l.kind, ExprKind::Unary(UnOp::Not, _)));
        let ExprKind::Binary(BinOp::Lt, rl, _) = r.kind else { panic!("rhs is <") };
        let ExprKind::Unary(UnOp::Neg, inner) = rl.kind else { panic!("neg") };
        assert!(matches!(inner.kind, ExprKind::Binary(BinOp::Pow, _, _)));
    }

    #[test]
    fn command_with_probabilities() {
        let spec = parse("spec s state e: {a, b} init a action go transitions { [go] e == a -> 0.25: (e' = b) + 1 - 0.25: true }")
            .expect("parses");
        let ItemKind::Transitions { commands, .. } = &spec.items[2].kind else { panic!("transitions") };
        assert_eq!(commands[0].branches.len(), 2);
        assert!(commands[0].branches[1].updates.is_empty());
    }

    #[test]
    fn syntax_error_is_located() {
        let src = "spec s\nstate x: real in [0, 1\n";
        let d = parse(src).expect_err("fails");
        assert_eq!(d.code, Code::Syntax);
        // An unclosed `[` is reported at its opener, with the place the parser gave up.
        assert_eq!(d.span.start, src.find('[').unwrap_or(0));
        assert!(d.related.iter().any(|r| r.span.start >= src.find('1').unwrap_or(0)));
    }
}
