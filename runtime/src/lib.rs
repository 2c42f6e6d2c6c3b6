//! The safespec runtime: loads a compiled artifact and answers safety queries on the robot.
//!
//! Depends on serde (loading) and sha2 (integrity) only — no parser, solver or physics engine.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod artifact;
pub mod query;
pub mod svm;
