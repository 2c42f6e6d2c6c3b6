//! The intermediate PRISM form → a safespec [`Spec`]: module renaming, synchronous
//! products of commands (one per action label), identifier sanitising, constants with overrides.

use crate::parse::{self, Cmd, File, ModuleBody, VarDecl};
use crate::PrismError;
use safespec_lang::ast::{
    Assignment, Branch, Command, Expr, ExprKind, Ident, Item, ItemKind, Product, RewardBody, RewardItem, ScalarType, Span, Spec, VarType,
};
use safespec_lang::nesting::MAX_TREE_DEPTH;
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// The PRISM model type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelType {
    /// `mdp` / `nondeterministic`.
    Mdp,
    /// `dtmc` / `probabilistic`: the spec is the MDP of the commands; checking it as a DTMC
    /// means merging the choices of each state uniformly
    /// (`safespec_compiler::mdp::Mdp::merge_choices_uniformly`, PRISM's rule), which changes
    /// nothing where guards do not overlap.
    Dtmc,
}

/// An imported model.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The spec, ready for [`safespec_lang::fmt::format_spec`] and the checker.
    pub spec: Spec,
    /// `(PRISM label name, safespec label name)`.
    pub labels: Vec<(String, String)>,
    /// The declared model type.
    pub model_type: ModelType,
    /// Non-fatal remarks (e.g. DTMC semantics).
    pub warnings: Vec<String>,
}

/// Words a spec name may not be besides the language's keywords
/// ([`safespec_lang::parser::KEYWORDS`]): property and setting words.
const RESERVED_EXTRA: &[&str] = &[
    "F",
    "U",
    "Pmax",
    "Pmin",
    "Rmax",
    "Rmin",
    "heldout",
    "fn",
    "safe",
    "grid",
    "horizon",
    "discount",
    "latin",
    "sobol",
    "verdict",
    "fraction",
    "perturb",
    "radius",
    "observation_noise",
    "seed",
    "corners",
    "all",
    "sound",
];

fn sanitize(name: &str) -> String {
    let name = name.trim_start_matches(['@', '"']);
    let mut s: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    if safespec_lang::parser::KEYWORDS.contains(&s.as_str()) || RESERVED_EXTRA.contains(&s.as_str()) {
        s.push('_');
    }
    s
}

fn syn(kind: ExprKind) -> Expr {
    Expr { kind, span: Span::default() }
}

fn item(kind: ItemKind) -> Item {
    Item { kind, span: Span::default() }
}

/// Rename identifiers in an expression (`f` returns the new name).
fn map_vars(e: &Expr, f: &dyn Fn(&str) -> String) -> Expr {
    let kind = match &e.kind {
        ExprKind::Var(v) => ExprKind::Var(f(v)),
        ExprKind::Primed(v) => ExprKind::Primed(f(v)),
        ExprKind::Unary(o, a) => ExprKind::Unary(*o, Box::new(map_vars(a, f))),
        ExprKind::Binary(o, a, b) => ExprKind::Binary(*o, Box::new(map_vars(a, f)), Box::new(map_vars(b, f))),
        ExprKind::Call(n, args) => ExprKind::Call(n.clone(), args.iter().map(|a| map_vars(a, f)).collect()),
        ExprKind::If(c, a, b) => ExprKind::If(Box::new(map_vars(c, f)), Box::new(map_vars(a, f)), Box::new(map_vars(b, f))),
        k => k.clone(),
    };
    Expr { kind, span: e.span }
}

struct FlatModule {
    vars: Vec<VarDecl>,
    commands: Vec<Cmd>,
}

fn rename_module(base: &FlatModule, pairs: &[(String, String)]) -> FlatModule {
    let map: HashMap<&str, &str> = pairs.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
    let f = |n: &str| map.get(n).map_or_else(|| n.to_string(), |m| (*m).to_string());
    FlatModule {
        vars: base
            .vars
            .iter()
            .map(|v| VarDecl {
                name: f(&v.name),
                range: v.range.as_ref().map(|(a, b)| (map_vars(a, &f), map_vars(b, &f))),
                init: v.init.as_ref().map(|i| map_vars(i, &f)),
            })
            .collect(),
        commands: base
            .commands
            .iter()
            .map(|c| Cmd {
                action: c.action.as_ref().map(|a| f(a)),
                guard: map_vars(&c.guard, &f),
                updates: c
                    .updates
                    .iter()
                    .map(|(p, asg)| (p.as_ref().map(|p| map_vars(p, &f)), asg.iter().map(|(n, e)| (f(n), map_vars(e, &f))).collect()))
                    .collect(),
                loc: c.loc,
            })
            .collect(),
    }
}

