//! Name resolution with locations: every declared name and every place it is used, for
//! editors (go to definition, find references, rename, outline).
//!
//! The checker resolves names to indices and forgets where they were written; this module
//! walks the same [`ast::Spec`] and keeps the spans. It follows the checker's rules: one
//! namespace for every declared name (the first declaration of a name wins, a duplicate is not
//! a definition), and a second one for reward names (used only by `Rmin[name]`). It reports
//! nothing: unknown names are simply not references (the checker diagnoses them).

use crate::ast::{self, Expr, ExprKind, Ident, ItemKind, Span};
use std::collections::HashMap;

/// What a declared name stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SymbolKind {
    /// `const NAME = …`
    Const,
    /// `formula NAME = …`
    Formula,
    /// `state NAME: …`
    State,
    /// A name of `action a, b, c`.
    ActionLabel,
    /// `action NAME: real in […]`
    ActionVar,
    /// `param NAME: real in […]`
    Param,
    /// A value of an inline enum `{a, b}`.
    EnumValue,
    /// `unsafe NAME: …`
    Unsafe,
    /// `goal NAME: …`
    Goal,
    /// `label NAME = …`
    Label,
    /// `safe NAME: …`
    SafeRegion,
    /// `critical NAME: …`
    CriticalRegion,
    /// A policy parameter of `theta NAME = …`.
    Theta,
    /// `reward NAME: …` (its own namespace, used by `Rmin[NAME]`).
    Reward,
}

impl SymbolKind {
    /// The kind as named in messages and hovers ("state variable").
    pub fn describe(self) -> &'static str {
        match self {
            SymbolKind::Const => "constant",
            SymbolKind::Formula => "formula",
            SymbolKind::State => "state variable",
            SymbolKind::ActionLabel => "action label",
            SymbolKind::ActionVar => "action variable",
            SymbolKind::Param => "parameter",
            SymbolKind::EnumValue => "enum value",
            SymbolKind::Unsafe => "unsafe predicate",
            SymbolKind::Goal => "goal predicate",
            SymbolKind::Label => "label",
            SymbolKind::SafeRegion => "declared safe region",
            SymbolKind::CriticalRegion => "declared critical region",
            SymbolKind::Theta => "policy parameter",
            SymbolKind::Reward => "reward",
        }
    }
}

/// A declaration of a name.
#[derive(Debug, Clone)]
pub struct Definition {
    /// The name.
    pub name: String,
    /// What it is.
    pub kind: SymbolKind,
    /// Where the name itself is written.
    pub span: Span,
    /// The whole declaring item (for hovers and outlines).
    pub item: Span,
}

/// One use of a declared name.
#[derive(Debug, Clone, Copy)]
pub struct Reference {
    /// Where the name is written (without a prime).
    pub span: Span,
    /// Index into [`Symbols::definitions`].
    pub definition: usize,
}

/// Every definition and every resolved use in a spec, in source order of discovery.
#[derive(Debug, Clone, Default)]
pub struct Symbols {
    /// Declarations (the first of each name; duplicates are left out as the checker does).
    pub definitions: Vec<Definition>,
    /// Uses of declared names (not the declarations themselves).
    pub references: Vec<Reference>,
}

impl Symbols {
    /// The definition whose name or one of whose uses covers byte `offset` (an offset just
    /// past the end of a name counts, as editors place the cursor there).
    pub fn at(&self, offset: usize) -> Option<usize> {
        let covers = |s: Span| s.start <= offset && offset <= s.end;
        self.definitions
            .iter()
            .position(|d| covers(d.span))
            .or_else(|| self.references.iter().find(|r| covers(r.span)).map(|r| r.definition))
    }

    /// The spans of every use of definition `index` (not the declaration).
    pub fn uses(&self, index: usize) -> impl Iterator<Item = Span> + '_ {
        self.references.iter().filter(move |r| r.definition == index).map(|r| r.span)
    }

    /// The definition of `name` in the main namespace (not rewards).
    pub fn lookup(&self, name: &str) -> Option<&Definition> {
        self.definitions.iter().find(|d| d.name == name && d.kind != SymbolKind::Reward)
    }
}

/// Collect the definitions and uses of `spec`.
pub fn collect(spec: &ast::Spec) -> Symbols {
    let mut c = Collector::default();
    c.declare_all(spec);
    for item in &spec.items {
        c.item(&item.kind);
    }
    c.out
}

#[derive(Default)]
struct Collector {
    out: Symbols,
    names: HashMap<String, usize>,
    rewards: HashMap<String, usize>,
}

