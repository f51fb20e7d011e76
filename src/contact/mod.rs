//! Contact-invariant optimization (CIO): contact activity as optimization variables.
//!
//! Mordatch, Todorov & Popović, "Discovery of complex behaviors through contact-invariant
//! optimization" (SIGGRAPH 2012), in the lecture's form. Each knot's state is `[q_t, c_t]` with
//! `c_{k,t} ∈ (0, 1)` the activity of contact site k, held constant over phases of
//! `phase_knots` knots. The cost is the plain problem's targets plus
//!
//! - **dynamics consistency**: at every knot a small regularized solve finds the controls and the
//!   contact forces (inside the friction cone) that best explain the inverse dynamics; forces are
//!   expensive where c ≈ 0, and what is left unexplained is a residual ([`inner`]);
//! - **contact consistency**: `c (w_d d² + w_s |ṗ_tangential|²)` — an active site touches the
//!   ground plane z = 0 and does not slide;
//! - non-penetration, joint limits and activity smoothness ([`eval`] lists every residual).
//!
//! Solved by Levenberg-Marquardt on the block-tridiagonal normal matrix ([`eval`] explains the
//! blocks), in continuation stages ([`Stage`]): the task with weak physics first, then the full
//! physics, with small seeded perturbations of the configurations between stages.
//!
//! # Why a separate solver loop
//!
//! The style guide wants contacts to extend the problem and the evaluator rather than add a
//! solver. Here they do not, yet, for three reasons: the plain [`crate::eval::Evaluator`] fixes
//! the variables to `q` per knot, while CIO adds per-phase activity variables and a block that
//! holds `phase_knots` knots; the plain residuals (controls = actuated rows of τ, hard dynamics
//! on the unactuated rows by an augmented Lagrangian) are replaced by the inner solve, whose
//! Jacobian needs the site Hessians; and the continuation schedule reweights terms between
//! stages, which the plain solver has no notion of. The pieces it shares are the model,
//! the dynamics layer (RNEA and its derivatives, site Jacobians), the problem file and its terms
//! (pins, targets, effort), and [`crate::linalg::BlockTridiagonal`]. Folding it into the
//! evaluator would mean a variable layout per problem in [`crate::eval::Layout`] — a larger
//! change to shared code than this issue should make on its own.

pub mod cone;
pub mod eval;
pub mod figures;
pub mod file;
pub mod inner;
pub mod solve;
mod status;

pub use solve::{solve_contact, ContactSolution};
pub use status::ContactStatus;

use crate::problem::{Enforcement, FieldError, Problem};

/// Why a contact problem is not well formed; names the field by its path in a problem file
/// (`contact.friction`, `contact.sites[2]`, `effort[0]`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ContactError {
    /// A field breaks a rule.
    #[error(transparent)]
    Invalid(#[from] FieldError),
}

impl ContactError {
    /// The field path the error names.
    pub fn field(&self) -> &str {
        match self {
            ContactError::Invalid(e) => &e.field,
        }
    }

    /// What is wrong with the field, in words.
    pub fn message(&self) -> &str {
        match self {
            ContactError::Invalid(e) => &e.message,
        }
    }
}

/// Why the plain problem's `dynamics` setting does not apply to a contact problem.
pub const DYNAMICS_WITH_CONTACTS: &str =
    "does not apply with contacts: the contact solver never enforces the dynamics rows as \
     constraints, hard or soft; at every knot an inner least-squares solve explains the inverse \
     dynamics by controls and contact forces, and what it leaves unexplained is a cost weighted \
     by each stage's `physics` ([[contact.stages]]); leave `dynamics` out";

fn invalid(field: impl Into<String>, message: impl Into<String>) -> ContactError {
    ContactError::Invalid(FieldError::new(field, message))
}

/// Whether a site moves with the model: some joint moves its body or one of its ancestors
/// (a site on the world, or on a body welded to it, keeps its place whatever q is).
fn site_moves(model: &crate::model::Model, site: usize) -> bool {
    let mut body = model.sites[site].body;
    while let Some(b) = body {
        if !model.bodies[b].joints.is_empty() {
            return true;
        }
        body = model.bodies[b].parent;
    }
    false
}

/// Soft limits `lower ≤ q_joint ≤ upper` at every knot, on a hinge or a slide.
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimit {
    /// The joint's index in the model's joints.
    pub joint: usize,
    /// Lower limit (rad for a hinge, m for a slide).
    pub lower: f64,
    /// Upper limit, same unit.
    pub upper: f64,
}

