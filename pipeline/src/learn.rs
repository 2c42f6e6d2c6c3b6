//! `learn`: the seed's Algorithm 1 — learn the safety function from real drives plus
//! cautious-ensemble simulations — with a typed report of every iteration's held-out figures.
//! The loop itself lives in `safespec_learn::algorithm`.

use crate::error::{Error, Result};
use crate::names::Confusion;
use crate::names::{named, Named};
use crate::simulator::simulator_for;
use crate::spec::Spec;
use safespec_learn::algorithm::{feature_names, DriveMode, Learner, LoopReport, Settings};
use safespec_learn::{real, KernelChoice, LearnError};
use serde::Serialize;

/// Overrides of the spec's learning settings (the command line's options); `None` keeps the
/// spec's value.
#[derive(Debug, Clone, Default)]
pub struct LearnOptions {
    /// Loop iterations after S0.
    pub iterations: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Held-out grid points per axis.
    pub grid: Option<usize>,
    /// Random candidate policies per iteration.
    pub candidates: Option<usize>,
    /// Perturbations per new real point.
    pub perturb: Option<usize>,
    /// Points of a sweep drive.
    pub sweep_points: Option<usize>,
    /// Points judged per falsification round.
    pub falsify: Option<usize>,
    /// Perturbation half-widths, `NAME=VALUE` (each item may hold several, comma-separated).
    pub radius: Vec<String>,
    /// Standardise features by the training data's ranges instead of the spec's.
    pub data_scaling: bool,
    /// RBF width on standardised features.
    pub gamma: Option<f64>,
    /// Calibration fraction.
    pub calibration: Option<f64>,
    /// Threshold margin k.
    pub margin_k: Option<usize>,
    /// Threshold margin factor.
    pub margin_factor: Option<f64>,
    /// Simulate perturbations of the operator's points before S0.
    pub initial_sim: bool,
    /// Use the spec's declared `safe` regions as known-safe training points.
    pub regions: bool,
}

/// The settings of a learning run: the spec's, with `opts` applied.
pub fn settings(spec: &Spec, opts: &LearnOptions) -> Result<Settings> {
    let model = &spec.model;
    let mut s = Settings::from_model(model, opts.iterations, opts.seed).map_err(|e| Error::input(format!("{}: {e}", spec.file)))?;
    if let Some(g) = opts.grid {
        s.grid = g;
    }
    if let Some(c) = opts.candidates {
        s.candidates = c;
    }
    if let Some(p) = opts.perturb {
        s.perturb_count = p;
    }
    if let Some(p) = opts.sweep_points {
        s.sweep_points = p;
    }
    if let Some(f) = opts.falsify {
        s.falsify_budget = f;
    }
    s.initial_sim = opts.initial_sim;
    if opts.data_scaling {
        s.train.scaling = None;
    }
    if let Some(g) = opts.gamma {
        s.train.kernel = KernelChoice::Rbf(Some(g));
    }
    if let Some(c) = opts.calibration {
        s.train.calibration = c;
    }
    if let Some(k) = opts.margin_k {
        s.train.margin.k = k;
    }
    if let Some(f) = opts.margin_factor {
        s.train.margin.factor = f;
    }
    let names = feature_names(model);
    for item in opts.radius.iter().flat_map(|r| r.split(',')) {
        let (n, v) = item.split_once('=').ok_or_else(|| Error::input(format!("--radius `{item}`: expected NAME=VALUE")))?;
        let k = names
            .iter()
            .position(|x| x == n.trim())
            .ok_or_else(|| Error::input(format!("--radius: unknown variable `{}` (the spec's: {})", n.trim(), names.join(", "))))?;
        let v: f64 = v
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| Error::input(format!("--radius `{item}`: the value must be a finite number ≥ 0")))?;
        if let Some(slot) = s.radius.get_mut(k) {
            *slot = v;
        }
    }
    Ok(s)
}

/// The policy driven in an iteration.
#[derive(Debug, Clone, Serialize)]
pub struct DriveReport {
    /// θ.
    pub theta: Named,
    /// Its objective.
    pub objective: f64,
    /// How far it got.
    pub reach: f64,
    /// Points visited.
    pub visited: usize,
    /// Unsafe states hit on the real system.
    pub real_violations: usize,
}

