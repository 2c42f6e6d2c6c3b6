//! Code lenses on `verify` properties: `▶ verify` runs the spec's properties through the
//! pipeline (the same model check as `safespec verify`), and each lens then shows its
//! property's verdict — holds, violated or unknown — with the value or its proven bounds.

use crate::analysis::Analysis;
use lsp_types::{CodeLens, Command};
use safespec_lang::ast::Span;
use safespec_lang::model::ModelKind;
use serde::Serialize;

/// The command a lens runs; its one argument is the document's URI.
pub const VERIFY_COMMAND: &str = "safespec.verify";

/// One property's outcome, as the lens shows it and `workspace/executeCommand` returns it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Outcome {
    /// The property's name (`property_N` when not written).
    pub name: String,
    /// Whether it is judged on the deployed system (`verify under shield`).
    pub deployed: bool,
    /// `holds`, `violated` or `unknown` (never `holds` unless the check proved it).
    pub verdict: &'static str,
    /// The quantity's value, unless unknown.
    pub value: Option<f64>,
    /// Its proven lower bound, when computed.
    pub lower: Option<f64>,
    /// Its proven upper bound, when computed.
    pub upper: Option<f64>,
    /// The property as a formula.
    pub formula: String,
    /// Why it could not be decided, if so.
    pub note: Option<String>,
}

impl Outcome {
    /// The lens title: the verdict and the value (or bounds).
    pub fn title(&self) -> String {
        let mark = match self.verdict {
            "holds" => "✓",
            "violated" => "✗",
            _ => "?",
        };
        let value = match (self.value, self.lower, self.upper) {
            (Some(v), _, _) => format!(": value {v}"),
            (None, Some(l), Some(u)) => format!(": value in [{l}, {u}]"),
            _ => String::new(),
        };
        let note = self.note.as_ref().map(|n| format!(" ({n})")).unwrap_or_default();
        format!("{mark} {} {}{value}{note} · re-run", self.verdict, self.formula)
    }
}

#[cfg(feature = "verify")]
fn verdict(holds: Option<bool>) -> &'static str {
    match holds {
        Some(true) => "holds",
        Some(false) => "violated",
        None => "unknown",
    }
}

/// Model-check the spec `text` (named `file` in messages): one outcome per property of
/// `verify { … }` and `verify under shield { … }`.
#[cfg(feature = "verify")]
pub fn run_verify(file: &str, text: &str) -> Result<Vec<Outcome>, String> {
    use safespec_pipeline::discrete;
    use safespec_verifier::solve::SolveOptions;
    let spec = safespec_pipeline::Spec::from_source(file, text.to_string()).map_err(|e| e.to_string())?;
    if !spec.is_discrete() {
        return Err("verify model-checks discrete specs; check a continuous spec with `safespec run`".into());
    }
    let report = discrete::verify(&spec, None, &SolveOptions::default()).map_err(|e| e.to_string())?;
    let outcome = |r: &safespec_verifier::check::PropertyResult, deployed: bool| Outcome {
        name: r.name.clone(),
        deployed,
        verdict: verdict(r.holds),
        value: r.quantity.as_ref().and_then(|q| q.value),
        lower: r.quantity.as_ref().map(|q| q.lower),
        upper: r.quantity.as_ref().map(|q| q.upper),
        formula: r.formula.clone(),
        note: r.note.clone(),
    };
    let mut out: Vec<Outcome> = report.properties.iter().map(|r| outcome(r, false)).collect();
    if let Some(d) = &report.deployed {
        out.extend(d.properties.iter().map(|r| outcome(r, true)));
    }
    Ok(out)
}

/// Without the `verify` feature there is no model checker to run.
#[cfg(not(feature = "verify"))]
pub fn run_verify(_file: &str, _text: &str) -> Result<Vec<Outcome>, String> {
    Err("this build of the language server has no model checker (feature `verify`)".into())
}

/// One lens per property of a valid discrete spec: its outcome when `results` has one, else
/// `▶ verify`.
pub fn lenses(a: &Analysis, uri: &str, results: Option<&[Outcome]>) -> Vec<CodeLens> {
    let Some(model) = &a.model else { return Vec::new() };
    if model.kind != ModelKind::Discrete {
        return Vec::new();
    }
    let command = |title: String| Command {
        title,
        command: VERIFY_COMMAND.to_string(),
        arguments: Some(vec![serde_json::Value::String(uri.to_string())]),
    };
    let open = model.properties.iter().map(|p| (p, false));
    let deployed = model.deployed_properties.iter().map(|p| (p, true));
    open.chain(deployed)
        .filter(|(p, _)| p.span.end > p.span.start)
        .map(|(p, is_deployed)| {
            let found = results.and_then(|rs| rs.iter().find(|r| r.name == p.name && r.deployed == is_deployed));
            let title = match found {
                Some(r) => r.title(),
                None => format!("▶ verify {}", p.name),
            };
            let head = Span::new(p.span.start, p.span.start);
            CodeLens { range: a.index.range(&a.text, head), command: Some(command(title)), data: None }
        })
        .collect()
}
