//! One analysis of a document's text: the syntax tree, names with locations, the checker's
//! diagnostics and model, and the folded constants. Everything the features answer from.

use crate::text::LineIndex;
use safespec_lang::ast::{self, ItemKind, Span};
use safespec_lang::model::{Model, Value};
use safespec_lang::symbols::{self, Symbols};
use safespec_lang::Diagnostic;

/// The analysis of one text (the same parse and check as `safespec check`).
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The text analysed.
    pub text: String,
    /// Its line index.
    pub index: LineIndex,
    /// The syntax tree, when the text parses.
    pub ast: Option<ast::Spec>,
    /// Names and their uses (empty when the text does not parse).
    pub symbols: Symbols,
    /// Every diagnostic, exactly as `safespec check` reports them.
    pub diagnostics: Vec<Diagnostic>,
    /// The checked model, when there are no errors.
    pub model: Option<Model>,
    /// The folded value of each constant that folded.
    pub constants: Vec<(String, Value)>,
    /// A size past its limit in a spec that checks (`safespec::E0530`, which `safespec check`
    /// reports too): its message, shown on the spec's name.
    pub limit: Option<String>,
}

impl Analysis {
    /// Parse and check `text`.
    pub fn new(text: String) -> Analysis {
        let index = LineIndex::new(&text);
        match safespec_lang::parser::parse(&text) {
            Err(d) => Analysis {
                text,
                index,
                ast: None,
                symbols: Symbols::default(),
                diagnostics: vec![d],
                model: None,
                constants: Vec::new(),
                limit: None,
            },
            Ok(spec) => {
                let checked = safespec_lang::checker::check_detailed(&spec);
                let symbols = symbols::collect(&spec);
                let limit = checked.model.as_ref().and_then(|m| limit(&text, m));
                Analysis {
                    text,
                    index,
                    ast: Some(spec),
                    symbols,
                    diagnostics: checked.diagnostics,
                    model: checked.model,
                    constants: checked.constants,
                    limit,
                }
            }
        }
    }

    /// Whether the text parsed (so names, outline and formatting are current).
    pub fn parsed(&self) -> bool {
        self.ast.is_some()
    }

    /// The source text of a span.
    pub fn slice(&self, span: Span) -> &str {
        self.text.get(span.start..span.end).unwrap_or("")
    }

    /// The folded value of constant `name`, if it folded.
    pub fn constant(&self, name: &str) -> Option<Value> {
        self.constants.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// A value as written in a spec (enum values by name).
    pub fn show_value(&self, v: Value) -> String {
        match v {
            Value::Bool(b) => b.to_string(),
            Value::Int(i) => i.to_string(),
            Value::Real(r) => r.to_string(),
            Value::Enum(e, k) => self.enum_variant(e, k).unwrap_or_else(|| format!("enum {e} value {k}")),
        }
    }

    /// The name of variant `k` of the `e`-th inline enum (enums are numbered in source order).
    fn enum_variant(&self, e: usize, k: usize) -> Option<String> {
        let spec = self.ast.as_ref()?;
        let variants = spec
            .items
            .iter()
            .filter_map(|i| match &i.kind {
                ItemKind::State { ty: ast::VarType::Enum { variants }, .. } => Some(variants),
                _ => None,
            })
            .nth(e)?;
        variants.get(k).map(|v| v.name.clone())
    }
}

/// The pipeline's size limits on a checked model, as `safespec check` applies them.
#[cfg(feature = "verify")]
fn limit(text: &str, model: &Model) -> Option<String> {
    let spec = safespec_pipeline::Spec { file: "spec".into(), source: text.to_string(), model: model.clone(), warnings: Vec::new() };
    safespec_pipeline::limits::check_spec(&spec).err().map(|e| e.to_string())
}

/// Without the pipeline there are no limits to apply.
#[cfg(not(feature = "verify"))]
fn limit(_text: &str, _model: &Model) -> Option<String> {
    None
}
