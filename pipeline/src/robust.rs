//! Robust verification of parametric discrete specs: transition probabilities that depend on
//! the unknown parameters (or are PRISM-style intervals) make the spec's model an interval
//! MDP over the declared parameter box ([`safespec_compiler::mdp::interval`]); a property
//! holds only when it holds for every parameter value in the box.
//!
//! Nature is adversarial to each property's bound: for `P… <= b` it maximises the value (for
//! `Pmax(F unsafe)` the worst case is the maximum over schedulers and parameters; for
//! `Pmin(F unsafe)` the best scheduler against the worst parameters), for `P… >= b` it
//! minimises it. Two semantics ([`Mode`]):
//! - *uncoupled*: each state–action distribution varies independently inside its hull over
//!   the box, at every step (robust value iteration, [`safespec_verifier::robust`]): sound,
//!   fast, and an over-approximation of the coupled worst case;
//! - *coupled* (the default): one parameter vector for the whole run. The box is split into
//!   regions (parameter lifting); each region's worst case is bounded by the uncoupled
//!   semantics on that region, and each region's centre by the (nearly degenerate)
//!   interval model at its corners and centre ([`probes`], with nature cooperative: a proven
//!   bound on the far side of the value at that point). The worst case lies between the
//!   best probe and the worst region; the region with the worst bound is split until the
//!   bounds meet or the budget ([`RobustOptions::max_regions`], [`RobustOptions::max_depth`])
//!   is spent. Interval probabilities `[lo, hi]` stay uncoupled in both modes (nature picks
//!   inside them at every step); with them the probes' bounds are the cooperative case of
//!   those intervals too, sound but looser.

use crate::error::{Error, Result};
use crate::spec::Spec;
use safespec_compiler::mdp::interval::{self, IntervalMdp, ParamRange};
use safespec_compiler::mdp::{self, BuildOptions, Objective, OptDir, PropertyIr, PropertyKindIr, Relation};
use safespec_verifier::check;
use safespec_verifier::robust::{self, IntervalModel, RobustOptions as SolverOptions};
use safespec_verifier::solve::{Quantity, Reach, SolveOptions};
use serde::Serialize;

pub use safespec_verifier::robust::Mode;

pub mod artifact;
pub mod prune;

/// Knobs of robust checking.
#[derive(Debug, Clone, Copy)]
pub struct RobustOptions {
    /// Coupled (region refinement) or uncoupled (one interval MDP over the whole box).
    pub mode: Mode,
    /// Coupled: most regions evaluated per property.
    pub max_regions: usize,
    /// Coupled: most bisections of one region.
    pub max_depth: u32,
    /// The solver's options.
    pub solver: SolverOptions,
}

impl RobustOptions {
    /// The defaults with the plain solver options `solve` (ε): coupled, at most 32 regions
    /// per property, depth at most 12.
    pub fn new(solve: SolveOptions) -> RobustOptions {
        RobustOptions { mode: Mode::Coupled, max_regions: 32, max_depth: 12, solver: SolverOptions { solve, ..SolverOptions::default() } }
    }
}

/// One parameter's range, as reported.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Range {
    /// The parameter.
    pub name: String,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// A box as reported.
pub fn ranges(bx: &[ParamRange]) -> Vec<Range> {
    bx.iter().map(|r| Range { name: r.name.clone(), lo: r.lo, hi: r.hi }).collect()
}

/// Build the interval MDP of a parametric spec; a failure names the spec's line and column.
pub fn build(spec: &Spec) -> Result<IntervalMdp> {
    interval::build_interval(&spec.model, &BuildOptions::default()).map_err(|source| match source {
        interval::IntervalError::Build(b @ mdp::BuildError::TooManyStates { .. }) => {
            Error::StateLimit { file: spec.file.clone(), source: Box::new(b) }
        }
        interval::IntervalError::Build(b) => {
            Error::Build { file: spec.file.clone(), line_col: b.span().map(|sp| spec.line_col(sp.start)), source: Box::new(b) }
        }
        source => Error::Robust {
            file: spec.file.clone(),
            line_col: source.span().filter(|sp| sp.end > sp.start).map(|sp| spec.line_col(sp.start)),
            source: Box::new(source),
        },
    })
}

