//! `safespec verify SPEC --artifact A`: the CI gate ([`safespec_pipeline::gate`]) rendered as
//! text, JSON or JUnit XML; exit 0 all hold, 1 a property is violated or undecided, 2 invalid
//! input (including a tampered artifact). With `--trusted-key` the artifact's signature is
//! checked first; with `--sign` a holding artifact is signed ([`safespec_pipeline::sign`]).

use super::cautious::{to_json, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec_pipeline::gate::{self, Settings, Verdict};
use safespec_pipeline::sign::{self, SignOutcome};
use safespec_pipeline::text;
use safespec_pipeline::Spec;

/// What `verify --artifact` takes from the command line (`verify`'s flags of the same names).
pub struct Options {
    /// Labelled held-out CSV.
    pub heldout: Option<String>,
    /// Held-out grid points per axis.
    pub heldout_grid: Option<u32>,
    /// Relative precision of the discrete solver.
    pub epsilon: f64,
    /// Falsification budget (0 = none).
    pub falsify: usize,
    /// The observation file justifying a narrowed plausible box.
    pub observations: Option<String>,
    /// Output format.
    pub format: Format,
    /// Secret key to sign a holding artifact with.
    pub sign: Option<String>,
    /// Public key whose signature the artifact must carry.
    pub trusted_key: Option<String>,
    /// The signature file (default `ARTIFACT.sig`).
    pub signature: Option<String>,
}

/// Run the artifact verification of `spec` against the artifact at `path`.
pub fn run(args: &Options, path: &str, spec: &Spec) -> u8 {
    Failure::exit_code(go(args, path, spec))
}

fn go(args: &Options, path: &str, spec: &Spec) -> Result<u8, Failure> {
    // One read: the bytes whose signature is checked are the bytes gated and signed.
    let bytes = safespec_pipeline::io::read_bytes(path)?;
    let signature = match (&args.sign, &args.trusted_key) {
        (None, None) => None,
        _ => {
            let inputs: Vec<&str> = [
                Some(spec.file.as_str()),
                args.heldout.as_deref(),
                args.observations.as_deref(),
                args.sign.as_deref(),
                args.trusted_key.as_deref(),
            ]
            .into_iter()
            .flatten()
            .collect();
            Some(sign::signature_target(path, args.signature.as_deref(), &inputs)?)
        }
    };
    if let (Some(trusted), Some(sig)) = (&args.trusted_key, &signature) {
        sign::check_signature(sig, path, &bytes, &sign::read_public_key(trusted)?)?;
    }
    // Read the secret key before the gate runs: a bad key is exit 2 without a long check first.
    let key = args.sign.as_deref().map(sign::read_secret_key).transpose()?;
    let text = safespec_pipeline::io::utf8(path, &bytes)?;
    let observations = match &args.observations {
        Some(file) => Some(gate::Observations { file: file.clone(), bytes: safespec_pipeline::io::read_bytes(file)? }),
        None => None,
    };
    let settings = Settings {
        heldout: args.heldout.clone(),
        heldout_grid: args.heldout_grid,
        epsilon: args.epsilon,
        falsify: args.falsify,
        observations,
        bound: None,
    };
    let report = gate::gate(spec, path, text, &settings)?;
    match args.format {
        Format::Json => io::stdout(&to_json(&report)),
        Format::Junit => io::stdout(&text::junit(&report)),
        Format::Text | Format::Csv => io::stdout(&text::gate(spec, &report)),
    }
    let holds = report.verdict == Verdict::Holds;
    if let (Some(key), Some(sig)) = (&key, &signature) {
        match sign::sign_if_holds(holds, key, sig, &bytes)? {
            SignOutcome::Signed { path: p } => io::stderr(&format!("signed: {p} (public key {})\n", key.public_key().hex())),
            SignOutcome::Refused { path: p, removed_stale } => io::stderr(&format!(
                "not signed: the verdict is {}, not holds{}\n",
                report.verdict.as_str(),
                if removed_stale { format!(" (removed the stale signature {p})") } else { String::new() }
            )),
        }
    }
    Ok(if holds { exit::OK } else { exit::VIOLATED })
}
