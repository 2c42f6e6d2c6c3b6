//! The `step_descent` scene (seed 5.2.3): a tracked robot drives off a step of height `h` onto
//! flat ground with its front flippers held at a commanded angle.
//!
//! # Why 2-D
//! Pitching over the step edge, nose-diving, high-centring and back-flipping all happen in the
//! robot's sagittal plane, and the seed drives both front flippers at the same angle, so the
//! left and right sides behave identically. A side view (x forward, y up) captures those
//! mechanisms at a fraction of the cost of 3-D; roll cannot occur in it, so the flip test is on
//! pitch alone. Left and right flippers collapse into one flipper body of both sides' mass.
//!
//! # The model
//! * **Tracks** are a stadium (capsule) collider whose contacts get a *belt velocity*: a
//!   Rapier contact-modification hook sets each contact's tangent velocity to the belt speed
//!   along the track's outline, so propulsion comes from friction at the contacts, limited by
//!   the friction coefficient, and a track that touches nothing pushes nothing (an initial
//!   velocity alone stalls under friction). The flippers are tracked the same way.
//! * **Flippers** hang on revolute joints at the front and rear axles, driven by position
//!   motors (force based, in N m) with a torque limit: a flipper that has to carry more than the
//!   limit yields (compliance).
//! * **Fragile parts** (front camera, laser scanner, antenna mast top) are ball-shaped sensor
//!   colliders on the body. Rapier reports their intersections with the terrain; their signed
//!   clearance to the terrain is computed analytically each step (the terrain is two boxes), which
//!   gives the continuous margin and cross-checks the engine.
//! * **Terrain**: the upper level (`x < 0`, top at `y = h`) and the lower level (`x ≥ 0`, top at
//!   `y = 0`), both fixed boxes with the same friction.
//!
//! * **Episode**: the robot starts level on the upper level, its body centre at
//!   [`START_X`] (0.6 m before the edge), and drives for `duration` (3 s at 60 Hz by default).
//!   Unsafe: a fragile part touches the terrain (`fragile_contact:PART`), |pitch| exceeds
//!   `flip_limit` (`flipped`), or the final body-centre x misses `target_x` by more than
//!   `tolerance` (`off_target`). The episode stops at the first contact or flip.
//! * **Conventions**: flipper angles are measured below the horizontal, tip down positive
//!   (the front flipper points forwards, the rear one backwards); the step edge is at x = 0.
//!
//! With the defaults the map over height 0–0.7 m × angle −1–1.5 rad shows the seed's
//! structure: every angle is safe on low steps; from about 0.28 m raised flippers let the nose
//! dive onto the camera, from about 0.4 m steeply lowered ones tip the robot over them, the
//! safe band narrows between the two, and from about 0.63 m no angle is safe.
//!
//! Each episode has a fixed time step and is a pure function of its [`StepParams`]
//! (`enhanced-determinism` is on), so the same inputs give a bit-identical [`Episode`].

use rapier2d_f64::prelude::*;
use safespec_compiler::sim::SimError;

/// Half distance between the main track's wheel axles, m.
pub const TRACK_HALF_BASE: f64 = 0.22;
/// Radius of the main track's wheels (half the track height), m.
pub const TRACK_RADIUS: f64 = 0.08;
/// Flipper length from axle to tip-wheel centre, m.
pub const FLIPPER_LENGTH: f64 = 0.32;
/// Radius of the flipper's tip wheel, m.
pub const FLIPPER_TIP_RADIUS: f64 = 0.035;
/// Mass of one flipper body (both sides together), kg.
pub const FLIPPER_MASS: f64 = 1.5;
/// Constraint-solver iterations per step. Rapier's default is 4; the solver is most of a
/// step's cost, and 2 keeps the map's structure (checked against 4 on a 13 × 11 sweep: the
/// same boundaries within one grid cell) at about 1.5 × the speed.
pub const SOLVER_ITERATIONS: usize = 2;
/// Where the robot's body centre starts, m (the step edge is at x = 0).
pub const START_X: f64 = -0.6;

