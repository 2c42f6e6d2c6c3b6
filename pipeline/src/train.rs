//! `train`: shielded Q-learning over flipper configurations on a `simulate traverse` spec
//! (seed 5.4), then a comparison on the held-out courses (`start` blocks) of the learned policy
//! (greedy, shielded) against the spec's fixed rule (unshielded), with a typed report.

use crate::error::{Error, Result};
use crate::names::verdict_name;
use crate::spec::Spec;
use safespec_lang::model::Certificate;
use safespec_physics::rl::learn::{self, Controller, Evaluation, ShieldStats, TrainOptions};
use safespec_physics::rl::spec::Task;
use safespec_physics::traverse::{Metrics, CONFIGS};
use serde::Serialize;
use std::collections::BTreeMap;

/// How to train.
#[derive(Debug, Clone)]
pub struct TrainSettings {
    /// Training episodes (at least 1).
    pub episodes: u32,
    /// Shield the learner's choices.
    pub shield: bool,
    /// Seed of exploration and course draws.
    pub seed: u64,
    /// Reward weighting by name (default: the spec's first `reward`).
    pub reward: Option<String>,
}

/// One held-out traversal's figures.
#[derive(Debug, Clone, Serialize)]
pub struct RunMetrics {
    /// Whether the course was finished.
    pub finished: bool,
    /// The unsafe outcome, if any.
    #[serde(rename = "unsafe")]
    pub unsafe_reason: Option<String>,
    /// Simulated time.
    pub time_s: f64,
    /// Mean |pitch| in degrees.
    pub mean_abs_pitch_deg: f64,
    /// Mean |roll| in degrees.
    pub mean_abs_roll_deg: f64,
    /// Configuration changes.
    pub config_changes: u32,
    /// Mean torque.
    pub mean_torque_nm: f64,
    /// Energy.
    pub energy_j: f64,
    /// Shield interventions.
    pub shield_interventions: u64,
    /// Shield fallbacks.
    pub shield_fallbacks: u64,
}

impl RunMetrics {
    fn new(m: &Metrics, s: &ShieldStats) -> Self {
        RunMetrics {
            finished: m.finished,
            unsafe_reason: m.verdict.map(|v| v.reason()),
            time_s: m.time,
            mean_abs_pitch_deg: m.mean_abs_pitch.to_degrees(),
            mean_abs_roll_deg: m.mean_abs_roll.to_degrees(),
            config_changes: m.config_changes,
            mean_torque_nm: m.mean_torque,
            energy_j: m.energy,
            shield_interventions: s.interventions,
            shield_fallbacks: s.fallbacks,
        }
    }
}

/// One held-out course.
#[derive(Debug, Clone, Serialize)]
pub struct HeldoutCourse {
    /// The course variables.
    pub course: BTreeMap<String, f64>,
    /// The learned policy's figures.
    pub learned: RunMetrics,
    /// The rule's figures.
    pub rule: RunMetrics,
}

/// Figures over all held-out courses.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Courses finished.
    pub finished: usize,
    /// Courses ended unsafe.
    #[serde(rename = "unsafe")]
    pub unsafe_count: usize,
    /// Mean time.
    pub mean_time_s: f64,
    /// Mean |pitch|.
    pub mean_abs_pitch_deg: f64,
    /// Mean |roll|.
    pub mean_abs_roll_deg: f64,
    /// Mean configuration changes.
    pub mean_config_changes: f64,
    /// Mean torque.
    pub mean_torque_nm: f64,
    /// Mean energy.
    pub mean_energy_j: f64,
}

impl Summary {
    fn new(ms: &[&Metrics]) -> Self {
        let mean_of = |f: &dyn Fn(&Metrics) -> f64| mean(&ms.iter().map(|m| f(m)).collect::<Vec<_>>());
        Summary {
            finished: ms.iter().filter(|m| m.finished).count(),
            unsafe_count: ms.iter().filter(|m| m.verdict.is_some()).count(),
            mean_time_s: mean_of(&|m| m.time),
            mean_abs_pitch_deg: mean_of(&|m| m.mean_abs_pitch.to_degrees()),
            mean_abs_roll_deg: mean_of(&|m| m.mean_abs_roll.to_degrees()),
            mean_config_changes: mean_of(&|m| f64::from(m.config_changes)),
            mean_torque_nm: mean_of(&|m| m.mean_torque),
            mean_energy_j: mean_of(&|m| m.energy),
        }
    }
}

/// Learned policy against the rule.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The learned policy.
    pub learned: Summary,
    /// The rule.
    pub rule: Summary,
}

/// The shield's limits.
#[derive(Debug, Clone, Serialize)]
pub struct Limits {
    /// Clearance in metres.
    pub clearance_m: f64,
    /// Pitch fraction.
    pub pitch_fraction: f64,
    /// Minimum progress.
    pub min_progress: f64,
}

/// How the shield is defined.
#[derive(Debug, Clone, Serialize)]
pub struct ShieldDefinition {
    /// Ensemble instances.
    pub instances: usize,
    /// The verdict rule.
    pub verdict: String,
    /// The backup configuration.
    pub backup: &'static str,
    /// Look-ahead in periods.
    pub horizon_periods: usize,
    /// The plan it verifies.
    pub plan: &'static str,
    /// Its limits.
    pub limits: Limits,
    /// The scenario certificate of each approval (ε, β, N), when the spec declares
    /// `verdict scenario …`; absent otherwise (then the instances are a sample, no guarantee).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub certificate: Option<Certificate>,
}

