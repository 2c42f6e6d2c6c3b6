//! `safespec import MODEL.prism [--const N=3,…]`: translate a PRISM model into a spec.

use super::cautious::Failure;
use super::io;
use safespec::exit;
use safespec::lang::model::Model;
use safespec_pipeline::import::{self, Translation};
use safespec_pipeline::Spec;

/// Arguments of `import`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The PRISM model file (DTMC or MDP).
    pub file: String,
    /// Constant values, e.g. `--const N=3,K=2` (may be repeated).
    #[arg(long = "const", value_name = "NAME=VALUE", value_delimiter = ',')]
    pub consts: Vec<String>,
    /// The PRISM label that becomes the spec's `unsafe` predicate.
    #[arg(long = "unsafe", value_name = "LABEL")]
    pub unsafe_label: Option<String>,
    /// The PRISM label that becomes the spec's `goal` predicate.
    #[arg(long = "goal", value_name = "LABEL")]
    pub goal_label: Option<String>,
    /// Write the spec here (atomically) instead of to standard output.
    #[arg(short, long)]
    pub output: Option<std::path::PathBuf>,
    /// Limits of explicit-state building (a `dtmc` is built to find overlapping guards).
    #[command(flatten)]
    pub limits: super::limits::Limits,
}

/// Run `import`.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

/// Translate and check `file`, printing the translation's warnings on stderr.
pub fn translate(
    file: &str,
    consts: &[String],
    unsafe_label: Option<&str>,
    goal_label: Option<&str>,
) -> Result<(Translation, Model), Failure> {
    let t = import::translate(file, consts, unsafe_label, goal_label)?;
    for w in t.warnings() {
        io::stderr(&format!("{file}: warning: {w}\n"));
    }
    let model = t.check()?;
    Ok((t, model))
}

fn go(args: &Args) -> Result<u8, Failure> {
    args.limits.apply()?;
    if let Some(path) = &args.output {
        safespec_pipeline::io::refuse_overwrite(&[("--output", path.as_path())], &[("the PRISM model", args.file.as_str())])?;
    }
    let (t, model) = translate(&args.file, &args.consts, args.unsafe_label.as_deref(), args.goal_label.as_deref())?;
    t.printable()?;
    t.check_text()?;
    if t.is_dtmc() {
        // The spec language has no DTMCs: where guards overlap, the spec's choices are
        // nondeterministic, while PRISM picks each enabled command with equal probability.
        let file = &args.file;
        let spec = Spec { file: file.clone(), source: t.text().to_string(), model, warnings: Vec::new() };
        match t.build(&spec) {
            Ok((_, Some(w))) => io::stderr(&format!(
                "{file}: warning: {w}; in the imported spec (an MDP) these are nondeterministic choices (`verify --prism` checks the DTMC)\n"
            )),
            Ok((_, None)) => {}
            Err(e) => io::stderr(&format!(
                "{file}: warning: a dtmc whose overlapping guards could not be checked ({e}); where guards overlap, the imported spec's choices are nondeterministic\n"
            )),
        }
    }
    match &args.output {
        Some(path) => safespec_pipeline::io::write_atomic(path, t.text().as_bytes())?,
        None => io::stdout(t.text()),
    }
    Ok(exit::OK)
}
