//! Safety beyond one step for continuous specs: the invariant set of the plausible ensemble
//! ([`safespec_compiler::invariance`]) as the commands see it — the invariant actions of one
//! state (`safe-actions`, the default there) and the continuous safety classes (`classes`).
//!
//! "One-step" (the `--one-step` answer of `safe-actions`) proves only that the next state is not
//! unsafe. "Invariant" proves that the next state lies in a set from which, for every parameter
//! of the plausible box, some action keeps the state in the set forever — so the state is never
//! unsafe, not just after one step.

use crate::ensemble::{action_vector, plausible, prune_method, state_vector};
use crate::error::{Error, Result};
use crate::names::{named, named_box, Named, NamedBox};
use crate::simulator::simulator_for;
use crate::spec::Spec;
use safespec_compiler::expr::Interval;
use safespec_compiler::invariance::{self, CellClass, InvarianceSettings, Kernel, QuerySettings, Stats};
use safespec_compiler::sim::Simulator;
use serde::Serialize;

/// What every invariance answer names: the proof and the analysis behind it.
pub const PROVEN: &str = "invariant";

/// Figures of the analysis behind an answer: the analysis's own figures, flattened, and how
/// many elements the closure re-check covered.
#[derive(Debug, Clone, Serialize)]
pub struct AnalysisReport {
    /// The analysis's figures.
    #[serde(flatten)]
    pub stats: Stats,
    /// Elements whose closure was re-proved from scratch after the fixpoint (every claimed
    /// element: free of unsafe states, and its witness maps it into the set).
    pub closure_rechecked: usize,
}

/// The invariant set of a spec's plausible ensemble, with what produced it.
pub struct Analysis {
    /// The set.
    pub kernel: Kernel,
    /// The simulator (expression dynamics).
    pub sim: Box<dyn Simulator>,
    /// `declared`, `box` or `instances`.
    pub pruning: &'static str,
    /// Observations used for pruning.
    pub observations: usize,
    /// Elements whose closure was re-proved ([`Kernel::check_closure`]).
    pub closure_rechecked: usize,
}

impl Analysis {
    /// The analysis figures, with the closure re-check.
    pub fn report(&self) -> AnalysisReport {
        AnalysisReport { stats: self.kernel.stats.clone(), closure_rechecked: self.closure_rechecked }
    }
}

/// The invariant set of `spec` over its plausible box (declared, or pruned by the observations
/// in `observations`).
pub fn analyse(spec: &Spec, observations: Option<&str>, settings: &InvarianceSettings) -> Result<Analysis> {
    let spec = spec.require_continuous()?;
    let model = &spec.model;
    let sim = simulator_for(model)?;
    let (bounds, pruning, n_obs) = {
        let (ens, pruned) = plausible(sim.as_ref(), model, observations)?;
        (ens.bounds.clone(), prune_method(pruned.as_ref()), pruned.as_ref().map_or(0, |p| p.observations))
    };
    let isim = sim.interval().ok_or_else(|| {
        Error::Invariance(format!(
            "{}: the invariance analysis needs expression dynamics (interval evaluation); this spec's simulator has none (one-step answers: `safe-actions --one-step`; physics scenes: `map`)",
            spec.file
        ))
    })?;
    let (kernel, closure_rechecked) = kernel(&spec.file, model, isim, &bounds, settings)?;
    Ok(Analysis { kernel, sim, pruning, observations: n_obs, closure_rechecked })
}

/// The invariant set of `model` (spec file `file`) over the plausible box `bounds`, with the
/// number of elements whose closure was re-proved: a set that fails its re-check is never
/// returned.
pub fn kernel(
    file: &str,
    model: &safespec_lang::model::Model,
    isim: &dyn safespec_compiler::sim::IntervalSimulator,
    bounds: &[Interval],
    settings: &InvarianceSettings,
) -> Result<(Kernel, usize)> {
    let kernel = invariance::analyse(model, isim, bounds, settings).map_err(|e| Error::Invariance(format!("{file}: {e}")))?;
    let rechecked = kernel
        .check_closure(model, isim)
        .map_err(|e| Error::Invariance(format!("{file}: internal error, the invariant set failed its closure re-check: {e}")))?;
    Ok((kernel, rechecked))
}