/// One model's figures.
#[derive(Debug, Clone, Serialize)]
pub struct IterationFigures {
    /// 0 for S0.
    pub iteration: usize,
    /// The confusion counts and rates (positive = unsafe).
    #[serde(flatten)]
    pub confusion: Confusion,
    /// 95 % bound on the held-out FN rate.
    pub heldout_fn_rate_bound_95: Option<f64>,
    /// Training points.
    pub n_train: usize,
    /// Support vectors.
    pub n_support: usize,
    /// Kernel centres.
    pub n_centres: usize,
    /// Real points.
    pub x_real: usize,
    /// Simulated safe points.
    pub x_sim_safe: usize,
    /// Simulated unsafe points.
    pub x_sim_unsafe: usize,
    /// Safe points pruned.
    pub pruned_safe: usize,
    /// Unsafe points pruned.
    pub pruned_unsafe: usize,
    /// Points falsification added this iteration.
    pub falsified: usize,
    /// Points falsification added so far.
    pub falsified_total: usize,
    /// Training false negatives.
    pub train_fn: usize,
    /// The threshold.
    pub threshold: f64,
    /// Simulations run.
    pub simulations: usize,
    /// The policy driven (`null` for S0).
    pub policy: Option<DriveReport>,
}

/// The learning settings as reported.
#[derive(Debug, Clone, Serialize)]
pub struct SettingsReport {
    /// Iterations.
    pub iterations: usize,
    /// Candidates.
    pub candidates: usize,
    /// Perturbations per point.
    pub perturb: usize,
    /// Perturbation half-widths.
    pub radius: Named,
    /// Exclusion radius.
    pub exclusion_radius: f64,
    /// Sweep points.
    pub sweep_points: usize,
    /// Horizon.
    pub horizon: usize,
    /// Falsification budget.
    pub falsify: usize,
    /// Falsification rounds.
    pub falsify_rounds: usize,
    /// Initial simulation.
    pub initial_sim: bool,
}

/// The held-out set.
#[derive(Debug, Clone, Serialize)]
pub struct HeldoutReport {
    /// Points per axis.
    pub grid: usize,
    /// Points.
    pub n: usize,
    /// Unsafe points.
    pub n_unsafe: usize,
}

/// The last model's figures.
#[derive(Debug, Clone, Serialize)]
pub struct FinalFigures {
    /// Held-out false negatives.
    #[serde(rename = "fn")]
    pub false_negatives: usize,
    /// Held-out accuracy.
    pub accuracy: f64,
    /// Held-out precision.
    pub precision: Option<f64>,
}

/// What `learn` reports (byte-identical for the same inputs and seed: no timing in it).
#[derive(Debug, Clone, Serialize)]
pub struct LearnReport {
    /// The spec's name.
    pub spec: String,
    /// Feature names.
    pub features: Vec<String>,
    /// How policies are driven.
    pub drive: DriveMode,
    /// The seed.
    pub seed: u64,
    /// The settings.
    pub settings: SettingsReport,
    /// The held-out set.
    pub heldout: HeldoutReport,
    /// Known-safe training points taken from the declared `safe` regions (`--regions`; 0
    /// without). Declared `critical` regions are not used: a critical state does not say
    /// which of its actions is unsafe.
    pub declared_safe_points: usize,
    /// Every model.
    pub iterations: Vec<IterationFigures>,
    /// The last model.
    #[serde(rename = "final")]
    pub final_figures: Option<FinalFigures>,
    /// The scenario certificate of each simulated "safe" label (ε, β, N), when the spec
    /// declares `verdict scenario …`; absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub certificate: Option<safespec_lang::model::Certificate>,
}

