//! Nesting limits for hostile input.
//!
//! Every stage after the lexer recurses on the expression tree: the pest parser on brackets and
//! `if`, the AST builder on prefix operators and right-associative chains, and the checker,
//! constant folding, formatter, evaluator and the compiler's lowering on every tree level (a
//! left-associative chain `a + b + c + …` is a tree as deep as it is long). [`scan`] is a cheap
//! iterative pre-scan of the byte stream that bounds the depth of every expression tree the text
//! can produce *before* any of those stages runs, so that an input that passes cannot overflow
//! the stack; [`expr_depth`] measures a syntax tree built in memory (e.g. by the PRISM import).
//!
//! The bound counts, along the worst path, one level per open bracket (`(`, `[`, `{`), one per
//! open `if` (or PRISM `?:`) and one per operator in the same flat run of operands, whatever
//! its precedence. It never underestimates the tree depth: every tree node on a root-to-leaf
//! path is either an operator of a run on that path or a bracket/`if` that encloses the rest.

use crate::ast::{Expr, ExprKind, Span};
use crate::diagnostics::{Code, Diagnostic};

/// The deepest nesting accepted, in the units of [`scan`] and [`expr_depth`].
///
/// Chosen so that the deepest accepted input is parsed, checked and formatted on a 2 MiB thread
/// (the test harness default) in an unoptimised build with room to spare: measured, every
/// driver at the limit (chains, prefix runs, brackets, calls, `if`s, 64 calls around a 195-term
/// chain, formula chains at the checker's limit) fits in 768 KiB; see `tests/hostile.rs`.
pub const MAX_DEPTH: usize = 256;

/// The most brackets and `if`s (PRISM: `?:`) open at once.
///
/// Separate from [`MAX_DEPTH`] and lower, because the generated pest parser, compiled without
/// optimisation, uses several KiB of stack per bracket level (about 8 KiB for `f(f(…))`): 64
/// levels stay far below a 2 MiB stack, while 256 would not.
pub const MAX_NESTING: usize = 64;

/// The deepest expression tree accepted, counting a leaf as one level (as [`expr_depth`]
/// does): a text that passes [`scan`] gives trees at most this deep.
pub const MAX_TREE_DEPTH: usize = MAX_DEPTH + 1;

/// Which grammar the text follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    /// The safespec spec language (`//` and `/* */` comments, `if … then … else`).
    Spec,
    /// The PRISM language (`//` comments, `c ? a : b`, `=` is equality).
    Prism,
}

/// Why [`scan`] refused a text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScanError {
    /// The nesting bound exceeds [`MAX_DEPTH`], or more than [`MAX_NESTING`] brackets are
    /// open, at byte offset `at` (the token that crossed it).
    TooDeep {
        /// Byte offset of the offending token.
        at: usize,
        /// Byte length of the offending token.
        len: usize,
        /// True when [`MAX_NESTING`] was exceeded, false for [`MAX_DEPTH`].
        brackets: bool,
    },
}

/// The result of a successful [`scan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Scanned {
    /// The largest nesting bound seen (≤ [`MAX_DEPTH`]).
    pub depth: usize,
    /// The most brackets and `if`s open at once (≤ [`MAX_NESTING`]).
    pub nesting: usize,
    /// Byte offset of a `/*` that is never closed (spec dialect only).
    pub unterminated_comment: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FrameKind {
    Root,
    Bracket,
    /// `if` (state 0: condition, 1: then-branch, 2: else-branch) or PRISM `?` (starts at 1).
    Cond(u8),
}

#[derive(Debug, Clone, Copy)]
struct Frame {
    kind: FrameKind,
    /// The bound contributed by the enclosing frames' current segments.
    base: usize,
    /// Operators in the current segment.
    ops: usize,
    /// The deepest bracket/`if` operand closed in the current segment.
    max_child: usize,
    /// The deepest finished segment.
    best: usize,
    /// A bracket that holds a non-expression (`(x' = e)` updates, settings): its closing acts
    /// as a separator in the enclosing frame.
    not_expr: bool,
}

