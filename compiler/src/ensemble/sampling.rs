//! Parameter instances from the spec's per-parameter sampling.
//!
//! Each parameter's sampling is either *finite* (`corners`: both ends; `grid N`: N evenly spaced
//! values including both ends, the midpoint for N = 1) or *space-filling* (`latin N`, `sobol N`).
//! Finite axes combine as a Cartesian product. All `latin` axes form one joint Latin-hypercube
//! design with N = the largest N among them, all `sobol` axes one joint Sobol design likewise;
//! these designs are then combined with the finite product. The first parameter varies slowest.
//! Everything is deterministic for a seed: Latin designs draw from [`SplitMix64`], Sobol points
//! get a seeded digital shift (which keeps their stratification).

use crate::expr::Interval;
use crate::rng::SplitMix64;
use safespec_lang::model::Sampling;

/// The largest number of instances an ensemble may have.
pub const MAX_INSTANCES: usize = 1 << 20;

/// Joe–Kuo direction numbers (new-joe-kuo-6.21201), dimensions 2..=10: `(s, a, m_1..m_s)`.
/// Dimension 1 is the van der Corput sequence.
const JOE_KUO: [(u32, u32, &[u32]); 9] = [
    (1, 0, &[1]),
    (2, 1, &[1, 3]),
    (3, 1, &[1, 3, 1]),
    (3, 2, &[1, 1, 1]),
    (4, 1, &[1, 1, 3, 3]),
    (4, 4, &[1, 3, 5, 13]),
    (5, 2, &[1, 1, 5, 5, 17]),
    (5, 4, &[1, 1, 5, 5, 5]),
    (5, 7, &[1, 1, 7, 11, 19]),
];

/// The most Sobol dimensions supported by the built-in table.
pub const SOBOL_MAX_DIMS: usize = JOE_KUO.len() + 1;

const BITS: u32 = 32;

/// Direction numbers `v_1..v_32` (scaled by 2^32) of Sobol dimension `d` (0-based).
fn directions(d: usize) -> Option<[u32; BITS as usize]> {
    let mut v = [0u32; BITS as usize];
    if d == 0 {
        for (i, x) in v.iter_mut().enumerate() {
            *x = 1u32 << (BITS as usize - 1 - i);
        }
        return Some(v);
    }
    let (s, a, m) = JOE_KUO.get(d - 1)?;
    let s = *s as usize;
    for i in 0..BITS as usize {
        let val = if i < s {
            m.get(i).copied().unwrap_or(1) << (BITS as usize - 1 - i)
        } else {
            let prev = v.get(i - s).copied().unwrap_or(0);
            let mut x = prev ^ (prev >> s);
            for k in 1..s {
                if (a >> (s - 1 - k)) & 1 == 1 {
                    x ^= v.get(i - k).copied().unwrap_or(0);
                }
            }
            x
        };
        if let Some(slot) = v.get_mut(i) {
            *slot = val;
        }
    }
    Some(v)
}

/// The first `n` points of the `dims`-dimensional Sobol sequence in `[0, 1)^dims` (point 0 is
/// the origin), each coordinate XOR-shifted by a seeded 32-bit value. `None` when `dims`
/// exceeds [`SOBOL_MAX_DIMS`].
pub fn sobol(n: usize, dims: usize, seed: u64) -> Option<Vec<Vec<f64>>> {
    let dirs: Option<Vec<_>> = (0..dims).map(directions).collect();
    let dirs = dirs?;
    let mut rng = SplitMix64::new(seed, 0x50B0);
    let shift: Vec<u32> = (0..dims).map(|_| (rng.next_u64() >> 32) as u32).collect();
    let scale = 1.0 / 4_294_967_296.0;
    Some(
        (0..n)
            .map(|k| {
                dirs.iter()
                    .zip(shift.iter())
                    .map(|(v, s)| {
                        let mut x = 0u32;
                        for (bit, dv) in v.iter().enumerate() {
                            if (k >> bit) & 1 == 1 {
                                x ^= dv;
                            }
                        }
                        f64::from(x ^ s) * scale
                    })
                    .collect()
            })
            .collect(),
    )
}

/// Why instances could not be generated.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SamplingError {
    /// The product of the per-parameter counts is too large.
    #[error("the sampling would create {0} instances (at most {MAX_INSTANCES} are allowed)")]
    TooMany(u128),
    /// Too many parameters use `sobol`.
    #[error("at most {SOBOL_MAX_DIMS} parameters can use `sobol` sampling")]
    SobolDims,
    /// Sampling and parameter lists differ in length.
    #[error("{0} sampling entries for {1} parameters")]
    Mismatch(usize, usize),
}

fn lerp(b: &Interval, t: f64) -> f64 {
    (b.lo + t * (b.hi - b.lo)).clamp(b.lo, b.hi)
}

fn finite_axis(s: Sampling, b: &Interval) -> Option<Vec<f64>> {
    let mut v = match s {
        Sampling::Corners => vec![b.lo, b.hi],
        Sampling::Grid(0 | 1) => vec![b.mid()],
        Sampling::Grid(n) => (0..n).map(|k| if k + 1 == n { b.hi } else { lerp(b, f64::from(k) / f64::from(n - 1)) }).collect(),
        Sampling::Latin(_) | Sampling::Sobol(_) => return None,
    };
    v.dedup();
    Some(v)
}

