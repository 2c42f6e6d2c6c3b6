//! # safespec
//!
//! A thin facade over the safespec crates plus the pieces the `safespec` binary shares with its
//! integration tests: diagnostic rendering and exit codes. Everything substantive lives in the
//! layer crates: [`lang`] (spec language), [`runtime`] (artifacts and queries), [`compiler`]
//! (IR, ensembles, learning, search) and [`verifier`] (model checking and reports).

pub use safespec_compiler as compiler;
pub use safespec_lang as lang;
pub use safespec_learn as learn;
pub use safespec_pipeline as pipeline;
pub use safespec_runtime as runtime;
pub use safespec_search as search;
pub use safespec_verifier as verifier;

pub mod exit;
pub mod render;
