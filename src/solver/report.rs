//! What a solve returns: trajectory, controls, forces, cost, violation, status.

use crate::eval::cpu::{evaluate_instance, Scratch};
use crate::eval::{Evaluation, EvaluationCounts, Layout, Multipliers};
use crate::problem::Problem;

/// How an instance ended. [`Status::as_str`] is the word written to RESULT.json; `Display`
/// says what it means and what to change.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Status {
    /// Constraint violation and predicted decrease both below tolerance.
    Converged,
    /// Ran out of iterations.
    MaxIterations,
    /// No further progress possible before meeting the tolerances.
    Stalled,
    /// A residual or Jacobian became NaN or infinite.
    NonFinite,
    /// The problem was rejected before solving.
    Invalid(String),
    /// The solve was cancelled ([`Monitor::cancel`](super::Monitor::cancel)) before it finished.
    Cancelled,
}

impl Status {
    /// The word written to RESULT.json's `status` (`"converged"`, `"invalid"`, ...); the
    /// message of an invalid instance goes beside it.
    pub fn code(&self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::MaxIterations => "max_iterations",
            Status::Stalled => "stalled",
            Status::NonFinite => "non_finite",
            Status::Invalid(_) => "invalid",
            Status::Cancelled => "cancelled",
        }
    }

    /// The word, with the message of an invalid instance (`invalid: …`).
    pub fn as_str(&self) -> String {
        match self {
            Status::Converged => "converged".into(),
            Status::MaxIterations => "max_iterations".into(),
            Status::Stalled => "stalled".into(),
            Status::NonFinite => "non_finite".into(),
            Status::Invalid(m) => format!("invalid: {m}"),
            Status::Cancelled => "cancelled".into(),
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::Converged => write!(
                f,
                "converged: the constraint violation is within constraint_tolerance and the \
                 predicted decrease within optimality_tolerance"
            ),
            Status::MaxIterations => write!(
                f,
                "the iteration budget ran out before convergence (raise solver.max_iterations, \
                 or give a better initial_guess)"
            ),
            Status::Stalled => write!(
                f,
                "no step made progress before the tolerances were met (the problem may be \
                 infeasible: pins that contradict the bounds or the dynamics)"
            ),
            Status::NonFinite => write!(
                f,
                "a residual or Jacobian became NaN or infinite (check the timestep, the pins \
                 and the model's parameters for extreme values)"
            ),
            Status::Invalid(m) => write!(f, "invalid: {m}"),
            Status::Cancelled => write!(f, "cancelled before it finished"),
        }
    }
}

/// The result of one instance.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// Configurations, (T+1) × nq row-major.
    pub q: Vec<f64>,
    /// Controls at knots 1..T-1, (T−1) × nu row-major.
    pub u: Vec<f64>,
    /// Generalized forces at knots 1..T-1, (T−1) × nv row-major.
    pub tau: Vec<f64>,
    /// Σ of the soft cost terms.
    pub cost: f64,
    /// Largest hard-constraint violation.
    pub constraint_violation: f64,
    /// Gauss-Newton iterations (linear solves).
    pub iterations: usize,
    /// Multiplier updates.
    pub outer_iterations: usize,
    /// How the solve ended; [`Solution::converged`] asks whether it converged.
    pub status: Status,
    /// The multipliers of the hard dynamics rows at the answer, (T−1) × n_eq row-major: per
    /// knot 1..T−1, one per unactuated joint (in the model's joint order), the row
    /// `c = tau_j(q_{t−1}, q_t, q_{t+1}) = 0`. Sign convention: the answer is a stationary point
    /// of the Lagrangian `½ cost + λᵀc`, i.e. `J_fᵀ r_f + Cᵀ λ = 0` at every free knot
    /// (r_f: the soft residuals, `cost = Σ r_f²`; C = ∂c/∂q), the multipliers the feedback gains
    /// (`policy::gain`) recover. `None` when the problem has no hard dynamics rows
    /// (no unactuated joint, or soft dynamics), and for an invalid problem. For a solve that
    /// did not converge they are the solver's last estimate.
    pub dynamics_multipliers: Option<Vec<f64>>,
    /// The knot evaluations this instance's solve asked of the evaluator, by the processor that
    /// did them ([`EvaluationCounts`]): every request counts T − 1. The solver's own evaluations
    /// of the starting guess and of the answer (on the CPU, for the penalty and this report)
    /// are not requests and are not counted; an invalid instance has none.
    pub evaluations: EvaluationCounts,
}

impl Solution {
    /// Whether the solve converged ([`Status::Converged`]: the constraint violation and the
    /// predicted decrease passed their tolerances).
    pub fn converged(&self) -> bool {
        self.status == Status::Converged
    }

    pub(crate) fn from_trajectory(
        problem: &Problem,
        q: Vec<f64>,
        status: Status,
        iterations: usize,
        outer_iterations: usize,
        dynamics_multipliers: Option<Vec<f64>>,
    ) -> Self {
        let layout = Layout::new(problem);
        let mut eval = Evaluation::default();
        let mut scratch = Scratch::recording_forces(problem);
        evaluate_instance(
            problem,
            &layout,
            &q,
            &Multipliers::new(&layout, 1.0),
            None,
            false,
            &mut eval,
            &mut scratch,
        );
        let tau = scratch
            .forces()
            .expect("the scratch records forces")
            .to_vec();
        let nv = problem.model.nv();
        let u = tau
            .chunks(nv)
            .flat_map(|tau_t| {
                layout
                    .actuated_joint
                    .iter()
                    .zip(&layout.gear)
                    .map(move |(&j, g)| tau_t[j] / g)
            })
            .collect();
        let status = match status {
            Status::Converged if !(eval.cost.is_finite() && eval.violation.is_finite()) => {
                Status::NonFinite
            }
            s => s,
        };
        // A non-finite end point has no meaningful violation: NaN (null in RESULT.json), never
        // a stale 0.
        let violation = match status {
            Status::NonFinite if eval.violation.is_finite() && !eval.cost.is_finite() => f64::NAN,
            _ => eval.violation,
        };
        Solution {
            q,
            u,
            tau,
            cost: eval.cost,
            constraint_violation: violation,
            iterations,
            outer_iterations,
            status,
            dynamics_multipliers,
            evaluations: EvaluationCounts::default(),
        }
    }

    pub(crate) fn invalid(problem: &Problem, message: String) -> Self {
        Solution {
            q: Vec::new(),
            u: Vec::new(),
            tau: Vec::new(),
            cost: f64::NAN,
            constraint_violation: f64::NAN,
            iterations: 0,
            outer_iterations: 0,
            status: Status::Invalid(format!("{} (horizon {})", message, problem.horizon)),
            dynamics_multipliers: None,
            evaluations: EvaluationCounts::default(),
        }
    }
}
