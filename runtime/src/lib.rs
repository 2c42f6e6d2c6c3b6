//! The safespec runtime: loads a compiled artifact and answers safety queries on the robot.
//!
//! Depends on serde (loading), sha2 (integrity) and ed25519-dalek (verifying signatures, no
//! key generation) only — no parser, solver or physics engine.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod artifact;
mod fast;
pub mod grid;
pub mod query;
pub mod signed;
pub mod svm;
