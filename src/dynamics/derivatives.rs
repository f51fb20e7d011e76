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

use super::kinematics::{forward_kinematics, Workspace};
use super::rnea::{composite_inertias_sized, joint_force, rnea_passes_sized, root_acceleration};
use super::spatial::{Bilinear, Motion, Real, Vector3};
use crate::model::Model;

/// Inverse dynamics with its derivative blocks, all nv × nv row-major (`d[j * nv + k]` is
/// ∂τ_j/∂x_k).
#[derive(Clone, Debug, PartialEq)]
pub struct Derivatives {
    pub tau: Vec<f64>,
    pub dtau_dq: Vec<f64>,
    pub dtau_dv: Vec<f64>,
    /// ∂τ/∂a, the mass matrix (armature included).
    pub mass_matrix: Vec<f64>,
}

impl Derivatives {
    pub fn new(nv: usize) -> Self {
        Derivatives {
            tau: vec![0.0; nv],
            dtau_dq: vec![0.0; nv * nv],
            dtau_dv: vec![0.0; nv * nv],
            mass_matrix: vec![0.0; nv * nv],
        }
    }

    pub fn nv(&self) -> usize {
        self.tau.len()
    }
}

/// τ(q, v, a), ∂τ/∂q, ∂τ/∂v and M(q) in one pass (conventions of [`super::inverse_dynamics`]).
pub(crate) fn inverse_dynamics_derivatives(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    out: &mut Derivatives,
) {
    forward_kinematics(model, ws, q);
    inverse_dynamics_derivatives_at_same_q(model, ws, q, v, a, out);
}

/// [`inverse_dynamics_derivatives`] reusing the forward kinematics of the last call, which must
/// have been at this same `q` (saves a third of the work when only v or a change, e.g. for
/// finite differences in v).
pub(crate) fn inverse_dynamics_derivatives_at_same_q(
    model: &Model,
    ws: &mut Workspace,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    out: &mut Derivatives,
) {
    let blocks = Blocks {
        tau: &mut out.tau,
        dq: &mut out.dtau_dq,
        dv: &mut out.dtau_dv,
        mass: &mut out.mass_matrix,
    };
    by_size!(ws.nv(), derivative_pass(model, ws, q, v, a, blocks))
}

/// Where [`derivative_pass`] writes: τ (nv) and ∂τ/∂q, ∂τ/∂v, M (nv × nv row-major).
pub(crate) struct Blocks<'a, R> {
    pub(crate) tau: &'a mut [R],
    pub(crate) dq: &'a mut [R],
    pub(crate) dv: &'a mut [R],
    pub(crate) mass: &'a mut [R],
}