/// A fragile part: a ball at a fixed place on the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FragilePart {
    /// Stable name, used in violation reasons (`fragile_contact:NAME`).
    pub name: &'static str,
    /// Centre in the body frame (x forward, y up, origin at the track centre), m.
    pub at: [f64; 2],
    /// Radius, m.
    pub radius: f64,
}

/// The robot's fragile parts.
pub const FRAGILE_PARTS: [FragilePart; 3] = [
    FragilePart { name: "camera", at: [0.31, 0.0], radius: 0.02 },
    FragilePart { name: "laser_scanner", at: [0.16, 0.17], radius: 0.03 },
    FragilePart { name: "antenna", at: [-0.15, 0.32], radius: 0.02 },
];

/// Everything one episode depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepParams {
    /// Step height, m (≥ 0).
    pub height: f64,
    /// Front flipper angle below the horizontal, rad (positive = tip down).
    pub flipper: f64,
    /// Rear flipper angle below the horizontal (pointing backward), rad.
    pub rear_flipper: f64,
    /// Total robot mass, kg.
    pub mass: f64,
    /// Centre-of-mass offset of the body along its forward axis, m.
    pub com_offset: f64,
    /// Track–terrain friction coefficient.
    pub friction: f64,
    /// Flipper motor torque limit, N m.
    pub torque_limit: f64,
    /// Commanded track (belt) speed, m/s.
    pub speed: f64,
    /// Episode length, s.
    pub duration: f64,
    /// Target x of the body centre at the end, m (step edge at 0).
    pub target_x: f64,
    /// Allowed final |x − target_x|, m.
    pub tolerance: f64,
    /// |pitch| beyond which the robot counts as flipped, rad.
    pub flip_limit: f64,
    /// Physics time step, s.
    pub dt: f64,
}

impl Default for StepParams {
    fn default() -> Self {
        StepParams {
            height: 0.1,
            flipper: 0.5,
            rear_flipper: 0.0,
            mass: 20.0,
            com_offset: 0.0,
            friction: 0.8,
            torque_limit: 25.0,
            speed: 0.4,
            duration: 3.0,
            target_x: 0.6,
            tolerance: 0.2,
            flip_limit: 0.9,
            dt: 1.0 / 60.0,
        }
    }
}

/// Why an episode was unsafe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unsafe {
    /// A fragile part touched the terrain.
    FragileContact(&'static str),
    /// |pitch| exceeded the flip limit.
    Flipped,
    /// The robot ended farther than the tolerance from the target.
    OffTarget,
}

impl Unsafe {
    /// The stable reason string (`fragile_contact:camera`, `flipped`, `off_target`).
    pub fn reason(self) -> String {
        match self {
            Unsafe::FragileContact(part) => format!("fragile_contact:{part}"),
            Unsafe::Flipped => "flipped".to_string(),
            Unsafe::OffTarget => "off_target".to_string(),
        }
    }
}

/// Continuous margins of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Smallest signed clearance between a fragile part and the terrain, m (< 0: penetrating).
    pub clearance: f64,
    /// Largest |pitch| reached, rad.
    pub max_pitch: f64,
    /// Final |x − target_x|, m.
    pub position_error: f64,
}

impl Margins {
    /// One signed, dimensionless margin. For a safe episode: the smallest of clearance / 5 cm,
    /// the flip-limit headroom as a fraction of the limit and the position headroom as a
    /// fraction of the tolerance (≥ 0). For an unsafe one: the term of its reason (< 0), since
    /// an episode that stopped at a contact or flip never reached its final position.
    pub fn combined(&self, p: &StepParams, verdict: Option<Unsafe>) -> f64 {
        let clearance = self.clearance / 0.05;
        let pitch = (p.flip_limit - self.max_pitch) / p.flip_limit;
        let position = (p.tolerance - self.position_error) / p.tolerance;
        match verdict {
            None => clearance.min(pitch).min(position).max(0.0),
            Some(Unsafe::FragileContact(_)) => clearance.min(-f64::EPSILON),
            Some(Unsafe::Flipped) => pitch.min(-f64::EPSILON),
            Some(Unsafe::OffTarget) => position.min(-f64::EPSILON),
        }
    }
}

