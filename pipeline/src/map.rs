//! `map`: the ground-truth safety map of a physics-scene spec over a (state, action) grid,
//! with the ensemble or with the parameters' true values (rendered by
//! `safespec_physics::map::Map` as text, CSV and JSON, and by [`crate::svg::safety_map`]).
//!
//! A map can be split into deterministic shards ([`shard`]: a contiguous block of state rows
//! each, `--shard I/N` on the CLI) computed anywhere (other processes, machines, Ray tasks)
//! and put back together by [`merge`], which checks that the shards belong to the same spec,
//! grid and mode and cover every row exactly once. Every cell is computed exactly as in the
//! unsharded run and the shard document carries every value bit for bit, so the merged map
//! renders byte-identically to [`safety_map`]'s.

use crate::error::{Error, Result};
use crate::spec::Spec;
use safespec_physics::batch::with_threads;
use safespec_physics::map::{self, Cell, Map, Mode};
use serde::{Deserialize, Serialize};

/// Simulate every cell of a `states × actions` grid; `use_true` runs the parameters' `true`
/// values instead of the ensemble; `threads` workers (default: all cores; the map does not
/// depend on it).
pub fn safety_map(spec: &Spec, grid: (usize, usize), use_true: bool, threads: Option<usize>) -> Result<Map> {
    compute(spec, grid, use_true, threads, 0..grid.0)
}

fn compute(spec: &Spec, grid: (usize, usize), use_true: bool, threads: Option<usize>, rows: std::ops::Range<usize>) -> Result<Map> {
    let mode = if use_true { Mode::True } else { Mode::Ensemble };
    let (ns, na) = grid;
    with_threads(threads, || map::compute_rows(&spec.model, ns, na, mode, rows))
        .map_err(|e| Error::input(e.to_string()))?
        .map_err(|e| Error::input(format!("{}: {e}", spec.file)))
}

/// The `format` field of a shard document.
pub const SHARD_FORMAT: &str = "safespec-map-shard";
/// The version of the shard document this crate writes and reads.
pub const SHARD_VERSION: u32 = 1;

/// Which shard of how many: `index` in `1..=count` (as `--shard I/N` writes it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardId {
    /// The shard, 1-based.
    pub index: usize,
    /// How many shards the grid is split into.
    pub count: usize,
}

impl ShardId {
    /// Parse `I/N` (1 ≤ I ≤ N ≤ 10 000); the error message starts with `safespec::E0590`.
    pub fn parse(s: &str) -> std::result::Result<ShardId, String> {
        let bad = || format!("safespec::E0590: `{s}` is not a shard I/N with 1 <= I <= N <= {MAX_SHARDS} (e.g. 2/4)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (i.trim().parse::<usize>().map_err(|_| bad())?, n.trim().parse::<usize>().map_err(|_| bad())?);
        if index == 0 || index > count || count > MAX_SHARDS {
            return Err(bad());
        }
        Ok(ShardId { index, count })
    }

    /// The state rows of this shard on a grid of `n_state` rows: the `index`-th of `count`
    /// contiguous blocks whose sizes differ by at most one (empty when `count > n_state`).
    pub fn rows(self, n_state: usize) -> std::ops::Range<usize> {
        let at = |k: usize| (k.saturating_mul(n_state)) / self.count.max(1);
        at(self.index.saturating_sub(1))..at(self.index)
    }
}

/// The most shards a map is split into.
pub const MAX_SHARDS: usize = 10_000;

/// One cell in a shard document: every float as its shortest round-trip decimal text (`inf`,
/// `NaN` included), so that reading it back gives the same bits.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ShardCell {
    safe: bool,
    reason: Option<String>,
    safe_fraction: String,
    clearance: String,
    max_pitch: String,
    position_error: String,
}

/// A computed shard of a map, as `map --shard I/N` writes it (JSON) and `map --merge` reads it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Shard {
    /// Always [`SHARD_FORMAT`].
    pub format: String,
    /// [`SHARD_VERSION`].
    pub version: u32,
    /// The spec's name.
    pub spec: String,
    /// The SHA-256 of the spec's canonical form (formatting does not change it).
    pub spec_sha256: String,
    /// The whole map's grid, `[states, actions]`.
    pub grid: [usize; 2],
    /// `ensemble` or `true`.
    pub mode: String,
    /// Which shard this is.
    pub shard: ShardId,
    /// The state rows it holds, `[start, end)` of the whole grid.
    pub rows: [usize; 2],
    /// The map's state variable.
    pub state: String,
    /// The map's action variable.
    pub action: String,
    /// How many parameter instances each cell ran.
    pub instances: usize,
    /// The map's title.
    pub title: String,
    /// The cells' scenario certificate, when the spec declares one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub certificate: Option<safespec_lang::model::Certificate>,
    state_values: Vec<String>,
    action_values: Vec<String>,
    cells: Vec<Vec<ShardCell>>,
}

