//! Safe adaptive traversability (seed 3.3.1, 5.4): Q-learning over the five flipper
//! configurations of the [`traverse`](crate::traverse) scene, with a shield built from the
//! spec's ensemble that filters every choice.
//!
//! * [`tiles`]: the Q-function approximator (tile coding over feature pairs) and the RNG;
//! * [`shield`]: the ensemble safety function over (traversal, candidate configuration);
//! * [`spec`]: binding a `simulate traverse` spec (observables, course variables, rewards,
//!   fixed rule, settings, held-out courses);
//! * [`learn`]: the training loop and evaluation runs.
//!
//! The shield is built from the spec's parameter ranges and unsafe events only; it knows
//! nothing of the reward, so the same shield filters learning under any reward weighting
//! (the seed's decoupling of safety from the task).

pub mod learn;
pub mod shield;
pub mod spec;
pub mod tiles;
