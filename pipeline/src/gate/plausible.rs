//! The plausible parameter box, re-derived: an artifact's box must lie inside the spec's declared
//! box, and it may be narrower only when the observations that justify it are given to the gate
//! (their SHA-256 recorded in the artifact's provenance) and re-pruning them with the spec's own
//! pruning gives a box the artifact's contains. Anything else is
//! [`Error::PlausibleUnjustified`] (`safespec::E0516`, exit 2): a box that excludes part of the
//! plausible set makes every proof over it meaningless, so it is refused, not "violated".

use super::Observations;
use crate::error::{Error, Result};
use crate::names::{box_text_exact, VarNames};
use crate::spec::Spec;
use safespec_compiler::ensemble::model_bounds;
use safespec_compiler::expr::Interval;
use safespec_compiler::observe;
use safespec_compiler::sim::Simulator;
use safespec_runtime::artifact::{sha256_hex, Artifact};

/// The provenance role of an observation file.
pub const OBSERVATIONS_ROLE: &str = "observations";

/// The plausible set the gate checks against.
#[derive(Debug, Clone)]
pub(crate) struct Plausible {
    /// The artifact's box (checked to contain every parameter the spec and the observations
    /// leave plausible).
    pub bounds: Vec<Interval>,
    /// The instances pruning kept, when the artifact's box is exactly the re-pruned one
    /// (compile then used those instances); `None`: sample the spec's instances in `bounds`.
    pub instances: Option<Vec<Vec<f64>>>,
    /// How the box was justified.
    pub note: String,
}

/// `[lo, hi]` widened by a few ulps on each side: the outward rounding of box comparisons.
fn outward(i: Interval) -> (f64, f64) {
    let pad = |v: f64| 4.0 * f64::EPSILON * v.abs() + f64::MIN_POSITIVE;
    (i.lo - pad(i.lo), i.hi + pad(i.hi))
}

/// Whether `inner` lies in `outer` rounded outward.
pub(crate) fn inside(inner: Interval, outer: Interval) -> bool {
    let (lo, hi) = outward(outer);
    inner.lo >= lo && inner.hi <= hi
}

/// Re-derive the plausible box of a continuous artifact (see the module doc).
pub(crate) fn plausible(spec: &Spec, sim: &dyn Simulator, path: &str, art: &Artifact, obs: Option<&Observations>) -> Result<Plausible> {
    let model = &spec.model;
    let names = VarNames::of(model).params;
    let got: Vec<&str> = art.plausible.iter().map(|r| r.name.as_str()).collect();
    if got != names.iter().map(String::as_str).collect::<Vec<_>>() {
        return Err(Error::ArtifactMismatch {
            path: path.into(),
            what: format!("its plausible box names the parameters ({}), the spec declares ({})", got.join(", "), names.join(", ")),
        });
    }
    let declared = model_bounds(model);
    let bounds: Vec<Interval> = art.plausible.iter().map(|r| Interval::new(r.lo, r.hi)).collect();
    let outside = bounds.iter().zip(&declared).any(|(b, d)| !inside(*b, *d));
    if outside {
        return Err(Error::PlausibleUnjustified {
            path: path.into(),
            what: format!("its box {} is not inside the declared {}", box_text_exact(&names, &bounds), box_text_exact(&names, &declared)),
            help: "the plausible box can only narrow the spec's declared parameter ranges; recompile the artifact".into(),
        });
    }
    let narrowed = bounds.iter().zip(&declared).any(|(b, d)| b.lo > d.lo || b.hi < d.hi);
    let recorded: Vec<&safespec_runtime::artifact::DataRef> = art.provenance.data.iter().filter(|d| d.role == OBSERVATIONS_ROLE).collect();
    let recorded_text = || {
        if recorded.is_empty() {
            "the artifact records no observation file".to_string()
        } else {
            recorded.iter().map(|d| format!("`{}` (sha256 {})", d.file, d.sha256)).collect::<Vec<_>>().join(", ")
        }
    };
    let Some(obs) = obs else {
        if narrowed {
            return Err(Error::PlausibleUnjustified {
                path: path.into(),
                what: format!(
                    "its box {} is narrower than the declared {} and no observations were given; recorded: {}",
                    box_text_exact(&names, &bounds),
                    box_text_exact(&names, &declared),
                    recorded_text()
                ),
                help: "pass the observations it was pruned with: `safespec verify SPEC --artifact A --observations FILE` (`run --out DIR` writes DIR/observations.csv)"
                    .into(),
            });
        }
        return Ok(Plausible { bounds, instances: None, note: "the declared parameter box".into() });
    };
    let sha = sha256_hex(&obs.bytes);
    if !recorded.iter().any(|d| d.sha256 == sha) {
        return Err(Error::PlausibleUnjustified {
            path: path.into(),
            what: format!("the observations `{}` hash to {sha}; recorded: {}", obs.file, recorded_text()),
            help: "give the gate the exact observation file the artifact was compiled with".into(),
        });
    }
    let text = crate::io::utf8(&obs.file, &obs.bytes)?;
    let parsed =
        observe::parse_observations(text, &obs.file, sim.state_names(), sim.action_names()).map_err(|e| Error::input(e.to_string()))?;
    let pruned = observe::prune(sim, model, &declared, &parsed).map_err(|e| Error::input(format!("{}: {e}", obs.file)))?;
    let contains = bounds.iter().zip(&pruned.bounds).all(|(b, p)| b.lo <= p.lo && b.hi >= p.hi);
    if !contains {
        return Err(Error::PlausibleUnjustified {
            path: path.into(),
            what: format!(
                "re-pruning the {} observations of `{}` gives {}, and the artifact's box {} excludes part of it",
                parsed.len(),
                obs.file,
                box_text_exact(&names, &pruned.bounds),
                box_text_exact(&names, &bounds)
            ),
            help: "recompile the artifact with these observations (`safespec compile SPEC --observations FILE`)".into(),
        });
    }
    let exact = bounds == pruned.bounds;
    let note = format!("re-pruned from {} observations in `{}` (sha256 {sha})", parsed.len(), obs.file);
    Ok(Plausible { bounds, instances: exact.then_some(pruned.instances), note })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_tolerates_only_a_few_ulps_outward() {
        let d = Interval::new(0.5, 10.0);
        assert!(inside(Interval::new(0.5, 10.0), d));
        assert!(inside(Interval::new(1.0, 2.0), d));
        assert!(inside(Interval::new(0.5 - 1e-16, 10.0 + 1e-15), d));
        assert!(!inside(Interval::new(0.49, 10.0), d));
        assert!(!inside(Interval::new(0.5, 10.0 + 1e-9), d));
    }
}
