//! Syntax errors in the user's words: what may come next (keywords, setting names, operators),
//! a did-you-mean for a misspelt word, the opener of an unclosed bracket, a missing separator or
//! a stray token. Never a grammar rule name.

use super::Rule;
use crate::ast::Span;
use crate::diagnostics::{Code, Diagnostic};
use crate::suggest::did_you_mean;
use pest::error::{Error, InputLocation};

/// Tokens that can start an expression; dropped from the list when "an expression" is expected.
const EXPR_START: [&str; 8] = ["-", "!", "(", "if", "true", "false", "unsafe", "goal"];

/// Binary operators; collapsed into "an operator" when several are expected.
const OPERATORS: [&str; 14] = ["=>", "|", "&", "==", "!=", "<=", ">=", "<", ">", "+", "-", "*", "/", "^"];

/// Declaration keywords that start a top-level item (the contextual `safe` and `critical`
/// last, so that a misspelt word equally close to an older keyword suggests that one).
const DECLS: [&str; 24] = [
    "const",
    "formula",
    "state",
    "action",
    "param",
    "delta",
    "transitions",
    "dynamics",
    "simulate",
    "reward",
    "unsafe",
    "goal",
    "label",
    "ensemble",
    "classifier",
    "search",
    "policy",
    "objective",
    "start",
    "init",
    "verify",
    "shield",
    "safe",
    "critical",
];

/// Reserved words (the grammar's `keyword` rule): never names.
pub const KEYWORDS: [&str; 38] = [
    "spec",
    "const",
    "formula",
    "state",
    "action",
    "param",
    "delta",
    "transitions",
    "dynamics",
    "simulate",
    "reward",
    "unsafe",
    "goal",
    "label",
    "ensemble",
    "classifier",
    "search",
    "policy",
    "objective",
    "start",
    "verify",
    "init",
    "true",
    "false",
    "in",
    "real",
    "int",
    "bool",
    "if",
    "then",
    "else",
    "unit",
    "theta",
    "noise",
    "tabular",
    "minimize",
    "maximize",
    "return",
];

/// Setting names and values outside the reserved keywords, for suggestions.
const SETTING_WORDS: [&str; 18] = [
    "verdict",
    "all",
    "sound",
    "fraction",
    "perturb",
    "radius",
    "observation_noise",
    "seed",
    "corners",
    "grid",
    "latin",
    "sobol",
    "horizon",
    "discount",
    "heldout",
    "fn",
    "safe",
    "Pmax",
];

/// The candidate that `word` is the beginning of, or that is the beginning of `word`
/// (`integer` → `int`, `observation` → `observation_noise`).
fn prefix_of<'a>(word: &str, candidates: &[&'a str]) -> Option<&'a str> {
    if word.chars().count() < 3 {
        return None;
    }
    candidates.iter().copied().find(|c| c.len() >= 3 && c != &word && (word.starts_with(c) || c.starts_with(word)))
}

/// A rule the user may meet as a whole, described in words.
fn describe(rule: Rule) -> Option<&'static str> {
    Some(match rule {
        Rule::ident => "a name",
        Rule::number => "a number",
        Rule::expr => "an expression",
        Rule::primed => "a primed variable like `x'`",
        Rule::string => "a quoted string like \"m\"",
        Rule::EOI => "end of file",
        _ => return None,
    })
}

/// What the parser would have accepted at the place it gave up.
struct Expected {
    /// Literal words and symbols, in the order first seen (deduplicated).
    tokens: Vec<String>,
    /// Descriptions of whole things ("a name", "an expression").
    things: Vec<&'static str>,
}