/// The instances of a model's ensemble over `bounds`: with a scenario certificate
/// ([`safespec_lang::model::Ensemble::scenario`]) its N i.i.d. uniform draws from the box
/// ([`scenario_instances`]), otherwise the per-parameter sampling ([`instances`]).
pub fn model_instances(ens: &safespec_lang::model::Ensemble, bounds: &[Interval]) -> Result<Vec<Vec<f64>>, SamplingError> {
    match &ens.scenario {
        Some(s) => scenario_instances(s.instances, bounds, ens.seed),
        None => instances(&ens.sampling, bounds, ens.seed),
    }
}

/// `n` instances drawn i.i.d. uniformly from the box `bounds` (each coordinate independently
/// uniform on its interval; a point interval gives its value), deterministic for `seed`.
pub fn scenario_instances(n: u64, bounds: &[Interval], seed: u64) -> Result<Vec<Vec<f64>>, SamplingError> {
    if n > MAX_INSTANCES as u64 {
        return Err(SamplingError::TooMany(u128::from(n)));
    }
    let mut rng = SplitMix64::new(seed, 0x5CE2_A410);
    Ok((0..n).map(|_| bounds.iter().map(|b| lerp(b, rng.next_f64())).collect()).collect())
}

/// Instances (one parameter vector each) for `sampling` over the box `bounds`.
pub fn instances(sampling: &[Sampling], bounds: &[Interval], seed: u64) -> Result<Vec<Vec<f64>>, SamplingError> {
    if sampling.len() != bounds.len() {
        return Err(SamplingError::Mismatch(sampling.len(), bounds.len()));
    }
    // Axis groups: each is a list of (parameter indices, points over those indices).
    let mut groups: Vec<(Vec<usize>, Vec<Vec<f64>>)> = Vec::new();
    let mut latin: Vec<usize> = Vec::new();
    let mut sob: Vec<usize> = Vec::new();
    let (mut n_latin, mut n_sobol) = (0u32, 0u32);
    for (i, (s, b)) in sampling.iter().zip(bounds).enumerate() {
        match s {
            Sampling::Latin(n) => {
                latin.push(i);
                n_latin = n_latin.max(*n).max(1);
            }
            Sampling::Sobol(n) => {
                sob.push(i);
                n_sobol = n_sobol.max(*n).max(1);
            }
            Sampling::Grid(n) if *n as usize > MAX_INSTANCES => return Err(SamplingError::TooMany(u128::from(*n))),
            _ => {
                // At most MAX_INSTANCES points per axis (checked above, before allocating).
                let pts = finite_axis(*s, b).unwrap_or_default();
                groups.push((vec![i], pts.into_iter().map(|v| vec![v]).collect()));
            }
        }
    }
    let count: u128 = groups.iter().map(|g| g.1.len() as u128).product::<u128>()
        * u128::from(if latin.is_empty() { 1 } else { n_latin })
        * u128::from(if sob.is_empty() { 1 } else { n_sobol });
    if count > MAX_INSTANCES as u128 {
        return Err(SamplingError::TooMany(count));
    }
    if !latin.is_empty() {
        let n = n_latin as usize;
        let mut rng = SplitMix64::new(seed, 0x1A71);
        let mut pts = vec![Vec::with_capacity(latin.len()); n];
        for &i in &latin {
            let b = bounds.get(i).copied().unwrap_or(Interval::point(0.0));
            let mut perm: Vec<usize> = (0..n).collect();
            rng.shuffle(&mut perm);
            for (p, stratum) in pts.iter_mut().zip(perm) {
                #[expect(clippy::cast_precision_loss, reason = "instance counts are small")]
                let t = (stratum as f64 + rng.next_f64()) / n as f64;
                p.push(lerp(&b, t));
            }
        }
        groups.push((latin.clone(), pts));
    }
    if !sob.is_empty() {
        let raw = sobol(n_sobol as usize, sob.len(), seed).ok_or(SamplingError::SobolDims)?;
        let pts = raw
            .into_iter()
            .map(|u| sob.iter().zip(u).map(|(&i, t)| lerp(&bounds.get(i).copied().unwrap_or(Interval::point(0.0)), t)).collect())
            .collect();
        groups.push((sob.clone(), pts));
    }
    // Order groups by their first parameter so that the first parameter varies slowest.
    groups.sort_by_key(|g| g.0.first().copied().unwrap_or(0));
    let mut out: Vec<Vec<f64>> = vec![vec![0.0; bounds.len()]];
    for (idx, pts) in &groups {
        let mut next = Vec::with_capacity(out.len() * pts.len());
        for base in &out {
            for p in pts {
                let mut v = base.clone();
                for (&i, x) in idx.iter().zip(p) {
                    if let Some(slot) = v.get_mut(i) {
                        *slot = *x;
                    }
                }
                next.push(v);
            }
        }
        out = next;
    }
    Ok(out)
}