impl Collector {
    fn define(&mut self, id: &Ident, kind: SymbolKind, item: Span) {
        let table = if kind == SymbolKind::Reward { &mut self.rewards } else { &mut self.names };
        if table.contains_key(&id.name) || id.name.is_empty() {
            return;
        }
        table.insert(id.name.clone(), self.out.definitions.len());
        self.out.definitions.push(Definition { name: id.name.clone(), kind, span: id.span, item });
    }

    /// Pass 1, as the checker's: every declared name, then enum values.
    fn declare_all(&mut self, spec: &ast::Spec) {
        for item in &spec.items {
            let at = item.span;
            match &item.kind {
                ItemKind::Const { name, .. } => self.define(name, SymbolKind::Const, at),
                ItemKind::Formula { name, .. } => self.define(name, SymbolKind::Formula, at),
                ItemKind::State { name, .. } => self.define(name, SymbolKind::State, at),
                ItemKind::ActionLabels { names } => names.iter().for_each(|n| self.define(n, SymbolKind::ActionLabel, at)),
                ItemKind::ActionVar { name, .. } => self.define(name, SymbolKind::ActionVar, at),
                ItemKind::Param { name, .. } => self.define(name, SymbolKind::Param, at),
                ItemKind::Unsafe { name: Some(n), .. } => self.define(n, SymbolKind::Unsafe, at),
                ItemKind::Goal { name: Some(n), .. } => self.define(n, SymbolKind::Goal, at),
                ItemKind::Label { name, .. } => self.define(name, SymbolKind::Label, at),
                ItemKind::Region { class, name, .. } => {
                    let kind = match class {
                        ast::RegionClass::Safe => SymbolKind::SafeRegion,
                        ast::RegionClass::Critical => SymbolKind::CriticalRegion,
                    };
                    self.define(name, kind, at);
                }
                ItemKind::Reward { name: Some(n), .. } => self.define(n, SymbolKind::Reward, at),
                ItemKind::Policy { body: ast::PolicyBody::Params(items) } => {
                    for pi in items {
                        if let ast::PolicyItem::Theta(settings) = pi {
                            settings.iter().for_each(|s| self.define(&s.key, SymbolKind::Theta, at));
                        }
                    }
                }
                _ => {}
            }
        }
        for item in &spec.items {
            if let ItemKind::State { ty: ast::VarType::Enum { variants }, .. } = &item.kind {
                variants.iter().for_each(|v| self.define(v, SymbolKind::EnumValue, item.span));
            }
        }
    }

    fn use_name(&mut self, name: &str, span: Span) {
        if let Some(&definition) = self.names.get(name) {
            if self.out.definitions.get(definition).is_some_and(|d| d.span.start != span.start) {
                self.out.references.push(Reference { span, definition });
            }
        }
    }

    fn use_ident(&mut self, id: &Ident) {
        self.use_name(&id.name, id.span);
    }

    fn expr(&mut self, e: &Expr) {
        // An explicit stack: expressions may nest deeply (the nesting limit bounds them, but
        // this walk must not be the first thing to overflow).
        let mut stack = vec![e];
        while let Some(e) = stack.pop() {
            match &e.kind {
                ExprKind::Var(name) => self.use_name(name, Span::new(e.span.start, e.span.start + name.len())),
                ExprKind::Primed(name) => self.use_name(name, Span::new(e.span.start, e.span.start + name.len())),
                ExprKind::Number { .. } | ExprKind::Bool(_) | ExprKind::UnsafeAtom | ExprKind::GoalAtom => {}
                ExprKind::Unary(_, a) => stack.push(a),
                ExprKind::Binary(_, a, b) => {
                    stack.push(b);
                    stack.push(a);
                }
                ExprKind::Call(_, args) => stack.extend(args.iter().rev()),
                ExprKind::If(c, a, b) => {
                    stack.push(b);
                    stack.push(a);
                    stack.push(c);
                }
            }
        }
    }

    fn command(&mut self, c: &ast::Command) {
        if let Some(a) = &c.action {
            self.use_ident(a);
        }
        self.expr(&c.guard);
        for b in &c.branches {
            if let Some(p) = &b.prob {
                self.expr(p);
            }
            for u in &b.updates {
                self.use_ident(&u.target);
                self.expr(&u.value);
            }
        }
    }