use crate::parse::Update;

/// Synchronising commands (one list per module) must update disjoint variables: every pair
/// of commands from two modules meets in some combination.
fn disjoint_updates(lists: &[Vec<&Cmd>]) -> Result<(), PrismError> {
    let writes = |c: &Cmd| c.updates.iter().flat_map(|(_, asg)| asg.iter().map(|(n, _)| n.clone())).collect::<BTreeSet<String>>();
    let sets: Vec<Vec<(&Cmd, BTreeSet<String>)>> = lists.iter().map(|l| l.iter().map(|c| (*c, writes(c))).collect()).collect();
    for (k, part) in sets.iter().enumerate() {
        for (c, mine) in part {
            for earlier in sets.iter().take(k) {
                if let Some(n) = earlier.iter().find_map(|(_, theirs)| mine.intersection(theirs).next()) {
                    return Err(PrismError::new(format!("variable {n} is updated by two synchronising commands"), c.loc.0, c.loc.1));
                }
            }
        }
    }
    Ok(())
}

/// Import PRISM source. `consts` are `NAME=value` overrides (values in PRISM syntax). The
/// labels named by `unsafe_label` and `goal_label` become the spec's `unsafe` and `goal`
/// predicates; without an unsafe label the spec declares `unsafe nothing: false`.
pub fn import(
    src: &str,
    consts: &[(String, String)],
    unsafe_label: Option<&str>,
    goal_label: Option<&str>,
) -> Result<Imported, PrismError> {
    match import_with(src, consts, unsafe_label, goal_label, &Extras::default()) {
        Ok((imported, _)) => Ok(imported),
        Err(ImportError::Model(e) | ImportError::Props { error: e, .. }) => Err(e),
    }
}

/// What properties add to an import ([`import_with`]): the constants and labels of their
/// files, the state formulas to turn into labels and the constant expressions (step bounds,
/// thresholds) to evaluate. Each item carries `origin`, the index of the properties text it
/// comes from, and its place there.
#[derive(Debug, Clone, Default)]
pub struct Extras {
    /// `const` declarations of properties files (after the model's; `--const` sets them too).
    pub consts: Vec<(usize, crate::props::PropConst)>,
    /// `label` declarations of properties files.
    pub labels: Vec<(usize, crate::props::PropLabel)>,
    /// State formulas, each to become a label of the spec.
    pub preds: Vec<(usize, crate::props::StateFormula)>,
    /// Constant expressions, each to become a constant of the spec.
    pub values: Vec<(usize, crate::props::StateFormula)>,
}

/// The names [`import_with`] gave the [`Extras`], in their order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtraNames {
    /// The spec label of each state formula (the MDP has a label of that name).
    pub preds: Vec<String>,
    /// The spec constant of each constant expression (the checked model's `consts`).
    pub values: Vec<String>,
    /// The model's reward structures in order, by PRISM name (`None`: unnamed); the MDP's
    /// reward structures are in the same order.
    pub rewards: Vec<Option<String>>,
}

/// An error of [`import_with`]: in the model, or in the properties text `origin`.
#[derive(Debug, Clone, PartialEq)]
pub enum ImportError {
    /// In the PRISM model.
    Model(PrismError),
    /// In properties text number `origin`.
    Props {
        /// The index of the properties text.
        origin: usize,
        /// The error, located in that text.
        error: PrismError,
    },
}

impl From<PrismError> for ImportError {
    fn from(e: PrismError) -> Self {
        ImportError::Model(e)
    }
}

