//! The `traverse` scene (seed 3.3.1 and 5.4, adaptive traversability): the step-descent robot
//! drives over a terrain course at a fixed operator speed while an agent picks one of five
//! flipper configurations every control period.
//!
//! # The course
//! A side-view height profile (x forward, y up) built from [`Course`]: flat run-up, a step up,
//! a step down, a EUR pallet (up, 1.2 m long, down), two logs (half-buried cylinders 0.8 m
//! apart) and a ramp up with a drop-off at its end, with flat gaps between them. Every height
//! is multiplied by [`Course::scale`], so held-out courses are the same layout with other
//! obstacle heights. The terrain is one Rapier polyline; the fragile-part clearance is computed
//! analytically against the same polyline (distance to its segments, negative below it).
//!
//! # The robot
//! [`crate::step_descent`]'s tracked robot (belted capsule, two flipper bodies on position
//! motors with a torque limit, fragile camera / laser scanner / antenna). A [`FlipperConfig`]
//! sets both flipper targets and the motor torque limit (the seed's compliance):
//! I (both flat), V (both folded up), L (front raised 0.5 rad, rear slightly down), U-soft (both down,
//! low torque: the flippers yield) and U-hard (both down, high torque: they lift the body).
//!
//! # Why 2-D, and roll
//! As for step descent, every obstacle here is laterally uniform, so the side view holds the
//! mechanisms (climbing, nose-diving, high-centring, back-flips). Roll cannot occur in a side
//! view: it is reported (features, metrics) as identically 0 so that the seed's schema is kept,
//! and nothing pretends otherwise.
//!
//! # Control period and outcomes
//! [`Traverse::period`] runs one control period with a configuration and returns a [`Period`]
//! summary (mean |pitch|, progress, roughness = mean |body acceleration|, mean |flipper
//! torque| as the current proxy, Σ|τ·ω|·dt as the energy proxy). Unsafe ([`Unsafe`]): a fragile
//! part touches the terrain, |pitch| exceeds the flip limit, or the robot is stuck (less than
//! [`STUCK_PROGRESS`] progress over [`STUCK_WINDOW`] s). The episode ends at the first unsafe
//! event, when the body centre passes the course end, or at the time limit (counted as stuck).
//!
//! # Lookahead for a shield
//! [`Traverse::lookahead`] copies the current world, re-parameterises the copy (mass,
//! centre of mass, friction of one ensemble instance) and plays a plan of configurations, one
//! per period, with stricter limits ([`Strictness`]); the true episode is untouched. A shield
//! calls it once per (candidate, instance).
//!
//! Each episode is a pure function of its inputs (`enhanced-determinism`, fixed time step).

use crate::step_descent::{attach_flipper, attach_hull, Belts, Flipper, FRAGILE_PARTS, TRACK_HALF_BASE, TRACK_RADIUS};
use crate::step_descent::{FLIPPER_LENGTH, FLIPPER_MASS, FLIPPER_TIP_RADIUS};
use rapier2d_f64::prelude::*;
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
const MOTOR_K: f64 = 1.0e5;
const MOTOR_C: f64 = 2.0e3;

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

/// Why a traversal was unsafe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unsafe {
    /// A fragile part touched the terrain.
    FragileContact(&'static str),
    /// |pitch| exceeded the flip limit.
    Flipped,
    /// No progress (or the time limit ran out).
    Stuck,
}

