//! What a traversal yields: the agent's observation ([`Features`]), one control period's
//! summary ([`Period`]), why it ended unsafe ([`Unsafe`]), a lookahead's outcome
//! ([`Lookahead`]), and the metrics of a whole traversal ([`Metrics`], [`Tally`], [`play`]).

use super::{Traverse, TraverseParams, BINS};
use safespec_compiler::sim::SimError;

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
