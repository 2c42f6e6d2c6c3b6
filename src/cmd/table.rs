//! `--invariant` / `--one-step`: which action table a continuous spec ships, shared by
//! `compile` and `run`.

use safespec_pipeline::compile::TableKind;

/// Which action table to ship.
#[derive(Debug, Clone, clap::Args)]
pub struct Table {
    /// Require the *invariant* action table (the default wherever the spec has expression
    /// dynamics): every listed action keeps the state, for every plausible parameter, inside a
    /// proven controlled-invariant set, so a shield that picks only listed actions is safe
    /// forever, not only for the next step. The coarse grid is `--cells` per axis (lowered
    /// until the refined grid fits `--max-cells`), refined once near the set's boundary; each
    /// axis also has its two faces. Exit 1 when the set is empty; exit 2 for a physics scene.
    #[arg(long, conflicts_with = "one_step")]
    pub invariant: bool,
    /// Ship the *one-step* action table instead: every listed action keeps the next state
    /// safe for every plausible parameter, and nothing is proven about the steps after it. (A
    /// physics scene has no interval form, so it gets neither table: it ships a classifier.)
    #[arg(long)]
    pub one_step: bool,
}

impl Table {
    /// The table kind the flags ask for.
    pub fn kind(&self) -> TableKind {
        if self.invariant {
            TableKind::Invariant
        } else if self.one_step {
            TableKind::OneStep
        } else {
            TableKind::Auto
        }
    }
}
