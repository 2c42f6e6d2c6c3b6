//! Parameter regions of a parametric discrete spec (`safespec regions`): the declared
//! parameter box split into regions, each decided for one property, in the style of
//! parameter lifting.
//!
//! A region **holds** when the uncoupled worst case on it (nature adversarial to the bound,
//! [`crate::robust::solve_on`]) meets the bound: then every parameter value in the region,
//! held fixed for the whole run, meets it too. A region is **violated** when even the
//! uncoupled *best* case on it (nature cooperative) breaks the bound: then every parameter
//! value in it breaks it. Otherwise it is **unknown** and is bisected (along its widest side
//! relative to the declared box) until the depth limit or the coverage target is reached,
//! breadth first, so the output depends only on the input. (Not the `safe` / `critical`
//! state regions of a spec, which live in [`crate::regions`].)

use crate::error::{Error, Result};
use crate::robust::{self, ranges, Judged, Range};
use crate::spec::Spec;
use safespec_compiler::mdp::interval::{self, ParamRange};
use safespec_verifier::robust::{opposite, RobustOptions as SolverOptions};
use safespec_verifier::solve::Quantity;
use serde::Serialize;
use std::collections::VecDeque;

/// Most regions `regions` evaluates, whatever the depth or coverage asked for.
pub const MAX_REGIONS: usize = 4096;

/// Largest `--depth`.
pub const MAX_DEPTH: u32 = 16;

/// How far to refine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Bisect unknown regions up to this depth.
    Depth(u32),
    /// Bisect unknown regions (breadth first, up to [`MAX_DEPTH`]) until this fraction of the
    /// box is decided.
    Coverage(f64),
}

/// A region's verdict: the property holds (is violated) for every parameter value in it, or
/// neither is proven. The gate's verdict type, whose words are the same.
pub use crate::gate::Verdict;

/// One region.
#[derive(Debug, Clone, Serialize)]
pub struct Region {
    /// Its box, one range per parameter.
    #[serde(rename = "box")]
    pub bx: Vec<Range>,
    /// How often the declared box was bisected to get it.
    pub depth: u32,
    /// Its verdict.
    pub verdict: Verdict,
    /// Its fraction of the declared box's volume.
    pub volume: f64,
    /// Uncoupled bounds with nature adversarial (the worst case on the region).
    pub worst: Quantity,
    /// Uncoupled bounds with nature cooperative (the best case on the region).
    pub best: Quantity,
}

/// `regions SPEC --property NAME`.
#[derive(Debug, Clone, Serialize)]
pub struct RegionsReport {
    /// The spec's name.
    pub spec: String,
    /// The property.
    pub property: String,
    /// It as written.
    pub formula: String,
    /// The declared parameter box.
    pub parameters: Vec<Range>,
    /// The regions, ordered by their lower corners (first parameter first).
    pub regions: Vec<Region>,
    /// The fraction of the box's volume whose verdict is holds.
    pub holds_fraction: f64,
    /// The fraction whose verdict is violated.
    pub violated_fraction: f64,
    /// The decided fraction (holds + violated).
    pub covered: f64,
    /// Whether the worst case is the largest value (nature maximises against a `<=` bound).
    pub worst_high: bool,
    /// The property holds on the whole box (`true`), is violated somewhere (`false`), or
    /// neither is proven (`null`).
    pub holds: Option<bool>,
}

