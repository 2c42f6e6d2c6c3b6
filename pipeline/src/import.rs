//! PRISM import: translate a PRISM model (DTMC or MDP) into a spec and check it, for `import`
//! and `verify --prism`.

use crate::error::{Error, ImportErrors, Result};
use safespec_compiler::mdp::Mdp;
use safespec_lang as lang;
use safespec_lang::model::Model;
use safespec_prism::ModelType;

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

/// Most commands `import` prints ([`Translation::printable`]): about 10^8 bytes of text.
pub const MAX_PRINTED_COMMANDS: usize = 1_000_000;

/// A PRISM model translated into a spec.
#[derive(Debug, Clone)]
pub struct Translation {
    /// The PRISM file.
    pub file: String,
    /// The spec, formatted: printed on first use ([`Translation::text`]), since checking
    /// and building read the syntax tree and printing a large synchronised product costs
    /// as much as checking it.
    text: std::sync::OnceLock<String>,
    /// The translation (syntax tree, labels, model type, warnings).
    pub imported: safespec_prism::Imported,
}

impl Translation {
    /// A translation of `file` into `imported`.
    pub fn new(file: &str, imported: safespec_prism::Imported) -> Translation {
        Translation { file: file.to_string(), text: std::sync::OnceLock::new(), imported }
    }

    /// The commands the printed spec holds: plain commands plus every combination of each
    /// synchronised product (saturating).
    pub fn printed_commands(&self) -> usize {
        self.imported
            .spec
            .items
            .iter()
            .map(|item| match &item.kind {
                lang::ast::ItemKind::Transitions { commands, products } => {
                    products.iter().fold(commands.len(), |n, p| n.saturating_add(p.len()))
                }
                _ => 0,
            })
            .fold(0usize, usize::saturating_add)
    }

    /// Refuse ([`Error::ImportTooLarge`]) a spec whose text would hold more than
    /// [`MAX_PRINTED_COMMANDS`] commands, before printing it costs what it holds.
    pub fn printable(&self) -> Result<()> {
        let commands = self.printed_commands();
        if commands > MAX_PRINTED_COMMANDS {
            return Err(Error::ImportTooLarge { file: self.file.clone(), commands, limit: MAX_PRINTED_COMMANDS });
        }
        Ok(())
    }

    /// The spec, formatted.
    pub fn text(&self) -> &str {
        self.text.get_or_init(|| lang::fmt::format_spec(&self.imported.spec, ""))
    }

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
        // Diagnostics located in the text need the text: refused when it is too large.
        self.printable()?;
        let checked = lang::check_source(self.text());
        match checked.model {
            Some(model) if !checked.has_errors() => Ok(model),
            _ => Err(self.errors("the imported spec does not check (unsupported construct?)", checked.diagnostics)),
        }
    }

    /// Check the printed text itself (not only the tree it was formatted from).
    pub fn check_text(&self) -> Result<()> {
        let checked = lang::check_source(self.text());
        if checked.has_errors() {
            return Err(self.errors("the imported spec text does not check", checked.diagnostics));
        }
        Ok(())
    }

    fn errors(&self, what: &'static str, diagnostics: Vec<lang::Diagnostic>) -> Error {
        Error::Imported(Box::new(ImportErrors { file: self.file.clone(), what, text: self.text().to_string(), diagnostics }))
    }
}

impl Translation {
    /// Whether the PRISM model is a `dtmc` (`probabilistic`).
    pub fn is_dtmc(&self) -> bool {
        self.imported.model_type == ModelType::Dtmc
    }

    /// Build the explicit model of `spec` (this translation, checked): its MDP, or for a
    /// `dtmc` the DTMC under PRISM's and Storm's rule (where several commands are enabled,
    /// each is taken with equal probability). The warning says in how many reachable states
    /// guards overlap (none: no warning).
    pub fn build(&self, spec: &crate::Spec) -> Result<(Mdp, Option<String>)> {
        let m = crate::discrete::build_mdp(spec)?;
        if self.imported.model_type != ModelType::Dtmc {
            return Ok((m, None));
        }
        let (dtmc, merged) = m.merge_choices_uniformly();
        let warning = (merged > 0).then(|| {
            format!(
                "DTMC with overlapping guards: in {merged} reachable state(s) several commands are enabled; \
                 each is taken with equal probability (PRISM's and Storm's rule for DTMCs)"
            )
        });
        Ok((dtmc, warning))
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
    let mut imported = imported;
    imported.spec.name = lang::ast::Ident::synthetic(&spec_name(file));
    Ok(Translation::new(file, imported))
}

/// The spec name for an imported file: its stem as an identifier (`brp-2.prism` → `brp_2`),
/// `_model` appended to a keyword, `imported` when nothing usable remains.
fn spec_name(file: &str) -> String {
    let stem = std::path::Path::new(file).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut name: String = stem.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if name.starts_with(|c: char| c.is_ascii_digit()) {
        name.insert(0, '_');
    }
    if name.is_empty() {
        return "imported".to_string();
    }
    let valid = |n: &str| lang::parser::parse(&format!("spec {n}")).is_ok();
    if valid(&name) {
        name
    } else if valid(&format!("{name}_model")) {
        format!("{name}_model")
    } else {
        "imported".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::spec_name;

    #[test]
    fn imported_spec_is_named_after_its_file() {
        assert_eq!(spec_name("models/brp-2.prism"), "brp_2");
        assert_eq!(spec_name("die.pm"), "die");
        assert_eq!(spec_name("3coins.prism"), "_3coins");
        assert_eq!(spec_name("state.prism"), "state_model");
        assert_eq!(spec_name(""), "imported");
    }
}
