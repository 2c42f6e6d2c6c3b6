//! The compiled artifact: everything a robot runtime needs to answer safety queries, in one
//! versioned, content-hashed JSON file.
//!
//! An artifact binds a spec (by the SHA-256 of its canonical text) to its plausible parameter
//! set, its safety function (a sound one-step or invariant action table, an NP-SVM classifier
//! or a discrete shield), the policy parameters and provenance (tool version, seeds, hashes of the data it was built
//! from). No timestamps are stored: the same inputs give a byte-identical file.
//!
//! Integrity: the file must be exactly the canonical serialisation of its content, and
//! `content_sha256` is the SHA-256 of that serialisation with the hash field empty. So a changed
//! byte either breaks the JSON, changes a value (hash mismatch) or changes the layout
//! (non-canonical): every single-byte change is rejected on load.

use crate::svm::{Svm, SvmError, SvmFile};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// The `format` field of every artifact.
pub const FORMAT: &str = "safespec-artifact";

/// Schema version written and accepted by this crate.
pub const SCHEMA_VERSION: u32 = 1;

/// A closed range of a variable or parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// Variable or parameter name.
    pub name: String,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// Which spec the artifact was compiled from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecRef {
    /// The spec's name (`spec NAME`).
    pub name: String,
    /// `discrete` or `continuous`.
    pub kind: String,
    /// SHA-256 (hex) of the spec's canonical (formatted) text.
    pub canonical_sha256: String,
}

/// The spec's variables, in query order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variables {
    /// State variables with their declared ranges.
    pub states: Vec<Range>,
    /// Action variables with their declared ranges (discrete specs: none; actions are labels).
    pub actions: Vec<Range>,
}

/// A sound table of safe actions for specs with one action variable: the state box is cut into
/// a regular grid and each cell lists the action intervals proven safe for **every** state of
/// the closed cell and every parameter of the plausible set (or every ensemble instance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionTable {
    /// The ensemble verdict rule the table was proven under (`all`, `sound`, `fraction >= f`).
    pub verdict: String,
    /// True when the intervals hold for the whole plausible box (not only for instances).
    pub over_box: bool,
    /// Cells per state axis (row-major, first state variable slowest).
    pub cells_per_axis: Vec<u32>,
    /// Per cell, disjoint sorted closed intervals `[lo, hi]` of safe actions.
    pub cells: Vec<Vec<[f64; 2]>>,
}

/// A sound *invariant* action table for specs with one action variable: the state box is cut
/// into a regular grid with faces ([`crate::grid`]), and each element lists action intervals
/// that keep **every** state of the closed element, for every parameter of the plausible box,
/// inside the table's set — the union of the elements that list at least one interval. A
/// controller that only ever picks listed actions therefore stays in the set forever, and the
/// set holds no unsafe state: safety over an unbounded horizon, not one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InvariantTable {
    /// Interval cells per state axis; each axis also has its two faces, so `n + 2` elements.
    pub cells_per_axis: Vec<u32>,
    /// Per element (the first state variable varies fastest; on each axis element 0 is the
    /// face `lo`, `1..=n` the interval cells, `n + 1` the face `hi`), disjoint sorted closed
    /// intervals of actions that keep the element in the set. Empty: not in the set.
    pub elements: Vec<Vec<[f64; 2]>>,
}

/// One row of a discrete shield.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShieldRow {
    /// Values of the state variables, in [`Variables::states`] order.
    pub state: Vec<i64>,
    /// Indices into [`Shield::actions`] of the allowed actions, sorted.
    pub allowed: Vec<u32>,
}

/// A discrete shield: the allowed actions of every reachable state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shield {
    /// Which shield (`most_permissive`, `goal_preserving`, ...).
    pub name: String,
    /// The bound on `Pmax(F unsafe)` it was chosen to meet.
    pub bound: f64,
    /// Where the bound came from: `--bound`, `shield block`, `verify property` or `delta
    /// fallback`. Absent in artifacts written before it was recorded (so they keep their
    /// bytes and load unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bound_source: Option<String>,
    /// Verified upper bound of the worst-case `Pmax(F unsafe)` under the shield.
    pub worst_pmax_unsafe: f64,
    /// Action labels.
    pub actions: Vec<String>,
    /// One row per reachable state, sorted by state.
    pub states: Vec<ShieldRow>,
    /// The policy deployed with the shield (tabular or randomised), when one was compiled in
    /// (`compile SPEC --policy FILE`); every action it may take is allowed by the shield.
    /// Absent in artifacts without one (so older artifacts load unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<TablePolicy>,
    /// Parametric specs: the robust semantics the shield's guarantee was proven in
    /// (`uncoupled`: every state–action distribution anywhere in its hull over the artifact's
    /// `plausible` box, so the guarantee holds for every parameter value in it). Absent for
    /// specs without parameters in their probabilities (so older artifacts load unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<String>,
}

