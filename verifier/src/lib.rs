//! # safespec-verifier
//!
//! Exact verification of explicit discrete MDPs ([`safespec_compiler::mdp::Mdp`]): graph
//! pre-computations ([`graph`]), strongly connected and end components ([`scc`]), sound
//! numerical solution with interval iteration and exact fallbacks ([`solve`], [`linear`]), the seed's
//! safety classes and shields with a global guarantee ([`classes`]), policy checks with
//! counterexamples ([`policy`]) and property reports ([`check`]). It reads only
//! the MDP IR (never the AST); artifact checks live in the pipeline.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod check;
pub mod classes;
pub mod exact;
pub mod exact_sign;
pub mod graph;
pub mod invariant;
pub mod linear;
pub mod policy;
pub mod robust;
pub mod rounding;
pub mod scc;
pub mod solve;
pub mod sweep;
