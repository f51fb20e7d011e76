//! `DIRCOL_TRACE=1`: every solver iteration on standard error, one line each (for diagnosing a
//! problem), as an [`Observer`] of the library's solvers.

use dircol::solver::{Iteration, Kind, Observer, Trial};

/// Prints each iteration through `note!`.
pub struct Trace;

impl Observer for Trace {
    fn iteration(&self, it: &Iteration) {
        let n = it.iteration;
        match it.kind {
            Kind::Sqp { l1_penalty, newton } => note!(
                "sqp {n:3} phi {:.10e} cost {:.8} viol {:.2e} pred {:.2e} mu {:.1e} nu {:.1e} {}",
                it.merit,
                it.cost,
                it.violation,
                it.predicted,
                it.damping,
                l1_penalty,
                if newton { "newton" } else { "gn" }
            ),
            Kind::Robust { task } => note!(
                "robust it {n:3} merit {:.10e} task {task:.6e} viol {:.2e} pred {:.2e} mu {:.1e} rho {:.1e}",
                it.merit,
                it.violation,
                it.predicted,
                it.damping,
                it.penalty
            ),
            Kind::Contact { stage } => note!(
                "stage {stage} iteration {}: cost {:.6e} lambda {:.2e}",
                n - 1,
                it.cost,
                it.damping
            ),
            _ => note!(
                "it {n:3} merit {:.10e} cost {:.8} viol {:.2e} pred {:.2e} mu {:.1e} rho {:.1e}",
                it.merit,
                it.cost,
                it.violation,
                it.predicted,
                it.damping,
                it.penalty
            ),
        }
    }

    fn trial(&self, t: &Trial) {
        note!(
            "    trial f {:.10e} theta {:.3e}: {}{}{}",
            t.objective,
            t.theta,
            if t.accepted { "accepted" } else { "rejected" },
            if t.objective_step {
                " (objective step)"
            } else {
                ""
            },
            if t.corrected { " (corrected)" } else { "" }
        );
    }
}

/// The trace observer when `DIRCOL_TRACE` is set, otherwise one that watches nothing.
pub fn observer() -> &'static dyn Observer {
    if std::env::var_os("DIRCOL_TRACE").is_some() {
        &Trace
    } else {
        &dircol::solver::driver::Quiet
    }
}