/// A stationary policy over a discrete spec's states: per state, the actions it takes with
/// their probabilities (one action with probability 1 for a deterministic policy). States
/// without a row are left to the caller (any action the shield allows).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TablePolicy {
    /// One row per state it decides, sorted by state.
    pub rows: Vec<PolicyRow>,
}

/// One state's decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyRow {
    /// Values of the state variables, in [`Variables::states`] order.
    pub state: Vec<i64>,
    /// Indices into [`Shield::actions`], sorted, each allowed by the shield's row of the state.
    pub actions: Vec<u32>,
    /// Probability of each action (positive, summing to 1 within 1e-9).
    pub probabilities: Vec<f64>,
}

/// The safety function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Safety {
    /// Sound one-step safe-action table (continuous specs with one action).
    Table(ActionTable),
    /// Sound invariant action table (continuous specs with one action): safe forever.
    Invariant(InvariantTable),
    /// Neyman-Pearson SVM over the state variables followed by the action variables.
    Classifier {
        /// The model file (itself checksummed).
        model: Box<SvmFile>,
    },
    /// Discrete shield.
    Shield(Shield),
}

/// Policy parameters and the action the policy takes at each declared start state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    /// Parameter names.
    pub theta_names: Vec<String>,
    /// Parameter values.
    pub theta: Vec<f64>,
}

/// One input the artifact was built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataRef {
    /// What it is (`observations`, `classifier`, `policy`).
    pub role: String,
    /// The path as given.
    pub file: String,
    /// SHA-256 (hex) of its bytes.
    pub sha256: String,
}

/// How the artifact was made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// `safespec X.Y.Z`.
    pub tool: String,
    /// The seed of every random choice (the spec's ensemble seed).
    pub seed: u64,
    /// Input files with their hashes.
    pub data: Vec<DataRef>,
}

/// The artifact's content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Artifact {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The spec it was compiled from.
    pub spec: SpecRef,
    /// Variables in query order.
    pub variables: Variables,
    /// Plausible parameter set (a box; after pruning by observations).
    pub plausible: Vec<Range>,
    /// The safety function.
    pub safety: Safety,
    /// The policy, if the spec has one.
    pub policy: Option<Policy>,
    /// Provenance.
    pub provenance: Provenance,
    /// SHA-256 (hex) of the canonical serialisation with this field empty.
    pub content_sha256: String,
}

/// Why an artifact was rejected. Each kind has a stable code (see [`ArtifactError::code`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ArtifactError {
    /// Not JSON at all (with the 1-based line and column serde reported).
    Json {
        /// Parser message.
        message: String,
        /// Line.
        line: usize,
        /// Column.
        column: usize,
    },
    /// `format` is not [`FORMAT`].
    Format(String),
    /// `schema_version` is not [`SCHEMA_VERSION`].
    SchemaVersion(u64),
    /// A field is missing, unknown or of the wrong type.
    Shape(String),
    /// The content hash does not match the content.
    HashMismatch {
        /// Hash stored in the file.
        stored: String,
        /// Hash of the content as read.
        computed: String,
    },
    /// The bytes are not the canonical serialisation (edited by hand or by a tool).
    NotCanonical {
        /// 1-based line of the first differing byte.
        line: usize,
        /// 1-based column.
        column: usize,
    },
    /// The content is inconsistent (shapes, ranges, non-finite numbers).
    Invalid(String),
    /// The embedded classifier is invalid.
    Classifier(SvmError),
    /// The signature is not a signature file (or 64 raw bytes); see [`crate::signed`].
    SignatureMalformed(String),
    /// The public key is not a public key file (or 32 raw bytes of an Ed25519 key).
    PublicKeyMalformed(String),
    /// The signature does not verify: the artifact's bytes were changed after signing, the
    /// signature was forged or damaged, or another key signed it.
    SignatureInvalid,
}

