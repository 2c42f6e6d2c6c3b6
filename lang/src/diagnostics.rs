//! Diagnostics: one stable code per error kind, a labelled span and a `help:` line.
//!
//! [`Diagnostic`] is plain data (serialisable for `--error-format json`); [`Report`] pairs a list
//! of them with the source text so that miette can render them with snippets.

use crate::ast::Span;
use serde::Serialize;
use std::fmt;

/// Every diagnostic kind with its stable code. Codes never change meaning once published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Code {
    /// E0001: the text does not follow the grammar.
    Syntax,
    /// E0002: the file is not valid UTF-8 or cannot be read.
    Unreadable,
    /// E0003: the text nests brackets, operators or `if`s more deeply than the limit
    /// ([`crate::nesting::MAX_DEPTH`]), directly or after inlining formulas and constants.
    TooDeep,
    /// E0101: a name is declared twice.
    Duplicate,
    /// E0102: a name is used but never declared.
    Undefined,
    /// E0103: a name refers to the wrong kind of thing (e.g. an action used as a value).
    WrongKind,
    /// E0104: an unknown built-in function.
    UnknownFunction,
    /// E0105: an unknown physics scene.
    UnknownScene,
    /// E0106: an unknown setting key in a block.
    UnknownSetting,
    /// E0107: a block or declaration that may appear once appears twice.
    DuplicateBlock,
    /// E0108: a formula or label refers to itself.
    Cycle,
    /// E0201: an expression has the wrong type.
    TypeMismatch,
    /// E0202: an operator applied to operands of unsuitable types.
    BadOperands,
    /// E0203: a built-in called with the wrong number of arguments.
    Arity,
    /// E0204: a setting has a value of the wrong form.
    BadSettingValue,
    /// E0301: an interval whose lower end exceeds its upper end.
    EmptyInterval,
    /// E0302: a value outside its declared range.
    OutOfRange,
    /// E0303: a constant probability outside [0, 1].
    ProbabilityRange,
    /// E0304: constant branch probabilities that do not sum to 1.
    ProbabilitySum,
    /// E0305: δ outside (0, 1).
    DeltaRange,
    /// E0306: an expression that must be constant depends on variables.
    NotConstant,
    /// E0307: constant evaluation failed (division by zero, overflow, NaN).
    ConstEval,
    /// E0308: a count that must be a positive integer is not.
    BadCount,
    /// E0309: a probability bound in a property or a `shield` block outside [0, 1].
    BoundRange,
    /// E0401: a prime on something that is not a state variable.
    PrimeNonState,
    /// E0402: a primed variable where next-state values do not exist.
    PrimeNotAllowed,
    /// E0403: the same variable assigned twice in one update or dynamics block.
    DoubleAssignment,
    /// E0404: an unknown parameter in a discrete guard or update.
    ParamInDiscrete,
    /// E0405: a spec with both discrete transitions and continuous dynamics.
    MixedModel,
    /// E0406: a variable whose type does not fit the model kind.
    VarKindMismatch,
    /// E0407: a continuous state variable without dynamics.
    MissingDynamics,
    /// E0408: a spec with no unsafe predicate (nothing to keep safe).
    NoUnsafe,
    /// E0409: a spec without any behaviour (no transitions, dynamics or scene).
    NoBehaviour,
    /// E0410: a construct that only makes sense in the other model kind.
    WrongModelKind,
    /// E0411: a scene argument missing or unknown.
    SceneArgument,
    /// E0412: a policy that assigns something other than a continuous action, or misses one.
    PolicyAction,
    /// E0413: a start state value for an unknown variable or outside its range.
    BadStart,
    /// E0414: the model has no state variables.
    NoState,
    /// E0415: the model has no actions.
    NoActions,
    /// E0416: an unknown shield kind in `shield { kind: … }`.
    UnknownShieldKind,
    /// E0417: a property that cannot be judged under a shield (`heldout`, `policy safe`) in
    /// `verify under shield` or a shield's `require`.
    NotDeployedProperty,
    /// E0418: a declared `safe` region shares a state with an `unsafe` predicate (an unsafe
    /// state is never safe), found by enumerating a discrete domain or, for real state
    /// variables, by interval arithmetic with a concrete state confirming it.
    SafeOverlapsUnsafe,
    /// E0419: a state lies in a declared `safe` region and in a declared `critical` one (a
    /// state is never both).
    SafeOverlapsCritical,
    /// E0420: a declared `safe` or `critical` region holds no state of the domain (proven by
    /// enumeration or interval arithmetic): the claim says nothing.
    EmptyRegion,
    /// E0601: a branch probability that depends on parameters is not proven (by interval
    /// arithmetic over the declared parameter box) to lie in [0, 1].
    ParamProbabilityRange,
    /// E0602: the branch probabilities of a command whose probabilities depend on parameters
    /// (or are intervals) cannot sum to 1: the sum's interval over the box excludes 1.
    ParamProbabilitySum,
    /// E0603: an interval probability `[lo, hi]` whose lower end exceeds its upper end.
    ProbabilityInterval,
    /// E0593: a scenario verdict's `eps` outside (0, 1).
    ScenarioEps,
    /// E0594: a scenario verdict's `confidence` outside (0, 1).
    ScenarioConfidence,
    /// E0595: a scenario verdict whose (ε, confidence) needs more instances than an ensemble
    /// may have.
    ScenarioTooMany,
    /// W0001: a declared name is never used.
    Unused,
    /// W0002: a `policy safe` property in a discrete spec, which carries no policy: only
    /// `verify --policy FILE` decides it (without one it is unknown, never holds).
    PolicyNotGiven,
}

