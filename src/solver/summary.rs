//! What a batch's report says of each instance besides its trajectories: the figures of
//! RESULT.json's instance (`dircol solve --out`) and of the Python package's result dicts.

use super::Solution;

/// One instance's outcome in a few numbers: its cost, violation, iterations, whether it
/// converged, its status word ([`Status::code`](super::Status::code), or `invalid` for an
/// instance that could not be built) and, when it did not converge, why.
///
/// ```
/// use dircol::solver::Summary;
/// let model = std::sync::Arc::new(dircol::model::load("models/cartpole.xml").unwrap());
/// let problem = dircol::problem::Problem::new(model, 20)
///     .with_pin(0, vec![0.0, 0.0])
///     .with_pin(20, vec![0.1, 0.0]);
/// let summary = Summary::of(&dircol::solver::solve(&problem));
/// assert!(summary.converged && summary.message.is_none());
/// assert_eq!(summary.status, "converged");
///
/// let bad = Summary::invalid("batch.sample: mass must be positive");
/// assert_eq!((bad.status, bad.iterations), ("invalid", 0));
/// assert!(bad.cost.is_nan() && !bad.converged);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Σ of the soft cost terms (NaN for an invalid instance).
    pub cost: f64,
    /// The largest hard-constraint violation (NaN for an invalid instance).
    pub constraint_violation: f64,
    /// Gauss-Newton iterations (linear solves).
    pub iterations: usize,
    /// Whether the solve converged ([`Solution::converged`]).
    pub converged: bool,
    /// The status word: [`Status::code`](super::Status::code), or `invalid`.
    pub status: &'static str,
    /// Why it did not converge (the status's `Display`, or the invalid instance's message);
    /// `None` when it converged.
    pub message: Option<String>,
}

impl Summary {
    /// The summary of a solved instance.
    pub fn of(solution: &Solution) -> Self {
        Summary {
            cost: solution.cost,
            constraint_violation: solution.constraint_violation,
            iterations: solution.iterations,
            converged: solution.converged(),
            status: solution.status.code(),
            message: (!solution.converged()).then(|| solution.status.to_string()),
        }
    }

    /// The summary of an instance that could not be built (e.g. a sampled instance whose
    /// draws are invalid): NaN cost and violation, no iterations, status `invalid`.
    pub fn invalid(message: impl Into<String>) -> Self {
        Summary {
            cost: f64::NAN,
            constraint_violation: f64::NAN,
            iterations: 0,
            converged: false,
            status: "invalid",
            message: Some(message.into()),
        }
    }
}
