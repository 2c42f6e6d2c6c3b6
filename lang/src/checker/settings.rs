//! The settings blocks: `ensemble`, `classifier` and `search`.
//!
//! Each block fills in a model struct that starts from the defaults set in
//! [`Checker::build`]; a setting given twice or unknown is reported and otherwise ignored.

use super::{Checker, Sym};
use crate::ast::{self, Span};
use crate::diagnostics::{Code, Diagnostic};
use crate::model::*;
use crate::suggest::suggest_or;
use std::collections::HashMap;

impl<'a> Checker<'a> {
    /// `verdict scenario eps ε confidence c`: both in (0, 1) (E0593, E0594) and an instance
    /// count N within [`SCENARIO_MAX_INSTANCES`] (E0595).
    fn scenario(&mut self, eps: &ast::Expr, confidence: &ast::Expr) -> Option<Scenario> {
        let e = self.const_real(eps, "a scenario eps");
        let c = self.const_real(confidence, "a scenario confidence");
        let in_unit = |v: f64| v > 0.0 && v < 1.0;
        if let Some(v) = e.filter(|v| !in_unit(*v)) {
            self.error(
                Code::ScenarioEps,
                eps.span,
                format!("scenario eps {v} must lie in (0, 1)"),
                "not in (0, 1)",
                "eps is the largest violation probability the certificate allows, e.g. 0.01",
            );
        }
        if let Some(v) = c.filter(|v| !in_unit(*v)) {
            self.error(
                Code::ScenarioConfidence,
                confidence.span,
                format!("scenario confidence {v} must lie in (0, 1)"),
                "not in (0, 1)",
                "confidence is 1 - beta, the probability that the certificate holds, e.g. 0.999",
            );
        }
        let (e, c) = (e.filter(|v| in_unit(*v))?, c.filter(|v| in_unit(*v))?);
        match scenario_count(e, c, 0).filter(|n| *n <= SCENARIO_MAX_INSTANCES) {
            Some(instances) => Some(Scenario { eps: e, confidence: c, instances }),
            None => {
                self.error(
                    Code::ScenarioTooMany,
                    eps.span.join(confidence.span),
                    format!("scenario eps {e} confidence {c} needs more than {SCENARIO_MAX_INSTANCES} instances (N >= ln(1/beta)/eps)"),
                    "too many instances",
                    "raise eps or lower the confidence",
                );
                None
            }
        }
    }