/// Decide `property` of `spec` region by region.
pub fn regions(spec: &Spec, property: &str, target: Target, opts: &SolverOptions) -> Result<RegionsReport> {
    let imdp = robust::build(spec)?;
    let props = crate::discrete::properties(spec, &imdp.mdp)?;
    let Some(ir) = props.iter().find(|p| p.name == property) else {
        let names: Vec<&str> = props.iter().map(|p| p.name.as_str()).collect();
        return Err(Error::RegionsProperty {
            file: spec.file.clone(),
            message: format!(
                "no property `{property}` (properties: {})",
                if names.is_empty() { "none".to_string() } else { names.join(", ") }
            ),
        });
    };
    let p = Judged::of(ir).map_err(|why| Error::RegionsProperty { file: spec.file.clone(), message: format!("`{property}`: {why}") })?;
    let declared = imdp.params.clone();
    if declared.is_empty() {
        return Err(Error::RegionsProperty {
            file: spec.file.clone(),
            message: "the spec declares no parameters: there is no parameter space to split (interval probabilities alone have no regions)"
                .into(),
        });
    }
    let nature = p.nature();
    let (max_depth, coverage) = match target {
        Target::Depth(d) => (d.min(MAX_DEPTH), None),
        Target::Coverage(f) => (MAX_DEPTH, Some(f)),
    };
    let mut queue: VecDeque<(Vec<ParamRange>, u32)> = VecDeque::from([(declared.clone(), 0)]);
    let mut out: Vec<Region> = Vec::new();
    let mut decided = 0.0;
    let mut evaluated = 0usize;
    while let Some((bx, depth)) = queue.pop_front() {
        let worst = robust::solve_on(&imdp, spec, &bx, &p, nature, opts)?;
        let best = robust::solve_on(&imdp, spec, &bx, &p, opposite(nature), opts)?;
        evaluated += 1;
        let verdict = if p.decide(&worst) == Some(true) {
            Verdict::Holds
        } else if p.decide(&best) == Some(false) {
            Verdict::Violated
        } else {
            Verdict::Unknown
        };
        let vol = robust::volume(&bx, &declared);
        if verdict != Verdict::Unknown {
            decided += vol;
        }
        let covered_enough = coverage.is_some_and(|f| decided >= f);
        let room = evaluated + queue.len() + 2 <= MAX_REGIONS;
        if verdict == Verdict::Unknown && depth < max_depth && !covered_enough && room {
            let axis = robust::split_axis(&bx, &declared);
            let (a, b) = interval::split_box(&bx, axis);
            queue.push_back((a, depth + 1));
            queue.push_back((b, depth + 1));
            continue;
        }
        out.push(Region { bx: ranges(&bx), depth, verdict, volume: vol, worst, best });
    }
    // By position: lower corners compared parameter by parameter.
    out.sort_by(|a, b| a.bx.iter().zip(&b.bx).map(|(x, y)| x.lo.total_cmp(&y.lo)).find(|o| o.is_ne()).unwrap_or(std::cmp::Ordering::Equal));
    let frac = |v: Verdict| out.iter().filter(|r| r.verdict == v).map(|r| r.volume).sum::<f64>();
    let (holds_fraction, violated_fraction) = (frac(Verdict::Holds), frac(Verdict::Violated));
    let holds = if out.iter().all(|r| r.verdict == Verdict::Holds) {
        Some(true)
    } else if out.iter().any(|r| r.verdict == Verdict::Violated) {
        Some(false)
    } else {
        None
    };
    Ok(RegionsReport {
        spec: spec.model.name.clone(),
        property: property.to_string(),
        formula: crate::discrete::written_formula(spec, ir).unwrap_or_else(|| property.to_string()),
        parameters: ranges(&declared),
        regions: out,
        holds_fraction,
        violated_fraction,
        covered: holds_fraction + violated_fraction,
        worst_high: p.worst_high(),
        holds,
    })
}

