//! Breaking long lines: the printer writes each logical line with *break marks* where a space
//! may become a line break, and [`wrap`] lays it out within [`MAX_WIDTH`] columns.
//!
//! A mark stands for the one space before an operator (after a comma), tagged with a [`Brk`]
//! class. The line is kept whole when it fits; otherwise it is broken at its loosest marks —
//! the shallowest bracket depth first, then the lowest class (command branches `+`, the
//! command arrow, the update `&`, argument commas, `then`/`else`, then binary operators by
//! precedence, `=>` before `|` before `&` before comparisons before `+ -` before `* /`).
//! Pieces are filled greedily onto lines (command branches: one per line); continuation lines
//! are indented one level deeper than the line they continue, and a piece still too long is
//! broken the same way at its own loosest marks. Spec text treats every line break as a space,
//! so a wrapped line parses to the same tree as the flat one; the layout depends only on the
//! flat text, so formatting stays idempotent.

/// The column limit `fmt` wraps long lines at (indentation included).
pub const MAX_WIDTH: usize = 100;

/// The mark character: never produced by the printer otherwise (string literals and comments,
/// which could hold it, are skipped by [`wrap`] and written raw).
const MARK: char = '\u{1}';

/// Where a line may break, loosest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Brk {
    /// Before the `+` between the branches of a command (one branch per line).
    Branch,
    /// Before a command's `->`.
    Arrow,
    /// Before the `&` between the updates of a branch.
    Update,
    /// After a comma between arguments or list entries.
    Comma,
    /// Before `then` and `else`.
    IfElse,
    /// Before a binary operator of this precedence (see `BinOp::precedence`).
    Op(u8),
}

impl Brk {
    fn code(self) -> char {
        let n = match self {
            Brk::Branch => 0,
            Brk::Arrow => 1,
            Brk::Update => 2,
            Brk::Comma => 3,
            Brk::IfElse => 4,
            Brk::Op(p) => 5u8.saturating_add(p.min(100)),
        };
        char::from(b'A'.saturating_add(n))
    }

    fn from_code(c: char) -> Brk {
        match (c as u32).saturating_sub(u32::from(b'A')) {
            0 => Brk::Branch,
            1 => Brk::Arrow,
            2 => Brk::Update,
            3 => Brk::Comma,
            4 => Brk::IfElse,
            n => Brk::Op(u8::try_from(n.saturating_sub(5)).unwrap_or(u8::MAX)),
        }
    }
}

/// The mark for a break of class `b` (it stands for one space).
pub(super) fn mark(b: Brk) -> String {
    format!("{MARK}{}", b.code())
}

/// `text` with every mark turned back into a space.
pub(super) fn flat(text: &str) -> String {
    join(&segments(text))
}

/// A run of text between marks, with the mark before it (`None` for the first).
#[derive(Debug)]
struct Seg {
    key: Option<(usize, Brk)>,
    text: String,
}

/// Split a marked line at its marks, noting each mark's bracket depth. String literals are
/// copied whole (a mark is never inside one).
fn segments(text: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    let mut cur = Seg { key: None, text: String::new() };
    let mut depth = 0usize;
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        match c {
            MARK => {
                let b = Brk::from_code(chars.next().unwrap_or('A'));
                out.push(std::mem::replace(&mut cur, Seg { key: Some((depth, b)), text: String::new() }));
            }
            '"' => {
                cur.text.push(c);
                for s in chars.by_ref() {
                    cur.text.push(s);
                    if s == '"' {
                        break;
                    }
                }
            }
            '(' | '[' | '{' => {
                depth += 1;
                cur.text.push(c);
            }
            ')' | ']' | '}' => {
                depth = depth.saturating_sub(1);
                cur.text.push(c);
            }
            _ => cur.text.push(c),
        }
    }
    out.push(cur);
    out
}

