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
use super::JointState;
use crate::model::Model;

/// The root "acceleration" that makes gravity act on every body: `(0, −g)`.
#[inline]
pub(crate) fn root_acceleration(model: &Model) -> Motion {
    Motion::new(glam::DVec3::ZERO, -model.gravity)
}

/// Forward and backward RNEA passes after [`forward_kinematics`]; leaves v, a and the subtree
/// forces F_j in the workspace. `a = None` means zero joint acceleration (the bias force).
pub(crate) fn rnea_passes(model: &Model, ws: &mut Workspace, v: &[f64], a: Option<&[f64]>) {
    if ws.scalar {
        rnea_passes_sized::<true>(ws.nv(), model, ws, v, a)
    } else {
        rnea_passes_sized::<false>(ws.nv(), model, ws, v, a)
    }
}

/// [`rnea_passes`] with `nv` passed in (a constant where the caller is compiled per size), for
/// trees of hinges and slides alone (`SCALAR`) or any tree.
#[inline(always)]
pub(crate) fn rnea_passes_sized<const SCALAR: bool>(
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
        // The velocity-product term uses the rate parent (the parent but in a rotation group).
        let v_rate = match ws.rate_parent_of::<SCALAR>(j) {
            r if r == ws.dof_parent[j] => v_parent,
            Some(r) => ws.vel[r],
            None => Motion::ZERO,
        };
        let vj = v_parent + s * v[j];
        let qdd = a.map_or(0.0, |a| a[j]);
        let aj = a_parent + s * qdd + v_rate.cross(s) * v[j];
        let inertia = &ws.inertia[j];
        ws.vel[j] = vj;
        ws.acc[j] = aj;
        ws.force[j] = if ws.carries_body[j] {
            inertia.apply(aj) + vj.cross_force(inertia.apply(vj))
        } else {
            Force::ZERO
        };
    }
    for j in (0..nv).rev() {
        if let Some(p) = ws.dof_parent[j] {
            let f = ws.force[j];
            ws.force[p] += f;
        }
    }
}

with_avx2_copy! {
    /// Inverse dynamics `tau = M(q) a + bias(q, v) − passive(q, v)` (MuJoCo's `mj_inverse`
    /// without constraints). All slices have length nv.
    pub(crate) fn inverse_dynamics(
        model: &Model,
        ws: &mut Workspace,
        x: JointState<'_>,
        tau: &mut [f64],
    ) {
        super::kinematics::forward_kinematics_inline(model, ws, x.q);
        if ws.scalar {
            joint_forces::<true>(model, ws, x, tau)
        } else {
            joint_forces::<false>(model, ws, x, tau)
        }
        add_tendon_forces(model, ws, x, tau);
        if model.fluid.is_active() {
            super::fluid::add_fluid_forces(model, ws, &model.fluid, tau);
        }
    }
}

/// The RNEA passes and `tau_j = S_j · F_j` plus the joint's armature, damper and spring, for
/// trees of hinges and slides alone (`SCALAR`) or any tree.
#[inline(always)]
fn joint_forces<const SCALAR: bool>(
    model: &Model,
    ws: &mut Workspace,
    JointState { q, v, a }: JointState<'_>,
    tau: &mut [f64],
) {
    rnea_passes_sized::<SCALAR>(ws.nv(), model, ws, v, Some(a));
    for j in 0..ws.nv() {
        let joint = &model.joints[ws.joint_of::<SCALAR>(j)];
        tau[j] = ws.axis[j].dot(ws.force[j])
            + joint.armature * a[j]
            + joint.damping * v[j]
            + spring(joint, q, ws.qpos_of::<SCALAR>(j));
    }
}

/// A hinge's or slide's spring force `stiffness (q − springref)` (zero for ball and free
/// joints, whose springs the loaders refuse).
#[inline(always)]
pub(crate) fn spring(joint: &crate::model::Joint, q: &[f64], qa: usize) -> f64 {
    if joint.stiffness == 0.0 || !joint.kind.is_scalar() {
        0.0
    } else {
        joint.stiffness * (q[qa] - joint.springref)
    }
}

