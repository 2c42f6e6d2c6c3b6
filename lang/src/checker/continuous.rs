//! Continuous behaviour: `dynamics { x' = … }`, `simulate SCENE { … }` and `start { … }` states.

use super::{Checker, Ctx, Sym};
use crate::ast::{self, Ident, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use crate::scenes;
use crate::suggest::suggest_or;
use std::collections::HashMap;

impl<'a> Checker<'a> {
    /// Continuous `dynamics`: one update per state variable, or [`Dynamics::None`] after an error.
    pub(super) fn dynamics(&mut self, assigns: &[ast::Assignment], span: Span) -> Dynamics {
        let ctx = Ctx::new("dynamics").state().action().param();
        let Some(updates) = self.updates(assigns, ctx) else { return Dynamics::None };
        let mut next: Vec<Option<Expr>> = vec![None; self.states.len()];
        for (i, e) in updates {
            if let Some(slot) = next.get_mut(i) {
                *slot = Some(e);
            }
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (i, e) in next.into_iter().enumerate() {
            match e {
                Some(e) => out.push(e),
                None => {
                    let Some(state) = self.states.get(i) else { continue };
                    if self.kind == ModelKind::Continuous {
                        let name = state.name.clone();
                        let declared_at = state.span;
                        self.diags.push(
                            Diagnostic::new(
                                Code::MissingDynamics,
                                Span::new(span.start, span.start + "dynamics".len()),
                                format!("state variable `{name}` has no dynamics"),
                                format!("no `{name}' = …` here"),
                                format!("add `{name}' = …` (write `{name}' = {name}` if it never changes)"),
                            )
                            .with_related(declared_at, "declared here"),
                        );
                    }
                    ok = false;
                }
            }
        }
        if ok {
            Dynamics::Expr(out)
        } else {
            Dynamics::None
        }
    }

    /// A `simulate` block: the scene exists, its arguments are known, given once, numeric, and the required ones present.
    pub(super) fn scene(&mut self, scene: &Ident, args: &[ast::Setting], span: Span) -> Option<Scene> {
        let Some(sig) = scenes::scene(&scene.name) else {
            let help = suggest_or(&scene.name, scenes::SCENES.iter().map(|s| s.name), || {
                format!("built-in scenes: {}", scenes::SCENES.iter().map(|s| s.name).collect::<Vec<_>>().join(", "))
            });
            self.error(Code::UnknownScene, scene.span, format!("unknown physics scene `{}`", scene.name), "no such scene", help);
            return None;
        };
        let ctx = Ctx::new("a scene argument").state().action().param();
        let mut out = Vec::new();
        let mut ok = true;
        let mut seen: HashMap<&str, Span> = HashMap::new();
        for a in args {
            if sig.args.iter().all(|s| s.name != a.key.name) {
                let help = suggest_or(&a.key.name, sig.args.iter().map(|s| s.name), || {
                    format!("`{}` takes: {}", sig.name, sig.args.iter().map(|s| s.name).collect::<Vec<_>>().join(", "))
                });
                self.error(
                    Code::SceneArgument,
                    a.key.span,
                    format!("scene `{}` has no argument `{}`", sig.name, a.key.name),
                    "unknown argument",
                    help,
                );
                ok = false;
                continue;
            }
            if let Some(prev) = seen.get(a.key.name.as_str()) {
                self.diags.push(
                    Diagnostic::new(
                        Code::SceneArgument,
                        a.key.span,
                        format!("argument `{}` is given twice", a.key.name),
                        "given again here",
                        "give each argument once",
                    )
                    .with_related(*prev, "first given here"),
                );
                ok = false;
                continue;
            }
            seen.insert(&a.key.name, a.key.span);
            match self.expr(&a.value, ctx) {
                Some(v) if self.expect_num(&v, "a scene argument") => out.push((a.key.name.clone(), v)),
                _ => ok = false,
            }
        }
        for req in sig.args.iter().filter(|a| a.required) {
            if !seen.contains_key(req.name) {
                self.error(
                    Code::SceneArgument,
                    scene.span,
                    format!("scene `{}` needs argument `{}`", sig.name, req.name),
                    format!("`{}` missing", req.name),
                    format!("add `{} = …` ({})", req.name, req.doc),
                );
                ok = false;
            }
        }
        ok.then(|| Scene { name: sig.name.to_string(), args: out, span })
    }

    /// A `start { x = v, … }` state: state variables only, each once, constant values inside their ranges.
    pub(super) fn start(&mut self, values: &[ast::Setting], span: Span) -> Option<Vec<(usize, f64)>> {
        let mut out: Vec<(usize, f64)> = Vec::new();
        let mut ok = true;
        for s in values {
            let Some((Sym::State(i), _)) = self.symbols.get(&s.key.name).copied() else {
                let names: Vec<String> = self.states.iter().map(|s| s.name.clone()).collect();
                let help = suggest_or(&s.key.name, names.iter().map(String::as_str), || format!("state variables: {}", names.join(", ")));
                self.error(Code::BadStart, s.key.span, format!("`{}` is not a state variable", s.key.name), "not a state variable", help);
                ok = false;
                continue;
            };
            if out.iter().any(|(j, _)| *j == i) {
                self.error(
                    Code::BadStart,
                    s.key.span,
                    format!("`{}` is given twice in one start state", s.key.name),
                    "given again",
                    "give each variable once",
                );
                ok = false;
                continue;
            }
            let Some(v) = self.const_real(&s.value, "a start value") else {
                ok = false;
                continue;
            };
            if let Some(state) = self.states.get(i) {
                let (lo, hi) = match state.domain {
                    Domain::Real { lo, hi } => (lo, hi),
                    Domain::Int { lo, hi } => (lo as f64, hi as f64),
                    _ => (f64::NEG_INFINITY, f64::INFINITY),
                };
                if v < lo || v > hi {
                    let name = state.name.clone();
                    self.error(
                        Code::BadStart,
                        s.value.span,
                        format!("start value {v} of `{name}` lies outside its range [{lo}, {hi}]"),
                        "outside the range",
                        format!("use a value in [{lo}, {hi}]"),
                    );
                    ok = false;
                    continue;
                }
            }
            out.push((i, v));
        }
        if values.is_empty() {
            self.error(Code::BadStart, span, "empty start state", "no values", "write e.g. `start { x = 1.0 }`");
            ok = false;
        }
        ok.then_some(out)
    }
}