/// [`import`] with the [`Extras`] of properties: their constants (overridable by `--const`),
/// their labels, a spec label per state formula and a spec constant per constant expression.
/// Identifiers and `"label"` references in the extras are resolved against the model and the
/// properties' own declarations; an unknown one is a located error in the properties text.
pub fn import_with(
    src: &str,
    consts: &[(String, String)],
    unsafe_label: Option<&str>,
    goal_label: Option<&str>,
    extras: &Extras,
) -> Result<(Imported, ExtraNames), ImportError> {
    let file: File = parse::parse_file(src)?;
    let warnings = Vec::new();
    let model_type = match &file.model_type {
        None => ModelType::Mdp,
        Some((t, _)) if t == "mdp" || t == "nondeterministic" => ModelType::Mdp,
        Some((t, _)) if t == "dtmc" || t == "probabilistic" => ModelType::Dtmc,
        Some((t, l)) => return Err(PrismError::new(format!("model type `{t}` is not supported (only dtmc and mdp)"), l.0, l.1).into()),
    };
    // Raw identifier → safespec identifier, unique.
    let mut names: BTreeMap<String, String> = BTreeMap::new();
    let mut used: BTreeSet<String> = BTreeSet::new();
    let mut declare = |raw: &str, names: &mut BTreeMap<String, String>| {
        if names.contains_key(raw) {
            return;
        }
        let mut s = sanitize(raw);
        while used.contains(&s) {
            s.push('_');
        }
        used.insert(s.clone());
        names.insert(raw.to_string(), s);
    };
    // Modules, with formulas expanded first and renaming resolved after (PRISM's order: in
    // `module M2 = M1 [p1=p2]`, a formula of M1 that mentions `p1` becomes M2's view of `p2`).
    let formulas = expand_formulas(&file.formulas)?;
    let mut flat: Vec<(String, FlatModule)> = Vec::new();
    let mut file = file;
    for m in std::mem::take(&mut file.modules) {
        let fm = match m.body {
            ModuleBody::Body { vars, commands } => inline_module(FlatModule { vars, commands }, &formulas)?,
            ModuleBody::Rename { base, pairs } => {
                let Some((_, b)) = flat.iter().find(|(n, _)| *n == base) else {
                    return Err(PrismError::new(format!("module `{base}` is not defined before its renaming"), m.loc.0, m.loc.1).into());
                };
                rename_module(b, &pairs)
            }
        };
        flat.push((m.name, fm));
    }
    if let Some((names, loc)) = &file.system {
        check_system(names, *loc, &flat)?;
    }
    for c in &file.consts {
        declare(&c.name, &mut names);
    }
    for (origin, c) in &extras.consts {
        if names.contains_key(&c.name) || file.formulas.iter().any(|(f, _)| *f == c.name) {
            return Err(props_err(*origin, "E0585", format!("constant `{}` is already declared", c.name), c.loc));
        }
        declare(&c.name, &mut names);
    }
    for (f, _) in &file.formulas {
        declare(f, &mut names);
    }
    for v in file.globals.iter().chain(flat.iter().flat_map(|(_, m)| m.vars.iter())) {
        declare(&v.name, &mut names);
    }
    let mut actions: Vec<String> = Vec::new();
    for (_, m) in &flat {
        for c in &m.commands {
            if let Some(a) = &c.action {
                if !actions.contains(a) {
                    actions.push(a.clone());
                }
            }
        }
    }
    let needs_tau = file.rewards.iter().any(|r| r.items.iter().any(|i| matches!(i.action, Some(None))));
    let tau = "tau".to_string();
    let mut all_actions = actions.clone();
    if needs_tau && !all_actions.contains(&tau) {
        all_actions.push(tau.clone());
    }
    // Actions live in their own namespace in PRISM (a constant and an action may share a name).
    for a in &all_actions {
        declare(&format!("@{a}"), &mut names);
    }
    let labels: Vec<(String, String)> = file
        .labels
        .iter()
        .map(|(l, _)| {
            let raw = format!("\"{l}");
            declare(&raw, &mut names);
            (l.clone(), names.get(&raw).cloned().unwrap_or_default())
        })
        .collect();
    let rn = |v: &str| names.get(v).cloned().unwrap_or_else(|| sanitize(v));
    let ra = |a: &str| rn(&format!("@{a}"));
    let fix = |e: &Expr| map_vars(e, &rn);

    let mut items = Vec::new();
    // Constants with overrides.
    let mut overrides: HashMap<&str, &str> = consts.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
    for c in &file.consts {
        let value = match overrides.remove(c.name.as_str()) {
            Some(text) => const_value(&c.name, text)?,
            None => match &c.value {
                Some(v) => v.clone(),
                None => {
                    return Err(PrismError::new(
                        format!("constant `{}` has no value; pass --const {}=VALUE", c.name, c.name),
                        c.loc.0,
                        c.loc.1,
                    )
                    .into())
                }
            },
        };
        let ty = match c.ty.as_deref() {
            Some("int") => Some(ScalarType::Int),
            Some("double") => Some(ScalarType::Real),
            Some("bool") => Some(ScalarType::Bool),
            _ => None,
        };
        items.push(item(ItemKind::Const { name: Ident::synthetic(&rn(&c.name)), ty, value: fix(&value) }));
    }
    for (origin, c) in &extras.consts {
        let value = match overrides.remove(c.name.as_str()) {
            Some(text) => const_value(&c.name, text)?,
            None => match &c.value {
                Some(v) => {
                    known_names(v, &names, &[], *origin, c.loc)?;
                    v.clone()
                }
                None => {
                    return Err(props_err(
                        *origin,
                        "E0586",
                        format!("constant `{}` has no value; pass --const {}=VALUE", c.name, c.name),
                        c.loc,
                    ))
                }
            },
        };
        let ty = match c.ty.as_deref() {
            Some("int") => Some(ScalarType::Int),
            Some("double") => Some(ScalarType::Real),
            Some("bool") => Some(ScalarType::Bool),
            _ => None,
        };
        items.push(item(ItemKind::Const { name: Ident::synthetic(&rn(&c.name)), ty, value: fix(&value) }));
    }
    if let Some((k, _)) = overrides.iter().next() {
        return Err(PrismError::new(format!("--const {k}: the model has no constant of that name"), 0, 0).into());
    }
    let mut extra_names = ExtraNames { rewards: file.rewards.iter().map(|r| r.name.clone()).collect(), ..ExtraNames::default() };
    let synthetic = |base: &str, i: usize| {
        let mut n = format!("{base}_{i}");
        while names.values().any(|v| *v == n) {
            n.push('_');
        }
        n
    };
    for (i, (origin, v)) in extras.values.iter().enumerate() {
        known_names(&v.expr, &names, &[], *origin, v.loc)?;
        let n = synthetic("prop_value", i + 1);
        items.push(item(ItemKind::Const { name: Ident::synthetic(&n), ty: None, value: fix(&v.expr) }));
        extra_names.values.push(n);
    }
    let mut all_labels = file.labels.clone();
    for (origin, l) in &extras.labels {
        if all_labels.iter().any(|(n, _)| *n == l.name) {
            return Err(props_err(*origin, "E0585", format!("label \"{}\" is already declared", l.name), l.loc));
        }
        all_labels.push((l.name.clone(), l.pred.clone()));
    }
    let mut pred_items = Vec::new();
    for (i, (origin, p)) in extras.preds.iter().enumerate() {
        let e = expand_labels(&p.expr, &all_labels);
        known_names(&e, &names, &all_labels, *origin, p.loc)?;
        let n = synthetic("prop_state", i + 1);
        pred_items.push(item(ItemKind::Label { name: Ident::synthetic(&n), pred: fix(&e) }));
        extra_names.preds.push(n);
    }
    for (f, e) in &file.formulas {
        items.push(item(ItemKind::Formula { name: Ident::synthetic(&rn(f)), value: fix(e) }));
    }
    for v in file.globals.iter().chain(flat.iter().flat_map(|(_, m)| m.vars.iter())) {
        let ty = match &v.range {
            None => VarType::Bool,
            Some((a, b)) => VarType::Int { lo: fix(a), hi: fix(b) },
        };
        items.push(item(ItemKind::State { name: Ident::synthetic(&rn(&v.name)), ty, init: v.init.as_ref().map(fix), unit: None }));
    }
    if let Some((pred, l)) = &file.init {
        if let Some(v) = file.globals.iter().chain(flat.iter().flat_map(|(_, m)| m.vars.iter())).find(|v| v.init.is_some()) {
            return Err(PrismError::new(
                format!("variable `{}` has an `init` value although the model has an `init … endinit` block (PRISM refuses both)", v.name),
                l.0,
                l.1,
            )
            .into());
        }
        items.push(item(ItemKind::Init { pred: fix(pred) }));
    }
    if !all_actions.is_empty() {
        items.push(item(ItemKind::ActionLabels { names: all_actions.iter().map(|a| Ident::synthetic(&ra(a))).collect() }));
    }
    // Commands: unlabelled ones as they are; labelled ones as the product over the modules
    // whose alphabet contains the label.
    let mut commands = Vec::new();
    let to_command = |action: Option<String>, guard: Expr, updates: Vec<Update>| Command {
        action: action.map(|a| Ident::synthetic(&ra(&a))),
        guard: fix(&guard),
        branches: updates
            .into_iter()
            .map(|(p, asg)| Branch {
                prob: p.as_ref().map(fix),
                upper: None,
                updates: asg
                    .iter()
                    .map(|(n, e)| Assignment { target: Ident::synthetic(&rn(n)), value: fix(e), span: Span::default() })
                    .collect(),
                span: Span::default(),
            })
            .collect(),
        span: Span::default(),
    };
    for (_, m) in &flat {
        for c in m.commands.iter().filter(|c| c.action.is_none()) {
            let action = needs_tau.then(|| tau.clone());
            commands.push(to_command(action, c.guard.clone(), c.updates.clone()));
        }
    }
    // Labelled commands: one product per label over the modules whose alphabet contains it
    // (formed during exploration; the spec text shows every combination).
    let mut products = Vec::new();
    for a in &actions {
        let lists: Vec<Vec<&Cmd>> = flat
            .iter()
            .map(|(_, m)| m.commands.iter().filter(|c| c.action.as_deref() == Some(a.as_str())).collect::<Vec<_>>())
            .filter(|l| !l.is_empty())
            .collect();
        disjoint_updates(&lists)?;
        let parts =
            lists.iter().map(|l| l.iter().map(|c| to_command(Some(a.clone()), c.guard.clone(), c.updates.clone())).collect()).collect();
        products.push(Product { action: Ident::synthetic(&ra(a)), parts, span: Span::default() });
    }
    items.push(item(ItemKind::Transitions { commands, products }));
    for ((_, e), (_, safe)) in file.labels.iter().zip(&labels) {
        items.push(item(ItemKind::Label { name: Ident::synthetic(safe), pred: fix(&expand_labels(e, &file.labels)) }));
    }
    items.extend(pred_items);
    let label_pred = |name: &str| -> Result<Expr, PrismError> {
        let Some((_, e)) = file.labels.iter().find(|(l, _)| l == name) else {
            let known: Vec<&str> = file.labels.iter().map(|(l, _)| l.as_str()).collect();
            return Err(PrismError::new(format!("no label \"{name}\" in the model (labels: {})", known.join(", ")), 0, 0));
        };
        Ok(fix(&expand_labels(e, &file.labels)))
    };
    let fresh = |base: &str| {
        let mut n = sanitize(base);
        while names.values().any(|v| *v == n) {
            n.push('_');
        }
        n
    };
    match unsafe_label {
        Some(l) => {
            items.push(item(ItemKind::Unsafe { name: Some(Ident::synthetic(&fresh(&format!("{l}_unsafe")))), pred: label_pred(l)? }))
        }
        None => items.push(item(ItemKind::Unsafe { name: Some(Ident::synthetic(&fresh("nothing"))), pred: syn(ExprKind::Bool(false)) })),
    }
    if let Some(g) = goal_label {
        items.push(item(ItemKind::Goal { name: Some(Ident::synthetic(&fresh(&format!("{g}_goal")))), pred: label_pred(g)? }));
    }
    for r in &file.rewards {
        let items_r = r
            .items
            .iter()
            .map(|i| RewardItem {
                action: i.action.as_ref().map(|a| Some(Ident::synthetic(&ra(a.as_deref().unwrap_or("tau"))))),
                guard: fix(&i.guard),
                value: fix(&i.value),
                span: Span::default(),
            })
            .collect();
        items.push(item(ItemKind::Reward {
            name: r.name.as_ref().map(|n| Ident::synthetic(&sanitize(n))),
            body: RewardBody::Struct(items_r),
        }));
    }
    // Synchronised products (`g1 & g2 & …`, `p1 * p2 * …`) and label expansion make trees
    // deeper than any expression of the source: bound them before anything recurses on them.
    if let Some(depth) = items.iter().map(item_depth).max().filter(|d| *d > MAX_TREE_DEPTH) {
        return Err(
            parse::too_deep(&format!("after synchronising modules and expanding labels, an expression ({depth} levels) is"), 0, 0).into()
        );
    }
    Ok((Imported { spec: Spec { name: Ident::synthetic("imported"), items }, labels, model_type, warnings }, extra_names))
}

