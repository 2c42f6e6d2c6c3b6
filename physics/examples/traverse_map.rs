//! Which fixed flipper configuration survives which obstacle of the `traverse` course, and how
//! long an episode takes: `cargo run --release -p safespec-physics --example traverse_map`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, missing_docs)]

use safespec_physics::traverse::{play, Course, TraverseParams, CONFIGS};
use std::time::Instant;

fn main() {
    let scales: Vec<f64> = std::env::args().nth(1).map_or(vec![0.7, 1.0, 1.3], |s| s.split(',').map(|v| v.parse().unwrap()).collect());
    let t0 = Instant::now();
    let mut episodes = 0;
    for &scale in &scales {
        for only in 0..=5 {
            let p = TraverseParams { course: Course { only, scale, ..Course::default() }, ..TraverseParams::default() };
            let mut row = format!("scale {scale:.2} course {only}:");
            for (c, cfg) in CONFIGS.iter().enumerate() {
                let (m, _) = play(&p, c, |_, _| Ok(c)).unwrap();
                episodes += 1;
                let v = m.verdict.map_or("ok".to_string(), |v| v.reason());
                row += &format!("  {}={} ({:.1}s)", cfg.name, v, m.time);
            }
            println!("{row}");
        }
    }
    println!("{episodes} episodes in {:.2} s", t0.elapsed().as_secs_f64());
}
