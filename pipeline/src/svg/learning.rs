//! The seed's Figure 9 view of a learning run, as a self-contained SVG: one panel per model
//! `S_i` (stacked top to bottom) over the 2-D feature box (state on x, action on y) showing the
//! region the classifier calls safe (pink), its boundary (blue), the true-parameter boundary
//! from the held-out labels (dashed black), `X_real` (brown dots), `X_sim_safe` (green plus
//! signs), `X_sim_unsafe` (red crosses), support vectors (circled), the operator's
//! trajectories (thin grey lines) and the driven policy's trajectory (magenta).
//!
//! Written directly rather than with a plotting crate: the picture needs a contour (marching
//! squares) that the plotting crates do not offer anyway, and the rest is a few dozen
//! primitives (`super::canvas`) — not worth a dependency tree.

use super::canvas::{container, element, points, rect, text, Canvas, Fixed};
use crate::error::{Error, Result};
use safespec_learn::algorithm::LoopReport;
use safespec_runtime::svm::Svm;
use std::fmt::Write;

const W: f64 = 560.0;
const H: f64 = 340.0;
const LEFT: f64 = 60.0;
const TOP: f64 = 34.0;
const PANEL: f64 = H + TOP + 40.0;
const CELLS: usize = 120;

struct Frame {
    lo: [f64; 2],
    hi: [f64; 2],
    y0: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        LEFT + W * (x - self.lo[0]) / (self.hi[0] - self.lo[0]).max(f64::MIN_POSITIVE)
    }
    fn py(&self, y: f64) -> f64 {
        self.y0 + TOP + H * (1.0 - (y - self.lo[1]) / (self.hi[1] - self.lo[1]).max(f64::MIN_POSITIVE))
    }
}

fn pair(v: &[f64]) -> Option<(f64, f64)> {
    match v {
        [a, b] => Some((*a, *b)),
        _ => None,
    }
}

/// Segments of the zero contour of `v` sampled on an `(nx + 1) × (ny + 1)` vertex grid
/// (`v[j * (nx + 1) + i]`), in grid coordinates.
fn contour(v: &[f64], nx: usize, ny: usize) -> Vec<[(f64, f64); 2]> {
    let at = |i: usize, j: usize| v.get(j * (nx + 1) + i).copied().unwrap_or(0.0);
    let cross = |a: f64, b: f64| if (a - b).abs() > 0.0 { a / (a - b) } else { 0.5 };
    let mut out = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (v00, v10, v11, v01) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            let (fi, fj) = (i as f64, j as f64);
            let mut pts = Vec::new();
            if (v00 > 0.0) != (v10 > 0.0) {
                pts.push((fi + cross(v00, v10), fj));
            }
            if (v10 > 0.0) != (v11 > 0.0) {
                pts.push((fi + 1.0, fj + cross(v10, v11)));
            }
            if (v01 > 0.0) != (v11 > 0.0) {
                pts.push((fi + cross(v01, v11), fj + 1.0));
            }
            if (v00 > 0.0) != (v01 > 0.0) {
                pts.push((fi, fj + cross(v00, v01)));
            }
            match pts.as_slice() {
                [a, b] => out.push([*a, *b]),
                [a, b, c, d] => {
                    out.push([*a, *b]);
                    out.push([*c, *d]);
                }
                _ => {}
            }
        }
    }
    out
}

fn path_of(segments: &[[(f64, f64); 2]], map: impl Fn((f64, f64)) -> (f64, f64)) -> String {
    let mut d = String::new();
    for [a, b] in segments {
        let (a, b) = (map(*a), map(*b));
        let _ = write!(d, "M{} {}L{} {}", Fixed(a.0, 1), Fixed(a.1, 1), Fixed(b.0, 1), Fixed(b.1, 1));
    }
    d
}

