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
    /// The processor whose evaluation of the request's knots this is: [`Device::Gpu`] where
    /// the GPU evaluator's kernels formed the bands, [`Device::Cpu`] for everything the CPU
    /// evaluator's code computed (which sets it at every evaluation). The solver counts it into
    /// [`EvaluationCounts`].
    pub device: Device,
}

/// The processor that evaluated a request's knots.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Device {
    /// The CPU: the native evaluator, and the GPU evaluator's Newton steps, unsupported
    /// models and fallbacks. An evaluator that does not set
    /// [`Evaluation::device`] is taken to be this.
    #[default]
    Cpu,
    /// A GPU: the forces behind the merit (df64) and, with bands, the Jacobian blocks and
    /// bands came from the kernels; the host sums the merit from those forces in f64.
    Gpu,
}

/// Knot evaluations by the processor that did them. A knot evaluation is one knot t ∈ 1..T−1
/// of one instance evaluated once, of any kind: a trial point's merit, Gauss-Newton bands or
/// Newton curvature; a request of horizon T counts T − 1. What a request counts for is its
/// [`Evaluation::device`], the side whose answer the solver used.
///
/// # Example
///
/// ```
/// use dircol::eval::{Device, EvaluationCounts};
/// let mut counts = EvaluationCounts::default();
/// counts.add(Device::Gpu, 99);
/// counts.add(Device::Cpu, 33);
/// assert_eq!((counts.gpu_knots, counts.cpu_knots, counts.total()), (99, 33, 132));
/// assert_eq!(counts.gpu_share(), Some(0.75));
/// assert_eq!(EvaluationCounts::default().gpu_share(), None);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EvaluationCounts {
    /// Knots evaluated on a GPU.
    pub gpu_knots: u64,
    /// Knots evaluated on the CPU.
    pub cpu_knots: u64,
}

impl EvaluationCounts {
    /// Counts `knots` knot evaluations on `device`.
    pub fn add(&mut self, device: Device, knots: u64) {
        match device {
            Device::Cpu => self.cpu_knots += knots,
            Device::Gpu => self.gpu_knots += knots,
        }
    }

    /// Knot evaluations on both sides.
    pub fn total(&self) -> u64 {
        self.gpu_knots + self.cpu_knots
    }

    /// The GPU's fraction of the knot evaluations, or `None` when there were none.
    pub fn gpu_share(&self) -> Option<f64> {
        let total = self.total();
        (total > 0).then(|| self.gpu_knots as f64 / total as f64)
    }
}

impl std::ops::AddAssign for EvaluationCounts {
    fn add_assign(&mut self, other: Self) {
        self.gpu_knots += other.gpu_knots;
        self.cpu_knots += other.cpu_knots;
    }
}

impl std::iter::Sum for EvaluationCounts {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(EvaluationCounts::default(), |mut sum, c| {
            sum += c;
            sum
        })
    }
}

impl<'a> std::iter::Sum<&'a EvaluationCounts> for EvaluationCounts {
    fn sum<I: Iterator<Item = &'a Self>>(iter: I) -> Self {
        iter.copied().sum()
    }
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
    /// Evaluates every request (in parallel where the backend can), setting each
    /// [`Request::out`] (with [`Evaluation::device`], where its knots were evaluated).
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