    /// The `ensemble` block: per-parameter sampling, the verdict rule, perturbations, observation noise, the seed.
    pub(super) fn ensemble(&mut self, items: &[ast::EnsembleItem], ensemble: &mut Ensemble) {
        let mut seen: HashMap<String, Span> = HashMap::new();
        for it in items {
            match it {
                ast::EnsembleItem::Sample { param, sampling, span } => {
                    let idx = match self.symbols.get(&param.name).copied() {
                        Some((Sym::Param(i), _)) => {
                            self.used.insert(param.name.clone());
                            Some(i)
                        }
                        Some((sym, _)) => {
                            self.error(
                                Code::WrongKind,
                                param.span,
                                format!("`{}` is {}, not a parameter", param.name, sym.describe()),
                                "only parameters are sampled",
                                format!("declare it with `param {}: real in [a, b]`", param.name),
                            );
                            None
                        }
                        None => {
                            let names: Vec<String> = self.params.iter().map(|p| p.name.clone()).collect();
                            let help = suggest_or(&param.name, names.iter().map(String::as_str), || {
                                "only declared parameters can be sampled".to_string()
                            });
                            self.error(
                                Code::Undefined,
                                param.span,
                                format!("parameter `{}` is not declared", param.name),
                                "unknown parameter",
                                help,
                            );
                            None
                        }
                    };
                    let key = format!("sample:{}", param.name);
                    if let Some(prev) = seen.get(&key) {
                        self.diags.push(
                            Diagnostic::new(
                                Code::DuplicateBlock,
                                *span,
                                format!("sampling of `{}` is given twice", param.name),
                                "given again here",
                                "give one sampling per parameter",
                            )
                            .with_related(*prev, "first given here"),
                        );
                        continue;
                    }
                    seen.insert(key, *span);
                    let s = match sampling {
                        ast::Sampling::Corners => Some(Sampling::Corners),
                        ast::Sampling::Grid(n) => self.const_count(n, "a grid size", 1).map(Sampling::Grid),
                        ast::Sampling::Latin(n) => self.const_count(n, "a sample count", 1).map(Sampling::Latin),
                        ast::Sampling::Sobol(n) => self.const_count(n, "a sample count", 1).map(Sampling::Sobol),
                    };
                    if let (Some(i), Some(s)) = (idx, s) {
                        if let Some(slot) = ensemble.sampling.get_mut(i) {
                            *slot = s;
                        }
                    }
                }
                ast::EnsembleItem::Verdict { verdict, span } => {
                    if self.once_in(&mut seen, "verdict", *span) {
                        ensemble.verdict = match verdict {
                            ast::VerdictSyntax::All => Verdict::All,
                            ast::VerdictSyntax::Sound => Verdict::Sound,
                            ast::VerdictSyntax::Fraction(e) => match self.const_real(e, "a verdict fraction") {
                                Some(s) if s > 0.0 && s <= 1.0 => Verdict::Fraction(s),
                                Some(s) => {
                                    self.error(
                                        Code::OutOfRange,
                                        e.span,
                                        format!("verdict fraction {s} must lie in (0, 1]"),
                                        "not in (0, 1]",
                                        "s_min is the fraction of instances that must agree the state is safe, e.g. 0.7",
                                    );
                                    Verdict::All
                                }
                                None => Verdict::All,
                            },
                            ast::VerdictSyntax::Scenario { eps, confidence } => {
                                ensemble.scenario = self.scenario(eps, confidence);
                                Verdict::All
                            }
                        };
                    }
                }
                ast::EnsembleItem::Perturb { count, radii, span } => {
                    if !self.once_in(&mut seen, "perturb", *span) {
                        continue;
                    }
                    if let Some(n) = self.const_count(count, "a perturbation count", 0) {
                        ensemble.perturb_count = n;
                    }
                    for r in radii {
                        match self.symbols.get(&r.key.name).copied() {
                            Some((Sym::State(i), _)) => {
                                if let Some(v) = self.positive(&r.value, "a perturbation radius", true) {
                                    if let Some(slot) = ensemble.perturb_radius.get_mut(i) {
                                        *slot = v;
                                    }
                                }
                            }
                            Some((sym, _)) => self.error(
                                Code::WrongKind,
                                r.key.span,
                                format!("`{}` is {}; perturbation radii are per state variable", r.key.name, sym.describe()),
                                "not a state variable",
                                "list state variables only",
                            ),
                            None => self.undefined(&r.key.name, r.key.span, "perturbation radius"),
                        }
                    }
                }
                ast::EnsembleItem::ObservationNoise { value, span } => {
                    if self.once_in(&mut seen, "observation_noise", *span) {
                        if let Some(v) = self.positive(value, "observation noise", true) {
                            ensemble.observation_noise = v;
                        }
                    }
                }
                ast::EnsembleItem::Seed { value, span } => {
                    if self.once_in(&mut seen, "seed", *span) {
                        if let Some(v) = self.const_count(value, "a seed", 0) {
                            ensemble.seed = u64::from(v);
                        }
                    }
                }
            }
        }
    }

    /// Record `key` as set; a second setting is reported and returns `false`.
    fn once_in(&mut self, seen: &mut HashMap<String, Span>, key: &str, span: Span) -> bool {
        if let Some(prev) = seen.get(key) {
            self.diags.push(
                Diagnostic::new(Code::DuplicateBlock, span, format!("`{key}` is set twice"), "set again here", format!("set `{key}` once"))
                    .with_related(*prev, "first set here"),
            );
            return false;
        }
        seen.insert(key.to_string(), span);
        true
    }

