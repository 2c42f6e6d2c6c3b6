//! Hover: what a name is (kind, range, unit, `true` value, folded value, definition) or what a
//! keyword means.

use crate::analysis::Analysis;
use crate::keywords;
use crate::text::word_at;
use safespec_lang::ast::{self, ItemKind};
use safespec_lang::model::{Action, Domain};
use safespec_lang::symbols::{Definition, SymbolKind};

/// The hover text (markdown) and the span it describes, at byte `offset`.
pub fn hover(a: &Analysis, offset: usize) -> Option<(String, ast::Span)> {
    if let Some(i) = a.symbols.at(offset) {
        let def = a.symbols.definitions.get(i)?;
        let span = word_at(&a.text, offset).map_or(def.span, |w| w.1);
        return Some((describe(a, def), span));
    }
    let (word, span) = word_at(&a.text, offset)?;
    if let Some(doc) = setting_doc(a, offset, word) {
        return Some((doc, span));
    }
    let is_call = a.text.get(span.end..).is_some_and(|rest| rest.starts_with('('));
    if let (true, Some(doc)) = (is_call, keywords::builtin_doc(word)) {
        return Some((format!("**built-in** `{word}`: {doc}"), span));
    }
    keywords::doc(word).map(|d| (format!("**{word}** — {d}"), span))
}

/// The documentation of a scene argument or a `classifier` / `search` key at `offset`.
fn setting_doc(a: &Analysis, offset: usize, word: &str) -> Option<String> {
    let spec = a.ast.as_ref()?;
    let item = spec.items.iter().find(|i| i.span.start <= offset && offset <= i.span.end)?;
    let (settings, block) = match &item.kind {
        ItemKind::Simulate { scene, args } => {
            let sig = safespec_lang::scenes::scene(&scene.name)?;
            let arg = sig.args.iter().find(|x| x.name == word)?;
            args.iter().find(|s| s.key.span.start <= offset && offset <= s.key.span.end)?;
            let required = if arg.required { " (required)" } else { "" };
            return Some(format!("**{}** argument `{word}`{required}: {}", sig.name, arg.doc));
        }
        ItemKind::Classifier { settings } => (settings, "classifier"),
        ItemKind::Search { settings } => (settings, "search"),
        _ => return None,
    };
    settings.iter().find(|s| s.key.span.start <= offset && offset <= s.key.span.end)?;
    keywords::setting_doc(word).map(|d| format!("**{block}** setting `{word}`: {d}"))
}

/// Markdown for a definition.
fn describe(a: &Analysis, def: &Definition) -> String {
    let mut out = format!("**{}** `{}`", def.kind.describe(), def.name);
    let item = a.ast.as_ref().and_then(|s| s.items.iter().find(|i| i.span.start == def.item.start));
    let model = a.model.as_ref();
    let unit = |u: &Option<String>| u.as_ref().map(|u| format!("\n\nunit: `{u}`")).unwrap_or_default();
    match def.kind {
        SymbolKind::State => {
            let state = model.and_then(|m| m.states.iter().find(|s| s.name == def.name));
            match state {
                Some(s) => {
                    let ty = match &s.domain {
                        Domain::Bool => "bool".to_string(),
                        Domain::Int { lo, hi } => format!("int in [{lo}, {hi}]"),
                        Domain::Real { lo, hi } => format!("real in [{lo}, {hi}]"),
                        Domain::Enum(e) => {
                            let variants = model.and_then(|m| m.enums.get(*e)).map(|t| t.variants.join(", ")).unwrap_or_default();
                            format!("{{{variants}}}")
                        }
                    };
                    out.push_str(&format!(": {ty}"));
                    if let Some(v) = s.init {
                        out.push_str(&format!("\n\ninitial value: `{}`", a.show_value(v)));
                    }
                    out.push_str(&unit(&s.unit));
                }
                None => out.push_str(&from_syntax(a, item).unwrap_or_else(|| declared(a, item))),
            }
        }
        SymbolKind::ActionVar => match model.and_then(|m| m.actions.iter().find(|x| x.name() == def.name)) {
            Some(Action::Var { lo, hi, unit: u, .. }) => {
                out.push_str(&format!(": real in [{lo}, {hi}]"));
                out.push_str(&unit(u));
            }
            _ => out.push_str(&from_syntax(a, item).unwrap_or_else(|| declared(a, item))),
        },
        SymbolKind::Param => match model.and_then(|m| m.params.iter().find(|p| p.name == def.name)) {
            Some(p) => {
                out.push_str(&format!(": real in [{}, {}]", p.lo, p.hi));
                match p.true_value {
                    Some(t) => out.push_str(&format!("\n\ntrue value: `{t}`")),
                    None => out.push_str("\n\ntrue value: not given"),
                }
                out.push_str(&unit(&p.unit));
            }
            None => out.push_str(&from_syntax(a, item).unwrap_or_else(|| declared(a, item))),
        },
        SymbolKind::Const => match a.constant(&def.name) {
            Some(v) => out.push_str(&format!(" = `{}`", a.show_value(v))),
            None => out.push_str(&format!("{}\n\n(its value does not fold: see the diagnostics)", declared(a, item))),
        },
        SymbolKind::Formula
        | SymbolKind::Label
        | SymbolKind::Unsafe
        | SymbolKind::Goal
        | SymbolKind::SafeRegion
        | SymbolKind::CriticalRegion
        | SymbolKind::Reward => {
            let body = item.and_then(|i| match &i.kind {
                ItemKind::Formula { value, .. } => Some(value.span),
                ItemKind::Label { pred, .. }
                | ItemKind::Unsafe { pred, .. }
                | ItemKind::Goal { pred, .. }
                | ItemKind::Region { pred, .. } => Some(pred.span),
                _ => None,
            });
            match body {
                Some(span) => out.push_str(&format!(" = `{}`", a.slice(span))),
                None => out.push_str(&declared(a, item)),
            }
        }
        SymbolKind::EnumValue => {
            let owner = item.and_then(|i| match &i.kind {
                ItemKind::State { name, .. } => Some(name.name.clone()),
                _ => None,
            });
            if let Some(o) = owner {
                out.push_str(&format!(" of state variable `{o}`"));
            }
        }
        SymbolKind::ActionLabel => out.push_str(" (a discrete action)"),
        SymbolKind::Theta => {
            let init = item.and_then(|i| match &i.kind {
                ItemKind::Policy { body: ast::PolicyBody::Params(items) } => items.iter().find_map(|pi| match pi {
                    ast::PolicyItem::Theta(s) => s.iter().find(|s| s.key.name == def.name).map(|s| s.value.span),
                    _ => None,
                }),
                _ => None,
            });
            if let Some(span) = init {
                out.push_str(&format!("\n\ninitial value: `{}`", a.slice(span)));
            }
        }
    }
    out
}

