//! Document symbols (the outline) and folding ranges.

use crate::analysis::Analysis;
use lsp_types::{DocumentSymbol, FoldingRange, FoldingRangeKind, SymbolKind};
use safespec_lang::ast::{self, Ident, ItemKind, Span};

/// One outline entry per top-level item; blocks of properties list them as children.
pub fn document_symbols(a: &Analysis) -> Vec<DocumentSymbol> {
    let Some(spec) = &a.ast else { return Vec::new() };
    let mut out = Vec::new();
    for item in &spec.items {
        let named = |id: &Ident, kind: SymbolKind, detail: &str| symbol(a, &id.name, detail, kind, item.span, id.span, None);
        let block = |name: &str, children: Option<Vec<DocumentSymbol>>| {
            let head = Span::new(item.span.start, item.span.start + name.len().min(item.span.len()));
            symbol(a, name, "", SymbolKind::NAMESPACE, item.span, head, children)
        };
        match &item.kind {
            ItemKind::Const { name, .. } => out.push(named(name, SymbolKind::CONSTANT, "const")),
            ItemKind::Formula { name, .. } => out.push(named(name, SymbolKind::FUNCTION, "formula")),
            ItemKind::State { name, .. } => out.push(named(name, SymbolKind::VARIABLE, "state")),
            ItemKind::ActionLabels { names } => names.iter().for_each(|n| out.push(named(n, SymbolKind::EVENT, "action"))),
            ItemKind::ActionVar { name, .. } => out.push(named(name, SymbolKind::EVENT, "action")),
            ItemKind::Param { name, .. } => out.push(named(name, SymbolKind::TYPE_PARAMETER, "param")),
            ItemKind::Unsafe { name: Some(n), .. } => out.push(named(n, SymbolKind::BOOLEAN, "unsafe")),
            ItemKind::Goal { name: Some(n), .. } => out.push(named(n, SymbolKind::BOOLEAN, "goal")),
            ItemKind::Label { name, .. } => out.push(named(name, SymbolKind::BOOLEAN, "label")),
            ItemKind::Region { class, name, .. } => out.push(named(name, SymbolKind::BOOLEAN, class.keyword())),
            ItemKind::Reward { name: Some(n), .. } => out.push(named(n, SymbolKind::NUMBER, "reward")),
            ItemKind::Verify { properties } => out.push(block("verify", Some(properties_of(a, properties)))),
            ItemKind::VerifyUnderShield { properties } => out.push(block("verify under shield", Some(properties_of(a, properties)))),
            ItemKind::Transitions { .. } => out.push(block("transitions", None)),
            ItemKind::Dynamics { .. } => out.push(block("dynamics", None)),
            ItemKind::Simulate { scene, .. } => out.push(named(scene, SymbolKind::MODULE, "simulate")),
            ItemKind::Ensemble { .. } => out.push(block("ensemble", None)),
            ItemKind::Classifier { .. } => out.push(block("classifier", None)),
            ItemKind::Search { .. } => out.push(block("search", None)),
            ItemKind::Policy { .. } => out.push(block("policy", None)),
            ItemKind::Objective { .. } => out.push(block("objective", None)),
            ItemKind::Start { .. } => out.push(block("start", None)),
            ItemKind::Init { .. } => out.push(block("init", None)),
            ItemKind::Shield { .. } => out.push(block("shield", None)),
            ItemKind::Unsafe { name: None, .. } => out.push(block("unsafe", None)),
            ItemKind::Goal { name: None, .. } => out.push(block("goal", None)),
            ItemKind::Reward { name: None, .. } => out.push(block("reward", None)),
            ItemKind::Delta { .. } => out.push(block("delta", None)),
        }
    }
    out
}

fn properties_of(a: &Analysis, props: &[ast::Property]) -> Vec<DocumentSymbol> {
    props
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (name, at) = match &p.name {
                Some(id) => (id.name.clone(), id.span),
                None => (format!("property_{}", i + 1), p.span),
            };
            let detail = a.slice(p.span).lines().next().unwrap_or("").to_string();
            symbol(a, &name, &detail, SymbolKind::PROPERTY, p.span, at, None)
        })
        .collect()
}

#[expect(deprecated, reason = "DocumentSymbol's `deprecated` field must be written; `tags` replaces it")]
fn symbol(
    a: &Analysis,
    name: &str,
    detail: &str,
    kind: SymbolKind,
    range: Span,
    selection: Span,
    children: Option<Vec<DocumentSymbol>>,
) -> DocumentSymbol {
    DocumentSymbol {
        name: name.to_string(),
        detail: (!detail.is_empty()).then(|| detail.to_string()),
        kind,
        tags: None,
        deprecated: None,
        range: a.index.range(&a.text, range),
        selection_range: a.index.range(&a.text, selection),
        children,
    }
}

/// Items over more than one line, and block comments over more than one line.
pub fn folding_ranges(a: &Analysis) -> Vec<FoldingRange> {
    let mut out = Vec::new();
    let mut push = |span: Span, kind: Option<FoldingRangeKind>| {
        let (start, end) = (a.index.position(&a.text, span.start), a.index.position(&a.text, span.end));
        if end.line > start.line {
            out.push(FoldingRange {
                start_line: start.line,
                start_character: None,
                end_line: end.line,
                end_character: None,
                kind,
                collapsed_text: None,
            });
        }
    };
    if let Some(spec) = &a.ast {
        for item in &spec.items {
            push(item.span, None);
        }
    }
    let mut from = 0;
    while let Some(start) = a.text.get(from..).and_then(|t| t.find("/*")).map(|i| i + from) {
        let end = a.text.get(start + 2..).and_then(|t| t.find("*/")).map_or(a.text.len(), |e| start + 2 + e + 2);
        // Skip a `/*` inside a line comment.
        let line_start = a.text.get(..start).and_then(|t| t.rfind('\n')).map_or(0, |i| i + 1);
        if !a.text.get(line_start..start).unwrap_or("").contains("//") {
            push(Span::new(start, end), Some(FoldingRangeKind::Comment));
        }
        from = end.max(start + 2);
    }
    out
}