/// A fixed tendon's length and rate: `L = Σ c_i q_i`, `L̇ = Σ c_i v_i`.
fn tendon_state(tendon: &crate::model::Tendon, ws: &Workspace, q: &[f64], v: &[f64]) -> (f64, f64) {
    let mut length = 0.0;
    let mut rate = 0.0;
    for &(j, c) in &tendon.joints {
        length += c * q[ws.joint_qpos[j]];
        rate += c * v[ws.joint_dof[j]];
    }
    (length, rate)
}

/// The spring's stretch outside the dead band `[low, high]` (MuJoCo's `mj_passive`).
fn tendon_stretch(tendon: &crate::model::Tendon, length: f64) -> f64 {
    let [low, high] = tendon.springlength;
    if length > high {
        length - high
    } else if length < low {
        length - low
    } else {
        0.0
    }
}

/// Adds the fixed tendons' terms to tau: `c (k·stretch + b·L̇ + armature·cᵀa)` per tendon (the
/// passive spring and damper enter with the sign of [`inverse_dynamics`]).
pub(crate) fn add_tendon_forces(
    model: &Model,
    ws: &Workspace,
    JointState { q, v, a }: JointState<'_>,
    tau: &mut [f64],
) {
    for tendon in &model.tendons {
        let (length, rate) = tendon_state(tendon, ws, q, v);
        let accel: f64 = tendon
            .joints
            .iter()
            .map(|&(j, c)| c * a[ws.joint_dof[j]])
            .sum();
        let force = tendon.stiffness * tendon_stretch(tendon, length)
            + tendon.damping * rate
            + tendon.armature * accel;
        if force != 0.0 {
            for &(j, c) in &tendon.joints {
                tau[ws.joint_dof[j]] += c * force;
            }
        }
    }
}

/// Adds the fixed tendons' terms to the derivative blocks (row-major nv × nv): `k c cᵀ` to
/// ∂τ/∂q outside the dead band, `b c cᵀ` to ∂τ/∂v, `armature c cᵀ` to M.
pub(crate) fn add_tendon_derivatives(
    model: &Model,
    ws: &Workspace,
    q: &[f64],
    dq: &mut [f64],
    dv: &mut [f64],
    mass: &mut [f64],
) {
    let nv = ws.nv();
    for tendon in &model.tendons {
        let length: f64 = tendon
            .joints
            .iter()
            .map(|&(j, c)| c * q[ws.joint_qpos[j]])
            .sum();
        let [low, high] = tendon.springlength;
        let k = if length > high || length < low {
            tendon.stiffness
        } else {
            0.0
        };
        for &(i, ci) in &tendon.joints {
            for &(j, cj) in &tendon.joints {
                let at = ws.joint_dof[i] * nv + ws.joint_dof[j];
                dq[at] += k * ci * cj;
                dv[at] += tendon.damping * ci * cj;
                mass[at] += tendon.armature * ci * cj;
            }
        }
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
        out[j * nv + j] = ws.axis[j].dot(u) + model.joints[ws.dof_joint[j]].armature;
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
    add_tendon_armature(model, ws, out);
}

/// Adds `armature c cᵀ` of every fixed tendon to a mass matrix (nv × nv row-major).
pub(crate) fn add_tendon_armature(model: &Model, ws: &Workspace, out: &mut [f64]) {
    let nv = ws.nv();
    for tendon in model.tendons.iter().filter(|t| t.armature != 0.0) {
        for &(i, ci) in &tendon.joints {
            for &(j, cj) in &tendon.joints {
                out[ws.joint_dof[i] * nv + ws.joint_dof[j]] += tendon.armature * ci * cj;
            }
        }
    }
}
