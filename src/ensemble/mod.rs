//! Robust plans for uncertain models: one control trajectory shared by an ensemble of perturbed
//! models, judged by executing it open loop on held-out models (the lecture's "movement with
//! model uncertainty").
//!
//! A plan optimized for one model fails when its controls are executed on the real system. Here
//! S perturbed models are sampled ([`sampling`]); each gets its own configuration trajectory,
//! all share the controls u_1..u_{T−1}; every sample's inverse dynamics must equal B u (all rows,
//! hard or soft as the problem's `dynamics`), the task terms of the problem apply to every sample
//! with weight w/S, and the effort applies to u. The whole thing is one least-squares problem,
//! solved exactly by Gauss-Newton ([`solve`]) with the per-sample structure of [`coupled`].
//! [`experiment`] executes plans on fresh samples and compares their task errors.
//!
//! # Example
//!
//! ```
//! use dircol::ensemble::{sampling::Perturbation, solve::solve_robust, RobustProblem};
//! use dircol::problem::Problem;
//! use std::sync::Arc;
//!
//! let model = dircol::model::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/cartpole.xml"))
//!     .unwrap();
//! // Move the cart 0.5 m in 1 s and stop there, pole hanging still; pole mass ±30 %.
//! let t = 50;
//! let problem = Problem::new(Arc::new(model.clone()), t)
//!     .with_pin(0, vec![0.0, 0.0])
//!     .with_pin(1, vec![0.0, 0.0])
//!     .with_effort(vec![0.01])
//!     .with_configuration_target(t, vec![0.5, 0.0], vec![100.0, 100.0])
//!     .with_velocity_target(t, vec![0.0, 0.0], vec![10.0, 10.0]);
//! let nominal = dircol::solver::solve(&problem);
//! let spread = Perturbation { mass_spread: 0.3, bodies: Some(vec!["pole".into()]), ..Default::default() };
//! let models = spread
//!     .sample(&model, 8, 1)
//!     .unwrap()
//!     .iter()
//!     .map(|s| Arc::new(s.apply(&model)))
//!     .collect();
//! let robust = RobustProblem::new(problem, models).unwrap();
//! let solution = solve_robust(&robust, &nominal.u, &Default::default()).unwrap();
//! assert!(solution.converged(), "{:?}", solution.status);
//! assert_eq!(solution.u.len(), t - 1);
//! ```

pub mod comparison;
mod controls;
pub mod coupled;
pub mod elimination;
pub mod experiment;
pub mod file;
pub mod sampling;
pub mod solve;
mod state;

use crate::dynamics::simulate::OpenLoop;
use crate::model::Model;
use crate::problem::{FieldError, Problem};
use std::sync::Arc;

/// Why a robust problem could not be built or solved. Each variant names what is at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnsembleError {
    /// A field breaks a rule.
    #[error(transparent)]
    Invalid(#[from] FieldError),
    /// One sampled model is unusable.
    #[error("sample {sample}: {message}")]
    Sample {
        /// The sample's index.
        sample: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A NaN or infinity turned up in what the string names.
    #[error("non-finite values in {0}")]
    NonFinite(String),
}

impl EnsembleError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        EnsembleError::Invalid(FieldError::new(field, message))
    }
}

/// The robust problem: the nominal problem's terms, start and horizon, over model samples.
#[derive(Clone, Debug)]
pub struct RobustProblem {
    /// Horizon, step, pins (the start), task terms, effort, bounds and dynamics enforcement.
    pub problem: Problem,
    /// The S models, all of the nominal model's topology.
    pub models: Vec<Arc<Model>>,
}

impl RobustProblem {
    /// Checks the problem, that the start is pinned at knots 0 and 1 and nothing else is pinned
    /// (each sample's states follow from the shared controls; a later pin would over-determine
    /// them), and that every model has the nominal topology.
    pub fn new(problem: Problem, models: Vec<Arc<Model>>) -> Result<Self, EnsembleError> {
        problem
            .validate()
            .map_err(|e| EnsembleError::Invalid(FieldError::problem(e)))?;
        if models.is_empty() {
            return Err(EnsembleError::invalid(
                "samples",
                "need at least one model sample",
            ));
        }
        if !problem.residuals.is_empty() {
            return Err(EnsembleError::invalid(
                "residuals",
                "the robust problem does not support added residuals yet (its task terms are the \
                 configuration, velocity and site targets, averaged over the samples)",
            ));
        }
        if problem.control_reference.is_some() {
            return Err(EnsembleError::invalid(
                "control_reference",
                "the robust problem does not support a control reference (its effort is on the \
                 shared controls from zero)",
            ));
        }
        let mut pinned = [false; 2];
        for p in &problem.pins {
            if p.knot > 1 {
                return Err(EnsembleError::invalid(
                    "pins",
                    format!(
                        "pins knot {}, but the robust problem pins only the start (knots 0 and \
                         1): every sample's states follow from the shared controls; state end \
                         conditions as targets",
                        p.knot
                    ),
                ));
            }
            pinned[p.knot] = true;
        }
        if pinned != [true, true] {
            return Err(EnsembleError::invalid(
                "pins",
                "the robust problem needs the start pinned at knots 0 and 1 (the initial state)",
            ));
        }
        let nominal = &problem.model;
        for (s, m) in models.iter().enumerate() {
            let same = m.nv() == nominal.nv()
                && m.bodies.len() == nominal.bodies.len()
                && m.sites.len() == nominal.sites.len()
                && m.bodies
                    .iter()
                    .zip(&nominal.bodies)
                    .all(|(a, b)| a.parent == b.parent)
                && m.joints
                    .iter()
                    .zip(&nominal.joints)
                    .all(|(a, b)| a.kind == b.kind && a.body == b.body)
                && m.actuators.len() == nominal.actuators.len()
                && m.actuators
                    .iter()
                    .zip(&nominal.actuators)
                    .all(|(a, b)| a.transmission == b.transmission && a.gear == b.gear);
            if !same {
                return Err(EnsembleError::Sample {
                    sample: s,
                    message: "the model's topology or actuators differ from the nominal model"
                        .into(),
                });
            }
        }
        Ok(RobustProblem { problem, models })
    }

    /// The pinned start (q_0, q_1).
    pub fn start(&self) -> (Vec<f64>, Vec<f64>) {
        let pin = |k: usize| {
            self.problem
                .pins
                .iter()
                .rev()
                .find(|p| p.knot == k)
                .map(|p| p.q.clone())
                .expect("validated: knots 0 and 1 are pinned")
        };
        (pin(0), pin(1))
    }

    /// The run from the start `q0`, `q1` ([`RobustProblem::start`]) with controls `u` over
    /// the problem's horizon and step.
    pub(crate) fn open_loop<'a>(&self, q0: &'a [f64], q1: &'a [f64], u: &'a [f64]) -> OpenLoop<'a> {
        OpenLoop {
            q0,
            q1,
            u,
            h: self.problem.timestep,
            horizon: self.problem.horizon,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::random::random_tree;
    use crate::problem::ProblemError;

    #[test]
    fn an_invalid_problem_is_the_source_of_the_ensemble_error() {
        let model = Arc::new(random_tree(2, 4));
        let problem = Problem::new(model.clone(), 1);
        let e = RobustProblem::new(problem, vec![model]).unwrap_err();
        let source = std::error::Error::source(&e).expect("a source");
        let problem_error = source
            .downcast_ref::<ProblemError>()
            .expect("a ProblemError");
        assert!(
            problem_error.to_string().starts_with("horizon"),
            "{problem_error}"
        );
        assert_eq!(e.to_string(), format!("problem: {problem_error}"));
    }
}
