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

/// Serve until the client shuts the server down: exit 0, or 2 (`safespec::E0610`) when the
/// client breaks the protocol or leaves before `initialize`.
pub fn run(_args: &Args) -> u8 {
    match safespec_lsp::run_stdio() {
        Ok(()) => exit::OK,
        Err(e) => {
            io::stderr(&format!(
                "error[safespec::E0610]: the language server stopped: {e} (the client closed its end or \
                 sent something that is not LSP)\n\
                 help: `safespec lsp` is started by an editor, which speaks LSP (JSON-RPC with \
                 Content-Length headers) on its standard input and output\n"
            ));
            exit::INVALID
        }
    }
}
