//! The canonical formatter: AST → text, keeping every comment.
//!
//! Layout: one item per line, blocks with two-space indentation, single spaces around binary
//! operators, minimal parentheses (plus parentheses around compound operands of `!` and unary
//! `-`, for readability). Comments are re-attached to the nearest following item or block
//! entry; an end-of-line comment stays at the end of its line. At most one blank line is kept
//! between top-level items, and only where the source had one. A line longer than
//! [`MAX_WIDTH`] columns is broken at its loosest operator, with continuation lines indented
//! one level deeper (the private `wrap` module holds the rule; short lines stay whole).

use crate::ast::*;

mod wrap;

pub use wrap::MAX_WIDTH;
use wrap::{flat, mark, wrap, Brk};

/// Format a parsed spec. `src` is the text it was parsed from (for comments and blank lines);
/// pass `""` to format a generated AST.
pub fn format_spec(spec: &Spec, src: &str) -> String {
    let mut p = Printer { out: String::new(), comments: scan_comments(src), next: 0, src };
    p.spec(spec);
    p.out
}

/// A comment found in the source.
#[derive(Debug, Clone)]
struct Comment {
    start: usize,
    text: String,
}

/// Find `//` and `/* */` comments, skipping string literals.
fn scan_comments(src: &str) -> Vec<Comment> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        match (bytes.get(i), bytes.get(i + 1)) {
            (Some(b'"'), _) => {
                i += 1;
                while i < bytes.len() && bytes.get(i) != Some(&b'"') && bytes.get(i) != Some(&b'\n') {
                    i += 1;
                }
                i += 1;
            }
            (Some(b'/'), Some(b'/')) => {
                let start = i;
                while i < bytes.len() && bytes.get(i) != Some(&b'\n') {
                    i += 1;
                }
                let text = src.get(start..i).unwrap_or("").trim_end().to_string();
                out.push(Comment { start, text });
            }
            (Some(b'/'), Some(b'*')) => {
                let start = i;
                i += 2;
                while i < bytes.len() && !(bytes.get(i) == Some(&b'*') && bytes.get(i + 1) == Some(&b'/')) {
                    i += 1;
                }
                i = (i + 2).min(bytes.len());
                out.push(Comment { start, text: src.get(start..i).unwrap_or("").to_string() });
            }
            _ => i += 1,
        }
    }
    out
}

struct Printer<'s> {
    out: String,
    comments: Vec<Comment>,
    next: usize,
    src: &'s str,
}

