//! `safespec import MODEL.prism [--const N=3,…]`: translate a PRISM model into a spec.

use super::io;
use safespec::exit;
use safespec::lang;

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
}

/// Split `NAME=VALUE` overrides.
pub fn parse_consts(raw: &[String]) -> Result<Vec<(String, String)>, String> {
    raw.iter()
        .filter(|s| !s.trim().is_empty())
        .map(|s| match s.split_once('=') {
            Some((k, v)) if !k.trim().is_empty() && !v.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
            _ => Err(format!("--const expects NAME=VALUE, got `{s}`")),
        })
        .collect()
}

/// Read, import and check a PRISM model; returns the spec text, the import result and the
/// checked model (so callers need not check the text again), or an already-printed error.
pub fn import_file(
    file: &str,
    raw_consts: &[String],
    unsafe_label: Option<&str>,
    goal_label: Option<&str>,
) -> Result<(String, safespec_prism::Imported, lang::model::Model), u8> {
    let consts = parse_consts(raw_consts).map_err(|m| {
        io::stderr(&format!("error: {m}\n"));
        exit::INVALID
    })?;
    let src = io::read_text(file).map_err(|m| {
        io::stderr(&format!("error: {m}\n"));
        exit::INVALID
    })?;
    let imported = safespec_prism::import(&src, &consts, unsafe_label, goal_label).map_err(|e| {
        let (line, col) = e.line_col(&src);
        io::stderr(&format!("{file}:{line}:{col}: error: {}\n", e.message));
        exit::INVALID
    })?;
    for w in &imported.warnings {
        io::stderr(&format!("{file}: warning: {w}\n"));
    }
    let text = lang::fmt::format_spec(&imported.spec, "");
    // Check the imported syntax tree directly: re-parsing the text costs more than the rest of
    // the import on models with large synchronised products (firewire: 5024 commands). Only
    // when it fails is the text checked, for diagnostics located in it.
    let (model, diagnostics) = lang::checker::check(&imported.spec);
    if let Some(model) = model.filter(|_| !diagnostics.iter().any(lang::Diagnostic::is_error)) {
        return Ok((text, imported, model));
    }
    let checked = lang::check_source(&text);
    match checked.model {
        Some(model) if !checked.has_errors() => Ok((text, imported, model)),
        _ => {
            io::stderr(&format!("{file}: error: the imported spec does not check (unsupported construct?):\n"));
            io::stderr(&safespec::render::render(&checked.diagnostics, "<imported>", &text, safespec::render::ErrorFormat::Human, false));
            Err(exit::INVALID)
        }
    }
}

/// Run `import`.
pub fn run(args: &Args) -> u8 {
    let (text, _, _) = match import_file(&args.file, &args.consts, args.unsafe_label.as_deref(), args.goal_label.as_deref()) {
        Ok(x) => x,
        Err(code) => return code,
    };
    // The printed text itself must check, not only the tree it was formatted from.
    let checked = lang::check_source(&text);
    if checked.has_errors() {
        io::stderr(&format!("{}: error: the imported spec text does not check:\n", args.file));
        io::stderr(&safespec::render::render(&checked.diagnostics, "<imported>", &text, safespec::render::ErrorFormat::Human, false));
        return exit::INVALID;
    }
    match &args.output {
        Some(path) => match io::write_atomic(path, text.as_bytes()) {
            Ok(()) => exit::OK,
            Err(m) => {
                io::stderr(&format!("error: {m}\n"));
                exit::INVALID
            }
        },
        None => {
            io::stdout(&text);
            exit::OK
        }
    }
}