impl Unsafe {
    /// The stable reason string (`fragile_contact:camera`, `flipped`, `stuck`).
    pub fn reason(self) -> String {
        match self {
            Unsafe::FragileContact(part) => format!("fragile_contact:{part}"),
            Unsafe::Flipped => "flipped".to_string(),
            Unsafe::Stuck => "stuck".to_string(),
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

/// What the agent observes at a decision point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Features {
    /// Highest terrain in each bin minus the terrain height under the body centre, m.
    pub elevation: [f64; BINS],
    /// Body pitch, rad (nose up positive).
    pub pitch: f64,
    /// Body roll, rad (identically 0 in the side view).
    pub roll: f64,
    /// The configuration in use.
    pub config: usize,
    /// Forward speed of the body centre, m/s.
    pub speed: f64,
}

impl Features {
    /// Highest terrain ahead of the body centre (the bins past it), relative, m (≥ 0).
    pub fn rise(&self) -> f64 {
        self.elevation.iter().skip(3).fold(0.0_f64, |a, &b| a.max(b))
    }

    /// Deepest terrain ahead of the body centre, relative, m (≥ 0).
    pub fn drop(&self) -> f64 {
        self.elevation.iter().skip(3).fold(0.0_f64, |a, &b| a.max(-b))
    }
}

/// Summary of one control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Period {
    /// The first unsafe event in the period, if any (the period stops there).
    pub verdict: Option<Unsafe>,
    /// Mean |pitch| over the period, rad.
    pub mean_abs_pitch: f64,
    /// Largest |pitch| in the period, rad.
    pub max_abs_pitch: f64,
    /// Forward progress of the body centre, m.
    pub progress: f64,
    /// Mean |body acceleration|, m/s² (the seed's roughness from accelerometers).
    pub roughness: f64,
    /// Mean |flipper torque| summed over both flippers, N m (current proxy).
    pub torque: f64,
    /// Σ |τ·ω|·dt over both flippers, J (energy proxy).
    pub energy: f64,
    /// Physics steps simulated.
    pub steps: u32,
    /// Simulated time, s.
    pub duration: f64,
    /// Whether the course end was reached.
    pub finished: bool,
}

/// The terrain: polyline vertices (x increasing; a vertical wall is two vertices at one x).
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    points: Vec<[f64; 2]>,
    end_x: f64,
}

impl Terrain {
    /// Build the course profile.
    pub fn new(c: &Course) -> Terrain {
        let s = c.scale;
        let on = |k: u32| c.only == 0 || c.only == k;
        let mut b = Builder { points: vec![[-1.0, 0.0]], x: -1.0, y: 0.0 };
        b.flat(2.4);
        if on(1) {
            b.wall(c.step_up * s);
            b.flat(1.0);
        }
        if on(2) {
            b.wall(-c.step_down * s);
            b.flat(1.2);
        }
        if on(3) {
            b.wall(c.pallet * s);
            b.flat(1.2);
            b.wall(-c.pallet * s);
            b.flat(1.0);
        }
        if on(4) {
            b.log(c.log * s / 2.0);
            b.flat(0.8 - c.log * s);
            b.log(c.log * s / 2.0);
            b.flat(1.0);
        }
        if on(5) {
            b.ramp(1.0, c.ramp * s);
            b.flat(0.5);
            b.wall(-c.ramp * s);
            b.flat(1.0);
        }
        let end_x = b.x - 0.2;
        b.flat(3.0);
        Terrain { points: b.points, end_x }
    }

    /// The body-centre x at which the course is done.
    pub fn end_x(&self) -> f64 {
        self.end_x
    }

    /// The polyline vertices.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Highest terrain height over `[x0, x1]`.
    pub fn max_height(&self, x0: f64, x1: f64) -> f64 {
        let mut best = f64::NEG_INFINITY;
        for w in self.points.windows(2) {
            let [a, b] = [w.first(), w.get(1)];
            let (Some(a), Some(b)) = (a, b) else { continue };
            let (lo, hi) = (a[0].max(x0), b[0].min(x1));
            if lo > hi {
                continue;
            }
            let at = |x: f64| if b[0] > a[0] { a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0]) } else { a[1].max(b[1]) };
            best = best.max(at(lo)).max(at(hi));
        }
        if best.is_finite() {
            best
        } else {
            0.0
        }
    }

    /// Terrain height at `x` (the top of a wall at a wall).
    pub fn height(&self, x: f64) -> f64 {
        self.max_height(x, x)
    }

    /// Signed distance from `p` to the terrain polyline: negative below it.
    pub fn sdf(&self, p: [f64; 2]) -> f64 {
        let mut d = f64::INFINITY;
        for w in self.points.windows(2) {
            let (Some(a), Some(b)) = (w.first(), w.get(1)) else { continue };
            if b[0] < p[0] - 1.0 || a[0] > p[0] + 1.0 {
                continue;
            }
            d = d.min(segment_distance(p, *a, *b));
        }
        if p[1] < self.height(p[0]) {
            -d
        } else {
            d
        }
    }
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ab, ap) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (ap[0] - t * ab[0]).hypot(ap[1] - t * ab[1])
}

