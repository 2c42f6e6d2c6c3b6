//! Property tests: formatting round-trips, idempotence, and "never panics" on arbitrary input.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use proptest::prelude::*;
use safespec_lang::ast::*;
use safespec_lang::fmt::{format_spec, MAX_WIDTH};
use safespec_lang::{check_source, parser::parse};

const NAMES: &[&str] = &["x", "y", "u", "p", "th0", "speed", "egg", "n_1", "on_table", "go"];

fn ident() -> impl Strategy<Value = Ident> {
    prop::sample::select(NAMES).prop_map(Ident::synthetic)
}

fn number() -> impl Strategy<Value = Expr> {
    prop_oneof![
        (0u32..1000).prop_map(|n| n.to_string()),
        (0u32..100, 1u32..100).prop_map(|(a, b)| format!("{a}.{b}")),
        (1u32..10, -5i32..5).prop_map(|(a, e)| format!("{a}e{e}")),
        (1u32..10, 0u32..5).prop_map(|(a, e)| format!("{a}.5E+{e}")),
    ]
    .prop_map(|text| {
        let is_int = !text.contains(['.', 'e', 'E']);
        let value = text.parse::<f64>().unwrap();
        Expr::synthetic(ExprKind::Number { text, value, is_int })
    })
}

fn binop() -> impl Strategy<Value = BinOp> {
    prop::sample::select(vec![
        BinOp::Implies,
        BinOp::Or,
        BinOp::And,
        BinOp::Eq,
        BinOp::Ne,
        BinOp::Lt,
        BinOp::Le,
        BinOp::Gt,
        BinOp::Ge,
        BinOp::Add,
        BinOp::Sub,
        BinOp::Mul,
        BinOp::Div,
        BinOp::Pow,
    ])
}

fn expr() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![
        number(),
        any::<bool>().prop_map(|b| Expr::synthetic(ExprKind::Bool(b))),
        ident().prop_map(|i| Expr::synthetic(ExprKind::Var(i.name))),
        ident().prop_map(|i| Expr::synthetic(ExprKind::Primed(i.name))),
        Just(Expr::synthetic(ExprKind::UnsafeAtom)),
    ];
    leaf.prop_recursive(4, 32, 3, |inner| {
        prop_oneof![
            (prop::sample::select(vec![UnOp::Neg, UnOp::Not]), inner.clone())
                .prop_map(|(op, a)| Expr::synthetic(ExprKind::Unary(op, Box::new(a)))),
            (binop(), inner.clone(), inner.clone()).prop_map(|(op, a, b)| Expr::synthetic(ExprKind::Binary(op, Box::new(a), Box::new(b)))),
            (prop::sample::select(vec!["min", "max", "ln", "exp", "foo"]), prop::collection::vec(inner.clone(), 1..3))
                .prop_map(|(f, args)| Expr::synthetic(ExprKind::Call(Ident::synthetic(f), args))),
            (inner.clone(), inner.clone(), inner).prop_map(|(c, a, b)| Expr::synthetic(ExprKind::If(
                Box::new(c),
                Box::new(a),
                Box::new(b)
            ))),
        ]
    })
}

/// A wide expression: a chain of 4–24 random operands and operators (left-nested), so that
/// formatted lines go well past the 100-column limit and must wrap.
fn long_expr() -> impl Strategy<Value = Expr> {
    (expr(), prop::collection::vec((binop(), expr()), 4..24)).prop_map(|(first, rest)| {
        rest.into_iter().fold(first, |acc, (op, e)| Expr::synthetic(ExprKind::Binary(op, Box::new(acc), Box::new(e))))
    })
}

