//! Pass 2 of the checker: walk the items once more and assemble the [`Model`].
//!
//! Blocks that may appear once are policed here; each item is handed to the module for its
//! concern (discrete commands, continuous dynamics and scenes, rewards, settings blocks,
//! policy and objective, properties), and the whole-model rules (a state, an `unsafe`
//! predicate, actions, variable kinds matching the model kind) are checked at the end.

use super::{regions, Checker, Ctx, Lazy, PredKind, DEFAULT_DELTA, DEFAULT_GRID};
use crate::ast::{self, ItemKind, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use std::collections::{BTreeMap, HashMap};

impl<'a> Checker<'a> {
    /// Pass 2: check every item in source order, then the whole-model rules, and assemble the model.
    pub(super) fn build(&mut self, spec: &'a ast::Spec) -> Option<Model> {
        let kind = self.kind;
        let discrete = kind == ModelKind::Discrete;
        let mut delta: Option<(f64, Span)> = None;
        let mut commands = Vec::new();
        let mut products = Vec::new();
        let mut dynamics = Dynamics::None;
        let mut rewards: Vec<Reward> = Vec::new();
        let mut ensemble = Ensemble {
            sampling: vec![Sampling::Grid(DEFAULT_GRID); self.params.len()],
            verdict: Verdict::All,
            perturb_count: 0,
            perturb_radius: vec![0.0; self.states.len()],
            observation_noise: 0.0,
            seed: 0,
            scenario: None,
        };
        let mut classifier = Classifier {
            kernel: Kernel::Rbf { gamma: None },
            c_unsafe: 50.0,
            c_safe: 1.0,
            fn_target: 0.0,
            exclusion_radius: 0.0,
            calibration: 0.2,
        };
        let mut search = Search { iterations: 10, trust_region: 0.5, regularization: 1.0, margin: 0.0, samples: 32 };
        let mut once: BTreeMap<&'static str, Span> = BTreeMap::new();
        let mut policy = None;
        let mut objective = None;
        let mut starts = Vec::new();
        let mut init_ast: Option<&ast::Expr> = None;
        let mut properties: Vec<ast::Property> = Vec::new();
        let mut deployed: Vec<&ast::Property> = Vec::new();
        let mut shield_head = None;
        let mut has_scene = false;

        for item in &spec.items {
            let block_name = match &item.kind {
                ItemKind::Delta { .. } => Some("delta"),
                ItemKind::Dynamics { .. } => Some("dynamics"),
                ItemKind::Simulate { .. } => Some("simulate"),
                ItemKind::Ensemble { .. } => Some("ensemble"),
                ItemKind::Classifier { .. } => Some("classifier"),
                ItemKind::Search { .. } => Some("search"),
                ItemKind::Policy { .. } => Some("policy"),
                ItemKind::Objective { .. } => Some("objective"),
                ItemKind::Init { .. } => Some("init"),
                ItemKind::Shield { .. } => Some("shield"),
                _ => None,
            };
            if let Some(block) = block_name {
                let head = Span::new(item.span.start, item.span.start + block.len());
                // `dynamics` and `simulate` exclude each other too.
                let key = if block == "simulate" { "dynamics" } else { block };
                if let Some(prev) = once.get(key) {
                    self.diags.push(
                        Diagnostic::new(
                            Code::DuplicateBlock,
                            head,
                            format!("`{block}` may appear only once"),
                            "appears again here",
                            format!("merge the two into one `{block}`"),
                        )
                        .with_related(*prev, "first here"),
                    );
                    continue;
                }
                once.insert(key, head);
            }
            match &item.kind {
                ItemKind::Delta { value } => {
                    if let Some(threshold) = self.const_real(value, "δ") {
                        if !(threshold > 0.0 && threshold < 1.0) {
                            self.error(
                                Code::DeltaRange,
                                value.span,
                                format!("the negligible-effect threshold δ = {threshold} must lie strictly between 0 and 1"),
                                "outside (0, 1)",
                                "effects rarer than δ are ignored; typical values are 1e-6 to 0.05",
                            );
                        } else {
                            delta = Some((threshold, value.span));
                        }
                    }
                }
                ItemKind::Transitions { commands: cmds, products: prods } => {
                    for cmd in cmds {
                        if let Some(command) = self.command(cmd) {
                            commands.push(command);
                        }
                    }
                    products.extend(prods.iter().filter_map(|p| self.product(p)));
                }
                ItemKind::Dynamics { assignments } => {
                    dynamics = self.dynamics(assignments, item.span);
                }
                ItemKind::Simulate { scene, args } => {
                    has_scene = true;
                    if let Some(checked) = self.scene(scene, args, item.span) {
                        dynamics = Dynamics::Scene(checked);
                    }
                }
                ItemKind::Reward { name, body } => {
                    if let Some(reward) = self.reward(name.as_ref(), body, item.span, &rewards) {
                        rewards.push(reward);
                    }
                }
                ItemKind::Ensemble { items } => {
                    self.ensemble(items, &mut ensemble);
                }
                ItemKind::Classifier { settings } => self.classifier(settings, &mut classifier),
                ItemKind::Search { settings } => self.search(settings, &mut search),
                ItemKind::Policy { body } => policy = self.policy(body, item.span),
                ItemKind::Objective { sense, body } => objective = self.objective(*sense, body),
                ItemKind::Start { values } => {
                    if let Some(start) = self.start(values, item.span) {
                        starts.push(start);
                    }
                }
                ItemKind::Verify { properties: ps } => properties.extend(ps.iter().cloned()),
                ItemKind::VerifyUnderShield { properties: ps } => {
                    let ok = self.deployed_head(ps, item.span);
                    deployed.extend(ok);
                }
                ItemKind::Shield { items } => shield_head = self.shield_head(items, item.span),
                ItemKind::Init { pred } => {
                    init_ast = Some(pred);
                }
                _ => {}
            }
        }

        // Whole-model rules.
        if self.states.is_empty() {
            self.error(
                Code::NoState,
                spec.name.span,
                "the spec declares no state variables",
                "no state",
                "add e.g. `state x: real in [0, 1]`",
            );
        }
        for state in self.states.clone() {
            if !self.kind_known {
                break;
            }
            let bad = match (kind, &state.domain) {
                (ModelKind::Discrete, Domain::Real { .. }) => {
                    Some(("a real state variable", "discrete models need bool, bounded int or enum state variables"))
                }
                (ModelKind::Continuous, Domain::Bool | Domain::Int { .. } | Domain::Enum(_)) => {
                    Some(("a discrete state variable", "continuous models need `real in [a, b]` state variables"))
                }
                _ => None,
            };
            if let Some((what, help)) = bad {
                let kind_word = if discrete { "discrete" } else { "continuous" };
                self.error(
                    Code::VarKindMismatch,
                    state.span,
                    format!("`{}` is {what} in a {kind_word} model", state.name),
                    what.to_string(),
                    help,
                );
            }
        }
        for action in self.actions.clone() {
            if !self.kind_known {
                break;
            }
            if let (ModelKind::Discrete, Action::Var { name, span, .. }) = (kind, &action) {
                self.error(
                    Code::VarKindMismatch,
                    *span,
                    format!("`{name}` is a continuous action in a discrete model"),
                    "continuous action",
                    "discrete models use action labels: `action a, b, c`",
                );
            }
        }
        let unsafe_count = self.preds.iter().filter(|p| p.0 == PredKind::Unsafe).count();
        if unsafe_count == 0 && !has_scene {
            self.error(
                Code::NoUnsafe,
                spec.name.span,
                "the spec never says what is unsafe",
                "no `unsafe` predicate in this spec",
                "add at least one, e.g. `unsafe fallen: x < 0`",
            );
        }
        if kind == ModelKind::Continuous && !self.actions.iter().any(|a| matches!(a, Action::Var { .. })) && !has_scene {
            self.error(
                Code::NoActions,
                spec.name.span,
                "the continuous model has no action variable",
                "no actions",
                "add e.g. `action u: real in [0, 1]`",
            );
        }

        // Predicates.
        let pred_ctx = Ctx::new("a state predicate").state().param();
        let mut unsafe_preds = Vec::new();
        let mut goals = Vec::new();
        let mut labels = Vec::new();
        let mut regions = Vec::new();
        let region_ctx = Ctx::new("a declared region").state();
        let (mut unsafe_number, mut goal_number) = (0, 0);
        for i in 0..self.preds.len() {
            let Some((pred_kind, name, _, span)) = self.preds.get(i).copied() else { continue };
            let generated = match pred_kind {
                PredKind::Unsafe => {
                    unsafe_number += 1;
                    format!("unsafe_{unsafe_number}")
                }
                PredKind::Goal => {
                    goal_number += 1;
                    format!("goal_{goal_number}")
                }
                PredKind::Label | PredKind::Region(_) => String::new(),
            };
            let ctx = if matches!(pred_kind, PredKind::Region(_)) { region_ctx } else { pred_ctx };
            let Some(expr) = self.pred(i, ctx) else { continue };
            let predicate = Predicate { name: name.map(|n| n.name.clone()).unwrap_or(generated), expr, span };
            match pred_kind {
                PredKind::Unsafe => unsafe_preds.push(predicate),
                PredKind::Goal => goals.push(predicate),
                PredKind::Label => labels.push(predicate),
                PredKind::Region(class) => regions.push(Region { class, name: predicate.name, expr: predicate.expr, span: predicate.span }),
            }
        }

        let mut names = HashMap::new();
        let properties = self.properties_named(&properties, &rewards, &mut names, 0);
        let deployed_ast: Vec<ast::Property> = deployed.into_iter().cloned().collect();
        let first = properties.len();
        let deployed_properties = self.properties_named(&deployed_ast, &rewards, &mut names, first);
        let shield = shield_head.map(|h| {
            let require_ast: Vec<ast::Property> = h.require.into_iter().cloned().collect();
            let first = properties.len() + deployed_properties.len();
            let require = self.properties_named(&require_ast, &rewards, &mut names, first);
            Shield { bound: h.bound, kind: h.kind, require, span: h.span }
        });
        let init_pred = init_ast.and_then(|e| {
            let checked = self.expr(e, Ctx::new("an initial-state predicate").state())?;
            self.expect_ty(&checked, Type::Bool, "an initial-state predicate").then_some(checked)
        });

        let model = Model {
            name: spec.name.name.clone(),
            kind,
            delta: delta.map(|d| d.0).unwrap_or(DEFAULT_DELTA),
            consts: self
                .consts
                .iter()
                .zip(&self.const_vals)
                .filter_map(|((n, _, _), v)| match v {
                    Lazy::Done(Some(v)) => Some((n.name.clone(), *v)),
                    _ => None,
                })
                .collect(),
            enums: self.enums.clone(),
            states: self.states.clone(),
            actions: self.actions.clone(),
            params: self.params.clone(),
            commands,
            products,
            dynamics,
            rewards,
            unsafe_preds,
            goals,
            labels,
            regions,
            ensemble,
            classifier,
            search,
            policy,
            objective,
            starts,
            init_pred,
            properties,
            shield,
            deployed_properties,
        };
        if !self.diags.iter().any(Diagnostic::is_error) {
            self.diags.extend(regions::check(&model));
        }
        Some(model)
    }
}
