//! `safespec map SPEC`: the ground-truth safety map of a physics-scene spec over a
//! (state, action) grid, with the ensemble or with the true parameter values.

use super::cautious::{self, Failure};
use super::format::Format;
use super::io;
use safespec::exit;
use safespec::render::ErrorFormat;
use safespec_pipeline::limits as L;
use safespec_pipeline::map::{Shard, ShardId};
use std::path::PathBuf;

/// Arguments of `map`.
#[derive(Debug, clap::Args)]
#[command(after_long_help = "Simulate every (state, action) cell of a grid and report which are safe.\n\n\
By default each cell runs every parameter instance of the spec's ensemble and combines them with \
its verdict rule (`verdict all` or `fraction >= s`); with --true it runs the parameters' `true` \
values only (the \"real\" system). An unsafe cell's reason is the most frequent one among its \
unsafe instances (fragile_contact:PART, flipped, off_target). The spec needs one real state \
variable, one continuous action and a `simulate` scene.\n\nLarge maps split into shards: `--shard I/N --out FILE` computes the I-th of N blocks of state rows; `--merge FILE…` (with the same spec, --grid and --true) puts shards 1/N … N/N back together and prints and writes exactly what the unsharded run does, byte for byte.")]
pub struct Args {
    /// The spec file (`-` for standard input).
    pub spec: String,
    /// Grid size as STATESxACTIONS, e.g. 100x100: each axis 1 to 2 000, at most 250 000 cells
    /// in all (every cell simulates the whole ensemble in the physics scene).
    #[arg(long, default_value = "100x100", value_parser = parse_grid)]
    pub grid: (usize, usize),
    /// Use the parameters' true values instead of the ensemble.
    #[arg(long = "true")]
    pub use_true: bool,
    /// Write the CSV (verdicts and margins) to this file.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Draw the map as SVG into this file.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// What to print on stdout.
    #[arg(long, value_parser = super::format::text_csv_json(), default_value = "text")]
    pub format: Format,
    /// Worker threads (default: all cores; 1 to 1 024). The map does not depend on it.
    #[arg(long, value_parser = super::args::count::<usize>(1, L::MAX_THREADS, "worker threads"))]
    pub threads: Option<usize>,
    /// Compute only shard I of N (1 <= I <= N): the I-th of N contiguous blocks of state rows.
    /// The shard document (JSON, every value bit for bit) goes to `--out`; put the shards back
    /// together with `--merge`. Shards can run anywhere (other processes, machines, Ray).
    #[arg(long, value_name = "I/N", value_parser = ShardId::parse, requires = "out", conflicts_with_all = ["svg", "merge"])]
    pub shard: Option<ShardId>,
    /// Instead of simulating, merge the shard documents of `--shard 1/N` … `N/N` (any order)
    /// of this spec, --grid and --true: the output is byte-identical to the unsharded run's.
    #[arg(long, value_name = "SHARD", num_args = 1..)]
    pub merge: Vec<String>,
    /// How to print spec diagnostics.
    #[arg(long, value_enum, default_value_t)]
    pub error_format: ErrorFormat,
}

fn parse_grid(s: &str) -> Result<(usize, usize), String> {
    let (a, b) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}` is not STATESxACTIONS (e.g. 100x100)"))?;
    let n = |t: &str| match t.trim().parse::<u64>() {
        Ok(v) if (1..=L::MAX_MAP_AXIS).contains(&v) => usize::try_from(v).map_err(|e| e.to_string()),
        _ => Err(format!("{}: `{t}` is not a grid size between 1 and {}", super::args::BAD_NUMBER, L::MAX_MAP_AXIS)),
    };
    let (a, b) = (n(a)?, n(b)?);
    if a.saturating_mul(b) > L::MAX_MAP_CELLS {
        return Err(format!(
            "safespec::E0530: {a}x{b} = {} cells exceed the limit of {} (every cell simulates the whole ensemble); use a coarser grid",
            a.saturating_mul(b),
            L::MAX_MAP_CELLS
        ));
    }
    Ok((a, b))
}

/// Compute the map; exit 0 when it was computed, 2 on invalid input.
pub fn run(args: &Args) -> u8 {
    Failure::exit_code(go(args))
}

fn go(args: &Args) -> Result<u8, Failure> {
    let outputs: Vec<(&str, &std::path::Path)> =
        [args.out.as_deref().map(|p| ("--out", p)), args.svg.as_deref().map(|p| ("--svg", p))].into_iter().flatten().collect();
    let mut inputs = vec![("the spec", args.spec.as_str())];
    inputs.extend(args.merge.iter().map(|p| ("--merge", p.as_str())));
    safespec_pipeline::io::refuse_overwrite(&outputs, &inputs)?;
    let spec = cautious::load_as(&args.spec, args.error_format)?;
    if let (Some(id), Some(path)) = (args.shard, &args.out) {
        let shard = safespec_pipeline::map::shard(&spec, args.grid, args.use_true, args.threads, id)?;
        safespec_pipeline::io::write_atomic(path, shard.to_json().as_bytes())?;
        let [start, end] = shard.rows;
        io::stdout(&format!(
            "map shard {}/{}: state rows {start}..{end} of {} ({} cells) written to {}\n",
            id.index,
            id.count,
            args.grid.0,
            (end - start) * args.grid.1,
            path.display()
        ));
        return Ok(exit::OK);
    }
    let m = if args.merge.is_empty() {
        safespec_pipeline::map::safety_map(&spec, args.grid, args.use_true, args.threads)?
    } else {
        let mut shards = Vec::with_capacity(args.merge.len());
        for path in &args.merge {
            let text = safespec_pipeline::io::read_text(path)?;
            shards.push((path.clone(), Shard::from_json(path, &text)?));
        }
        safespec_pipeline::map::merge(&spec, args.grid, args.use_true, &shards)?
    };
    if let Some(path) = &args.out {
        safespec_pipeline::io::write_atomic(path, m.to_csv().as_bytes())?;
    }
    if let Some(path) = &args.svg {
        safespec_pipeline::io::write_atomic(path, safespec_pipeline::svg::safety_map::render(&m).as_bytes())?;
    }
    match args.format {
        Format::Text | Format::Junit => io::stdout(&m.summary()),
        Format::Csv => io::stdout(&m.to_csv()),
        Format::Json => io::stdout(&m.to_json()),
    }
    Ok(exit::OK)
}
