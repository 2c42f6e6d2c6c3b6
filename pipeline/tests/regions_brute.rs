//! Declared class regions against an independent brute-force reference: pseudo-random small
//! MDPs written as specs, each with random `safe` / `critical` regions; the reference derives
//! the classes by plain value iteration on its own table (never through the compiler or the
//! verifier) and a region must pass exactly when every reachable state of it agrees.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)]

use safespec_pipeline::discrete::Analysis;
use safespec_pipeline::regions;
use safespec_pipeline::Spec;
use safespec_verifier::solve::SolveOptions;

/// A deterministic generator (64-bit LCG).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self, n: u64) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 33) % n
    }
}

const DELTA: f64 = 0.05;

/// A random MDP over `x in [0, n-1]`: per state and action (`a`, `b`) a distribution over up to
/// three successors with probabilities in quarters; some states labelled unsafe.
struct Table {
    n: usize,
    /// `choices[s][a]` = `[(t, p)]`.
    choices: Vec<Vec<Vec<(usize, f64)>>>,
    unsafe_: Vec<bool>,
}

impl Table {
    fn random(rng: &mut Lcg) -> Table {
        let n = 3 + rng.next(5) as usize;
        let mut choices = Vec::new();
        for _ in 0..n {
            let mut acts = Vec::new();
            for _ in 0..2 {
                let k = 1 + rng.next(3) as usize;
                let mut quarters = vec![0u32; k];
                for _ in 0..4 {
                    quarters[rng.next(k as u64) as usize] += 1;
                }
                let mut dist: Vec<(usize, f64)> = Vec::new();
                for q in quarters.into_iter().filter(|q| *q > 0) {
                    let t = rng.next(n as u64) as usize;
                    match dist.iter_mut().find(|(u, _)| *u == t) {
                        Some(e) => e.1 += f64::from(q) / 4.0,
                        None => dist.push((t, f64::from(q) / 4.0)),
                    }
                }
                acts.push(dist);
            }
            choices.push(acts);
        }
        let mut unsafe_: Vec<bool> = (0..n).map(|_| rng.next(4) == 0).collect();
        unsafe_[0] = false;
        if !unsafe_.iter().any(|u| *u) {
            unsafe_[n - 1] = true;
        }
        Table { n, choices, unsafe_ }
    }

    fn spec(&self, regions: &[(bool, usize, usize)]) -> String {
        let mut s = format!("spec brute\ndelta {DELTA}\nstate x: int in [0, {}] init 0\naction a, b\ntransitions {{\n", self.n - 1);
        for (st, acts) in self.choices.iter().enumerate() {
            for (ai, dist) in acts.iter().enumerate() {
                let branches: Vec<String> = dist.iter().map(|(t, p)| format!("{p}: (x' = {t})")).collect();
                s.push_str(&format!("  [{}] x == {st} -> {}\n", ["a", "b"][ai], branches.join(" + ")));
            }
        }
        s.push_str("}\n");
        let bad: Vec<String> = (0..self.n).filter(|s| self.unsafe_[*s]).map(|s| format!("x == {s}")).collect();
        s.push_str(&format!("unsafe bad: {}\n", bad.join(" | ")));
        for (i, (safe, lo, hi)) in regions.iter().enumerate() {
            s.push_str(&format!("{} r{i}: x >= {lo} & x <= {hi}\n", if *safe { "safe" } else { "critical" }));
        }
        s
    }

    fn reachable(&self) -> Vec<bool> {
        let mut seen = vec![false; self.n];
        let mut stack = vec![0usize];
        seen[0] = true;
        while let Some(s) = stack.pop() {
            for dist in &self.choices[s] {
                for (t, _) in dist {
                    if !seen[*t] {
                        seen[*t] = true;
                        stack.push(*t);
                    }
                }
            }
        }
        seen
    }

    /// Reference classes: 0 unsafe, 1 critical, 2 safe; `None` when Pmin(F unsafe) is too
    /// close to 1 - δ for plain iteration to decide.
    fn classes(&self) -> Option<Vec<u8>> {
        let mut v: Vec<f64> = self.unsafe_.iter().map(|u| if *u { 1.0 } else { 0.0 }).collect();
        for _ in 0..20_000 {
            let next: Vec<f64> = (0..self.n)
                .map(|s| {
                    if self.unsafe_[s] {
                        1.0
                    } else {
                        self.choices[s].iter().map(|d| d.iter().map(|(t, p)| p * v[*t]).sum::<f64>()).fold(f64::INFINITY, f64::min)
                    }
                })
                .collect();
            v = next;
        }
        if v.iter().any(|p| (p - (1.0 - DELTA)).abs() < 1e-3) {
            return None;
        }
        let is_unsafe: Vec<bool> = (0..self.n).map(|s| self.unsafe_[s] || v[s] >= 1.0 - DELTA).collect();
        Some(
            (0..self.n)
                .map(|s| {
                    if is_unsafe[s] {
                        0
                    } else if self.choices[s].iter().any(|d| d.iter().filter(|(t, _)| is_unsafe[*t]).map(|(_, p)| p).sum::<f64>() > DELTA) {
                        1
                    } else {
                        2
                    }
                })
                .collect(),
        )
    }
}

#[test]
fn a_region_passes_exactly_when_the_derived_classes_agree() {
    let mut rng = Lcg(0x5eed_2512);
    let (mut judged, mut passed, mut failed) = (0, 0, 0);
    for _ in 0..300 {
        let t = Table::random(&mut rng);
        let Some(classes) = t.classes() else { continue };
        let regions: Vec<(bool, usize, usize)> = (0..2)
            .map(|_| {
                let lo = rng.next(t.n as u64) as usize;
                let hi = lo + rng.next((t.n - lo) as u64) as usize;
                (rng.next(2) == 0, lo, hi)
            })
            .collect();
        let src = t.spec(&regions);
        // The checker refuses regions it can see are wrong (a safe region over an unsafe
        // state, a state both safe and critical); those never reach the verifier.
        let Ok(spec) = Spec::from_source("brute.safe", src.clone()) else { continue };
        let a = Analysis::new(&spec, None, &SolveOptions::default()).unwrap();
        let checks = regions::check_discrete(&spec, &a.mdp, &a.classification).unwrap();
        let reach = t.reachable();
        for ((safe, lo, hi), c) in regions.iter().zip(&checks) {
            let expected = (*lo..=*hi).filter(|s| reach[*s]).all(|s| if *safe { classes[s] == 2 } else { classes[s] != 2 });
            assert_eq!(c.holds, Some(expected), "{src}\n{c:?}\nreference classes {classes:?}");
            if let Some(w) = &c.witness {
                assert!(w.replayed, "witness not replayed: {w:?}\n{src}");
                let x = w.state["x"].as_u64().unwrap() as usize;
                assert!((*lo..=*hi).contains(&x) && reach[x], "{w:?}");
            }
            judged += 1;
            if expected {
                passed += 1;
            } else {
                failed += 1;
            }
        }
    }
    eprintln!("regions judged: {judged} ({passed} pass, {failed} fail)");
    assert!(judged >= 200 && passed >= 40 && failed >= 40, "judged {judged}: {passed} pass, {failed} fail");
}
