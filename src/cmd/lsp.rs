//! `safespec lsp`: the language server over standard input and output (for editors).

use super::io;
use safespec::exit;

/// Arguments of `lsp`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Accepted for clients that pass it (VS Code's language client does); stdio is the only
    /// transport.
    #[arg(long)]
    pub stdio: bool,
}

/// Serve until the client shuts the server down: exit 0, or 2 on a protocol error.
pub fn run(_args: &Args) -> u8 {
    match safespec_lsp::run_stdio() {
        Ok(()) => exit::OK,
        Err(e) => {
            io::stderr(&format!("error: language server: {e}\n"));
            exit::INVALID
        }
    }
}
