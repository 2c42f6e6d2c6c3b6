//! The `policy` block (tabular for discrete models, parameterised expressions for continuous
//! actions) and the `objective` the policy search optimises.

use super::{Checker, Ctx, Sym};
use crate::ast::{self, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use std::collections::HashMap;

impl<'a> Checker<'a> {
    /// The `policy` block: `tabular` (discrete) or θ parameters, one expression per continuous action and exploration noise.
    pub(super) fn policy(&mut self, body: &ast::PolicyBody, span: Span) -> Option<Policy> {
        let head = Span::new(span.start, span.start + "policy".len());
        match body {
            ast::PolicyBody::Tabular => {
                if self.kind == ModelKind::Continuous {
                    self.error(
                        Code::WrongModelKind,
                        head,
                        "`policy tabular` needs a discrete model",
                        "tabular policy in a continuous model",
                        "write `policy { theta …; u = expr }` for continuous actions",
                    );
                    return None;
                }
                Some(Policy::Tabular)
            }
            ast::PolicyBody::Params(items) => {
                if self.kind == ModelKind::Discrete {
                    self.error(
                        Code::WrongModelKind,
                        head,
                        "parameterised policies need continuous actions",
                        "expression policy in a discrete model",
                        "use `policy tabular` for discrete models",
                    );
                    return None;
                }
                let mut theta = Vec::new();
                let mut actions: Vec<(usize, Expr)> = Vec::new();
                let mut noise = Vec::new();
                let mut assigned: HashMap<usize, Span> = HashMap::new();
                let mut ok = true;
                for it in items {
                    match it {
                        ast::PolicyItem::Theta(ss) => {
                            for s in ss {
                                let v = self.const_real(&s.value, "an initial θ value");
                                if self
                                    .symbols
                                    .get(&s.key.name)
                                    .is_some_and(|(sym, sp)| matches!(sym, Sym::Theta(_)) && sp.start == s.key.span.start)
                                {
                                    theta.push((s.key.name.clone(), v.unwrap_or(0.0)));
                                }
                                ok &= v.is_some();
                            }
                        }
                        ast::PolicyItem::Action(s) | ast::PolicyItem::Noise(s) => {
                            let is_noise = matches!(it, ast::PolicyItem::Noise(_));
                            let idx = match self.symbols.get(&s.key.name).copied() {
                                Some((Sym::ActionVar(i), _)) => Some(i),
                                Some((sym, _)) => {
                                    self.error(
                                        Code::PolicyAction,
                                        s.key.span,
                                        format!("`{}` is {}; a policy assigns action variables", s.key.name, sym.describe()),
                                        "not an action variable",
                                        "assign each continuous action, e.g. `u = th0 + th1 * x`",
                                    );
                                    None
                                }
                                None => {
                                    self.undefined(&s.key.name, s.key.span, "policy output");
                                    None
                                }
                            };
                            let Some(i) = idx else {
                                ok = false;
                                continue;
                            };
                            if is_noise {
                                if let Some(v) = self.positive(&s.value, "exploration noise σ", true) {
                                    noise.push((i, v));
                                }
                                continue;
                            }
                            if let Some(prev) = assigned.get(&i) {
                                self.diags.push(
                                    Diagnostic::new(
                                        Code::DoubleAssignment,
                                        s.key.span,
                                        format!("policy assigns `{}` twice", s.key.name),
                                        "assigned again here",
                                        "assign each action once",
                                    )
                                    .with_related(*prev, "first assigned here"),
                                );
                                ok = false;
                                continue;
                            }
                            assigned.insert(i, s.key.span);
                            match self.expr(&s.value, Ctx::new("a policy").state().theta()) {
                                Some(e) if self.expect_num(&e, "a policy action") => actions.push((i, e)),
                                _ => ok = false,
                            }
                        }
                    }
                }
                for (i, a) in self.actions.clone().iter().enumerate() {
                    if let Action::Var { name, .. } = a {
                        if !assigned.contains_key(&i) && ok {
                            self.error(
                                Code::PolicyAction,
                                head,
                                format!("the policy does not set action `{name}`"),
                                format!("`{name}` missing"),
                                format!("add `{name} = …` inside the policy block"),
                            );
                            ok = false;
                        }
                    }
                }
                ok.then_some(Policy::Expr { theta, actions, noise })
            }
        }
    }

    /// The `objective`: a closed-form expression in θ or an (optionally discounted) return over a horizon.
    pub(super) fn objective(&mut self, sense: ast::Sense, body: &ast::ObjectiveBody) -> Option<Objective> {
        let kind = match body {
            ast::ObjectiveBody::Expr(e) => {
                let typed = self.expr(e, Ctx::new("a closed-form objective").theta())?;
                if !self.expect_num(&typed, "an objective") {
                    return None;
                }
                ObjectiveKind::Expr(typed)
            }
            ast::ObjectiveBody::Return { horizon, discount } => {
                let steps = match horizon {
                    Some(h) => self.const_count(h, "a horizon", 1)?,
                    None => 1,
                };
                let factor = match discount {
                    Some(d) => {
                        let v = self.const_real(d, "a discount factor")?;
                        if !(v > 0.0 && v <= 1.0) {
                            self.error(
                                Code::OutOfRange,
                                d.span,
                                format!("discount factor {v} must lie in (0, 1]"),
                                "not in (0, 1]",
                                "typical values are 0.9 to 1",
                            );
                            return None;
                        }
                        v
                    }
                    None => 1.0,
                };
                ObjectiveKind::Return { horizon: steps, discount: factor }
            }
        };
        Some(Objective { sense, kind })
    }
}