/// A state's, action's or parameter's description from its declaration, with constants
/// folded, for when the spec has errors (and so no model).
fn from_syntax(a: &Analysis, item: Option<&ast::Item>) -> Option<String> {
    let v = |e: &ast::Expr| -> String {
        match &e.kind {
            ast::ExprKind::Var(name) => a.constant(name).map_or_else(|| name.clone(), |c| a.show_value(c)),
            _ => a.slice(e.span).to_string(),
        }
    };
    let unit = |u: &Option<String>| u.as_ref().map(|u| format!("\n\nunit: `{u}`")).unwrap_or_default();
    Some(match &item?.kind {
        ItemKind::State { ty, init, unit: u, .. } => {
            let ty = match ty {
                ast::VarType::Bool => "bool".to_string(),
                ast::VarType::Int { lo, hi } => format!("int in [{}, {}]", v(lo), v(hi)),
                ast::VarType::Real { lo, hi } => format!("real in [{}, {}]", v(lo), v(hi)),
                ast::VarType::Enum { variants } => {
                    format!("{{{}}}", variants.iter().map(|x| x.name.as_str()).collect::<Vec<_>>().join(", "))
                }
            };
            let init = init.as_ref().map(|e| format!("\n\ninitial value: `{}`", v(e))).unwrap_or_default();
            format!(": {ty}{init}{}", unit(u))
        }
        ItemKind::ActionVar { lo, hi, unit: u, .. } => format!(": real in [{}, {}]{}", v(lo), v(hi), unit(u)),
        ItemKind::Param { lo, hi, true_value, unit: u, .. } => {
            let truth = true_value.as_ref().map_or_else(|| "not given".to_string(), |t| format!("`{}`", v(t)));
            format!(": real in [{}, {}]\n\ntrue value: {truth}{}", v(lo), v(hi), unit(u))
        }
        _ => return None,
    })
}

/// The declaring item's text, for when the model is not available.
fn declared(a: &Analysis, item: Option<&ast::Item>) -> String {
    match item {
        Some(i) => {
            let text = a.slice(i.span);
            let first = text.lines().next().unwrap_or("").trim();
            format!("\n\n```safespec\n{first}\n```")
        }
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_at(src: &str, needle: &str) -> String {
        let a = Analysis::new(src.to_string());
        hover(&a, src.find(needle).unwrap()).map(|h| h.0).unwrap_or_default()
    }

    #[test]
    fn hovers() {
        let src = "spec s\nconst half = 1 / 2\nformula near = x > half\nparam g: real in [9, 10] true 9.8 unit \"m/s2\"\n\
            state x: real in [0, 1] init 0.5 unit \"m\"\naction u: real in [-1, 1]\n\
            dynamics { x' = x + g * u / 100 }\nunsafe near\nlabel far = x < 0.1\n";
        assert!(hover_at(src, "half =").contains("= `0.5`"), "{}", hover_at(src, "half ="));
        assert!(hover_at(src, "near =").contains("= `x > half`"));
        let g = hover_at(src, "g:");
        assert!(g.contains("[9, 10]") && g.contains("9.8") && g.contains("m/s2"), "{g}");
        let x = hover_at(src, "x:");
        assert!(x.contains("real in [0, 1]") && x.contains("0.5") && x.contains("`m`"), "{x}");
        assert!(hover_at(src, "u:").contains("action variable"));
        assert!(hover_at(src, "far").contains("= `x < 0.1`"));
        assert!(hover_at(src, "dynamics").contains("next state"));
        let call = "spec s\nstate x: real in [0, 1]\naction u: real in [0, 1]\ndynamics { x' = min(x + u, 1) }\nunsafe x > 1\n";
        assert!(hover_at(call, "min(").contains("smallest"), "{}", hover_at(call, "min("));
    }

    #[test]
    fn constants_fold_even_when_the_spec_has_errors() {
        let src = "spec s\nconst half = 1 / 2\nconst top = 4\nstate x: bool\nstate n: int in [0, top] init 1\n\
            param p: real in [0, half] true 0.25 unit \"kg\"\nunsafe y\n";
        assert!(hover_at(src, "half").contains("= `0.5`"));
        let n = hover_at(src, "n:");
        assert!(n.contains("int in [0, 4]") && n.contains("initial value: `1`"), "{n}");
        let p = hover_at(src, "p:");
        assert!(p.contains("real in [0, 0.5]") && p.contains("`0.25`") && p.contains("`kg`"), "{p}");
    }
}