/// The result of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Episode {
    /// `None` when safe.
    pub verdict: Option<Unsafe>,
    /// Margins (over the part of the episode that ran: an episode stops at the first fragile
    /// contact or flip, since its verdict is then known).
    pub margins: Margins,
    /// Final body centre x, m.
    pub final_x: f64,
    /// Steps simulated.
    pub steps: u32,
}

/// Collider user data: which belt a collider is (0 = not a track).
pub(crate) const BELT: u128 = 1;

/// Sets every track contact's tangent velocity to the belt speed along the track outline.
pub(crate) struct Belts {
    pub(crate) speed: f64,
}

impl PhysicsHooks for Belts {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        let belt1 = ctx.colliders.get(ctx.collider1).is_some_and(|c| c.user_data == BELT);
        let belt2 = ctx.colliders.get(ctx.collider2).is_some_and(|c| c.user_data == BELT);
        if belt1 == belt2 {
            return;
        }
        let speed = self.speed;
        let Some(rigid) = ctx.rigid_mut() else {
            return;
        };
        // `normal` points out of collider 1. The belt circulates clockwise in the side view
        // (bottom run backwards, so the robot moves forwards): at a point with outward normal
        // n the belt moves along n turned by −90°, i.e. (n.y, −n.x).
        let n = if belt1 { *rigid.normal } else { -*rigid.normal };
        let belt = Vector::new(n.y, -n.x) * speed;
        // The tangent velocity is the velocity of collider 1's surface relative to collider 2's.
        let tv = if belt1 { belt } else { -belt };
        for c in rigid.solver_contacts.iter_mut() {
            c.tangent_velocity = tv;
        }
    }
}

/// Signed distance from `p` to the terrain (negative inside): the distance to the boundary
/// polyline (upper surface `y = h` for `x < 0`, the wall `x = 0` for `0 ≤ y ≤ h`, the lower
/// surface `y = 0` for `x ≥ 0`), negative below it.
fn terrain_sdf(p: Vector, h: f64) -> f64 {
    let upper = if p.x <= 0.0 { (p.y - h).abs() } else { p.x.hypot(p.y - h) };
    let wall = if p.y < 0.0 {
        p.x.hypot(p.y)
    } else if p.y > h {
        p.x.hypot(p.y - h)
    } else {
        p.x.abs()
    };
    let lower = if p.x >= 0.0 { p.y.abs() } else { p.x.hypot(p.y) };
    let d = upper.min(wall).min(lower);
    let inside = if p.x < 0.0 { p.y < h } else { p.y < 0.0 };
    if inside {
        -d
    } else {
        d
    }
}

/// Check inputs: every number finite and in a physically meaningful range.
fn validate(p: &StepParams) -> Result<(), SimError> {
    let checks: [(&str, f64, bool); 13] = [
        ("height", p.height, p.height >= 0.0 && p.height <= 2.0),
        ("flipper", p.flipper, p.flipper.abs() <= std::f64::consts::PI),
        ("rear_flipper", p.rear_flipper, p.rear_flipper.abs() <= std::f64::consts::PI),
        ("mass", p.mass, p.mass > 2.0 * FLIPPER_MASS),
        ("com_offset", p.com_offset, p.com_offset.abs() < TRACK_HALF_BASE),
        ("friction", p.friction, p.friction >= 0.0),
        ("torque_limit", p.torque_limit, p.torque_limit >= 0.0),
        ("speed", p.speed, p.speed.abs() <= 5.0),
        ("duration", p.duration, p.duration > 0.0 && p.duration <= 60.0),
        ("target_x", p.target_x, true),
        ("tolerance", p.tolerance, p.tolerance > 0.0),
        ("flip_limit", p.flip_limit, p.flip_limit > 0.0),
        ("dt", p.dt, p.dt > 0.0 && p.dt <= 0.1),
    ];
    for (name, v, ok) in checks {
        if !v.is_finite() || !ok {
            return Err(SimError::Physics(format!("step_descent argument `{name}` = {v} is out of range")));
        }
    }
    Ok(())
}