    /// The settings of a block whose key is one of `keys`, each once; unknown and repeated keys are reported.
    fn settings_keys(&mut self, settings: &'a [ast::Setting], block: &str, keys: &[&str]) -> Vec<&'a ast::Setting> {
        let mut seen: HashMap<String, Span> = HashMap::new();
        let mut out = Vec::new();
        for s in settings {
            if !keys.contains(&s.key.name.as_str()) {
                let help = suggest_or(&s.key.name, keys.iter().copied(), || format!("`{block}` settings: {}", keys.join(", ")));
                self.error(Code::UnknownSetting, s.key.span, format!("unknown {block} setting `{}`", s.key.name), "unknown setting", help);
                continue;
            }
            if self.once_in(&mut seen, &s.key.name, s.key.span) {
                out.push(s);
            }
        }
        out
    }

    /// The `classifier` block: kernel, γ, class weights, false-negative target, exclusion radius, calibration share.
    pub(super) fn classifier(&mut self, settings: &'a [ast::Setting], classifier: &mut Classifier) {
        let keys = super::CLASSIFIER_KEYS;
        let mut gamma = None;
        let mut linear = false;
        for s in self.settings_keys(settings, "classifier", &keys) {
            match s.key.name.as_str() {
                "kernel" => match &s.value.kind {
                    ast::ExprKind::Var(w) if w == "rbf" => linear = false,
                    ast::ExprKind::Var(w) if w == "linear" => linear = true,
                    _ => self.error(
                        Code::BadSettingValue,
                        s.value.span,
                        "kernel must be `rbf` or `linear`",
                        "unknown kernel",
                        "write `kernel = rbf` or `kernel = linear`",
                    ),
                },
                "gamma" => gamma = self.positive(&s.value, "γ", false),
                "c_unsafe" => {
                    if let Some(v) = self.positive(&s.value, "c_unsafe", false) {
                        classifier.c_unsafe = v;
                    }
                }
                "c_safe" => {
                    if let Some(v) = self.positive(&s.value, "c_safe", false) {
                        classifier.c_safe = v;
                    }
                }
                "fn_target" => {
                    if let Some(v) = self.const_real(&s.value, "fn_target") {
                        if (0.0..1.0).contains(&v) {
                            classifier.fn_target = v;
                        } else {
                            self.error(
                                Code::OutOfRange,
                                s.value.span,
                                format!("fn_target {v} must lie in [0, 1)"),
                                "not in [0, 1)",
                                "the false-negative target is a rate; safespec's default is 0",
                            );
                        }
                    }
                }
                "exclusion_radius" => {
                    if let Some(v) = self.positive(&s.value, "exclusion_radius", true) {
                        classifier.exclusion_radius = v;
                    }
                }
                _ => {
                    if let Some(v) = self.const_real(&s.value, "calibration") {
                        if v > 0.0 && v < 1.0 {
                            classifier.calibration = v;
                        } else {
                            self.error(
                                Code::OutOfRange,
                                s.value.span,
                                format!("calibration fraction {v} must lie in (0, 1)"),
                                "not in (0, 1)",
                                "the share of data held out to set the threshold, e.g. 0.2",
                            );
                        }
                    }
                }
            }
        }
        classifier.kernel = if linear { Kernel::Linear } else { Kernel::Rbf { gamma } };
    }

    /// The `search` block: iterations, trust region, regularisation, margin, samples.
    pub(super) fn search(&mut self, settings: &'a [ast::Setting], search: &mut Search) {
        let keys = super::SEARCH_KEYS;
        for s in self.settings_keys(settings, "search", &keys) {
            match s.key.name.as_str() {
                "iterations" => {
                    if let Some(n) = self.const_count(&s.value, "iterations", 1) {
                        search.iterations = n;
                    }
                }
                "samples" => {
                    if let Some(n) = self.const_count(&s.value, "samples", 1) {
                        search.samples = n;
                    }
                }
                "trust_region" => {
                    if let Some(v) = self.positive(&s.value, "trust_region", false) {
                        search.trust_region = v;
                    }
                }
                "regularization" => {
                    if let Some(v) = self.positive(&s.value, "regularization", true) {
                        search.regularization = v;
                    }
                }
                _ => {
                    if let Some(v) = self.const_real(&s.value, "margin") {
                        search.margin = v;
                    }
                }
            }
        }
    }
}