impl Printer<'_> {
    /// Write one logical line: on one physical line if it fits [`MAX_WIDTH`], else broken at
    /// its loosest break marks (see [`wrap`]).
    fn line(&mut self, indent: usize, text: &str) {
        for (ind, l) in wrap(text, indent) {
            self.raw_line(ind, &l);
        }
    }

    /// Write one physical line as is (comments: never wrapped).
    fn raw_line(&mut self, indent: usize, text: &str) {
        for _ in 0..indent {
            self.out.push_str("  ");
        }
        self.out.push_str(text);
        self.out.push('\n');
    }

    /// Emit, on their own lines, all comments that start before `pos`.
    fn leading(&mut self, pos: usize, indent: usize) {
        while let Some(c) = self.comments.get(self.next) {
            if c.start >= pos {
                break;
            }
            let text = c.text.clone();
            self.next += 1;
            for l in text.lines() {
                self.raw_line(indent, l.trim_end());
            }
        }
    }

    /// If the next comment starts on the same line right after `end`, append it to the line
    /// just written.
    fn trailing(&mut self, end: usize) {
        let Some(c) = self.comments.get(self.next) else { return };
        if c.start < end || !c.text.starts_with("//") {
            return;
        }
        let between = self.src.get(end..c.start).unwrap_or("\n");
        if between.contains('\n') {
            return;
        }
        let text = c.text.clone();
        self.next += 1;
        if self.out.ends_with('\n') {
            self.out.pop();
        }
        self.out.push(' ');
        self.out.push_str(&text);
        self.out.push('\n');
    }

    fn blank_before(&self, prev_end: usize, start: usize) -> bool {
        let gap = self.src.get(prev_end..start).unwrap_or("");
        // A blank line: two newlines with only whitespace between them, outside comments.
        let mut newlines = 0;
        for l in gap.split('\n').skip(1) {
            if l.trim().is_empty() {
                newlines += 1;
            }
        }
        newlines > 1 || (newlines == 1 && !gap.trim_end_matches([' ', '\t']).ends_with('\n'))
    }

    fn spec(&mut self, spec: &Spec) {
        self.leading(spec.name.span.start, 0);
        self.line(0, &format!("spec {}", spec.name.name));
        self.trailing(spec.name.span.end);
        self.out.push('\n');
        let mut prev_end: Option<usize> = None;
        for item in &spec.items {
            if let Some(pe) = prev_end {
                if self.blank_before(pe, item.span.start) {
                    self.out.push('\n');
                }
            }
            self.leading(item.span.start, 0);
            self.item(item);
            self.trailing(item.span.end);
            prev_end = Some(item.span.end);
        }
        self.leading(usize::MAX, 0);
    }

    fn item(&mut self, item: &Item) {
        let end = item.span.end;
        match &item.kind {
            ItemKind::Const { name, ty, value } => {
                let t = match ty {
                    Some(ScalarType::Int) => ": int",
                    Some(ScalarType::Real) => ": real",
                    Some(ScalarType::Bool) => ": bool",
                    None => "",
                };
                self.line(0, &format!("const {}{t} = {}", name.name, expr(value)));
            }
            ItemKind::Formula { name, value } => self.line(0, &format!("formula {} = {}", name.name, expr(value))),
            ItemKind::State { name, ty, init, unit } => {
                let mut s = format!("state {}: {}", name.name, var_type(ty));
                if let Some(i) = init {
                    s.push_str(&format!(" init {}", expr(i)));
                }
                push_unit(&mut s, unit);
                self.line(0, &s);
            }
            ItemKind::ActionLabels { names } => {
                let n: Vec<&str> = names.iter().map(|n| n.name.as_str()).collect();
                self.line(0, &format!("action {}", n.join(&comma())));
            }
            ItemKind::ActionVar { name, lo, hi, unit } => {
                let mut s = format!("action {}: real in [{}, {}]", name.name, expr(lo), expr(hi));
                push_unit(&mut s, unit);
                self.line(0, &s);
            }
            ItemKind::Param { name, lo, hi, true_value, unit } => {
                let mut s = format!("param {}: real in [{}, {}]", name.name, expr(lo), expr(hi));
                if let Some(t) = true_value {
                    s.push_str(&format!(" true {}", expr(t)));
                }
                push_unit(&mut s, unit);
                self.line(0, &s);
            }
            ItemKind::Delta { value } => self.line(0, &format!("delta {}", expr(value))),
            ItemKind::Transitions { commands, products } => {
                self.line(0, "transitions {");
                for c in commands {
                    self.leading(c.span.start, 1);
                    self.line(1, &command(c));
                    self.trailing(c.span.end);
                }
                // Products have no syntax of their own: shown as the commands they stand for.
                for c in products.iter().flat_map(Product::expand) {
                    self.line(1, &command(&c));
                }
                self.close(end);
            }
            ItemKind::Dynamics { assignments } => {
                self.line(0, "dynamics {");
                for a in assignments {
                    self.leading(a.span.start, 1);
                    self.line(1, &format!("{}' = {}", a.target.name, expr(&a.value)));
                    self.trailing(a.span.end);
                }
                self.close(end);
            }
            ItemKind::Simulate { scene, args } => {
                self.line(0, &format!("simulate {} {{", scene.name));
                self.settings_lines(args);
                self.close(end);
            }
            ItemKind::Reward { name, body } => {
                let n = name.as_ref().map(|n| format!("{}: ", n.name)).unwrap_or_default();
                match body {
                    RewardBody::Expr(e) => self.line(0, &format!("reward {n}{}", expr(e))),
                    RewardBody::Struct(items) => {
                        self.line(0, &format!("reward {n}{{"));
                        for it in items {
                            self.leading(it.span.start, 1);
                            let a = match &it.action {
                                None => String::new(),
                                Some(None) => "[] ".to_string(),
                                Some(Some(a)) => format!("[{}] ", a.name),
                            };
                            // Without brackets a guard starting with `-` would continue the
                            // previous item's value.
                            let guard = if it.action.is_none() { guard_leading_minus(expr(&it.guard)) } else { expr(&it.guard) };
                            self.line(1, &format!("{a}{guard} : {}", expr(&it.value)));
                            self.trailing(it.span.end);
                        }
                        self.close(end);
                    }
                }
            }
            ItemKind::Unsafe { name, pred } | ItemKind::Goal { name, pred } => {
                let kw = if matches!(item.kind, ItemKind::Unsafe { .. }) { "unsafe" } else { "goal" };
                let n = name.as_ref().map(|n| format!("{}: ", n.name)).unwrap_or_default();
                self.line(0, &format!("{kw} {n}{}", expr(pred)));
            }
            ItemKind::Label { name, pred } => self.line(0, &format!("label {} = {}", name.name, expr(pred))),
            ItemKind::Region { class, name, pred } => self.line(0, &format!("{} {}: {}", class.keyword(), name.name, expr(pred))),
            ItemKind::Init { pred } => self.line(0, &format!("init {{ {} }}", expr(pred))),
            ItemKind::Ensemble { items } => {
                self.line(0, "ensemble {");
                for it in items {
                    let (span, text) = match it {
                        EnsembleItem::Sample { param, sampling, span } => {
                            let s = match sampling {
                                Sampling::Corners => "corners".to_string(),
                                Sampling::Grid(n) => format!("grid {}", expr(n)),
                                Sampling::Latin(n) => format!("latin {}", expr(n)),
                                Sampling::Sobol(n) => format!("sobol {}", expr(n)),
                            };
                            (span, format!("{}: {s}", param.name))
                        }
                        EnsembleItem::Verdict { verdict, span } => {
                            let v = match verdict {
                                VerdictSyntax::All => "all".to_string(),
                                VerdictSyntax::Sound => "sound".to_string(),
                                VerdictSyntax::Fraction(e) => format!("fraction >= {}", expr(e)),
                                VerdictSyntax::Scenario { eps, confidence } => {
                                    format!("scenario eps {} confidence {}", expr(eps), expr(confidence))
                                }
                            };
                            (span, format!("verdict {v}"))
                        }
                        EnsembleItem::Perturb { count, radii, span } => {
                            let r: Vec<String> = radii.iter().map(setting).collect();
                            let inner = if r.is_empty() { "{}".to_string() } else { format!("{{ {} }}", r.join(&comma())) };
                            (span, format!("perturb {} radius {inner}", expr(count)))
                        }
                        EnsembleItem::ObservationNoise { value, span } => (span, format!("observation_noise {}", expr(value))),
                        EnsembleItem::Seed { value, span } => (span, format!("seed {}", expr(value))),
                    };
                    self.leading(span.start, 1);
                    self.line(1, &text);
                    self.trailing(span.end);
                }
                self.close(end);
            }
            ItemKind::Classifier { settings } | ItemKind::Search { settings } => {
                let kw = if matches!(item.kind, ItemKind::Classifier { .. }) { "classifier" } else { "search" };
                self.line(0, &format!("{kw} {{"));
                self.settings_lines(settings);
                self.close(end);
            }
            ItemKind::Policy { body } => match body {
                PolicyBody::Tabular => self.line(0, "policy tabular"),
                PolicyBody::Params(items) => {
                    self.line(0, "policy {");
                    for it in items {
                        let (start, stop, text) = match it {
                            PolicyItem::Theta(ss) => {
                                let start = ss.first().map(|s| s.key.span.start).unwrap_or(0);
                                let stop = ss.last().map(|s| s.value.span.end).unwrap_or(0);
                                (start, stop, format!("theta {}", ss.iter().map(setting).collect::<Vec<_>>().join(&comma())))
                            }
                            PolicyItem::Action(s) => (s.key.span.start, s.value.span.end, setting(s)),
                            PolicyItem::Noise(s) => (s.key.span.start, s.value.span.end, format!("noise {}", setting(s))),
                        };
                        self.leading(start, 1);
                        self.line(1, &text);
                        self.trailing(stop);
                    }
                    self.close(end);
                }
            },
            ItemKind::Objective { sense, body } => {
                let s = match sense {
                    Sense::Minimize => "minimize",
                    Sense::Maximize => "maximize",
                };
                let b = match body {
                    ObjectiveBody::Expr(e) => expr(e),
                    ObjectiveBody::Return { horizon, discount } => {
                        let mut b = "return".to_string();
                        if let Some(h) = horizon {
                            b.push_str(&format!(" horizon {}", expr(h)));
                        }
                        if let Some(d) = discount {
                            b.push_str(&format!(" discount {}", expr(d)));
                        }
                        b
                    }
                };
                self.line(0, &format!("objective {s} {b}"));
            }
            ItemKind::Start { values } => {
                let v: Vec<String> = values.iter().map(setting).collect();
                let inner = if v.is_empty() { "{}".to_string() } else { format!("{{ {} }}", v.join(&comma())) };
                self.line(0, &format!("start {inner}"));
            }
            ItemKind::Verify { properties } => {
                self.line(0, "verify {");
                for p in properties {
                    self.leading(p.span.start, 1);
                    self.line(1, &property(p));
                    self.trailing(p.span.end);
                }
                self.close(end);
            }
            ItemKind::VerifyUnderShield { properties } => {
                self.line(0, "verify under shield {");
                for p in properties {
                    self.leading(p.span.start, 1);
                    self.line(1, &property(p));
                    self.trailing(p.span.end);
                }
                self.close(end);
            }
            ItemKind::Shield { items } => self.shield_block(items, end),
        }
    }

    /// `shield { bound: b; kind: NAME; require … }`, one entry a line.
    fn shield_block(&mut self, items: &[ShieldItem], end: usize) {
        self.line(0, "shield {");
        for it in items {
            let (start, stop, text) = match it {
                ShieldItem::Bound { value, span } => (span.start, span.end, format!("bound: {}", expr(value))),
                ShieldItem::Kind { name, span } => (span.start, span.end, format!("kind: {}", name.name)),
                ShieldItem::Require { property: p, span } => (span.start, span.end, format!("require {}", property(p))),
            };
            self.leading(start, 1);
            self.line(1, &text);
            self.trailing(stop);
        }
        self.close(end);
    }

    fn settings_lines(&mut self, settings: &[Setting]) {
        for s in settings {
            self.leading(s.key.span.start, 1);
            self.line(1, &setting(s));
            self.trailing(s.value.span.end);
        }
    }

    /// Close a block: comments inside it before its `}` stay inside.
    fn close(&mut self, end: usize) {
        self.leading(end, 1);
        self.line(0, "}");
    }
}