fn props_err(origin: usize, code: &str, message: String, loc: parse::Loc) -> ImportError {
    ImportError::Props { origin, error: PrismError::new(format!("safespec::{code}: {message}"), loc.0, loc.1) }
}

/// Every identifier of a properties expression `e` must be a constant, formula or variable
/// of the model (or a constant of the properties); every `"label"` one of `labels` (which
/// [`expand_labels`] has already inlined, so one left over is unknown).
fn known_names(
    e: &Expr,
    names: &BTreeMap<String, String>,
    labels: &[(String, Expr)],
    origin: usize,
    loc: parse::Loc,
) -> Result<(), ImportError> {
    for v in mentions(e) {
        if let Some(label) = v.strip_prefix('"') {
            if label == "init" || label == "deadlock" {
                return Err(props_err(
                    origin,
                    "E0587",
                    format!("the built-in label \"{label}\" is not supported in properties (write the state formula it stands for)"),
                    loc,
                ));
            }
            let known: Vec<&str> = labels.iter().map(|(l, _)| l.as_str()).collect();
            return Err(props_err(
                origin,
                "E0585",
                format!("no label \"{label}\" in the model or properties (labels: {})", known.join(", ")),
                loc,
            ));
        }
        if !names.contains_key(&v) {
            return Err(props_err(
                origin,
                "E0585",
                format!("unknown identifier `{v}`: not a constant, formula or variable of the model"),
                loc,
            ));
        }
    }
    Ok(())
}

