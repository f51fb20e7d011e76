//! How a contact solve ended, as the library says it (the CLI writes [`ContactStatus::code`]
//! to RESULT.json and shows its `Display`).

use super::solve::{ContactSolution, StageReport};
use std::fmt;

/// How a solved contact problem ended. (A solve that could not run or produced non-finite
/// values is an `Err` of [`super::solve_contact`], not a status.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ContactStatus {
    /// The last stage met its tolerance: the predicted decrease fell below
    /// `contact.tolerance` times the cost at little damping.
    Converged,
    /// The last stage stopped before meeting its tolerance: its iteration budget ran out, or
    /// no damped step lowered the cost.
    NotConverged,
}

impl ContactStatus {
    /// The status of a solve whose stages ended as `stages` (the last one decides).
    pub fn of(stages: &[StageReport]) -> Self {
        if stages.last().is_some_and(|s| s.converged) {
            ContactStatus::Converged
        } else {
            ContactStatus::NotConverged
        }
    }

    /// The words written to RESULT.json's `status`.
    pub fn code(&self) -> &'static str {
        match self {
            ContactStatus::Converged => "converged",
            ContactStatus::NotConverged => "iteration budget reached",
        }
    }
}

impl fmt::Display for ContactStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ContactStatus::Converged => write!(f, "converged: the last stage met its tolerance"),
            ContactStatus::NotConverged => write!(
                f,
                "not converged: the last stage stopped before its tolerance (raise its \
                 `iterations`, or loosen `contact.tolerance`)"
            ),
        }
    }
}

impl ContactSolution {
    /// How the solve ended ([`ContactStatus::of`] its stages).
    pub fn status(&self) -> ContactStatus {
        ContactStatus::of(&self.stages)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage(converged: bool) -> StageReport {
        StageReport {
            iterations: 3,
            cost: 1.0,
            converged,
        }
    }

    #[test]
    fn the_last_stage_decides() {
        let of = |s: &[StageReport]| ContactStatus::of(s);
        assert_eq!(of(&[stage(false), stage(true)]), ContactStatus::Converged);
        assert_eq!(
            of(&[stage(true), stage(false)]),
            ContactStatus::NotConverged
        );
        assert_eq!(of(&[]), ContactStatus::NotConverged);
        assert_eq!(ContactStatus::Converged.code(), "converged");
        assert_eq!(
            ContactStatus::NotConverged.code(),
            "iteration budget reached"
        );
        assert!(ContactStatus::NotConverged
            .to_string()
            .starts_with("not converged"));
    }
}
