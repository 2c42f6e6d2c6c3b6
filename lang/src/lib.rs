//! # safespec-lang
//!
//! The spec language of safespec, in layers: [`parser`] (pest grammar → [`ast`]), [`checker`]
//! (names, types, ranges → [`model::Model`]), [`diagnostics`] (stable codes, spans, help lines),
//! [`fmt`] (canonical formatting that keeps comments), a reference [`eval`]uator and the
//! [`nesting`] limit that keeps hostile input from overflowing the stack of any of them.
//! This crate knows nothing of compilation, simulation or verification.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod ast;
pub mod checker;
pub mod diagnostics;
pub mod eval;
pub mod fmt;
pub mod model;
pub mod nesting;
pub mod parser;
pub mod scenes;
pub mod suggest;
pub mod symbols;

pub use diagnostics::{Code, Diagnostic, Severity};
pub use model::Model;

/// The outcome of checking one source text.
#[derive(Debug, Clone)]
pub struct Checked {
    /// The model, present exactly when there are no errors.
    pub model: Option<Model>,
    /// Every diagnostic (errors and warnings), in source order.
    pub diagnostics: Vec<Diagnostic>,
}

impl Checked {
    /// True when the spec has errors.
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(Diagnostic::is_error)
    }
}

/// Parse and check a spec's source text.
pub fn check_source(src: &str) -> Checked {
    match parser::parse(src) {
        Err(d) => Checked { model: None, diagnostics: vec![d] },
        Ok(spec) => {
            let (model, diagnostics) = checker::check(&spec);
            Checked { model, diagnostics }
        }
    }
}

/// Format a spec's source text canonically (syntax errors are returned, not formatted).
pub fn format_source(src: &str) -> Result<String, Diagnostic> {
    let spec = parser::parse(src)?;
    Ok(fmt::format_spec(&spec, src))
}