/// One continuation stage: the weights it scales and how long it runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    /// w_phys: weight of the dynamics-consistency residual (the inner solve's value).
    pub physics: f64,
    /// Scale on the contact-consistency weights (distance and slip).
    pub consistency: f64,
    /// Levenberg-Marquardt iterations at most.
    pub iterations: usize,
    /// Standard deviation of the seeded Gaussian perturbation of the free configurations
    /// before the stage starts (0: none).
    pub perturbation: f64,
}

/// The contact part of a CIO problem (the `[contact]` table of a problem file).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactSpec {
    /// Contact sites (model site indices); the ground is the plane z = 0.
    pub sites: Vec<usize>,
    /// Friction coefficient μ: `|f_t| ≤ μ f_z` (f_t = f_x in the plane, (f_x, f_y) in space).
    pub friction: f64,
    /// Edges of the inscribed friction pyramid for models that move in space (at least
    /// [`cone::MIN_EDGES`]); planar models use the exact two-edge cone ([`cone`]).
    pub cone_edges: usize,
    /// Initial activity of every site at every phase.
    pub initial_activity: f64,
    /// Knots per contact phase (c constant within a phase), at least 2.
    pub phase_knots: usize,
    /// w_on: force-regularization weight of a fully active site, `w(c) = w_on e^{κ(1−c)}`.
    pub force_weight: f64,
    /// κ of `w(c)`: `w(0) / w(1) = e^κ`.
    pub force_steepness: f64,
    /// w_d, w_s: contact-consistency weights on d² (m²) and |ṗ_t|² (m²/s², the tangential
    /// site velocity).
    pub distance_weight: f64,
    /// w_s (see `distance_weight`).
    pub slip_weight: f64,
    /// Weight on min(p_z, 0)² for every site at every knot.
    pub penetration_weight: f64,
    /// Soft joint limits.
    pub limits: Vec<JointLimit>,
    /// w_lim: weight on the squared limit violation.
    pub limit_weight: f64,
    /// Weight on (c_b − c_{b−1})² between neighbouring phases.
    pub activity_smoothness: f64,
    /// The continuation stages, run in order.
    pub stages: Vec<Stage>,
    /// Seed of the stage perturbations (ChaCha8).
    pub seed: u64,
    /// Levenberg-Marquardt stops a stage when a step predicts less than this relative decrease.
    pub tolerance: f64,
}

impl Default for ContactSpec {
    fn default() -> Self {
        ContactSpec {
            sites: Vec::new(),
            friction: 1.0,
            cone_edges: 8,
            initial_activity: 0.5,
            phase_knots: 2,
            force_weight: 1e-3,
            force_steepness: 12.0,
            distance_weight: 1e4,
            slip_weight: 1e2,
            penetration_weight: 1e5,
            limits: Vec::new(),
            limit_weight: 1e3,
            activity_smoothness: 0.0,
            stages: vec![
                Stage {
                    physics: 1e-3,
                    consistency: 1.0,
                    iterations: 100,
                    perturbation: 0.0,
                },
                Stage {
                    physics: 1.0,
                    consistency: 1.0,
                    iterations: 200,
                    perturbation: 0.01,
                },
            ],
            seed: 0,
            tolerance: 1e-9,
        }
    }
}

/// A contact-invariant problem: a plain problem (model, horizon, time step, effort R, pins,
/// targets) and its contacts.
#[derive(Clone, Debug)]
pub struct ContactProblem {
    /// The plain problem, without control bounds.
    pub problem: Problem,
    /// The contacts.
    pub contact: ContactSpec,
}

