//! Analytic derivatives of inverse dynamics: ∂τ/∂q, ∂τ/∂v, and M = ∂τ/∂a, in one pass.
//!
//! Derivation (world frame, every dof one hinge or slide with world axis S_k; `k ≼ j` means k is
//! j or an ancestor of j). Rotating joint k moves every body-fixed quantity of its subtree
//! rigidly, except that the velocity and acceleration of k's parent do not move:
//!
//! ```text
//!     ∂v_i/∂q_k  = S_k × v_i + ν_k,                 ν_k = v_λ(k) × S_k
//!     ∂a_i/∂q_k  = S_k × a_i + α_k + ν_k × v_i,     α_k = a_λ(k) × S_k − ν_k × v_λ(k)
//! ```
//!
//! (the second follows from a_i = a_λ(k) + Σ_{k≼l≼i} (S_l qdd_l + v_l × S_l qd_l) and the
//! Jacobi identity). A rigid motion of all quantities leaves τ_j = S_j · F_j unchanged, so only the
//! non-rigid parts contribute, through the per-body linearization of f = I a + v ×* I v:
//!
//! ```text
//!     δf_i = I_i δa + B_i δv,   B_i ν = −I_i (v_i × ν) + ν ×* (I_i v_i) + v_i ×* (I_i ν)
//! ```
//!
//! Summed over subtrees (composites Ic_j = Σ I_i, Bc_j = Σ B_i) this gives, for k ≼ j,
//!
//! ```text
//!     ∂τ_j/∂q_k  = S_j · (Ic_j α_k + Bc_j ν_k)
//!     ∂τ_k/∂q_j  = S_k · (S_j ×* F_j + Ic_j α_j + Bc_j ν_j)          (j strictly below k)
//!     ∂τ_j/∂qd_k = S_j · (Bc_j S_k + 2 Ic_j ν_k)
//!     ∂τ_k/∂qd_j = S_k · (Bc_j S_j + 2 Ic_j ν_j)                      (j strictly below k)
//!     M_jk       = S_j · Ic_j S_k
//! ```
//!
//! since ∂v_i/∂qd_k = S_k and ∂a_i/∂qd_k = 2 ν_k − v_i × S_k. The same structure as Carpentier &
//! Mansard (RSS 2018); cost O(n·depth) 6-vector dot products after O(n) 6×6 work. The
//! tests check every block against central finite differences.
//!
//! **Rotation groups** (a ball joint, a free joint's rotations; see [`super::kinematics`]). The
//! q-derivative of a group dof k is with respect to a body-frame increment of the quaternion,
//! which turns the whole body about S_k: *all three* of the group's axes move rigidly, and the
//! group's parent λ(G) does not. Repeating the derivation with λ(G) for λ(k) gives the same
//! formulas, ν_k = v_λ(G) × S_k and α_k = a_λ(G) × S_k − ν_k × v_λ(G), with two changes: the
//! row formula `S_j · (Ic_j α_k + Bc_j ν_k)` also holds for k later than j in j's group (the
//! rigid turn of S_j cancels that of F_j), and the velocity product of a group dof uses v_λ(G),
//! so that `∂a_i/∂qd_k = 2 ν_k + ω_G × S_k − v_i × S_k` below the group (ω_G its own velocity).

use super::kinematics::{forward_kinematics_inline, Workspace};
use super::rnea::{composite_inertias, rnea_passes_sized};
use super::spatial::{Bilinear, Motion};
use super::JointState;
use crate::model::Model;

/// Inverse dynamics with its derivative blocks, all nv × nv row-major (`d[j * nv + k]` is
/// ∂τ_j/∂x_k).
#[derive(Clone, Debug, PartialEq)]
pub struct Derivatives {
    /// τ, nv.
    pub tau: Vec<f64>,
    /// ∂τ/∂q.
    pub dtau_dq: Vec<f64>,
    /// ∂τ/∂v.
    pub dtau_dv: Vec<f64>,
    /// ∂τ/∂a, the mass matrix (armature included).
    pub mass_matrix: Vec<f64>,
}