/// The class name of a cell as the reports print it.
pub fn class_name(c: CellClass) -> &'static str {
    match c {
        CellClass::UnsafeState => "unsafe_state",
        CellClass::NotInvariant => "not_invariant",
        CellClass::Invariant => "invariant",
    }
}

/// What `safe-actions` reports by default.
#[derive(Debug, Clone, Serialize)]
pub struct InvariantActionsReport {
    /// The spec's name.
    pub spec: String,
    /// Always `invariant`: the actions keep the state in the invariant set.
    pub proven: &'static str,
    /// What the set is proven for.
    pub proven_for: &'static str,
    /// The state.
    pub state: Named,
    /// The class of the state's cell: `invariant`, `not_invariant`, `unsafe_state`.
    pub state_class: &'static str,
    /// The action variables.
    pub actions: Vec<String>,
    /// The plausible parameter box.
    pub plausible_box: NamedBox,
    /// `declared`, `box` or `instances`.
    pub pruning: &'static str,
    /// Observations used for pruning.
    pub observations: usize,
    /// Invariant action intervals (one continuous action).
    pub safe_intervals: Option<Vec<[f64; 2]>>,
    /// Invariant action boxes (several actions): per box, one `[lo, hi]` per action variable.
    pub safe_boxes: Option<Vec<Vec<[f64; 2]>>>,
    /// The largest invariant action (one action variable).
    pub max_safe_action: Option<f64>,
    /// The invariant action nearest to the one asked for.
    pub nearest_safe_action: Option<Named>,
    /// The analysis behind the answer.
    pub analysis: AnalysisReport,
}

/// `safe-actions`' invariant outcome: the report and the vectors behind it.
#[derive(Debug, Clone)]
pub struct InvariantActionSet {
    /// The report.
    pub report: InvariantActionsReport,
    /// State variable names.
    pub state_names: Vec<String>,
    /// Action variable names.
    pub action_names: Vec<String>,
    /// Parameter names.
    pub param_names: Vec<String>,
    /// The state.
    pub state: Vec<f64>,
    /// The plausible box.
    pub bounds: Vec<Interval>,
    /// Invariant intervals (one action) or boxes (several).
    pub intervals: Option<Vec<Interval>>,
    /// Invariant boxes (several actions).
    pub boxes: Vec<Vec<Interval>>,
    /// The nearest invariant action.
    pub nearest: Option<Vec<f64>>,
}

impl InvariantActionSet {
    /// True when no action is proven to keep the state in the invariant set.
    pub fn is_empty(&self) -> bool {
        self.intervals.as_ref().map_or(self.boxes.is_empty(), Vec::is_empty)
    }
}

/// The nearest point of the boxes to `target`.
fn nearest(intervals: Option<&[Interval]>, boxes: &[Vec<Interval>], target: &[f64]) -> Option<Vec<f64>> {
    let all: Vec<Vec<Interval>> = match intervals {
        Some(iv) => iv.iter().map(|i| vec![*i]).collect(),
        None => boxes.to_vec(),
    };
    let clamp = |b: &[Interval]| -> Vec<f64> { b.iter().zip(target).map(|(i, t)| t.clamp(i.lo, i.hi)).collect() };
    let dist = |p: &[f64]| p.iter().zip(target).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
    all.iter().map(|b| clamp(b)).min_by(|a, b| dist(a).total_cmp(&dist(b)))
}

