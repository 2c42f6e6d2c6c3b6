//! Real (operator-driven) trajectories for the learning loop: a CSV whose header names every
//! state and action variable of the spec (any order) and optionally a `trajectory` column that
//! groups rows into drives (for the picture). Every row is a visited (state, action) pair and
//! therefore safe by definition (seed Table 1, `X_real`).

use super::error::LearnError;
use safespec_compiler::table;

/// Visited (state, action) points in feature order (states, then actions).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RealData {
    /// One feature vector per row.
    pub points: Vec<Vec<f64>>,
    /// The trajectory label of each row (`""` without a `trajectory` column).
    pub trajectory: Vec<String>,
}

/// Parse `text` for the features `names` with the per-feature box `lo..=hi`. Blank lines and
/// `#` comments are skipped ([`safespec_compiler::table`]); errors carry 1-based line numbers.
pub fn parse(text: &str, names: &[String], lo: &[f64], hi: &[f64]) -> Result<RealData, LearnError> {
    let table = table::read(text).map_err(|e| LearnError::Csv { line: e.line, message: e.message })?;
    let Some(table) = table else {
        return Err(LearnError::Csv { line: 1, message: format!("empty file: expected a header naming {}", names.join(", ")) });
    };
    let (header_line, cols) = (table.header.line, &table.header.cells);
    let mut traj_col = None;
    let mut slot = vec![None; cols.len()];
    for (c, name) in cols.iter().enumerate() {
        if name == "trajectory" && traj_col.is_none() {
            traj_col = Some(c);
            continue;
        }
        let Some(k) = names.iter().position(|n| n == name) else {
            return Err(LearnError::Csv {
                line: header_line,
                message: format!(
                    "unknown column `{name}` (expected the spec's variables {} and optionally `trajectory`)",
                    names.join(", ")
                ),
            });
        };
        if slot.contains(&Some(k)) {
            return Err(LearnError::Csv { line: header_line, message: format!("column `{name}` appears twice") });
        }
        if let Some(s) = slot.get_mut(c) {
            *s = Some(k);
        }
    }
    if let Some(missing) = names.iter().enumerate().find(|(k, _)| !slot.contains(&Some(*k))).map(|(_, n)| n) {
        return Err(LearnError::Csv { line: header_line, message: format!("missing column `{missing}`") });
    }
    let mut out = RealData::default();
    for row in &table.rows {
        let (line, cells) = (row.line, &row.cells);
        if cells.len() != cols.len() {
            return Err(LearnError::Csv { line, message: format!("{} columns, expected {}", cells.len(), cols.len()) });
        }
        let mut x = vec![0.0; names.len()];
        let mut trajectory = String::new();
        for (c, cell) in cells.iter().enumerate() {
            if Some(c) == traj_col {
                trajectory.clone_from(cell);
                continue;
            }
            let Some(Some(k)) = slot.get(c).copied() else { continue };
            let name = names.get(k).map(String::as_str).unwrap_or_default();
            let v: f64 =
                cell.parse().map_err(|_| LearnError::Csv { line, message: format!("`{cell}` is not a number (column `{name}`)") })?;
            let (l, h) = (lo.get(k).copied().unwrap_or(f64::NEG_INFINITY), hi.get(k).copied().unwrap_or(f64::INFINITY));
            if !v.is_finite() || v < l || v > h {
                return Err(LearnError::Csv { line, message: format!("{name} = {cell} is outside the spec's range [{l}, {h}]") });
            }
            if let Some(s) = x.get_mut(k) {
                *s = v;
            }
        }
        out.points.push(x);
        out.trajectory.push(trajectory);
    }
    if out.points.is_empty() {
        return Err(LearnError::Csv { line: header_line, message: "no data rows: the loop needs at least one visited state".into() });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_in_any_order_with_trajectories_and_located_errors() {
        let names = vec!["h".to_string(), "a".to_string()];
        let (lo, hi) = ([0.0, -1.0], [0.7, 1.5]);
        let d = parse("trajectory,a,h\n# c\nt1,1.1,0.0\nt1,1.1,0.05\n", &names, &lo, &hi).unwrap();
        assert_eq!(d.points, vec![vec![0.0, 1.1], vec![0.05, 1.1]]);
        assert_eq!(d.trajectory, vec!["t1", "t1"]);
        let e = parse("h,a\n0.1,1.0\n0.2,x\n", &names, &lo, &hi).unwrap_err();
        assert!(matches!(e, LearnError::Csv { line: 3, .. }), "{e}");
        let e = parse("h,a\n0.9,1.0\n", &names, &lo, &hi).unwrap_err();
        assert!(matches!(e, LearnError::Csv { line: 2, .. }), "{e}");
        assert!(parse("h\n0.1\n", &names, &lo, &hi).is_err());
        assert!(parse("h,a,z\n0.1,0,0\n", &names, &lo, &hi).is_err());
        assert!(parse("h,a\n", &names, &lo, &hi).is_err());
        assert!(parse("h,a\n0.1\n", &names, &lo, &hi).is_err());
    }
}