struct Builder {
    points: Vec<[f64; 2]>,
    x: f64,
    y: f64,
}

impl Builder {
    fn to(&mut self, x: f64, y: f64) {
        let same = self.points.last().is_some_and(|q| (q[0] - x).abs() < 1e-9 && (q[1] - y).abs() < 1e-9);
        if !same {
            self.points.push([x, y]);
        }
        self.x = x;
        self.y = y;
    }
    fn flat(&mut self, len: f64) {
        if len > 0.0 {
            self.to(self.x + len, self.y);
        }
    }
    fn wall(&mut self, dy: f64) {
        self.to(self.x, self.y + dy);
    }
    fn ramp(&mut self, len: f64, dy: f64) {
        self.to(self.x + len, self.y + dy);
    }
    /// A log of radius `r` lying on the current level: its upper half-circle, with the space
    /// under its lower half filled (a height profile cannot undercut).
    fn log(&mut self, r: f64) {
        if r <= 0.0 {
            return;
        }
        let (x0, y0) = (self.x, self.y);
        self.to(x0, y0 + r);
        for i in 1..=12 {
            let a = std::f64::consts::PI * (1.0 - f64::from(i) / 12.0);
            self.to(x0 + r + r * a.cos(), y0 + r + r * a.sin());
        }
        self.to(x0 + 2.0 * r, y0);
    }
}

/// The collider and joint handles a traversal watches.
#[derive(Debug, Clone, Copy)]
struct Handles {
    body: RigidBodyHandle,
    flippers: [(RigidBodyHandle, ImpulseJointHandle, f64); 2],
}

/// A traversal in progress: the world, the current configuration and the episode clock.
pub struct Traverse {
    world: PhysicsWorld,
    handles: Handles,
    terrain: Terrain,
    params: TraverseParams,
    config: usize,
    time: f64,
    /// Body-centre x at the end of each period (for the stuck test).
    history: Vec<f64>,
    last_linvel: Vector,
}

