//! Q-learning over flipper configurations, optionally shielded, and the evaluation of a learned
//! policy or the fixed rule on one course.
//!
//! Per control period: observe the features, pick a configuration ε-greedily from
//! `Q(s, a) − damping·[a ≠ current]` (the seed's mode-change damping), let the shield (when on)
//! replace it by the first safe one in Q order, run the period on the "real" robot (the
//! parameters' `true` values), score it with the spec's reward over the observables, and move
//! `Q(s, a)` toward `r + γ·max_a' Q(s', a')` (just `r` at the end of an episode). An unsafe
//! outcome ends the episode: that is the event the shield must prevent.

use crate::rl::shield::{Kind, Shield};
use crate::rl::spec::{Observed, Task};
use crate::rl::tiles::{active, inputs, QFunction, Rng};
use crate::scene::Error;
use crate::traverse::{Features, Metrics, Period, Tally, Traverse, N_CONFIGS};
use std::collections::BTreeMap;

/// Options of one training run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainOptions {
    /// Episodes.
    pub episodes: u32,
    /// Seed of exploration and course draws.
    pub seed: u64,
    /// Which reward weighting (index into [`Task::rewards`]).
    pub reward: usize,
    /// Filter choices through the shield.
    pub shield: bool,
}

/// One training episode's summary.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeLog {
    /// The course variables' values (state order).
    pub course: Vec<f64>,
    /// Undiscounted return.
    pub ret: f64,
    /// The unsafe event that ended it.
    pub unsafe_event: Option<String>,
    /// Reached the course end.
    pub finished: bool,
    /// Simulated time, s.
    pub time: f64,
}

/// Shield bookkeeping (serialised as `train`'s `shield_stats`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct ShieldStats {
    /// Decisions taken.
    pub decisions: u64,
    /// Decisions where the agent's choice was replaced.
    pub interventions: u64,
    /// Decisions with no approved candidate (a fallback executed).
    pub fallbacks: u64,
    /// … of which executed the next step of a plan verified at an earlier decision.
    pub fallback_plan: u64,
    /// … of which executed the declared backup, unverified.
    pub fallback_backup: u64,
    /// Candidate checks (each one lookahead per instance).
    pub checks: u64,
    /// Executed configurations the shield had rejected in the same decision, fallbacks aside
    /// (the shield's contract: always 0).
    pub executed_rejected: u64,
    /// Unsafe outcomes of a period the shield had approved (the cautious simulator was wrong).
    #[serde(rename = "unsafe_after_approved")]
    pub unsafe_approved: u64,
    /// Unsafe outcomes of a fallback period (no configuration was judged safe).
    #[serde(rename = "unsafe_after_fallback")]
    pub unsafe_fallback: u64,
}

/// The result of training.
#[derive(Debug, Clone)]
pub struct Trained {
    /// The learned Q-function.
    pub q: QFunction,
    /// Per-episode logs.
    pub episodes: Vec<EpisodeLog>,
    /// Unsafe outcomes executed during learning.
    pub unsafe_events: u32,
    /// Their reasons with counts.
    pub reasons: BTreeMap<String, u32>,
    /// Shield bookkeeping (zeros with the shield off).
    pub shield: ShieldStats,
}

/// The observables after a period (`last`), or at the start (`None`).
fn observe(f: &Features, last: Option<&Period>, changed: bool, danger: bool) -> Observed {
    let speed = last.map_or(0.0, |p| if p.duration > 0.0 { p.progress / p.duration } else { 0.0 });
    [
        f.pitch,
        last.map_or(0.0, |p| p.mean_abs_pitch),
        f.roll,
        speed,
        if changed { 1.0 } else { 0.0 },
        last.map_or(0.0, |p| p.roughness),
        if danger { 1.0 } else { 0.0 },
        f.rise(),
        f.drop(),
        f.config as f64,
    ]
}

/// Greedy preference order: configurations by damped Q, best first (ties: lower index).
fn preferences(q: &QFunction, tiles: &[usize; crate::rl::tiles::ACTIVE], current: usize, damping: f64) -> Vec<usize> {
    let mut v: Vec<(f64, usize)> = (0..N_CONFIGS).map(|a| (q.value(tiles, a) - if a == current { 0.0 } else { damping }, a)).collect();
    v.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
    v.into_iter().map(|(_, a)| a).collect()
}

