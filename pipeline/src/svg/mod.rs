//! The SVG pictures the pipeline writes, all drawn with the primitives of [`canvas`]: the
//! learning figure ([`learning`]), `run`'s safe-action picture ([`table`]), the physics safety
//! map ([`safety_map`]) and the traversal figure of `train` ([`traversal`]).

pub mod canvas;
pub mod learning;
pub mod safety_map;
pub mod table;
pub mod traversal;
