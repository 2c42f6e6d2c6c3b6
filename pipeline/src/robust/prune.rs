//! Learning a parametric discrete spec's parameter box from data.
//!
//! [`sample`] plays the true system (every parameter at its `true` value): it puts the system
//! in a reachable state drawn uniformly, tries an action drawn uniformly among the enabled
//! labelled ones and records the successor, as the continuous `sample-observations` draws its
//! states uniformly. The CSV has a header `x,y,action,x_next,y_next` (the state variables'
//! stored values: integers, booleans as 0/1, enum values as their index).
//!
//! [`prune_text`] narrows the declared box from such observations with a stated confidence:
//! 1. per observed (state, action) choice whose probabilities depend on the parameters, and
//!    per successor of it, a two-sided Clopper–Pearson interval for the successor's
//!    probability from its count, each at level `1 − α / K` (Bonferroni over the `K`
//!    transitions used), so all `K` intervals hold together with probability ≥ `1 − α`;
//! 2. the intervals are mapped back to the parameters by interval inversion: a slab of the box
//!    (one parameter's sub-range, the others' current ranges) is cut away when the interval
//!    enclosure of some used transition's probability over the slab (the same interval
//!    arithmetic the interval MDP is built with) lies outside that transition's confidence
//!    interval. Each end of each parameter's range is moved inward by bisection on the largest
//!    such slab, in rounds until nothing moves. The enclosure is inclusion-monotone for every
//!    expression, so this is sound for monotone and non-monotone expressions alike (for
//!    non-monotone ones it only cuts the ends, never a hole in the middle; where the enclosure
//!    is loose it cuts less). A slab whose enclosure cannot be computed is kept.
//!
//! With probability at least the confidence, every parameter vector that explains the true
//! probabilities — in particular the true one — lies in the pruned box.

use crate::error::{Error, Result};
use crate::robust::{ranges, Range};
use crate::spec::Spec;
use safespec_compiler::mdp::interval::{self, IntervalMdp, ParamRange};
use safespec_compiler::mdp::{self, BuildOptions, Mdp};
use safespec_compiler::rng::SplitMix64;
use serde::Serialize;
use std::collections::HashMap;

/// The default confidence of a pruned box.
pub const DEFAULT_CONFIDENCE: f64 = 0.99;

/// The random stream of discrete observation sampling (separate from the ensemble's).
const STREAM: u64 = 0x0D15_C0B5;

/// Sampled observations.
#[derive(Debug, Clone)]
pub struct Sample {
    /// The CSV text.
    pub csv: String,
    /// Observations written.
    pub count: usize,
}

/// The true parameter point of `spec`, or an error naming a parameter without one.
pub fn true_point(spec: &Spec) -> Result<Vec<f64>> {
    spec.model
        .params
        .iter()
        .map(|p| {
            p.true_value.ok_or_else(|| {
                Error::input(format!("{}: parameter `{}` has no `true` value: there is no true system to sample", spec.file, p.name))
            })
        })
        .collect()
}

/// The plain MDP of `spec` at the parameter point `point`.
pub fn plain_at(spec: &Spec, point: &[f64]) -> Result<Mdp> {
    mdp::build(&interval::at_point(&spec.model, point), &BuildOptions::default()).map_err(|source| Error::Build {
        file: spec.file.clone(),
        line_col: source.span().map(|sp| spec.line_col(sp.start)),
        source: Box::new(source),
    })
}

fn header(spec: &Spec) -> Vec<String> {
    let names: Vec<&str> = spec.model.states.iter().map(|s| s.name.as_str()).collect();
    let mut h: Vec<String> = names.iter().map(|n| (*n).to_string()).collect();
    h.push("action".into());
    h.extend(names.iter().map(|n| format!("{n}_next")));
    h
}

