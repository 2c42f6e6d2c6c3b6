//! One safe policy-search step as a second-order-cone QP, solved by Clarabel:
//!
//! ```text
//! maximise   ∇J·Δθ − (λ/2)‖Δθ‖²
//! subject to g_i + ∇g_i·Δθ ≥ m      (each linearised safety margin)
//!            ‖Δθ‖ ≤ r               (trust region, a second-order cone)
//! ```
//!
//! In Clarabel's form `min ½xᵀPx + qᵀx  s.t. Ax + s = b, s ∈ K`: `P = λI`, `q = −∇J`; the margin
//! rows are `−∇g_i·Δθ + s_i = g_i − m` with `s_i ≥ 0`, and the cone rows `s = (r, Δθ)`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use thiserror::Error;

/// A linearised safety constraint `value + gradient·Δθ ≥ margin`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearised {
    /// The margin g_i at the current θ (≥ 0 where the current policy is safe).
    pub value: f64,
    /// ∇_θ g_i.
    pub gradient: Vec<f64>,
}

/// The data of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepProblem {
    /// ∇J at the current θ (for maximisation; negate it to minimise).
    pub objective_gradient: Vec<f64>,
    /// The linearised margins.
    pub constraints: Vec<Linearised>,
    /// Required margin m after the step.
    pub margin: f64,
    /// Regularisation λ ≥ 0.
    pub regularization: f64,
    /// Trust-region radius r > 0.
    pub trust_region: f64,
}

/// A solved step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Δθ.
    pub delta: Vec<f64>,
    /// Constraints active at the solution (within 1e-7 of their bound).
    pub active: usize,
    /// Whether the trust region is active.
    pub at_trust_region: bool,
}

/// Why no step was produced.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum QpError {
    /// Even Δθ = 0 violates the linearised margins: the policy is on (or past) the boundary.
    #[error("the step QP is infeasible: the current policy is on the boundary of the safe set")]
    Infeasible,
    /// Input with NaN/inf or inconsistent dimensions.
    #[error("invalid step problem: {0}")]
    Invalid(String),
    /// The solver stopped without a usable solution.
    #[error("the QP solver failed: {0}")]
    Solver(String),
}

