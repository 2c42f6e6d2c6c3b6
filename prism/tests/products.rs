//! Synchronised commands are formed during exploration (a product per action over the modules
//! that share it) instead of being expanded into every combination first. Differential test:
//! the MDP built from the products equals, array for array and bit for bit, the MDP built
//! from the spec text, which shows every combination as its own command (the old expansion),
//! on hand-written and on pseudo-random synchronising models; and both equal a brute-force
//! exploration written independently of either.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

mod common;

use safespec_compiler::mdp::{self, BuildOptions, Mdp};
use safespec_lang::ast::ItemKind;

/// The MDP of the imported products and the MDP of the expanded text (or both build errors).
fn both(src: &str, consts: &[(&str, &str)]) -> (Result<Mdp, String>, Result<Mdp, String>) {
    let consts: Vec<(String, String)> = consts.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    let imported = safespec_prism::import(src, &consts, None, None).unwrap();
    let (model, diags) = safespec_lang::checker::check(&imported.spec);
    assert!(!diags.iter().any(|d| d.is_error()), "{diags:?}");
    let model = model.unwrap();
    let opts = BuildOptions::default();
    let products = mdp::build(&model, &opts).map_err(|e| e.to_string());
    let text = safespec_lang::fmt::format_spec(&imported.spec, "");
    let checked = safespec_lang::check_source(&text);
    assert!(!checked.has_errors(), "{:?}\n{text}", checked.diagnostics);
    let expanded = checked.model.unwrap();
    assert!(expanded.products.is_empty());
    let n: usize = model.commands.len() + imported_products(&imported).iter().map(|p| p.len()).sum::<usize>();
    assert_eq!(expanded.commands.len(), n, "the text shows one command per combination");
    (products, mdp::build(&expanded, &opts).map_err(|e| e.to_string()))
}

fn imported_products(imported: &safespec_prism::Imported) -> Vec<safespec_lang::ast::Product> {
    imported
        .spec
        .items
        .iter()
        .flat_map(|it| match &it.kind {
            ItemKind::Transitions { products, .. } => products.clone(),
            _ => Vec::new(),
        })
        .collect()
}

fn assert_same(src: &str, consts: &[(&str, &str)]) -> Option<Mdp> {
    let (a, b) = both(src, consts);
    assert_eq!(a, b, "products vs expansion on\n{src}");
    a.ok()
}

