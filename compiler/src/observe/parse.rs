//! Reading observation files: CSV (through [`crate::table`]) and JSON.
//! Every problem is reported with the file and the 1-based line it is on.

use super::{next_column, Observation};
use thiserror::Error;

/// A located problem in an observation file.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{file}:{line}: {message}")]
pub struct ObserveError {
    /// The file as named by the user.
    pub file: String,
    /// 1-based line (0 when the problem is the file as a whole).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// Column names an observation file must provide.
#[derive(Debug, Clone)]
struct Columns<'a> {
    states: &'a [String],
    actions: &'a [String],
}

impl Columns<'_> {
    /// `(kind, index)` of a column name: kind 0 = state, 1 = action, 2 = next state.
    fn lookup(&self, name: &str) -> Option<(usize, usize)> {
        if let Some(i) = self.states.iter().position(|s| s == name) {
            return Some((0, i));
        }
        if let Some(i) = self.actions.iter().position(|s| s == name) {
            return Some((1, i));
        }
        self.states.iter().position(|s| next_column(s) == name || format!("{s}'") == name).map(|i| (2, i))
    }

    fn expected(&self) -> String {
        let mut v: Vec<String> = self.states.to_vec();
        v.extend(self.actions.iter().cloned());
        v.extend(self.states.iter().map(|s| next_column(s)));
        v.join(",")
    }
}

/// Parse observations from `text` (CSV, or JSON when the file name ends in `.json` or the text
/// starts with `[` or `{`). `states` and `actions` are the model's variable names in order.
pub fn parse_observations(text: &str, file: &str, states: &[String], actions: &[String]) -> Result<Vec<Observation>, ObserveError> {
    let cols = Columns { states, actions };
    let trimmed = text.trim_start();
    if file.ends_with(".json") || trimmed.starts_with('[') || trimmed.starts_with('{') {
        parse_json(text, file, &cols)
    } else {
        parse_csv(text, file, &cols)
    }
}

fn at(file: &str, line: usize, message: impl Into<String>) -> ObserveError {
    ObserveError { file: file.to_string(), line, message: message.into() }
}

fn finite(v: f64, file: &str, line: usize, col: &str) -> Result<f64, ObserveError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(at(file, line, format!("column `{col}`: `{v}` is not a finite number")))
    }
}

/// Store value `v` of column `(kind, i)` into `slots`.
fn put(slots: &mut [Vec<Option<f64>>; 3], kind: usize, i: usize, v: f64) {
    if let Some(s) = slots.get_mut(kind).and_then(|k| k.get_mut(i)) {
        *s = Some(v);
    }
}

fn finish(slots: [Vec<Option<f64>>; 3], cols: &Columns<'_>, file: &str, line: usize) -> Result<Observation, ObserveError> {
    let [s, a, n] = slots;
    let take = |v: Vec<Option<f64>>, names: Vec<String>| -> Result<Vec<f64>, ObserveError> {
        v.into_iter()
            .zip(names)
            .map(|(x, name)| x.ok_or_else(|| at(file, line, format!("missing value for `{name}` (expected columns: {})", cols.expected()))))
            .collect()
    };
    Ok(Observation {
        state: take(s, cols.states.to_vec())?,
        action: take(a, cols.actions.to_vec())?,
        next: take(n, cols.states.iter().map(|x| next_column(x)).collect())?,
        line,
    })
}

fn empty_slots(cols: &Columns<'_>) -> [Vec<Option<f64>>; 3] {
    [vec![None; cols.states.len()], vec![None; cols.actions.len()], vec![None; cols.states.len()]]
}