impl ContactProblem {
    /// Checks the plain problem and the contact table; every message names the field by its
    /// path in a problem file.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // also rejects NaN weights
    pub fn validate(&self) -> Result<(), ContactError> {
        self.problem
            .validate()
            .map_err(|e| ContactError::Invalid(FieldError::problem(e)))?;
        let p = &self.problem;
        let c = &self.contact;
        let model = &p.model;
        if p.muscles.is_some() {
            // The inner solve eliminates motors; muscles would need their activations there.
            return Err(invalid(
                "muscles",
                "contact-invariant optimization with muscles is not supported yet",
            ));
        }
        if c.sites.is_empty() {
            return Err(invalid("contact.sites", "lists no contact sites"));
        }
        for (i, &s) in c.sites.iter().enumerate() {
            let field = format!("contact.sites[{i}]");
            if s >= model.sites.len() {
                return Err(invalid(field, format!("no site with index {s}")));
            }
            let name = &model.sites[s].name;
            if let Some(j) = c.sites[..i].iter().position(|&t| t == s) {
                return Err(invalid(
                    field,
                    format!("site '{name}' is listed twice (also contact.sites[{j}])"),
                ));
            }
            if !site_moves(model, s) {
                return Err(invalid(
                    field,
                    format!(
                        "site '{name}' does not move with the model (it is fixed to the world): \
                         it cannot make or break contact"
                    ),
                ));
            }
        }
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    format!("contact.{field}"),
                    format!("must be positive, got {v}"),
                ))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    format!("contact.{field}"),
                    format!("must be non-negative, got {v}"),
                ))
            }
        };
        positive("friction", c.friction)?;
        if !(cone::MIN_EDGES..=cone::MAX_EDGES).contains(&c.cone_edges) {
            return Err(invalid(
                "contact.cone_edges",
                format!(
                    "must be between {} and {}, got {}",
                    cone::MIN_EDGES,
                    cone::MAX_EDGES,
                    c.cone_edges
                ),
            ));
        }
        positive("force_weight", c.force_weight)?;
        positive("force_steepness", c.force_steepness)?;
        non_negative("distance_weight", c.distance_weight)?;
        non_negative("slip_weight", c.slip_weight)?;
        non_negative("penetration_weight", c.penetration_weight)?;
        non_negative("limit_weight", c.limit_weight)?;
        non_negative("activity_smoothness", c.activity_smoothness)?;
        non_negative("tolerance", c.tolerance)?;
        if !(c.initial_activity > 0.0 && c.initial_activity < 1.0) {
            return Err(invalid(
                "contact.initial_activity",
                format!(
                    "must lie strictly between 0 and 1, got {}",
                    c.initial_activity
                ),
            ));
        }
        // At least 2 so that a residual over three knots touches at most two neighbouring
        // blocks (eval's block-tridiagonal layout); at most T, since a longer phase only pads
        // the one dense block (P nv + K variables) with fixed knots.
        if !(2..=p.horizon).contains(&c.phase_knots) {
            return Err(invalid(
                "contact.phase_knots",
                format!(
                    "must be between 2 and the horizon ({}), got {}",
                    p.horizon, c.phase_knots
                ),
            ));
        }
        for l in &c.limits {
            let joint = model.joints.get(l.joint).map(|j| j.name.as_str());
            let field = format!("contact.limits.{}", joint.unwrap_or("?"));
            let Some(kind) = model.joints.get(l.joint).map(|j| j.kind) else {
                return Err(invalid(field, format!("no joint with index {}", l.joint)));
            };
            if !kind.is_scalar() {
                return Err(invalid(
                    field,
                    format!(
                        "is a {} joint: limits apply to hinges and slides (a rotation or a \
                         position in space has no single coordinate to bound)",
                        kind.as_str()
                    ),
                ));
            }
            // −∞ and +∞ are fine as one-sided limits; NaN, lower > upper, or a bound that no
            // finite q can meet (lower = +∞, upper = −∞) are not.
            if !(l.lower <= l.upper) || l.lower == f64::INFINITY || l.upper == f64::NEG_INFINITY {
                return Err(invalid(
                    field,
                    format!(
                        "need lower ≤ upper with a finite q between them, got [{}, {}]",
                        l.lower, l.upper
                    ),
                ));
            }
        }
        if c.stages.is_empty() {
            return Err(invalid("contact.stages", "lists no stages"));
        }
        for (i, s) in c.stages.iter().enumerate() {
            positive(&format!("stages[{i}].physics"), s.physics)?;
            non_negative(&format!("stages[{i}].consistency"), s.consistency)?;
            non_negative(&format!("stages[{i}].perturbation"), s.perturbation)?;
        }
        if let Some(i) = p.effort.iter().position(|&r| !(r > 0.0)) {
            return Err(invalid(
                format!("effort[{i}]"),
                "must be positive with contacts, for the inner solve to be well posed",
            ));
        }
        if p.control_bounds.is_some() {
            return Err(invalid(
                "bounds",
                "control bounds are not supported with contacts; set `bounds = false`",
            ));
        }
        if p.dynamics != Enforcement::Hard {
            return Err(invalid("dynamics", DYNAMICS_WITH_CONTACTS));
        }
        if p.velocity_targets.iter().any(|v| v.knot == 0) {
            return Err(invalid("velocity_targets", "knot 0 has no velocity"));
        }
        Ok(())
    }
}
