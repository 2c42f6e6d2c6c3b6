//! The one output-format choice (`--format`) of every command. Each command accepts the subset
//! it can write: clap lists only those in `--help` and refuses the others (exit 2).

use clap::builder::{PossibleValuesParser, TypedValueParser};

/// What a command writes on stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    /// Readable text (also spelt `human`).
    #[default]
    #[value(alias = "human")]
    Text,
    /// One JSON document.
    Json,
    /// JUnit XML, one test case per property (`verify --artifact`).
    Junit,
    /// One CSV line per cell (`map`).
    Csv,
}

/// `text` or `json`: most commands.
pub fn text_json() -> impl TypedValueParser<Value = Format> {
    subset(&["text", "human", "json"])
}

/// `text`, `json` or `junit`: `verify`.
pub fn text_json_junit() -> impl TypedValueParser<Value = Format> {
    subset(&["text", "json", "junit"])
}

/// `text`, `csv` or `json`: `map`.
pub fn text_csv_json() -> impl TypedValueParser<Value = Format> {
    subset(&["text", "csv", "json"])
}

fn subset(names: &'static [&'static str]) -> impl TypedValueParser<Value = Format> {
    PossibleValuesParser::new(names).try_map(|s| <Format as clap::ValueEnum>::from_str(&s, false))
}
