//! The one CSV reader (the `csv` crate) behind every table safespec reads: observations,
//! labelled data, operator drives. It yields trimmed cells with the 1-based line each record
//! starts on, so every caller can report located errors (line and column name).
//!
//! Conventions shared by all those files: the first record is the header of column names;
//! blank lines and lines whose first non-blank character is `#` are skipped; cells are
//! trimmed; fields may be quoted (`"a, b"`), and a record may have any number of cells (the
//! caller checks the count against the header, with its own message).

use thiserror::Error;

/// One record: where it starts and its cells, trimmed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    /// 1-based line the record starts on.
    pub line: usize,
    /// The cells, trimmed of surrounding whitespace.
    pub cells: Vec<String>,
}

impl Record {
    /// Cell `i`, if the record has one.
    pub fn cell(&self, i: usize) -> Option<&str> {
        self.cells.get(i).map(String::as_str)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the record has no cells.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

/// A table: the header record (column names) and the data records after it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Table {
    /// The first record: column names.
    pub header: Record,
    /// Every later record, in order.
    pub rows: Vec<Record>,
}

/// A located problem in a table.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("line {line}: {message}")]
pub struct TableError {
    /// 1-based line (the line where the reader stopped).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// Read `text` as a table. `Ok(None)` when it holds no record at all (empty, or only blank
/// and comment lines), so each caller can say which header it expected.
pub fn read(text: &str) -> Result<Option<Table>, TableError> {
    // Comment lines are blanked here, not by the crate's `comment` option: that one only knows
    // `#` in column 0 and drops the line from its line count.
    let uncommented: String = text
        .split_inclusive('\n')
        .map(|l| {
            if l.trim_start().starts_with('#') {
                if l.ends_with('\n') {
                    "\n"
                } else {
                    ""
                }
            } else {
                l
            }
        })
        .collect();
    let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(uncommented.as_bytes());
    // Lines from byte offsets: the crate's own line count skips empty lines, and a record's
    // position is where the reader resumed, before the empty lines it skipped.
    let bytes = uncommented.as_bytes();
    let line_starts: Vec<usize> = std::iter::once(0).chain(uncommented.match_indices('\n').map(|(i, _)| i + 1)).collect();
    let line_of = |p: Option<&csv::Position>| {
        let mut at = p.map_or(0, |p| usize::try_from(p.byte()).unwrap_or(usize::MAX));
        while bytes.get(at).is_some_and(|b| *b == b'\n' || *b == b'\r') {
            at += 1;
        }
        line_starts.partition_point(|s| *s <= at)
    };
    let mut records = Vec::new();
    let mut raw = csv::StringRecord::new();
    loop {
        match reader.read_record(&mut raw) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(TableError { line: line_of(e.position()), message: format!("malformed CSV: {e}") }),
        }
        let cells: Vec<String> = raw.iter().map(|c| c.trim().to_string()).collect();
        let blank = cells.len() == 1 && cells.first().is_some_and(String::is_empty);
        if !blank {
            records.push(Record { line: line_of(raw.position()), cells });
        }
    }
    let mut records = records.into_iter();
    Ok(records.next().map(|header| Table { header, rows: records.collect() }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hand-written splitter every reader used before: trimmed lines, `#` comments,
    /// split at every comma, trimmed cells. On files without quotes both must agree.
    fn reference(text: &str) -> Vec<Record> {
        text.lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
            .map(|(line, l)| Record { line, cells: l.split(',').map(|c| c.trim().to_string()).collect() })
            .collect()
    }

    fn all(text: &str) -> Vec<Record> {
        read(text).unwrap().map(|t| std::iter::once(t.header).chain(t.rows).collect()).unwrap_or_default()
    }

    #[test]
    fn agrees_with_the_line_splitter_on_unquoted_files() {
        for text in [
            "",
            "\n\n",
            "# only a comment\n",
            "a,b\n1,2\n",
            "# c\na, b ,c\n\n  \n 1,2,3\n# x,y\n4,5\n  # indented\n7,8,9,10\n",
            "a,b\r\n1,2\r\n\r\n3,4",
            "x,u,x_next\n1,0.5,1\n\n0.5, 2, -0.2\n",
            "h,a,\n,1,\n , \n",
            "a\n#\n##,1\n2",
            "\n\n a,b\n\n\n1,2\n\r\n\r\n3,4\n\n",
            "# c, \"q\n a,b\n  # \"x,\"y\n1,2\n",
        ] {
            assert_eq!(all(text), reference(text), "{text:?}");
        }
    }

    #[test]
    fn quoted_fields_keep_their_commas() {
        let t = read("name,v\n\"a, b\",1\n").unwrap().unwrap();
        assert_eq!(t.rows[0].cells, vec!["a, b", "1"]);
        assert_eq!(t.rows[0].line, 2);
    }

    #[test]
    fn empty_text_has_no_table() {
        assert_eq!(read("\n# c\n").unwrap(), None);
    }
}
