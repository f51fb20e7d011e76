//! The solver's settings: what a `[solver]` table of a problem file sets and what
//! [`crate::solver`] reads, with their ranges and validation. A leaf module (it imports nothing
//! from the crate), so the file readers and the solvers can both use it without a cycle.

/// Solver settings; [`Settings::default`] reaches a violation ≤ 1e-8.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Gauss-Newton iterations (linear solves) per instance. 3000 by default, IPOPT's cap: the
    /// unconstrained zoo problems in curved valleys (the arm7 reach with effort only, the long
    /// five-link raise, the Z1 reach) converge in 900 to 1800, and stopped at the earlier 500.
    pub max_iterations: usize,
    /// Largest hard-constraint violation accepted at convergence.
    pub constraint_tolerance: f64,
    /// Converged when a full step predicts less than this relative decrease of Φ (with SQP, a
    /// nearly undamped Newton step predicting under 1e3× this is the last one: its quadratic
    /// endgame leaves the next point far below it).
    pub optimality_tolerance: f64,
    /// First inner (Gauss-Newton) tolerance on the predicted relative decrease.
    pub inner_tolerance: f64,
    /// Initial augmented-Lagrangian penalty ρ, at most: the batch solver lowers it where the
    /// starting guess violates the hard equality rows so much that `ρ Σ c²` would exceed 3000×
    /// the cost (so that the cost shapes the first steps too), to no less than 1e-5 of this.
    pub initial_penalty: f64,
    /// Factor by which ρ grows when the violation does not fall enough.
    pub penalty_growth: f64,
    /// Largest penalty ρ; an instance still infeasible there has stalled.
    pub max_penalty: f64,
    /// Initial Levenberg-Marquardt damping μ (relative to diag H).
    pub initial_damping: f64,
    /// Newton steps: add the residual and multiplier curvature Σ r ∇²r to the Gauss-Newton
    /// Hessian (from differences of the analytic Jacobians; costs 2·nv extra derivative
    /// evaluations per knot, and converges quadratically instead of linearly).
    pub second_order: bool,
    /// Hard equality constraints by sequential quadratic programming (`solver/instance/sqp.rs`); `false`, or
    /// hard control bounds, or an evaluator without SQP support: the augmented Lagrangian.
    pub sqp: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iterations: 3000,
            constraint_tolerance: 1e-8,
            optimality_tolerance: 1e-12,
            inner_tolerance: 1e-4,
            initial_penalty: 100.0,
            penalty_growth: 10.0,
            max_penalty: 1e12,
            initial_damping: 1e-4,
            second_order: true,
            sqp: true,
        }
    }
}

/// A setting out of its range: the field (without the `solver.` prefix) and what is wrong.
/// `Display` writes `solver.<field> <message>`, e.g. `solver.max_iterations must be from 1 to
/// 1000000, got 0`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("solver.{field} {message}")]
pub struct SettingsError {
    /// The field's name in [`Settings`] (and in a problem file's `[solver]` table).
    pub field: &'static str,
    /// What is wrong with its value.
    pub message: String,
}

impl From<SettingsError> for String {
    fn from(e: SettingsError) -> String {
        e.to_string()
    }
}

impl Settings {
    /// Checks that every setting is in its range ([`Settings::RANGES`]); names the field
    /// otherwise. The ranges keep `converged` meaningful: a constraint tolerance of 1e10 would
    /// call an infeasible trajectory converged.
    ///
    /// ```
    /// use dircol::solver::Settings;
    /// let wrong = Settings { max_iterations: 0, ..Settings::default() };
    /// let e = wrong.validate().unwrap_err();
    /// assert_eq!(e.field, "max_iterations");
    /// assert_eq!(e.to_string(), "solver.max_iterations must be from 1 to 1000000, got 0");
    /// ```
    pub fn validate(&self) -> Result<(), SettingsError> {
        let values = [
            self.constraint_tolerance,
            self.optimality_tolerance,
            self.inner_tolerance,
            self.initial_penalty,
            self.penalty_growth,
            self.max_penalty,
            self.initial_damping,
        ];
        for ((field, lo, hi), x) in Self::RANGES.iter().zip(values) {
            if !(x.is_finite() && x >= *lo && x <= *hi) {
                return Err(SettingsError {
                    field,
                    message: format!("must be a number in [{lo:e}, {hi:e}], got {x}"),
                });
            }
        }
        if self.max_penalty < self.initial_penalty {
            return Err(SettingsError {
                field: "max_penalty",
                message: format!(
                    "must be at least initial_penalty ({}), got {}",
                    self.initial_penalty, self.max_penalty
                ),
            });
        }
        if self.max_iterations == 0 || self.max_iterations > Self::MAX_ITERATIONS {
            return Err(SettingsError {
                field: "max_iterations",
                message: format!(
                    "must be from 1 to {}, got {}",
                    Self::MAX_ITERATIONS,
                    self.max_iterations
                ),
            });
        }
        Ok(())
    }

    /// The accepted range of each real setting, `(name, lowest, highest)`. The tolerances stop
    /// short of values that would make `converged` meaningless (a violation of 1e-3 in the
    /// dynamics rows is a visible force; a relative decrease of 1e-3 is far from a minimum) and
    /// of values below rounding.
    pub const RANGES: [(&'static str, f64, f64); 7] = [
        ("constraint_tolerance", 1e-14, 1e-3),
        ("optimality_tolerance", 1e-16, 1e-3),
        ("inner_tolerance", 1e-14, 0.5),
        ("initial_penalty", 1e-8, 1e12),
        ("penalty_growth", 1.01, 1e6),
        ("max_penalty", 1e-8, 1e16),
        ("initial_damping", 1e-16, 1e8),
    ];

    /// The most iterations an instance may be given (a guard against typos: a million
    /// iterations of a small problem already take minutes).
    pub const MAX_ITERATIONS: usize = 1_000_000;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_range_names_its_field_with_the_old_text() {
        assert!(Settings::default().validate().is_ok());
        let e = Settings {
            inner_tolerance: 0.9,
            ..Settings::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.field, "inner_tolerance");
        assert_eq!(
            e.to_string(),
            "solver.inner_tolerance must be a number in [1e-14, 5e-1], got 0.9"
        );
        let e = Settings {
            max_penalty: 10.0,
            ..Settings::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            String::from(e),
            "solver.max_penalty must be at least initial_penalty (100), got 10"
        );
    }
}