/// The actions that keep `state` in the invariant set for every plausible parameter, and the
/// one nearest to `near` if given.
pub fn invariant_actions(
    spec: &Spec,
    state: &[String],
    near: &[String],
    observations: Option<&str>,
    settings: &InvarianceSettings,
) -> Result<InvariantActionSet> {
    let a = analyse(spec, observations, settings)?;
    let model = &spec.model;
    let sim = a.sim.as_ref();
    let state = state_vector(model, state)?;
    let near = if near.is_empty() { None } else { Some(action_vector(model, sim, near)?) };
    let isim = sim.interval().ok_or_else(|| Error::Invariance("no interval view".into()))?;
    let k = &a.kernel;
    let p = k.actions_at(isim, &state, QuerySettings::default());
    let (sn, an, pn) = (sim.state_names().to_vec(), sim.action_names().to_vec(), sim.param_names().to_vec());
    let nearest = near.as_ref().and_then(|t| nearest(p.intervals.as_deref(), &p.boxes, t));
    let max_safe_action = p.intervals.as_ref().and_then(|iv| iv.last().map(|i| i.hi));
    let report = InvariantActionsReport {
        spec: model.name.clone(),
        proven: PROVEN,
        proven_for: "every parameter in the plausible box, forever (the next state is in the invariant set)",
        state: named(&sn, &state),
        state_class: class_name(p.class.unwrap_or(CellClass::NotInvariant)),
        actions: an.clone(),
        plausible_box: named_box(&pn, &k.params),
        pruning: a.pruning,
        observations: a.observations,
        safe_intervals: p.intervals.as_ref().map(|iv| iv.iter().map(|i| [i.lo, i.hi]).collect()),
        safe_boxes: if p.intervals.is_some() {
            None
        } else {
            Some(p.boxes.iter().map(|b| b.iter().map(|i| [i.lo, i.hi]).collect()).collect())
        },
        max_safe_action,
        nearest_safe_action: nearest.as_ref().map(|v| named(&an, v)),
        analysis: a.report(),
    };
    Ok(InvariantActionSet {
        report,
        state_names: sn,
        action_names: an,
        param_names: pn,
        state,
        bounds: k.params.clone(),
        intervals: p.intervals,
        boxes: p.boxes,
        nearest,
    })
}

/// Counts and volume of one continuous safety class.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ClassFigures {
    /// Cells of the finest grid.
    pub cells: usize,
    /// Fraction of the declared state box's volume.
    pub fraction: f64,
}

/// What `classes` reports for a continuous spec.
#[derive(Debug, Clone, Serialize)]
pub struct ContinuousClassesReport {
    /// The spec's name.
    pub spec: String,
    /// Always `invariant`.
    pub proven: &'static str,
    /// The state variables (grid axes, in order).
    pub states: Vec<String>,
    /// The declared state box.
    pub state_box: NamedBox,
    /// The plausible parameter box.
    pub plausible_box: NamedBox,
    /// `declared`, `box` or `instances`.
    pub pruning: &'static str,
    /// Observations used for pruning.
    pub observations: usize,
    /// What the classes mean.
    pub legend: Legend,
    /// `unsafe`, `critical` and `safe`: cells and volume fractions.
    pub summary: std::collections::BTreeMap<&'static str, ClassFigures>,
    /// Cells per axis of the class map.
    pub cells_per_axis: Vec<usize>,
    /// The class map, one letter per cell (`u` unsafe, `c` critical, `s` safe), the first state
    /// variable varying fastest.
    pub map: String,
    /// The analysis behind the classes.
    pub analysis: AnalysisReport,
    /// The spec's declared regions against the invariant classes.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub regions: Vec<crate::regions::RegionCheck>,
}

/// What the classes mean.
#[derive(Debug, Clone, Serialize)]
pub struct Legend {
    /// Unsafe.
    #[serde(rename = "unsafe")]
    pub unsafe_: &'static str,
    /// Critical.
    pub critical: &'static str,
    /// Safe.
    pub safe: &'static str,
}

/// Legend texts.
pub const LEGEND: Legend = Legend {
    unsafe_: "unsafe, or not proven that some action avoids reaching unsafe for every plausible parameter",
    critical: "in the invariant set, but not every action is proven to keep the state there",
    safe: "in the invariant set, and every action keeps the state there",
};