fn f(v: f64) -> String {
    v.to_string()
}

fn mode_name(use_true: bool) -> &'static str {
    if use_true {
        "true"
    } else {
        "ensemble"
    }
}

fn spec_sha256(spec: &Spec) -> String {
    safespec_compiler::artifact::spec_ref(&spec.model, &spec.source).canonical_sha256
}

/// Compute shard `id` of the map of [`safety_map`] (the same arguments).
pub fn shard(spec: &Spec, grid: (usize, usize), use_true: bool, threads: Option<usize>, id: ShardId) -> Result<Shard> {
    let rows = id.rows(grid.0);
    let m = compute(spec, grid, use_true, threads, rows.clone())?;
    Ok(Shard {
        format: SHARD_FORMAT.into(),
        version: SHARD_VERSION,
        spec: spec.model.name.clone(),
        spec_sha256: spec_sha256(spec),
        grid: [grid.0, grid.1],
        mode: mode_name(use_true).into(),
        shard: id,
        rows: [rows.start, rows.end],
        state: m.state,
        action: m.action,
        instances: m.instances,
        title: m.title,
        certificate: m.certificate,
        state_values: m.state_values.iter().copied().map(f).collect(),
        action_values: m.action_values.iter().copied().map(f).collect(),
        cells: m
            .cells
            .iter()
            .map(|row| {
                row.iter()
                    .map(|c| ShardCell {
                        safe: c.safe,
                        reason: c.reason.clone(),
                        safe_fraction: f(c.safe_fraction),
                        clearance: f(c.clearance),
                        max_pitch: f(c.max_pitch),
                        position_error: f(c.position_error),
                    })
                    .collect()
            })
            .collect(),
    })
}

impl Shard {
    /// The shard document (pretty JSON, one trailing newline).
    pub fn to_json(&self) -> String {
        crate::io::to_json(self)
    }

    /// Read a shard document; `path` names it in errors (`safespec::E0591`).
    pub fn from_json(path: &str, text: &str) -> Result<Shard> {
        let bad = |message: String| Error::ShardFile { path: path.to_string(), message };
        let s: Shard = serde_json::from_str(text).map_err(|e| bad(format!("not a map shard document: {e}")))?;
        if s.format != SHARD_FORMAT || s.version != SHARD_VERSION {
            return Err(bad(format!("format `{}` version {}, expected `{SHARD_FORMAT}` version {SHARD_VERSION}", s.format, s.version)));
        }
        if s.shard.count > MAX_SHARDS {
            return Err(bad(format!("{} shards exceed the limit of {MAX_SHARDS}", s.shard.count)));
        }
        let [start, end] = s.rows;
        let want = s.shard.rows(s.grid[0]);
        if s.shard.index == 0 || s.shard.index > s.shard.count || start != want.start || end != want.end {
            return Err(bad(format!("shard {}/{} claims rows {start}..{end}", s.shard.index, s.shard.count)));
        }
        if s.state_values.len() != end - start
            || s.cells.len() != end - start
            || s.action_values.len() != s.grid[1]
            || s.cells.iter().any(|r| r.len() != s.grid[1])
        {
            return Err(bad(format!("the cells do not fill rows {start}..{end} of a {}x{} grid", s.grid[0], s.grid[1])));
        }
        Ok(s)
    }
}

fn parse(path: &str, v: &str) -> Result<f64> {
    v.parse::<f64>().map_err(|_| Error::ShardFile { path: path.to_string(), message: format!("`{v}` is not a number") })
}

