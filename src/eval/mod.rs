//! Evaluators: residuals, Jacobian blocks and Gauss-Newton bands of a batch of instances.
//!
//! Every instance is a least-squares problem in the stacked residual `r(q)` (cost terms and, for
//! hard constraints, the augmented-Lagrangian residuals `sqrt(ρ) (c + λ/ρ)`, or for inequalities
//! `sqrt(ρ) max(0, c + λ/ρ)`). Its merit is
//!
//! ```text
//!     Φ(q) = Σ |r_soft|² + Σ_eq [ρ (c + λ/ρ)² − λ²/ρ] + Σ_ineq [ρ max(0, c + λ/ρ)² − λ²/ρ]
//! ```
//!
//! and an evaluation with bands returns `H = JᵀJ` (block-tridiagonal after pairing knots) and
//! `g = Jᵀr`, so that the Gauss-Newton model is `Φ(q + δ) ≈ Φ(q) + 2 gᵀδ + δᵀ H δ`.

mod bands;
pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod layout;
pub(crate) mod terms;

pub use bands::Bands;
pub use cpu::CpuEvaluator;
pub use layout::Layout;

use crate::problem::Problem;

/// Augmented-Lagrangian multipliers and penalty of one instance.
#[derive(Clone, Debug, PartialEq)]
pub struct Multipliers {
    /// Per knot 1..T-1, the unactuated dynamics rows, then the bound rows (upper, lower per
    /// actuator): `Layout::constraints_per_knot` values a knot.
    pub lambda: Vec<f64>,
    /// Penalty ρ.
    pub rho: f64,
    /// Whether the hard bound rows take part yet. The solver starts without them and adds them
    /// once the first inner problem is solved: a dynamically consistent trajectory first, then
    /// the bounds (continuation; starting with both from a straight-line guess, whose controls are
    /// far outside any bound, stalls in an infeasible valley).
    pub bounds_active: bool,
    /// Sequential-quadratic-programming evaluation (the solver's default for equality
    /// constraints): the second-order term of each equality row is weighted by λ alone, so
    /// `H = J_fᵀJ_f + Σ r_f ∇²r_f + Σ λ ∇²c + ρ CᵀC` is the Lagrangian Hessian plus the
    /// regularization of the KKT system, and bands evaluations record the constraint Jacobian
    /// rows ([`Evaluation::constraint_jacobian`]).
    pub sqp: bool,
}

impl Multipliers {
    /// Zero multipliers for every constraint row of `layout`, penalty `rho`, bounds active.
    pub fn new(layout: &Layout, rho: f64) -> Self {
        Multipliers {
            lambda: vec![0.0; layout.constraint_count()],
            rho,
            bounds_active: true,
            sqp: false,
        }
    }
}

/// What an evaluation returns besides the bands.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evaluation {
    /// Φ, the function the Gauss-Newton steps minimize.
    pub merit: f64,
    /// Σ of the soft cost terms (what the user asked to minimize).
    pub cost: f64,
    /// Largest hard-constraint violation (|c| for equalities, max(0, c) for inequalities).
    pub violation: f64,
    /// Constraint values c, laid out like [`Multipliers::lambda`].
    pub constraints: Vec<f64>,
    /// The equality rows' part of Φ, `Σ (ρ c² + 2 λ c)`: `merit − penalty` is the objective.
    pub penalty: f64,
    /// With [`Multipliers::sqp`] and bands: ∂c/∂(q_{t−1}, q_t, q_{t+1}) of every equality row,
    /// per knot 1..T−1 and row, 3·nq numbers each.
    pub constraint_jacobian: Vec<f64>,
}

/// One instance to evaluate.
pub struct Request<'a> {
    /// The instance.
    pub problem: &'a Problem,
    /// Its layout ([`Layout::new`] of `problem`).
    pub layout: &'a Layout,
    /// The trajectory, (T+1) × nq row-major.
    pub q: &'a [f64],
    /// The augmented-Lagrangian state to evaluate at.
    pub multipliers: &'a Multipliers,
    /// Bands to fill, or `None` for the merit only (trial points).
    pub bands: Option<&'a mut Bands>,
    /// Add the second-order terms Σ r ∇²r to H (a Newton rather than Gauss-Newton Hessian).
    pub second_order: bool,
    /// Where the merit, cost and constraint values go.
    pub out: &'a mut Evaluation,
}

/// Evaluates batches of instances. The CPU evaluator is the reference; a GPU one must agree with
/// it to f32 accuracy.
pub trait Evaluator: Send + Sync {
    /// A short description for summaries (backend and device).
    fn describe(&self) -> String;
    /// Evaluates every request (in parallel where the backend can).
    fn evaluate(&self, requests: &mut [Request<'_>]);
    /// Whether the evaluator honours [`Multipliers::sqp`] (the solver falls back to the
    /// augmented Lagrangian otherwise).
    fn supports_sqp(&self) -> bool {
        false
    }
    /// Whether trial points should be evaluated with their bands (speculatively, at the
    /// multipliers they would adopt): worth it where bands cost a few merit evaluations and most
    /// steps are accepted, so an accepted step needs no second evaluation of its point.
    fn speculative_bands(&self) -> bool {
        false
    }
}