/// A property robust checking can judge: a probability with a bound.
#[derive(Debug, Clone)]
pub struct Judged<'a> {
    /// The lowered property.
    pub ir: &'a PropertyIr,
    /// Max or min over schedulers.
    pub opt: OptDir,
    /// `stay U target` or `F target`.
    pub stay: Option<&'a [bool]>,
    /// Target states.
    pub target: &'a [bool],
    /// Step bound.
    pub steps: Option<u32>,
    /// Comparison.
    pub relation: Relation,
    /// The bound.
    pub bound: f64,
}

impl<'a> Judged<'a> {
    /// The property as a robust question, or why it is not one.
    pub fn of(ir: &'a PropertyIr) -> std::result::Result<Judged<'a>, String> {
        match &ir.kind {
            PropertyKindIr::Bounded { opt, objective: Objective::Reach { stay, target, steps }, relation, bound } => {
                Ok(Judged { ir, opt: *opt, stay: stay.as_deref(), target, steps: *steps, relation: *relation, bound: *bound })
            }
            PropertyKindIr::Bounded { objective: Objective::Reward { .. }, .. } => Err(
                "robust checking of expected rewards is not supported yet: only probability properties are judged over the parameter box"
                    .into(),
            ),
            PropertyKindIr::PolicySafe { .. } => Err("`policy safe` needs a policy, which parametric specs cannot check yet".into()),
            PropertyKindIr::NotApplicable(why) => Err(why.clone()),
        }
    }

    /// The direction in which nature is adversarial to the bound.
    pub fn nature(&self) -> OptDir {
        robust::adversarial(self.relation)
    }

    /// Whether the worst case is the largest value (nature maximises).
    pub fn worst_high(&self) -> bool {
        self.nature() == OptDir::Max
    }

    /// Decide the bound from a quantity's sound bounds.
    pub fn decide(&self, q: &Quantity) -> Option<bool> {
        check::decide(q, self.relation, self.bound)
    }
}

/// The uncoupled bounds of property `p` on the box `bx`, with nature playing `nature`, over
/// the initial states (the extreme in nature's direction).
pub fn solve_on(
    imdp: &IntervalMdp,
    spec: &Spec,
    bx: &[ParamRange],
    p: &Judged<'_>,
    nature: OptDir,
    opts: &SolverOptions,
) -> Result<Quantity> {
    let iv = imdp.on_box(bx).map_err(|e| Error::Robust {
        file: spec.file.clone(),
        line_col: e.span().filter(|sp| sp.end > sp.start).map(|sp| spec.line_col(sp.start)),
        source: Box::new(e),
    })?;
    let m = IntervalModel { mdp: &imdp.mdp, intervals: &iv };
    let q = Reach { stay: p.stay, target: p.target, opt: p.opt };
    let sol = robust::robust_reach(&m, &q, nature, p.steps, opts);
    Ok(sol.over_initial(&imdp.mdp, nature == OptDir::Max))
}

/// The points of a box where the coupled worst case is probed (each as a degenerate box):
/// its corners when there are at most [`MAX_CORNER_PARAMS`] parameters, and its centre.
pub fn probes(bx: &[ParamRange]) -> Vec<Vec<ParamRange>> {
    let mut out = Vec::new();
    if bx.len() <= MAX_CORNER_PARAMS {
        for mask in 0..(1usize << bx.len()) {
            out.push(
                bx.iter()
                    .enumerate()
                    .map(|(i, r)| {
                        let v = if mask >> i & 1 == 1 { r.hi } else { r.lo };
                        ParamRange { name: r.name.clone(), lo: v, hi: v }
                    })
                    .collect(),
            );
        }
    }
    out.push(centre(bx));
    out
}

/// Most parameters whose box corners are probed (2^3 = 8 corners per region).
pub const MAX_CORNER_PARAMS: usize = 3;

/// The centre of a box as a degenerate box.
pub fn centre(bx: &[ParamRange]) -> Vec<ParamRange> {
    bx.iter()
        .map(|r| {
            let c = 0.5 * (r.lo + r.hi);
            ParamRange { name: r.name.clone(), lo: c, hi: c }
        })
        .collect()
}

/// The axis to split: the widest relative to the declared box (the first on ties).
pub fn split_axis(bx: &[ParamRange], declared: &[ParamRange]) -> usize {
    let rel = |i: usize| {
        let (Some(r), Some(d)) = (bx.get(i), declared.get(i)) else { return 0.0 };
        let w = d.hi - d.lo;
        if w > 0.0 {
            (r.hi - r.lo) / w
        } else {
            0.0
        }
    };
    (0..bx.len()).fold(0, |best, i| if rel(i) > rel(best) { i } else { best })
}

/// The relative volume of `bx` in the declared box (1 when the box has no extent).
pub fn volume(bx: &[ParamRange], declared: &[ParamRange]) -> f64 {
    bx.iter().zip(declared).map(|(r, d)| if d.hi > d.lo { (r.hi - r.lo) / (d.hi - d.lo) } else { 1.0 }).product()
}

/// A leaf of the coupled refinement.
struct Leaf {
    bx: Vec<ParamRange>,
    depth: u32,
    /// Uncoupled bounds on the region, nature adversarial.
    worst: Quantity,
    /// The far proven bound of the value at the region's probe points (corners, centre):
    /// the worst case is at least (for `worst_high`) this.
    point: f64,
}

/// The coupled worst case of `p`: bounds, regions evaluated and the region holding the
/// worst bound.
pub struct Coupled {
    /// The worst case over the box.
    pub quantity: Quantity,
    /// Regions evaluated.
    pub regions: usize,
    /// The region whose uncoupled bound is the worst (where the worst case may be).
    pub worst_region: Vec<ParamRange>,
}

/// The coupled worst case of property `p` over the declared box, by region refinement.
pub fn coupled(imdp: &IntervalMdp, spec: &Spec, p: &Judged<'_>, opts: &RobustOptions) -> Result<Coupled> {
    let nature = p.nature();
    let high = p.worst_high();
    let declared = &imdp.params;
    let eval = |bx: Vec<ParamRange>, depth: u32| -> Result<Leaf> {
        let worst = solve_on(imdp, spec, &bx, p, nature, &opts.solver)?;
        let mut point = if high { 0.0f64 } else { 1.0f64 };
        for probe in probes(&bx) {
            // A degenerate box: the value at that parameter point, bounded from the far side.
            let q = solve_on(imdp, spec, &probe, p, robust::opposite(nature), &opts.solver)?;
            point = if high { point.max(q.lower) } else { point.min(q.upper) };
        }
        Ok(Leaf { bx, depth, worst, point })
    };
    let mut leaves = vec![eval(declared.clone(), 0)?];
    let mut evaluated = 1;
    // The worst bound of a leaf in nature's direction, and the far (proven) bound of its centre.
    let worst_of = |l: &Leaf| if high { l.worst.upper } else { l.worst.lower };
    let point_of = |l: &Leaf| l.point;
    let worse = |a: f64, b: f64| if high { a > b } else { a < b };
    let eps = opts.solver.solve.epsilon;
    loop {
        let far = leaves.iter().map(point_of).fold(if high { 0.0 } else { 1.0 }, |a, b| if worse(b, a) { b } else { a });
        let pick = leaves.iter().enumerate().filter(|(_, l)| l.depth < opts.max_depth && declared.iter().any(|d| d.hi > d.lo)).fold(
            None::<(usize, f64)>,
            |best, (i, l)| match best {
                Some((_, v)) if !worse(worst_of(l), v) => best,
                _ => Some((i, worst_of(l))),
            },
        );
        let Some((i, w)) = pick else { break };
        let gap = (w - far).abs();
        if gap <= eps * (w.abs() + far.abs()) || gap <= 1e-15 || evaluated + 2 > opts.max_regions {
            break;
        }
        let leaf = leaves.swap_remove(i);
        let axis = split_axis(&leaf.bx, declared);
        let (a, b) = interval::split_box(&leaf.bx, axis);
        leaves.push(eval(a, leaf.depth + 1)?);
        leaves.push(eval(b, leaf.depth + 1)?);
        evaluated += 2;
    }
    // Regions in a fixed order (the split order depends only on the input).
    leaves.sort_by(|a, b| {
        a.bx.iter().zip(&b.bx).map(|(x, y)| x.lo.total_cmp(&y.lo)).find(|o| o.is_ne()).unwrap_or(std::cmp::Ordering::Equal)
    });
    let worst_leaf = leaves.iter().fold(None::<&Leaf>, |best, l| match best {
        Some(b) if !worse(worst_of(l), worst_of(b)) => Some(b),
        _ => Some(l),
    });
    let w = worst_leaf.map_or(if high { 1.0 } else { 0.0 }, worst_of);
    let far = leaves.iter().map(point_of).fold(if high { 0.0 } else { 1.0 }, |a, b| if worse(b, a) { b } else { a });
    let (lower, upper) = if high { (far, w.max(far)) } else { (w.min(far), far) };
    let method = worst_leaf.map_or(safespec_verifier::solve::Method::IntervalIteration, |l| l.worst.method);
    Ok(Coupled {
        quantity: Quantity::from_bounds(lower, upper, eps, method),
        regions: evaluated,
        worst_region: worst_leaf.map_or_else(|| declared.clone(), |l| l.bx.clone()),
    })
}

/// One property's robust result.
#[derive(Debug, Clone, Serialize)]
pub struct RobustResult {
    /// The property's name.
    pub name: String,
    /// `true` holds for every parameter value in the box, `false` violated (for some value),
    /// `null` undecided or not applicable.
    pub holds: Option<bool>,
    /// The worst case over the box: status, bounds, method and — unless unknown — the value.
    #[serde(flatten)]
    pub quantity: Option<Quantity>,
    /// The property as written.
    pub formula: String,
    /// The semantics it was judged under.
    pub mode: Mode,
    /// Nature's direction (`max`: the worst case is the largest value).
    pub nature: &'static str,
    /// Coupled: regions evaluated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub regions: Option<usize>,
    /// Coupled: the region holding the worst bound.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub worst_region: Option<Vec<Range>>,
    /// Why it could not be checked or decided, if so.
    pub note: Option<String>,
}

/// `verify SPEC` on a parametric discrete spec.
#[derive(Debug, Clone, Serialize)]
pub struct RobustReport {
    /// The spec's name.
    pub spec: String,
    /// Reachable states (the same for every parameter value).
    pub states: usize,
    /// Choices.
    pub choices: usize,
    /// Transitions.
    pub transitions: usize,
    /// The declared parameter box every property is judged over.
    pub parameters: Vec<Range>,
    /// The semantics.
    pub mode: Mode,
    /// One result per property of `verify { … }`.
    pub properties: Vec<RobustResult>,
    /// All hold (`true`), one is violated (`false`), else undecided (`null`).
    pub holds: Option<bool>,
}

fn dir_name(d: OptDir) -> &'static str {
    match d {
        OptDir::Max => "max",
        OptDir::Min => "min",
    }
}

