//! Rigid-body dynamics in f64 for hinge/slide trees: forward kinematics, RNEA inverse dynamics,
//! the mass matrix (composite rigid bodies), site positions and Jacobians, and the derivative
//! blocks ∂τ/∂q and ∂τ/∂v.
//!
//! Everything is computed in the world frame (as Pinocchio's derivative algorithms do,
//! Carpentier & Mansard, "Analytical derivatives of rigid body dynamics algorithms", RSS 2018),
//! which makes the derivative of any body-fixed quantity with respect to an ancestor joint a
//! single spatial cross product. Callers own a [`Workspace`] made once per model topology;
//! nothing here allocates.
//!
//! Sign conventions follow MuJoCo's `mj_inverse`:
//!
//! ```text
//!     tau = M(q) a + bias(q, v) − passive(q, v)
//!     bias    = Coriolis, centrifugal and gravity forces (MuJoCo's qfrc_bias)
//!     passive = −damping v − stiffness (q − springref)
//! ```
//!
//! with the joint armature added to the diagonal of M.

pub mod derivatives;
pub mod kinematics;
pub mod lanes;
pub mod rnea;
pub mod simulate;
pub mod spatial;

pub use derivatives::{
    inverse_dynamics_derivatives, inverse_dynamics_derivatives_at_same_q, velocity_hessian_column,
    Derivatives,
};
pub use kinematics::{forward_kinematics, site_jacobian, site_position, Workspace};
pub use rnea::{bias_force, inverse_dynamics, mass_matrix};