/// A cell's continuous safety class letter.
pub(crate) fn letter(k: &Kernel, i: usize) -> char {
    match k.class.get(i) {
        Some(CellClass::Invariant) if k.all_actions_keep(i) => 's',
        Some(CellClass::Invariant) => 'c',
        _ => 'u',
    }
}

/// The continuous classes and the kernel behind them (for the SVG).
pub struct ContinuousClasses {
    /// The report.
    pub report: ContinuousClassesReport,
    /// The analysis.
    pub analysis: Analysis,
    /// The spec's declared regions (for the SVG's outlines).
    pub analysis_regions: Vec<safespec_lang::model::Region>,
}

/// The seed's safety classes for a continuous spec, on the invariance grid.
pub fn classes(spec: &Spec, observations: Option<&str>, settings: &InvarianceSettings) -> Result<ContinuousClasses> {
    let a = analyse(spec, observations, settings)?;
    let k = &a.kernel;
    let cells = k.grid.cell_indices();
    let map: String = cells.iter().map(|i| letter(k, *i)).collect();
    let total = cells.len().max(1);
    let mut summary = std::collections::BTreeMap::new();
    for (name, ch) in [("unsafe", 'u'), ("critical", 'c'), ("safe", 's')] {
        let cells = map.chars().filter(|c| *c == ch).count();
        #[expect(clippy::cast_precision_loss, reason = "cell counts are far below 2^53")]
        let fraction = cells as f64 / total as f64;
        summary.insert(name, ClassFigures { cells, fraction });
    }
    let sn = a.sim.state_names().to_vec();
    let sbox: Vec<Interval> = k.grid.lo.iter().zip(&k.grid.hi).map(|(l, h)| Interval::new(*l, *h)).collect();
    let report = ContinuousClassesReport {
        spec: spec.model.name.clone(),
        proven: PROVEN,
        states: sn.clone(),
        state_box: named_box(&sn, &sbox),
        plausible_box: named_box(a.sim.param_names(), &k.params),
        pruning: a.pruning,
        observations: a.observations,
        legend: LEGEND,
        summary,
        cells_per_axis: k.grid.n.clone(),
        map,
        analysis: a.report(),
        regions: crate::regions::check_continuous(spec, k)?,
    };
    Ok(ContinuousClasses { report, analysis: a, analysis_regions: spec.model.regions.clone() })
}

fn class_text(c: &str) -> &'static str {
    match c {
        "invariant" => "in the invariant set",
        "unsafe_state" => "possibly unsafe itself",
        _ => "not in the invariant set: not proven that any action avoids reaching unsafe for every plausible parameter",
    }
}

fn analysis_text(a: &AnalysisReport) -> String {
    let dims = |n: &[usize]| n.iter().map(usize::to_string).collect::<Vec<_>>().join("×");
    format!(
        "analysis: {} cells ({} + {} refinement level(s) near the boundary), {} candidate action boxes, invariant set {:.1} % of the state box, closure re-proved for {} elements",
        dims(&a.stats.cells_per_axis),
        dims(&a.stats.coarse_cells_per_axis),
        a.stats.refinements,
        a.stats.candidates,
        100.0 * a.stats.invariant_fraction,
        a.closure_rechecked
    )
}