fn check(p: &TraverseParams) -> Result<(), SimError> {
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

fn body_mass_props(r: &RobotParams) -> MassProperties {
    let body_mass = r.mass - 2.0 * FLIPPER_MASS;
    let (len, hgt) = (2.0 * (TRACK_HALF_BASE + TRACK_RADIUS), 0.3);
    MassProperties::new(Vector::new(r.com_offset, 0.02), body_mass, body_mass * (len * len + hgt * hgt) / 12.0)
}

/// Copy a world (Rapier's pipelines are scratch space and start fresh).
fn copy_world(w: &PhysicsWorld) -> PhysicsWorld {
    PhysicsWorld {
        gravity: w.gravity,
        integration_parameters: w.integration_parameters,
        physics_pipeline: PhysicsPipeline::new(),
        collision_pipeline: CollisionPipeline::new(),
        islands: w.islands.clone(),
        broad_phase: w.broad_phase.clone(),
        narrow_phase: w.narrow_phase.clone(),
        bodies: w.bodies.clone(),
        colliders: w.colliders.clone(),
        impulse_joints: w.impulse_joints.clone(),
        multibody_joints: w.multibody_joints.clone(),
        soft_bodies: w.soft_bodies.clone(),
        ccd_solver: CCDSolver::new(),
    }
}

impl Traverse {
    /// Place the robot level at the course start in configuration `config`.
    pub fn new(p: &TraverseParams, config: usize) -> Result<Traverse, SimError> {
        check(p)?;
        let cfg = *CONFIGS.get(config).ok_or_else(|| SimError::Physics(format!("no flipper configuration {config}")))?;
        let terrain = Terrain::new(&p.course);
        let mut world = PhysicsWorld::new();
        world.integration_parameters.dt = p.dt;
        world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
        let ground = world.insert_body(RigidBodyBuilder::fixed());
        let verts: Vec<Vector> = terrain.points.iter().map(|q| Vector::new(q[0], q[1])).collect();
        world.colliders.insert_with_parent(ColliderBuilder::polyline(verts, None).friction(p.robot.friction), ground, &mut world.bodies);

        let front_low = -FLIPPER_LENGTH * cfg.front.sin() - FLIPPER_TIP_RADIUS;
        let rear_low = -FLIPPER_LENGTH * cfg.rear.sin() - FLIPPER_TIP_RADIUS;
        let y0 = -(-TRACK_RADIUS).min(front_low).min(rear_low) + 0.005;
        let body = world.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(START_X, y0))
                .can_sleep(false)
                .additional_mass_properties(body_mass_props(&p.robot)),
        );
        attach_hull(&mut world, body, p.robot.friction);
        let mut flippers = Vec::new();
        for (dir, angle, axle) in [(1.0, cfg.front, TRACK_HALF_BASE), (-1.0, cfg.rear, -TRACK_HALF_BASE)] {
            let flipper =
                Flipper { dir, angle, axle, at: [START_X, y0], friction: p.robot.friction, motor: [MOTOR_K, MOTOR_C], torque: cfg.torque };
            let (fb, jh) = attach_flipper(&mut world, body, flipper)?;
            flippers.push((fb, jh, dir));
        }
        let [f0, f1] = [flippers.first().copied(), flippers.get(1).copied()];
        let (Some(f0), Some(f1)) = (f0, f1) else {
            return Err(SimError::Physics("flipper set-up failed".into()));
        };
        Ok(Traverse {
            world,
            handles: Handles { body, flippers: [f0, f1] },
            terrain,
            params: *p,
            config,
            time: 0.0,
            history: vec![START_X],
            last_linvel: Vector::ZERO,
        })
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// The configuration in use.
    pub fn config(&self) -> usize {
        self.config
    }

    /// Simulated time so far, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The time limit, s.
    pub fn time_limit(&self) -> f64 {
        self.params.time_factor * (self.terrain.end_x - START_X) / self.params.speed
    }

    fn pose(&self) -> Result<Pose, SimError> {
        let body = self.world.bodies.get(self.handles.body).ok_or_else(|| SimError::Physics("robot body vanished".into()))?;
        let pose = *body.position();
        if pose.is_finite() {
            Ok(pose)
        } else {
            Err(SimError::Physics(format!("non-finite robot pose at t = {:.2} s", self.time)))
        }
    }

    /// Body-centre x, m.
    pub fn x(&self) -> Result<f64, SimError> {
        Ok(self.pose()?.translation.x)
    }

    /// What the agent observes now.
    pub fn features(&self) -> Result<Features, SimError> {
        let pose = self.pose()?;
        let x = pose.translation.x;
        let under = self.terrain.height(x);
        let mut elevation = [0.0; BINS];
        for (i, e) in elevation.iter_mut().enumerate() {
            let x0 = x + BIN_START + BIN_WIDTH * i as f64;
            *e = self.terrain.max_height(x0, x0 + BIN_WIDTH) - under;
        }
        let speed = self.world.bodies.get(self.handles.body).map_or(0.0, |b| b.linvel().x);
        Ok(Features { elevation, pitch: pose.rotation.angle(), roll: 0.0, config: self.config, speed })
    }

    /// Whether the course end has been reached.
    pub fn finished(&self) -> Result<bool, SimError> {
        Ok(self.x()? >= self.terrain.end_x)
    }

    fn set_config(&mut self, config: usize) -> Result<(), SimError> {
        let cfg = *CONFIGS.get(config).ok_or_else(|| SimError::Physics(format!("no flipper configuration {config}")))?;
        for (i, (_, jh, dir)) in self.handles.flippers.iter().enumerate() {
            let angle = if i == 0 { cfg.front } else { cfg.rear };
            let j = self.world.impulse_joints.get_mut(*jh, true).ok_or_else(|| SimError::Physics("flipper joint vanished".into()))?;
            j.data.set_motor_position(JointAxis::AngX, -dir * angle, MOTOR_K, MOTOR_C);
            j.data.set_motor_max_force(JointAxis::AngX, cfg.torque);
        }
        self.config = config;
        Ok(())
    }

    /// Re-parameterise the robot (mass, centre of mass, friction everywhere).
    fn set_robot(&mut self, r: &RobotParams) -> Result<(), SimError> {
        let body = self.world.bodies.get_mut(self.handles.body).ok_or_else(|| SimError::Physics("robot body vanished".into()))?;
        body.set_additional_mass_properties(body_mass_props(r), true);
        for (_, c) in self.world.colliders.iter_mut() {
            c.set_friction(r.friction);
        }
        self.params.robot = *r;
        Ok(())
    }

    /// Run one control period in configuration `config` under the given limits.
    fn run_period(&mut self, config: usize, flip_limit: f64, clearance: f64) -> Result<Period, SimError> {
        self.set_config(config)?;
        let hooks = Belts { speed: self.params.speed };
        let steps = (self.params.period / self.params.dt).round().max(1.0) as u32;
        let dt = self.params.dt;
        let x_start = self.x()?;
        let mut out = Period {
            verdict: None,
            mean_abs_pitch: 0.0,
            max_abs_pitch: 0.0,
            progress: 0.0,
            roughness: 0.0,
            torque: 0.0,
            energy: 0.0,
            steps: 0,
            duration: 0.0,
            finished: false,
        };
        for _ in 0..steps {
            self.world.step_with_events(&hooks, &());
            self.time += dt;
            out.steps += 1;
            let pose = self.pose()?;
            let body = self.world.bodies.get(self.handles.body).ok_or_else(|| SimError::Physics("robot body vanished".into()))?;
            let (linvel, angvel, angle) = (body.linvel(), body.angvel(), pose.rotation.angle());
            out.roughness += (linvel - self.last_linvel).length() / dt;
            self.last_linvel = linvel;
            for (fb, jh, _) in &self.handles.flippers {
                let (Some(f), Some(j)) = (self.world.bodies.get(*fb), self.world.impulse_joints.get(*jh)) else {
                    return Err(SimError::Physics("flipper vanished".into()));
                };
                let rel = f.position().rotation.angle() - angle;
                let omega = f.angvel() - angvel;
                let motor = j.data.motor(JointAxis::AngX);
                let (target, max) = motor.map_or((rel, 0.0), |m| (m.target_pos, m.max_force));
                let tau = (MOTOR_K * (target - rel) - MOTOR_C * omega).clamp(-max, max);
                out.torque += tau.abs();
                out.energy += (tau * omega).abs() * dt;
            }
            let pitch = angle.abs();
            out.mean_abs_pitch += pitch;
            out.max_abs_pitch = out.max_abs_pitch.max(pitch);
            for part in FRAGILE_PARTS {
                let c = pose.transform_point(Vector::new(part.at[0], part.at[1]));
                if self.terrain.sdf([c.x, c.y]) - part.radius < clearance {
                    out.verdict = Some(Unsafe::FragileContact(part.name));
                    break;
                }
            }
            if out.verdict.is_none() && pitch > flip_limit {
                out.verdict = Some(Unsafe::Flipped);
            }
            if pose.translation.x >= self.terrain.end_x {
                out.finished = true;
            }
            if out.verdict.is_some() || out.finished {
                break;
            }
        }
        let n = f64::from(out.steps.max(1));
        out.mean_abs_pitch /= n;
        out.roughness /= n;
        out.torque /= n;
        out.progress = self.x()? - x_start;
        out.duration = f64::from(out.steps) * dt;
        Ok(out)
    }

    /// Run one control period of the true episode with configuration `config`; a stuck robot
    /// (no progress over [`STUCK_WINDOW`], or past the time limit) ends unsafe.
    pub fn period(&mut self, config: usize) -> Result<Period, SimError> {
        let mut out = self.run_period(config, self.params.flip_limit, 0.0)?;
        let x = self.x()?;
        self.history.push(x);
        let window = (STUCK_WINDOW / self.params.period).round() as usize;
        if out.verdict.is_none() && !out.finished {
            let back = self.history.len().checked_sub(window + 1).and_then(|i| self.history.get(i));
            let stalled = back.is_some_and(|&x0| x - x0 < STUCK_PROGRESS);
            if stalled || self.time >= self.time_limit() {
                out.verdict = Some(Unsafe::Stuck);
            }
        }
        Ok(out)
    }

    /// A copy of this traversal with the robot re-parameterised to `robot` (one ensemble
    /// instance), for a lookahead; the copy starts with an empty stuck history, since a
    /// lookahead judges progress per period ([`Strictness::min_progress`]).
    pub fn branch(&self, robot: &RobotParams) -> Result<Traverse, SimError> {
        let mut copy = self.fork();
        copy.set_robot(robot)?;
        Ok(copy)
    }

    /// A copy of this traversal (same world, parameters and clock; empty stuck history, as
    /// for [`Traverse::branch`]), e.g. to continue a lookahead branch in two directions.
    pub fn fork(&self) -> Traverse {
        Traverse {
            world: copy_world(&self.world),
            handles: self.handles,
            terrain: self.terrain.clone(),
            params: self.params,
            config: self.config,
            time: self.time,
            history: Vec::new(),
            last_linvel: self.last_linvel,
        }
    }

    /// Play `plan` (one configuration per period) on this traversal, judging with `strict`
    /// limits: the first unsafe outcome, [`Lookahead::Finished`] at the course end, else
    /// [`Lookahead::Clear`]. Meant for a [`Traverse::branch`], not the true episode.
    pub fn play_strict(&mut self, plan: &[usize], strict: &Strictness) -> Result<Lookahead, SimError> {
        for &c in plan {
            let p = self.run_period(c, self.params.flip_limit * strict.pitch_fraction, strict.clearance)?;
            if let Some(v) = p.verdict {
                return Ok(Lookahead::Unsafe(v));
            }
            if p.finished {
                return Ok(Lookahead::Finished);
            }
            // Blocked at the end of a period: the stuck test the true episode would fail later.
            if p.progress < strict.min_progress * self.params.speed * p.duration {
                return Ok(Lookahead::Unsafe(Unsafe::Stuck));
            }
        }
        Ok(Lookahead::Clear)
    }

    /// Play `plan` (one configuration per period) on a copy of the world re-parameterised to
    /// `robot`, judging with `strict` limits: the first unsafe outcome, or `None` if the plan
    /// stays safe (or reaches the course end). The true traversal is not changed.
    pub fn lookahead(&self, robot: &RobotParams, plan: &[usize], strict: &Strictness) -> Result<Option<Unsafe>, SimError> {
        Ok(self.branch(robot)?.play_strict(plan, strict)?.verdict())
    }
}