/// `count` observations of the true system of `spec` (see the module docs), deterministic for
/// `seed` (default: the spec's ensemble seed).
pub fn sample(spec: &Spec, count: usize, seed: Option<u64>) -> Result<Sample> {
    if !interval::is_parametric(&spec.model) {
        return Err(Error::input(format!("{}: its probabilities do not depend on parameters: nothing to observe", spec.file)));
    }
    let m = plain_at(spec, &true_point(spec)?)?;
    let labelled = |c: usize| !m.action_name(c).is_empty();
    let states: Vec<usize> = (0..m.num_states()).filter(|&s| m.choices(s).any(labelled)).collect();
    if states.is_empty() {
        return Err(Error::input(format!("{}: no reachable state has a labelled action: nothing to observe", spec.file)));
    }
    let mut rng = SplitMix64::new(seed.unwrap_or(spec.model.ensemble.seed), STREAM);
    let mut csv = header(spec).join(",");
    csv.push('\n');
    let join = |v: &[i64]| v.iter().map(i64::to_string).collect::<Vec<_>>().join(",");
    for _ in 0..count {
        let Some(&s) = states.get(rng.index_below(states.len())) else { continue };
        let choices: Vec<usize> = m.choices(s).filter(|&c| labelled(c)).collect();
        let Some(&c) = choices.get(rng.index_below(choices.len())) else { continue };
        let u = rng.next_f64();
        let tr = m.transitions(c);
        let mut acc = 0.0;
        let mut next = tr.end.saturating_sub(1);
        for t in tr {
            acc += m.prob.get(t).copied().unwrap_or(0.0);
            if u < acc {
                next = t;
                break;
            }
        }
        let succ = m.succ.get(next).map_or(s, |&x| x as usize);
        csv.push_str(&format!("{},{},{}\n", join(&m.values(s)), m.action_name(c), join(&m.values(succ))));
    }
    Ok(Sample { csv, count })
}

/// Observed counts per transition of an interval MDP.
#[derive(Debug, Clone)]
pub struct Counts {
    /// Per transition (aligned with the MDP's successors), how often it was observed.
    pub per_transition: Vec<u64>,
    /// Observations read.
    pub observations: usize,
    /// Observations not used: their state has several choices with the observed label.
    pub ambiguous: usize,
}

/// Read discrete observations (the CSV [`sample`] writes) against the interval MDP of `spec`.
pub fn read(spec: &Spec, imdp: &IntervalMdp, file: &str, text: &str) -> Result<Counts> {
    let m = &imdp.mdp;
    let bad = |line: usize, message: String| Error::DiscreteObservations { path: format!("{file}:{line}"), message };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
    let want = header(spec);
    let Some((hl, head)) = lines.next() else {
        return Err(Error::DiscreteObservations { path: file.into(), message: "the file is empty (expected a header line)".into() });
    };
    let got: Vec<&str> = head.split(',').map(str::trim).collect();
    if got != want {
        return Err(bad(hl, format!("the header is `{}`, expected `{}`", got.join(","), want.join(","))));
    }
    let d = spec.model.states.len();
    let index: HashMap<Vec<i64>, usize> = (0..m.num_states()).map(|s| (m.values(s), s)).collect();
    let mut counts = Counts { per_transition: vec![0; m.num_transitions()], observations: 0, ambiguous: 0 };
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != 2 * d + 1 {
            return Err(bad(ln, format!("{} fields, expected {}", cells.len(), 2 * d + 1)));
        }
        let ints = |part: &[&str]| -> Result<Vec<i64>> {
            part.iter().map(|c| c.parse::<i64>().map_err(|_| bad(ln, format!("`{c}` is not an integer state value")))).collect()
        };
        let (state, rest) = cells.split_at(d);
        let (action, next) = rest.split_at(1);
        let (state, next) = (ints(state)?, ints(next)?);
        let action = action.first().copied().unwrap_or_default();
        let Some(&s) = index.get(&state) else {
            return Err(bad(ln, format!("the state ({}) is not a reachable state of the spec's model", line_values(&state))));
        };
        let choices: Vec<usize> = m.choices(s).filter(|&c| m.action_name(c) == action).collect();
        let c = match choices.as_slice() {
            [] => return Err(bad(ln, format!("action `{action}` is not enabled in {}", m.show_state(s)))),
            [c] => *c,
            _ => {
                counts.ambiguous += 1;
                counts.observations += 1;
                continue;
            }
        };
        let Some(&t) = index.get(&next) else {
            return Err(bad(ln, format!("the successor ({}) is not a reachable state of the spec's model", line_values(&next))));
        };
        let Some(tr) = m.transitions(c).find(|&tr| m.succ.get(tr).is_some_and(|&x| x as usize == t)) else {
            return Err(bad(ln, format!("`{action}` in {} cannot lead to {}", m.show_state(s), m.show_state(t))));
        };
        if let Some(k) = counts.per_transition.get_mut(tr) {
            *k += 1;
        }
        counts.observations += 1;
    }
    Ok(counts)
}