impl Derivatives {
    /// Zeroed blocks for a model of `nv` dofs.
    pub fn new(nv: usize) -> Self {
        Derivatives {
            tau: vec![0.0; nv],
            dtau_dq: vec![0.0; nv * nv],
            dtau_dv: vec![0.0; nv * nv],
            mass_matrix: vec![0.0; nv * nv],
        }
    }

    /// The dofs the blocks were made for.
    pub fn nv(&self) -> usize {
        self.tau.len()
    }
}

/// τ(q, v, a), ∂τ/∂q, ∂τ/∂v and M(q) in one pass (conventions of [`super::inverse_dynamics`]).
pub(crate) fn inverse_dynamics_derivatives(
    model: &Model,
    ws: &mut Workspace,
    x: JointState<'_>,
    out: &mut Derivatives,
) {
    pass(true, model, ws, x, out)
}

with_avx2_copy! {
    /// The pass, with forward kinematics first if `kinematics`; without, it reuses the forward
    /// kinematics of the last call, which must have been at this same `q` (saves a third of
    /// the work when only v or a change, e.g. for finite differences in v). The AVX2 copy:
    /// about 3 % on the 27-dof humanoid, `cargo bench --bench pass_timing`.
    pub(super) fn pass(
        kinematics: bool,
        model: &Model,
        ws: &mut Workspace,
        x: JointState<'_>,
        out: &mut Derivatives,
    ) {
        if kinematics {
            forward_kinematics_inline(model, ws, x.q);
        }
        // Trees of hinges and slides get a copy without the rotation groups' lookups, and
        // small ones a copy compiled for their size (unrolled dof loops).
        match (ws.scalar, ws.nv()) {
            (true, 1) => derivatives_sized::<1>(model, ws, x, out),
            (true, 2) => derivatives_sized::<2>(model, ws, x, out),
            (true, 3) => derivatives_sized::<3>(model, ws, x, out),
            (true, 4) => derivatives_sized::<4>(model, ws, x, out),
            (true, nv) => derivatives_with::<true>(nv, model, ws, x, out),
            (false, nv) => derivatives_with::<false>(nv, model, ws, x, out),
        }
    }
}

#[inline(always)]
fn derivatives_sized<const NV: usize>(
    model: &Model,
    ws: &mut Workspace,
    x: JointState<'_>,
    out: &mut Derivatives,
) {
    derivatives_with::<true>(NV, model, ws, x, out)
}

