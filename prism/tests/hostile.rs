//! Hostile PRISM input: nesting at the limit is imported, formatted and checked on a 2 MiB
//! thread; one past it is a located `safespec::E0003` error before anything recurses; the
//! same for trees that only become deep in translation (synchronised products); `--const`
//! values must be numbers; a BOM is accepted.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_lang::nesting::{scan, Dialect, MAX_TREE_DEPTH};
use safespec_prism::{import, PrismError};

fn model(guard: &str) -> String {
    format!("mdp\nmodule m\n x : [0..1] init 0;\n [a] {guard} -> (x'=0);\nendmodule\nlabel \"bad\" = x=1;\n")
}

fn generate(kind: &str, n: usize) -> String {
    match kind {
        "parens" => model(&format!("{}x=0{}", "(".repeat(n), ")".repeat(n))),
        "sum" => model(&format!("x{} > 5", " + x".repeat(n))),
        "neg" => model(&format!("{}x > 5", "-".repeat(n))),
        "not" => model(&format!("{}(x=0)", "!".repeat(n))),
        "ternary" => model(&format!("{}false", "x=0 ? true : ".repeat(n))),
        "call" => model(&format!("{}x{} > 5", "min(".repeat(n), ", 1)".repeat(n))),
        _ => unreachable!(),
    }
}

const KINDS: [&str; 6] = ["parens", "sum", "neg", "not", "ternary", "call"];

fn at_limit(kind: &str) -> usize {
    let mut n = 1;
    while scan(&generate(kind, n + 1), Dialect::Prism).is_ok() {
        n += 1;
    }
    n
}

fn on_small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new().stack_size(2 << 20).spawn(f).unwrap().join().unwrap()
}

/// What `safespec import` / `verify --prism` do with a model: import, format, check.
fn import_format_check(src: &str) -> Result<(), PrismError> {
    let imported = import(src, &[], Some("bad"), None)?;
    let text = safespec_lang::fmt::format_spec(&imported.spec, "");
    let (_, diags) = safespec_lang::checker::check(&imported.spec);
    assert!(!diags.iter().any(|d| d.is_error()), "{diags:?}");
    // The text is checked again when the direct check fails; it must not crash either.
    let _ = safespec_lang::check_source(&text);
    Ok(())
}

#[test]
fn every_driver_at_the_limit_imports_and_checks() {
    on_small_stack(|| {
        for kind in KINDS {
            let n = at_limit(kind);
            import_format_check(&generate(kind, n)).unwrap_or_else(|e| panic!("{kind} at {n}: {e}"));
        }
    });
}

#[test]
fn every_driver_past_the_limit_is_a_located_e0003() {
    on_small_stack(|| {
        for kind in KINDS {
            let src = generate(kind, at_limit(kind) + 1);
            let e = import(&src, &[], Some("bad"), None).unwrap_err();
            assert!(e.message.starts_with("safespec::E0003"), "{kind}: {}", e.message);
            assert!(e.message.contains("help"), "{kind}: {}", e.message);
            assert!(e.start > src.find("[a]").unwrap() && e.end <= src.len(), "{kind}: {}..{}", e.start, e.end);
        }
        for (kind, n) in [("parens", 5_000), ("sum", 7_000), ("neg", 10_000), ("ternary", 10_000)] {
            let e = import(&generate(kind, n), &[], Some("bad"), None).unwrap_err();
            assert!(e.message.starts_with("safespec::E0003"), "{kind}: {}", e.message);
        }
    });
}

/// `k` modules synchronising on `a`: the product guard is `g1 & g2 & … & gk`.
fn product(k: usize) -> String {
    let mut s = String::from("mdp\n");
    for i in 0..k {
        s.push_str(&format!("module m{i}\n x{i} : [0..1] init 0;\n [a] x{i}=0 -> (x{i}'=1);\nendmodule\n"));
    }
    s.push_str("label \"bad\" = x0=1;\n");
    s
}

#[test]
fn products_deeper_than_the_limit_are_refused_after_translation() {
    on_small_stack(|| {
        // The guard of the product of k commands `xi=0` is k-1 `&`s over k `=` nodes.
        let k = MAX_TREE_DEPTH - 1;
        import_format_check(&product(k)).unwrap();
        let e = import(&product(k + 1), &[], Some("bad"), None).unwrap_err();
        assert!(e.message.starts_with("safespec::E0003"), "{}", e.message);
    });
}

#[test]
fn const_overrides_must_be_numbers() {
    let src = "mdp\nconst int N;\nmodule m\n x : [0..N] init 0;\n [a] x<N -> (x'=x+1);\nendmodule\nlabel \"bad\" = x=N;\n";
    let c = |v: &str| vec![("N".to_string(), v.to_string())];
    assert!(import(src, &c("3"), Some("bad"), None).is_ok());
    assert!(import(src, &c("-1+4"), Some("bad"), None).is_ok());
    for bad in ["abc", "N", "1.2.3", "3 x", "(", "x'"] {
        let e = import(src, &c(bad), Some("bad"), None).unwrap_err();
        assert!(e.message.contains("is not a number"), "{bad}: {}", e.message);
        assert!(e.message.contains(bad), "{bad}: {}", e.message);
    }
}

#[test]
fn a_byte_order_mark_is_accepted() {
    assert!(import(&format!("\u{feff}{}", model("x=0")), &[], Some("bad"), None).is_ok());
}