impl LearnReport {
    /// The report of `r` run with settings `s` on the spec named `spec`.
    pub fn new(spec: &str, r: &LoopReport, s: &Settings) -> Self {
        let iterations = r
            .iterations
            .iter()
            .map(|it| {
                let e = &it.heldout;
                IterationFigures {
                    iteration: it.iteration,
                    confusion: Confusion::from(e),
                    heldout_fn_rate_bound_95: e.fn_rate_bound_95,
                    n_train: it.n_train,
                    n_support: it.n_support,
                    n_centres: it.n_centres,
                    x_real: it.sizes.real,
                    x_sim_safe: it.sizes.sim_safe,
                    x_sim_unsafe: it.sizes.sim_unsafe,
                    pruned_safe: it.sizes.pruned_safe,
                    pruned_unsafe: it.sizes.pruned_unsafe,
                    falsified: it.falsified,
                    falsified_total: it.falsified_total,
                    train_fn: it.train_fn,
                    threshold: it.threshold,
                    simulations: it.simulations,
                    policy: it.policy.as_ref().map(|p| DriveReport {
                        theta: p.theta.iter().map(|(n, v)| (n.clone(), *v)).collect(),
                        objective: p.objective,
                        reach: p.reach,
                        visited: p.visited.len(),
                        real_violations: p.real_violations,
                    }),
                }
            })
            .collect();
        LearnReport {
            certificate: None,
            spec: spec.to_string(),
            features: r.features.clone(),
            drive: r.mode,
            seed: s.seed,
            settings: SettingsReport {
                iterations: s.iterations,
                candidates: s.candidates,
                perturb: s.perturb_count,
                radius: named(&r.features, &s.radius),
                exclusion_radius: s.exclusion_radius,
                sweep_points: s.sweep_points,
                horizon: s.horizon,
                falsify: s.falsify_budget,
                falsify_rounds: s.falsify_rounds,
                initial_sim: s.initial_sim,
            },
            heldout: HeldoutReport { grid: s.grid, n: r.heldout.len(), n_unsafe: r.heldout.n_unsafe() },
            declared_safe_points: s.known_safe.len(),
            iterations,
            final_figures: r.iterations.last().map(|it| FinalFigures {
                false_negatives: it.heldout.fn_,
                accuracy: it.heldout.accuracy,
                precision: it.heldout.precision,
            }),
        }
    }
}

/// A learning run's outcome: the report and the loop's own report (models, data, snapshots
/// for the picture).
#[derive(Debug, Clone)]
pub struct Learned {
    /// The report.
    pub report: LearnReport,
    /// The loop's report.
    pub raw: LoopReport,
}

impl Learned {
    /// Whether a model has a held-out false negative or a real drive hit an unsafe state.
    pub fn violated(&self) -> bool {
        self.raw.iterations.iter().any(|it| it.heldout.fn_ > 0 || it.policy.as_ref().is_some_and(|p| p.real_violations > 0))
    }
}

/// Run Algorithm 1 on `spec` (continuous) from the operator trajectories in `real_path`
/// (CSV, `-` for standard input); `progress` receives one line per step.
pub fn learn(spec: &Spec, real_path: &str, opts: &LearnOptions, progress: &mut dyn FnMut(&str)) -> Result<Learned> {
    let model = &spec.model;
    let sim = simulator_for(model)?;
    let mut settings = settings(spec, opts)?;
    if opts.regions {
        settings.known_safe = crate::regions::known_safe_points(spec)?;
    }
    let learner = Learner::new(model, sim.as_ref(), settings.extra_starts).map_err(|e| Error::input(format!("{}: {e}", spec.file)))?;
    let text = crate::io::read_text(real_path)?;
    let (lo, hi) = learner.feature_box();
    let operator = real::parse(&text, learner.features(), lo, hi).map_err(|e| match e {
        LearnError::Csv { line, message } => Error::input(format!("{real_path}:{line}: {message}")),
        other => Error::input(format!("{real_path}: {other}")),
    })?;
    let raw = learner.run(&operator, &settings, progress).map_err(|e| Error::input(e.to_string()))?;
    let mut report = LearnReport::new(&model.name, &raw, &settings);
    report.certificate = model.ensemble.scenario.map(|s| s.certificate(usize::try_from(s.instances).unwrap_or(usize::MAX)));
    Ok(Learned { report, raw })
}