/// The invariant `safe-actions` answer for humans.
pub fn actions_text(out: &InvariantActionSet) -> String {
    use std::fmt::Write;
    let r = &out.report;
    let an = out.action_names.join(",");
    let mut s = String::new();
    let _ = writeln!(s, "state: {}", crate::names::named_text(&out.state_names, &out.state));
    let _ = writeln!(s, "plausible parameters: {} ({})", crate::names::box_text(&out.param_names, &out.bounds), r.pruning);
    let _ = writeln!(s, "state class: {} ({})", r.state_class, class_text(r.state_class));
    let forever = "(invariant: the state stays in the invariant set, so never unsafe, for every plausible parameter)";
    match &out.intervals {
        Some(iv) if iv.is_empty() => {
            let _ = writeln!(s, "safe {an}: none — no action keeps the state in the invariant set for every plausible parameter");
        }
        Some(iv) => {
            let parts: Vec<String> = iv.iter().map(|i| format!("[{}, {}]", i.lo, i.hi)).collect();
            let _ = writeln!(s, "safe {an}: {} {forever}", parts.join(" ∪ "));
        }
        None if out.boxes.is_empty() => {
            let _ = writeln!(s, "safe {an}: none — no candidate action box keeps the state in the invariant set");
        }
        None => {
            let _ = writeln!(s, "safe {an}: {} candidate action boxes {forever}", out.boxes.len());
        }
    }
    if let Some(m) = r.max_safe_action {
        let _ = writeln!(s, "max safe action: {m}");
    }
    if let Some(a) = &out.nearest {
        let _ = writeln!(s, "nearest safe action: {}", crate::names::named_text(&out.action_names, a));
    }
    let _ = writeln!(s, "{}", analysis_text(&r.analysis));
    s
}

/// The continuous classes for humans.
pub fn classes_text(r: &ContinuousClassesReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "spec {}: continuous safety classes (invariant, for every parameter in the plausible box)", r.spec);
    let pbox: Vec<String> = r.plausible_box.iter().map(|(n, b)| format!("{n} in [{}, {}]", b[0], b[1])).collect();
    let _ = writeln!(s, "plausible parameters: {} ({})", pbox.join(", "), r.pruning);
    for (name, meaning) in [("unsafe", LEGEND.unsafe_), ("critical", LEGEND.critical), ("safe", LEGEND.safe)] {
        if let Some(f) = r.summary.get(name) {
            let _ = writeln!(s, "  {name:<9} {:>9} cells  {:>5.1} % of the state box  ({meaning})", f.cells, 100.0 * f.fraction);
        }
    }
    let _ = writeln!(s, "{}", analysis_text(&r.analysis));
    s.push_str(&crate::regions::text(&r.regions));
    s
}

