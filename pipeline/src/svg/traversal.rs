//! The seed's Figure 13 for `train --svg`: pitch (solid) and roll (dashed) in degrees over time
//! for the learned policy (blue) and the fixed rule (red) along one held-out traversal, with
//! one bar of flipper configurations each below.

use super::canvas::{container, element, escape, points, rect, text, Canvas, Fixed};
use safespec_physics::traverse::CONFIGS;

/// Colours of the configurations I, V, L, U-soft, U-hard.
const COLOURS: [&str; 5] = ["#4e79a7", "#f28e2b", "#59a14f", "#b07aa1", "#e15759"];

/// The picture of two traces; each point is (time s, pitch rad, roll rad, configuration).
pub fn render(learned: &[[f64; 4]], rule: &[[f64; 4]]) -> String {
    let (w, h, left, top, plot_h) = (720.0, 380.0, 60.0, 20.0, 220.0);
    let plot_w = w - left - 20.0;
    let t_max = learned.iter().chain(rule).map(|p| p[0]).fold(1.0_f64, f64::max);
    let deg_max = learned.iter().chain(rule).map(|p| p[1].to_degrees().abs().max(p[2].to_degrees().abs())).fold(10.0_f64, f64::max).ceil();
    let x = |t: f64| left + plot_w * t / t_max;
    let y = |d: f64| top + plot_h * (0.5 - d / (2.0 * deg_max));
    let mut c = Canvas::new(&[("width", &w), ("height", &h), ("font-family", &"sans-serif"), ("font-size", &"11")]);
    c.line(&rect(&left, &top, &plot_w, &plot_h, &[("fill", &"none"), ("stroke", &"#999")]));
    c.line(&element(
        "line",
        &[("x1", &left), ("y1", &Fixed(y(0.0), 1)), ("x2", &Fixed(left + plot_w, 1)), ("y2", &Fixed(y(0.0), 1)), ("stroke", &"#ccc")],
    ));
    c.line(&format!(
        "{}{}{}",
        text(&5, &Fixed(y(deg_max) + 10.0, 1), &[], &format!("{deg_max}°")),
        text(&5, &Fixed(y(-deg_max), 1), &[], &format!("-{deg_max}°")),
        text(&5, &Fixed(y(0.0) + 4.0, 1), &[], "0°")
    ));
    for (trace, colour, name) in [(learned, "#1f4e9c", "learned (shielded)"), (rule, "#c0392b", "fixed rule")] {
        for (k, dashed) in [(1usize, false), (2, true)] {
            let pts = points(trace.iter().map(|p| (x(p[0]), y(p.get(k).copied().unwrap_or(0.0).to_degrees()))), 1);
            let title = container("title", &[], &format!("{name} {}", if k == 1 { "pitch" } else { "roll" }));
            let mut attrs: Vec<(&str, &dyn std::fmt::Display)> = vec![("fill", &"none"), ("stroke", &colour), ("stroke-width", &"1.5")];
            if dashed {
                attrs.push(("stroke-dasharray", &"4 3"));
            }
            attrs.push(("points", &pts));
            c.line(&container("polyline", &attrs, &title));
        }
    }
    for (row, (trace, name)) in [(learned, "learned"), (rule, "rule")].into_iter().enumerate() {
        let y0 = top + plot_h + 15.0 + 22.0 * row as f64;
        c.line(&text(&5, &Fixed(y0 + 12.0, 1), &[], name));
        for pair in trace.windows(2) {
            let (Some(a), Some(b)) = (pair.first(), pair.get(1)) else { continue };
            let colour = COLOURS.get(b[3] as usize).copied().unwrap_or("#000");
            c.line(&rect(&Fixed(x(a[0]), 1), &Fixed(y0, 1), &Fixed((x(b[0]) - x(a[0])).max(0.5), 1), &16, &[("fill", &colour)]));
        }
    }
    let ly = top + plot_h + 70.0;
    for (i, cfg) in CONFIGS.iter().enumerate() {
        let lx = left + 90.0 * i as f64;
        c.line(&format!(
            "{}{}",
            rect(&Fixed(lx, 1), &Fixed(ly, 1), &12, &12, &[("fill", &COLOURS.get(i).copied().unwrap_or("#000"))]),
            text(&Fixed(lx + 16.0, 1), &Fixed(ly + 10.0, 1), &[], cfg.name)
        ));
    }
    c.line(&text(
        &left,
        &Fixed(ly + 32.0, 1),
        &[],
        &escape(&format!("time [s] (0 – {t_max:.1}); pitch solid, roll dashed (0: side-view scene); blue learned, red rule")),
    ));
    c.finish()
}