impl ArtifactError {
    /// Stable code of the error kind.
    pub fn code(&self) -> &'static str {
        match self {
            ArtifactError::Json { .. } => "safespec::A0001",
            ArtifactError::Format(_) => "safespec::A0002",
            ArtifactError::SchemaVersion(_) => "safespec::A0003",
            ArtifactError::Shape(_) => "safespec::A0004",
            ArtifactError::HashMismatch { .. } => "safespec::A0005",
            ArtifactError::NotCanonical { .. } => "safespec::A0006",
            ArtifactError::Invalid(_) => "safespec::A0007",
            ArtifactError::Classifier(_) => "safespec::A0008",
            ArtifactError::SignatureMalformed(_) => "safespec::A0009",
            ArtifactError::PublicKeyMalformed(_) => "safespec::A0010",
            ArtifactError::SignatureInvalid => "safespec::A0011",
        }
    }

    /// How to fix it, in one line.
    pub fn help(&self) -> &'static str {
        match self {
            ArtifactError::SchemaVersion(_) => "recompile the artifact with this safespec version (`safespec compile`)",
            ArtifactError::HashMismatch { .. } | ArtifactError::NotCanonical { .. } => {
                "the artifact was modified after `safespec compile`; recompile it instead of editing it"
            }
            ArtifactError::SignatureMalformed(_) => {
                "use the `.sig` file that `safespec verify SPEC --artifact A --sign KEY` wrote for this artifact"
            }
            ArtifactError::PublicKeyMalformed(_) => {
                "use the `safespec.pub` file written by `safespec keygen` (never the secret `safespec.key`)"
            }
            ArtifactError::SignatureInvalid => {
                "load only artifacts that passed `safespec verify --sign` with the matching key; re-run the gate to sign this one"
            }
            _ => "regenerate the artifact with `safespec compile`",
        }
    }
}

impl std::fmt::Display for ArtifactError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ArtifactError::Json { message, line, column } => write!(f, "not a JSON artifact at line {line}, column {column}: {message}"),
            ArtifactError::Format(s) => write!(f, "format is `{s}`, expected `{FORMAT}`"),
            ArtifactError::SchemaVersion(v) => {
                write!(f, "schema version {v} is not supported (this runtime reads version {SCHEMA_VERSION})")
            }
            ArtifactError::Shape(s) => write!(f, "malformed artifact: {s}"),
            ArtifactError::HashMismatch { stored, computed } => {
                write!(f, "content hash mismatch: the file says {stored}, its content hashes to {computed}")
            }
            ArtifactError::NotCanonical { line, column } => {
                write!(f, "the bytes differ from the canonical serialisation at line {line}, column {column}")
            }
            ArtifactError::Invalid(s) => write!(f, "inconsistent artifact: {s}"),
            ArtifactError::Classifier(e) => write!(f, "embedded classifier: {e}"),
            ArtifactError::SignatureMalformed(s) => write!(f, "malformed signature: {s}"),
            ArtifactError::PublicKeyMalformed(s) => write!(f, "malformed public key: {s}"),
            ArtifactError::SignatureInvalid => {
                write!(
                    f,
                    "the signature does not match the artifact's bytes under this public key (modified, forged or signed by another key)"
                )
            }
        }
    }
}

impl std::error::Error for ArtifactError {}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

fn pretty<T: Serialize>(v: &T) -> Result<String, ArtifactError> {
    let mut s = serde_json::to_string_pretty(v).map_err(|e| ArtifactError::Invalid(format!("cannot serialise: {e}")))?;
    s.push('\n');
    Ok(s)
}

impl Artifact {
    /// The hash of the content (the canonical text with `content_sha256` empty).
    pub fn compute_hash(&self) -> Result<String, ArtifactError> {
        let mut blank = self.clone();
        blank.content_sha256 = String::new();
        Ok(sha256_hex(pretty(&blank)?.as_bytes()))
    }

    /// Validate, stamp format, version and hash, and return the canonical file text.
    pub fn seal(&mut self) -> Result<String, ArtifactError> {
        self.format = FORMAT.into();
        self.schema_version = SCHEMA_VERSION;
        self.validate()?;
        self.content_sha256 = self.compute_hash()?;
        pretty(self)
    }