#[inline(always)]
fn derivatives_with<const SCALAR: bool>(
    nv: usize,
    model: &Model,
    ws: &mut Workspace,
    x: JointState<'_>,
    out: &mut Derivatives,
) {
    let JointState { q, v, a } = x;
    rnea_passes_sized::<SCALAR>(nv, model, ws, v, Some(a));
    composite_inertias(ws);

    // A translation-only dof (a slide with only slides above it) moves its subtree without
    // changing any force (Galilean invariance under uniform gravity): its ν and α vanish, its
    // Dq and Dv columns are zero but for the spring and damper, and its bilinear term is never
    // read (no dof that rotates lies above it). Those parts are skipped.
    let root = super::rnea::root_acceleration(model);
    for j in 0..nv {
        if ws.translation_only[j] {
            ws.nu_q[j] = Motion::ZERO;
            ws.alpha_q[j] = Motion::ZERO;
            continue;
        }
        let s = ws.axis[j];
        let (v_parent, a_parent) = match ws.rate_parent_of::<SCALAR>(j) {
            Some(p) => (ws.vel[p], ws.acc[p]),
            None => (Motion::ZERO, root),
        };
        let nu = v_parent.cross(s);
        ws.nu_q[j] = nu;
        ws.alpha_q[j] = a_parent.cross(s) - nu.cross(v_parent);
        ws.bilinear[j] = if ws.carries_body[j] {
            ws.inertia[j].velocity_derivative(ws.vel[j])
        } else {
            Bilinear::ZERO
        };
    }
    velocity_terms::<SCALAR>(nv, ws);
    accumulate_bilinear(nv, ws);

    out.dtau_dq[..nv * nv].fill(0.0);
    out.dtau_dv[..nv * nv].fill(0.0);
    out.mass_matrix[..nv * nv].fill(0.0);
    for j in 0..nv {
        let joint = &model.joints[ws.joint_of::<SCALAR>(j)];
        let s = ws.axis[j];
        let ic = &ws.composite[j];
        let bc: &Bilinear = &ws.bilinear[j];
        let stiffness = if joint.kind.is_scalar() {
            joint.stiffness
        } else {
            0.0
        };
        out.tau[j] = s.dot(ws.force[j])
            + joint.armature * a[j]
            + joint.damping * v[j]
            + super::rnea::spring(joint, q, ws.qpos_of::<SCALAR>(j));
        // Row j, columns k ≼ j: u = Ic_j S_j, w = Bc_jᵀ S_j, so that
        // S_j · (Ic_j x) = x · u and S_j · (Bc_j x) = x · w.
        let u = ic.apply(s);
        if ws.translation_only[j] {
            // Every k ≼ j is translation-only too: only the mass matrix row is not zero.
            for &k in ws.self_and_ancestors(j) {
                let m = ws.axis[k].dot(u);
                out.mass_matrix[j * nv + k] = m;
                out.mass_matrix[k * nv + j] = m;
            }
            out.mass_matrix[j * nv + j] += joint.armature;
            out.dtau_dq[j * nv + j] += stiffness;
            out.dtau_dv[j * nv + j] += joint.damping;
            continue;
        }
        let w = bc.apply_transpose(s);
        let (row_q, row_v) = (
            &mut out.dtau_dq[j * nv..(j + 1) * nv],
            &mut out.dtau_dv[j * nv..(j + 1) * nv],
        );
        for &k in ws.self_and_ancestors(j) {
            let (sk, nu, alpha) = (ws.axis[k], ws.nu_q[k], ws.alpha_q[k]);
            row_q[k] = alpha.dot(u) + nu.dot(w);
            row_v[k] = sk.dot(w) + ws.nu_v[k].dot(u);
            // M_jk = S_k · Ic_j S_j (the composite-rigid-body formula of `fill_mass_matrix`).
            let m = sk.dot(u);
            out.mass_matrix[j * nv + k] = m;
            out.mass_matrix[k * nv + j] = m;
        }
        // The later dofs of j's rotation group turn S_j too: the row formula holds for them.
        let group = ws.group_of::<SCALAR>(j);
        if let Some(g) = group {
            for (k, entry) in row_q.iter_mut().enumerate().take(g + 3).skip(j + 1) {
                *entry = ws.alpha_q[k].dot(u) + ws.nu_q[k].dot(w);
            }
        }
        out.mass_matrix[j * nv + j] += joint.armature;
        // Column j, rows k strictly above j (outside j's group, done by its rows).
        let g = s.cross_force(ws.force[j]) + ic.apply(ws.alpha_q[j]) + bc.apply(ws.nu_q[j]);
        let e = bc.apply(s) + ic.apply(ws.nu_v[j]);
        for &k in ws.ancestors(j) {
            let sk = ws.axis[k];
            if group.is_none_or(|g| k < g) {
                out.dtau_dq[k * nv + j] = sk.dot(g);
            }
            out.dtau_dv[k * nv + j] = sk.dot(e);
        }
        out.dtau_dq[j * nv + j] += stiffness;
        out.dtau_dv[j * nv + j] += joint.damping;
    }
    if model.fluid.is_active() {
        // τ's fluid term now, while the workspace holds this pass; its derivatives by
        // differences in a scratch workspace (see `fluid`).
        super::fluid::add_fluid_forces(model, ws, &model.fluid, &mut out.tau[..nv]);
        let mut scratch = ws.clone();
        super::fluid::add_fluid_derivatives(
            model,
            &model.fluid,
            &mut scratch,
            q,
            v,
            &mut out.dtau_dq[..nv * nv],
            &mut out.dtau_dv[..nv * nv],
        );
    }
    if !model.tendons.is_empty() {
        super::rnea::add_tendon_forces(model, ws, x, &mut out.tau[..nv]);
        super::rnea::add_tendon_derivatives(
            model,
            ws,
            q,
            &mut out.dtau_dq[..nv * nv],
            &mut out.dtau_dv[..nv * nv],
            &mut out.mass_matrix[..nv * nv],
        );
    }
}