/// The collider handles an episode watches.
struct Handles {
    body: RigidBodyHandle,
    sensors: Vec<(ColliderHandle, &'static str)>,
    terrain: Vec<ColliderHandle>,
}

/// The belt track (its contacts drive the robot, see [`Belts`]) and the chassis box of the body.
pub(crate) fn attach_hull(world: &mut PhysicsWorld, body: RigidBodyHandle, friction: f64) {
    let track = ColliderBuilder::capsule_x(TRACK_HALF_BASE, TRACK_RADIUS)
        .friction(friction)
        .density(0.0)
        .user_data(BELT)
        .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS);
    world.colliders.insert_with_parent(track, body, &mut world.bodies);
    let chassis = ColliderBuilder::cuboid(0.18, 0.045).translation(Vector::new(0.0, TRACK_RADIUS + 0.045)).friction(friction).density(0.0);
    world.colliders.insert_with_parent(chassis, body, &mut world.bodies);
}

/// One motorised flipper to attach.
pub(crate) struct Flipper {
    /// 1 for the front flipper, −1 for the rear one (whose shape points backwards).
    pub(crate) dir: f64,
    /// Angle below the horizontal (tip down positive).
    pub(crate) angle: f64,
    /// Axle position along the body, m.
    pub(crate) axle: f64,
    /// Start position of the body (its scene's start x and height), m.
    pub(crate) at: [f64; 2],
    /// Friction of the flipper surface.
    pub(crate) friction: f64,
    /// Motor stiffness and damping.
    pub(crate) motor: [f64; 2],
    /// Motor force limit.
    pub(crate) torque: f64,
}

/// Attach a flipper to `body` with a position-controlled revolute motor holding its angle.
/// Tip down is a clockwise turn for the front flipper (−angle) and a counter-clockwise one for
/// the rear flipper (+angle).
pub(crate) fn attach_flipper(
    world: &mut PhysicsWorld,
    body: RigidBodyHandle,
    f: Flipper,
) -> Result<(RigidBodyHandle, ImpulseJointHandle), SimError> {
    let rot = -f.dir * f.angle;
    let [x0, y0] = f.at;
    let fb = world.insert_body(RigidBodyBuilder::dynamic().translation(Vector::new(x0 + f.axle, y0)).rotation(rot).can_sleep(false));
    let shape = flipper_collider(f.dir, f.friction).ok_or_else(|| SimError::Physics("cannot build the flipper shape".into()))?;
    world.colliders.insert_with_parent(shape, fb, &mut world.bodies);
    let [k, c] = f.motor;
    let joint = RevoluteJointBuilder::new()
        .local_anchor1(Vector::new(f.axle, 0.0))
        .local_anchor2(Vector::ZERO)
        .contacts_enabled(false)
        .motor_model(MotorModel::ForceBased)
        .motor_position(rot, k, c)
        .motor_max_force(f.torque);
    Ok((fb, world.impulse_joints.insert(body, fb, joint, true)))
}

