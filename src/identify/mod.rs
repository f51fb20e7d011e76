//! Inertial-parameter identification from data: rigid-body inverse dynamics is linear in the
//! inertial parameters, `τ = Y(q, v, a) π + passive(q, v, a)`, with per body ten parameters
//! (mass, first moment m·c, six inertia entries about the body frame's origin; [`PER_BODY`]).
//!
//! - [`Regressor`] builds Y state by state (and [`parameters`] / [`with_parameters`] map a
//!   model's inertials to π and back);
//! - [`Identification`] fits π to many samples (q, v, a, τ) by least squares, with the base
//!   (identifiable) combinations found by an SVD of the column-scaled regressor, and what the
//!   data cannot see kept at (or pulled toward) a prior model's values (`dircol identify`);
//! - [`RecursiveIdentification`] updates the estimate after every sample (recursive least
//!   squares with forgetting), for learning a model while the robot moves.
//!
//! The passive terms (armature, damping, springs, tendons) come from the prior model and are
//! not identified. A fluid medium is refused: its forces depend on the inertias nonlinearly.

mod fit;
mod recursive;
mod regressor;
mod report;

pub use fit::{Fit, FitSettings, Identification};
pub use recursive::{RecursiveIdentification, RecursiveSettings};
pub use report::params_json;

pub use regressor::{inertial, parameters, with_parameters, Regressor, PARAMETER_NAMES, PER_BODY};

use crate::dynamics::DynamicsError;

/// Why an identification call failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IdentifyError {
    /// A dynamics call's arguments do not fit the model (a slice of the wrong length).
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    /// A slice has the wrong length.
    #[error("{argument} has length {actual}, expected {expected}")]
    Length {
        /// The parameter's name.
        argument: &'static str,
        /// The length the model needs.
        expected: usize,
        /// The slice's length.
        actual: usize,
    },
    /// A sample holds a number that is not finite.
    #[error("{argument}[{index}] is not a finite number")]
    NotFinite {
        /// The field's name (q, v, a or tau).
        argument: &'static str,
        /// The entry.
        index: usize,
    },
    /// A setting is out of its range.
    #[error("{name} = {value} is out of range")]
    Setting {
        /// The setting's name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The model moves through a fluid medium (MJCF `<option density|viscosity>`).
    #[error(
        "the model has a fluid medium (<option density/viscosity>): its forces depend on the \
         inertias nonlinearly, so the parameters cannot be identified by linear least squares"
    )]
    Fluid,
    /// A fit was asked for before any sample was added.
    #[error("no samples to fit")]
    NoSamples,
    /// The factorization failed (the samples hold numbers too large to factor).
    #[error("the least-squares factorization failed (are the samples' numbers finite and of sane size?)")]
    Factorization,
    /// A body's parameters describe no real mass distribution.
    #[error("body '{body}': {reason}")]
    NotPhysical {
        /// The body's name.
        body: String,
        /// What is wrong.
        reason: String,
    },
}

/// One measurement: configuration q (nq), velocity v, acceleration a and the generalized force
/// τ that produced them (nv each; MuJoCo's `qfrc_inverse`).
#[derive(Clone, Copy, Debug)]
pub struct Sample<'a> {
    /// Configuration, MuJoCo's qpos layout.
    pub q: &'a [f64],
    /// Velocity.
    pub v: &'a [f64],
    /// Acceleration.
    pub a: &'a [f64],
    /// Measured generalized force.
    pub tau: &'a [f64],
}

impl Sample<'_> {
    /// `tau` has nv entries and every number is finite (q, v and a are sized by the dynamics
    /// call).
    fn check(&self, nv: usize) -> Result<(), IdentifyError> {
        if self.tau.len() != nv {
            return Err(IdentifyError::Length {
                argument: "tau",
                expected: nv,
                actual: self.tau.len(),
            });
        }
        for (argument, x) in [
            ("q", self.q),
            ("v", self.v),
            ("a", self.a),
            ("tau", self.tau),
        ] {
            if let Some(index) = x.iter().position(|x| !x.is_finite()) {
                return Err(IdentifyError::NotFinite { argument, index });
            }
        }
        Ok(())
    }
}
