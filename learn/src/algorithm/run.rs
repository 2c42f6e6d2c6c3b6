//! The loop itself ([`Learner::run`]): train `S_0`, then drive, simulate, train and falsify
//! once per iteration.

use super::{Drive, IterationReport, Learner, LoopError, LoopReport, Settings, Snapshot};
use crate::dataset::{self, TrainingSet};
use crate::real::RealData;
use crate::{evaluate, train, Labelled, Trained};
use safespec_compiler::rng::SplitMix64;

impl Learner<'_> {
    /// perturbations only, so far counterexamples do not squeeze the region of interest.
    fn fit(
        &self,
        real: &[Vec<f64>],
        sim: &[(Vec<f64>, bool)],
        cex: &[Vec<f64>],
        settings: &Settings,
    ) -> Result<(Trained, TrainingSet), LoopError> {
        let ones = vec![1.0; self.features.len()];
        let all: Vec<(Vec<f64>, bool)> = sim.iter().cloned().chain(cex.iter().map(|x| (x.clone(), true))).collect();
        let t = dataset::build(self.features.clone(), real, &all, &ones, settings.exclusion_radius)?;
        let mut cfg = settings.train.clone();
        if cfg.scaling.is_none() {
            let local = Labelled {
                features: self.features.clone(),
                x: real.iter().chain(sim.iter().map(|(x, _)| x)).cloned().collect(),
                ..Labelled::default()
            };
            cfg.scaling = Some(crate::data_scaling(&local, self.features.len()));
        }
        let trained = train(&t.data, &cfg)?;
        Ok((trained, t))
    }

    /// Run the loop from the operator's data. `progress` receives one line per step.
    pub fn run(&self, operator: &RealData, settings: &Settings, progress: &mut dyn FnMut(&str)) -> Result<LoopReport, LoopError> {
        if operator.points.iter().any(|p| p.len() != self.features.len()) {
            return Err(LoopError::Unsupported("operator points do not match the spec's features".into()));
        }
        progress(&format!("held-out grid {0}^{1} labelled by the true-parameter simulator", settings.grid, self.features.len()));
        let heldout = self.heldout(settings.grid)?;
        let mut groups: Vec<(String, Vec<Vec<f64>>)> = Vec::new();
        for (p, t) in operator.points.iter().zip(&operator.trajectory) {
            match groups.iter_mut().find(|g| &g.0 == t) {
                Some(g) => g.1.push(p.clone()),
                None => groups.push((t.clone(), vec![p.clone()])),
            }
        }
        let operator_lines: Vec<Vec<Vec<f64>>> = groups.into_iter().map(|g| g.1).collect();
        let mut real: Vec<Vec<f64>> = Vec::new();
        for p in &operator.points {
            if !real.contains(p) {
                real.push(p.clone());
            }
        }
        let mut sim: Vec<(Vec<f64>, bool)> = Vec::new();
        let mut cex: Vec<Vec<f64>> = Vec::new();
        let mut simulations = 0;
        if settings.initial_sim {
            progress(&format!("S0: simulating {} perturbations of {} operator points", real.len() * settings.perturb_count, real.len()));
            sim = self.simulate_around(&real, settings, settings.seed)?;
            simulations += sim.len();
        }
        if !settings.known_safe.is_empty() {
            progress(&format!("declared safe regions: {} known-safe training points", settings.known_safe.len()));
            sim.extend(settings.known_safe.iter().map(|x| (x.clone(), false)));
        }
        let mut iterations = Vec::new();
        let mut snapshots = Vec::new();
        let mut falsified_total = 0;
        let mut theta: Vec<f64> = self.policy.theta.iter().map(|(_, v)| *v).collect();
        let mut rng = SplitMix64::new(settings.seed, 0xA160);
        for i in 0..=settings.iterations {
            let mut drive = None;
            let mut trajectory = Vec::new();
            if let Some(prev) = snapshots.last().map(|s: &Snapshot| s.model.clone()) {
                match self.choose(&prev, &theta, &real, settings, &mut rng) {
                    Some((t, reach, j)) => {
                        let (visited, violations) = self.drive(&t, &prev, settings);
                        let fresh: Vec<Vec<f64>> = visited.iter().filter(|p| !real.contains(p)).cloned().collect();
                        progress(&format!(
                            "S{i}: policy θ = {:?} (reach {reach:.2}, J {j:.4}): {} points driven, {} new, {violations} real violations; simulating {} perturbations",
                            t,
                            visited.len(),
                            fresh.len(),
                            fresh.len() * settings.perturb_count
                        ));
                        let extra = self.simulate_around(&fresh, settings, settings.seed.wrapping_add(i as u64))?;
                        simulations += extra.len();
                        sim.extend(extra);
                        real.extend(fresh);
                        trajectory.clone_from(&visited);
                        let names = self.policy.theta.iter().map(|(n, _)| n.clone());
                        drive = Some(Drive {
                            theta: names.zip(t.iter().copied()).collect(),
                            objective: j,
                            reach,
                            visited,
                            real_violations: violations,
                        });
                        theta = t;
                    }
                    None => progress(&format!("S{i}: no candidate policy is safe under S{}: no drive", i - 1)),
                }
            }
            let (mut trained, mut set) = self.fit(&real, &sim, &cex, settings)?;
            let mut falsified = 0;
            for round in 0..settings.falsify_rounds {
                let seed = settings.seed.wrapping_mul(31).wrapping_add((i * 7 + round) as u64);
                let (found, calls) = self.falsify(&trained.model, &real, &set.data, settings, seed)?;
                simulations += calls;
                if found.is_empty() {
                    break;
                }
                falsified += found.len();
                cex.extend(found);
                (trained, set) = self.fit(&real, &sim, &cex, settings)?;
            }
            falsified_total += falsified;
            let heldout_eval = evaluate(&trained.model, &heldout)?;
            progress(&format!(
                "S{i}: trained on {} points ({} real), {} support vectors, {falsified} falsified; held-out FN {} FP {} accuracy {:.3} precision {}",
                set.sizes.total,
                set.sizes.real,
                trained.report.n_support,
                heldout_eval.fn_,
                heldout_eval.fp,
                heldout_eval.accuracy,
                heldout_eval.precision.map_or_else(|| "-".into(), |p| format!("{p:.3}"))
            ));
            iterations.push(IterationReport {
                iteration: i,
                policy: drive,
                heldout: heldout_eval,
                n_train: trained.report.n_train + trained.report.n_calibration,
                n_support: trained.report.n_support,
                n_centres: trained.report.n_centres,
                sizes: set.sizes,
                falsified,
                falsified_total,
                train_fn: trained.report.train_fn,
                threshold: trained.model.threshold(),
                simulations,
            });
            simulations = 0;
            snapshots.push(Snapshot {
                model: trained.model,
                data: set.data,
                n_real: set.sizes.real,
                trajectory,
                operator: operator_lines.clone(),
            });
        }
        Ok(LoopReport {
            features: self.features.clone(),
            lo: self.lo.clone(),
            hi: self.hi.clone(),
            mode: self.mode,
            heldout,
            iterations,
            snapshots,
        })
    }
}
