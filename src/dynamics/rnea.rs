//! Recursive Newton-Euler inverse dynamics and the composite-rigid-body mass matrix, world frame.
//!
//! Forward pass over dofs j (parent λ(j), world axis S_j, gravity entering as a_root = (0, −g)):
//!
//! ```text
//!     v_j = v_λ + S_j qd_j
//!     a_j = a_λ + S_j qdd_j + v_λ × S_j qd_j
//!     f_j = I_j a_j + v_j ×* I_j v_j
//! ```
//!
//! backward pass `F_λ += F_j`, and `tau_j = S_j · F_j` (Featherstone, RBDA §5.3, in world
//! coordinates). The mass matrix is `M_jk = S_j · Ic_j S_k` for k an ancestor of j, with Ic the
//! composite inertia of j's subtree (RBDA §6.2).

use super::kinematics::{forward_kinematics, Workspace};
use super::spatial::{Force, Motion};
use crate::model::Model;

/// The root "acceleration" that makes gravity act on every body: `(0, −g)`.
#[inline]
pub(crate) fn root_acceleration(model: &Model) -> Motion {
    Motion::new(glam::DVec3::ZERO, -model.gravity)
}

/// Forward and backward RNEA passes after [`forward_kinematics`]; leaves v, a and the subtree
/// forces F_j in the workspace. `a = None` means zero joint acceleration (the bias force).
pub(crate) fn rnea_passes(model: &Model, ws: &mut Workspace, v: &[f64], a: Option<&[f64]>) {
    rnea_passes_sized(ws.nv(), model, ws, v, a)
}

/// [`rnea_passes`] with `nv` passed in (a constant where the caller is compiled per size).
#[inline(always)]
pub(crate) fn rnea_passes_sized(
    nv: usize,
    model: &Model,
    ws: &mut Workspace,
    v: &[f64],
    a: Option<&[f64]>,
) {
    let root = root_acceleration(model);
    for j in 0..nv {
        let s = ws.axis[j];
        let (v_parent, a_parent) = match ws.dof_parent[j] {
            Some(p) => (ws.vel[p], ws.acc[p]),
            None => (Motion::ZERO, root),
        };
        let vj = v_parent + s * v[j];
        let qdd = a.map_or(0.0, |a| a[j]);
        let aj = a_parent + s * qdd + v_parent.cross(s) * v[j];
        let inertia = &ws.inertia[j];
        ws.vel[j] = vj;
        ws.acc[j] = aj;
        ws.force[j] = inertia.apply(aj) + vj.cross_force(inertia.apply(vj));
    }
    for j in (0..nv).rev() {
        if let Some(p) = ws.dof_parent[j] {
            let f = ws.force[j];
            ws.force[p] += f;
        }
    }
}

/// Inverse dynamics `tau = M(q) a + bias(q, v) − passive(q, v)` (MuJoCo's `mj_inverse` without
/// constraints). All slices have length nv.
pub(crate) fn inverse_dynamics(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    tau: &mut [f64],
) {
    forward_kinematics(model, ws, q);
    rnea_passes(model, ws, v, Some(a));
    for (j, joint) in model.joints.iter().enumerate() {
        tau[j] = ws.axis[j].dot(ws.force[j])
            + joint.armature * a[j]
            + joint.damping * v[j]
            + joint.stiffness * (q[j] - joint.springref);
    }
}

/// The bias force: Coriolis, centrifugal and gravity terms (MuJoCo's `qfrc_bias`).
pub(crate) fn bias_force(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    bias: &mut [f64],
) {
    forward_kinematics(model, ws, q);
    rnea_passes(model, ws, v, None);
    for (j, b) in bias.iter_mut().enumerate() {
        *b = ws.axis[j].dot(ws.force[j]);
    }
}

/// Composite inertias Ic_j (sum over j's subtree) after [`forward_kinematics`].
#[inline(always)]
pub(crate) fn composite_inertias(ws: &mut Workspace) {
    ws.composite.copy_from_slice(&ws.inertia);
    for j in (0..ws.nv()).rev() {
        if let Some(p) = ws.dof_parent[j] {
            let c = ws.composite[j];
            ws.composite[p] += c;
        }
    }
    ws.composites_ready = true;
}

/// Fills `out` (nv × nv, row-major) with `M_jk = S_j · Ic_j S_k` for k ≼ j and its mirror image,
/// given composite inertias. Armature is added on the diagonal.
pub(crate) fn fill_mass_matrix(model: &Model, ws: &Workspace, out: &mut [f64]) {
    let nv = ws.nv();
    out.fill(0.0);
    for j in 0..nv {
        let u: Force = ws.composite[j].apply(ws.axis[j]);
        out[j * nv + j] = ws.axis[j].dot(u) + model.joints[j].armature;
        for &k in ws.ancestors(j) {
            let m = ws.axis[k].dot(u);
            out[j * nv + k] = m;
            out[k * nv + j] = m;
        }
    }
}

/// The joint-space mass matrix M(q), nv × nv row-major (MuJoCo's `mj_fullM`).
pub(crate) fn mass_matrix(model: &Model, ws: &mut Workspace, q: &[f64], out: &mut [f64]) {
    forward_kinematics(model, ws, q);
    composite_inertias(ws);
    fill_mass_matrix(model, ws, out);
}