/// Two modules synchronising on `a` with two commands each (four combinations, three
/// branches each side), an action only one module knows, and unlabelled moves.
const TWO: &str = "mdp
module m1
  x : [0..3] init 0;
  [a] x<3 -> 0.5:(x'=x+1) + 0.25:(x'=0) + 0.25:true;
  [a] x=3 -> (x'=0);
  [b] x>0 -> (x'=x-1);
  [] x=2 -> 0.1:(x'=3) + 0.9:true;
endmodule
module m2
  y : [0..2] init 0;
  [a] y<2 -> 0.3:(y'=y+1) + 0.7:(y'=0);
  [a] y>0 -> (y'=y-1);
endmodule
rewards \"r\"
  [a] true : 1;
  [b] x>1 : 2;
  x=3 : 0.5;
endrewards
label \"full\" = x=3 & y=2;
";

#[test]
fn two_modules_products_equal_the_expansion() {
    let m = assert_same(TWO, &[]).unwrap();
    assert_eq!(m.num_states(), 12);
}

/// Three modules on one action with overlapping guards, a module without commands on it
/// (it does not take part), zero-probability branches and a probability that depends on the
/// state.
const THREE: &str = "mdp
const double q = 0.2;
module m1
  x : [0..2] init 0;
  [go] x<2 -> q:(x'=x+1) + 1-q:true;
  [go] x>0 -> 0:(x'=0) + 1:(x'=x-1);
  [go] true -> true;
endmodule
module m2
  y : [0..2] init 1;
  [go] y=x -> (y'=min(2,y+1));
  [go] y>=1 -> (y+1)/4:(y'=y-1) + 1-(y+1)/4:true;
endmodule
module m3
  z : bool init false;
  [go] !z -> 0.5:(z'=true) + 0.5:(z'=false);
  [go] z -> (z'=!z);
  [stop] z -> true;
endmodule
module idle
  w : [0..1] init 0;
  [] w=0 -> (w'=1);
endmodule
";

#[test]
fn three_modules_products_equal_the_expansion() {
    assert_same(THREE, &[]).unwrap();
}

#[test]
fn a_combination_leaving_a_range_is_the_same_error() {
    let src = "mdp\nmodule m1\n x : [0..1] init 0;\n [a] true -> (x'=x+1);\nendmodule\nmodule m2\n y : [0..1] init 0;\n [a] true -> (y'=y);\nendmodule\n";
    let (a, b) = both(src, &[]);
    let (a, b) = (a.unwrap_err(), b.unwrap_err());
    assert_eq!(a, b);
    assert!(a.contains("x"), "{a}");
}

#[test]
fn two_modules_writing_one_variable_are_refused() {
    let src = "mdp\nglobal g : [0..1] init 0;\nmodule m1\n x : [0..1] init 0;\n [a] true -> (g'=1);\nendmodule\nmodule m2\n y : [0..1] init 0;\n [a] true -> (g'=0);\nendmodule\n";
    let e = safespec_prism::import(src, &[], None, None).unwrap_err();
    assert!(e.message.contains("variable g is updated by two synchronising commands"), "{}", e.message);
}

/// The products against a brute-force exploration of `TWO` written by hand: the choices of
/// each state in order (unlabelled, then `a`'s combinations, then `b`), deadlocks looping.
#[test]
fn two_modules_match_a_brute_force_exploration() {
    let (_, m) = common::build(TWO, &[]);
    let r = common::explore(vec![(0i64, 0i64)], |&(x, y)| {
        let mut cs: Vec<Vec<(f64, (i64, i64))>> = Vec::new();
        if x == 2 {
            cs.push(vec![(0.1, (3, y)), (0.9, (x, y))]);
        }
        let m1: Vec<Vec<(f64, i64)>> =
            [(x < 3).then(|| vec![(0.5, x + 1), (0.25, 0), (0.25, x)]), (x == 3).then(|| vec![(1.0, 0)])].into_iter().flatten().collect();
        let m2: Vec<Vec<(f64, i64)>> =
            [(y < 2).then(|| vec![(0.3, y + 1), (0.7, 0)]), (y > 0).then(|| vec![(1.0, y - 1)])].into_iter().flatten().collect();
        for c1 in &m1 {
            for c2 in &m2 {
                cs.push(c1.iter().flat_map(|&(p, x2)| c2.iter().map(move |&(q, y2)| (p * q, (x2, y2)))).collect());
            }
        }
        if x > 0 {
            cs.push(vec![(1.0, (x - 1, y))]);
        }
        cs
    });
    assert_eq!(m.num_states(), r.states.len());
    for (s, choices) in r.choices.iter().enumerate() {
        let got: Vec<Vec<(usize, f64)>> = m.choices(s).map(|c| m.dist(c).collect()).collect();
        assert_eq!(got.len(), choices.len(), "state {:?}", r.states[s]);
        for (g, want) in got.iter().zip(choices) {
            assert_eq!(g.len(), want.len(), "state {:?}", r.states[s]);
            for (&(t, p), &(u, q)) in g.iter().zip(want) {
                assert_eq!(t, u);
                assert!((p - q).abs() < 1e-15);
            }
        }
    }
}

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// A random synchronising MDP: 2–4 modules with one variable `v{i}` in `0..=3` each,
/// commands on actions `a`, `b`, `c` or unlabelled, guards over any variables, updates of the
/// module's own variable kept in range with `min`/`max`, constant and state-dependent
/// probabilities, and rewards on states and on `a` and `b`.
fn random_model(rng: &mut Rng) -> String {
    let modules = 2 + rng.below(3) as usize;
    let mut s = String::from("mdp\n");
    for i in 0..modules {
        s.push_str(&format!("module m{i}\n  v{i} : [0..3] init {};\n", rng.below(4)));
        for _ in 0..1 + rng.below(4) {
            let action = ["a", "b", "c", "", "a"][rng.below(5) as usize];
            let j = rng.below(modules as u64);
            let cmp = ["<", ">=", "=", "!="][rng.below(4) as usize];
            let mut guard = format!("v{j}{cmp}{}", rng.below(4));
            if rng.below(2) == 0 {
                guard = format!("{guard} & v{i}<={}", 1 + rng.below(3));
            }
            let step = |rng: &mut Rng| match rng.below(4) {
                0 => format!("(v{i}'=min(3,v{i}+1))"),
                1 => format!("(v{i}'=max(0,v{i}-1))"),
                2 => format!("(v{i}'={})", rng.below(4)),
                _ => "true".to_string(),
            };
            let update = match rng.below(3) {
                0 => step(rng),
                1 => {
                    let p = [0.5, 0.25, 0.1, 0.0][rng.below(4) as usize];
                    format!("{p}:{} + {}:{}", step(rng), 1.0 - p, step(rng))
                }
                _ => format!("(v{i}+1)/5:{} + 1-(v{i}+1)/5:{}", step(rng), step(rng)),
            };
            s.push_str(&format!("  [{action}] {guard} -> {update};\n"));
        }
        s.push_str("endmodule\n");
    }
    s.push_str("rewards\n  v0=3 : 2;\n");
    for (a, item) in [("a", "[a] true : 1"), ("b", "[b] v0>1 : 0.5")] {
        if s.contains(&format!("[{a}]")) {
            s.push_str(&format!("  {item};\n"));
        }
    }
    s.push_str("endrewards\nlabel \"top\" = v0=3;\n");
    s
}

#[test]
fn random_synchronising_models_products_equal_the_expansion() {
    let mut rng = Rng(0x5eed_2026_1224_0017);
    let mut with_products = 0;
    for _ in 0..300 {
        let src = random_model(&mut rng);
        let imported = safespec_prism::import(&src, &[], None, None).unwrap();
        if imported_products(&imported).iter().any(|p| p.parts.len() > 1) {
            with_products += 1;
        }
        assert_same(&src, &[]).unwrap();
    }
    assert!(with_products > 100, "{with_products} models really synchronise");
}

/// QVBS models with large synchronised products, small instances: firewire (thousands of
/// combinations of `time` commands) and consensus.
#[test]
fn qvbs_synchronising_models_products_equal_the_expansion() {
    let q = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/benchmarks/qvbs");
    for (file, consts) in
        [("firewire/firewire.false.prism", &[("delay", "1"), ("deadline", "40")][..]), ("consensus/consensus.2.prism", &[("K", "2")][..])]
    {
        let Ok(src) = std::fs::read_to_string(format!("{q}/{file}")) else {
            eprintln!("skipped: {q}/{file} not found");
            continue;
        };
        let m = assert_same(&src, consts).unwrap();
        assert!(m.num_states() > 100, "{file}: {}", m.num_states());
    }
}