/// Items whose expressions are long: formulas, dynamics, commands with long guards and
/// updates, long sums in function calls, properties.
fn long_item_kind() -> impl Strategy<Value = ItemKind> {
    let assignment = || (ident(), long_expr()).prop_map(|(target, value)| Assignment { target, value, span: Span::default() });
    let branch = (long_expr(), prop::collection::vec(assignment(), 1..4)).prop_map(|(p, updates)| Branch {
        prob: Some(p),
        upper: None,
        updates,
        span: Span::default(),
    });
    let command = (prop::option::of(ident()), long_expr(), prop::collection::vec(branch, 1..4))
        .prop_map(|(action, guard, branches)| Command { action, guard, branches, span: Span::default() });
    prop_oneof![
        (ident(), long_expr()).prop_map(|(name, value)| ItemKind::Formula { name, value }),
        (ident(), prop::collection::vec(long_expr(), 1..5))
            .prop_map(|(name, args)| ItemKind::Formula { name: name.clone(), value: Expr::synthetic(ExprKind::Call(name, args)) }),
        prop::collection::vec(assignment(), 1..3).prop_map(|assignments| ItemKind::Dynamics { assignments }),
        prop::collection::vec(command, 1..3).prop_map(|commands| ItemKind::Transitions { commands, products: Vec::new() }),
        (prop::option::of(ident()), long_expr()).prop_map(|(name, pred)| ItemKind::Unsafe { name, pred }),
        (long_expr(), long_expr(), long_expr()).prop_map(|(c, a, b)| ItemKind::Formula {
            name: Ident::synthetic("f"),
            value: Expr::synthetic(ExprKind::If(Box::new(c), Box::new(a), Box::new(b)))
        }),
        (long_expr(), long_expr()).prop_map(|(stay, target)| ItemKind::Verify {
            properties: vec![Property {
                name: None,
                kind: PropertyKind::Prob {
                    opt: Opt::Max,
                    path: PathFormula::Until { stay, target },
                    cmp: Cmp::Le,
                    bound: Expr::synthetic(ExprKind::Bool(true))
                },
                span: Span::default(),
            }]
        }),
        prop::collection::vec(setting(), 4..12).prop_map(|values| ItemKind::Start { values }),
    ]
}

fn long_spec() -> impl Strategy<Value = Spec> {
    (ident(), prop::collection::vec(long_item_kind(), 1..4))
        .prop_map(|(name, kinds)| Spec { name, items: kinds.into_iter().map(|kind| Item { kind, span: Span::default() }).collect() })
}

fn setting() -> impl Strategy<Value = Setting> {
    (ident(), expr()).prop_map(|(key, value)| Setting { key, value })
}

fn assignment() -> impl Strategy<Value = Assignment> {
    (ident(), expr()).prop_map(|(target, value)| Assignment { target, value, span: Span::default() })
}

fn unit() -> impl Strategy<Value = Option<String>> {
    prop::option::of(prop::sample::select(vec!["m", "kg m", "rad/s"]).prop_map(str::to_string))
}

fn var_type() -> impl Strategy<Value = VarType> {
    prop_oneof![
        Just(VarType::Bool),
        (expr(), expr()).prop_map(|(lo, hi)| VarType::Int { lo, hi }),
        (expr(), expr()).prop_map(|(lo, hi)| VarType::Real { lo, hi }),
        prop::collection::vec(ident(), 1..4).prop_map(|variants| VarType::Enum { variants }),
    ]
}

fn command() -> impl Strategy<Value = Command> {
    // An interval branch `[lo, hi]: …` has both ends (an upper end needs a lower one).
    let branch = (prop::option::of(expr()), prop::option::of(expr()), prop::collection::vec(assignment(), 0..3)).prop_map(
        |(prob, upper, updates)| Branch { upper: if prob.is_some() { upper } else { None }, prob, updates, span: Span::default() },
    );
    // `true + p: …` always parses as one branch with probability `true + p`, so a branch
    // without a probability followed by others is not a tree the parser can produce.
    (prop::option::of(ident()), expr(), prop::collection::vec(branch, 1..3), expr()).prop_map(|(action, guard, mut branches, p)| {
        if branches.len() > 1 {
            for b in &mut branches {
                b.prob.get_or_insert_with(|| p.clone());
            }
        }
        Command { action, guard, branches, span: Span::default() }
    })
}

fn property() -> impl Strategy<Value = Property> {
    let cmp = prop::sample::select(vec![Cmp::Lt, Cmp::Le, Cmp::Gt, Cmp::Ge, Cmp::Eq]);
    let opt = prop::sample::select(vec![Opt::Max, Opt::Min]);
    let path = prop_oneof![
        (prop::option::of(expr()), expr()).prop_map(|(bound, target)| PathFormula::Eventually { bound, target }),
        (expr(), expr()).prop_map(|(stay, target)| PathFormula::Until { stay, target }),
    ];
    let kind =
        prop_oneof![
            (opt.clone(), path, cmp.clone(), expr()).prop_map(|(opt, path, cmp, bound)| PropertyKind::Prob { opt, path, cmp, bound }),
            (opt, prop::option::of(ident()), expr(), cmp.clone(), expr())
                .prop_map(|(opt, reward, target, cmp, bound)| PropertyKind::Reward { opt, reward, target, cmp, bound }),
            (cmp, expr(), prop::option::of(expr())).prop_map(|(cmp, bound, grid)| PropertyKind::Heldout { cmp, bound, grid }),
            prop::option::of(expr()).prop_map(|horizon| PropertyKind::PolicySafe { horizon }),
        ];
    (prop::option::of(ident()), kind).prop_map(|(name, kind)| Property { name, kind, span: Span::default() })
}