fn line_values(v: &[i64]) -> String {
    v.iter().map(i64::to_string).collect::<Vec<_>>().join(", ")
}

/// `prune SPEC --observations O` on a parametric discrete spec.
#[derive(Debug, Clone, Serialize)]
pub struct PruneReport {
    /// The spec's name.
    pub spec: String,
    /// Observations read.
    pub observations: usize,
    /// Observations not used (their state has several choices with the observed label).
    pub ambiguous: usize,
    /// Observed transitions whose probability depends on the parameters: the Bonferroni `K`.
    pub transitions_used: usize,
    /// The confidence of the pruned box.
    pub confidence: f64,
    /// The declared box.
    pub declared: Vec<Range>,
    /// The pruned box.
    pub parameters: Vec<Range>,
    /// The pruned box, as the builder takes it.
    #[serde(skip)]
    pub pruned: Vec<ParamRange>,
}

/// Regularised incomplete beta function `I_x(a, b)` (continued fraction, Lentz's method).
fn betai(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        (ln_front.exp() * betacf(a, b, x) / a).clamp(0.0, 1.0)
    } else {
        (1.0 - ln_front.exp() * betacf(b, a, 1.0 - x) / b).clamp(0.0, 1.0)
    }
}

fn betacf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..100_000u32 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// `ln Γ(x)` for `x > 0` (Lanczos, g = 7, nine coefficients; about 15 digits).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        #[expect(clippy::cast_precision_loss, reason = "i < 9")]
        let i = i as f64;
        a += g / (x + i);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Safety margin added outward to each Clopper–Pearson end (covers the incomplete beta's and
/// the bisection's numerical error).
const CP_MARGIN: f64 = 1e-9;

/// The two-sided Clopper–Pearson interval of a binomial proportion with `k` successes in `n`
/// trials at level `1 − alpha`: `P(X ≥ k; lo) = alpha / 2` and `P(X ≤ k; hi) = alpha / 2`,
/// each end moved outward by a small margin.
pub fn clopper_pearson(k: u64, n: u64, alpha: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    #[expect(clippy::cast_precision_loss, reason = "counts below 2^53")]
    let (kf, nf) = (k as f64, n as f64);
    let half = alpha / 2.0;
    let lo = if k == 0 {
        0.0
    } else {
        // P(X >= k; p) = I_p(k, n - k + 1), increasing in p: the largest p where it is below α/2.
        let (mut a, mut b) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let mid = 0.5 * (a + b);
            if betai(kf, nf - kf + 1.0, mid) < half {
                a = mid;
            } else {
                b = mid;
            }
        }
        (a - CP_MARGIN).max(0.0)
    };
    let hi = if k >= n {
        1.0
    } else {
        // P(X <= k; p) = I_{1-p}(n - k, k + 1), decreasing in p: the smallest p where it is below α/2.
        let (mut a, mut b) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let mid = 0.5 * (a + b);
            if betai(nf - kf, kf + 1.0, 1.0 - mid) < half {
                b = mid;
            } else {
                a = mid;
            }
        }
        (b + CP_MARGIN).min(1.0)
    };
    (lo, hi)
}

