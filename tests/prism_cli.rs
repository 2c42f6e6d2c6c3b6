//! `verify --prism` and `import` on PRISM semantics through the binary: the state limit
//! (exit 2, safespec::E0520, how far building got, how to raise it), `--max-memory`
//! validation, several initial states in the JSON report, DTMC warnings only where guards
//! overlap, the same limit flags on `verify SPEC` and `classes`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use std::process::Command;

fn safespec(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_safespec")).args(args).env("NO_COLOR", "1").output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp_file(name: &str, contents: &str) -> String {
    let dir = std::env::temp_dir().join(format!("safespec-prism-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn a_chain_of_1e8_states_stops_at_max_states() {
    let m = temp_file(
        "chain.prism",
        "dtmc\nmodule c\n x : [0..100000000] init 0;\n [] x<100000000 -> (x'=x+1);\nendmodule\nlabel \"end\" = x=100000000;\n",
    );
    let (code, out, err) = safespec(&["verify", "--prism", &m, "--label", "end", "--max-states", "5000"]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(out.is_empty(), "{out}");
    assert!(err.contains("safespec::E0520"), "{err}");
    assert!(err.contains("5000 states reached"), "{err}");
    assert!(err.contains("--max-states N"), "{err}");
    // `import` translates; the overlap check of a dtmc stops at the limit with a warning.
    let (code, out, err) = safespec(&["import", &m, "--max-states", "5000"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("x' = x + 1"), "{out}");
    assert!(err.contains("could not be checked") && err.contains("E0520"), "{err}");
}

#[test]
fn a_4e8_state_model_stops_at_the_memory_budget() {
    let m = temp_file(
        "grid.prism",
        "mdp\nmodule g\n x : [0..19999] init 0;\n y : [0..19999] init 0;\n [] x<19999 -> (x'=x+1);\n [] y<19999 -> (y'=y+1);\nendmodule\nlabel \"c\" = x=19999 & y=19999;\n",
    );
    let (code, _, err) = safespec(&["verify", "--prism", &m, "--label", "c", "--max-memory", "2M"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("safespec::E0520") && err.contains("--max-memory BYTES"), "{err}");
    for bad in ["0", "2Q", "-5", "lots"] {
        let flag = format!("--max-memory={bad}");
        let (code, _, err) = safespec(&["verify", "--prism", &m, "--label", "c", &flag]);
        assert_eq!(code, 2, "{bad}: {err}");
        assert!(err.contains("--max-memory"), "{err}");
    }
    let (code, _, err) = safespec(&["verify", "--prism", &m, "--label", "c", "--max-states", "0"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn limits_apply_to_specs_too() {
    let spec = temp_file(
        "count.safe",
        "spec count\nstate x: int in [0, 1000000] init 0\naction a\ntransitions { [a] x < 1000000 -> (x' = x + 1) }\nunsafe x == 1000000\n",
    );
    for cmd in ["verify", "classes"] {
        let (code, _, err) = safespec(&[cmd, &spec, "--max-states", "100"]);
        assert_eq!(code, 2, "{cmd}: {err}");
        assert!(err.contains("safespec::E0520") && err.contains("100 states reached"), "{cmd}: {err}");
    }
}

#[test]
fn several_initial_states_in_the_report() {
    let m = temp_file(
        "ruin.prism",
        "dtmc\nmodule m\n x : [0..4];\n [] x>0 & x<4 -> 0.4:(x'=x-1) + 0.6:(x'=x+1);\n [] x=0 | x=4 -> true;\nendmodule\ninit x >= 1 & x <= 3 endinit\nlabel \"win\" = x=4;\n",
    );
    let (code, out, err) = safespec(&["verify", "--prism", &m, "--label", "win", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("overlapping"), "no guards overlap: {err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["initial_states"], 3);
    assert_eq!(j["states"], 5);
    // Closed form of gambler's ruin (r = 2/3): max over x = 1..3 at x = 3, min at x = 1.
    let r: f64 = 2.0 / 3.0;
    let p = |x: i32| (1.0 - r.powi(x)) / (1.0 - r.powi(4));
    let pmax = j["pmax"]["value"].as_f64().unwrap();
    let pmin = j["pmin"]["value"].as_f64().unwrap();
    assert!((pmax - p(3)).abs() < 1e-6, "{pmax}");
    assert!((pmin - p(1)).abs() < 1e-6, "{pmin}");
}

#[test]
fn dtmc_warning_only_where_guards_overlap() {
    let clean = temp_file(
        "clean.prism",
        "dtmc\nmodule m\n x : [0..2] init 0;\n [] x<2 -> 0.5:(x'=x+1) + 0.5:(x'=0);\n [] x=2 -> true;\nendmodule\nlabel \"t\" = x=2;\n",
    );
    let (code, _, err) = safespec(&["verify", "--prism", &clean, "--label", "t"]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("warning"), "{err}");
    let (code, _, err) = safespec(&["import", &clean]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("warning"), "{err}");
    // x=1 enables two commands: one state overlaps, where PRISM averages the two.
    let overlap = temp_file(
        "overlap.prism",
        "dtmc\nmodule m\n x : [0..3] init 0;\n [] x<2 -> 0.5:(x'=x+1) + 0.5:(x'=0);\n [] x=1 -> (x'=3);\n [] x>=2 -> true;\nendmodule\nlabel \"t\" = x=3;\n",
    );
    let (code, out, err) = safespec(&["verify", "--prism", &overlap, "--label", "t", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("in 1 reachable state(s) several commands are enabled"), "{err}");
    // By hand: from 1, 1/2 to 3, 1/4 to 2, 1/4 to 0; from 0, 1/2 to 1 and 1/2 stays.
    // From 2 the chain stays; from 0 it reaches 1 surely. So p = 1/2 + 1/4·p, p = 2/3.
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let v = j["pmax"]["value"].as_f64().unwrap();
    assert!((v - 2.0 / 3.0).abs() < 1e-6, "{v}");
    let w = j["pmin"]["value"].as_f64().unwrap();
    assert!((w - v).abs() < 1e-6, "a DTMC: max = min ({v} vs {w})");
    for q in ["pmax", "pmin"] {
        let (lo, hi) = (j[q]["lower"].as_f64().unwrap(), j[q]["upper"].as_f64().unwrap());
        assert!(lo <= 2.0 / 3.0 && 2.0 / 3.0 <= hi, "{q}: [{lo}, {hi}] must contain 2/3");
    }
    let (code, _, err) = safespec(&["import", &overlap]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("nondeterministic choices"), "{err}");
}

/// Three modules of `n` commands each on one action, synchronised: a product standing for
/// n^3 commands (one state builds only the one enabled combination).
fn product_model(n: usize) -> String {
    let mut m = String::from("mdp\n");
    for i in 0..3 {
        m += &format!("module m{i}\n x{i} : [0..{}] init 0;\n", n - 1);
        for k in 0..n {
            m += &format!(" [a] x{i}={k} -> (x{i}'={});\n", (k + 1) % n);
        }
        m += "endmodule\n";
    }
    m + "label \"back\" = x0=0 & x1=0 & x2=0;\n"
}

#[test]
fn import_refuses_to_print_a_product_of_a_million_commands() {
    // 101^3 = 1 030 301 combinations: refused before anything is printed.
    let big = temp_file("product101.prism", &product_model(101));
    let (code, out, err) = safespec(&["import", &big]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(out.is_empty(), "{out}");
    assert!(err.contains("safespec::E0619") && err.contains("1030301 commands"), "{err}");
    assert!(err.contains("verify --prism"), "{err}");
    // The model itself is fine: built state by state (101 states on the cycle).
    let (code, out, err) = safespec(&["verify", "--prism", &big, "--label", "back", "--format", "json"]);
    assert!(code == 0 || code == 1, "{out}{err}");
    assert!(out.contains("\"states\":101"), "{out}");
    // A small product still prints, each combination a command.
    let small = temp_file("product3.prism", &product_model(3));
    let (code, out, err) = safespec(&["import", &small]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.matches("[a]").count(), 27, "{out}");
}