/// The regions report as text: one line per region, then the fractions.
pub fn text(r: &RegionsReport) -> String {
    let mut out = format!("spec {}: property {} ({}) over {}\n", r.spec, r.property, r.formula, robust::box_words(&r.parameters));
    for g in &r.regions {
        let bound = match g.verdict {
            Verdict::Violated if r.worst_high => format!("best case >= {}", crate::text::number(g.best.lower)),
            Verdict::Violated => format!("best case <= {}", crate::text::number(g.best.upper)),
            _ => format!("worst case in [{}, {}]", crate::text::number(g.worst.lower), crate::text::number(g.worst.upper)),
        };
        out.push_str(&format!("  {:<9} {}  ({bound})\n", g.verdict.as_str(), robust::box_words(&g.bx)));
    }
    let pct = |f: f64| format!("{:.1} %", 100.0 * f);
    out.push_str(&format!(
        "{} regions: holds on {}, violated on {}, unknown on {} of the box (covered {})\n",
        r.regions.len(),
        pct(r.holds_fraction),
        pct(r.violated_fraction),
        pct((1.0 - r.covered).max(0.0)),
        pct(r.covered)
    ));
    out
}

/// The regions of a two-parameter report as an SVG picture (first parameter across, second
/// up; green holds, red violated, grey unknown); a one-parameter report as a strip. `None`
/// with more than two parameters.
pub fn svg(r: &RegionsReport) -> Option<String> {
    let (w, h, pad) = (480.0, 480.0, 60.0);
    let (px, py) = match r.parameters.as_slice() {
        [a] => (a, None),
        [a, b] => (a, Some(b)),
        _ => return None,
    };
    let strip = py.is_none();
    let ph = if strip { 60.0 } else { h };
    let sx = |v: f64| pad + (v - px.lo) / (px.hi - px.lo).max(f64::MIN_POSITIVE) * w;
    let sy = |v: f64| py.map_or(pad, |q| pad + ph - (v - q.lo) / (q.hi - q.lo).max(f64::MIN_POSITIVE) * ph);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" font-family=\"sans-serif\" font-size=\"12\">\n",
        w + 2.0 * pad,
        ph + 2.0 * pad,
        w + 2.0 * pad,
        ph + 2.0 * pad
    );
    s.push_str(&format!(
        "<text x=\"{}\" y=\"20\" text-anchor=\"middle\">{}: {} ({} covered)</text>\n",
        pad + w / 2.0,
        xml(&r.property),
        xml(&r.formula),
        format_args!("{:.1} %", 100.0 * r.covered)
    ));
    for g in &r.regions {
        let (Some(x), y) = (g.bx.first(), g.bx.get(1)) else { continue };
        let (x0, x1) = (sx(x.lo), sx(x.hi));
        let (y0, y1) = match y {
            Some(y) => (sy(y.hi), sy(y.lo)),
            None => (pad, pad + ph),
        };
        let fill = match g.verdict {
            Verdict::Holds => "#4caf50",
            Verdict::Violated => "#e53935",
            Verdict::Unknown => "#bdbdbd",
        };
        s.push_str(&format!(
            "<rect x=\"{x0:.2}\" y=\"{y0:.2}\" width=\"{:.2}\" height=\"{:.2}\" fill=\"{fill}\" stroke=\"white\" stroke-width=\"0.5\"><title>{}: {}</title></rect>\n",
            (x1 - x0).max(0.0),
            (y1 - y0).max(0.0),
            g.verdict.as_str(),
            xml(&robust::box_words(&g.bx))
        ));
    }
    let num = crate::text::number;
    s.push_str(&format!("<text x=\"{pad}\" y=\"{}\">{}</text>\n", pad + ph + 18.0, num(px.lo)));
    s.push_str(&format!("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>\n", pad + w, pad + ph + 18.0, num(px.hi)));
    s.push_str(&format!("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n", pad + w / 2.0, pad + ph + 36.0, xml(&px.name)));
    if let Some(q) = py {
        s.push_str(&format!("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>\n", pad - 6.0, pad + ph, num(q.lo)));
        s.push_str(&format!("<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>\n", pad - 6.0, pad + 10.0, num(q.hi)));
        s.push_str(&format!(
            "<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">{}</text>\n",
            pad + ph / 2.0,
            pad + ph / 2.0,
            xml(&q.name)
        ));
    }
    s.push_str("</svg>\n");
    Some(s)
}

fn xml(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