/// The derivative pass after forward kinematics, for any vector type (one knot per lane of
/// `V`), `nv` passed in (a constant where the caller is compiled per size).
#[inline(always)]
pub(crate) fn derivative_pass<V: Vector3>(
    nv: usize,
    model: &Model,
    ws: &mut Workspace<V>,
    q: &[V::Real],
    v: &[V::Real],
    a: &[V::Real],
    out: Blocks<V::Real>,
) {
    rnea_passes_sized(nv, model, ws, v, Some(a));
    composite_inertias_sized(nv, ws);

    // A translation-only dof (a slide with only slides above it) moves its subtree without
    // changing any force (Galilean invariance under uniform gravity): its ν and α vanish, its
    // Dq and Dv columns are zero but for the spring and damper, and its bilinear term is never
    // read (no dof that rotates lies above it). Those parts are skipped.
    let root = root_acceleration(model);
    for j in 0..nv {
        if ws.translation_only[j] {
            ws.nu_q[j] = Motion::ZERO;
            ws.alpha_q[j] = Motion::ZERO;
            continue;
        }
        let s = ws.axis[j];
        let (v_parent, a_parent) = match ws.dof_parent[j] {
            Some(p) => (ws.vel[p], ws.acc[p]),
            None => (Motion::ZERO, root),
        };
        let nu = v_parent.cross(s);
        ws.nu_q[j] = nu;
        ws.alpha_q[j] = a_parent.cross(s) - nu.cross(v_parent);
        ws.bilinear[j] = ws.inertia[j].velocity_derivative(ws.vel[j]);
    }
    accumulate_bilinear(nv, ws);

    let Blocks { tau, dq, dv, mass } = out;
    for x in [&mut *dq, &mut *dv, &mut *mass] {
        x[..nv * nv].fill(V::Real::ZERO);
    }
    for j in 0..nv {
        let joint = &model.joints[j];
        let s = ws.axis[j];
        let ic = &ws.composite[j];
        tau[j] = joint_force(model, ws, j, q, v, a);
        // Row j, columns k ≼ j: u = Ic_j S_j, w = Bc_jᵀ S_j, so that
        // S_j · (Ic_j x) = x · u and S_j · (Bc_j x) = x · w.
        let u = ic.apply(s);
        let (armature, stiffness, damping) = (
            V::Real::splat(joint.armature),
            V::Real::splat(joint.stiffness),
            V::Real::splat(joint.damping),
        );
        if ws.translation_only[j] {
            // Every k ≼ j is translation-only too: only the mass matrix row is not zero.
            for &k in ws.self_and_ancestors(j) {
                let m = ws.axis[k].dot(u);
                mass[j * nv + k] = m;
                mass[k * nv + j] = m;
            }
            mass[j * nv + j] += armature;
            dq[j * nv + j] += stiffness;
            dv[j * nv + j] += damping;
            continue;
        }
        let bc: &Bilinear<V> = &ws.bilinear[j];
        let w = bc.apply_transpose(s);
        for &k in ws.self_and_ancestors(j) {
            let (sk, nu, alpha) = (ws.axis[k], ws.nu_q[k], ws.alpha_q[k]);
            dq[j * nv + k] = alpha.dot(u) + nu.dot(w);
            dv[j * nv + k] = sk.dot(w) + nu.dot(u) * 2.0;
            // M_jk = S_k · Ic_j S_j (the composite-rigid-body formula of `fill_mass_matrix`).
            let m = sk.dot(u);
            mass[j * nv + k] = m;
            mass[k * nv + j] = m;
        }
        mass[j * nv + j] += armature;
        // Column j, rows k strictly above j.
        let g = s.cross_force(ws.force[j]) + ic.apply(ws.alpha_q[j]) + bc.apply(ws.nu_q[j]);
        let e = bc.apply(s) + ic.apply(ws.nu_q[j]) * 2.0;
        for &k in ws.ancestors(j) {
            let sk = ws.axis[k];
            dq[k * nv + j] = sk.dot(g);
            dv[k * nv + j] = sk.dot(e);
        }
        dq[j * nv + j] += stiffness;
        dv[j * nv + j] += damping;
    }
}

/// Composite bilinear terms Bc_j = Σ B_i over j's subtree, into dofs that rotate: a
/// translation-only dof's term is never read (nor set), and its ancestors are translation-only
/// too.
#[inline(always)]
fn accumulate_bilinear<V: Vector3>(nv: usize, ws: &mut Workspace<V>) {
    for j in (0..nv).rev() {
        match ws.dof_parent[j] {
            Some(p) if !ws.translation_only[p] => {
                // p < j: the parent comes first (no copy of a lane bilinear term).
                let (head, tail) = ws.bilinear.split_at_mut(j);
                head[p] += &tail[0];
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
    velocity_column_sized(ws.nv(), ws, k, out)
}

/// [`velocity_hessian_column`] for any vector type, `nv` passed in.
#[inline(always)]
pub(crate) fn velocity_column_sized<V: Vector3>(
    nv: usize,
    ws: &mut Workspace<V>,
    k: usize,
    out: &mut [V::Real],
) {
    for j in 0..nv {
        let parent = ws.dof_parent[j].map_or(Motion::ZERO, |p| ws.vel[p]);
        let s = ws.axis[j];
        ws.nu_q[j] = parent.cross(s);
        ws.vel[j] = if j == k { parent + s } else { parent };
    }
    // Outside k's subtree the unit velocity is zero, and so is the bilinear term.
    for j in 0..nv {
        if ws.translation_only[j] {
            continue;
        }
        ws.bilinear[j] = if ws.self_and_ancestors(j).contains(&k) {
            ws.inertia[j].velocity_derivative(ws.vel[j])
        } else {
            Bilinear::ZERO
        };
    }
    accumulate_bilinear(nv, ws);
    out[..nv * nv].fill(V::Real::ZERO);
    for j in 0..nv {
        if ws.translation_only[j] {
            // Its row and column vanish (see `inverse_dynamics_derivatives_at_same_q`).
            continue;
        }
        let s = ws.axis[j];
        let ic = &ws.composite[j];
        let bc = &ws.bilinear[j];
        let u = ic.apply(s);
        let w = bc.apply_transpose(s);
        for &l in ws.self_and_ancestors(j) {
            out[j * nv + l] = ws.axis[l].dot(w) + ws.nu_q[l].dot(u) * 2.0;
        }
        let e = bc.apply(s) + ic.apply(ws.nu_q[j]) * 2.0;
        for &l in ws.ancestors(j) {
            out[l * nv + j] = ws.axis[l].dot(e);
        }
    }
}
