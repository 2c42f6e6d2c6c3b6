//! The picture of a physics scene's safety map (`map --svg`): one coloured cell per (state,
//! action) grid point — green safe, else the colour of the unsafe reason — with axis labels
//! and a legend of the reasons.

use super::canvas::{escape, rect, text, Canvas};
use safespec_physics::map::Map;

/// The colour of a cell: safe, or by the reason it is unsafe.
fn colour(reason: Option<&str>, safe: bool) -> &'static str {
    if safe {
        return "#4caf50";
    }
    match reason {
        Some("flipped") => "#7b1fa2",
        Some("off_target") => "#1976d2",
        Some(r) if r.ends_with("camera") => "#e53935",
        Some(r) if r.ends_with("laser_scanner") => "#fb8c00",
        Some(r) if r.ends_with("antenna") => "#fdd835",
        _ => "#9e9e9e",
    }
}

/// The map as SVG.
pub fn render(m: &Map) -> String {
    let (cw, ch) = (6.0, 6.0);
    let (na, ns) = (m.action_values.len(), m.state_values.len());
    let (left, top, bottom, legend) = (60.0, 34.0, 50.0, 190.0);
    let (pw, ph) = (na as f64 * cw, ns as f64 * ch);
    let (w, h) = (left + pw + legend, top + ph + bottom);
    let view_box = format!("0 0 {w} {h}");
    let mut c = Canvas::new(&[("width", &w), ("height", &h), ("viewBox", &view_box), ("font-family", &"sans-serif"), ("font-size", &"11")]);
    c.line(r#"<rect width="100%" height="100%" fill="white"/>"#);
    c.line(&text(&left, &20, &[("font-size", &"13")], &escape(&m.title)));
    for (i, row) in m.cells.iter().enumerate() {
        for (j, cell) in row.iter().enumerate() {
            let x = left + j as f64 * cw;
            let y = top + ph - (i + 1) as f64 * ch;
            c.line(&rect(&x, &y, &cw, &ch, &[("fill", &colour(cell.reason.as_deref(), cell.safe))]));
        }
    }
    c.line(&rect(&left, &top, &pw, &ph, &[("fill", &"none"), ("stroke", &"black")]));
    let fmt = |v: Option<&f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
    let (ybot, xmid) = (top + ph, left + pw / 2.0);
    c.line(&text(&left, &(ybot + 14.0), &[], &fmt(m.action_values.first())));
    c.line(&text(&(left + pw), &(ybot + 14.0), &[("text-anchor", &"end")], &fmt(m.action_values.last())));
    c.line(&text(&xmid, &(ybot + 32.0), &[("text-anchor", &"middle")], &format!("{} (action)", escape(&m.action))));
    c.line(&text(&(left - 4.0), &ybot, &[("text-anchor", &"end")], &fmt(m.state_values.first())));
    c.line(&text(&(left - 4.0), &(top + 10.0), &[("text-anchor", &"end")], &fmt(m.state_values.last())));
    let rotate = format!("rotate(-90 14 {})", top + ph / 2.0);
    c.line(&text(&14, &(top + ph / 2.0), &[("text-anchor", &"middle"), ("transform", &rotate)], &format!("{} (state)", escape(&m.state))));
    let mut entries = vec![("safe".to_string(), colour(None, true))];
    for r in m.reasons().keys() {
        entries.push((r.clone(), colour(Some(r), false)));
    }
    for (k, (label, col)) in entries.iter().enumerate() {
        let y = top + k as f64 * 18.0;
        let x = left + pw + 12.0;
        c.line(&rect(&x, &y, &12, &12, &[("fill", col)]));
        c.line(&text(&(x + 18.0), &(y + 10.0), &[], &escape(label)));
    }
    c.finish()
}