fn ensemble_item() -> impl Strategy<Value = EnsembleItem> {
    let sampling = prop_oneof![
        Just(Sampling::Corners),
        expr().prop_map(Sampling::Grid),
        expr().prop_map(Sampling::Latin),
        expr().prop_map(Sampling::Sobol),
    ];
    let verdict = prop_oneof![
        Just(VerdictSyntax::All),
        Just(VerdictSyntax::Sound),
        expr().prop_map(VerdictSyntax::Fraction),
        (expr(), expr()).prop_map(|(eps, confidence)| VerdictSyntax::Scenario { eps, confidence }),
    ];
    let s = Span::default();
    prop_oneof![
        (ident(), sampling).prop_map(move |(param, sampling)| EnsembleItem::Sample { param, sampling, span: s }),
        verdict.prop_map(move |verdict| EnsembleItem::Verdict { verdict, span: s }),
        (expr(), prop::collection::vec(setting(), 0..3)).prop_map(move |(count, radii)| EnsembleItem::Perturb { count, radii, span: s }),
        expr().prop_map(move |value| EnsembleItem::ObservationNoise { value, span: s }),
        expr().prop_map(move |value| EnsembleItem::Seed { value, span: s }),
    ]
}

fn item_kind() -> impl Strategy<Value = ItemKind> {
    let reward_item = (prop::option::of(prop::option::of(ident())), expr(), expr()).prop_map(|(action, guard, value)| RewardItem {
        action,
        guard,
        value,
        span: Span::default(),
    });
    let policy_item = prop_oneof![
        prop::collection::vec(setting(), 1..3).prop_map(PolicyItem::Theta),
        setting().prop_map(PolicyItem::Action),
        setting().prop_map(PolicyItem::Noise),
    ];
    prop_oneof![
        (ident(), prop::option::of(prop::sample::select(vec![ScalarType::Int, ScalarType::Real, ScalarType::Bool])), expr())
            .prop_map(|(name, ty, value)| ItemKind::Const { name, ty, value }),
        (ident(), expr()).prop_map(|(name, value)| ItemKind::Formula { name, value }),
        (ident(), var_type(), prop::option::of(expr()), unit()).prop_map(|(name, ty, init, unit)| ItemKind::State { name, ty, init, unit }),
        prop::collection::vec(ident(), 1..4).prop_map(|names| ItemKind::ActionLabels { names }),
        (ident(), expr(), expr(), unit()).prop_map(|(name, lo, hi, unit)| ItemKind::ActionVar { name, lo, hi, unit }),
        (ident(), expr(), expr(), prop::option::of(expr()), unit()).prop_map(|(name, lo, hi, true_value, unit)| ItemKind::Param {
            name,
            lo,
            hi,
            true_value,
            unit
        }),
        expr().prop_map(|value| ItemKind::Delta { value }),
        prop::collection::vec(command(), 0..3).prop_map(|commands| ItemKind::Transitions { commands, products: Vec::new() }),
        prop::collection::vec(assignment(), 0..3).prop_map(|assignments| ItemKind::Dynamics { assignments }),
        (ident(), prop::collection::vec(setting(), 0..3)).prop_map(|(scene, args)| ItemKind::Simulate { scene, args }),
        (prop::option::of(ident()), expr()).prop_map(|(name, e)| ItemKind::Reward { name, body: RewardBody::Expr(e) }),
        (prop::option::of(ident()), prop::collection::vec(reward_item, 0..3))
            .prop_map(|(name, items)| ItemKind::Reward { name, body: RewardBody::Struct(items) }),
        (prop::option::of(ident()), expr()).prop_map(|(name, pred)| ItemKind::Unsafe { name, pred }),
        (prop::option::of(ident()), expr()).prop_map(|(name, pred)| ItemKind::Goal { name, pred }),
        (ident(), expr()).prop_map(|(name, pred)| ItemKind::Label { name, pred }),
        (prop::sample::select(vec![RegionClass::Safe, RegionClass::Critical]), ident(), expr())
            .prop_map(|(class, name, pred)| ItemKind::Region { class, name, pred }),
        prop::collection::vec(ensemble_item(), 0..4).prop_map(|items| ItemKind::Ensemble { items }),
        prop::collection::vec(setting(), 0..3).prop_map(|settings| ItemKind::Classifier { settings }),
        prop::collection::vec(setting(), 0..3).prop_map(|settings| ItemKind::Search { settings }),
        Just(ItemKind::Policy { body: PolicyBody::Tabular }),
        prop::collection::vec(policy_item, 0..3).prop_map(|items| ItemKind::Policy { body: PolicyBody::Params(items) }),
        (prop::sample::select(vec![Sense::Minimize, Sense::Maximize]), expr())
            .prop_map(|(sense, e)| ItemKind::Objective { sense, body: ObjectiveBody::Expr(e) }),
        (prop::sample::select(vec![Sense::Minimize, Sense::Maximize]), prop::option::of(expr()), prop::option::of(expr()))
            .prop_map(|(sense, horizon, discount)| ItemKind::Objective { sense, body: ObjectiveBody::Return { horizon, discount } }),
        prop::collection::vec(setting(), 0..3).prop_map(|values| ItemKind::Start { values }),
        prop::collection::vec(property(), 0..3).prop_map(|properties| ItemKind::Verify { properties }),
    ]
}