fn panel(c: &mut Canvas, f: &Frame, title: &str, model: &Svm, report: &LoopReport, k: usize) {
    let Some(snap) = report.snapshots.get(k) else { return };
    let (lo, hi) = (f.lo, f.hi);
    c.line(&text(&LEFT, &Fixed(f.y0 + 20.0, 1), &[("font-size", &"14")], title));
    c.line(&rect(&LEFT, &Fixed(f.y0 + TOP, 1), &W, &H, &[("fill", &"#ffffff"), ("stroke", &"#000")]));
    // Safe region: per row, runs of safe cells.
    let n = CELLS;
    let cell = |i: usize, m: usize, l: f64, h: f64| l + (h - l) * (i as f64 + 0.5) / m as f64;
    let (cw, ch) = (W / n as f64, H / n as f64);
    let mut rects = String::new();
    for j in 0..n {
        let y = cell(j, n, lo[1], hi[1]);
        let mut i = 0;
        while i < n {
            if model.is_safe(&[cell(i, n, lo[0], hi[0]), y]) {
                let start = i;
                while i < n && model.is_safe(&[cell(i, n, lo[0], hi[0]), y]) {
                    i += 1;
                }
                rects.push_str(&rect(
                    &Fixed(LEFT + start as f64 * cw, 2),
                    &Fixed(f.y0 + TOP + H - (j + 1) as f64 * ch, 2),
                    &Fixed((i - start) as f64 * cw + 0.3, 2),
                    &Fixed(ch + 0.3, 2),
                    &[],
                ));
            } else {
                i += 1;
            }
        }
    }
    c.line(&container("g", &[("fill", &"#f7c6dc"), ("stroke", &"none")], &rects));
    // Classifier boundary on the vertex grid.
    let vx: Vec<f64> = (0..=n)
        .flat_map(|j| (0..=n).map(move |i| (i, j)))
        .map(|(i, j)| {
            let x = lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64;
            let y = lo[1] + (hi[1] - lo[1]) * j as f64 / n as f64;
            model.decision(&[x, y]) - model.threshold()
        })
        .collect();
    let map = |(gi, gj): (f64, f64)| (LEFT + W * gi / n as f64, f.y0 + TOP + H - H * gj / n as f64);
    let d = path_of(&contour(&vx, n, n), map);
    c.line(&element("path", &[("d", &d), ("stroke", &"#1f3fbf"), ("stroke-width", &"2"), ("fill", &"none")]));
    // True boundary from the held-out labels (a g × g grid with feature 0 fastest).
    let g = (report.heldout.len() as f64).sqrt().round() as usize;
    if g >= 2 && g * g == report.heldout.len() {
        let tv: Vec<f64> = report.heldout.unsafe_.iter().map(|u| if *u { 1.0 } else { -1.0 }).collect();
        let m = g - 1;
        let tmap = |(gi, gj): (f64, f64)| (LEFT + W * gi / m as f64, f.y0 + TOP + H - H * gj / m as f64);
        let d = path_of(&contour(&tv, m, m), tmap);
        c.line(&element(
            "path",
            &[("d", &d), ("stroke", &"#000"), ("stroke-width", &"1.2"), ("stroke-dasharray", &"5 4"), ("fill", &"none")],
        ));
    }
    // Operator trajectories and the driven policy.
    for line in &snap.operator {
        let mut pts: Vec<(f64, f64)> = line.iter().filter_map(|p| pair(p)).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let d = points(pts.iter().map(|(x, y)| (f.px(*x), f.py(*y))), 1);
        c.line(&element("polyline", &[("points", &d), ("stroke", &"#888"), ("stroke-width", &"1"), ("fill", &"none")]));
    }
    if !snap.trajectory.is_empty() {
        let d = points(snap.trajectory.iter().filter_map(|p| pair(p)).map(|(x, y)| (f.px(x), f.py(y))), 1);
        c.line(&element("polyline", &[("points", &d), ("stroke", &"#d000d0"), ("stroke-width", &"2.5"), ("fill", &"none")]));
    }
    // Data points; support vectors (y · f(x) < 1 for the squared-hinge SVM) circled.
    let mut marks = String::new();
    for (idx, (p, u)) in snap.data.x.iter().zip(&snap.data.unsafe_).enumerate() {
        let Some((x, y)) = pair(p) else { continue };
        let (cx, cy) = (Fixed(f.px(x), 1), Fixed(f.py(y), 1));
        if idx < snap.n_real {
            marks.push_str(&element("circle", &[("cx", &cx), ("cy", &cy), ("r", &"2.6"), ("fill", &"#8b4513")]));
        } else if *u {
            let d = format!("M{} {}l6 6m0 -6l-6 6", Fixed(cx.0 - 3.0, 1), Fixed(cy.0 - 3.0, 1));
            marks.push_str(&element("path", &[("d", &d), ("stroke", &"#d02020"), ("stroke-width", &"1.2")]));
        } else {
            let d = format!("M{} {cy}h7m-3.5 -3.5v7", Fixed(cx.0 - 3.5, 1));
            marks.push_str(&element("path", &[("d", &d), ("stroke", &"#208020"), ("stroke-width", &"1.2")]));
        }
        let yv = if *u { 1.0 } else { -1.0 };
        if yv * model.decision(p) < 1.0 {
            marks.push_str(&element(
                "circle",
                &[("cx", &cx), ("cy", &cy), ("r", &"5"), ("fill", &"none"), ("stroke", &"#333"), ("stroke-width", &"0.8")],
            ));
        }
    }
    c.line(&container("g", &[], &marks));
    // Axes.
    let (fx, fy) = (report.features.first().cloned().unwrap_or_default(), report.features.get(1).cloned().unwrap_or_default());
    let base = f.y0 + TOP + H;
    for t in 0..=4 {
        let a = t as f64 / 4.0;
        let (vx_, vy_) = (lo[0] + a * (hi[0] - lo[0]), lo[1] + a * (hi[1] - lo[1]));
        let small = [("font-size", &"11" as &dyn std::fmt::Display)];
        c.line(&text(&Fixed(LEFT + a * W, 1), &Fixed(base + 14.0, 1), &[small[0], ("text-anchor", &"middle")], &format!("{vx_:.3}")));
        c.line(&text(&Fixed(LEFT - 4.0, 1), &Fixed(base - a * H + 4.0, 1), &[small[0], ("text-anchor", &"end")], &format!("{vy_:.3}")));
    }
    c.line(&text(&Fixed(LEFT + W / 2.0, 1), &Fixed(base + 30.0, 1), &[("font-size", &"12"), ("text-anchor", &"middle")], &fx));
    let mid = f.y0 + TOP + H / 2.0;
    let rotate = format!("rotate(-90 16 {})", Fixed(mid, 1));
    c.line(&text(&16, &Fixed(mid, 1), &[("font-size", &"12"), ("text-anchor", &"middle"), ("transform", &rotate)], &fy));
}