/// The one verdict of several: false if any is false, true if all are true, else unknown.
fn overall(v: impl Iterator<Item = Option<bool>>) -> Option<bool> {
    let mut all = Some(true);
    for x in v {
        match x {
            Some(false) => return Some(false),
            None => all = None,
            Some(true) => {}
        }
    }
    all
}

/// Verify a parametric discrete spec's properties over its declared parameter box.
pub fn verify(spec: &Spec, opts: &RobustOptions) -> Result<RobustReport> {
    verify_on(spec, None, opts)
}

/// [`verify`] over the box `bx` (inside the declared one, e.g. narrowed by observations)
/// instead of the declared box when given.
pub fn verify_on(spec: &Spec, bx: Option<&[ParamRange]>, opts: &RobustOptions) -> Result<RobustReport> {
    let mut imdp = build(spec)?;
    if let Some(bx) = bx {
        imdp.intervals = artifact::on_box(&imdp, spec, bx)?;
        imdp.params = bx.to_vec();
    }
    let props = crate::discrete::properties(spec, &imdp.mdp)?;
    let mut results = Vec::with_capacity(props.len());
    for ir in &props {
        let formula = crate::discrete::written_formula(spec, ir).unwrap_or_else(|| ir.name.clone());
        let mut r = RobustResult {
            name: ir.name.clone(),
            holds: None,
            quantity: None,
            formula,
            mode: opts.mode,
            nature: "max",
            regions: None,
            worst_region: None,
            note: None,
        };
        match Judged::of(ir) {
            Err(why) => r.note = Some(why),
            Ok(p) => {
                r.nature = dir_name(p.nature());
                // Without parameters (interval probabilities only) there is nothing to couple:
                // nature chooses inside the intervals step by step in both modes.
                let q = match opts.mode {
                    Mode::Coupled if !imdp.params.iter().any(|r| r.hi > r.lo) => {
                        solve_on(&imdp, spec, &imdp.params, &p, p.nature(), &opts.solver)?
                    }
                    Mode::Uncoupled => solve_on(&imdp, spec, &imdp.params, &p, p.nature(), &opts.solver)?,
                    Mode::Coupled => {
                        let c = coupled(&imdp, spec, &p, opts)?;
                        r.regions = Some(c.regions);
                        r.worst_region = Some(ranges(&c.worst_region));
                        c.quantity
                    }
                };
                r.holds = p.decide(&q);
                r.note = match r.holds {
                    None => Some("the sound bounds of the worst case straddle the threshold; result unknown".into()),
                    Some(false) if opts.mode == Mode::Uncoupled => Some(
                        "violated in the uncoupled semantics (distributions chosen step by step inside their hulls); `--robust coupled` judges one parameter vector per run"
                            .into(),
                    ),
                    Some(_) if !q.is_known() => Some("decided from the sound bounds; the worst case itself is unknown".into()),
                    Some(_) => None,
                };
                r.quantity = Some(q);
            }
        }
        results.push(r);
    }
    // Claims robust checking does not judge yet are reported unknown, never silently passed.
    let unjudged = |name: String, formula: String, what: &str| RobustResult {
        name,
        holds: None,
        quantity: None,
        formula,
        mode: opts.mode,
        nature: "max",
        regions: None,
        worst_region: None,
        note: Some(format!("{what} are not checked on parametric specs yet: unknown")),
    };
    for ir in crate::shield::deployed_properties(spec, &imdp.mdp)? {
        let formula = crate::discrete::written_formula(spec, &ir).unwrap_or_else(|| ir.name.clone());
        results.push(unjudged(ir.name.clone(), formula, "properties of the deployed system (`verify under shield`, `require`)"));
    }
    for region in &spec.model.regions {
        results.push(unjudged(region.name.clone(), "declared region".into(), "declared `safe` / `critical` regions"));
    }
    let holds = overall(results.iter().map(|r| r.holds));
    Ok(RobustReport {
        spec: spec.model.name.clone(),
        states: imdp.mdp.num_states(),
        choices: imdp.mdp.num_choices(),
        transitions: imdp.mdp.num_transitions(),
        parameters: ranges(&imdp.params),
        mode: opts.mode,
        properties: results,
        holds,
    })
}