impl Expected {
    fn from_error(e: &Error<Rule>) -> Expected {
        let mut tokens: Vec<String> = Vec::new();
        let mut things: Vec<&'static str> = Vec::new();
        if let Some(attempts) = e.parse_attempts() {
            for t in attempts.expected_tokens() {
                // pest does not export the token type; its display is the literal (character
                // ranges show as `a..z`, built-ins as BUILTIN_RULE: both are skipped).
                let token = t.to_string();
                let range = token.chars().count() == 4 && token.contains("..");
                // `e`/`E` of a number's exponent, quotes and comment openers are not what a
                // user is looking for.
                if range
                    || token == "BUILTIN_RULE"
                    || token.trim().is_empty()
                    || matches!(token.as_str(), "e" | "E" | "\"" | "//" | "/*" | "." | "_" | "\u{FEFF}")
                {
                    continue;
                }
                if !tokens.contains(&token) {
                    tokens.push(token);
                }
            }
            for stack in attempts.call_stacks() {
                for rule in stack.deepest.get_rule().into_iter().chain(stack.parent.as_ref()) {
                    if let Some(d) = describe(*rule) {
                        if !things.contains(&d) {
                            things.push(d);
                        }
                    }
                }
            }
        }
        if things.contains(&"an expression") {
            tokens.retain(|t| !EXPR_START.contains(&t.as_str()));
            things.retain(|t| *t != "a name" && *t != "a number" && *t != "a primed variable like `x'`");
        }
        // `x'` inside an expression is a primed variable, already covered.
        tokens.sort_by_key(|t| (!t.chars().next().is_some_and(char::is_alphabetic), t.clone()));
        Expected { tokens, things }
    }

    fn is_empty(&self) -> bool {
        self.tokens.is_empty() && self.things.is_empty()
    }

    fn has(&self, token: &str) -> bool {
        self.tokens.iter().any(|t| t == token)
    }

    /// Words (keywords, setting names, values) that a misspelt word may have meant.
    fn words(&self) -> impl Iterator<Item = &str> {
        self.tokens.iter().map(String::as_str).filter(|t| t.chars().next().is_some_and(char::is_alphabetic))
    }

    /// "`all`, `sound` or `fraction`", collapsing long lists of declarations and operators.
    fn render(&self) -> String {
        let mut parts: Vec<String> = Vec::new();
        let decls = self.tokens.iter().filter(|t| DECLS.contains(&t.as_str())).count();
        let ops = self.tokens.iter().filter(|t| OPERATORS.contains(&t.as_str())).count();
        let collapse_decls = decls >= 6;
        let collapse_ops = ops >= 5;
        if collapse_decls {
            parts.push("a declaration (`state`, `action`, `const`, `transitions`, `dynamics`, `unsafe`, `verify`, …)".into());
        }
        for t in &self.tokens {
            let s = t.as_str();
            if (collapse_decls && DECLS.contains(&s)) || (collapse_ops && OPERATORS.contains(&s)) {
                continue;
            }
            parts.push(format!("`{s}`"));
        }
        if collapse_ops {
            if self.has("+") {
                parts.push("an operator (`+`, `-`, `*`, `/`, `==`, `<`, `&`, `|`, …)".into());
            } else {
                parts.push("a comparison (`<=`, `<`, `>=`, `>`, `==`)".into());
            }
        }
        for t in &self.things {
            parts.push((*t).to_string());
        }
        match parts.split_last() {
            None => "something else".into(),
            Some((last, [])) => last.clone(),
            Some((last, init)) => format!("{} or {}", init.join(", "), last),
        }
    }
}

/// The word or symbol at `at`: an identifier-like run, or one character.
fn token_at(src: &str, at: usize) -> &str {
    let rest = src.get(at..).unwrap_or("");
    let word = rest.char_indices().find(|(_, c)| !(c.is_alphanumeric() || *c == '_')).map(|(i, _)| i).unwrap_or(rest.len());
    let len = if word > 0 {
        word
    } else {
        // Two-character operators stay whole.
        let two = rest.get(..2).unwrap_or("");
        if ["->", "==", "!=", "<=", ">=", "=>"].contains(&two) {
            2
        } else {
            rest.chars().next().map(char::len_utf8).unwrap_or(0)
        }
    };
    rest.get(..len).unwrap_or("")
}

