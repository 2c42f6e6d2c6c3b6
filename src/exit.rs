//! Exit codes shared by every subcommand.

/// Everything checked out.
pub const OK: u8 = 0;
/// A safety property is violated (or, for `fmt --check`, a file is not formatted).
pub const VIOLATED: u8 = 1;
/// Invalid input or usage.
pub const INVALID: u8 = 2;
