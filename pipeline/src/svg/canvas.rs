//! The SVG primitives every picture is written with: a canvas (the `<svg>` element, one child
//! per line), elements with their attributes in the order given, rectangles, text, point lists,
//! fixed-precision numbers and XML escaping. Written directly rather than with a plotting
//! crate: the pictures need a few dozen primitives and byte-stable output.

use std::fmt::{self, Display, Write};

/// An attribute: its name and its value as printed.
pub type Attr<'a> = (&'a str, &'a dyn Display);

/// A number printed with a fixed number of decimals (`Fixed(1.25, 1)` prints `1.2`).
#[derive(Debug, Clone, Copy)]
pub struct Fixed(pub f64, pub usize);

impl Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.*}", self.1, self.0)
    }
}

/// ` a="v" b="w"` for the attributes in order.
fn attributes(attrs: &[Attr<'_>]) -> String {
    let mut s = String::new();
    for (name, value) in attrs {
        let _ = write!(s, " {name}=\"{value}\"");
    }
    s
}

/// An empty element: `<name a="v" …/>`.
pub fn element(name: &str, attrs: &[Attr<'_>]) -> String {
    format!("<{name}{}/>", attributes(attrs))
}

/// An element with content (already SVG: escape text with [`escape`]): `<name …>content</name>`.
pub fn container(name: &str, attrs: &[Attr<'_>], content: &str) -> String {
    format!("<{name}{}>{content}</{name}>", attributes(attrs))
}

/// A rectangle at (`x`, `y`) of size `w` × `h`, with further attributes after those four.
pub fn rect(x: &dyn Display, y: &dyn Display, w: &dyn Display, h: &dyn Display, more: &[Attr<'_>]) -> String {
    let mut attrs: Vec<Attr<'_>> = vec![("x", x), ("y", y), ("width", w), ("height", h)];
    attrs.extend_from_slice(more);
    element("rect", &attrs)
}

/// Text at (`x`, `y`), with further attributes after those two; `content` is already SVG.
pub fn text(x: &dyn Display, y: &dyn Display, more: &[Attr<'_>], content: &str) -> String {
    let mut attrs: Vec<Attr<'_>> = vec![("x", x), ("y", y)];
    attrs.extend_from_slice(more);
    container("text", &attrs, content)
}

/// A `points` list: `x,y x,y …` with `decimals` decimals.
pub fn points(pts: impl IntoIterator<Item = (f64, f64)>, decimals: usize) -> String {
    pts.into_iter().map(|(x, y)| format!("{},{}", Fixed(x, decimals), Fixed(y, decimals))).collect::<Vec<_>>().join(" ")
}

/// `s` with `&`, `<` and `>` escaped for XML text.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// An SVG document being written, one child element (or a few) per line.
#[derive(Debug, Clone)]
pub struct Canvas {
    out: String,
}

impl Canvas {
    /// Open `<svg xmlns="http://www.w3.org/2000/svg" …>` with the attributes in order.
    pub fn new(attrs: &[Attr<'_>]) -> Canvas {
        Canvas { out: format!("<svg xmlns=\"http://www.w3.org/2000/svg\"{}>\n", attributes(attrs)) }
    }

    /// Append one line.
    pub fn line(&mut self, content: &str) {
        self.out.push_str(content);
        self.out.push('\n');
    }

    /// Close the document and return its text.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_print_attributes_in_order() {
        assert_eq!(
            rect(&1.0, &Fixed(2.345, 2), &3, &"4", &[("fill", &"red")]),
            r#"<rect x="1" y="2.35" width="3" height="4" fill="red"/>"#
        );
        assert_eq!(text(&5, &6, &[], &escape("a<b&c")), r#"<text x="5" y="6">a&lt;b&amp;c</text>"#);
        assert_eq!(points([(1.0, 2.0), (3.26, 4.0)], 1), "1.0,2.0 3.3,4.0");
        let mut c = Canvas::new(&[("width", &10)]);
        c.line("<g/>");
        assert_eq!(c.finish(), "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\">\n<g/>\n</svg>\n");
    }
}