/// Brackets still open at `at`, innermost last (comments and strings skipped).
fn open_brackets(src: &str, at: usize) -> Vec<(usize, char)> {
    let mut stack: Vec<(usize, char)> = Vec::new();
    let bytes = src.as_bytes();
    let mut i = 0;
    let end = at.min(src.len());
    while i < end {
        let b = bytes.get(i).copied().unwrap_or(0);
        let next = bytes.get(i + 1).copied().unwrap_or(0);
        match b {
            b'/' if next == b'/' => {
                while i < end && bytes.get(i).copied() != Some(b'\n') {
                    i += 1;
                }
            }
            b'/' if next == b'*' => {
                i += 2;
                while i < end && !(bytes.get(i).copied() == Some(b'*') && bytes.get(i + 1).copied() == Some(b'/')) {
                    i += 1;
                }
                i += 1;
            }
            b'"' => {
                i += 1;
                while i < end && !matches!(bytes.get(i).copied(), Some(b'"') | Some(b'\n')) {
                    i += 1;
                }
            }
            b'{' | b'(' | b'[' => stack.push((i, char::from(b))),
            b'}' | b')' | b']' => {
                stack.pop();
            }
            _ => {}
        }
        i += 1;
    }
    stack
}

fn closer(open: char) -> &'static str {
    match open {
        '{' => "}",
        '(' => ")",
        _ => "]",
    }
}