/// What `train` reports.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    /// The spec's name.
    pub spec: String,
    /// The reward used.
    pub reward: Option<String>,
    /// `on` or `off`.
    pub shield: &'static str,
    /// The seed.
    pub seed: u64,
    /// Training episodes.
    pub episodes: u32,
    /// Unsafe events during learning.
    pub unsafe_events: u32,
    /// Their reasons, counted.
    pub unsafe_reasons: BTreeMap<String, u32>,
    /// Episodes that finished the course.
    pub finished_episodes: usize,
    /// Mean return over the first half of the episodes.
    pub mean_return_first_half: f64,
    /// Mean return over the second half.
    pub mean_return_second_half: f64,
    /// The shield.
    pub shield_definition: ShieldDefinition,
    /// The shield's counts during learning.
    pub shield_stats: ShieldStats,
    /// Every held-out course.
    pub heldout: Vec<HeldoutCourse>,
    /// Summaries.
    pub comparison: Comparison,
}

/// A training run's outcome: the report, the held-out evaluations (traces for the picture)
/// and whether a shielded run executed an unsafe outcome.
#[derive(Debug, Clone)]
pub struct Training {
    /// The report.
    pub report: TrainReport,
    /// Per held-out course: the learned policy's and the rule's evaluation.
    pub evaluations: Vec<(Evaluation, Evaluation)>,
    /// Shield on, and an unsafe outcome was executed anyway (learning or held-out).
    pub violated: bool,
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        let n = v.len() as f64;
        v.iter().sum::<f64>() / n
    }
}

impl TrainSettings {
    /// Whether the settings can be used (at least one episode).
    pub fn validate(&self) -> Result<()> {
        if self.episodes == 0 {
            return Err(Error::input("--episodes must be at least 1"));
        }
        Ok(())
    }
}

/// Train on `spec` (`simulate traverse`) and compare on its held-out courses.
pub fn train(spec: &Spec, settings: &TrainSettings) -> Result<Training> {
    settings.validate()?;
    let model = &spec.model;
    let task = Task::from_model(model).map_err(Error::eval)?;
    let reward = match &settings.reward {
        None => 0,
        Some(name) => task.rewards.iter().position(|(n, _)| n == name).ok_or_else(|| {
            let names: Vec<&str> = task.rewards.iter().map(|(n, _)| n.as_str()).collect();
            Error::input(format!("the spec has no reward `{name}` (it has: {})", names.join(", ")))
        })?,
    };
    if task.heldout.is_empty() {
        return Err(Error::input("the spec has no `start { … }` block: declare at least one held-out course"));
    }
    let shield_on = settings.shield;
    let opts = TrainOptions { episodes: settings.episodes, seed: settings.seed, reward, shield: shield_on };
    let trained = learn::train(&task, &opts).map_err(Error::eval)?;

    let mut heldout = Vec::new();
    let mut evaluations: Vec<(Evaluation, Evaluation)> = Vec::new();
    for course in &task.heldout {
        let learned =
            learn::evaluate(&task, course, Controller::Learned(&trained.q), shield_on.then_some(&task.shield)).map_err(Error::eval)?;
        let rule = learn::evaluate(&task, course, Controller::Rule, None).map_err(Error::eval)?;
        heldout.push(HeldoutCourse {
            course: task.course_values(model, course).into_iter().map(|(n, v)| (n.to_string(), v)).collect(),
            learned: RunMetrics::new(&learned.metrics, &learned.shield),
            rule: RunMetrics::new(&rule.metrics, &rule.shield),
        });
        evaluations.push((learned, rule));
    }
    let comparison = Comparison {
        learned: Summary::new(&evaluations.iter().map(|e| &e.0.metrics).collect::<Vec<_>>()),
        rule: Summary::new(&evaluations.iter().map(|e| &e.1.metrics).collect::<Vec<_>>()),
    };
    let half = trained.episodes.len() / 2;
    let rets: Vec<f64> = trained.episodes.iter().map(|e| e.ret).collect();
    let shield = &task.shield;
    let report = TrainReport {
        spec: model.name.clone(),
        reward: task.rewards.get(reward).map(|(n, _)| n.clone()),
        shield: if shield_on { "on" } else { "off" },
        seed: settings.seed,
        episodes: settings.episodes,
        unsafe_events: trained.unsafe_events,
        unsafe_reasons: trained.reasons.clone(),
        finished_episodes: trained.episodes.iter().filter(|e| e.finished).count(),
        mean_return_first_half: mean(rets.get(..half).unwrap_or(&[])),
        mean_return_second_half: mean(rets.get(half..).unwrap_or(&[])),
        shield_definition: ShieldDefinition {
            instances: shield.instances.len(),
            verdict: verdict_name(shield.verdict),
            backup: CONFIGS.get(shield.backup).map_or("?", |c| c.name),
            horizon_periods: shield.horizon,
            certificate: model.ensemble.scenario.map(|s| s.certificate(shield.instances.len())),
            plan: "candidate for at least one period, then at most one switch; fallback: pending verified plan, else backup",
            limits: Limits {
                clearance_m: shield.strict.clearance,
                pitch_fraction: shield.strict.pitch_fraction,
                min_progress: shield.strict.min_progress,
            },
        },
        shield_stats: trained.shield,
        heldout,
        comparison,
    };
    let shielded_unsafe = trained.unsafe_events > 0 || evaluations.iter().any(|(l, _)| l.metrics.verdict.is_some());
    Ok(Training { report, evaluations, violated: shield_on && shielded_unsafe })
}