/// Narrow the declared box of `imdp` from `counts` at `confidence` (see the module docs).
pub fn prune_counts(spec: &Spec, imdp: &IntervalMdp, counts: &Counts, confidence: f64) -> Result<PruneReport> {
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(Error::PruneConfidence { value: confidence });
    }
    let m = &imdp.mdp;
    let alpha = 1.0 - confidence;
    // The transitions used: observed choices whose probabilities vary over the box.
    let mut used_choices = Vec::new();
    for c in 0..m.num_choices() {
        let tr = m.transitions(c);
        let n: u64 = counts.per_transition.get(tr.clone()).map_or(0, |x| x.iter().sum());
        let varies = tr.clone().any(|t| imdp.intervals.upper.get(t) > imdp.intervals.lower.get(t));
        if n > 0 && varies {
            used_choices.push((c, n));
        }
    }
    let k_used: usize = used_choices.iter().map(|(c, _)| m.transitions(*c).len()).sum();
    #[expect(clippy::cast_precision_loss, reason = "transition counts below 2^53")]
    let per = alpha / (k_used.max(1) as f64);
    let mut cis: Vec<(usize, f64, f64)> = Vec::with_capacity(k_used);
    for (c, n) in &used_choices {
        for t in m.transitions(*c) {
            let k = counts.per_transition.get(t).copied().unwrap_or(0);
            let (lo, hi) = clopper_pearson(k, *n, per);
            cis.push((t, lo, hi));
        }
    }
    let excluded = |bx: &[ParamRange]| match imdp.on_box(bx) {
        Ok(iv) => cis.iter().any(|&(t, lo, hi)| iv.upper.get(t).is_some_and(|&u| u < lo) || iv.lower.get(t).is_some_and(|&l| l > hi)),
        Err(_) => false,
    };
    let mut bx = imdp.params.clone();
    if excluded(&bx) {
        return Err(Error::PruneEmpty {
            file: spec.file.clone(),
            message: format!("no parameter value in the declared box explains the observations at confidence {confidence}"),
        });
    }
    for _round in 0..8 {
        let before = bx.clone();
        for i in 0..bx.len() {
            let Some(r) = bx.get(i).cloned() else { continue };
            if r.hi <= r.lo {
                continue;
            }
            let slab = |lo: f64, hi: f64| {
                let mut s = bx.clone();
                if let Some(x) = s.get_mut(i) {
                    x.lo = lo;
                    x.hi = hi;
                }
                s
            };
            // New lower end: the largest x with [lo, x] cut away.
            let (mut cut, mut keep) = (r.lo, r.hi);
            for _ in 0..48 {
                let mid = 0.5 * (cut + keep);
                if excluded(&slab(r.lo, mid)) {
                    cut = mid;
                } else {
                    keep = mid;
                }
            }
            let new_lo = cut;
            // New upper end: the smallest x with [x, hi] cut away.
            let (mut cut, mut keep) = (r.hi, new_lo);
            for _ in 0..48 {
                let mid = 0.5 * (cut + keep);
                if excluded(&slab(mid, r.hi)) {
                    cut = mid;
                } else {
                    keep = mid;
                }
            }
            if let Some(x) = bx.get_mut(i) {
                x.lo = new_lo;
                x.hi = cut.max(new_lo);
            }
        }
        if bx == before {
            break;
        }
    }
    Ok(PruneReport {
        spec: spec.model.name.clone(),
        observations: counts.observations,
        ambiguous: counts.ambiguous,
        transitions_used: k_used,
        confidence,
        declared: ranges(&imdp.params),
        parameters: ranges(&bx),
        pruned: bx,
    })
}

/// Read the observations `text` (named `file`) and prune `spec`'s declared box at
/// `confidence`.
pub fn prune_text(spec: &Spec, file: &str, text: &str, confidence: f64) -> Result<PruneReport> {
    let imdp = super::build(spec)?;
    let counts = read(spec, &imdp, file, text)?;
    prune_counts(spec, &imdp, &counts, confidence)
}