/// The `E0001` diagnostic for a pest error.
pub(super) fn syntax_error(src: &str, e: &Error<Rule>) -> Diagnostic {
    let at = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((a, _)) => a,
    };
    let mut at = e.parse_attempts().map(|a| a.max_position).filter(|p| *p >= at).unwrap_or(at).min(src.len());
    let mut expected = Expected::from_error(e);
    let is_ident_char = |c: char| c.is_alphanumeric() || c == '_';
    // Right after a word, pest also tried to continue that word (or to check that a keyword
    // ends there): those attempts are not what the user needs to hear about.
    let after_word = src.get(..at).and_then(|b| b.chars().next_back()).is_some_and(is_ident_char);
    let mut backed_up = false;
    if after_word {
        let without: Vec<&'static str> = expected.things.iter().copied().filter(|t| *t != "a name").collect();
        if expected.tokens.is_empty() && without.is_empty() {
            // Nothing else fits: the word itself is the problem (`state init: bool`, `integer`).
            let before = src.get(..at).unwrap_or("");
            at = before.char_indices().rev().take_while(|(_, c)| is_ident_char(*c)).last().map(|(i, _)| i).unwrap_or(at);
            backed_up = true;
        } else {
            expected.things = without;
        }
    }
    // Point at the next token, not at the whitespace before it.
    let rest = src.get(at..).unwrap_or("");
    at += rest.len() - rest.trim_start().len();
    let found = token_at(src, at);
    let span = Span::new(at, at + found.len());
    let found_desc = if found.is_empty() { "the end of the file".to_string() } else { format!("`{found}`") };
    let prev_word =
        src.get(..at).unwrap_or("").trim_end().trim_end_matches('\'').rsplit(|c: char| !is_ident_char(c)).next().unwrap_or("").to_string();
    if expected.is_empty() {
        let mut words: Vec<&str> = KEYWORDS.to_vec();
        words.extend(SETTING_WORDS);
        let help = match did_you_mean(found, words.iter().copied()).or_else(|| prefix_of(found, &words)) {
            Some(s) => format!("did you mean `{s}`?"),
            None if backed_up && KEYWORDS.contains(&found) => {
                format!("`{found}` is a keyword and cannot be used as a name: choose another name")
            }
            None => "see the language tour in README.md for the syntax of each declaration".to_string(),
        };
        return Diagnostic::new(Code::Syntax, span, format!("syntax error: unexpected {found_desc}"), "not expected here", help);
    }
    let exp = expected.render();
    let plain = |help: String| {
        Diagnostic::new(Code::Syntax, span, format!("syntax error: expected {exp}, found {found_desc}"), format!("expected {exp}"), help)
    };

    // A bracket left open: report it at the opener when the parser wanted its closer, or the
    // file ended, or a new declaration started inside it.
    let open = open_brackets(src, at);
    if let Some(&(pos, ch)) = open.last() {
        let close = closer(ch);
        let starts_decl = DECLS.contains(&found) && !expected.has(found);
        // A closer of another kind where this one's closer fits: `(x' = x + 1 }`.
        let wrong_closer = matches!(found, "}" | ")" | "]") && found != close && expected.has(close);
        if found.is_empty() || starts_decl || wrong_closer {
            let opener = Span::new(pos, pos + 1);
            return Diagnostic::new(
                Code::Syntax,
                opener,
                format!("syntax error: this `{ch}` is never closed"),
                format!("unclosed `{ch}`"),
                format!("add `{close}` to close it before {found_desc}"),
            )
            .with_related(span, format!("gave up here: expected {exp}"));
        }
    }

    if found == "unit" && !expected.has("unit") {
        return Diagnostic::new(
            Code::Syntax,
            span,
            "syntax error: a unit cannot go here",
            format!("expected {exp}"),
            "a unit note goes last on a `state`, `action` or `param` declaration, after its range \
             (`state x: real in [0, 1] unit \"m\"`); constants carry no unit: note it in a comment",
        );
    }

    // A misspelt word: the closest expected keyword, setting name or value.
    if found.chars().next().is_some_and(char::is_alphabetic) {
        let mut candidates: Vec<&str> = expected.words().collect();
        if candidates.iter().any(|c| DECLS.contains(c)) {
            // Declarations first, in their order: ties go to the earlier one.
            candidates = DECLS.iter().copied().chain(candidates).collect();
        }
        if let Some(s) = did_you_mean(found, candidates.iter().copied()) {
            return Diagnostic::new(
                Code::Syntax,
                span,
                format!("syntax error: unknown word `{found}` here"),
                format!("expected {exp}"),
                format!("did you mean `{s}`?"),
            );
        }
    }

    let one = |message: String, help: String| Diagnostic::new(Code::Syntax, span, message, format!("expected {exp}"), help);
    if expected.tokens == ["spec"] {
        return one(
            format!("syntax error: expected `spec`, found {found_desc}"),
            "every spec starts with a header: add a first line such as `spec my_model`".into(),
        );
    }
    if found.starts_with('"') {
        return one("syntax error: this string is never closed".into(), "close the string with `\"` on the same line".into());
    }
    if (found == "&" && src.get(..at).is_some_and(|b| b.ends_with('&')))
        || (found == "|" && src.get(..at).is_some_and(|b| b.ends_with('|')))
    {
        return one(format!("syntax error: `{found}{found}` is not an operator"), format!("write a single `{found}`"));
    }
    if expected.has("'") {
        return one(
            format!("syntax error: expected `'` after `{prev_word}`, found {found_desc}"),
            format!("next-state values are primed: write `{prev_word}'`"),
        );
    }
    if found == "=" {
        let before = src.get(..at).unwrap_or("").trim_end();
        if before.ends_with('\'') && !expected.has("=") {
            return one(
                "syntax error: an update needs parentheses".into(),
                format!("write each update in parentheses: `({prev_word}' = …)`"),
            );
        }
        let inside_paren = open
            .last()
            .is_some_and(|(pos, ch)| *ch == '(' && src.get(pos + 1..at).is_some_and(|t| t.trim() == prev_word && !prev_word.is_empty()));
        if inside_paren {
            return one(
                format!("syntax error: expected `'` after `{prev_word}`"),
                format!("an update sets the next-state value: write `({prev_word}' = …)`"),
            );
        }
    }
    if found.starts_with('=') && !found.starts_with("==") && !expected.has("=") {
        return plain("comparisons use `==`; a single `=` is only for assignments and settings".into());
    }
    if found.starts_with('\'') {
        return plain("primes follow a state variable directly, as in `x'`".into());
    }
    if expected.has("->") && found == "(" {
        return one("syntax error: missing `->` before the updates".into(), "write `guard -> (x' = e)`: insert `->` before `(`".into());
    }
    if expected.has("[") && expected.has("}") && found.chars().next().is_some_and(char::is_alphabetic) {
        return one(
            format!("syntax error: expected a command, found {found_desc}"),
            format!("a command starts with its action in brackets: `[{found}] guard -> (x' = e)`"),
        );
    }
    if expected.has(":") && matches!(prev_word.as_str(), "bound" | "kind") {
        // `bound 0.1` in a shield block.
        return one(
            format!("syntax error: expected `:` after `{prev_word}`"),
            format!("shield entries are written `{prev_word}: …`, e.g. `bound: 0.05` or `kind: most_permissive`"),
        );
    }
    if expected.has(":") && found == "1" || expected.has(":") && found.chars().next().is_some_and(|c| c.is_ascii_digit()) {
        // `sed 1` in an ensemble: a misspelt setting read as a parameter name.
        if let Some(s) = did_you_mean(&prev_word, SETTING_WORDS).or_else(|| prefix_of(&prev_word, &SETTING_WORDS)) {
            return one(format!("syntax error: unknown setting `{prev_word}`"), format!("did you mean `{s}`?"));
        }
    }
    if expected.has(":") && !prev_word.is_empty() {
        if let Some(s) = prefix_of(&prev_word, &SETTING_WORDS) {
            return one(format!("syntax error: unknown setting `{prev_word}`"), format!("did you mean `{s}`?"));
        }
    }
    // A missing separator or operator: a single symbol fits (besides closers).
    let symbols: Vec<&str> = expected
        .tokens
        .iter()
        .map(String::as_str)
        .filter(|t| !matches!(*t, ";" | "}" | ")" | "]") && !t.chars().any(char::is_alphanumeric))
        .collect();
    if let [sep] = symbols.as_slice() {
        if expected.things.is_empty() && !found.is_empty() {
            return one(format!("syntax error: missing `{sep}` before {found_desc}"), format!("insert `{sep}` before {found_desc}"));
        }
    }
    if let [sep, ..] = symbols.as_slice() {
        if matches!(*sep, "," | "->" | ":" | "=" | ">=") && found.chars().next().is_some_and(char::is_alphanumeric) {
            return one(format!("syntax error: missing `{sep}` before {found_desc}"), format!("insert `{sep}` before {found_desc}"));
        }
    }
    if expected.has("<=") && !expected.has("+") && !found.is_empty() {
        return one(
            format!("syntax error: expected a comparison, found {found_desc}"),
            "a property ends with a comparison and a bound, e.g. `Pmax(F unsafe) <= 0.1`".into(),
        );
    }
    if found.is_empty() {
        return plain("the file ended early: finish the declaration".into());
    }
    // A stray symbol the parser cannot use here.
    if !found.chars().next().is_some_and(char::is_alphanumeric) {
        return one(format!("syntax error: unexpected `{found}`"), format!("remove `{found}` or write {exp} here"));
    }
    let help = if expected.things.contains(&"a name") && found.chars().next().is_some_and(|c| c.is_ascii_digit()) {
        "a name starts with a letter or `_`".to_string()
    } else if expected.things.contains(&"a name") && KEYWORDS.contains(&found) {
        format!("`{found}` is a keyword and cannot be used as a name: choose another name")
    } else {
        format!("write {exp} here")
    };
    plain(help)
}
