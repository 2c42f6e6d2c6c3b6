//! The shield a deployment uses, as the spec states it: its bound on the worst-case
//! `P(F unsafe)` and where that bound came from (never a silent fallback), its kind, and the
//! properties of the deployed system (`verify under shield { … }` and the shield block's
//! `require`), judged on the model restricted to the shield (and to a policy, when one is
//! given) rather than on the open model.

use crate::discrete::written_formula;
use crate::error::{Error, Result};
use crate::spec::Spec;
use safespec_compiler::mdp::{self, Mdp, PropertyIr};
use safespec_lang::model::ShieldKind;
use safespec_verifier::check::{self, PropertyResult};
use safespec_verifier::classes::{self, Classification, ShieldReport};
use safespec_verifier::policy::{self, PolicyTable};
use safespec_verifier::solve::SolveOptions;
use serde::{Serialize, Serializer};

/// Where the shield bound came from, most authoritative first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundSource {
    /// `--bound` on the command line.
    Flag,
    /// `bound: b` in the spec's `shield { … }` block.
    ShieldBlock,
    /// The spec's first `Pmax(F unsafe) <= b` property of the open model.
    VerifyProperty,
    /// None of the above: the spec's negligible-effect threshold δ.
    DeltaFallback,
}

impl BoundSource {
    /// How reports name it: `--bound`, `shield block`, `verify property`, `delta fallback`.
    pub fn as_str(self) -> &'static str {
        match self {
            BoundSource::Flag => "--bound",
            BoundSource::ShieldBlock => "shield block",
            BoundSource::VerifyProperty => "verify property",
            BoundSource::DeltaFallback => "delta fallback",
        }
    }
}

impl Serialize for BoundSource {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// The bound on the worst-case `P(F unsafe)` a shield is held to, with its source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShieldBound {
    /// The bound.
    pub value: f64,
    /// Where it came from.
    pub source: BoundSource,
}

impl ShieldBound {
    /// `0.05 (shield block)`, as text reports write it.
    pub fn describe(&self) -> String {
        format!("{} ({})", self.value, self.source.as_str())
    }
}

/// The shield bound of `spec`: `flag` (`--bound`), else the shield block's `bound`, else the
/// first `Pmax(F unsafe) <= b` of `props` (lowered on the MDP whose unsafe states are
/// `unsafe_set`), else δ; each with its source.
pub fn bound_of(spec: &Spec, props: &[PropertyIr], unsafe_set: &[bool], flag: Option<f64>) -> ShieldBound {
    if let Some(value) = flag {
        return ShieldBound { value, source: BoundSource::Flag };
    }
    if let Some(value) = spec.model.shield.as_ref().and_then(|s| s.bound) {
        return ShieldBound { value, source: BoundSource::ShieldBlock };
    }
    match classes::unsafe_bound(props, unsafe_set) {
        Some(value) => ShieldBound { value, source: BoundSource::VerifyProperty },
        None => ShieldBound { value: spec.model.delta, source: BoundSource::DeltaFallback },
    }
}

/// The system a property was judged on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum System {
    /// The model as given: every action available.
    Open,
    /// The model restricted to the shield: the worst (`Pmax`) or best (`Pmin`) case over
    /// every policy the shield allows.
    UnderShield,
    /// The chain the policy induces on the shielded model.
    UnderShieldPolicy,
}

impl System {
    /// `open model`, `under shield`, `under shield + policy`.
    pub fn as_str(self) -> &'static str {
        match self {
            System::Open => "open model",
            System::UnderShield => "under shield",
            System::UnderShieldPolicy => "under shield + policy",
        }
    }
}