/// A box in words: `slip in [0.05, 0.3], loss in [0, 0.1]`.
pub fn box_words(bx: &[Range]) -> String {
    let parts: Vec<String> =
        bx.iter().map(|r| format!("{} in [{}, {}]", r.name, crate::text::number(r.lo), crate::text::number(r.hi))).collect();
    parts.join(", ")
}

/// The robust report as text.
pub fn text(r: &RobustReport) -> String {
    let mut out = format!(
        "spec {}: {} states, {} choices, {} transitions (parametric: the same for every parameter value)\n",
        r.spec, r.states, r.choices, r.transitions
    );
    out.push_str(&format!("worst case over {} ({}):\n", box_words(&r.parameters), r.mode.as_str()));
    for p in &r.properties {
        let verdict = match p.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        };
        let val = match &p.quantity {
            Some(q) => crate::text::quantity_against(
                q,
                &p.formula.split_whitespace().last().and_then(|w| w.parse().ok()).into_iter().collect::<Vec<f64>>(),
            ),
            None => p.note.clone().unwrap_or_default(),
        };
        let extra = match (&p.regions, &p.worst_region) {
            (Some(1), _) => "  [1 region]".to_string(),
            (Some(n), Some(w)) => format!("  [{n} regions; worst near {}]", box_words(w)),
            _ => String::new(),
        };
        out.push_str(&format!("  {:<24} {:<9} {}  {}{extra}\n", p.name, verdict, p.formula, val));
    }
    out
}

