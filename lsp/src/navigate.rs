//! Go to definition, find references and rename (with validation).

use crate::analysis::Analysis;
use crate::keywords::RESERVED;
use safespec_lang::ast::Span;
use safespec_lang::symbols::SymbolKind;

/// The span of the definition of the name at `offset`.
pub fn definition(a: &Analysis, offset: usize) -> Option<Span> {
    let i = a.symbols.at(offset)?;
    a.symbols.definitions.get(i).map(|d| d.span)
}

/// The spans of every use of the name at `offset`, its declaration first when asked.
pub fn references(a: &Analysis, offset: usize, include_declaration: bool) -> Vec<Span> {
    let Some(i) = a.symbols.at(offset) else { return Vec::new() };
    let decl = a.symbols.definitions.get(i).filter(|_| include_declaration).map(|d| d.span);
    decl.into_iter().chain(a.symbols.uses(i)).collect()
}

/// The span of the renameable name at `offset`.
pub fn prepare_rename(a: &Analysis, offset: usize) -> Option<Span> {
    let i = a.symbols.at(offset)?;
    let d = a.symbols.definitions.get(i)?;
    let covers = |s: Span| s.start <= offset && offset <= s.end;
    std::iter::once(d.span).chain(a.symbols.uses(i)).find(|s| covers(*s))
}

/// The edits renaming the name at `offset` to `new_name`, or why it cannot be renamed.
pub fn rename(a: &Analysis, offset: usize, new_name: &str) -> Result<Vec<Span>, String> {
    if !a.parsed() {
        return Err("the spec has a syntax error: fix it before renaming".into());
    }
    let i = a.symbols.at(offset).ok_or("no declared name here")?;
    let def = a.symbols.definitions.get(i).ok_or("no declared name here")?;
    let mut chars = new_name.chars();
    let valid = chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_') && chars.all(crate::text::is_word);
    if !valid {
        return Err(format!("`{new_name}` is not a name: a letter or `_`, then letters, digits or `_`"));
    }
    if RESERVED.contains(&new_name) || matches!(new_name, "F" | "U" | "Pmax" | "Pmin" | "Rmax" | "Rmin") {
        return Err(format!("`{new_name}` is a keyword"));
    }
    if new_name == def.name {
        return Ok(Vec::new());
    }
    let reward = def.kind == SymbolKind::Reward;
    if let Some(other) = a.symbols.definitions.iter().find(|d| d.name == new_name && (d.kind == SymbolKind::Reward) == reward) {
        return Err(format!("`{new_name}` is already declared (a {})", other.kind.describe()));
    }
    // A built-in function name would turn `x(` into a call only with a parenthesis; still refuse
    // it so that the name never reads as one.
    if safespec_lang::model::Func::from_name(new_name).is_some() {
        return Err(format!("`{new_name}` is a built-in function"));
    }
    Ok(std::iter::once(def.span).chain(a.symbols.uses(i)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "spec s\nconst k = 2\nstate x: int in [0, k] init 0\naction go\n\
        transitions { [go] x < k -> (x' = x + 1) }\nunsafe bad: x == k\nreward steps: 1\n\
        verify { Rmin[steps](F bad) <= 3 }\n";

    fn a() -> Analysis {
        Analysis::new(SRC.to_string())
    }

    fn names(a: &Analysis, spans: &[Span]) -> Vec<String> {
        spans.iter().map(|s| a.slice(*s).to_string()).collect()
    }

    #[test]
    fn definition_and_references() {
        let a = a();
        let use_of_k = SRC.find("x < k").unwrap() + 4;
        assert_eq!(definition(&a, use_of_k).map(|s| a.slice(s)), Some("k"));
        assert_eq!(definition(&a, use_of_k).map(|s| s.start), SRC.find("k ="));
        let refs = references(&a, use_of_k, true);
        assert_eq!(names(&a, &refs), vec!["k"; 4]);
        assert_eq!(references(&a, use_of_k, false).len(), 3);
        // `x'` resolves to `x`; the reward name to the reward.
        let primed = SRC.find("x'").unwrap();
        assert_eq!(definition(&a, primed).map(|s| s.start), SRC.find("x:"));
        let reward_use = SRC.find("[steps]").unwrap() + 1;
        assert_eq!(definition(&a, reward_use).map(|s| s.start), SRC.find("steps:"));
    }

    #[test]
    fn rename_is_validated() {
        let a = a();
        let k = SRC.find("k =").unwrap();
        assert_eq!(rename(&a, k, "limit").map(|v| v.len()), Ok(4));
        assert!(rename(&a, k, "x").unwrap_err().contains("already declared"));
        assert!(rename(&a, k, "state").unwrap_err().contains("keyword"));
        assert!(rename(&a, k, "2k").unwrap_err().contains("not a name"));
        assert!(rename(&a, k, "min").unwrap_err().contains("built-in"));
        // A reward lives in its own namespace: `k` is free for it.
        let steps = SRC.find("steps:").unwrap();
        assert_eq!(rename(&a, steps, "k").map(|v| v.len()), Ok(2));
        assert!(prepare_rename(&a, SRC.find("spec").unwrap()).is_none());
        let broken = Analysis::new(SRC.replace("x == k", "x == "));
        assert!(rename(&broken, k, "limit").unwrap_err().contains("syntax error"));
    }
}
