//! Shield verdicts along a fixed-rule traversal (debugging aid):
//! `cargo run --release -p safespec-physics --example traverse_shield -- SCALE CONFIG`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing, missing_docs)]

use safespec_physics::traverse::{Course, RobotParams, Strictness, Traverse, TraverseParams, N_CONFIGS};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scale: f64 = a.get(1).map_or(1.0, |s| s.parse().unwrap());
    let drive: usize = a.get(2).map_or(2, |s| s.parse().unwrap());
    let p = TraverseParams { course: Course { scale, ..Course::default() }, ..TraverseParams::default() };
    let mode = std::env::var("PLAN").unwrap_or_else(|_| "cb".into());
    let backup: usize = std::env::var("BACKUP").map_or(3, |s| s.parse().unwrap());
    let plan = |c: usize| match mode.as_str() {
        "c" => vec![c],
        "cc" => vec![c, c],
        _ => vec![c, backup],
    };
    let mut t = Traverse::new(&p, 0).unwrap();
    let mut none = 0;
    let robots =
        [RobotParams { mass: 18.0, com_offset: -0.03, friction: 0.6 }, RobotParams { mass: 22.0, com_offset: 0.03, friction: 1.0 }];
    for _ in 0..80 {
        let f = t.features().unwrap();
        let mut row =
            format!("t {:5.1} x {:5.2} pitch {:6.3} rise {:.2} drop {:.2} |", t.time(), t.x().unwrap(), f.pitch, f.rise(), f.drop());
        for c in 0..N_CONFIGS {
            let v: Vec<String> = robots
                .iter()
                .map(|r| t.lookahead(r, &plan(c), &Strictness::default()).unwrap().map_or("ok".into(), |u| u.reason()))
                .collect();
            row += &format!(" {c}:{}", v.join("/"));
        }
        if !row.contains("ok/ok") {
            none += 1;
        }
        println!("{row}");
        let r = t.period(drive).unwrap();
        if r.verdict.is_some() || r.finished {
            println!("{:?} finished {} no-safe decisions {none}", r.verdict, r.finished);
            break;
        }
    }
}