/// A decision: the configuration executed, and whether it was a fallback. `pending` carries
/// what the shield verified beyond the previous decision of the same traversal.
fn decide(
    shield: Option<&Shield>,
    t: &Traverse,
    prefs: &[usize],
    pending: &mut Vec<usize>,
    stats: &mut ShieldStats,
) -> Result<(usize, bool), Error> {
    stats.decisions += 1;
    let first = prefs.first().copied().unwrap_or(0);
    let Some(shield) = shield else { return Ok((first, false)) };
    let choice = shield.choose(t, prefs, pending)?;
    pending.clone_from(&choice.next);
    match choice.kind {
        Kind::Approved => {}
        Kind::Plan => stats.fallback_plan += 1,
        Kind::Backup => stats.fallback_backup += 1,
    }
    stats.checks += (choice.rejected.len() + usize::from(!choice.fallback())) as u64;
    if choice.config != first {
        stats.interventions += 1;
    }
    if choice.fallback() {
        stats.fallbacks += 1;
    } else if choice.rejected.contains(&choice.config) {
        stats.executed_rejected += 1;
    }
    Ok((choice.config, choice.fallback()))
}

/// Count an unsafe period under the shield as approved or fallback.
fn count_unsafe(shielded: bool, fallback: bool, stats: &mut ShieldStats) {
    if shielded && fallback {
        stats.unsafe_fallback += 1;
    } else if shielded {
        stats.unsafe_approved += 1;
    }
}

/// Train a Q-function.
pub fn train(task: &Task, opts: &TrainOptions) -> Result<Trained, Error> {
    let mut rng = Rng::new(opts.seed);
    let mut q = QFunction::new(N_CONFIGS);
    let s = task.settings;
    let shield = opts.shield.then_some(&task.shield);
    let mut out = Trained {
        q: QFunction::new(N_CONFIGS),
        episodes: Vec::new(),
        unsafe_events: 0,
        reasons: BTreeMap::new(),
        shield: ShieldStats::default(),
    };
    for _ in 0..opts.episodes {
        let course = task.draw_course(|| rng.unit());
        let params = task.true_params(&course)?;
        let mut t = Traverse::new(&params, 0)?;
        let mut f = t.features()?;
        let mut obs = observe(&f, None, false, false);
        let mut pending = Vec::new();
        let mut log = EpisodeLog { course: course.clone(), ret: 0.0, unsafe_event: None, finished: false, time: 0.0 };
        loop {
            let tiles = active(&inputs(&f), f.config);
            let mut prefs = preferences(&q, &tiles, f.config, s.damping);
            if rng.unit() < s.epsilon {
                let pick = rng.below(N_CONFIGS);
                prefs.retain(|&a| a != pick);
                prefs.insert(0, pick);
            }
            let (c, fallback) = decide(shield, &t, &prefs, &mut pending, &mut out.shield)?;
            let changed = c != t.config();
            let period = t.period(c)?;
            let f2 = t.features()?;
            let obs2 = observe(&f2, Some(&period), changed, period.verdict.is_some());
            let r = task.reward(opts.reward, &task.state(&course, &obs), &task.state(&course, &obs2), c)?;
            log.ret += r;
            let end = period.verdict.is_some() || period.finished;
            let target = if end { r } else { r + s.gamma * q.max(&active(&inputs(&f2), f2.config)) };
            q.update(&tiles, c, target, s.alpha);
            if let Some(v) = period.verdict {
                count_unsafe(shield.is_some(), fallback, &mut out.shield);
                out.unsafe_events += 1;
                *out.reasons.entry(v.reason()).or_insert(0) += 1;
                log.unsafe_event = Some(v.reason());
            }
            log.finished = period.finished;
            if end {
                break;
            }
            f = f2;
            obs = obs2;
        }
        log.time = t.time();
        out.episodes.push(log);
    }
    out.q = q;
    Ok(out)
}