impl Frame {
    fn new(kind: FrameKind, base: usize) -> Frame {
        Frame { kind, base, ops: 0, max_child: 0, best: 0, not_expr: false }
    }
    fn weight(&self) -> usize {
        usize::from(self.kind != FrameKind::Root)
    }
    /// This frame's own bound so far (without `base`).
    fn value(&self) -> usize {
        self.weight() + self.best.max(self.ops + self.max_child)
    }
    fn finish_segment(&mut self) {
        self.best = self.best.max(self.ops + self.max_child);
        self.ops = 0;
        self.max_child = 0;
    }
    /// The base of a frame opened in this frame's current segment.
    fn child_base(&self) -> usize {
        self.base + self.weight() + self.ops
    }
}

struct Scanner {
    frames: Vec<Frame>,
    deepest: usize,
    nesting: usize,
}

impl Scanner {
    #[expect(clippy::indexing_slicing, reason = "the stack was just made non-empty")]
    fn top(&mut self) -> &mut Frame {
        if self.frames.is_empty() {
            self.frames.push(Frame::new(FrameKind::Root, 0));
        }
        let last = self.frames.len() - 1;
        &mut self.frames[last]
    }
    fn check(&mut self, at: usize, len: usize) -> Result<(), ScanError> {
        let f = *self.top();
        let live = f.base + f.value();
        self.deepest = self.deepest.max(live);
        if live > MAX_DEPTH {
            return Err(ScanError::TooDeep { at, len, brackets: false });
        }
        Ok(())
    }
    /// Pop the top frame and hand its bound to the enclosing frame's current segment.
    fn pop(&mut self) {
        if self.frames.len() <= 1 {
            return;
        }
        let Some(f) = self.frames.pop() else { return };
        let parent = self.top();
        if f.not_expr {
            parent.finish_segment();
        } else {
            parent.max_child = parent.max_child.max(f.value());
        }
    }
    /// Close the `if` frames on top whose state is in `states`.
    fn close_conds(&mut self, states: &[u8]) {
        while let FrameKind::Cond(s) = self.top().kind {
            if !states.contains(&s) {
                break;
            }
            self.pop();
        }
    }
    fn separator(&mut self) {
        self.close_conds(&[0, 1, 2]);
        self.top().finish_segment();
    }
    fn op(&mut self, at: usize, len: usize) -> Result<(), ScanError> {
        self.top().ops += 1;
        self.check(at, len)
    }
    fn open(&mut self, kind: FrameKind, at: usize, len: usize) -> Result<(), ScanError> {
        let base = self.top().child_base();
        self.frames.push(Frame::new(kind, base));
        let open = self.frames.len() - 1;
        self.nesting = self.nesting.max(open);
        if open > MAX_NESTING {
            return Err(ScanError::TooDeep { at, len, brackets: true });
        }
        self.check(at, len)
    }
}

/// Keywords that start a declaration (never part of an expression): a segment boundary.
fn is_decl_keyword(word: &str, dialect: Dialect) -> bool {
    match dialect {
        Dialect::Spec => matches!(
            word,
            "spec"
                | "const"
                | "formula"
                | "state"
                | "action"
                | "param"
                | "delta"
                | "transitions"
                | "dynamics"
                | "simulate"
                | "reward"
                | "label"
                | "ensemble"
                | "classifier"
                | "search"
                | "policy"
                | "objective"
                | "start"
                | "verify"
                | "init"
                | "unit"
                | "radius"
                | "horizon"
                | "discount"
                | "grid"
                | "latin"
                | "sobol"
                | "perturb"
                | "seed"
                | "observation_noise"
                | "verdict"
        ),
        Dialect::Prism => matches!(
            word,
            "module" | "endmodule" | "const" | "formula" | "label" | "global" | "rewards" | "endrewards" | "init" | "endinit"
        ),
    }
}