/// The picture of a run. Needs exactly two features (one state and one action variable).
pub fn render(report: &LoopReport) -> Result<String> {
    let (Some((l0, l1)), Some((h0, h1))) = (pair(&report.lo), pair(&report.hi)) else {
        return Err(Error::input(format!(
            "--svg draws a 2-D feature space (one state, one action); this spec has {} features",
            report.features.len()
        )));
    };
    let n = report.snapshots.len();
    let total_h = PANEL * n as f64 + 30.0;
    let width = Fixed(LEFT + W + 20.0, 0);
    let view_box = format!("0 0 {width} {}", Fixed(total_h, 0));
    let mut c = Canvas::new(&[("width", &width), ("height", &Fixed(total_h, 0)), ("viewBox", &view_box), ("font-family", &"sans-serif")]);
    for (k, (snap, it)) in report.snapshots.iter().zip(&report.iterations).enumerate() {
        let e = &it.heldout;
        let prec = e.precision.map_or_else(|| "-".into(), |p| format!("{p:.3}"));
        let title = format!(
            "S{k}: held-out accuracy {:.3}, precision {prec}, FN {}; {} real, {} training points, {} support vectors",
            e.accuracy, e.fn_, it.sizes.real, it.sizes.total, it.n_support
        );
        let f = Frame { lo: [l0, l1], hi: [h0, h1], y0: PANEL * k as f64 };
        panel(&mut c, &f, &title, &snap.model, report, k);
    }
    c.line(&text(
        &LEFT,
        &Fixed(total_h - 10.0, 1),
        &[("font-size", &"11")],
        "pink: S_i safe; blue: its boundary; dashed: true boundary; brown: X_real; green +: X_sim safe; red ×: X_sim unsafe; circled: support vectors; magenta: policy",
    ));
    Ok(c.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contour_of_a_plane_is_one_straight_cut() {
        // v = x − 1.5 on a 3 × 3 vertex grid: the zero line is x = 1.5 in every row of cells.
        let v: Vec<f64> = (0..3).flat_map(|_| (0..3).map(|i| i as f64 - 1.5)).collect();
        let s = contour(&v, 2, 2);
        assert_eq!(s.len(), 2);
        assert!(s.iter().all(|[a, b]| (a.0 - 1.5).abs() < 1e-12 && (b.0 - 1.5).abs() < 1e-12));
    }
}