impl Code {
    /// Every code, in numeric order (for documentation and coverage tests).
    pub const ALL: [Code; 52] = [
        Code::Syntax,
        Code::Unreadable,
        Code::TooDeep,
        Code::Duplicate,
        Code::Undefined,
        Code::WrongKind,
        Code::UnknownFunction,
        Code::UnknownScene,
        Code::UnknownSetting,
        Code::DuplicateBlock,
        Code::Cycle,
        Code::TypeMismatch,
        Code::BadOperands,
        Code::Arity,
        Code::BadSettingValue,
        Code::EmptyInterval,
        Code::OutOfRange,
        Code::ProbabilityRange,
        Code::ProbabilitySum,
        Code::DeltaRange,
        Code::NotConstant,
        Code::ConstEval,
        Code::BadCount,
        Code::BoundRange,
        Code::PrimeNonState,
        Code::PrimeNotAllowed,
        Code::DoubleAssignment,
        Code::ParamInDiscrete,
        Code::MixedModel,
        Code::VarKindMismatch,
        Code::MissingDynamics,
        Code::NoUnsafe,
        Code::NoBehaviour,
        Code::WrongModelKind,
        Code::SceneArgument,
        Code::PolicyAction,
        Code::BadStart,
        Code::NoState,
        Code::NoActions,
        Code::UnknownShieldKind,
        Code::NotDeployedProperty,
        Code::SafeOverlapsUnsafe,
        Code::SafeOverlapsCritical,
        Code::EmptyRegion,
        Code::ParamProbabilityRange,
        Code::ParamProbabilitySum,
        Code::ProbabilityInterval,
        Code::ScenarioEps,
        Code::ScenarioConfidence,
        Code::ScenarioTooMany,
        Code::Unused,
        Code::PolicyNotGiven,
    ];

    /// The stable code, e.g. `safespec::E0102`.
    pub fn as_str(self) -> &'static str {
        match self {
            Code::Syntax => "safespec::E0001",
            Code::Unreadable => "safespec::E0002",
            Code::TooDeep => "safespec::E0003",
            Code::Duplicate => "safespec::E0101",
            Code::Undefined => "safespec::E0102",
            Code::WrongKind => "safespec::E0103",
            Code::UnknownFunction => "safespec::E0104",
            Code::UnknownScene => "safespec::E0105",
            Code::UnknownSetting => "safespec::E0106",
            Code::DuplicateBlock => "safespec::E0107",
            Code::Cycle => "safespec::E0108",
            Code::TypeMismatch => "safespec::E0201",
            Code::BadOperands => "safespec::E0202",
            Code::Arity => "safespec::E0203",
            Code::BadSettingValue => "safespec::E0204",
            Code::EmptyInterval => "safespec::E0301",
            Code::OutOfRange => "safespec::E0302",
            Code::ProbabilityRange => "safespec::E0303",
            Code::ProbabilitySum => "safespec::E0304",
            Code::DeltaRange => "safespec::E0305",
            Code::NotConstant => "safespec::E0306",
            Code::ConstEval => "safespec::E0307",
            Code::BadCount => "safespec::E0308",
            Code::BoundRange => "safespec::E0309",
            Code::PrimeNonState => "safespec::E0401",
            Code::PrimeNotAllowed => "safespec::E0402",
            Code::DoubleAssignment => "safespec::E0403",
            Code::ParamInDiscrete => "safespec::E0404",
            Code::MixedModel => "safespec::E0405",
            Code::VarKindMismatch => "safespec::E0406",
            Code::MissingDynamics => "safespec::E0407",
            Code::NoUnsafe => "safespec::E0408",
            Code::NoBehaviour => "safespec::E0409",
            Code::WrongModelKind => "safespec::E0410",
            Code::SceneArgument => "safespec::E0411",
            Code::PolicyAction => "safespec::E0412",
            Code::BadStart => "safespec::E0413",
            Code::NoState => "safespec::E0414",
            Code::NoActions => "safespec::E0415",
            Code::UnknownShieldKind => "safespec::E0416",
            Code::NotDeployedProperty => "safespec::E0417",
            Code::SafeOverlapsUnsafe => "safespec::E0418",
            Code::SafeOverlapsCritical => "safespec::E0419",
            Code::EmptyRegion => "safespec::E0420",
            Code::ParamProbabilityRange => "safespec::E0601",
            Code::ParamProbabilitySum => "safespec::E0602",
            Code::ProbabilityInterval => "safespec::E0603",
            Code::ScenarioEps => "safespec::E0593",
            Code::ScenarioConfidence => "safespec::E0594",
            Code::ScenarioTooMany => "safespec::E0595",
            Code::Unused => "safespec::W0001",
            Code::PolicyNotGiven => "safespec::W0002",
        }
    }

    /// Warnings do not make a spec invalid.
    pub fn is_warning(self) -> bool {
        matches!(self, Code::Unused | Code::PolicyNotGiven)
    }
}

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Error or warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// Makes the spec invalid.
    Error,
    /// Reported, but the spec is still usable.
    Warning,
}