pub(crate) fn flipper_collider(dir: f64, friction: f64) -> Option<ColliderBuilder> {
    // A tapered flipper from the axle wheel (radius = track radius) to the tip wheel, along
    // `dir` (+1 forwards for the front flipper, −1 backwards for the rear one) in its frame.
    let border = FLIPPER_TIP_RADIUS;
    let root = TRACK_RADIUS - border;
    let pts = [
        Vector::new(0.0, root),
        Vector::new(0.0, -root),
        Vector::new(dir * FLIPPER_LENGTH, 0.001),
        Vector::new(dir * FLIPPER_LENGTH, -0.001),
    ];
    ColliderBuilder::round_convex_hull(&pts, border)
        .map(|b| b.friction(friction).mass(FLIPPER_MASS).user_data(BELT).active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS))
}

/// Lowest y of the robot (body frame, level pose) with the given flipper angles.
fn lowest_point(p: &StepParams) -> f64 {
    let front = -FLIPPER_LENGTH * p.flipper.sin() - FLIPPER_TIP_RADIUS;
    let rear = -FLIPPER_LENGTH * p.rear_flipper.sin() - FLIPPER_TIP_RADIUS;
    (-TRACK_RADIUS).min(front).min(rear)
}

fn build(world: &mut PhysicsWorld, p: &StepParams) -> Result<Handles, SimError> {
    world.integration_parameters.dt = p.dt;
    world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    let mut terrain = Vec::new();
    let far = 20.0;
    let ground_depth = 1.0;
    if p.height > 0.0 {
        let lower = ColliderBuilder::cuboid(far / 2.0, ground_depth / 2.0)
            .translation(Vector::new(far / 2.0, -ground_depth / 2.0))
            .friction(p.friction);
        let upper_h = p.height + ground_depth;
        let upper = ColliderBuilder::cuboid(far / 2.0, upper_h / 2.0)
            .translation(Vector::new(-far / 2.0, p.height - upper_h / 2.0))
            .friction(p.friction);
        terrain.push(world.colliders.insert_with_parent(lower, ground, &mut world.bodies));
        terrain.push(world.colliders.insert_with_parent(upper, ground, &mut world.bodies));
    } else {
        let flat = ColliderBuilder::cuboid(far, ground_depth / 2.0).translation(Vector::new(0.0, -ground_depth / 2.0)).friction(p.friction);
        terrain.push(world.colliders.insert_with_parent(flat, ground, &mut world.bodies));
    }

    // Start level, the lowest point 5 mm above the upper level.
    let y0 = p.height - lowest_point(p) + 0.005;
    let body_mass = p.mass - 2.0 * FLIPPER_MASS;
    let (len, hgt) = (2.0 * (TRACK_HALF_BASE + TRACK_RADIUS), 0.3);
    let inertia = body_mass * (len * len + hgt * hgt) / 12.0;
    let body = world.insert_body(
        RigidBodyBuilder::dynamic().translation(Vector::new(START_X, y0)).can_sleep(false).additional_mass_properties(MassProperties::new(
            Vector::new(p.com_offset, 0.02),
            body_mass,
            inertia,
        )),
    );
    attach_hull(world, body, p.friction);
    let mut sensors = Vec::new();
    for part in FRAGILE_PARTS {
        let c = ColliderBuilder::ball(part.radius).translation(Vector::new(part.at[0], part.at[1])).sensor(true).density(0.0);
        sensors.push((world.colliders.insert_with_parent(c, body, &mut world.bodies), part.name));
    }

    for (dir, angle, axle) in [(1.0, p.flipper, TRACK_HALF_BASE), (-1.0, p.rear_flipper, -TRACK_HALF_BASE)] {
        // Tip down is a clockwise turn for the front flipper (−angle) and a counter-clockwise
        // one for the rear flipper (+angle), whose shape points backwards.
        attach_flipper(
            world,
            body,
            Flipper { dir, angle, axle, at: [START_X, y0], friction: p.friction, motor: [400.0, 40.0], torque: p.torque_limit },
        )?;
    }
    Ok(Handles { body, sensors, terrain })
}