/// `nu_v` from `nu_q` and the velocities: 2ν_k, plus `ω_G × S_k` in a rotation group (see the
/// module docs).
#[inline(always)]
fn velocity_terms<const SCALAR: bool>(nv: usize, ws: &mut Workspace) {
    for j in 0..nv {
        ws.nu_v[j] = match ws.group_of::<SCALAR>(j) {
            None => ws.nu_q[j] * 2.0,
            Some(g) => {
                let before = ws.rate_parent[j].map_or(Motion::ZERO, |p| ws.vel[p]);
                let own = ws.vel[g + 2] - before;
                ws.nu_q[j] * 2.0 + own.cross(ws.axis[j])
            }
        };
    }
}

/// Composite bilinear terms Bc_j = Σ B_i over j's subtree, into dofs that rotate: a
/// translation-only dof's term is never read (nor set), and its ancestors are translation-only
/// too.
#[inline(always)]
fn accumulate_bilinear(nv: usize, ws: &mut Workspace) {
    for j in (0..nv).rev() {
        match ws.dof_parent[j] {
            Some(p) if !ws.translation_only[p] => {
                let b = ws.bilinear[j];
                ws.bilinear[p] += b;
            }
            _ => {}
        }
    }
}

/// `∂(∂τ/∂v)/∂v_k` (nv × nv row-major, `out[j * nv + l]` = ∂²τ_j/∂v_l∂v_k) at the configuration
/// of the last [`inverse_dynamics_derivatives`] (its kinematics and composite inertias are
/// reused). τ is quadratic in v, so ∂τ/∂v is affine in v and this is its formula evaluated at the
/// unit velocity `e_k` without the damping constant: exact, and about a third of a derivative
/// pass (no accelerations, forces, ∂τ/∂q or mass matrix).
pub(crate) fn velocity_hessian_column(ws: &mut Workspace, k: usize, out: &mut [f64]) {
    let nv = ws.nv();
    for j in 0..nv {
        let parent = ws.dof_parent[j].map_or(Motion::ZERO, |p| ws.vel[p]);
        let rate = ws.rate_parent[j].map_or(Motion::ZERO, |p| ws.vel[p]);
        let s = ws.axis[j];
        ws.nu_q[j] = rate.cross(s);
        ws.vel[j] = if j == k { parent + s } else { parent };
    }
    velocity_terms::<false>(nv, ws);
    for j in 0..nv {
        if ws.translation_only[j] {
            continue;
        }
        // Outside k's subtree the velocity is zero, and so is the bilinear term.
        ws.bilinear[j] = if !ws.carries_body[j] || ws.vel[j] == Motion::ZERO {
            Bilinear::ZERO
        } else {
            ws.inertia[j].velocity_derivative(ws.vel[j])
        };
    }
    accumulate_bilinear(nv, ws);
    out.fill(0.0);
    for j in 0..nv {
        if ws.translation_only[j] {
            // Its row and column vanish (see `derivatives_with`).
            continue;
        }
        let s = ws.axis[j];
        let ic = &ws.composite[j];
        let bc = &ws.bilinear[j];
        let u = ic.apply(s);
        let w = bc.apply_transpose(s);
        for &l in ws.self_and_ancestors(j) {
            out[j * nv + l] = ws.axis[l].dot(w) + ws.nu_v[l].dot(u);
        }
        let e = bc.apply(s) + ic.apply(ws.nu_v[j]);
        for &l in ws.ancestors(j) {
            out[l * nv + j] = ws.axis[l].dot(e);
        }
    }
}