/// A `system` block composing modules with `||` is PRISM's default composition when it names
/// every module exactly once; anything else is refused at the name.
fn check_system(names: &[(String, parse::Loc)], loc: parse::Loc, flat: &[(String, FlatModule)]) -> Result<(), PrismError> {
    let mut seen: BTreeSet<&str> = BTreeSet::new();
    for (n, l) in names {
        if !flat.iter().any(|(m, _)| m == n) {
            return Err(PrismError::new(format!("`system … endsystem`: no module `{n}`"), l.0, l.1));
        }
        if !seen.insert(n.as_str()) {
            return Err(PrismError::new(format!("`system … endsystem`: module `{n}` appears twice"), l.0, l.1));
        }
    }
    if let Some((m, _)) = flat.iter().find(|(m, _)| !seen.contains(m.as_str())) {
        return Err(PrismError::new(
            format!("`system … endsystem` leaves out module `{m}` (safespec composes every module with `||`)"),
            loc.0,
            loc.1,
        ));
    }
    Ok(())
}

/// Every formula with the formulas it mentions inlined, in any order of definition; a cycle or
/// a body deeper than [`MAX_TREE_DEPTH`] after inlining is an error.
fn expand_formulas(formulas: &[(String, Expr)]) -> Result<HashMap<String, Expr>, PrismError> {
    let names: BTreeSet<&str> = formulas.iter().map(|(n, _)| n.as_str()).collect();
    let mut done: HashMap<String, Expr> = HashMap::new();
    let mut pending: Vec<&(String, Expr)> = formulas.iter().collect();
    while !pending.is_empty() {
        let before = pending.len();
        let mut still = Vec::new();
        for f in pending {
            let ready = mentions(&f.1).iter().all(|v| !names.contains(v.as_str()) || done.contains_key(v.as_str()));
            if ready {
                let e = inline(&f.1, &done);
                check_depth(&e, &format!("formula `{}` after inlining the formulas it uses", f.0))?;
                done.insert(f.0.clone(), e);
            } else {
                still.push(f);
            }
        }
        if still.len() == before {
            let cyclic: Vec<&str> = still.iter().map(|f| f.0.as_str()).collect();
            return Err(PrismError::new(format!("formulas depend on each other in a cycle: {}", cyclic.join(", ")), 0, 0));
        }
        pending = still;
    }
    Ok(done)
}