fn push_unit(s: &mut String, unit: &Option<String>) {
    if let Some(u) = unit {
        s.push_str(&format!(" unit \"{u}\""));
    }
}

fn var_type(t: &VarType) -> String {
    match t {
        VarType::Bool => "bool".into(),
        VarType::Int { lo, hi } => format!("int in [{}, {}]", expr(lo), expr(hi)),
        VarType::Real { lo, hi } => format!("real in [{}, {}]", expr(lo), expr(hi)),
        VarType::Enum { variants } => format!("{{{}}}", variants.iter().map(|v| v.name.as_str()).collect::<Vec<_>>().join(&comma())),
    }
}

fn setting(s: &Setting) -> String {
    format!("{} = {}", s.key.name, expr(&s.value))
}

fn command(c: &Command) -> String {
    let a = c.action.as_ref().map(|a| a.name.as_str()).unwrap_or("");
    let branches: Vec<String> = c
        .branches
        .iter()
        .map(|b| {
            let u = if b.updates.is_empty() {
                "true".to_string()
            } else {
                b.updates
                    .iter()
                    .map(|u| format!("({}' = {})", u.target.name, expr(&u.value)))
                    .collect::<Vec<_>>()
                    .join(&format!("{}& ", mark(Brk::Update)))
            };
            match (&b.prob, &b.upper) {
                (Some(p), Some(q)) => format!("[{}{}{}]: {u}", expr(p), comma(), expr(q)),
                (Some(p), None) => format!("{}: {u}", expr(p)),
                (None, _) => u,
            }
        })
        .collect();
    format!("[{a}] {}{}-> {}", expr(&c.guard), mark(Brk::Arrow), branches.join(&format!("{}+ ", mark(Brk::Branch))))
}

