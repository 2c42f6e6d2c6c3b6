//! # safespec-compiler
//!
//! Lowers checked models ([`safespec_lang::model::Model`]) to what later stages run: explicit
//! discrete MDPs, compiled expression dynamics, simulator ensembles, learned safety functions,
//! safe policy-search steps, and artifacts.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod analytic;
pub mod artifact;
pub mod ensemble;
pub mod expr;
pub mod learn;
pub mod mdp;
pub mod observe;
pub mod search;
pub mod sim;
