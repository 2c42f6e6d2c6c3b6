//! # safespec-lsp
//!
//! The safespec language server: the spec language's own parser and checker (`safespec-lang`,
//! no second parser) behind the Language Server Protocol. It publishes the checker's
//! diagnostics (debounced), answers hover, go to definition, find references, rename,
//! completion, formatting (exactly `safespec fmt`), document symbols and folding ranges, and
//! puts a code lens on each `verify` property that model-checks it through the pipeline.
//!
//! After a syntax error the last analysis that parsed keeps answering hover, definitions and
//! completion while the error is shown. `safespec lsp` runs [`run_stdio`].

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing))]

pub mod analysis;
mod complete;
pub mod diagnostics;
mod hover;
mod keywords;
pub mod lens;
mod navigate;
mod outline;
pub mod server;
pub mod text;

pub use analysis::Analysis;

/// Serve LSP over standard input and output until the client shuts the server down.
pub fn run_stdio() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let (conn, io) = lsp_server::Connection::stdio();
    server::serve(&conn)?;
    drop(conn);
    io.join()?;
    Ok(())
}