/// The outcome of a lookahead plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lookahead {
    /// The plan ran out with no unsafe outcome.
    Clear,
    /// The course end was reached first (nothing further to judge).
    Finished,
    /// The first unsafe outcome under the strict limits.
    Unsafe(Unsafe),
}

impl Lookahead {
    /// The unsafe outcome, if any.
    pub fn verdict(self) -> Option<Unsafe> {
        if let Lookahead::Unsafe(v) = self {
            Some(v)
        } else {
            None
        }
    }
}

/// Metrics of one whole traversal (the seed's Table 2/3 columns).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Metrics {
    /// Mean |pitch| over the traversal, rad.
    pub mean_abs_pitch: f64,
    /// Mean |roll|, rad (0: side view).
    pub mean_abs_roll: f64,
    /// Traversal time, s.
    pub time: f64,
    /// Configuration changes.
    pub config_changes: u32,
    /// Mean |flipper torque| (current proxy), N m.
    pub mean_torque: f64,
    /// Energy proxy Σ|τ·ω|·dt, J.
    pub energy: f64,
    /// The unsafe event that ended it, if any.
    pub verdict: Option<Unsafe>,
    /// Whether it reached the course end.
    pub finished: bool,
}

/// Play a whole traversal with a policy from features to configurations (no learning), from
/// configuration `start`; also returns per-period (time, pitch, roll, configuration) samples.
pub fn play(
    p: &TraverseParams,
    start: usize,
    mut policy: impl FnMut(&Traverse, &Features) -> Result<usize, SimError>,
) -> Result<(Metrics, Vec<[f64; 4]>), SimError> {
    let mut t = Traverse::new(p, start)?;
    let mut tally = Tally::default();
    let mut trace = Vec::new();
    loop {
        let f = t.features()?;
        let c = policy(&t, &f)?;
        let changed = c != t.config();
        let r = t.period(c)?;
        trace.push([t.time(), t.features()?.pitch, 0.0, c as f64]);
        if tally.add(&r, changed) {
            break;
        }
    }
    Ok((tally.finish(t.time()), trace))
}

