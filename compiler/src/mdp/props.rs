//! Verification properties of a discrete model lowered to state sets on an explicit MDP, so
//! the verifier never needs the spec's expressions.

use super::expr::compile_bool;
use super::{BuildError, Mdp};
use safespec_lang::ast::{Cmp, Opt, Span};
use safespec_lang::model::{Expr, Model, Path, PropertyKind};

/// Maximum or minimum over schedulers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OptDir {
    /// Supremum over schedulers.
    Max,
    /// Infimum over schedulers.
    Min,
}

/// A comparison `value REL bound`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `==`
    Eq,
}

impl Relation {
    /// The operator as written.
    pub fn as_str(self) -> &'static str {
        match self {
            Relation::Lt => "<",
            Relation::Le => "<=",
            Relation::Gt => ">",
            Relation::Ge => ">=",
            Relation::Eq => "==",
        }
    }
}

/// What is measured.
#[derive(Debug, Clone, PartialEq)]
pub enum Objective {
    /// Probability of `stay U target` (`stay = None` means `true`, i.e. `F target`), within
    /// `steps` steps when bounded.
    Reach {
        /// States that must hold until the target (`None`: all).
        stay: Option<Vec<bool>>,
        /// Target states.
        target: Vec<bool>,
        /// Step bound.
        steps: Option<u32>,
    },
    /// Expected accumulated reward until reaching the target.
    Reward {
        /// Index into [`Mdp::rewards`].
        reward: usize,
        /// Target states.
        target: Vec<bool>,
    },
}

/// The kind of a lowered property.
#[derive(Debug, Clone, PartialEq)]
pub enum PropertyKindIr {
    /// A quantitative property with a bound.
    Bounded {
        /// Max or min over schedulers.
        opt: OptDir,
        /// The quantity.
        objective: Objective,
        /// Comparison with the bound.
        relation: Relation,
        /// The bound.
        bound: f64,
    },
    /// `policy safe`: needs a policy to check.
    PolicySafe {
        /// Step horizon, if any.
        horizon: Option<u32>,
    },
    /// Not checkable on a discrete MDP (held-out checks), with the reason.
    NotApplicable(String),
}

/// A property lowered for the verifier.
#[derive(Debug, Clone, PartialEq)]
pub struct PropertyIr {
    /// The property's name.
    pub name: String,
    /// What to check.
    pub kind: PropertyKindIr,
    /// Where it was written.
    pub span: Span,
}

/// Evaluate a boolean state expression on every state of `mdp`.
pub fn state_set(mdp: &Mdp, expr: &Expr) -> Result<Vec<bool>, BuildError> {
    let f = compile_bool(expr)?;
    let mut vals = vec![0i64; mdp.layout.vars.len()];
    (0..mdp.num_states())
        .map(|s| {
            mdp.layout.decode_into(mdp.code(s), &mut vals);
            f(&vals).map_err(|error| BuildError::Eval { error, state: mdp.layout.show(&vals) })
        })
        .collect()
}

fn relation(c: Cmp) -> Relation {
    match c {
        Cmp::Lt => Relation::Lt,
        Cmp::Le => Relation::Le,
        Cmp::Gt => Relation::Gt,
        Cmp::Ge => Relation::Ge,
        Cmp::Eq => Relation::Eq,
    }
}

fn opt_dir(o: Opt) -> OptDir {
    match o {
        Opt::Max => OptDir::Max,
        Opt::Min => OptDir::Min,
    }
}

/// Lower every verification property of `model` onto `mdp` (built from the same model).
pub fn lower_properties(model: &Model, mdp: &Mdp) -> Result<Vec<PropertyIr>, BuildError> {
    let mut out = Vec::new();
    for p in &model.properties {
        let kind = match &p.kind {
            PropertyKind::Prob { opt, path, cmp, bound } => {
                let objective = match path {
                    Path::Eventually { bound: steps, target } => {
                        Objective::Reach { stay: None, target: state_set(mdp, target)?, steps: *steps }
                    }
                    Path::Until { stay, target } => {
                        Objective::Reach { stay: Some(state_set(mdp, stay)?), target: state_set(mdp, target)?, steps: None }
                    }
                };
                PropertyKindIr::Bounded { opt: opt_dir(*opt), objective, relation: relation(*cmp), bound: *bound }
            }
            PropertyKind::Reward { opt, reward, target, cmp, bound } => {
                let name = model.rewards.get(*reward).map(|r| r.name.clone().unwrap_or_else(|| format!("reward_{}", reward + 1)));
                let idx = mdp.rewards.iter().position(|r| Some(&r.name) == name.as_ref());
                match idx {
                    Some(i) => PropertyKindIr::Bounded {
                        opt: opt_dir(*opt),
                        objective: Objective::Reward { reward: i, target: state_set(mdp, target)? },
                        relation: relation(*cmp),
                        bound: *bound,
                    },
                    None => PropertyKindIr::NotApplicable(
                        "expression rewards are not supported on explicit MDPs; use a reward { … } structure".into(),
                    ),
                }
            }
            PropertyKind::Heldout { .. } => PropertyKindIr::NotApplicable("held-out checks apply to learned safety functions".into()),
            PropertyKind::PolicySafe { horizon } => PropertyKindIr::PolicySafe { horizon: *horizon },
            PropertyKind::PolicySafeForever => {
                PropertyKindIr::NotApplicable("`horizon inf` applies to continuous models (the checker refuses it here)".into())
            }
        };
        out.push(PropertyIr { name: p.name.clone(), kind, span: p.span });
    }
    Ok(out)
}