fn property(p: &Property) -> String {
    let n = p.name.as_ref().map(|n| format!("{}: ", n.name)).unwrap_or_default();
    let body = match &p.kind {
        PropertyKind::Prob { opt, path, cmp, bound } => {
            let op = if *opt == Opt::Max { "Pmax" } else { "Pmin" };
            let path = match path {
                PathFormula::Eventually { bound: None, target } => format!("F {}", expr(target)),
                PathFormula::Eventually { bound: Some(k), target } => {
                    format!("F <= {} {}", expr_prec(k, 10), guard_leading_minus(expr(target)))
                }
                PathFormula::Until { stay, target } => format!("{} U {}", expr(stay), expr(target)),
            };
            format!("{op}({path}) {} {}", cmp.as_str(), expr(bound))
        }
        PropertyKind::Reward { opt, reward, target, cmp, bound } => {
            let op = if *opt == Opt::Max { "Rmax" } else { "Rmin" };
            let r = reward.as_ref().map(|r| format!("[{}]", r.name)).unwrap_or_default();
            format!("{op}{r}(F {}) {} {}", expr(target), cmp.as_str(), expr(bound))
        }
        PropertyKind::Heldout { cmp, bound, grid } => {
            let g = grid.as_ref().map(|g| format!(" grid {}", expr(g))).unwrap_or_default();
            format!("heldout fn {} {}{g}", cmp.as_str(), expr(bound))
        }
        PropertyKind::PolicySafe { horizon } => {
            let h = horizon.as_ref().map(|h| format!(" horizon {}", expr(h))).unwrap_or_default();
            format!("policy safe{h}")
        }
    };
    format!("{n}{body}")
}