fn spec() -> impl Strategy<Value = Spec> {
    (ident(), prop::collection::vec(item_kind(), 0..8))
        .prop_map(|(name, kinds)| Spec { name, items: kinds.into_iter().map(|kind| Item { kind, span: Span::default() }).collect() })
}

fn example_specs() -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs");
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "safe"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    v.sort();
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn parse_of_fmt_is_identity(s in spec()) {
        let text = format_spec(&s, "");
        let back = parse(&text).map_err(|d| TestCaseError::fail(format!("{}\n{text}", d.message)))?;
        prop_assert_eq!(&back, &s, "formatted text:\n{}", text);
    }

    #[test]
    fn fmt_is_idempotent(s in spec()) {
        let once = format_spec(&s, "");
        let reparsed = parse(&once).unwrap();
        let twice = format_spec(&reparsed, &once);
        prop_assert_eq!(once, twice);
    }

    #[test]
    fn long_lines_wrap_round_trip_and_fit(s in long_spec()) {
        let text = format_spec(&s, "");
        let back = parse(&text).map_err(|d| TestCaseError::fail(format!("{}\n{text}", d.message)))?;
        prop_assert_eq!(&back, &s, "formatted text:\n{}", text);
        let twice = format_spec(&back, &text);
        prop_assert_eq!(&text, &twice);
        // Generated names and numbers are short, so every line fits.
        for line in text.lines() {
            prop_assert!(line.chars().count() <= MAX_WIDTH, "line over {} columns:\n{}\nin\n{}", MAX_WIDTH, line, text);
        }
    }

    #[test]
    fn checker_never_panics_on_generated_specs(s in spec()) {
        let text = format_spec(&s, "");
        let _ = check_source(&text);
    }

    #[test]
    fn never_panics_on_arbitrary_strings(s in "\\PC{0,200}") {
        let _ = check_source(&s);
        let _ = safespec_lang::format_source(&s);
    }

    #[test]
    fn never_panics_on_mutated_examples(which in 0usize..4, edits in prop::collection::vec((any::<prop::sample::Index>(), 0u8..4, prop::sample::select(vec!["", "x", "'", "(", ")", "{", "}", "-", "1e999", "0", "true", ";", "\n", "//", "[", "]", "/*", "\"", "99999999999999999999"])), 1..6)) {
        let examples = example_specs();
        let mut text = examples[which % examples.len()].clone();
        for (at, kind, piece) in edits {
            if text.is_empty() { break; }
            let mut i = at.index(text.len());
            while !text.is_char_boundary(i) { i -= 1; }
            match kind {
                0 => text.insert_str(i, piece),
                1 => { let mut j = (i + 3).min(text.len()); while !text.is_char_boundary(j) { j -= 1; } text.replace_range(i..j, ""); }
                2 => { let mut j = (i + 1).min(text.len()); while !text.is_char_boundary(j) { j -= 1; } text.replace_range(i..j, piece); }
                _ => text.truncate(i),
            }
        }
        let checked = check_source(&text);
        for d in &checked.diagnostics {
            prop_assert!(d.span.start <= text.len() && d.span.end <= text.len(), "span out of bounds: {:?}", d);
        }
        if let Ok(f) = safespec_lang::format_source(&text) {
            // A spec that parses formats to a spec that parses to the same tree.
            let a = parse(&text).unwrap();
            let b = parse(&f).map_err(|d| TestCaseError::fail(format!("{}\n{f}", d.message)))?;
            prop_assert_eq!(a, b);
        }
    }
}

#[test]
fn examples_format_idempotently_and_keep_comments() {
    for src in example_specs() {
        let once = safespec_lang::format_source(&src).unwrap();
        let twice = safespec_lang::format_source(&once).unwrap();
        assert_eq!(once, twice);
        let count = |s: &str| s.matches("//").count();
        assert_eq!(count(&src), count(&once), "comments lost:\n{once}");
        assert_eq!(parse(&src).unwrap(), parse(&once).unwrap());
    }
}
