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

//!
//! Layout: [`params`] (configurations, constants, course and robot parameters), [`terrain`]
//! (the course profile), [`episode`] (the world and one control period at a time),
//! [`outcome`] (features, period summaries, verdicts and metrics).

pub mod episode;
pub mod outcome;
pub mod params;
pub mod terrain;

pub use episode::Traverse;
pub use outcome::{play, Features, Lookahead, Metrics, Period, Tally, Unsafe};
pub use params::{Course, FlipperConfig, RobotParams, Strictness, TraverseParams};
pub use params::{BINS, BIN_START, BIN_WIDTH, CONFIGS, N_CONFIGS, SOLVER_ITERATIONS, START_X, STUCK_PROGRESS, STUCK_WINDOW};
pub use terrain::Terrain;