/// `,` and a mark for the space after it.
fn comma() -> String {
    format!(",{}", mark(Brk::Comma))
}

fn guard_leading_minus(s: String) -> String {
    if s.starts_with('-') {
        format!("({s})")
    } else {
        s
    }
}

/// Format an expression with minimal parentheses, on one line.
pub fn expr_text(e: &Expr) -> String {
    flat(&expr(e))
}

/// An expression with break marks, for the printer's lines.
fn expr(e: &Expr) -> String {
    expr_prec(e, 0)
}

fn expr_prec(e: &Expr, min: u8) -> String {
    match &e.kind {
        ExprKind::Number { text, .. } => text.clone(),
        ExprKind::Bool(b) => b.to_string(),
        ExprKind::Var(v) => v.clone(),
        ExprKind::Primed(v) => format!("{v}'"),
        ExprKind::UnsafeAtom => "unsafe".into(),
        ExprKind::GoalAtom => "goal".into(),
        ExprKind::Unary(op, a) => {
            let sym = if *op == UnOp::Neg { "-" } else { "!" };
            let inner = match a.kind {
                ExprKind::Binary(..) | ExprKind::If(..) | ExprKind::Unary(..) => format!("({})", expr(a)),
                _ => expr_prec(a, op.precedence()),
            };
            let s = format!("{sym}{inner}");
            if op.precedence() < min {
                format!("({s})")
            } else {
                s
            }
        }
        ExprKind::Binary(op, a, b) => {
            let p = op.precedence();
            let (lmin, rmin) = if op.right_assoc() { (p + 1, p) } else { (p, p + 1) };
            let s = format!("{}{}{} {}", expr_prec(a, lmin), mark(Brk::Op(p)), op.as_str(), expr_prec(b, rmin));
            if p < min {
                format!("({s})")
            } else {
                s
            }
        }
        ExprKind::Call(f, args) => format!("{}({})", f.name, args.iter().map(expr).collect::<Vec<_>>().join(&comma())),
        ExprKind::If(c, a, b) => {
            let m = mark(Brk::IfElse);
            let s = format!("if {}{m}then {}{m}else {}", expr(c), expr(a), expr(b));
            if min > 0 {
                format!("({s})")
            } else {
                s
            }
        }
    }
}
