//! Completion: keywords, names in scope, setting keys of `ensemble` / `classifier` / `search`
//! blocks, scene names and scene arguments.
//!
//! The context comes from the text before the cursor (the innermost unclosed `{` and the words
//! before it), so it works while the text does not parse; the names come from the last
//! analysis whose text parsed.

use crate::analysis::Analysis;
use crate::keywords::{self, ITEM_KEYWORDS, PROPERTY_WORDS};
use crate::text::is_word;
use lsp_types::{CompletionItem, CompletionItemKind, Documentation};
use safespec_lang::checker::{CLASSIFIER_KEYS, SEARCH_KEYS};
use safespec_lang::model::Func;
use safespec_lang::scenes::SCENES;
use safespec_lang::symbols::SymbolKind;

/// Where the cursor is.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Context {
    /// Outside any block, at the start of an item.
    ItemStart,
    /// After `simulate `.
    SceneName,
    /// After `Rmin[` or `Rmax[`: a reward name.
    RewardName,
    /// After `[` in `transitions` or a reward structure: an action label.
    ActionLabel,
    /// In a block opened by these words (`["simulate", "step_descent"]`), at a key or value.
    Block { words: Vec<String>, at_value: bool },
    /// Elsewhere at top level (inside an expression).
    Expression,
}

/// The completions at byte `offset` of `text`, with names from `names` (the last analysis
/// that parsed).
pub fn complete(text: &str, offset: usize, names: Option<&Analysis>) -> Vec<CompletionItem> {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or("");
    let mut items = Vec::new();
    match context(before) {
        Context::SceneName => {
            for s in SCENES {
                items.push(item(s.name, CompletionItemKind::MODULE, "physics scene", None));
            }
        }
        Context::RewardName => names_of(&mut items, names, |k| k == SymbolKind::Reward),
        Context::ActionLabel => names_of(&mut items, names, |k| k == SymbolKind::ActionLabel),
        Context::ItemStart => {
            keywords_into(&mut items, ITEM_KEYWORDS);
        }
        Context::Expression => {
            names_into(&mut items, names);
            expression_words(&mut items);
        }
        Context::Block { words, at_value } => {
            let head = words.first().map(String::as_str).unwrap_or("");
            let key_like = !at_value;
            match head {
                "classifier" if key_like => keys_into(&mut items, &CLASSIFIER_KEYS, "classifier setting"),
                "search" if key_like => keys_into(&mut items, &SEARCH_KEYS, "search setting"),
                "classifier" if last_key(before) == Some("kernel") => {
                    keys_into(&mut items, &["rbf", "linear"], "kernel");
                }
                "simulate" if key_like => {
                    let scene = words.get(1).and_then(|w| safespec_lang::scenes::scene(w));
                    for s in scene.into_iter().flat_map(|s| s.args) {
                        let detail = if s.required { "scene argument (required)" } else { "scene argument" };
                        items.push(item(s.name, CompletionItemKind::FIELD, detail, Some(s.doc)));
                    }
                }
                "ensemble" if key_like => {
                    keys_into(&mut items, &["verdict", "perturb", "observation_noise", "seed"], "ensemble setting");
                    names_of(&mut items, names, |k| k == SymbolKind::Param);
                }
                "ensemble" => {
                    keys_into(&mut items, &["corners", "grid", "latin", "sobol", "all", "sound", "fraction"], "ensemble");
                    names_into(&mut items, names);
                }
                "shield" if key_like => keys_into(&mut items, &["bound", "kind", "require"], "shield entry"),
                "shield" if last_key(before) == Some("kind") => {
                    let kinds: Vec<&str> = safespec_lang::model::ShieldKind::ALL.iter().map(|k| k.name()).collect();
                    keys_into(&mut items, &kinds, "shield kind");
                }
                "start" if key_like => names_of(&mut items, names, |k| k == SymbolKind::State),
                "verify" | "shield" => {
                    keys_into(&mut items, PROPERTY_WORDS, "property");
                    names_into(&mut items, names);
                    expression_words(&mut items);
                }
                "policy" if key_like => {
                    keys_into(&mut items, &["theta", "noise"], "policy entry");
                    names_of(&mut items, names, |k| k == SymbolKind::ActionVar);
                }
                _ => {
                    names_into(&mut items, names);
                    expression_words(&mut items);
                }
            }
        }
    }
    items
}