/// `classes SPEC` on a parametric discrete spec: the classes and shields against the worst
/// parameters (uncoupled, so every guarantee holds for every parameter value in the box).
#[derive(Debug, Clone, Serialize)]
pub struct RobustClassesReport {
    /// The spec's name.
    pub spec: String,
    /// Reachable states.
    pub states: usize,
    /// The negligible-effect threshold δ.
    pub delta: f64,
    /// The shield bound.
    pub bound: f64,
    /// Where the bound came from.
    pub bound_source: crate::shield::BoundSource,
    /// The declared parameter box the classes and guarantees hold for.
    pub parameters: Vec<Range>,
    /// Always `uncoupled` (an over-approximation of every fixed parameter vector).
    pub mode: Mode,
    /// States per class.
    pub summary: std::collections::BTreeMap<&'static str, usize>,
    /// The unshielded model's robust figures.
    pub unshielded: safespec_verifier::classes::ShieldReport,
    /// The candidate shields with their robust worst cases.
    pub shields: Vec<safespec_verifier::classes::ShieldReport>,
    /// The recommended shield (meets the bound; best reach-avoid, then most choices).
    pub recommended_shield: Option<String>,
    /// Declared `safe` / `critical` regions, not checked on parametric specs yet (so the
    /// command's verdict is unknown when there are any).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub unchecked_regions: Vec<String>,
}

