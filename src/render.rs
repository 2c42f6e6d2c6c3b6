//! Rendering diagnostics for humans (miette, with source snippets) and machines (JSON lines).

use safespec_lang::diagnostics::{Diagnostic, Report};
use std::fmt::Write as _;

/// How diagnostics are printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ErrorFormat {
    /// Snippets with labels and help lines (rustc style).
    #[default]
    Human,
    /// One JSON object per diagnostic per line.
    Json,
}

/// Render diagnostics for `file` (with source `src`) in the chosen format. Colour is used only
/// when `color` is true; the width is fixed so that output is reproducible.
pub fn render(diags: &[Diagnostic], file: &str, src: &str, format: ErrorFormat, color: bool) -> String {
    let mut out = String::new();
    match format {
        ErrorFormat::Json => {
            for d in diags {
                let j = d.to_json(file, src);
                out.push_str(&serde_json::to_string(&j).unwrap_or_default());
                out.push('\n');
            }
        }
        ErrorFormat::Human => {
            let theme = if color { miette::GraphicalTheme::unicode() } else { miette::GraphicalTheme::unicode_nocolor() };
            let handler = miette::GraphicalReportHandler::new_themed(theme).with_width(100).with_links(false);
            for d in diags {
                let s = if has_long_line(d, src) { None } else { snippet(&handler, d, file, src) };
                let s = s.unwrap_or_else(|| plain(d, file, src));
                let _ = writeln!(out, "{}", s.trim_end());
                out.push('\n');
            }
        }
    }
    out
}

/// The JSON form of a whole-file diagnostic (the fields of a located one, zeroed).
#[derive(serde::Serialize)]
struct FileError<'a> {
    file: &'a str,
    code: &'a str,
    severity: &'a str,
    message: &'a str,
    line: usize,
    column: usize,
    end_line: usize,
    end_column: usize,
    label: &'a str,
    help: &'a str,
}

/// Lines longer than this (in bytes) are not drawn as snippets: miette's renderer panics on
/// columns past 65 535, and a snippet of such a line would be unreadable anyway.
pub const MAX_SNIPPET_LINE: usize = 1000;

/// True when a span of `d` starts or ends on a line longer than [`MAX_SNIPPET_LINE`].
fn has_long_line(d: &Diagnostic, src: &str) -> bool {
    let line_len = |offset: usize| {
        let offset = offset.min(src.len());
        let start = src.as_bytes().get(..offset).and_then(|b| b.iter().rposition(|&c| c == b'\n')).map_or(0, |i| i + 1);
        let end = src.as_bytes().get(offset..).and_then(|b| b.iter().position(|&c| c == b'\n')).map_or(src.len(), |i| offset + i);
        end - start
    };
    std::iter::once(d.span)
        .chain(d.related.iter().map(|r| r.span))
        .any(|s| line_len(s.start) > MAX_SNIPPET_LINE || line_len(s.end) > MAX_SNIPPET_LINE)
}

/// The miette rendering with a source snippet, or `None` when miette fails (or panics).
fn snippet(handler: &miette::GraphicalReportHandler, d: &Diagnostic, file: &str, src: &str) -> Option<String> {
    let report = Report { diagnostic: d, source: miette::NamedSource::new(file, src.to_string()) };
    let rendered = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut s = String::new();
        handler.render_report(&mut s, &report).ok().map(|()| s)
    }));
    rendered.ok().flatten()
}

/// The plain rendering: `file:line:col: code: message`, the label and the help line.
fn plain(d: &Diagnostic, file: &str, src: &str) -> String {
    let (line, col) = safespec_lang::diagnostics::line_col(src, d.span.start);
    let severity = if d.is_error() { "error" } else { "warning" };
    format!("{file}:{line}:{col}: {}: {severity}: {}\n  = {}\n  help: {}", d.code, d.message, d.label, d.help)
}

/// A diagnostic about a whole file (unreadable, not UTF-8), rendered without a snippet.
pub fn file_error(file: &str, message: &str, format: ErrorFormat) -> String {
    match format {
        ErrorFormat::Json => {
            let v = FileError {
                file,
                code: "safespec::E0002",
                severity: "error",
                message,
                line: 0,
                column: 0,
                end_line: 0,
                end_column: 0,
                label: "",
                help: "check the path and that the file is UTF-8 text",
            };
            format!("{}\n", serde_json::to_value(&v).map(|v| v.to_string()).unwrap_or_default())
        }
        ErrorFormat::Human => {
            let d = miette::MietteDiagnostic::new(message.to_string())
                .with_code("safespec::E0002")
                .with_help("check the path and that the file is UTF-8 text");
            let handler = miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor()).with_width(100);
            let mut s = String::new();
            if handler.render_report(&mut s, &d).is_err() {
                s = format!("safespec::E0002: {message}");
            }
            format!("{}\n\n", s.trim_end())
        }
    }
}