/// Simulate one episode.
pub fn run(p: &StepParams) -> Result<Episode, SimError> {
    validate(p)?;
    let mut world = PhysicsWorld::new();
    let handles = build(&mut world, p)?;
    let hooks = Belts { speed: p.speed };
    let steps = (p.duration / p.dt).round().max(1.0) as u32;
    let mut margins = Margins { clearance: f64::INFINITY, max_pitch: 0.0, position_error: 0.0 };
    let mut verdict = None;
    let mut done = 0;
    let mut x = START_X;
    for _ in 0..steps {
        world.step_with_events(&hooks, &());
        done += 1;
        let body = world.bodies.get(handles.body).ok_or_else(|| SimError::Physics("robot body vanished".into()))?;
        let pose = *body.position();
        if !pose.is_finite() {
            return Err(SimError::Physics(format!("non-finite robot pose after {done} steps")));
        }
        x = pose.translation.x;
        let pitch = pose.rotation.angle().abs();
        margins.max_pitch = margins.max_pitch.max(pitch);
        let mut touched = None;
        for part in FRAGILE_PARTS {
            let c = pose.transform_point(Vector::new(part.at[0], part.at[1]));
            let d = terrain_sdf(c, p.height) - part.radius;
            if d < margins.clearance {
                margins.clearance = d;
            }
            if d < 0.0 && touched.is_none() {
                touched = Some(part.name);
            }
        }
        for &(sensor, name) in &handles.sensors {
            for &t in &handles.terrain {
                if touched.is_none() && world.narrow_phase.intersection_pair(sensor, t) == Some(true) {
                    touched = Some(name);
                }
            }
        }
        if let Some(name) = touched {
            margins.clearance = margins.clearance.min(0.0);
            verdict = Some(Unsafe::FragileContact(name));
            break;
        }
        if pitch > p.flip_limit {
            verdict = Some(Unsafe::Flipped);
            break;
        }
    }
    margins.position_error = (x - p.target_x).abs();
    if verdict.is_none() && margins.position_error > p.tolerance {
        verdict = Some(Unsafe::OffTarget);
    }
    Ok(Episode { verdict, margins, final_x: x, steps: done })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force signed distance: to a dense sampling of the terrain's boundary polyline
    /// (x from −3 to 3), negative when below it.
    fn brute_sdf(p: Vector, h: f64) -> f64 {
        let mut pts = Vec::new();
        for i in 0..=3000 {
            let x = -3.0 + 6.0 * f64::from(i) / 3000.0;
            pts.push(Vector::new(x, if x < 0.0 { h } else { 0.0 }));
        }
        for i in 0..=1000 {
            pts.push(Vector::new(0.0, h * f64::from(i) / 1000.0));
        }
        let d = pts.iter().map(|q| (*q - p).length()).fold(f64::INFINITY, f64::min);
        let inside = if p.x < 0.0 { p.y < h } else { p.y < 0.0 };
        if inside {
            -d
        } else {
            d
        }
    }

    #[test]
    fn terrain_distance_matches_brute_force() {
        for h in [0.0, 0.2, 0.5] {
            for i in 0..15 {
                for j in 0..15 {
                    let p = Vector::new(-0.7 + 0.1 * f64::from(i), -0.3 + 0.1 * f64::from(j));
                    let (a, b) = (terrain_sdf(p, h), brute_sdf(p, h));
                    assert!((a - b).abs() < 3e-3, "h={h} p={p:?}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn the_robot_starts_clear_of_the_terrain() {
        for a in [-1.0, 0.0, 0.8, 1.5] {
            let p = StepParams { flipper: a, ..StepParams::default() };
            assert!(lowest_point(&p) <= -TRACK_RADIUS);
            let e = run(&StepParams { duration: p.dt, ..p }).unwrap();
            assert!(e.margins.clearance > 0.0 && e.verdict.is_some_and(|v| v == Unsafe::OffTarget));
        }
    }
}