/// Bound the nesting depth of every expression in `src` without recursion (see the module
/// docs). Fails at the first token where the bound exceeds [`MAX_DEPTH`] or more than
/// [`MAX_NESTING`] brackets are open. Linear in the length
/// of `src`; never fails on text that is merely ill-formed (the parser reports that).
pub fn scan(src: &str, dialect: Dialect) -> Result<Scanned, ScanError> {
    let b = src.as_bytes();
    let at = |i: usize| b.get(i).copied().unwrap_or(0);
    let mut s = Scanner { frames: vec![Frame::new(FrameKind::Root, 0)], deepest: 0, nesting: 0 };
    let mut unterminated_comment = None;
    // True when the previous token ended an operand: a new operand after it starts a new
    // expression (the grammars have no juxtaposition), which is a segment boundary.
    let mut after_operand = false;
    let mut i = 0;
    while i < b.len() {
        let c = at(i);
        let start = i;
        match c {
            b' ' | b'\t' | b'\r' | b'\n' => {
                i += 1;
                continue;
            }
            b'/' if at(i + 1) == b'/' => {
                while i < b.len() && at(i) != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if at(i + 1) == b'*' && dialect == Dialect::Spec => {
                match src.get(i + 2..).and_then(|r| r.find("*/")) {
                    Some(k) => i += 2 + k + 2,
                    None => {
                        unterminated_comment = Some(i);
                        break;
                    }
                }
                continue;
            }
            b'"' => {
                i += 1;
                while i < b.len() && at(i) != b'"' && !(dialect == Dialect::Spec && at(i) == b'\n') {
                    i += 1;
                }
                i += 1;
                if after_operand {
                    s.separator();
                }
                after_operand = true;
                continue;
            }
            _ => {}
        }
        if c.is_ascii_alphanumeric() || c == b'_' {
            let numeric = c.is_ascii_digit();
            while i < b.len() && (at(i).is_ascii_alphanumeric() || at(i) == b'_' || (numeric && at(i) == b'.' && at(i + 1) != b'.')) {
                // An exponent sign belongs to the number: `1e-5`.
                if numeric && matches!(at(i), b'e' | b'E') && matches!(at(i + 1), b'+' | b'-') && at(i + 2).is_ascii_digit() {
                    i += 2;
                }
                i += 1;
            }
            let word = src.get(start..i).unwrap_or("");
            if is_decl_keyword(word, dialect) {
                s.separator();
                after_operand = false;
                continue;
            }
            match (dialect, word) {
                (Dialect::Spec, "if") => {
                    if after_operand {
                        s.separator();
                    }
                    s.open(FrameKind::Cond(0), start, 2)?;
                    after_operand = false;
                }
                (Dialect::Spec, "then") => {
                    s.close_conds(&[2]);
                    if s.top().kind == FrameKind::Cond(0) {
                        s.top().finish_segment();
                        s.top().kind = FrameKind::Cond(1);
                    }
                    after_operand = false;
                }
                (Dialect::Spec, "else") => {
                    s.close_conds(&[2]);
                    if s.top().kind == FrameKind::Cond(1) {
                        s.top().finish_segment();
                        s.top().kind = FrameKind::Cond(2);
                    }
                    after_operand = false;
                }
                // `F <= 10 x`, `x U y`: the keyword separates two expressions.
                (Dialect::Spec, "F" | "U" | "in" | "fn") => {
                    s.separator();
                    after_operand = false;
                }
                _ => {
                    if after_operand {
                        s.separator();
                    }
                    after_operand = true;
                }
            }
            continue;
        }
        let two = [c, at(i + 1)];
        let three = [c, at(i + 1), at(i + 2)];
        i += 1;
        match c {
            b'(' | b'[' | b'{' => {
                // `x (y)` after an operand is a call in PRISM and in `f(x)`; never a boundary.
                if after_operand && c != b'(' {
                    s.separator();
                }
                s.open(FrameKind::Bracket, start, 1)?;
                after_operand = false;
            }
            b')' | b']' | b'}' => {
                s.close_conds(&[0, 1, 2]);
                if s.top().kind == FrameKind::Bracket {
                    s.pop();
                }
                after_operand = true;
            }
            b'\'' => {
                // A prime: `x'` is an operand in the spec language; in PRISM it only occurs in
                // updates `(x' = e)`.
                if dialect == Dialect::Prism {
                    s.top().not_expr = true;
                }
                after_operand = true;
            }
            b';' | b',' => {
                s.separator();
                after_operand = false;
            }
            b'.' if at(i) == b'.' => {
                i += 1;
                s.separator();
                after_operand = false;
            }
            b'-' if at(i) == b'>' => {
                i += 1;
                s.separator();
                after_operand = false;
            }
            b'?' if dialect == Dialect::Prism => {
                s.open(FrameKind::Cond(1), start, 1)?;
                after_operand = false;
            }
            b':' => {
                if dialect == Dialect::Prism {
                    s.close_conds(&[2]);
                    if s.top().kind == FrameKind::Cond(1) {
                        s.top().finish_segment();
                        s.top().kind = FrameKind::Cond(2);
                        after_operand = false;
                        continue;
                    }
                }
                s.separator();
                after_operand = false;
            }
            b'<' if dialect == Dialect::Prism && three == *b"<=>" => {
                i += 2;
                s.op(start, 3)?;
                after_operand = false;
            }
            b'=' if dialect == Dialect::Spec && !matches!(at(i), b'=' | b'>') => {
                // A single `=`: assignment or setting, not an expression operator.
                s.separator();
                s.top().not_expr = true;
                after_operand = false;
            }
            b'!' if after_operand && at(i) != b'=' => {
                // `a !b`: a prefix operator after an operand starts a new expression.
                s.separator();
                s.op(start, 1)?;
                after_operand = false;
            }
            b'+' | b'-' | b'*' | b'/' | b'^' | b'!' | b'&' | b'|' | b'<' | b'>' | b'=' => {
                let len = if matches!(two, [b'=' | b'!' | b'<' | b'>', b'='] | [b'=', b'>']) { 2 } else { 1 };
                i += len - 1;
                s.op(start, len)?;
                after_operand = false;
            }
            _ => {
                // Any other byte (non-ASCII text, stray punctuation) is left to the parser.
                after_operand = false;
            }
        }
    }
    Ok(Scanned { depth: s.deepest, nesting: s.nesting, unterminated_comment })
}

/// The depth of an expression tree (a leaf is 1), measured without recursion.
pub fn expr_depth(e: &Expr) -> usize {
    let mut deepest = 0;
    let mut stack = vec![(e, 1usize)];
    while let Some((e, d)) = stack.pop() {
        deepest = deepest.max(d);
        match &e.kind {
            ExprKind::Unary(_, a) => stack.push((a, d + 1)),
            ExprKind::Binary(_, a, b) => {
                stack.push((a, d + 1));
                stack.push((b, d + 1));
            }
            ExprKind::Call(_, args) => stack.extend(args.iter().map(|a| (a, d + 1))),
            ExprKind::If(c, a, b) => {
                stack.push((c, d + 1));
                stack.push((a, d + 1));
                stack.push((b, d + 1));
            }
            _ => {}
        }
    }
    deepest
}

/// Run the nesting pre-scan; a text nested too deeply is an `E0003` at the offending token.
pub(crate) fn checked_scan(src: &str) -> Result<Scanned, Diagnostic> {
    scan(src, Dialect::Spec).map_err(|ScanError::TooDeep { at, len, brackets }| {
        let (message, help) = if brackets {
            (
                format!("brackets nested too deeply: more than {} brackets or `if`s open at once", MAX_NESTING),
                "flatten the expression: fewer nested parentheses, calls or `if … else if …` branches",
            )
        } else {
            (
                format!("expression nested too deeply: more than {} levels of brackets, operators or `if`s", MAX_DEPTH),
                "simplify the expression: group long chains in balanced parentheses, e.g. `(a + b) + (c + d)` instead of `a + b + c + d`",
            )
        };
        Diagnostic::new(Code::TooDeep, Span::new(at, at + len), message, "the nesting limit is exceeded here", help)
    })
}

/// The diagnostic of a `/*` that is never closed.
pub(crate) fn unterminated_comment(at: usize) -> Diagnostic {
    Diagnostic::new(
        Code::Syntax,
        Span::new(at, at + 2),
        "syntax error: unterminated block comment",
        "this `/*` is never closed",
        "close the comment with `*/`",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn depth(src: &str) -> usize {
        scan(src, Dialect::Spec).map(|s| s.depth).unwrap_or(usize::MAX)
    }

    #[test]
    fn brackets_operators_and_ifs_count() {
        assert_eq!(depth("x"), 0);
        assert_eq!(depth("((x))"), 2);
        assert_eq!(depth("a + b + c"), 2);
        assert_eq!(depth("--x"), 2);
        assert_eq!(depth("if a then b else if c then d else e"), 2);
        // A parenthesised chain as the first operand of another chain: both count.
        assert_eq!(depth("(a + b + c) + d + e"), 1 + 2 + 2);
    }

    #[test]
    fn separators_reset_the_count() {
        let many = "const c = 1 + 2\n".repeat(1000);
        assert_eq!(depth(&many), 1);
        let updates = format!("transitions {{ [a] x > 0 -> {} }}", vec!["(x' = x + 1)"; 500].join(" & "));
        assert!(depth(&updates) <= 4, "{}", depth(&updates));
        let unsafes = "unsafe x > 1\n".repeat(1000);
        assert_eq!(depth(&unsafes), 1);
    }

    #[test]
    fn limit_is_exact_for_brackets() {
        let at = format!("{}x{}", "(".repeat(MAX_NESTING), ")".repeat(MAX_NESTING));
        assert_eq!(scan(&at, Dialect::Spec).map(|s| s.nesting), Ok(MAX_NESTING));
        let past = format!("{}x{}", "(".repeat(MAX_NESTING + 1), ")".repeat(MAX_NESTING + 1));
        assert_eq!(scan(&past, Dialect::Spec), Err(ScanError::TooDeep { at: MAX_NESTING, len: 1, brackets: true }));
    }

    #[test]
    fn limit_is_exact_for_chains() {
        let at = format!("x{}", " + x".repeat(MAX_DEPTH));
        assert_eq!(depth(&at), MAX_DEPTH);
        let past = format!("x{}", " + x".repeat(MAX_DEPTH + 1));
        assert!(matches!(scan(&past, Dialect::Spec), Err(ScanError::TooDeep { .. })));
    }

    #[test]
    fn comments_and_strings_are_skipped() {
        assert_eq!(depth("x // (((((\n"), 0);
        assert_eq!(depth("x /* ((((( */"), 0);
        assert_eq!(depth("unit \"((((\""), 0);
        assert_eq!(scan("x /* open", Dialect::Spec).map(|s| s.unterminated_comment), Ok(Some(2)));
    }

    #[test]
    fn prism_ternary_and_updates() {
        let d = |s: &str| scan(s, Dialect::Prism).map(|s| s.depth).unwrap_or(usize::MAX);
        assert_eq!(d("a ? b : c ? d : e"), 2);
        let cmd = format!("[a] s=0 -> 0.5 : {} + 0.5 : (s'=1);", vec!["(s'=1)"; 500].join(" & "));
        assert!(d(&cmd) <= 4, "{}", d(&cmd));
        assert_eq!(d("x : [0..N] init 0;"), 1);
    }

    #[test]
    fn expr_depth_is_iterative() {
        let mut e = Expr::synthetic(ExprKind::Var("x".into()));
        for _ in 0..100_000 {
            e = Expr::synthetic(ExprKind::Unary(crate::ast::UnOp::Neg, Box::new(e)));
        }
        assert_eq!(expr_depth(&e), 100_001);
        // Dropping is recursive: leak the tree instead of overflowing the test thread.
        std::mem::forget(e);
    }
}
