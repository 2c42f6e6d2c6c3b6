//! One module per subcommand; each is a thin shell over library calls.

pub mod check;
pub mod fmt;
pub mod io;
