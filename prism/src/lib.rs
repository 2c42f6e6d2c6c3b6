//! # safespec-prism
//!
//! Imports PRISM-language DTMCs and MDPs into the safespec spec language: modules with
//! bounded `int` / `bool` variables, guarded commands with probabilistic updates, module
//! renaming (after formulas are expanded, as PRISM does it), synchronous composition on
//! action labels (one [`safespec_lang::ast::Product`] per label: the modules' commands on it,
//! combined while the state space is explored; the printed spec shows every combination),
//! constants (with `--const` overrides), formulas, labels, reward structures,
//! `init … endinit` (a spec `init { … }` predicate: a set of initial states), PRISM's
//! built-ins (`min`, `max`, `floor`, `ceil`, `round`, `pow`, `mod`, `log`, also in the old
//! `func(f, …)` form) and a `system … endsystem` block that composes every module with `||`.
//! The result is a [`safespec_lang::ast::Spec`], so imported models go through the same
//! checker as hand-written specs. A `dtmc` is marked as such ([`ModelType::Dtmc`]); checking
//! it as a DTMC merges each state's choices uniformly (PRISM's rule). Constructs outside this
//! subset (CTMCs, the other process-algebra operators `|||`, `|[…]|`, `{a<-b}`, `/{a}`, clocks,
//! players) are located errors naming the construct.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

mod parse;
pub mod props;
mod translate;

pub use translate::{import, import_with, ExtraNames, Extras, ImportError, Imported, ModelType};

/// An import error at a byte range of the PRISM source.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct PrismError {
    /// What is wrong.
    pub message: String,
    /// Byte offset where it starts.
    pub start: usize,
    /// Byte offset one past its end.
    pub end: usize,
}

impl PrismError {
    pub(crate) fn new(message: impl Into<String>, start: usize, end: usize) -> Self {
        PrismError { message: message.into(), start, end }
    }

    /// 1-based line and column of the start in `src`.
    pub fn line_col(&self, src: &str) -> (usize, usize) {
        let upto = src.get(..self.start.min(src.len())).unwrap_or("");
        let line = upto.matches('\n').count() + 1;
        let col = upto.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }
}