/// The identifiers an expression mentions.
fn mentions(e: &Expr) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![e];
    while let Some(x) = stack.pop() {
        match &x.kind {
            ExprKind::Var(v) | ExprKind::Primed(v) => out.push(v.clone()),
            ExprKind::Unary(_, a) => stack.push(a),
            ExprKind::Binary(_, a, b) => stack.extend([&**a, &**b]),
            ExprKind::Call(_, args) => stack.extend(args.iter()),
            ExprKind::If(c, a, b) => stack.extend([&**c, &**a, &**b]),
            _ => {}
        }
    }
    out
}

/// Replace formula names by their (already expanded) bodies. Recursion depth is the depth of
/// `e`, which the nesting scan bounds.
fn inline(e: &Expr, formulas: &HashMap<String, Expr>) -> Expr {
    let kind = match &e.kind {
        ExprKind::Var(v) => match formulas.get(v) {
            Some(body) => return body.clone(),
            None => ExprKind::Var(v.clone()),
        },
        ExprKind::Unary(o, a) => ExprKind::Unary(*o, Box::new(inline(a, formulas))),
        ExprKind::Binary(o, a, b) => ExprKind::Binary(*o, Box::new(inline(a, formulas)), Box::new(inline(b, formulas))),
        ExprKind::Call(n, args) => ExprKind::Call(n.clone(), args.iter().map(|a| inline(a, formulas)).collect()),
        ExprKind::If(c, a, b) => ExprKind::If(Box::new(inline(c, formulas)), Box::new(inline(a, formulas)), Box::new(inline(b, formulas))),
        k => k.clone(),
    };
    Expr { kind, span: e.span }
}

