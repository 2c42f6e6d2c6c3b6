//! The picture `run --out DIR` keeps for a one-state, one-action spec: the artifact's proven
//! safe actions per state cell (green; one-step or invariant, as the table proves), the true
//! system's unsafe points (red dots, from the simulator at the parameters' `true` values) and
//! the policy's action over the state (magenta).

use super::canvas::{element, escape, points, rect, text, Canvas, Fixed};
use safespec_runtime::artifact::{Artifact, Safety};

const W: f64 = 560.0;
const H: f64 = 340.0;
const LEFT: f64 = 64.0;
const TOP: f64 = 36.0;

/// One state cell's bounds and its proven action intervals.
type Column<'a> = (f64, f64, &'a [[f64; 2]]);

/// The SVG, or `None` when the artifact is not a one-state action table. `truth` holds
/// `(state, action, unsafe)` samples; `policy` the policy's `(state, action)` curve.
pub fn table_svg(art: &Artifact, truth: &[(f64, f64, bool)], policy: &[(f64, f64)]) -> Option<String> {
    let ([s], [a]) = (art.variables.states.as_slice(), art.variables.actions.as_slice()) else {
        return None;
    };
    // Per interval cell of the state axis: its bounds and its proven actions.
    let (cells, what, verdict): (Vec<Column<'_>>, &str, &str) = match &art.safety {
        Safety::Table(t) => {
            let [n] = t.cells_per_axis.as_slice() else { return None };
            let cells = t
                .cells
                .iter()
                .enumerate()
                .map(|(k, cell)| {
                    let (x0, x1) = safespec_runtime::query::cell_bounds(s.lo, s.hi, *n, u32::try_from(k).unwrap_or(0));
                    (x0, x1, cell.as_slice())
                })
                .collect();
            (cells, "proven safe for one step", t.verdict.as_str())
        }
        Safety::Invariant(t) => {
            let [n] = t.cells_per_axis.as_slice() else { return None };
            let n = usize::try_from(*n).ok()?;
            // Elements 1..=n are the interval cells; the two faces are points, too thin to draw.
            let cells = (1..=n)
                .filter_map(|e| {
                    let (x0, x1) = safespec_runtime::grid::element_bounds(s.lo, s.hi, n, e);
                    t.elements.get(e).map(|c| (x0, x1, c.as_slice()))
                })
                .collect();
            (cells, "proven safe forever (invariant set)", "all")
        }
        _ => return None,
    };
    // Zoom the action axis onto where the answers change: up to twice the largest action that
    // is safe anywhere (proven or true), at most the declared range.
    let top_safe = cells.iter().flat_map(|c| c.2).map(|iv| iv[1]).chain(truth.iter().filter(|p| !p.2).map(|p| p.1)).fold(a.lo, f64::max);
    let (a_lo, a_hi) = (a.lo, (a.lo + 2.0 * (top_safe - a.lo)).min(a.hi).max(a.lo + f64::EPSILON));
    let px = |x: f64| LEFT + W * (x - s.lo) / (s.hi - s.lo).max(f64::MIN_POSITIVE);
    let py = |y: f64| TOP + H * (1.0 - (y.clamp(a_lo, a_hi) - a_lo) / (a_hi - a_lo));
    let mut c =
        Canvas::new(&[("width", &(LEFT + W + 20.0)), ("height", &(TOP + H + 50.0)), ("font-family", &"sans-serif"), ("font-size", &"12")]);
    c.line(&rect(&LEFT, &TOP, &W, &H, &[("fill", &"white"), ("stroke", &"black")]));
    for (x0, x1, cell) in &cells {
        for [lo, hi] in *cell {
            c.line(&rect(
                &Fixed(px(*x0), 2),
                &Fixed(py(*hi), 2),
                &Fixed((px(*x1) - px(*x0)).max(0.5), 2),
                &Fixed((py(*lo) - py(*hi)).max(0.5), 2),
                &[("fill", &"#8fd694")],
            ));
        }
    }
    for (x, y, bad) in truth {
        if *bad && *y <= a_hi {
            c.line(&element(
                "circle",
                &[("cx", &Fixed(px(*x), 2)), ("cy", &Fixed(py(*y), 2)), ("r", &"1.3"), ("fill", &"#d62728"), ("fill-opacity", &"0.5")],
            ));
        }
    }
    if !policy.is_empty() {
        let pts = points(policy.iter().map(|(x, y)| (px(*x), py(*y))), 2);
        c.line(&element("polyline", &[("points", &pts), ("fill", &"none"), ("stroke", &"#c2185b"), ("stroke-width", &"2")]));
    }
    c.line(&text(&(LEFT + W / 2.0), &(TOP + H + 36.0), &[("text-anchor", &"middle")], &escape(&s.name)));
    let rotate = format!("rotate(-90 14 {})", TOP + H / 2.0);
    c.line(&text(&14, &(TOP + H / 2.0), &[("transform", &rotate), ("text-anchor", &"middle")], &escape(&a.name)));
    for (v, x) in [(s.lo, px(s.lo)), (s.hi, px(s.hi))] {
        c.line(&text(&Fixed(x, 1), &(TOP + H + 16.0), &[("text-anchor", &"middle")], &v.to_string()));
    }
    for (v, y) in [(a_lo, py(a_lo)), (a_hi, py(a_hi))] {
        c.line(&text(&(LEFT - 4.0), &Fixed(y + 4.0, 1), &[("text-anchor", &"end")], &format!("{v:.3}")));
    }
    c.line(&text(
        &LEFT,
        &20,
        &[],
        &format!("{}: actions {what} (green, verdict {}), truly unsafe (red), policy (magenta)", escape(&art.spec.name), escape(verdict)),
    ));
    Some(c.finish())
}