/// The cursor's context from the text before it.
fn context(before: &str) -> Context {
    let code = strip_comments(before);
    // The innermost unclosed `{`.
    let mut depth = 0usize;
    let mut open = None;
    for (i, c) in code.char_indices().rev() {
        match c {
            '}' => depth += 1,
            '{' if depth == 0 => {
                open = Some(i);
                break;
            }
            '{' => depth -= 1,
            _ => {}
        }
    }
    let current: String = code.chars().rev().take_while(|c| is_word(*c)).collect();
    let rest = code.get(..code.len() - current.len()).unwrap_or("");
    if rest.ends_with("Rmin[") || rest.ends_with("Rmax[") {
        return Context::RewardName;
    }
    match open {
        Some(i) => {
            let head = code.get(..i).unwrap_or("");
            let words = head_words(head);
            let in_commands = words.first().is_some_and(|w| w == "transitions" || w == "reward");
            if in_commands && rest.trim_end_matches([' ', '\t']).ends_with('[') {
                return Context::ActionLabel;
            }
            let entry = code.get(i + 1..).unwrap_or("");
            let entry = entry.rsplit(['\n', ',', ';']).next().unwrap_or("");
            let at_value = entry.contains('=') || entry.contains(':');
            Context::Block { words, at_value }
        }
        None => {
            let last_word = rest.trim_end().rsplit(|c: char| !is_word(c)).next().unwrap_or("");
            if last_word == "simulate" && rest.ends_with([' ', '\t']) {
                return Context::SceneName;
            }
            let line = rest.rsplit('\n').next().unwrap_or("");
            if line.trim().is_empty() {
                Context::ItemStart
            } else {
                Context::Expression
            }
        }
    }
}

/// The words before a `{`: `simulate step_descent {` gives `["simulate", "step_descent"]`,
/// `verify under shield {` gives `["verify", "under", "shield"]`; the item's words only.
fn head_words(head: &str) -> Vec<String> {
    let line = head.rsplit('\n').next().unwrap_or("");
    let words: Vec<String> = line.split(|c: char| !is_word(c)).filter(|w| !w.is_empty()).map(str::to_string).collect();
    // `perturb N radius {` sits inside an ensemble: treat it as the ensemble's.
    if words.first().is_some_and(|w| w == "perturb") {
        return vec!["ensemble".into()];
    }
    words
}

/// The key of the setting being written (`kernel = r|` gives `kernel`).
fn last_key(before: &str) -> Option<&str> {
    let entry = before.rsplit(['\n', ',', ';', '{']).next()?;
    let (key, _) = entry.split_once(['=', ':'])?;
    Some(key.trim())
}

/// `before` with comments blanked out (so braces in comments do not count).
fn strip_comments(before: &str) -> String {
    let mut out = String::with_capacity(before.len());
    let mut rest = before;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("//") {
            let end = r.find('\n').unwrap_or(r.len());
            out.push_str(&" ".repeat(end + 2));
            rest = r.get(end..).unwrap_or("");
        } else if let Some(r) = rest.strip_prefix("/*") {
            let end = r.find("*/").map_or(r.len(), |e| e + 2);
            out.push_str(&" ".repeat(end + 2));
            rest = r.get(end..).unwrap_or("");
        } else {
            let mut chars = rest.chars();
            if let Some(c) = chars.next() {
                out.push(c);
            }
            rest = chars.as_str();
        }
    }
    out
}

fn item(label: &str, kind: CompletionItemKind, detail: &str, doc: Option<&str>) -> CompletionItem {
    CompletionItem {
        label: label.to_string(),
        kind: Some(kind),
        detail: Some(detail.to_string()),
        documentation: doc.map(|d| Documentation::String(d.to_string())),
        ..CompletionItem::default()
    }
}