/// Solve one step. Deterministic (Clarabel is a deterministic interior-point method).
pub fn solve(p: &StepProblem) -> Result<Step, QpError> {
    let n = p.objective_gradient.len();
    if n == 0 {
        return Err(QpError::Invalid("no policy parameters".into()));
    }
    let valid = p.trust_region.is_finite()
        && p.trust_region > 0.0
        && p.regularization.is_finite()
        && p.regularization >= 0.0
        && p.margin.is_finite();
    if !valid {
        return Err(QpError::Invalid("trust region must be > 0, regularisation ≥ 0, margin finite".into()));
    }
    if p.objective_gradient.iter().any(|g| !g.is_finite()) {
        return Err(QpError::Invalid("objective gradient is not finite".into()));
    }
    for c in &p.constraints {
        if c.gradient.len() != n || !c.value.is_finite() || c.gradient.iter().any(|g| !g.is_finite()) {
            return Err(QpError::Invalid("a constraint has a non-finite value or the wrong dimension".into()));
        }
    }
    let m = p.constraints.len();
    // P = λI (upper triangle; Clarabel accepts an empty P for λ = 0).
    let pmat = if p.regularization > 0.0 {
        CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![p.regularization; n])
    } else {
        CscMatrix::new(n, n, vec![0; n + 1], Vec::new(), Vec::new())
    };
    let q: Vec<f64> = p.objective_gradient.iter().map(|g| -g).collect();
    // A is (m + 1 + n) × n, column by column: margin rows, then the cone's r-row (zero), then −I.
    let rows = m + 1 + n;
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for (i, c) in p.constraints.iter().enumerate() {
            let g = c.gradient.get(j).copied().unwrap_or(0.0);
            if g != 0.0 {
                rowval.push(i);
                nzval.push(-g);
            }
        }
        rowval.push(m + 1 + j);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows, n, colptr, rowval, nzval);
    let mut b: Vec<f64> = p.constraints.iter().map(|c| c.value - p.margin).collect();
    b.push(p.trust_region);
    b.extend(std::iter::repeat_n(0.0, n));
    let mut cones = Vec::new();
    if m > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(m));
    }
    cones.push(SupportedConeT::SecondOrderConeT(n + 1));
    // Quick infeasibility test: Δθ = 0 must satisfy the margins unless a step can repair them;
    // Clarabel decides the general case.
    let settings =
        DefaultSettingsBuilder::default().verbose(false).max_iter(200).build().map_err(|e| QpError::Solver(format!("settings: {e:?}")))?;
    let mut solver = DefaultSolver::new(&pmat, &q, &a, &b, &cones, settings).map_err(|e| QpError::Solver(format!("{e:?}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Err(QpError::Infeasible),
        s => return Err(QpError::Solver(format!("{s:?}"))),
    }
    let delta = solver.solution.x.clone();
    if delta.len() != n || delta.iter().any(|d| !d.is_finite()) {
        return Err(QpError::Solver("non-finite solution".into()));
    }
    let active = p
        .constraints
        .iter()
        .filter(|c| {
            let lin = c.value + c.gradient.iter().zip(&delta).map(|(g, d)| g * d).sum::<f64>();
            (lin - p.margin).abs() <= 1e-7 * (1.0 + c.value.abs())
        })
        .count();
    let norm = delta.iter().map(|d| d * d).sum::<f64>().sqrt();
    Ok(Step { delta, active, at_trust_region: (norm - p.trust_region).abs() <= 1e-6 * p.trust_region.max(1.0) })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(grad: Vec<f64>, cons: Vec<(f64, Vec<f64>)>, r: f64) -> StepProblem {
        StepProblem {
            objective_gradient: grad,
            constraints: cons.into_iter().map(|(value, gradient)| Linearised { value, gradient }).collect(),
            margin: 0.0,
            regularization: 0.0,
            trust_region: r,
        }
    }

    #[test]
    fn unconstrained_step_goes_along_the_gradient_to_the_trust_region() {
        let s = solve(&problem(vec![3.0, 4.0], vec![], 1.0)).unwrap();
        assert!((s.delta[0] - 0.6).abs() < 1e-5 && (s.delta[1] - 0.8).abs() < 1e-5, "{:?}", s.delta);
        assert!(s.at_trust_region);
    }

    #[test]
    fn a_margin_constraint_stops_the_step() {
        // maximise Δx subject to 0.25 − Δx ≥ 0.
        let s = solve(&problem(vec![1.0, 0.0], vec![(0.25, vec![-1.0, 0.0])], 1.0)).unwrap();
        assert!((s.delta[0] - 0.25).abs() < 1e-5, "{:?}", s.delta);
        assert_eq!(s.active, 1);
    }

    #[test]
    fn infeasible_is_reported() {
        // −1 + 0·Δθ ≥ 0 cannot hold.
        assert_eq!(solve(&problem(vec![1.0], vec![(-1.0, vec![0.0])], 1.0)), Err(QpError::Infeasible));
    }

    #[test]
    fn degenerate_problems_are_reported_not_panicked() {
        // A zero-gradient constraint that holds: no effect on the step.
        let s = solve(&problem(vec![1.0, 0.0], vec![(0.5, vec![0.0, 0.0])], 1.0)).unwrap();
        assert!((s.delta[0] - 1.0).abs() < 1e-5, "{:?}", s.delta);
        // Duplicated constraints: same optimum as one.
        let s = solve(&problem(vec![1.0], vec![(0.25, vec![-1.0]), (0.25, vec![-1.0])], 1.0)).unwrap();
        assert!((s.delta[0] - 0.25).abs() < 1e-5, "{:?}", s.delta);
        // Conflicting constraints leave only Δθ = 0… and a zero objective gradient.
        let s = solve(&problem(vec![0.0, 0.0], vec![(0.0, vec![1.0, 0.0]), (0.0, vec![-1.0, 0.0])], 1.0)).unwrap();
        assert!(s.delta.iter().all(|d| d.abs() < 1e-5), "{:?}", s.delta);
        // Invalid data.
        assert!(matches!(solve(&problem(vec![1.0], vec![], 0.0)), Err(QpError::Invalid(_))));
        assert!(matches!(solve(&problem(vec![1.0], vec![], f64::INFINITY)), Err(QpError::Invalid(_))));
        assert!(matches!(solve(&problem(vec![], vec![], 1.0)), Err(QpError::Invalid(_))));
        assert!(matches!(solve(&problem(vec![1.0], vec![(0.0, vec![1.0, 2.0])], 1.0)), Err(QpError::Invalid(_))));
        assert!(matches!(solve(&problem(vec![1.0], vec![(f64::NAN, vec![1.0])], 1.0)), Err(QpError::Invalid(_))));
        // A constraint far out of reach of the trust region.
        assert_eq!(solve(&problem(vec![1.0], vec![(-5.0, vec![1.0])], 1.0)), Err(QpError::Infeasible));
    }

    #[test]
    fn nan_is_rejected() {
        assert!(matches!(solve(&problem(vec![f64::NAN], vec![], 1.0)), Err(QpError::Invalid(_))));
    }
}