/// The prune report as text.
pub fn text(r: &PruneReport) -> String {
    let mut s = format!(
        "observations: {} ({} transitions with parameter-dependent probabilities used{}), confidence {}\n",
        r.observations,
        r.transitions_used,
        if r.ambiguous > 0 { format!(", {} ambiguous skipped", r.ambiguous) } else { String::new() },
        r.confidence
    );
    for (p, d) in r.parameters.iter().zip(&r.declared) {
        s.push_str(&format!("  {} in [{}, {}] (declared [{}, {}])\n", p.name, p.lo, p.hi, d.lo, d.hi));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// P(X <= k) for X ~ Binomial(n, p), summed directly.
    fn cdf(k: u64, n: u64, p: f64) -> f64 {
        let mut total = 0.0;
        let mut term = (1.0 - p).powi(i32::try_from(n).unwrap());
        for i in 0..=k {
            total += term;
            let (i, n) = (i as f64, n as f64);
            term *= (n - i) / (i + 1.0) * p / (1.0 - p);
        }
        total
    }

    #[test]
    fn clopper_pearson_matches_direct_binomial_sums() {
        for (k, n) in [(0u64, 10u64), (1, 10), (5, 10), (10, 10), (3, 50), (17, 40), (0, 200), (2, 500)] {
            for alpha in [0.01, 0.05, 0.2] {
                let (lo, hi) = clopper_pearson(k, n, alpha);
                assert!(lo <= k as f64 / n as f64 && k as f64 / n as f64 <= hi, "{k}/{n}: [{lo}, {hi}]");
                // At the ends each tail is alpha / 2 (within the margin).
                if k > 0 {
                    let upper_tail = 1.0 - cdf(k - 1, n, lo + 2e-9);
                    assert!((upper_tail - alpha / 2.0).abs() < 1e-6, "{k}/{n} lo {lo}: {upper_tail}");
                    assert!(1.0 - cdf(k - 1, n, lo) <= alpha / 2.0 + 1e-9);
                }
                if k < n {
                    assert!(cdf(k, n, hi) <= alpha / 2.0 + 1e-9, "{k}/{n} hi {hi}: {}", cdf(k, n, hi));
                    assert!((cdf(k, n, hi - 2e-9) - alpha / 2.0).abs() < 1e-6);
                }
            }
        }
    }

    /// The plain `Pmax(F unsafe)` under `shield` at the true parameters: the plain builder
    /// and solver, independent of the interval code.
    fn plain_at_truth(spec: &Spec, shield: &safespec_runtime::artifact::Shield) -> f64 {
        use safespec_verifier::solve::{self, Reach, SolveOptions};
        let m = plain_at(spec, &true_point(spec).unwrap()).unwrap();
        let keep = safespec_compiler::artifact::shield_choices(&m, shield);
        let (sub, _) = m.restrict(&keep);
        let (unsafe_set, _) = safespec_verifier::classes::unsafe_and_goal(&sub);
        let q = Reach { stay: None, target: &unsafe_set, opt: mdp::OptDir::Max };
        solve::reach(&sub, &safespec_verifier::graph::Preds::new(&sub), &q, &SolveOptions::default()).over_initial(&sub, true).upper
    }

    #[test]
    fn shields_from_pruned_boxes_grow_and_keep_their_guarantee_at_the_truth() {
        for name in ["risky_shortcut.safe", "lossy_link.safe", "cliff_grid_slip.safe"] {
            let spec = Spec::load(&format!("{}/../specs/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap();
            let csv = sample(&spec, 20_000, Some(5)).unwrap().csv;
            let lines: Vec<&str> = csv.lines().collect();
            let mut last_allowed = 0;
            for n in [0usize, 1000, 5000, 20_000] {
                let bx = if n == 0 {
                    interval::declared_box(&spec.model)
                } else {
                    prune_text(&spec, "obs", &lines[..=n].join("\n"), DEFAULT_CONFIDENCE).unwrap().pruned
                };
                let truth = true_point(&spec).unwrap();
                assert!(bx.iter().zip(&truth).all(|(r, t)| r.lo <= *t && *t <= r.hi), "{name} after {n}: {bx:?}");
                let Ok((shield, _, b)) = crate::robust::artifact::shield(&spec, &bx, None).unwrap() else { continue };
                let v = plain_at_truth(&spec, &shield);
                assert!(v <= b.value + 1e-9 && v <= shield.worst_pmax_unsafe + 1e-9, "{name} after {n}: {v} > {}", b.value);
                let allowed: usize = shield.states.iter().map(|r| r.allowed.len()).sum();
                if name == "risky_shortcut.safe" {
                    assert!(allowed >= last_allowed, "{name} after {n}: {allowed} < {last_allowed}");
                }
                last_allowed = allowed;
            }
            if name == "risky_shortcut.safe" {
                // With all the data the shortcut is allowed in both states: every action.
                assert_eq!(last_allowed, 4, "{name}");
            }
        }
    }

    #[test]
    fn ln_gamma_is_right_on_integers() {
        let mut fact = 1.0f64;
        for n in 1..30u32 {
            assert!((ln_gamma(f64::from(n)) - fact.ln()).abs() < 1e-10 * fact.ln().abs().max(1.0), "{n}");
            fact *= f64::from(n);
        }
    }
}