fn join(segs: &[Seg]) -> String {
    let mut s = String::new();
    for (i, seg) in segs.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        s.push_str(&seg.text);
    }
    s
}

fn fits(indent: usize, text: &str) -> bool {
    2 * indent + text.chars().count() <= MAX_WIDTH
}

/// Lay out a marked line starting at `indent` (in levels of two spaces): the physical lines
/// with their indentation.
pub(super) fn wrap(text: &str, indent: usize) -> Vec<(usize, String)> {
    let segs = segments(text);
    let mut out = Vec::new();
    emit(&segs, indent, &mut out);
    out
}

fn emit(segs: &[Seg], indent: usize, out: &mut Vec<(usize, String)>) {
    let text = join(segs);
    let loosest = segs.iter().skip(1).filter_map(|s| s.key).min();
    let Some(k) = loosest.filter(|_| !fits(indent, &text)) else {
        out.push((indent, text));
        return;
    };
    // Groups: the runs between the marks of the loosest key (inside a group every mark is
    // tighter, so breaking a group recurses on strictly tighter marks).
    let mut starts: Vec<usize> = vec![0];
    starts.extend(segs.iter().enumerate().skip(1).filter(|(_, s)| s.key == Some(k)).map(|(i, _)| i));
    let n = starts.len();
    let range = |g0: usize, g1: usize| -> &[Seg] {
        let a = starts.get(g0).copied().unwrap_or(segs.len());
        let b = starts.get(g1).copied().unwrap_or(segs.len());
        segs.get(a..b).unwrap_or(&[])
    };
    let one_per_line = k.1 == Brk::Branch;
    // Greedy fill: the first line starts at `indent`, the others one level deeper.
    let (mut from, mut line_indent) = (0usize, indent);
    for g in 1..n {
        if one_per_line || !fits(line_indent, &join(range(from, g + 1))) {
            emit(range(from, g), line_indent, out);
            from = g;
            line_indent = indent + 1;
        }
    }
    emit(range(from, n), line_indent, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn marked(parts: &[&str], b: Brk) -> String {
        parts.join(&mark(b))
    }

    #[test]
    fn short_lines_stay_whole() {
        let t = marked(&["a", "+ b", "+ c"], Brk::Op(6));
        assert_eq!(wrap(&t, 1), vec![(1, "a + b + c".to_string())]);
        assert_eq!(flat(&t), "a + b + c");
    }

    #[test]
    fn long_sums_fill_lines_and_indent_continuations() {
        let term = "x_long_name_number_one * 2";
        let parts: Vec<String> = (0..8).map(|i| if i == 0 { term.to_string() } else { format!("+ {term}") }).collect();
        let refs: Vec<&str> = parts.iter().map(String::as_str).collect();
        let lines = wrap(&marked(&refs, Brk::Op(6)), 0);
        assert!(lines.len() > 1);
        assert_eq!(lines.first().map(|l| l.0), Some(0));
        assert!(lines.iter().skip(1).all(|l| l.0 == 1 && l.1.starts_with("+ ")));
        assert!(lines.iter().all(|(i, l)| fits(*i, l)));
        let joined: Vec<&str> = lines.iter().map(|l| l.1.as_str()).collect();
        assert_eq!(joined.join(" "), flat(&marked(&refs, Brk::Op(6))));
    }

    #[test]
    fn shallow_marks_break_before_deep_ones() {
        let inner = marked(&["(aaaaaaaaaaaaaaaaaaaaaaaaaaaaaa", "+ bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb)"], Brk::Op(6));
        let t = format!("{inner}{}* cccccccccccccccccccccccccccccccccccc", mark(Brk::Op(7)));
        let lines = wrap(&t, 0);
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines.get(1).is_some_and(|l| l.1.starts_with("* c")));
    }

    #[test]
    fn strings_are_never_split() {
        let t = format!("unit \"a{}b\"", ' ');
        assert_eq!(segments(&t).len(), 1);
    }
}