/// The class map as an SVG picture: the first state variable across, the second (if any) up;
/// with more than two, the slice through the middle cell of the others. Runs of equal class in
/// a row are one rectangle, so the picture stays small at any resolution.
pub fn classes_svg(c: &ContinuousClasses) -> String {
    use crate::svg::canvas::{escape, rect, text, Canvas, Fixed};
    let k = &c.analysis.kernel;
    let r = &c.report;
    let g = &k.grid;
    let (w, h, left, top, bottom) = (480.0, 360.0, 60.0, 40.0, 50.0);
    let nx = g.n.first().copied().unwrap_or(1);
    let ny = if g.dims() >= 2 { g.n.get(1).copied().unwrap_or(1) } else { 1 };
    let h = if g.dims() >= 2 { h } else { 60.0 };
    let mut canvas = Canvas::new(&[
        ("width", &Fixed(w + left + 20.0, 0)),
        ("height", &Fixed(h + top + bottom, 0)),
        ("font-family", &"sans-serif"),
        ("font-size", &"12"),
    ]);
    let title = format!("{}: continuous safety classes (invariant, every plausible parameter)", r.spec);
    canvas.line(&text(&Fixed(left, 0), &20, &[], &escape(&title)));
    let (cw, ch) = {
        #[expect(clippy::cast_precision_loss, reason = "cell counts are small")]
        let v = (w / nx as f64, h / ny as f64);
        v
    };
    // Element coordinates: interval cells are 1..=n on each axis (0 and n + 1 are faces).
    let mut base: Vec<usize> = g.n.iter().map(|n| n / 2 + 1).collect();
    let colour = |ch: char| match ch {
        's' => "#4caf50",
        'c' => "#ffc107",
        _ => "#e53935",
    };
    for j in 0..ny {
        if let Some(b) = base.get_mut(1) {
            *b = j + 1;
        }
        let mut i = 0;
        while i < nx {
            if let Some(b) = base.get_mut(0) {
                *b = i + 1;
            }
            let l = letter(k, g.index(&base));
            let start = i;
            while i < nx {
                if let Some(b) = base.get_mut(0) {
                    *b = i + 1;
                }
                if letter(k, g.index(&base)) != l {
                    break;
                }
                i += 1;
            }
            #[expect(clippy::cast_precision_loss, reason = "cell counts are small")]
            let (x, y, rw) = (left + start as f64 * cw, top + h - (j + 1) as f64 * ch, (i - start) as f64 * cw);
            canvas.line(&rect(&Fixed(x, 2), &Fixed(y, 2), &Fixed(rw, 2), &Fixed(ch, 2), &[("fill", &colour(l))]));
        }
    }
    // Declared regions: the outline of the cells of the picture each may meet (their bounding
    // box), dashed blue for `safe`, dashed purple for `critical`, with the name and verdict.
    let mut region_notes = Vec::new();
    for (decl, check) in c.analysis_regions.iter().zip(&r.regions) {
        let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0usize, usize::MAX, 0usize);
        let mut cell = base.clone();
        for j in 0..ny {
            if let Some(b) = cell.get_mut(1) {
                *b = j + 1;
            }
            for i in 0..nx {
                if let Some(b) = cell.get_mut(0) {
                    *b = i + 1;
                }
                if crate::regions::may(&decl.expr, &g.cell_box(&cell)).0 {
                    (i0, i1, j0, j1) = (i0.min(i), i1.max(i), j0.min(j), j1.max(j));
                }
            }
        }
        let verdict = match check.holds {
            Some(true) => "holds",
            Some(false) => "VIOLATED",
            None => "unknown",
        };
        region_notes.push(format!("{} {} ({verdict})", decl.class.keyword(), decl.name));
        if i0 > i1 || j0 > j1 {
            continue;
        }
        let stroke = if decl.class == safespec_lang::ast::RegionClass::Safe { "#1e88e5" } else { "#8e24aa" };
        #[expect(clippy::cast_precision_loss, reason = "cell counts are small")]
        let (x, y, rw, rh) = (left + i0 as f64 * cw, top + h - (j1 + 1) as f64 * ch, (i1 + 1 - i0) as f64 * cw, (j1 + 1 - j0) as f64 * ch);
        canvas.line(&rect(
            &Fixed(x, 2),
            &Fixed(y, 2),
            &Fixed(rw, 2),
            &Fixed(rh, 2),
            &[("fill", &"none"), ("stroke", &stroke), ("stroke-width", &2), ("stroke-dasharray", &"6 3")],
        ));
        canvas.line(&text(&Fixed(x + 3.0, 2), &Fixed(y + 14.0, 2), &[("fill", &stroke)], &escape(&decl.name)));
    }
    let axis = |a: usize| -> String {
        let name = r.states.get(a).cloned().unwrap_or_default();
        format!("{name} ∈ [{}, {}]", g.lo.get(a).copied().unwrap_or(0.0), g.hi.get(a).copied().unwrap_or(0.0))
    };
    canvas.line(&text(&Fixed(left, 0), &Fixed(top + h + 18.0, 0), &[], &escape(&axis(0))));
    if g.dims() >= 2 {
        canvas.line(&text(
            &10,
            &Fixed(top + h / 2.0, 0),
            &[("transform", &format!("rotate(-90 10 {})", Fixed(top + h / 2.0, 0)))],
            &escape(&axis(1)),
        ));
    }
    let mut legend = String::from("red: unsafe   amber: critical   green: safe");
    if g.dims() > 2 {
        let others: Vec<String> =
            (2..g.dims()).map(|a| format!("{} at its middle cell", r.states.get(a).cloned().unwrap_or_default())).collect();
        legend.push_str(&format!("   (slice: {})", others.join(", ")));
    }
    if !region_notes.is_empty() {
        legend.push_str(&format!("   regions: {}", region_notes.join(", ")));
    }
    canvas.line(&text(&Fixed(left, 0), &Fixed(top + h + 38.0, 0), &[], &escape(&legend)));
    canvas.finish()
}