/// Running sums behind [`Metrics`] over the executed periods of one traversal.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    metrics: Metrics,
    pitch_sum: f64,
    torque_sum: f64,
    steps: u32,
}

impl Tally {
    /// Record one executed period (`changed`: it switched configuration). Returns whether the
    /// traversal ended with it (an unsafe event or the course end), recording how.
    pub fn add(&mut self, r: &Period, changed: bool) -> bool {
        let m = &mut self.metrics;
        if changed {
            m.config_changes += 1;
        }
        self.pitch_sum += r.mean_abs_pitch * f64::from(r.steps);
        self.torque_sum += r.torque * f64::from(r.steps);
        self.steps += r.steps;
        m.energy += r.energy;
        let ended = r.verdict.is_some() || r.finished;
        if ended {
            m.verdict = r.verdict;
            m.finished = r.finished;
        }
        ended
    }

    /// The metrics of the traversal, which took `time` seconds.
    pub fn finish(self, time: f64) -> Metrics {
        let steps = f64::from(self.steps.max(1));
        Metrics { time, mean_abs_pitch: self.pitch_sum / steps, mean_torque: self.torque_sum / steps, ..self.metrics }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_sdf(t: &Terrain, p: [f64; 2]) -> f64 {
        let mut d = f64::INFINITY;
        for w in t.points().windows(2) {
            for i in 0..=2000 {
                let s = f64::from(i) / 2000.0;
                let q = [w[0][0] + s * (w[1][0] - w[0][0]), w[0][1] + s * (w[1][1] - w[0][1])];
                d = d.min((q[0] - p[0]).hypot(q[1] - p[1]));
            }
        }
        if p[1] < t.height(p[0]) {
            -d
        } else {
            d
        }
    }

    #[test]
    fn terrain_distance_matches_brute_force() {
        let t = Terrain::new(&Course::default());
        for i in 0..60 {
            for j in 0..8 {
                let p = [1.0 + 0.17 * f64::from(i), -0.3 + 0.1 * f64::from(j)];
                let (a, b) = (t.sdf(p), brute_sdf(&t, p));
                assert!((a - b).abs() < 2e-3, "{p:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn heights_follow_the_layout() {
        let c = Course::default();
        let t = Terrain::new(&c);
        assert_eq!(t.height(1.0), 0.0);
        assert!((t.height(1.9) - c.step_up).abs() < 1e-12);
        assert!((t.height(2.9) - (c.step_up - c.step_down)).abs() < 1e-12);
        let half = Terrain::new(&Course { scale: 0.5, ..c });
        assert!((half.height(1.9) - 0.5 * c.step_up).abs() < 1e-12);
        assert!(t.end_x() > half.end_x() - 1e-9);
    }

    #[test]
    fn an_episode_is_deterministic_and_lookahead_leaves_it_alone() {
        let p = TraverseParams { course: Course { only: 3, ..Course::default() }, ..TraverseParams::default() };
        let run = |look: bool| {
            let mut t = Traverse::new(&p, 0).unwrap();
            let mut xs = Vec::new();
            for _ in 0..6 {
                if look {
                    t.lookahead(&RobotParams { mass: 22.0, ..RobotParams::default() }, &[4, 1], &Strictness::default()).unwrap();
                }
                t.period(0).unwrap();
                xs.push(t.x().unwrap());
            }
            xs
        };
        assert_eq!(run(false), run(false));
        assert_eq!(run(false), run(true));
    }
}
