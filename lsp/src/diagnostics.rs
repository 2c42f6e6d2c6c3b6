//! The checker's diagnostics as LSP diagnostics: code, severity, range, related locations and
//! the help line.

use crate::analysis::Analysis;
use lsp_types::{DiagnosticRelatedInformation, DiagnosticSeverity, Location, NumberOrString, Uri};
use safespec_lang::Severity;

/// Every diagnostic of `a`, for the document `uri`.
pub fn to_lsp(a: &Analysis, uri: &Uri) -> Vec<lsp_types::Diagnostic> {
    a.diagnostics
        .iter()
        .map(|d| {
            let related = d
                .related
                .iter()
                .map(|r| DiagnosticRelatedInformation {
                    location: Location { uri: uri.clone(), range: a.index.range(&a.text, r.span) },
                    message: r.label.clone(),
                })
                .collect::<Vec<_>>();
            let mut message = d.message.clone();
            if !d.label.is_empty() {
                message.push_str(&format!(" ({})", d.label));
            }
            if !d.help.is_empty() {
                message.push_str(&format!("\nhelp: {}", d.help));
            }
            lsp_types::Diagnostic {
                range: a.index.range(&a.text, d.span),
                severity: Some(match d.severity {
                    Severity::Error => DiagnosticSeverity::ERROR,
                    Severity::Warning => DiagnosticSeverity::WARNING,
                }),
                code: Some(NumberOrString::String(d.code.as_str().to_string())),
                source: Some("safespec".to_string()),
                message,
                related_information: (!related.is_empty()).then_some(related),
                ..lsp_types::Diagnostic::default()
            }
        })
        .chain(a.limit.iter().map(|message| {
            let at = a.ast.as_ref().map_or_else(Default::default, |s| s.name.span);
            lsp_types::Diagnostic {
                range: a.index.range(&a.text, at),
                severity: Some(DiagnosticSeverity::ERROR),
                code: Some(NumberOrString::String("safespec::E0530".into())),
                source: Some("safespec".to_string()),
                message: {
                    let m = message.strip_prefix("safespec::E0530: ").unwrap_or(message);
                    m.strip_prefix("spec:").map_or_else(|| m.to_string(), |rest| format!("line {rest}"))
                },
                ..lsp_types::Diagnostic::default()
            }
        }))
        .collect()
}
