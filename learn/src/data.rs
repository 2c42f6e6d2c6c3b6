//! Labelled points (features + safe/unsafe), their validation, and the CSV form
//! (`feature columns..., label` with `label` ∈ {`safe`, `unsafe`}).

use super::error::LearnError;
use safespec_compiler::table;
use std::collections::HashMap;

/// Labelled points; `unsafe_[i]` is the label of `x[i]` (positive = unsafe).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Labelled {
    /// Feature names, in column order.
    pub features: Vec<String>,
    /// One row of features per point.
    pub x: Vec<Vec<f64>>,
    /// `true` = unsafe.
    pub unsafe_: Vec<bool>,
    /// 1-based source line of each point when read from CSV (empty otherwise), for located errors.
    pub lines: Vec<usize>,
}

impl Labelled {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Source line of point `i` (CSV input), if known.
    pub fn line_of(&self, i: usize) -> Option<usize> {
        self.lines.get(i).copied()
    }

    /// Number of unsafe points.
    pub fn n_unsafe(&self) -> usize {
        self.unsafe_.iter().filter(|u| **u).count()
    }

    /// Check shapes and values: finite features, consistent dimension, labels present.
    /// (Training additionally requires both classes and no conflicting duplicates, see
    /// [`Labelled::validate_for_training`].)
    pub fn validate(&self) -> Result<(), LearnError> {
        let d = self.features.len();
        if self.x.len() != self.unsafe_.len() {
            return Err(LearnError::Model(format!("{} points but {} labels", self.x.len(), self.unsafe_.len())));
        }
        for (row, x) in self.x.iter().enumerate() {
            if x.len() != d {
                return Err(LearnError::Dimension { row, expected: d, got: x.len() });
            }
            if let Some((k, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                let feature = self.features.get(k).cloned().unwrap_or_default();
                return Err(LearnError::NonFinite { row, feature, value: *v });
            }
        }
        Ok(())
    }

    /// [`Labelled::validate`], plus: not empty, at least one feature, both classes, and no
    /// feature vector labelled both ways.
    pub fn validate_for_training(&self) -> Result<(), LearnError> {
        if self.is_empty() {
            return Err(LearnError::Empty);
        }
        if self.features.is_empty() {
            return Err(LearnError::Setting("no feature columns".into()));
        }
        self.validate()?;
        let n_unsafe = self.n_unsafe();
        if n_unsafe == 0 {
            return Err(LearnError::OneClass { label: "safe", n: self.len() });
        }
        if n_unsafe == self.len() {
            return Err(LearnError::OneClass { label: "unsafe", n: self.len() });
        }
        let mut seen: HashMap<Vec<u64>, (usize, bool)> = HashMap::with_capacity(self.len());
        for (i, (x, u)) in self.x.iter().zip(&self.unsafe_).enumerate() {
            // +0.0 and −0.0 are the same point.
            let key: Vec<u64> = x.iter().map(|v| if *v == 0.0 { 0 } else { v.to_bits() }).collect();
            match seen.get(&key) {
                Some((first, label)) if label != u => return Err(LearnError::Conflict { first: *first, second: i }),
                Some(_) => {}
                None => {
                    seen.insert(key, (i, *u));
                }
            }
        }
        Ok(())
    }

    /// Parse CSV text: a header line of feature names followed by `label`, then one point per
    /// line. Blank lines and lines starting with `#` are skipped ([`safespec_compiler::table`]).
    /// Errors carry 1-based lines.
    pub fn from_csv(text: &str) -> Result<Labelled, LearnError> {
        let table = table::read(text).map_err(|e| LearnError::Csv { line: e.line, message: e.message })?;
        let Some(table) = table else {
            return Err(LearnError::Csv { line: 1, message: "empty file: expected a header `feature,...,label`".into() });
        };
        let header_line = table.header.line;
        let mut names = table.header.cells;
        if names.last().map(String::as_str) != Some("label") {
            return Err(LearnError::Csv { line: header_line, message: "the last header column must be `label`".into() });
        }
        names.pop();
        if names.is_empty() {
            return Err(LearnError::Csv { line: header_line, message: "no feature columns before `label`".into() });
        }
        if let Some(bad) = names.iter().find(|n| n.is_empty()) {
            return Err(LearnError::Csv { line: header_line, message: format!("empty column name `{bad}`") });
        }
        let mut out = Labelled { features: names, x: Vec::new(), unsafe_: Vec::new(), lines: Vec::new() };
        let d = out.features.len();
        for row in &table.rows {
            let (line, cells) = (row.line, &row.cells);
            if cells.len() != d + 1 {
                return Err(LearnError::Csv { line, message: format!("{} columns, expected {}", cells.len(), d + 1) });
            }
            let mut x = Vec::with_capacity(d);
            for (cell, name) in cells.iter().zip(&out.features) {
                let v: f64 =
                    cell.parse().map_err(|_| LearnError::Csv { line, message: format!("`{cell}` is not a number (column `{name}`)") })?;
                if !v.is_finite() {
                    return Err(LearnError::Csv { line, message: format!("`{cell}` is not finite (column `{name}`)") });
                }
                x.push(v);
            }
            let label = match cells.last().map(String::as_str) {
                Some("unsafe") => true,
                Some("safe") => false,
                other => {
                    let got = other.unwrap_or_default();
                    return Err(LearnError::Csv { line, message: format!("label `{got}` must be `safe` or `unsafe`") });
                }
            };
            out.x.push(x);
            out.unsafe_.push(label);
            out.lines.push(line);
        }
        Ok(out)
    }

    /// CSV text in the form [`Labelled::from_csv`] reads (shortest round-trip float format).
    pub fn to_csv(&self) -> String {
        let mut s = self.features.join(",");
        s.push_str(",label\n");
        for (x, u) in self.x.iter().zip(&self.unsafe_) {
            for v in x {
                s.push_str(&format!("{v},"));
            }
            s.push_str(if *u { "unsafe\n" } else { "safe\n" });
        }
        s
    }
}
