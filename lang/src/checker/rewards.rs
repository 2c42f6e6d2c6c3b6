//! Rewards: one expression (both model kinds) or, in discrete models, a PRISM-style reward
//! structure `{ [a] guard : value }`.

use super::{Checker, Ctx, Sym};
use crate::ast::{self, Ident, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;

impl<'a> Checker<'a> {
    /// A `reward` item: the name is new, the body is a numeric expression or (discrete only) a structure.
    pub(super) fn reward(&mut self, name: Option<&Ident>, body: &ast::RewardBody, span: Span, existing: &[Reward]) -> Option<Reward> {
        if let Some(n) = name {
            if let Some(prev) = existing.iter().find(|r| r.name.as_deref() == Some(n.name.as_str())) {
                self.diags.push(
                    Diagnostic::new(
                        Code::Duplicate,
                        n.span,
                        format!("reward `{}` is declared twice", n.name),
                        "declared again here",
                        "rename one of the rewards",
                    )
                    .with_related(prev.span, "first declared here"),
                );
                return None;
            }
        }
        let body = match body {
            ast::RewardBody::Expr(e) => {
                let ctx = if self.kind == ModelKind::Discrete {
                    Ctx::new("a reward").state()
                } else {
                    Ctx::new("a reward").state().action().next().param()
                };
                let e = self.expr(e, ctx)?;
                if !self.expect_num(&e, "a reward") {
                    return None;
                }
                RewardKind::Expr(e)
            }
            ast::RewardBody::Struct(items) => {
                if self.kind == ModelKind::Continuous {
                    self.error(
                        Code::WrongModelKind,
                        span,
                        "reward structures `{ [a] guard : value }` are for discrete models",
                        "reward structure in a continuous model",
                        "write the reward as one expression, e.g. `reward 1 / (x' + 0.05)`",
                    );
                    return None;
                }
                let mut out = Vec::new();
                let mut ok = true;
                for it in items {
                    let action = match &it.action {
                        None => None,
                        Some(None) => Some(None),
                        Some(Some(a)) => match self.symbols.get(&a.name).copied() {
                            Some((Sym::ActionLabel(i), _)) => {
                                self.used.insert(a.name.clone());
                                Some(Some(i))
                            }
                            _ => {
                                self.undefined(&a.name, a.span, "action label");
                                ok = false;
                                None
                            }
                        },
                    };
                    let guard = self
                        .expr(&it.guard, Ctx::new("a reward guard").state())
                        .filter(|g| self.expect_ty(g, Type::Bool, "a reward guard"));
                    let value = self.expr(&it.value, Ctx::new("a reward value").state()).filter(|v| self.expect_num(v, "a reward value"));
                    match (guard, value) {
                        (Some(guard), Some(value)) => out.push(RewardItem { action, guard, value }),
                        _ => ok = false,
                    }
                }
                if !ok {
                    return None;
                }
                RewardKind::Struct(out)
            }
        };
        Some(Reward { name: name.map(|n| n.name.clone()), body, span })
    }
}
