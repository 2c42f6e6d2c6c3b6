//! What a traversal depends on: the five flipper configurations, the feature and stuck
//! constants, the course's obstacle heights, the robot's uncertain parameters, the episode
//! settings and a lookahead's stricter limits, with the range check every episode starts with.

use crate::step_descent::{FLIPPER_MASS, TRACK_HALF_BASE};
use safespec_compiler::sim::SimError;

/// One flipper configuration: targets of the front and rear flippers and the torque limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlipperConfig {
    /// Stable name (`I`, `V`, `L`, `U_soft`, `U_hard`).
    pub name: &'static str,
    /// Front flipper angle below the horizontal, rad (tip down positive).
    pub front: f64,
    /// Rear flipper angle below the horizontal (pointing backwards), rad.
    pub rear: f64,
    /// Flipper motor torque limit, N m (low = compliant).
    pub torque: f64,
}

/// The seed's five configurations (Figure 3), indexed 0–4 in this order.
pub const CONFIGS: [FlipperConfig; 5] = [
    FlipperConfig { name: "I", front: 0.0, rear: 0.0, torque: 150.0 },
    FlipperConfig { name: "V", front: -1.0, rear: -1.0, torque: 150.0 },
    FlipperConfig { name: "L", front: -0.5, rear: 0.2, torque: 150.0 },
    FlipperConfig { name: "U_soft", front: 0.6, rear: 0.6, torque: 10.0 },
    FlipperConfig { name: "U_hard", front: 0.6, rear: 0.6, torque: 150.0 },
];

/// Number of configurations.
pub const N_CONFIGS: usize = CONFIGS.len();
/// Elevation bins of the features: 0.1 m wide, from 0.3 m behind to 0.9 m ahead of the body
/// centre (the seed's DEM uses 10 cm tiles; the unfolded flippers reach 0.6 m ahead).
pub const BINS: usize = 12;
/// Bin width, m.
pub const BIN_WIDTH: f64 = 0.1;
/// Where the first bin starts, relative to the body centre, m.
pub const BIN_START: f64 = -0.3;
/// Stuck: less progress than this (m) over [`STUCK_WINDOW`].
pub const STUCK_PROGRESS: f64 = 0.05;
/// Stuck window, s.
pub const STUCK_WINDOW: f64 = 3.0;
/// Constraint-solver iterations per step: step descent's 2 let obstacles push the flipper
/// motors back (a raised flipper folded against a wall); 8 hold them.
pub const SOLVER_ITERATIONS: usize = 8;
/// Where the body centre starts, m.
pub const START_X: f64 = 0.5;
/// Flipper motor stiffness (N m/rad) and damping (N m s/rad): stiffer than step descent's,
/// since here the flippers must hold against obstacles (real flipper drives barely back-drive).
pub(super) const MOTOR_K: f64 = 1.0e5;
pub(super) const MOTOR_C: f64 = 2.0e3;

/// Obstacle heights of a course (before scaling), m, and which obstacles it has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Course {
    /// Height of the step up.
    pub step_up: f64,
    /// Height of the step down (may exceed the step up: the course goes below the start level).
    pub step_down: f64,
    /// Pallet height (a EUR pallet is 0.14 m).
    pub pallet: f64,
    /// Log diameter.
    pub log: f64,
    /// Ramp height (the ramp rises over 1 m and ends in a drop of the same height).
    pub ramp: f64,
    /// Multiplies every height (held-out courses use other scales).
    pub scale: f64,
    /// 0: the whole course; 1–5: only the step up, the step down, the pallet, the logs or the
    /// ramp (the other obstacles flattened).
    pub only: u32,
}

impl Default for Course {
    fn default() -> Self {
        Course { step_up: 0.2, step_down: 0.3, pallet: 0.14, log: 0.16, ramp: 0.25, scale: 1.0, only: 0 }
    }
}

/// Everything an episode depends on besides the configuration choices.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraverseParams {
    /// The terrain.
    pub course: Course,
    /// Robot physics (one ensemble instance, or the true values).
    pub robot: RobotParams,
    /// Operator (belt) speed, m/s.
    pub speed: f64,
    /// Control period, s.
    pub period: f64,
    /// Physics time step, s.
    pub dt: f64,
    /// |pitch| beyond which the robot counts as flipped, rad.
    pub flip_limit: f64,
    /// Time limit as a multiple of the nominal traversal time (course length / speed).
    pub time_factor: f64,
}

/// The uncertain robot parameters (what an ensemble instance sets).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Total mass, kg.
    pub mass: f64,
    /// Centre-of-mass offset along the body, m (forward positive).
    pub com_offset: f64,
    /// Track–terrain friction coefficient.
    pub friction: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams { mass: 20.0, com_offset: 0.0, friction: 0.8 }
    }
}

impl Default for TraverseParams {
    fn default() -> Self {
        TraverseParams {
            course: Course::default(),
            robot: RobotParams::default(),
            speed: 0.4,
            period: 0.5,
            dt: 1.0 / 40.0,
            flip_limit: 1.2,
            time_factor: 2.5,
        }
    }
}

/// How much stricter than the true limits a lookahead judges (a cautious simulator).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strictness {
    /// Required fragile-part clearance, m.
    pub clearance: f64,
    /// Fraction of the flip limit allowed.
    pub pitch_fraction: f64,
    /// Minimum progress in every lookahead period as a fraction of the nominal (speed × time).
    pub min_progress: f64,
}

impl Default for Strictness {
    fn default() -> Self {
        Strictness { clearance: 0.005, pitch_fraction: 0.8, min_progress: 0.2 }
    }
}

/// Reject out-of-range arguments before a world is built.
pub(super) fn check(p: &TraverseParams) -> Result<(), SimError> {
    let c = &p.course;
    let checks: [(&str, f64, bool); 14] = [
        ("step_up", c.step_up, (0.0..=1.0).contains(&c.step_up)),
        ("step_down", c.step_down, (0.0..=1.0).contains(&c.step_down)),
        ("pallet", c.pallet, (0.0..=1.0).contains(&c.pallet)),
        ("log", c.log, (0.0..=0.6).contains(&c.log)),
        ("ramp", c.ramp, (0.0..=1.0).contains(&c.ramp)),
        ("obstacle_scale", c.scale, (0.0..=3.0).contains(&c.scale)),
        ("mass", p.robot.mass, p.robot.mass > 2.0 * FLIPPER_MASS && p.robot.mass < 200.0),
        ("com_offset", p.robot.com_offset, p.robot.com_offset.abs() < TRACK_HALF_BASE),
        ("friction", p.robot.friction, (0.0..=5.0).contains(&p.robot.friction)),
        ("speed", p.speed, p.speed > 0.0 && p.speed <= 2.0),
        ("period", p.period, p.period >= p.dt && p.period <= 5.0),
        ("dt", p.dt, p.dt > 0.0 && p.dt <= 0.05),
        ("flip_limit", p.flip_limit, p.flip_limit > 0.0 && p.flip_limit < std::f64::consts::PI),
        ("time_factor", p.time_factor, p.time_factor >= 1.0 && p.time_factor <= 20.0),
    ];
    for (name, v, ok) in checks {
        if !v.is_finite() || !ok {
            return Err(SimError::Physics(format!("traverse argument `{name}` = {v} is out of range")));
        }
    }
    if c.log * c.scale > 0.6 {
        return Err(SimError::Physics("traverse: logs wider than their 0.8 m spacing allows".into()));
    }
    Ok(())
}