/// Robust classes and shields of a parametric discrete spec; `bound` overrides the spec's
/// shield bound (`--bound`).
pub fn classes(spec: &Spec, bound: Option<f64>, opts: &SolverOptions) -> Result<RobustClassesReport> {
    use safespec_verifier::classes::{self as plain_classes, Class};
    use safespec_verifier::robust::classes as rc;
    let imdp = build(spec)?;
    let props = crate::discrete::properties(spec, &imdp.mdp)?;
    let (unsafe_set, goal) = plain_classes::unsafe_and_goal(&imdp.mdp);
    let b = crate::shield::bound_of(spec, &props, &unsafe_set, bound);
    let m = IntervalModel { mdp: &imdp.mdp, intervals: &imdp.intervals };
    let c = rc::classify(&m, &unsafe_set, goal.as_deref(), spec.model.delta, b.value, opts);
    let count = |k: Class| c.classes.iter().filter(|x| **x == k).count();
    let summary =
        [("unsafe", count(Class::Unsafe)), ("critical", count(Class::Critical)), ("safe", count(Class::Safe))].into_iter().collect();
    let recommended_shield = rc::recommended(&c).map(|s| s.name.clone());
    Ok(RobustClassesReport {
        spec: spec.model.name.clone(),
        states: imdp.mdp.num_states(),
        delta: spec.model.delta,
        bound: b.value,
        bound_source: b.source,
        parameters: ranges(&imdp.params),
        mode: Mode::Uncoupled,
        summary,
        unshielded: c.unshielded,
        shields: c.shields,
        recommended_shield,
        unchecked_regions: spec.model.regions.iter().map(|r| r.name.clone()).collect(),
    })
}

/// The robust classes report as text.
pub fn classes_text(r: &RobustClassesReport) -> String {
    let mut out = format!(
        "spec {}: {} states, delta {}, bound {} ({}), against the worst parameters in {} (uncoupled)\n",
        r.spec,
        r.states,
        r.delta,
        r.bound,
        r.bound_source.as_str(),
        box_words(&r.parameters)
    );
    for (k, v) in &r.summary {
        out.push_str(&format!("  {k:<9} {v}\n"));
    }
    out.push_str("shield             allowed  blocked  worst Pmax(F unsafe)  best reach-avoid  meets bound\n");
    let cell = |q: &Quantity| crate::text::quantity_against(q, &[r.bound]);
    for s in std::iter::once(&r.unshielded).chain(&r.shields) {
        out.push_str(&format!(
            "  {:<16} {:>7}  {:>7}  {}  {}  {}\n",
            s.name,
            s.allowed_choices,
            s.blocked_choices,
            cell(&s.worst_pmax_unsafe),
            s.best_reach_avoid.as_ref().map_or("-".to_string(), cell),
            if s.meets_bound { "yes" } else { "no" }
        ));
    }
    match &r.recommended_shield {
        Some(n) => out.push_str(&format!("recommended shield: {n} (its worst case holds for every parameter value in the box)\n")),
        None => out.push_str("no shield meets the bound for every parameter value in the box\n"),
    }
    if !r.unchecked_regions.is_empty() {
        out.push_str(&format!("declared regions not checked on parametric specs yet (unknown): {}\n", r.unchecked_regions.join(", ")));
    }
    out
}
