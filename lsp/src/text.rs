//! Byte offsets (the language's spans) against LSP positions (line, UTF-16 column).

use lsp_types::{Position, Range};
use safespec_lang::ast::Span;

/// The start offset of every line of a text, for converting positions both ways.
#[derive(Debug, Clone)]
pub struct LineIndex {
    starts: Vec<usize>,
    len: usize,
}

impl LineIndex {
    /// Index `text`.
    pub fn new(text: &str) -> LineIndex {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { starts, len: text.len() }
    }

    /// The position of byte `offset` in `text` (the text this index was built from).
    pub fn position(&self, text: &str, offset: usize) -> Position {
        let offset = offset.min(self.len);
        let line = self.starts.partition_point(|&s| s <= offset).saturating_sub(1);
        let start = self.starts.get(line).copied().unwrap_or(0);
        let col: usize = text.get(start..offset).map_or(0, |s| s.chars().map(char::len_utf16).sum());
        Position::new(u32::try_from(line).unwrap_or(u32::MAX), u32::try_from(col).unwrap_or(u32::MAX))
    }

    /// The range of a span.
    pub fn range(&self, text: &str, span: Span) -> Range {
        Range::new(self.position(text, span.start), self.position(text, span.end))
    }

    /// The byte offset of a position, clamped to its line (and the text).
    pub fn offset(&self, text: &str, pos: Position) -> usize {
        let Some(&start) = self.starts.get(pos.line as usize) else { return self.len };
        let end = self.starts.get(pos.line as usize + 1).map_or(self.len, |&e| e.saturating_sub(1));
        let line = text.get(start..end).unwrap_or("");
        let mut units = 0usize;
        for (i, c) in line.char_indices() {
            if units >= pos.character as usize {
                return start + i;
            }
            units += c.len_utf16();
        }
        end
    }

    /// The position just past the end of the text.
    pub fn end(&self, text: &str) -> Position {
        self.position(text, self.len)
    }
}

/// Whether `c` may be part of a name.
pub fn is_word(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The word (name or keyword) around byte `offset`, with its span.
pub fn word_at(text: &str, offset: usize) -> Option<(&str, Span)> {
    let offset = offset.min(text.len());
    let before = text.get(..offset)?;
    let after = text.get(offset..)?;
    let start = before.rfind(|c: char| !is_word(c)).map_or(0, |i| i + 1);
    let end = offset + after.find(|c: char| !is_word(c)).unwrap_or(after.len());
    let word = text.get(start..end)?;
    (!word.is_empty()).then_some((word, Span::new(start, end)))
}

/// Apply one `didChange` content change: a whole-text replacement, or a ranged edit.
pub fn apply_change(text: &mut String, range: Option<Range>, new: &str) {
    match range {
        None => *text = new.to_string(),
        Some(r) => {
            let index = LineIndex::new(text);
            let start = index.offset(text, r.start);
            let end = index.offset(text, r.end).max(start);
            if text.is_char_boundary(start) && text.is_char_boundary(end) {
                text.replace_range(start..end, new);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_round_trip_with_wide_characters() {
        let text = "spec s\n// héllo 𝄞 x\nstate x: bool\n";
        let index = LineIndex::new(text);
        for offset in (0..=text.len()).filter(|&o| text.is_char_boundary(o)) {
            let pos = index.position(text, offset);
            assert_eq!(index.offset(text, pos), offset, "{offset} {pos:?}");
        }
        let x = text.find("x\n").unwrap();
        // `𝄞` is two UTF-16 units, `é` one.
        assert_eq!(index.position(text, x), Position::new(1, 12));
    }

    #[test]
    fn ranged_changes_apply() {
        let mut t = String::from("spec s\nstate x: bool\n");
        apply_change(&mut t, Some(Range::new(Position::new(1, 6), Position::new(1, 7))), "yy");
        assert_eq!(t, "spec s\nstate yy: bool\n");
        apply_change(&mut t, None, "spec t\n");
        assert_eq!(t, "spec t\n");
    }

    #[test]
    fn words() {
        assert_eq!(word_at("a + egg_x'", 6).map(|w| w.0), Some("egg_x"));
        assert_eq!(word_at("a + egg_x'", 10).map(|w| w.0), None);
    }
}