    fn property(&mut self, p: &ast::Property) {
        match &p.kind {
            ast::PropertyKind::Prob { path, bound, .. } => {
                match path {
                    ast::PathFormula::Eventually { bound, target } => {
                        if let Some(b) = bound {
                            self.expr(b);
                        }
                        self.expr(target);
                    }
                    ast::PathFormula::Until { stay, target } => {
                        self.expr(stay);
                        self.expr(target);
                    }
                }
                self.expr(bound);
            }
            ast::PropertyKind::Reward { reward, target, bound, .. } => {
                if let Some(r) = reward {
                    if let Some(&definition) = self.rewards.get(&r.name) {
                        self.out.references.push(Reference { span: r.span, definition });
                    }
                }
                self.expr(target);
                self.expr(bound);
            }
            ast::PropertyKind::Heldout { bound, grid, .. } => {
                self.expr(bound);
                if let Some(g) = grid {
                    self.expr(g);
                }
            }
            ast::PropertyKind::PolicySafe { horizon } => {
                if let Some(h) = horizon {
                    self.expr(h);
                }
            }
        }
    }

    /// Pass 2: every use in one item.
    fn item(&mut self, kind: &ItemKind) {
        match kind {
            ItemKind::Const { value, .. } | ItemKind::Formula { value, .. } | ItemKind::Delta { value } => self.expr(value),
            ItemKind::State { ty, init, .. } => {
                if let ast::VarType::Int { lo, hi } | ast::VarType::Real { lo, hi } = ty {
                    self.expr(lo);
                    self.expr(hi);
                }
                if let Some(i) = init {
                    self.expr(i);
                }
            }
            ItemKind::ActionLabels { .. } => {}
            ItemKind::ActionVar { lo, hi, .. } => {
                self.expr(lo);
                self.expr(hi);
            }
            ItemKind::Param { lo, hi, true_value, .. } => {
                self.expr(lo);
                self.expr(hi);
                if let Some(t) = true_value {
                    self.expr(t);
                }
            }
            ItemKind::Transitions { commands, products } => {
                commands.iter().for_each(|c| self.command(c));
                products.iter().flat_map(|p| p.parts.iter().flatten()).for_each(|c| self.command(c));
            }
            ItemKind::Dynamics { assignments } => {
                for a in assignments {
                    self.use_ident(&a.target);
                    self.expr(&a.value);
                }
            }
            ItemKind::Simulate { args, .. } => args.iter().for_each(|s| self.expr(&s.value)),
            ItemKind::Reward { body, .. } => match body {
                ast::RewardBody::Expr(e) => self.expr(e),
                ast::RewardBody::Struct(items) => {
                    for it in items {
                        if let Some(Some(a)) = &it.action {
                            self.use_ident(a);
                        }
                        self.expr(&it.guard);
                        self.expr(&it.value);
                    }
                }
            },
            ItemKind::Unsafe { pred, .. }
            | ItemKind::Goal { pred, .. }
            | ItemKind::Label { pred, .. }
            | ItemKind::Region { pred, .. }
            | ItemKind::Init { pred } => self.expr(pred),
            ItemKind::Ensemble { items } => {
                for it in items {
                    match it {
                        ast::EnsembleItem::Sample { param, sampling, .. } => {
                            self.use_ident(param);
                            if let ast::Sampling::Grid(n) | ast::Sampling::Latin(n) | ast::Sampling::Sobol(n) = sampling {
                                self.expr(n);
                            }
                        }
                        ast::EnsembleItem::Verdict { verdict: ast::VerdictSyntax::Fraction(e), .. } => self.expr(e),
                        ast::EnsembleItem::Verdict { verdict: ast::VerdictSyntax::Scenario { eps, confidence }, .. } => {
                            self.expr(eps);
                            self.expr(confidence);
                        }
                        ast::EnsembleItem::Verdict { .. } => {}
                        ast::EnsembleItem::Perturb { count, radii, .. } => {
                            self.expr(count);
                            for r in radii {
                                self.use_ident(&r.key);
                                self.expr(&r.value);
                            }
                        }
                        ast::EnsembleItem::ObservationNoise { value, .. } | ast::EnsembleItem::Seed { value, .. } => self.expr(value),
                    }
                }
            }
            // `kernel = rbf` names a kernel, not a declaration.
            ItemKind::Classifier { settings } | ItemKind::Search { settings } => {
                settings.iter().filter(|s| s.key.name != "kernel").for_each(|s| self.expr(&s.value));
            }
            ItemKind::Policy { body } => {
                if let ast::PolicyBody::Params(items) = body {
                    for pi in items {
                        match pi {
                            ast::PolicyItem::Theta(settings) => settings.iter().for_each(|s| self.expr(&s.value)),
                            ast::PolicyItem::Action(s) | ast::PolicyItem::Noise(s) => {
                                self.use_ident(&s.key);
                                self.expr(&s.value);
                            }
                        }
                    }
                }
            }
            ItemKind::Objective { body, .. } => match body {
                ast::ObjectiveBody::Expr(e) => self.expr(e),
                ast::ObjectiveBody::Return { horizon, discount } => {
                    horizon.iter().chain(discount.iter()).for_each(|e| self.expr(e));
                }
            },
            ItemKind::Start { values } => {
                for s in values {
                    self.use_ident(&s.key);
                    self.expr(&s.value);
                }
            }
            ItemKind::Verify { properties } | ItemKind::VerifyUnderShield { properties } => {
                properties.iter().for_each(|p| self.property(p));
            }
            ItemKind::Shield { items } => {
                for it in items {
                    match it {
                        ast::ShieldItem::Bound { value, .. } => self.expr(value),
                        ast::ShieldItem::Kind { .. } => {}
                        ast::ShieldItem::Require { property, .. } => self.property(property),
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn symbols(src: &str) -> Symbols {
        collect(&crate::parser::parse(src).unwrap())
    }

    /// Brute-force reference: every occurrence of `name` as a whole word outside comments.
    fn occurrences(src: &str, name: &str) -> Vec<usize> {
        let mut out = Vec::new();
        let bytes = src.as_bytes();
        let word = |b: u8| b.is_ascii_alphanumeric() || b == b'_';
        let mut from = 0;
        while let Some(i) = src.get(from..).and_then(|s| s.find(name)).map(|i| i + from) {
            let before = i.checked_sub(1).and_then(|j| bytes.get(j)).copied();
            let after = bytes.get(i + name.len()).copied();
            if !before.is_some_and(word) && !after.is_some_and(word) {
                out.push(i);
            }
            from = i + 1;
        }
        out
    }

    /// `src` with comments and string literals blanked (same length, so offsets stay).
    fn code_only(src: &str) -> String {
        let mut out = String::with_capacity(src.len());
        let (mut comment, mut string) = (false, false);
        let mut chars = src.chars().peekable();
        while let Some(c) = chars.next() {
            if comment && c == '\n' {
                comment = false;
            }
            if !comment && !string && c == '/' && chars.peek() == Some(&'/') {
                comment = true;
            }
            if !comment && c == '"' {
                string = !string;
                out.push(' ');
                continue;
            }
            let keep = if comment || string { ' ' } else { c };
            if keep == ' ' {
                out.extend(std::iter::repeat_n(' ', c.len_utf8()));
            } else {
                out.push(c);
            }
        }
        out
    }

    /// In every shipped spec without a scene (whose argument keys may repeat names), each
    /// declared name's declaration and uses are exactly its whole-word occurrences in the code.
    #[test]
    fn every_use_of_a_name_is_found() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs");
        let mut checked = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "safe") {
                continue;
            }
            let src = std::fs::read_to_string(&path).unwrap();
            if src.contains("simulate ") || src.contains("/*") {
                continue;
            }
            let s = symbols(&src);
            let code = code_only(&src);
            for (d, def) in s.definitions.iter().enumerate() {
                let mut found: Vec<usize> = s.uses(d).map(|sp| sp.start).chain([def.span.start]).collect();
                found.sort_unstable();
                assert_eq!(found, occurrences(&code, &def.name), "{} in {}", def.name, path.display());
            }
            checked += 1;
        }
        assert!(checked >= 5, "{checked} specs");
    }

    #[test]
    fn primes_settings_and_rewards_resolve() {
        let src = "spec s param k: real in [0, 1] state x: real in [0, 1] action u: real in [0, 1]
            dynamics { x' = x + k * u } unsafe x > 1 reward cost: x ensemble { k: grid 4 }
            policy { theta a = 0.1  u = a * x } start { x = 0.5 } verify { Rmin[cost](F x > 0) <= 3 }";
        let s = symbols(src);
        let uses = |name: &str| {
            let d = s.definitions.iter().position(|d| d.name == name).unwrap();
            s.uses(d).count()
        };
        assert_eq!(uses("x"), 7, "{:?}", s.references);
        assert_eq!(uses("k"), 2);
        assert_eq!(uses("u"), 2);
        assert_eq!(uses("a"), 1);
        assert_eq!(uses("cost"), 1);
        let at = src.find("x'").unwrap();
        assert_eq!(s.at(at).map(|d| s.definitions[d].name.as_str()), Some("x"));
    }

    #[test]
    fn duplicates_are_not_definitions() {
        let s = symbols("spec s const a = 1 const a = 2 state x: bool");
        assert_eq!(s.definitions.iter().filter(|d| d.name == "a").count(), 1);
    }
}
