//! The `verify { … }` block: probability, expected-reward, held-out and policy-safety
//! properties, each checked against the model kind it needs.

use super::{Checker, Ctx};
use crate::ast::{self, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use crate::suggest::suggest_or;
use std::collections::HashMap;

impl<'a> Checker<'a> {
    /// Every property of the `verify` blocks, named (`property_N` when unnamed) and checked against the model kind.
    /// `names` is the name space shared by the open properties, `verify under shield` and a
    /// shield's `require`; unnamed properties are numbered from `first + 1` on.
    pub(super) fn properties_named(
        &mut self,
        props: &[ast::Property],
        rewards: &[Reward],
        names: &mut HashMap<String, Span>,
        first: usize,
    ) -> Vec<Property> {
        let mut out = Vec::new();
        let ctx = Ctx::new("a property").state().atoms();
        for (n, p) in props.iter().enumerate() {
            let n = n + first;
            let name = match &p.name {
                Some(id) => {
                    if let Some(prev) = names.get(&id.name) {
                        self.diags.push(
                            Diagnostic::new(
                                Code::Duplicate,
                                id.span,
                                format!("property `{}` is declared twice", id.name),
                                "declared again here",
                                "give each property its own name",
                            )
                            .with_related(*prev, "first declared here"),
                        );
                        continue;
                    }
                    names.insert(id.name.clone(), id.span);
                    id.name.clone()
                }
                None => format!("property_{}", n + 1),
            };
            let head = Span::new(p.span.start, p.span.start + 4.min(p.span.len()));
            let discrete = self.kind == ModelKind::Discrete;
            let kind = match &p.kind {
                ast::PropertyKind::Prob { opt, path, cmp, bound } => {
                    let checked_bound = self.prob_bound(bound);
                    let path = match path {
                        ast::PathFormula::Eventually { bound: k, target } => {
                            let steps = match k {
                                Some(k) => self.const_count(k, "a step bound", 0).map(Some),
                                None => Some(None),
                            };
                            let checked_target = self.expr(target, ctx).filter(|t| self.expect_ty(t, Type::Bool, "a path target"));
                            match (steps, checked_target) {
                                (Some(bound), Some(target)) => Some(Path::Eventually { bound, target }),
                                _ => None,
                            }
                        }
                        ast::PathFormula::Until { stay, target } => {
                            let checked_stay = self.expr(stay, ctx).filter(|t| self.expect_ty(t, Type::Bool, "the left side of `U`"));
                            let checked_target = self.expr(target, ctx).filter(|t| self.expect_ty(t, Type::Bool, "the right side of `U`"));
                            match (checked_stay, checked_target) {
                                (Some(stay), Some(target)) => Some(Path::Until { stay, target }),
                                _ => None,
                            }
                        }
                    };
                    if !discrete {
                        self.error(
                            Code::WrongModelKind,
                            head,
                            "probability properties need a discrete model",
                            "Pmax/Pmin in a continuous model",
                            "continuous specs check `heldout fn == 0` and `policy safe`",
                        );
                        continue;
                    }
                    match (path, checked_bound) {
                        (Some(path), Some(bound)) => PropertyKind::Prob { opt: *opt, path, cmp: *cmp, bound },
                        _ => continue,
                    }
                }
                ast::PropertyKind::Reward { opt, reward, target, cmp, bound } => {
                    let idx = match reward {
                        Some(r) => match rewards.iter().position(|x| x.name.as_deref() == Some(r.name.as_str())) {
                            Some(i) => Some(i),
                            None => {
                                let names: Vec<String> = rewards.iter().filter_map(|x| x.name.clone()).collect();
                                let help = suggest_or(&r.name, names.iter().map(String::as_str), || {
                                    format!("declare it with `reward {}: {{ … }}`", r.name)
                                });
                                self.error(Code::Undefined, r.span, format!("reward `{}` is not declared", r.name), "unknown reward", help);
                                None
                            }
                        },
                        None if rewards.is_empty() => {
                            self.error(
                                Code::Undefined,
                                head,
                                "the property needs a reward but the spec declares none",
                                "no reward",
                                "add `reward …` to the spec",
                            );
                            None
                        }
                        None => Some(0),
                    };
                    let checked_target = self.expr(target, ctx).filter(|t| self.expect_ty(t, Type::Bool, "a reward target"));
                    let checked_bound = self.const_real(bound, "a reward bound");
                    if !discrete {
                        self.error(
                            Code::WrongModelKind,
                            head,
                            "expected-reward properties need a discrete model",
                            "Rmax/Rmin in a continuous model",
                            "use an `objective` for continuous models",
                        );
                        continue;
                    }
                    match (idx, checked_target, checked_bound) {
                        (Some(reward), Some(target), Some(bound)) => PropertyKind::Reward { opt: *opt, reward, target, cmp: *cmp, bound },
                        _ => continue,
                    }
                }
                ast::PropertyKind::Heldout { cmp, bound, grid } => {
                    let checked_bound = self.positive(bound, "a false-negative bound", true);
                    let checked_grid = match grid {
                        Some(g) => self.const_count(g, "a held-out grid size", 2).map(Some),
                        None => Some(None),
                    };
                    if discrete {
                        self.error(
                            Code::WrongModelKind,
                            head,
                            "`heldout` properties need a continuous model",
                            "held-out check in a discrete model",
                            "discrete models are verified exactly: use `Pmax(F unsafe) <= b`",
                        );
                        continue;
                    }
                    match (checked_bound, checked_grid) {
                        (Some(bound), Some(grid)) => PropertyKind::Heldout { cmp: *cmp, bound, grid },
                        _ => continue,
                    }
                }
                ast::PropertyKind::PolicySafe { horizon: Some(h) }
                    if matches!(&h.kind, ast::ExprKind::Var(n) if n == "inf") && !self.consts.iter().any(|(c, _, _)| c.name == "inf") =>
                {
                    if discrete {
                        self.error(
                            Code::WrongModelKind,
                            h.span,
                            "`horizon inf` needs a continuous model",
                            "an unbounded horizon in a discrete model",
                            "discrete models are verified exactly: bound the policy's risk with `Pmax(F unsafe) <= b` and `verify --policy`",
                        );
                        continue;
                    }
                    PropertyKind::PolicySafeForever
                }
                ast::PropertyKind::PolicySafe { horizon } => {
                    let checked_horizon = match horizon {
                        Some(h) => match self.const_count(h, "a horizon", 1) {
                            Some(steps) => Some(steps),
                            None => continue,
                        },
                        None => None,
                    };
                    if discrete {
                        // A discrete spec has no policy of its own (`policy tabular` is what
                        // `search` fills in): the property waits for one from the command line.
                        self.error(
                            Code::PolicyNotGiven,
                            head,
                            "`policy safe` in a discrete spec is decided only against a policy given on the command line",
                            "no policy to check here",
                            "decide it with `safespec verify SPEC --policy FILE` (a JSON or CSV policy table, or `shield`); \
                             without `--policy`, `verify` reports it unknown (exit 1)",
                        );
                    }
                    PropertyKind::PolicySafe { horizon: checked_horizon }
                }
            };
            out.push(Property { name, kind, span: p.span });
        }
        out
    }

    /// A probability bound: a constant in [0, 1].
    fn prob_bound(&mut self, bound: &ast::Expr) -> Option<f64> {
        let value = self.const_real(bound, "a probability bound")?;
        if !(0.0..=1.0).contains(&value) {
            self.error(
                Code::BoundRange,
                bound.span,
                format!("probability bound {value} is outside [0, 1]"),
                "not a probability",
                "probability bounds lie between 0 and 1",
            );
            return None;
        }
        Some(value)
    }
}
