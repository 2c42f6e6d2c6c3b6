//! The SVG pictures the pipeline writes.

pub mod table;