fn parse_csv(text: &str, file: &str, cols: &Columns<'_>) -> Result<Vec<Observation>, ObserveError> {
    let table = crate::table::read(text).map_err(|e| at(file, e.line, e.message))?;
    let Some(table) = table else {
        return Err(at(file, 1, format!("empty observation file: expected a header line `{}`", cols.expected())));
    };
    let (line, names) = (table.header.line, &table.header.cells);
    let mut map = Vec::new();
    for f in names {
        let Some(c) = cols.lookup(f) else {
            return Err(at(file, line, format!("unknown column `{f}` (expected columns: {})", cols.expected())));
        };
        if map.contains(&c) {
            return Err(at(file, line, format!("column `{f}` appears twice")));
        }
        map.push(c);
    }
    for kind in 0..3 {
        let n = if kind == 1 { cols.actions.len() } else { cols.states.len() };
        for i in 0..n {
            if !map.contains(&(kind, i)) {
                let name = match kind {
                    0 => cols.states.get(i).cloned().unwrap_or_default(),
                    1 => cols.actions.get(i).cloned().unwrap_or_default(),
                    _ => next_column(cols.states.get(i).map_or("", String::as_str)),
                };
                return Err(at(file, line, format!("missing column `{name}` (expected columns: {})", cols.expected())));
            }
        }
    }
    let mut out = Vec::with_capacity(table.rows.len());
    for row in &table.rows {
        let (line, fields) = (row.line, &row.cells);
        if fields.len() != map.len() {
            return Err(at(file, line, format!("expected {} fields, found {}", map.len(), fields.len())));
        }
        let mut slots = empty_slots(cols);
        for ((f, &(kind, i)), name) in fields.iter().zip(&map).zip(names) {
            let v: f64 = f.parse().map_err(|_| at(file, line, format!("column `{name}`: `{f}` is not a number")))?;
            put(&mut slots, kind, i, finite(v, file, line, name)?);
        }
        out.push(finish(slots, cols, file, line)?);
    }
    Ok(out)
}

/// Lines of the objects that are direct elements of arrays, in order of appearance.
fn element_lines(text: &str) -> Vec<usize> {
    let mut stack: Vec<char> = Vec::new();
    let (mut in_str, mut esc, mut line) = (false, false, 1usize);
    let mut out = Vec::new();
    for c in text.chars() {
        if c == '\n' {
            line += 1;
        }
        if in_str {
            match (esc, c) {
                (true, _) => esc = false,
                (false, '\\') => esc = true,
                (false, '"') => in_str = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_str = true,
            '{' | '[' => {
                if c == '{' && stack.last() == Some(&'[') {
                    out.push(line);
                }
                stack.push(c);
            }
            '}' | ']' => {
                stack.pop();
            }
            _ => {}
        }
    }
    out
}

fn parse_json(text: &str, file: &str, cols: &Columns<'_>) -> Result<Vec<Observation>, ObserveError> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| at(file, e.line(), format!("invalid JSON: {e}")))?;
    let arr = match &v {
        serde_json::Value::Array(a) => a,
        serde_json::Value::Object(o) => match o.get("observations") {
            Some(serde_json::Value::Array(a)) => a,
            _ => return Err(at(file, 1, "expected an array of observations or an object {\"observations\": [...]}")),
        },
        _ => return Err(at(file, 1, "expected an array of observations")),
    };
    let lines = element_lines(text);
    let mut out = Vec::new();
    for (k, el) in arr.iter().enumerate() {
        let line = lines.get(k).copied().unwrap_or(1);
        let serde_json::Value::Object(obj) = el else {
            return Err(at(file, line, format!("observation {} is not an object", k + 1)));
        };
        let mut slots = empty_slots(cols);
        for (key, val) in obj {
            let Some((kind, i)) = cols.lookup(key) else {
                return Err(at(file, line, format!("unknown key `{key}` (expected keys: {})", cols.expected())));
            };
            let Some(x) = val.as_f64() else {
                return Err(at(file, line, format!("`{key}`: `{val}` is not a number")));
            };
            put(&mut slots, kind, i, finite(x, file, line, key)?);
        }
        out.push(finish(slots, cols, file, line)?);
    }
    Ok(out)
}
