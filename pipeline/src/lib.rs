//! # safespec-pipeline
//!
//! The safespec pipeline as a library: load a spec ([`Spec`]), pick its simulator
//! ([`simulator::simulator_for`]), [`run`] the main job, [`compile`] the artifact, [`gate`] it
//! as CI does, [`sign`] the artifacts that pass it, and analyse discrete specs ([`discrete`]:
//! properties, safety classes, the recommended shield). Every call returns a typed report
//! (`Serialize`) or an [`Error`]; the `safespec` command line, the Python package and the
//! language server are thin shells over it.
//!
//! ```
//! use safespec_pipeline::{run, Spec};
//!
//! let src = "spec egg
//! delta 0.05
//! state s: {on_table, moved, broken} init on_table
//! action push_gently, push_hard
//! transitions {
//!   [push_gently] s == on_table -> 0.99: (s' = moved) + 0.01: (s' = broken)
//!   [push_hard] s == on_table -> (s' = broken)
//!   [] s != on_table -> true
//! }
//! unsafe egg_broken: s == broken
//! ";
//! let spec = Spec::from_source("egg.safe", src.to_string())?;
//! let out = run::run(&spec, &run::RunOptions::default(), &mut |_| {})?;
//! assert!(out.all_ok());
//! assert!(out.artifact.is_some());
//! let report = safespec_pipeline::discrete::classes(&spec, None)?;
//! assert_eq!(report.recommended_shield.as_deref(), Some("value_preserving"));
//! assert_eq!(report.summary.get("unsafe"), Some(&1));
//! # Ok::<(), safespec_pipeline::Error>(())
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod cautious;
pub mod checks;
pub mod classifier;
pub mod compile;
pub mod constrained;
pub mod discrete;
pub mod ensemble;
pub mod error;
pub mod gate;
pub mod import;
pub mod invariance;
pub mod io;
pub mod learn;
pub mod limits;
pub mod map;
pub mod names;
pub mod param_regions;
pub mod props;
pub mod regions;
pub mod robust;
pub mod run;
pub mod search;
pub mod shield;
pub mod sign;
pub mod simulator;
pub mod spec;
pub mod svg;
pub mod text;
pub mod train;

pub use error::{Error, Result};
pub use spec::Spec;