/// Who picks the configuration in an evaluation run.
#[derive(Debug, Clone, Copy)]
pub enum Controller<'a> {
    /// The learned Q-function, greedy (with the spec's damping).
    Learned(&'a QFunction),
    /// The spec's fixed rule (`policy { c = … }`).
    Rule,
}

/// One evaluation traversal.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The seed's metrics.
    pub metrics: Metrics,
    /// Per period: (time s, pitch rad, roll rad, configuration).
    pub trace: Vec<[f64; 4]>,
    /// Shield bookkeeping (zeros without a shield).
    pub shield: ShieldStats,
}

/// Drive one course (a state vector of course variables) with a controller, optionally shielded.
pub fn evaluate(task: &Task, course: &[f64], controller: Controller<'_>, shield: Option<&Shield>) -> Result<Evaluation, Error> {
    let params = task.true_params(course)?;
    let mut t = Traverse::new(&params, 0)?;
    let mut f = t.features()?;
    let mut obs = observe(&f, None, false, false);
    let mut tally = Tally::default();
    let mut trace = vec![[0.0, f.pitch, f.roll, f.config as f64]];
    let mut stats = ShieldStats::default();
    let mut pending = Vec::new();
    loop {
        let prefs = match controller {
            Controller::Learned(q) => preferences(q, &active(&inputs(&f), f.config), f.config, task.settings.damping),
            Controller::Rule => {
                let c = task
                    .rule(&task.state(course, &obs))?
                    .ok_or_else(|| Error::Unsupported("the spec has no `policy { c = … }` rule".into()))?;
                let mut v = vec![c];
                v.extend((0..N_CONFIGS).filter(|&a| a != c));
                v
            }
        };
        let (c, fallback) = decide(shield, &t, &prefs, &mut pending, &mut stats)?;
        let changed = c != t.config();
        let period = t.period(c)?;
        let f2 = t.features()?;
        trace.push([t.time(), f2.pitch, f2.roll, c as f64]);
        obs = observe(&f2, Some(&period), changed, period.verdict.is_some());
        f = f2;
        if period.verdict.is_some() {
            count_unsafe(shield.is_some(), fallback, &mut stats);
        }
        if tally.add(&period, changed) {
            break;
        }
    }
    Ok(Evaluation { metrics: tally.finish(t.time()), trace, shield: stats })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task() -> Task {
        let src = include_str!("../../../specs/traversability.safe")
            .replace("  obstacle_scale = scale\n", "  obstacle_scale = scale\n  course = 2\n");
        Task::from_model(&safespec_lang::check_source(&src).model.unwrap()).unwrap()
    }

    #[test]
    fn training_is_deterministic_and_shielded_choices_are_approved() {
        let t = task();
        let opts = TrainOptions { episodes: 2, seed: 7, reward: 0, shield: true };
        let (a, b) = (train(&t, &opts).unwrap(), train(&t, &opts).unwrap());
        assert_eq!(a.q, b.q);
        assert_eq!(a.episodes, b.episodes);
        assert_eq!(a.shield.executed_rejected, 0);
        assert_eq!(a.unsafe_events as u64, a.shield.unsafe_approved + a.shield.unsafe_fallback);
    }

    #[test]
    fn every_executed_shielded_choice_passes_an_independent_recheck() {
        // Replay a shielded evaluation by hand: at each decision the executed configuration is
        // re-judged by a fresh `is_safe` call (same world, same shield).
        let t = task();
        let q = QFunction::new(N_CONFIGS);
        let params = t.true_params(&t.heldout[0]).unwrap();
        let mut tr = Traverse::new(&params, 0).unwrap();
        let mut stats = ShieldStats::default();
        let mut pending = Vec::new();
        for _ in 0..6 {
            let f = tr.features().unwrap();
            let prefs = preferences(&q, &active(&inputs(&f), f.config), f.config, 0.0);
            let (c, fallback) = decide(Some(&t.shield), &tr, &prefs, &mut pending, &mut stats).unwrap();
            assert!(fallback || t.shield.is_safe(&tr, c).unwrap());
            if tr.period(c).unwrap().finished {
                break;
            }
        }
    }
}