fn keywords_into(items: &mut Vec<CompletionItem>, words: &[&str]) {
    for w in words {
        items.push(item(w, CompletionItemKind::KEYWORD, "keyword", keywords::doc(w)));
    }
}

fn keys_into(items: &mut Vec<CompletionItem>, keys: &[&str], detail: &str) {
    for k in keys {
        let doc = keywords::setting_doc(k).or_else(|| keywords::doc(k));
        items.push(item(k, CompletionItemKind::PROPERTY, detail, doc));
    }
}

fn expression_words(items: &mut Vec<CompletionItem>) {
    keywords_into(items, &["if", "then", "else", "true", "false", "unsafe", "goal"]);
    for (_, name) in Func::ALL {
        items.push(item(name, CompletionItemKind::FUNCTION, "built-in function", keywords::builtin_doc(name)));
    }
}

fn names_into(items: &mut Vec<CompletionItem>, names: Option<&Analysis>) {
    names_of(items, names, |k| k != SymbolKind::Reward);
}

fn names_of(items: &mut Vec<CompletionItem>, names: Option<&Analysis>, keep: impl Fn(SymbolKind) -> bool) {
    let Some(a) = names else { return };
    for d in a.symbols.definitions.iter().filter(|d| keep(d.kind)) {
        let kind = match d.kind {
            SymbolKind::Const => CompletionItemKind::CONSTANT,
            SymbolKind::Formula => CompletionItemKind::FUNCTION,
            SymbolKind::State | SymbolKind::Theta => CompletionItemKind::VARIABLE,
            SymbolKind::ActionLabel | SymbolKind::ActionVar => CompletionItemKind::EVENT,
            SymbolKind::Param => CompletionItemKind::TYPE_PARAMETER,
            SymbolKind::EnumValue => CompletionItemKind::ENUM_MEMBER,
            _ => CompletionItemKind::REFERENCE,
        };
        items.push(item(&d.name, kind, d.kind.describe(), None));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(text: &str) -> Vec<String> {
        let a = Analysis::new("spec s\nconst k = 1\nparam p: real in [0, 1]\nstate x: real in [0, 1]\n".into());
        complete(text, text.len(), Some(&a)).into_iter().map(|c| c.label).collect()
    }

    #[test]
    fn contexts() {
        assert!(labels("spec s\n").contains(&"transitions".to_string()));
        assert!(labels("spec s\nclassifier {\n  ").contains(&"fn_target".to_string()));
        assert!(labels("spec s\nclassifier { kernel = ").contains(&"rbf".to_string()));
        assert!(labels("spec s\nsearch { iterations = 3, ").contains(&"trust_region".to_string()));
        let scene = labels("spec s\nsimulate step_descent {\n  ");
        assert!(scene.contains(&"flipper".to_string()) && !scene.contains(&"config".to_string()));
        assert!(labels("spec s\nsimulate ").contains(&"traverse".to_string()));
        let ens = labels("spec s\nensemble {\n  ");
        assert!(ens.contains(&"verdict".to_string()) && ens.contains(&"p".to_string()) && !ens.contains(&"x".to_string()));
        let expr = labels("spec s\nunsafe x > ");
        assert!(expr.contains(&"k".to_string()) && expr.contains(&"min".to_string()));
        let a = Analysis::new("spec s\nstate x: bool\nreward steps: 1\n".into());
        let rewards: Vec<String> = complete("verify { Rmin[st", 16, Some(&a)).into_iter().map(|c| c.label).collect();
        assert_eq!(rewards, vec!["steps".to_string()]);
        let a = Analysis::new("spec s\nstate x: bool\naction go, stop\n".into());
        let actions: Vec<String> = complete("transitions {\n  [", 17, Some(&a)).into_iter().map(|c| c.label).collect();
        assert_eq!(actions, vec!["go".to_string(), "stop".to_string()]);
        // A brace inside a comment opens nothing.
        assert!(labels("spec s\n// search {\n").contains(&"verify".to_string()));
    }
}
