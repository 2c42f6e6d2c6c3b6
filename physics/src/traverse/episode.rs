//! A traversal in progress ([`Traverse`]): the Rapier world with the robot on the course, one
//! control period at a time, and copies of it re-parameterised for a lookahead.

use super::params::{check, MOTOR_C, MOTOR_K};
use super::{Features, Lookahead, Period, RobotParams, Strictness, Terrain, TraverseParams, Unsafe};
use super::{BINS, BIN_START, BIN_WIDTH, CONFIGS, SOLVER_ITERATIONS, START_X, STUCK_PROGRESS, STUCK_WINDOW};
use crate::step_descent::{attach_flipper, attach_hull, Belts, Flipper, FRAGILE_PARTS, TRACK_HALF_BASE, TRACK_RADIUS};
use crate::step_descent::{FLIPPER_LENGTH, FLIPPER_MASS, FLIPPER_TIP_RADIUS};
use rapier2d_f64::prelude::*;
use safespec_compiler::sim::SimError;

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
        let verts: Vec<Vector> = terrain.points().iter().map(|q| Vector::new(q[0], q[1])).collect();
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
        self.params.time_factor * (self.terrain.end_x() - START_X) / self.params.speed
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
        Ok(self.x()? >= self.terrain.end_x())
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
            if pose.translation.x >= self.terrain.end_x() {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traverse::Course;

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
