//! # safespec-physics
//!
//! Built-in physics scenes on Rapier (2-D, f64, `enhanced-determinism`), behind the compiler's
//! [`Simulator`](safespec_compiler::sim::Simulator) trait, so ensembles, perturbation sampling
//! and the CLI treat a scene like any other dynamics.
//!
//! * [`step_descent`]: the seed's step-descent robot (why 2-D is enough is explained there);
//! * [`traverse`]: the same robot over a terrain course, one flipper configuration per control
//!   period (adaptive traversability, seed 5.4);
//! * [`scene`]: binding a spec's `simulate` block to a scene, [`simulator_for_scene`];
//! * [`batch`]: parallel batch evaluation (rayon);
//! * [`instances`]: the parameter instances (the compiler's ensemble sampling) and verdict rule;
//! * [`map`]: the ground-truth (state, action) safety map;
//! * [`rl`]: shielded Q-learning over the traverse scene's flipper configurations.
//!
//! The crate is separate from the compiler so that the compiler stays light: only code that
//! runs physics scenes links Rapier.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod batch;
pub mod instances;
pub mod map;
pub mod rl;
pub mod scene;
pub mod step_descent;
pub mod traverse;

pub use scene::{simulator_for_scene, Error, StepDescentSim};
