//! The public entry points of [`super`]: each checks its arguments (slice lengths, site
//! indices, the workspace's topology; Pinocchio's argument checks) and returns
//! [`DynamicsError`] instead of panicking, then runs the unchecked algorithm. The crate's own
//! hot loops (the evaluators) call the unchecked functions ([`super::unchecked`]) with sizes they
//! fixed once.

use super::derivatives::{self, Derivatives};
use super::kinematics::{self, Workspace};
use super::rnea;
use super::JointState;
use crate::model::Model;
use glam::DVec3;

/// A dynamics call whose arguments do not fit the model.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DynamicsError {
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
    /// An index names no site (or body, dof) of the model.
    #[error("{argument} is {index}, but the model has {count}")]
    Index {
        /// The parameter's name.
        argument: &'static str,
        /// The index passed.
        index: usize,
        /// How many sites (or bodies, dofs) the model has.
        count: usize,
    },
    /// The workspace was made for a model of another topology ([`Workspace::fits`]).
    #[error("the workspace was made for another model ({actual} dofs, {bodies} bodies; the model has {expected} dofs, {model_bodies} bodies)")]
    Workspace {
        /// The model's dofs.
        expected: usize,
        /// The workspace's dofs.
        actual: usize,
        /// The workspace's bodies.
        bodies: usize,
        /// The model's bodies.
        model_bodies: usize,
    },
    /// [`velocity_hessian_column`] reads the composite inertias of an earlier
    /// [`inverse_dynamics_derivatives`] (or [`mass_matrix`]) at the current configuration.
    #[error(
        "velocity_hessian_column needs inverse_dynamics_derivatives (or mass_matrix) first, \
         with no forward_kinematics since"
    )]
    NoDerivativePass,
    /// [`inverse_dynamics_derivatives_at_same_q`] reuses an earlier call's kinematics.
    #[error("inverse_dynamics_derivatives_at_same_q needs forward kinematics at q first")]
    NoKinematics,
    /// The mass matrix at the reference configuration is not positive definite, so the
    /// actuators' `acc0` ([`super::Actuation::acc0`]) does not exist.
    #[error("the mass matrix at the reference configuration is not positive definite")]
    SingularMassMatrix,
}

/// `Err(Length)` unless `slice` has `expected` elements.
pub(super) fn length<T>(
    argument: &'static str,
    slice: &[T],
    expected: usize,
) -> Result<(), DynamicsError> {
    if slice.len() == expected {
        Ok(())
    } else {
        Err(DynamicsError::Length {
            argument,
            expected,
            actual: slice.len(),
        })
    }
}

/// The workspace serves the model (the same dof and body counts; the cheap part of
/// [`Workspace::fits`], which is what indexing depends on).
fn workspace(model: &Model, ws: &Workspace) -> Result<(), DynamicsError> {
    if ws.nv() == model.nv() && ws.body_dof.len() == model.bodies.len() {
        Ok(())
    } else {
        Err(DynamicsError::Workspace {
            expected: model.nv(),
            actual: ws.nv(),
            bodies: ws.body_dof.len(),
            model_bodies: model.bodies.len(),
        })
    }
}

fn site(model: &Model, s: usize) -> Result<(), DynamicsError> {
    if s < model.sites.len() {
        Ok(())
    } else {
        Err(DynamicsError::Index {
            argument: "site",
            index: s,
            count: model.sites.len(),
        })
    }
}

/// The workspace, then q (nq), v and a (nv).
fn state(
    model: &Model,
    ws: &Workspace,
    q: &[f64],
    v: &[f64],
    a: Option<&[f64]>,
) -> Result<(), DynamicsError> {
    workspace(model, ws)?;
    length("q", q, model.nq())?;
    // The workspace serves the model: its dof count is the model's (without summing again).
    length("v", v, ws.nv())?;
    a.map_or(Ok(()), |a| length("a", a, ws.nv()))
}

/// Every buffer of `out` sized for the model (whose dof count `ws` has, after [`state`]).
fn derivatives_out(ws: &Workspace, out: &Derivatives) -> Result<(), DynamicsError> {
    let nv = ws.nv();
    length("out.tau", &out.tau, nv)?;
    length("out.dtau_dq", &out.dtau_dq, nv * nv)?;
    length("out.dtau_dv", &out.dtau_dv, nv * nv)?;
    length("out.mass_matrix", &out.mass_matrix, nv * nv)
}

