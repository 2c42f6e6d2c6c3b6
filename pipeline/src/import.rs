//! PRISM import: translate a PRISM model (DTMC or MDP) into a spec and check it, for `import`
//! and `verify --prism`.

use crate::error::{Error, ImportErrors, Result};
use safespec_lang as lang;
use safespec_lang::model::Model;

/// Split `NAME=VALUE` constant overrides (empty items are skipped).
pub fn parse_consts(raw: &[String]) -> Result<Vec<(String, String)>> {
    raw.iter()
        .filter(|s| !s.trim().is_empty())
        .map(|s| match s.split_once('=') {
            Some((k, v)) if !k.trim().is_empty() && !v.trim().is_empty() => Ok((k.trim().to_string(), v.trim().to_string())),
            _ => Err(Error::input(format!("--const expects NAME=VALUE, got `{s}`"))),
        })
        .collect()
}

/// A PRISM model translated into a spec.
#[derive(Debug, Clone)]
pub struct Translation {
    /// The PRISM file.
    pub file: String,
    /// The spec, formatted.
    pub text: String,
    /// The translation (syntax tree, labels, model type, warnings).
    pub imported: safespec_prism::Imported,
}

impl Translation {
    /// What the translation could not carry over exactly.
    pub fn warnings(&self) -> &[String] {
        &self.imported.warnings
    }

    /// Check the translated spec. The syntax tree is checked directly: re-parsing the text
    /// costs more than the rest of the import on models with large synchronised products
    /// (firewire: 5024 commands). Only when it fails is the text checked, for diagnostics
    /// located in it.
    pub fn check(&self) -> Result<Model> {
        let (model, diagnostics) = lang::checker::check(&self.imported.spec);
        if let Some(model) = model.filter(|_| !diagnostics.iter().any(lang::Diagnostic::is_error)) {
            return Ok(model);
        }
        let checked = lang::check_source(&self.text);
        match checked.model {
            Some(model) if !checked.has_errors() => Ok(model),
            _ => Err(self.errors("the imported spec does not check (unsupported construct?)", checked.diagnostics)),
        }
    }

    /// Check the printed text itself (not only the tree it was formatted from).
    pub fn check_text(&self) -> Result<()> {
        let checked = lang::check_source(&self.text);
        if checked.has_errors() {
            return Err(self.errors("the imported spec text does not check", checked.diagnostics));
        }
        Ok(())
    }

    fn errors(&self, what: &'static str, diagnostics: Vec<lang::Diagnostic>) -> Error {
        Error::Imported(Box::new(ImportErrors { file: self.file.clone(), what, text: self.text.clone(), diagnostics }))
    }
}

/// Read `file` and translate it, with constant overrides `raw_consts` (`NAME=VALUE`) and the
/// labels that become the spec's `unsafe` and `goal` predicates.
pub fn translate(file: &str, raw_consts: &[String], unsafe_label: Option<&str>, goal_label: Option<&str>) -> Result<Translation> {
    let consts = parse_consts(raw_consts)?;
    let src = crate::io::read_text(file)?;
    let imported = safespec_prism::import(&src, &consts, unsafe_label, goal_label).map_err(|e| {
        let (line, column) = e.line_col(&src);
        Error::Prism { file: file.to_string(), line, column, message: e.message.clone() }
    })?;
    let text = lang::fmt::format_spec(&imported.spec, "");
    Ok(Translation { file: file.to_string(), text, imported })
}