    /// Parse and verify an artifact file: JSON, format, schema version, shape, canonical bytes,
    /// content hash, then consistency.
    pub fn from_json(text: &str) -> Result<Artifact, ArtifactError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ArtifactError::Json { message: e.to_string(), line: e.line(), column: e.column() })?;
        match value.get("format").and_then(serde_json::Value::as_str) {
            Some(FORMAT) => {}
            Some(other) => return Err(ArtifactError::Format(other.into())),
            None => return Err(ArtifactError::Shape("missing string field `format`".into())),
        }
        match value.get("schema_version").and_then(serde_json::Value::as_u64) {
            Some(v) if v == u64::from(SCHEMA_VERSION) => {}
            Some(v) => return Err(ArtifactError::SchemaVersion(v)),
            None => return Err(ArtifactError::Shape("missing integer field `schema_version`".into())),
        }
        let art: Artifact = serde_json::from_value(value).map_err(|e| ArtifactError::Shape(e.to_string()))?;
        let computed = art.compute_hash()?;
        if computed != art.content_sha256 {
            return Err(ArtifactError::HashMismatch { stored: art.content_sha256.clone(), computed });
        }
        let canonical = pretty(&art)?;
        if canonical != text {
            let (line, column) = first_difference(&canonical, text);
            return Err(ArtifactError::NotCanonical { line, column });
        }
        art.validate()?;
        Ok(art)
    }

    /// Consistency of the content: finite numbers, ordered ranges, table and shield shapes, a
    /// valid classifier.
    pub fn validate(&self) -> Result<(), ArtifactError> {
        let bad = |m: String| Err(ArtifactError::Invalid(m));
        for r in self.variables.states.iter().chain(&self.variables.actions).chain(&self.plausible) {
            if !(r.lo.is_finite() && r.hi.is_finite() && r.lo <= r.hi) {
                return bad(format!("range of `{}` is [{}, {}]", r.name, r.lo, r.hi));
            }
        }
        if self.spec.kind != "discrete" && self.spec.kind != "continuous" {
            return bad(format!("spec kind `{}` is neither `discrete` nor `continuous`", self.spec.kind));
        }
        if let Some(p) = &self.policy {
            if p.theta.len() != p.theta_names.len() || !p.theta.iter().all(|v| v.is_finite()) {
                return bad("policy parameters must be finite, one per name".into());
            }
        }
        match &self.safety {
            Safety::Table(t) => self.validate_table(t),
            Safety::Invariant(t) => self.validate_invariant(t),
            Safety::Classifier { model } => {
                let svm = Svm::from_file((**model).clone()).map_err(ArtifactError::Classifier)?;
                let want = self.variables.states.len() + self.variables.actions.len();
                if svm.dim() != want {
                    return bad(format!("the classifier has {} features, the spec {want} state and action variables", svm.dim()));
                }
                Ok(())
            }
            Safety::Shield(s) => {
                let n = self.variables.states.len();
                let mut prev: Option<&Vec<i64>> = None;
                for row in &s.states {
                    if row.state.len() != n {
                        return bad(format!("a shield row has {} state values, the spec {n} state variables", row.state.len()));
                    }
                    if prev.is_some_and(|p| p >= &row.state) {
                        return bad("shield rows must be sorted by state without duplicates".into());
                    }
                    if !row.allowed.windows(2).all(|w| matches!(w, [a, b] if a < b))
                        || row.allowed.iter().any(|a| usize::try_from(*a).map_or(true, |a| a >= s.actions.len()))
                    {
                        return bad("shield actions must be sorted indices into `actions`".into());
                    }
                    prev = Some(&row.state);
                }
                if !(s.bound.is_finite() && s.worst_pmax_unsafe.is_finite()) {
                    return bad("shield bound and worst case must be finite".into());
                }
                match &s.policy {
                    Some(p) => validate_policy(s, p, n),
                    None => Ok(()),
                }
            }
        }
    }

    fn validate_invariant(&self, t: &InvariantTable) -> Result<(), ArtifactError> {
        let bad = |m: String| Err(ArtifactError::Invalid(m));
        let [action] = self.variables.actions.as_slice() else {
            return bad("an invariant table needs exactly one action variable".into());
        };
        if t.cells_per_axis.len() != self.variables.states.len() || t.cells_per_axis.contains(&0) {
            return bad("an invariant table needs a positive cell count per state variable".into());
        }
        let total =
            t.cells_per_axis.iter().try_fold(1usize, |acc, n| usize::try_from(*n).ok().and_then(|n| acc.checked_mul(n.checked_add(2)?)));
        if total != Some(t.elements.len()) {
            return bad(format!("the invariant table has {} elements, its axes (cells and faces) need {total:?}", t.elements.len()));
        }
        for element in &t.elements {
            let mut last = f64::NEG_INFINITY;
            for [lo, hi] in element {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi && *lo > last) {
                    return bad("invariant table intervals must be finite, ordered and disjoint".into());
                }
                if *lo < action.lo || *hi > action.hi {
                    return bad(format!("the invariant table's interval [{lo}, {hi}] leaves the range of `{}`", action.name));
                }
                last = *hi;
            }
        }
        Ok(())
    }

    fn validate_table(&self, t: &ActionTable) -> Result<(), ArtifactError> {
        let bad = |m: String| Err(ArtifactError::Invalid(m));
        if self.variables.actions.len() != 1 {
            return bad("an action table needs exactly one action variable".into());
        }
        if t.cells_per_axis.len() != self.variables.states.len() || t.cells_per_axis.contains(&0) {
            return bad("an action table needs a positive cell count per state variable".into());
        }
        let total = t.cells_per_axis.iter().try_fold(1usize, |acc, n| usize::try_from(*n).ok().and_then(|n| acc.checked_mul(n)));
        if total != Some(t.cells.len()) {
            return bad(format!("the action table has {} cells, its axes need {total:?}", t.cells.len()));
        }
        for cell in &t.cells {
            let mut last = f64::NEG_INFINITY;
            for [lo, hi] in cell {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi && *lo > last) {
                    return bad("action table intervals must be finite, ordered and disjoint".into());
                }
                last = *hi;
            }
        }
        Ok(())
    }
}