impl Serialize for System {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// The shield the spec asks for among `c`'s candidates: the one of its `kind` when it meets
/// the bound, else (no kind given) the recommended one; `None` when no such shield meets it.
pub fn choose(c: &Classification, kind: Option<ShieldKind>) -> Option<&ShieldReport> {
    match kind {
        None => classes::recommended(c),
        Some(k) => c.shields.iter().find(|s| s.name == k.name() && s.meets_bound),
    }
}

/// The kind the spec asks for, as reports name it (`recommended` when none is given).
pub fn kind_name(kind: Option<ShieldKind>) -> &'static str {
    kind.map_or("recommended", ShieldKind::name)
}

/// The deployed-system properties of `spec` lowered on `m`: `verify under shield { … }`, then
/// the shield block's `require`, in source order.
pub fn deployed_properties(spec: &Spec, m: &Mdp) -> Result<Vec<PropertyIr>> {
    let mut model = spec.model.clone();
    model.properties = spec.model.deployed_properties.clone();
    if let Some(s) = &spec.model.shield {
        model.properties.extend(s.require.iter().cloned());
    }
    if model.properties.is_empty() {
        return Ok(Vec::new());
    }
    mdp::lower_properties(&model, m).map_err(|e| Error::input(format!("{}: {e}", spec.file)))
}

/// Names of the shield block's `require` properties (so reports can mark them).
pub fn required_names(spec: &Spec) -> Vec<String> {
    spec.model.shield.as_ref().map(|s| s.require.iter().map(|p| p.name.clone()).collect()).unwrap_or_default()
}

/// The deployed system: `m` restricted to the choices in `allowed`, and then to `policy`'s
/// choices when given. A policy choosing an action the shield blocks is an input error
/// (`safespec::E0600`).
pub fn deployed_model(spec: &Spec, m: &Mdp, allowed: &[bool], policy: Option<(&str, &PolicyTable)>) -> Result<(Mdp, System)> {
    let (sub, _) = m.restrict(allowed);
    match policy {
        None => Ok((sub, System::UnderShield)),
        Some((path, table)) => {
            let (induced, _) = policy::induce(&sub, table).map_err(|e| Error::PolicyOutsideShield {
                file: spec.file.clone(),
                policy: path.to_string(),
                message: e.to_string(),
            })?;
            Ok((induced, System::UnderShieldPolicy))
        }
    }
}

/// Check deployed properties on the deployed model `d` (same states as the spec's MDP), each
/// result's formula as written in the spec.
pub fn check_deployed(spec: &Spec, d: &Mdp, props: &[PropertyIr], opts: &SolveOptions) -> Vec<PropertyResult> {
    let mut results = check::check_properties(d, props, opts);
    for (r, p) in results.iter_mut().zip(props) {
        if let Some(f) = written_formula(spec, p) {
            r.formula = f;
        }
    }
    results
}

/// The properties judged on the deployed system, with the shield and the bound they were
/// judged under.
#[derive(Debug, Clone, Serialize)]
pub struct DeployedReport {
    /// `under shield` or `under shield + policy`.
    pub system: System,
    /// The shield's name (`goal_preserving`, …), or `null` when no shield meets the bound
    /// (then every property is undecided).
    pub shield: Option<String>,
    /// The kind the spec asked for (`recommended` when it names none).
    pub kind: &'static str,
    /// The bound the shield was chosen for, and where it came from.
    pub bound: ShieldBound,
    /// The names of the properties that are the shield block's `require`.
    pub required: Vec<String>,
    /// One result per property.
    pub properties: Vec<PropertyResult>,
}

/// Deployed properties that cannot be judged because no shield meets the bound: each
/// undecided, saying why.
pub fn unjudged(props: &[PropertyIr], spec: &Spec, bound: &ShieldBound) -> Vec<PropertyResult> {
    props
        .iter()
        .map(|p| PropertyResult {
            name: p.name.clone(),
            holds: None,
            quantity: None,
            exact: None,
            formula: written_formula(spec, p).unwrap_or_default(),
            note: Some(format!("no shield meets the bound {}: there is no deployed system to judge", bound.describe())),
            millis: 0.0,
        })
        .collect()
}