/// Computes body poses, joint axes and lumped inertias at configuration `q` (length nq).
pub fn forward_kinematics(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
) -> Result<(), DynamicsError> {
    workspace(model, ws)?;
    length("q", q, model.nq())?;
    kinematics::forward_kinematics(model, ws, q);
    Ok(())
}

/// World position of site `s` after [`forward_kinematics`].
pub fn site_position(model: &Model, ws: &Workspace, s: usize) -> Result<DVec3, DynamicsError> {
    workspace(model, ws)?;
    site(model, s)?;
    Ok(kinematics::site_position(model, ws, s))
}

/// Translational Jacobian of site `s` after [`forward_kinematics`]: `out` is 3 × nv, row-major,
/// with `d p / d t = J v`.
pub fn site_jacobian(
    model: &Model,
    ws: &Workspace,
    s: usize,
    out: &mut [f64],
) -> Result<(), DynamicsError> {
    workspace(model, ws)?;
    site(model, s)?;
    length("out", out, 3 * model.nv())?;
    kinematics::site_jacobian(model, ws, s, out);
    Ok(())
}

/// Inverse dynamics `tau = M(q) a + bias(q, v) − passive(q, v)` (MuJoCo's `mj_inverse` without
/// constraints); q has length nq, the others nv.
pub fn inverse_dynamics(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    tau: &mut [f64],
) -> Result<(), DynamicsError> {
    state(model, ws, q, v, Some(a))?;
    length("tau", tau, ws.nv())?;
    rnea::inverse_dynamics(model, ws, JointState { q, v, a }, tau);
    Ok(())
}

/// The bias force: Coriolis, centrifugal and gravity terms (MuJoCo's `qfrc_bias`).
pub fn bias_force(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    bias: &mut [f64],
) -> Result<(), DynamicsError> {
    state(model, ws, q, v, None)?;
    length("bias", bias, ws.nv())?;
    rnea::bias_force(model, ws, q, v, bias);
    Ok(())
}

/// The joint-space mass matrix M(q), nv × nv row-major (MuJoCo's `mj_fullM`).
pub fn mass_matrix(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    out: &mut [f64],
) -> Result<(), DynamicsError> {
    workspace(model, ws)?;
    length("q", q, model.nq())?;
    length("out", out, model.nv() * model.nv())?;
    rnea::mass_matrix(model, ws, q, out);
    Ok(())
}

/// τ(q, v, a), ∂τ/∂q, ∂τ/∂v and M(q) in one pass (conventions of [`inverse_dynamics`]).
pub fn inverse_dynamics_derivatives(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    out: &mut Derivatives,
) -> Result<(), DynamicsError> {
    state(model, ws, q, v, Some(a))?;
    derivatives_out(ws, out)?;
    derivatives::inverse_dynamics_derivatives(model, ws, JointState { q, v, a }, out);
    Ok(())
}

/// [`inverse_dynamics_derivatives`] reusing the forward kinematics of the last call, which must
/// have been at this same `q` (saves a third of the work when only v or a change, e.g. for
/// finite differences in v). `Err(NoKinematics)` where the workspace has no kinematics yet.
pub fn inverse_dynamics_derivatives_at_same_q(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    out: &mut Derivatives,
) -> Result<(), DynamicsError> {
    state(model, ws, q, v, Some(a))?;
    derivatives_out(ws, out)?;
    if !ws.kinematics_ready {
        return Err(DynamicsError::NoKinematics);
    }
    derivatives::pass(false, model, ws, JointState { q, v, a }, out);
    Ok(())
}

/// `∂(∂τ/∂v)/∂v_k` (nv × nv row-major, `out[j * nv + l]` = ∂²τ_j/∂v_l∂v_k) at the configuration
/// of the last [`inverse_dynamics_derivatives`] or [`mass_matrix`], whose kinematics and
/// composite inertias it reuses: `Err(NoDerivativePass)` where there is none since the last
/// [`forward_kinematics`] (or none at all). The rigid-body terms only: a model's fluid forces
/// (`Model::fluid`) are not quadratic in v and are left out.
pub fn velocity_hessian_column(
    ws: &mut Workspace,
    k: usize,
    out: &mut [f64],
) -> Result<(), DynamicsError> {
    let nv = ws.nv();
    if k >= nv {
        return Err(DynamicsError::Index {
            argument: "k",
            index: k,
            count: nv,
        });
    }
    length("out", out, nv * nv)?;
    if !ws.composites_ready {
        return Err(DynamicsError::NoDerivativePass);
    }
    derivatives::velocity_hessian_column(ws, k, out);
    Ok(())
}