fn check_depth(e: &Expr, what: &str) -> Result<(), PrismError> {
    let depth = safespec_lang::nesting::expr_depth(e);
    if depth > MAX_TREE_DEPTH {
        return Err(parse::too_deep(&format!("{what}, an expression ({depth} levels) is"), 0, 0));
    }
    Ok(())
}

/// A module body with every formula inlined (guards, probabilities, updates, ranges, inits).
fn inline_module(m: FlatModule, formulas: &HashMap<String, Expr>) -> Result<FlatModule, PrismError> {
    if formulas.is_empty() {
        return Ok(m);
    }
    let f = |e: &Expr| -> Result<Expr, PrismError> {
        let x = inline(e, formulas);
        check_depth(&x, "after inlining formulas")?;
        Ok(x)
    };
    let vars = m
        .vars
        .into_iter()
        .map(|v| {
            Ok(VarDecl {
                name: v.name,
                range: v.range.map(|(a, b)| Ok::<_, PrismError>((f(&a)?, f(&b)?))).transpose()?,
                init: v.init.map(|i| f(&i)).transpose()?,
            })
        })
        .collect::<Result<Vec<_>, PrismError>>()?;
    let commands = m
        .commands
        .into_iter()
        .map(|c| {
            let updates = c
                .updates
                .iter()
                .map(|(p, asg)| {
                    let p = p.as_ref().map(&f).transpose()?;
                    let asg = asg.iter().map(|(n, e)| Ok((n.clone(), f(e)?))).collect::<Result<Vec<_>, PrismError>>()?;
                    Ok((p, asg))
                })
                .collect::<Result<Vec<_>, PrismError>>()?;
            Ok(Cmd { action: c.action, guard: f(&c.guard)?, updates, loc: c.loc })
        })
        .collect::<Result<Vec<_>, PrismError>>()?;
    Ok(FlatModule { vars, commands })
}