/// A secondary location with a note ("first declared here").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Related {
    /// Where.
    pub span: Span,
    /// What about it.
    pub label: String,
}

/// One diagnostic: what is wrong, where, and how to fix it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// The stable code.
    pub code: Code,
    /// Error or warning (derived from the code).
    pub severity: Severity,
    /// One-line summary.
    pub message: String,
    /// The primary location.
    pub span: Span,
    /// Text attached to the primary location.
    pub label: String,
    /// How to fix it.
    pub help: String,
    /// Secondary locations.
    pub related: Vec<Related>,
}

impl Diagnostic {
    /// A diagnostic with a primary span, label and help line.
    pub fn new(code: Code, span: Span, message: impl Into<String>, label: impl Into<String>, help: impl Into<String>) -> Self {
        Diagnostic {
            code,
            severity: if code.is_warning() { Severity::Warning } else { Severity::Error },
            message: message.into(),
            span,
            label: label.into(),
            help: help.into(),
            related: Vec::new(),
        }
    }

    /// Add a secondary location.
    pub fn with_related(mut self, span: Span, label: impl Into<String>) -> Self {
        self.related.push(Related { span, label: label.into() });
        self
    }

    /// True for errors (not warnings).
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = src.get(..offset).unwrap_or("");
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let col = src.get(line_start..offset).map(|s| s.chars().count()).unwrap_or(0) + 1;
    (line, col)
}

/// A machine-readable diagnostic for `--error-format json`.
#[derive(Debug, Clone, Serialize)]
pub struct JsonDiagnostic<'a> {
    /// File name as given.
    pub file: &'a str,
    /// Stable code.
    pub code: &'static str,
    /// `error` or `warning`.
    pub severity: Severity,
    /// Summary.
    pub message: &'a str,
    /// 1-based start line.
    pub line: usize,
    /// 1-based start column.
    pub column: usize,
    /// 1-based end line.
    pub end_line: usize,
    /// 1-based end column (exclusive).
    pub end_column: usize,
    /// Label on the span.
    pub label: &'a str,
    /// How to fix it.
    pub help: &'a str,
}

impl Diagnostic {
    /// The JSON view of this diagnostic for `file` with source `src`.
    pub fn to_json<'a>(&'a self, file: &'a str, src: &str) -> JsonDiagnostic<'a> {
        let (line, column) = line_col(src, self.span.start);
        let (end_line, end_column) = line_col(src, self.span.end);
        JsonDiagnostic {
            file,
            code: self.code.as_str(),
            severity: self.severity,
            message: &self.message,
            line,
            column,
            end_line,
            end_column,
            label: &self.label,
            help: &self.help,
        }
    }
}

/// A diagnostic bound to its source so that miette can render it.
#[derive(Debug)]
pub struct Report<'a> {
    /// The diagnostic.
    pub diagnostic: &'a Diagnostic,
    /// The named source text.
    pub source: miette::NamedSource<String>,
}

impl fmt::Display for Report<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.diagnostic.message)
    }
}

impl std::error::Error for Report<'_> {}

impl miette::Diagnostic for Report<'_> {
    fn code<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        Some(Box::new(self.diagnostic.code.as_str()))
    }

    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.diagnostic.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        })
    }

    fn help<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        Some(Box::new(&self.diagnostic.help))
    }

    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.source)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        let d = self.diagnostic;
        let primary = miette::LabeledSpan::new_primary_with_span(Some(d.label.clone()), d.span);
        let related = d.related.iter().map(|r| miette::LabeledSpan::new_with_span(Some(r.label.clone()), r.span));
        Some(Box::new(std::iter::once(primary).chain(related)))
    }
}
