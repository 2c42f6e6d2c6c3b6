//! The picture `run --out DIR` keeps for a one-state, one-action spec: the artifact's proven
//! safe actions per state cell (green), the true system's unsafe points (red dots, from the
//! simulator at the parameters' `true` values) and the policy's action over the state (magenta).
//! A handful of SVG primitives, written directly.

use safespec_runtime::artifact::{Artifact, Safety};
use std::fmt::Write;

const W: f64 = 560.0;
const H: f64 = 340.0;
const LEFT: f64 = 64.0;
const TOP: f64 = 36.0;

/// The SVG, or `None` when the artifact is not a one-state action table. `truth` holds
/// `(state, action, unsafe)` samples; `policy` the policy's `(state, action)` curve.
pub fn table_svg(art: &Artifact, truth: &[(f64, f64, bool)], policy: &[(f64, f64)]) -> Option<String> {
    let Safety::Table(t) = &art.safety else { return None };
    let ([s], [a], [n]) = (art.variables.states.as_slice(), art.variables.actions.as_slice(), t.cells_per_axis.as_slice()) else {
        return None;
    };
    // Zoom the action axis onto where the answers change: up to twice the largest action that
    // is safe anywhere (proven or true), at most the declared range.
    let top_safe = t.cells.iter().flatten().map(|iv| iv[1]).chain(truth.iter().filter(|p| !p.2).map(|p| p.1)).fold(a.lo, f64::max);
    let (a_lo, a_hi) = (a.lo, (a.lo + 2.0 * (top_safe - a.lo)).min(a.hi).max(a.lo + f64::EPSILON));
    let px = |x: f64| LEFT + W * (x - s.lo) / (s.hi - s.lo).max(f64::MIN_POSITIVE);
    let py = |y: f64| TOP + H * (1.0 - (y.clamp(a_lo, a_hi) - a_lo) / (a_hi - a_lo));
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="12">"#,
        LEFT + W + 20.0,
        TOP + H + 50.0
    );
    let _ = writeln!(o, r#"<rect x="{LEFT}" y="{TOP}" width="{W}" height="{H}" fill="white" stroke="black"/>"#);
    for (k, cell) in t.cells.iter().enumerate() {
        let kk = u32::try_from(k).unwrap_or(0);
        let (x0, x1) = safespec_runtime::query::cell_bounds(s.lo, s.hi, *n, kk);
        for [lo, hi] in cell {
            let _ = writeln!(
                o,
                r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="#8fd694"/>"##,
                px(x0),
                py(*hi),
                (px(x1) - px(x0)).max(0.5),
                (py(*lo) - py(*hi)).max(0.5)
            );
        }
    }
    for (x, y, bad) in truth {
        if *bad && *y <= a_hi {
            let _ = writeln!(o, r##"<circle cx="{:.2}" cy="{:.2}" r="1.3" fill="#d62728" fill-opacity="0.5"/>"##, px(*x), py(*y));
        }
    }
    let pts: Vec<String> = policy.iter().map(|(x, y)| format!("{:.2},{:.2}", px(*x), py(*y))).collect();
    if !pts.is_empty() {
        let _ = writeln!(o, r##"<polyline points="{}" fill="none" stroke="#c2185b" stroke-width="2"/>"##, pts.join(" "));
    }
    let _ = writeln!(o, r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#, LEFT + W / 2.0, TOP + H + 36.0, xml(&s.name));
    let _ = writeln!(
        o,
        r#"<text x="14" y="{}" transform="rotate(-90 14 {})" text-anchor="middle">{}</text>"#,
        TOP + H / 2.0,
        TOP + H / 2.0,
        xml(&a.name)
    );
    for (v, x) in [(s.lo, px(s.lo)), (s.hi, px(s.hi))] {
        let _ = writeln!(o, r#"<text x="{x:.1}" y="{}" text-anchor="middle">{v}</text>"#, TOP + H + 16.0);
    }
    for (v, y) in [(a_lo, py(a_lo)), (a_hi, py(a_hi))] {
        let _ = writeln!(o, r#"<text x="{}" y="{:.1}" text-anchor="end">{v:.3}</text>"#, LEFT - 4.0, y + 4.0);
    }
    let _ = writeln!(
        o,
        r##"<text x="{LEFT}" y="20">{}: proven safe actions (green, verdict {}), truly unsafe (red), policy (magenta)</text>"##,
        xml(&art.spec.name),
        xml(&t.verdict)
    );
    o.push_str("</svg>\n");
    Some(o)
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}
