//! The `shield { … }` block and `verify under shield { … }`: the shield a deployment uses
//! (its bound, its kind) and the properties judged on the deployed system.

use super::{Checker, PredKind};
use crate::ast::{self, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use crate::suggest::suggest_or;

/// A `shield` block checked up to its `require` properties, which are checked with the
/// other properties (they share one name space).
pub(super) struct ShieldHead<'s> {
    pub bound: Option<f64>,
    pub kind: Option<ShieldKind>,
    pub require: Vec<&'s ast::Property>,
    pub span: Span,
}

impl<'a> Checker<'a> {
    /// The `shield` block's bound and kind; its `require` properties are returned unchecked.
    pub(super) fn shield_head<'s>(&mut self, items: &'s [ast::ShieldItem], span: Span) -> Option<ShieldHead<'s>> {
        let head = Span::new(span.start, span.start + "shield".len().min(span.len()));
        if self.kind == ModelKind::Continuous {
            self.error(
                Code::WrongModelKind,
                head,
                "a `shield` block needs a discrete model",
                "shield block in a continuous model",
                "continuous specs ship a sound action table or an NP-SVM; their safety is stated with `unsafe` and `heldout fn == 0`",
            );
            return None;
        }
        let mut out = ShieldHead { bound: None, kind: None, require: Vec::new(), span };
        let (mut bound_at, mut kind_at): (Option<Span>, Option<Span>) = (None, None);
        for it in items {
            match it {
                ast::ShieldItem::Bound { value, span } => {
                    if self.once(&mut bound_at, *span, "bound") {
                        out.bound = self.shield_bound(value);
                    }
                }
                ast::ShieldItem::Kind { name, span } => {
                    if !self.once(&mut kind_at, *span, "kind") {
                        continue;
                    }
                    match ShieldKind::from_name(&name.name) {
                        Some(k) => {
                            let needs_goal = matches!(k, ShieldKind::GoalPreserving | ShieldKind::Best);
                            if needs_goal && !self.preds.iter().any(|p| p.0 == PredKind::Goal) {
                                self.error(
                                    Code::Undefined,
                                    name.span,
                                    format!("shield kind `{}` needs a goal but the spec declares none", name.name),
                                    "no goal to preserve",
                                    "add `goal NAME: predicate`, or choose `most_permissive`",
                                );
                            } else {
                                out.kind = Some(k);
                            }
                        }
                        None => {
                            let kinds = ShieldKind::ALL.map(ShieldKind::name);
                            let help = suggest_or(&name.name, kinds.iter().copied(), || {
                                format!("the shield kinds are {}", kinds.map(|k| format!("`{k}`")).join(", "))
                            });
                            self.error(
                                Code::UnknownShieldKind,
                                name.span,
                                format!("unknown shield kind `{}`", name.name),
                                "not a shield kind",
                                help,
                            );
                        }
                    }
                }
                ast::ShieldItem::Require { property, .. } => {
                    if self.deployable(property, "a shield's `require`") {
                        out.require.push(property.as_ref());
                    }
                }
            }
        }
        Some(out)
    }

    /// `verify under shield { … }`: the properties that can be judged on the deployed system
    /// (the others are reported); none in a continuous model (reported).
    pub(super) fn deployed_head<'s>(&mut self, props: &'s [ast::Property], span: Span) -> Vec<&'s ast::Property> {
        if self.kind == ModelKind::Continuous {
            let head = Span::new(span.start, span.start + "verify".len().min(span.len()));
            self.error(
                Code::WrongModelKind,
                head,
                "`verify under shield` needs a discrete model",
                "deployed-system properties in a continuous model",
                "continuous specs check `heldout fn == 0` and `policy safe` in a plain `verify { … }`",
            );
            return Vec::new();
        }
        props.iter().filter(|p| self.deployable(p, "`verify under shield`")).collect()
    }

    /// Whether `p` is a property of a system (a probability or an expected reward); held-out
    /// and policy checks are reported (E0417).
    fn deployable(&mut self, p: &ast::Property, place: &str) -> bool {
        match p.kind {
            ast::PropertyKind::Prob { .. } | ast::PropertyKind::Reward { .. } => true,
            ast::PropertyKind::Heldout { .. } | ast::PropertyKind::PolicySafe { .. } => {
                let what = if matches!(p.kind, ast::PropertyKind::Heldout { .. }) { "`heldout fn`" } else { "`policy safe`" };
                self.error(
                    Code::NotDeployedProperty,
                    p.span,
                    format!("{what} is not a property of the deployed system and cannot appear in {place}"),
                    "not judged under a shield",
                    "write Pmax/Pmin or Rmax/Rmin properties here; put other checks in `verify { … }`",
                );
                false
            }
        }
    }

    /// `bound: b`: a constant probability.
    fn shield_bound(&mut self, value: &ast::Expr) -> Option<f64> {
        let b = self.const_real(value, "a shield bound")?;
        if !(0.0..=1.0).contains(&b) {
            self.error(
                Code::BoundRange,
                value.span,
                format!("shield bound {b} is outside [0, 1]"),
                "not a probability",
                "the bound is on the worst-case probability of reaching an unsafe state, e.g. `bound: 0.05`",
            );
            return None;
        }
        Some(b)
    }

    /// Record the first `key` of a block at `span`; a second is reported and returns `false`.
    fn once(&mut self, seen: &mut Option<Span>, span: Span, key: &str) -> bool {
        if let Some(prev) = seen {
            self.diags.push(
                Diagnostic::new(
                    Code::DuplicateBlock,
                    span,
                    format!("`{key}` is given twice in the shield block"),
                    "given again here",
                    format!("give one `{key}`"),
                )
                .with_related(*prev, "first given here"),
            );
            return false;
        }
        *seen = Some(span);
        true
    }
}