/// Put shards `(path, shard)` back together into the map of [`safety_map`] with these
/// arguments. Every shard must be of this spec (its canonical hash), grid and mode, all of one
/// count N, and the indices 1..=N must each appear exactly once (`safespec::E0592`); the order
/// of `shards` does not matter.
pub fn merge(spec: &Spec, grid: (usize, usize), use_true: bool, shards: &[(String, Shard)]) -> Result<Map> {
    let sha = spec_sha256(spec);
    let mode = mode_name(use_true);
    let mismatch = |path: &str, message: String| Error::ShardMismatch { path: path.to_string(), message };
    let count = shards.first().map_or(0, |(_, s)| s.shard.count);
    let mut by_index: Vec<Option<&(String, Shard)>> = vec![None; count];
    for entry in shards {
        let (path, s) = entry;
        if s.spec_sha256 != sha {
            return Err(mismatch(path, format!("it is a shard of spec `{}` ({}), not of {} ({sha})", s.spec, s.spec_sha256, spec.file)));
        }
        if s.grid != [grid.0, grid.1] || s.mode != mode {
            return Err(mismatch(
                path,
                format!("it is a shard of the {}x{} {} map, not of the {}x{} {mode} map", s.grid[0], s.grid[1], s.mode, grid.0, grid.1),
            ));
        }
        if s.shard.count != count {
            return Err(mismatch(path, format!("it is shard {}/{} but the first shard is of {count}", s.shard.index, s.shard.count)));
        }
        match by_index.get_mut(s.shard.index.saturating_sub(1)) {
            Some(slot @ None) => *slot = Some(entry),
            Some(Some((first, _))) => {
                return Err(mismatch(path, format!("shard {}/{count} is given twice (also `{first}`)", s.shard.index)));
            }
            None => return Err(mismatch(path, format!("shard {}/{count} is out of range", s.shard.index))),
        }
    }
    let missing: Vec<String> =
        by_index.iter().enumerate().filter(|(_, s)| s.is_none()).map(|(i, _)| format!("{}/{count}", i + 1)).collect();
    if count == 0 || !missing.is_empty() {
        let path = shards.first().map_or("--merge", |(p, _)| p.as_str());
        return Err(mismatch(path, format!("shards missing: {}", if count == 0 { "all".to_string() } else { missing.join(", ") })));
    }
    let mut out: Option<Map> = None;
    for (path, s) in by_index.into_iter().flatten() {
        let m = out.get_or_insert_with(|| Map {
            state: s.state.clone(),
            action: s.action.clone(),
            state_values: Vec::with_capacity(grid.0),
            action_values: Vec::new(),
            cells: Vec::with_capacity(grid.0),
            instances: s.instances,
            title: s.title.clone(),
            certificate: s.certificate,
        });
        if m.action_values.is_empty() {
            m.action_values = s.action_values.iter().map(|v| parse(path, v)).collect::<Result<_>>()?;
        }
        for v in &s.state_values {
            m.state_values.push(parse(path, v)?);
        }
        for row in &s.cells {
            let mut cells = Vec::with_capacity(row.len());
            for c in row {
                cells.push(Cell {
                    safe: c.safe,
                    reason: c.reason.clone(),
                    safe_fraction: parse(path, &c.safe_fraction)?,
                    clearance: parse(path, &c.clearance)?,
                    max_pitch: parse(path, &c.max_pitch)?,
                    position_error: parse(path, &c.position_error)?,
                });
            }
            m.cells.push(cells);
        }
    }
    out.ok_or_else(|| Error::input("no shards to merge"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_rows_partition_the_grid() {
        for n_state in 0..30 {
            for count in 1..12 {
                let mut next = 0;
                for index in 1..=count {
                    let r = ShardId { index, count }.rows(n_state);
                    assert_eq!(r.start, next);
                    assert!(r.end >= r.start && r.end - r.start <= n_state / count + 1);
                    next = r.end;
                }
                assert_eq!(next, n_state);
            }
        }
    }

    #[test]
    fn shard_ids_parse_strictly() {
        assert_eq!(ShardId::parse("2/4"), Ok(ShardId { index: 2, count: 4 }));
        for bad in ["0/4", "5/4", "4", "a/b", "1/0", "1/10001", "-1/2", ""] {
            let e = ShardId::parse(bad).unwrap_err();
            assert!(e.starts_with("safespec::E0590"), "{bad}: {e}");
        }
    }

    #[test]
    fn floats_round_trip_through_text() {
        for v in [0.1, 1.0 / 3.0, f64::INFINITY, f64::NEG_INFINITY, -0.0, 5e-324, f64::MAX, 0.30000000000000004] {
            assert_eq!(f(v).parse::<f64>().unwrap().to_bits(), v.to_bits(), "{v}");
        }
        assert!(f(f64::NAN).parse::<f64>().unwrap().is_nan());
    }

    #[test]
    fn hostile_shard_documents_are_refused_before_allocating() {
        let doc = |count: usize, index: usize, rows: [usize; 2]| {
            format!(
                r#"{{"format":"{SHARD_FORMAT}","version":1,"spec":"s","spec_sha256":"x","grid":[2,1],"mode":"true","shard":{{"index":{index},"count":{count}}},"rows":[{},{}],"state":"h","action":"a","instances":1,"title":"t","state_values":[],"action_values":["0"],"cells":[]}}"#,
                rows[0], rows[1]
            )
        };
        for (count, index, rows) in [(usize::MAX, 1, [0, 0]), (MAX_SHARDS + 1, 1, [0, 0]), (2, 0, [0, 0]), (2, 3, [2, 2]), (4, 1, [0, 1])] {
            let e = Shard::from_json("s.json", &doc(count, index, rows)).unwrap_err();
            assert!(matches!(e, Error::ShardFile { .. }), "{count} {index}: {e}");
        }
        // Rows 0..0 of shard 1/4 on 2 rows is empty and well-formed.
        assert!(Shard::from_json("s.json", &doc(4, 1, [0, 0])).is_ok());
    }
}