/// A `--const NAME=VALUE` override: a number or a constant expression over numbers (`-3`,
/// `1/3`, `true`), never a name.
fn const_value(name: &str, text: &str) -> Result<Expr, PrismError> {
    let not_number = || PrismError::new(format!("--const {name}={text}: `{text}` is not a number"), 0, 0);
    let e = parse::parse_expr(text).map_err(|e| if e.message.starts_with("safespec::E0003") { e } else { not_number() })?;
    let mut stack = vec![&e];
    while let Some(x) = stack.pop() {
        match &x.kind {
            ExprKind::Var(_) | ExprKind::Primed(_) | ExprKind::UnsafeAtom | ExprKind::GoalAtom => return Err(not_number()),
            ExprKind::Unary(_, a) => stack.push(a),
            ExprKind::Binary(_, a, b) => stack.extend([&**a, &**b]),
            ExprKind::Call(_, args) => stack.extend(args.iter()),
            ExprKind::If(c, a, b) => stack.extend([&**c, &**a, &**b]),
            ExprKind::Number { .. } | ExprKind::Bool(_) => {}
        }
    }
    Ok(e)
}

/// The depth of the deepest expression of an item the import produces.
fn item_depth(it: &Item) -> usize {
    let d = safespec_lang::nesting::expr_depth;
    match &it.kind {
        ItemKind::Const { value, .. } | ItemKind::Formula { value, .. } => d(value),
        ItemKind::State { ty, init, .. } => {
            let range = match ty {
                VarType::Int { lo, hi } | VarType::Real { lo, hi } => d(lo).max(d(hi)),
                _ => 0,
            };
            range.max(init.as_ref().map_or(0, d))
        }
        ItemKind::Transitions { commands, products } => {
            let command = |c: &Command| {
                let branches = c.branches.iter().map(|b| {
                    let updates = b.updates.iter().map(|u| d(&u.value)).max().unwrap_or(0);
                    updates.max(b.prob.as_ref().map_or(0, d))
                });
                branches.max().unwrap_or(0).max(d(&c.guard))
            };
            // A combination's guard and probabilities chain the parts' with one operator
            // between each two (left-nested: the first part sits deepest).
            let product = |p: &Product| p.parts.iter().flatten().map(command).max().unwrap_or(0) + p.parts.len().saturating_sub(1);
            commands.iter().map(command).chain(products.iter().map(product)).max().unwrap_or(0)
        }
        ItemKind::Label { pred, .. } | ItemKind::Unsafe { pred, .. } | ItemKind::Goal { pred, .. } | ItemKind::Init { pred } => d(pred),
        ItemKind::Reward { body: RewardBody::Struct(items), .. } => items.iter().map(|i| d(&i.guard).max(d(&i.value))).max().unwrap_or(0),
        ItemKind::Reward { body: RewardBody::Expr(e), .. } => d(e),
        _ => 0,
    }
}

/// Replace `"label"` references inside label bodies by the label's expression.
fn expand_labels(e: &Expr, labels: &[(String, Expr)]) -> Expr {
    fn go(e: &Expr, labels: &[(String, Expr)], depth: usize) -> Expr {
        let kind = match &e.kind {
            ExprKind::Var(v) if v.starts_with('"') && depth < 16 => {
                let name = v.trim_start_matches('"');
                match labels.iter().find(|(l, _)| l == name) {
                    Some((_, body)) => return go(body, labels, depth + 1),
                    None => ExprKind::Var(v.clone()),
                }
            }
            ExprKind::Unary(o, a) => ExprKind::Unary(*o, Box::new(go(a, labels, depth))),
            ExprKind::Binary(o, a, b) => ExprKind::Binary(*o, Box::new(go(a, labels, depth)), Box::new(go(b, labels, depth))),
            ExprKind::If(c, a, b) => {
                ExprKind::If(Box::new(go(c, labels, depth)), Box::new(go(a, labels, depth)), Box::new(go(b, labels, depth)))
            }
            k => k.clone(),
        };
        Expr { kind, span: e.span }
    }
    go(e, labels, 0)
}
