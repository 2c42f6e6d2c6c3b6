//! `safespec keygen --out DIR`: write the Ed25519 key pair that signs artifacts in CI
//! ([`safespec_pipeline::sign::keygen`]).

use super::cautious::{to_json, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use std::path::Path;

/// Arguments of `keygen`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Keep DIR/safespec.key secret (a CI secret, e.g. SAFESPEC_SIGNING_KEY); \
                        give DIR/safespec.pub to the robot (Runtime::from_signed) and to \
                        `safespec verify --trusted-key`.")]
pub struct Args {
    /// Directory for `safespec.key` (secret, mode 0600) and `safespec.pub` (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: String,
    /// Replace an existing key pair (artifacts signed with the old key stop verifying).
    #[arg(long)]
    pub force: bool,
    /// Output format of the summary on stdout.
    #[arg(long, value_parser = super::format::text_json(), default_value = "text")]
    pub format: Format,
}

/// Run `keygen`: exit 0 with a new key pair, 2 when a key exists (without `--force`) or the
/// files cannot be written.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let r = safespec_pipeline::sign::keygen(Path::new(&args.out), args.force)?;
    match args.format {
        Format::Json => io::stdout(&to_json(&r)),
        Format::Text | Format::Junit | Format::Csv => io::stdout(&format!(
            "secret key: {} (mode 0600; keep it secret)\npublic key: {}\nfingerprint: {}\n",
            r.secret_key, r.public_key, r.public_key_hex
        )),
    }
    Ok(exit::OK)
}