/// A shield's policy: rows sorted and unique, for states the shield has, taking only actions
/// the shield allows there, with probabilities that form a distribution.
fn validate_policy(s: &Shield, p: &TablePolicy, n: usize) -> Result<(), ArtifactError> {
    let bad = |m: String| Err(ArtifactError::Invalid(m));
    let mut prev: Option<&Vec<i64>> = None;
    for row in &p.rows {
        if row.state.len() != n {
            return bad(format!("a policy row has {} state values, the spec {n} state variables", row.state.len()));
        }
        if prev.is_some_and(|q| q >= &row.state) {
            return bad("policy rows must be sorted by state without duplicates".into());
        }
        prev = Some(&row.state);
        let Ok(k) = s.states.binary_search_by(|r| r.state.cmp(&row.state)) else {
            return bad(format!("the policy decides state {:?}, which the shield has no row for", row.state));
        };
        let allowed = s.states.get(k).map_or(&[][..], |r| r.allowed.as_slice());
        if row.actions.is_empty()
            || row.actions.len() != row.probabilities.len()
            || !row.actions.windows(2).all(|w| matches!(w, [a, b] if a < b))
        {
            return bad(format!("the policy row of state {:?} needs sorted actions, one probability each", row.state));
        }
        if let Some(a) = row.actions.iter().find(|a| !allowed.contains(a)) {
            let label = usize::try_from(*a).ok().and_then(|i| s.actions.get(i)).map_or("?", String::as_str);
            return bad(format!("the policy takes `{label}` in state {:?}, which the shield does not allow", row.state));
        }
        let sum: f64 = row.probabilities.iter().sum();
        if row.probabilities.iter().any(|q| !(q.is_finite() && *q > 0.0 && *q <= 1.0)) || (sum - 1.0).abs() > 1e-9 {
            return bad(format!("the policy's probabilities in state {:?} are not a distribution", row.state));
        }
    }
    Ok(())
}

fn first_difference(a: &str, b: &str) -> (usize, usize) {
    let (mut line, mut column) = (1, 1);
    for (x, y) in a.chars().zip(b.chars()) {
        if x != y {
            return (line, column);
        }
        if x == '\n' {
            line += 1;
            column = 1;
        } else {
            column += 1;
        }
    }
    (line, column)
}
