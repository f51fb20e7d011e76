//! The derivative pass of [`super::derivatives`] for four knots at once: every scalar of the
//! spatial algebra becomes a 4-lane vector ([`F4`]), one lane per knot, so the loops over the
//! tree, the index arithmetic and the bounds checks are paid once for four knots and the
//! arithmetic compiles to packed SIMD.
//!
//! Forward kinematics runs in lanes too ([`forward_kinematics_lanes`]; its branches depend on
//! the tree only, and `sincos` is taken per lane), or a lane's joint axes and lumped inertias
//! are loaded from a [`Workspace`] after [`super::forward_kinematics`] ([`LaneWorkspace::load`]).
//! The formulas are those of `kinematics.rs`, `derivatives.rs` and `rnea.rs` term by term,
//! rotation groups (ball and free joints) included (the tests check the lanes against the
//! scalar code to rounding on random trees with and without them); see there for the
//! derivation. Fluid forces and tendon forces are not in the lanes: the scalar pass adds them,
//! and the evaluator sends models with them knot by knot.
//!
//! # Why a twin, not one implementation generic over the scalar
//!
//! One implementation of kinematics, RNEA, the derivative pass and the velocity Hessian column,
//! generic over the 3-vector type (glam's `DVec3` or `V3`, with small `Real` / `Vector3` /
//! `Matrix3` traits after simba's `SimdRealField`), was written and passes every test (commit
//! ffae61f on branch redesign-d). It was not kept because it was slower: interleaved runs of
//! the old and the generic `cargo bench --bench dynamics` binaries (fastest sample of three
//! runs each, 2026-12-17, a shared 2-core machine at load 9–12) gave `derivatives_x4` 751 →
//! 890 ns on the acrobot (+18%, in every run), 641 → 641 ns on the cart-pole and 3665 → 3445 ns
//! on arm7, with the scalar `derivatives` within that machine's noise (±10%). The issue allows
//! the generic form only at no cost in speed, and the four-knot lanes are the CPU evaluator's
//! hot path. In ffae61f the 3×3 lane matrix maps its columns with closures, which cost the
//! cart-pole 10% more (an `#[inline(always)]` chain that reaches a closure the inliner leaves
//! out is compiled without AVX2 there); writing the columns out removed that, not the
//! acrobot's loss. Worth re-measuring on a quiet machine before another attempt: the small,
//! unrolled trees (nv ≤ 4) are where it lost.
//!
//! # Why one file
//!
//! The entry points (each with its AVX2 copy, `with_avx2_copy!` in `dynamics/mod.rs`) and the
//! tree- and size-specialized copies (`by_tree!`, `by_size!`) are one pass each, read side by
//! side with `derivatives.rs`.

// Index loops over dofs read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

mod algebra;

use super::derivatives::Derivatives;
use super::kinematics::Workspace;
use crate::model::{JointKind, Model};
use algebra::{Bilinear4, Force4, Inertia4, Motion4, M3, V3};
pub use algebra::{F4, LANES};
use glam::{DMat3, DQuat};

/// `$f::<true>(nv, args…)` with `nv` a literal for trees of up to four dofs, so each of those sizes gets
/// a copy of the inlined pass with its dof loops unrolled.
macro_rules! by_size {
    ($nv:expr, $f:ident($($arg:expr),*)) => {
        match $nv {
            1 => $f::<true>(1, $($arg),*),
            2 => $f::<true>(2, $($arg),*),
            3 => $f::<true>(3, $($arg),*),
            4 => $f::<true>(4, $($arg),*),
            nv => $f::<true>(nv, $($arg),*),
        }
    };
}

/// `$f::<true>` through [`by_size`] for trees of hinges and slides (`ws.scalar`), else one
/// copy of `$f::<false>` (the rotation groups' lookups included) for every size.
macro_rules! by_tree {
    ($ws:expr, $nv:expr, $f:ident($($arg:expr),*)) => {
        if $ws.scalar {
            by_size!($nv, $f($($arg),*))
        } else {
            $f::<false>($nv, $($arg),*)
        }
    };
}

/// Per-dof lane buffers of the derivative pass; make one per thread with
/// [`LaneWorkspace::new`] (nothing allocates afterwards).
#[derive(Clone, Debug)]
pub struct LaneWorkspace {
    /// Body frames (forward kinematics), whether a body's rotation is exactly the identity
    /// (which the tree decides, not q), and body offset rotations cached with their quaternion.
    body_rot: Vec<M3>,
    body_pos: Vec<V3>,
    body_identity: Vec<bool>,
    offset_quat: Vec<DQuat>,
    offset_rot: Vec<DMat3>,
    axis: Vec<Motion4>,
    inertia: Vec<Inertia4>,
    vel: Vec<Motion4>,
    acc: Vec<Motion4>,
    force: Vec<Force4>,
    composite: Vec<Inertia4>,
    bilinear: Vec<Bilinear4>,
    nu_q: Vec<Motion4>,
    /// `∂a/∂q̇`'s terms ([`super::kinematics::Workspace`]'s `nu_v`).
    nu_v: Vec<Motion4>,
    alpha_q: Vec<Motion4>,
    /// Outputs before they are spread over the lanes' [`Derivatives`].
    tau: Vec<F4>,
    dq: Vec<F4>,
    dv: Vec<F4>,
    mass: Vec<F4>,
}

impl LaneWorkspace {
    /// Lane buffers for models of `model`'s topology.
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        LaneWorkspace {
            body_rot: vec![M3::ZERO; model.bodies.len()],
            body_pos: vec![V3::ZERO; model.bodies.len()],
            body_identity: vec![true; model.bodies.len()],
            offset_quat: model.bodies.iter().map(|b| b.quat).collect(),
            offset_rot: model
                .bodies
                .iter()
                .map(|b| DMat3::from_quat(b.quat))
                .collect(),
            axis: vec![Motion4::ZERO; nv],
            inertia: vec![Inertia4::default(); nv],
            vel: vec![Motion4::ZERO; nv],
            acc: vec![Motion4::ZERO; nv],
            force: vec![Force4::ZERO; nv],
            composite: vec![Inertia4::default(); nv],
            bilinear: vec![Bilinear4::ZERO; nv],
            nu_q: vec![Motion4::ZERO; nv],
            nu_v: vec![Motion4::ZERO; nv],
            alpha_q: vec![Motion4::ZERO; nv],
            tau: vec![F4::ZERO; nv],
            dq: vec![F4::ZERO; nv * nv],
            dv: vec![F4::ZERO; nv * nv],
            mass: vec![F4::ZERO; nv * nv],
        }
    }

    /// Number of degrees of freedom this workspace was made for.
    pub fn nv(&self) -> usize {
        self.axis.len()
    }

    /// Takes lane `lane`'s joint axes and lumped inertias from `ws` after
    /// [`super::forward_kinematics`].
    #[inline(always)]
    pub fn load(&mut self, lane: usize, ws: &Workspace) {
        for j in 0..self.nv() {
            self.axis[j].set_lane(lane, ws.axis[j]);
            self.inertia[j].set_lane(lane, &ws.inertia[j]);
        }
    }
}

with_avx2_copy! {
    /// [`super::forward_kinematics`] at configurations `q` (per coordinate, nq of them; a knot
    /// per lane): the joint axes and lumped inertias [`derivatives_lanes`] reads. Rotations
    /// that are exactly the identity (which depends on the tree, not on q) skip their products
    /// as there. `ws` gives the tree only.
    pub fn forward_kinematics_lanes(
        model: &Model,
        ws: &Workspace,
        lw: &mut LaneWorkspace,
        q: &[F4],
    ) {
        if ws.scalar {
            kinematics_with::<true>(model, ws, lw, q)
        } else {
            kinematics_with::<false>(model, ws, lw, q)
        }
    }
}

/// The kinematics for trees of hinges and slides alone (`SCALAR`: dof, joint and coordinate
/// indices coincide) or for any tree.
#[inline(always)]
fn kinematics_with<const SCALAR: bool>(
    model: &Model,
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    q: &[F4],
) {
    for inertia in lw.inertia.iter_mut() {
        *inertia = Inertia4::default();
    }
    for (b, body) in model.bodies.iter().enumerate() {
        let (parent_rot, parent_pos, parent_identity) = match body.parent {
            Some(p) => (lw.body_rot[p], lw.body_pos[p], lw.body_identity[p]),
            None => (M3::ZERO, V3::ZERO, true),
        };
        let offset_identity = body.quat == DQuat::IDENTITY;
        if !offset_identity && lw.offset_quat[b] != body.quat {
            lw.offset_quat[b] = body.quat;
            lw.offset_rot[b] = DMat3::from_quat(body.quat);
        }
        let mut identity = parent_identity && offset_identity;
        let mut rot = match (parent_identity, offset_identity) {
            (true, true) => M3::splat(DMat3::IDENTITY),
            (false, true) => parent_rot,
            (true, false) => M3::splat(lw.offset_rot[b]),
            (false, false) => parent_rot.mul(&M3::splat(lw.offset_rot[b])),
        };
        let mut pos = if parent_identity {
            parent_pos + V3::splat(body.pos)
        } else {
            parent_pos + parent_rot.apply(V3::splat(body.pos))
        };
        for &j in &body.joints {
            let joint = &model.joints[j];
            let (d, qa) = if SCALAR {
                (j, j)
            } else {
                (ws.joint_dof[j], ws.joint_qpos[j])
            };
            match joint.kind {
                JointKind::Hinge | JointKind::Slide => {
                    let axis = if identity {
                        V3::splat(joint.axis)
                    } else {
                        rot.apply(V3::splat(joint.axis))
                    };
                    let angle = q[qa] - F4::splat(joint.reference);
                    if joint.kind == JointKind::Slide {
                        lw.axis[d] = Motion4 {
                            w: V3::ZERO,
                            v: axis,
                        };
                        pos = pos + axis.scale(angle);
                        continue;
                    }
                    let anchor = if identity {
                        pos + V3::splat(joint.pos)
                    } else {
                        pos + rot.apply(V3::splat(joint.pos))
                    };
                    lw.axis[d] = Motion4 {
                        w: axis,
                        v: anchor.cross(axis),
                    };
                    let turn = M3::from_axis_angle(joint.axis, angle);
                    rot = if identity { turn } else { rot.mul(&turn) };
                    identity = false;
                    pos = anchor - rot.apply(V3::splat(joint.pos));
                }
                JointKind::Ball => {
                    let anchor = pos + rot.apply(V3::splat(joint.pos));
                    rot = rot.mul(&rotation_lanes(&q[qa..qa + 4]));
                    identity = false;
                    pos = anchor - rot.apply(V3::splat(joint.pos));
                    for k in 0..3 {
                        let axis = rot.c[k];
                        lw.axis[d + k] = Motion4 {
                            w: axis,
                            v: anchor.cross(axis),
                        };
                    }
                }
                JointKind::Free => {
                    pos = V3 {
                        x: q[qa],
                        y: q[qa + 1],
                        z: q[qa + 2],
                    };
                    rot = rotation_lanes(&q[qa + 3..qa + 7]);
                    identity = false;
                    for k in 0..3 {
                        lw.axis[d + k] = Motion4 {
                            w: V3::ZERO,
                            v: V3::splat(glam::DVec3::AXES[k]),
                        };
                        let axis = rot.c[k];
                        lw.axis[d + 3 + k] = Motion4 {
                            w: axis,
                            v: pos.cross(axis),
                        };
                    }
                }
            }
        }
        lw.body_rot[b] = rot;
        lw.body_pos[b] = pos;
        lw.body_identity[b] = identity;
        if let Some(d) = ws.body_dof[b] {
            let (com, inertia_com) = if identity {
                (pos + V3::splat(body.com), M3::splat(body.inertia))
            } else {
                (
                    pos + rot.apply(V3::splat(body.com)),
                    rot.mul(&M3::splat(body.inertia)).mul(&rot.transpose()),
                )
            };
            lw.inertia[d] = lw.inertia[d] + Inertia4::from_com(body.mass, com, inertia_com);
        }
    }
}

/// The rotation of a stored quaternion (w, x, y, z) per lane, normalized as the scalar pass
/// does ([`super::kinematics::unit_quaternion`]).
#[inline(always)]
fn rotation_lanes(q: &[F4]) -> M3 {
    let mut out = M3::ZERO;
    for lane in 0..LANES {
        let quat = [q[0].0[lane], q[1].0[lane], q[2].0[lane], q[3].0[lane]];
        let m = DMat3::from_quat(super::kinematics::unit_quaternion(&quat));
        for (column, value) in out.c.iter_mut().zip([m.x_axis, m.y_axis, m.z_axis]) {
            column.set_lane(lane, value);
        }
    }
    out
}

with_avx2_copy! {
    /// τ(q, v, a), ∂τ/∂q, ∂τ/∂v and M for each loaded lane
    /// ([`super::inverse_dynamics_derivatives`]), with q (nq coordinates), v and a (nv dofs)
    /// given as lanes; lane l's results go to `out[l]` (`out` may be shorter than [`LANES`]:
    /// the remaining lanes are computed and dropped). `ws` gives the tree only. Fluid and tendon
    /// forces are not included (see the module docs).
    ///
    /// Where the CPU has AVX2 (checked at run time) this runs a copy compiled for it: a lane
    /// vector is then one register, and the pass costs about half the time per knot of the scalar
    /// one on the cart-pole (`cargo bench --bench dynamics`); without it, little is gained.
    pub fn derivatives_lanes(
        model: &Model,
        ws: &Workspace,
        lw: &mut LaneWorkspace,
        q: &[F4],
        v: &[F4],
        a: &[F4],
        out: &mut [Derivatives],
    ) {
        by_tree!(ws, lw.nv(), derivatives_lanes_with(model, ws, lw, q, v, a, out))
    }
}

/// The RNEA forward and backward passes (`rnea::rnea_passes_sized`): velocities,
/// accelerations and subtree forces per dof.
#[inline(always)]
fn rnea_with<const SCALAR: bool>(
    nv: usize,
    model: &Model,
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    v: &[F4],
    a: &[F4],
) {
    let root = Motion4::splat(super::rnea::root_acceleration(model));
    for j in 0..nv {
        let s = lw.axis[j];
        let (v_parent, a_parent) = match ws.dof_parent[j] {
            Some(p) => (lw.vel[p], lw.acc[p]),
            None => (Motion4::ZERO, root),
        };
        // The velocity-product term uses the rate parent (the parent but in a rotation group).
        let v_rate = match ws.rate_parent_of::<SCALAR>(j) {
            r if r == ws.dof_parent[j] => v_parent,
            Some(r) => lw.vel[r],
            None => Motion4::ZERO,
        };
        let vj = v_parent + s.scale(v[j]);
        let aj = a_parent + s.scale(a[j]) + v_rate.cross(s).scale(v[j]);
        let inertia = &lw.inertia[j];
        lw.vel[j] = vj;
        lw.acc[j] = aj;
        lw.force[j] = if ws.carries_body[j] {
            inertia.apply(aj) + vj.cross_force(inertia.apply(vj))
        } else {
            Force4::ZERO
        };
    }
    for j in (0..nv).rev() {
        if let Some(p) = ws.dof_parent[j] {
            let f = lw.force[j];
            lw.force[p] += f;
        }
    }
}

/// tau_j = S_j · F_j plus the joint's armature, damper and spring (`rnea::inverse_dynamics`;
/// only hinges and slides have springs).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn joint_force<const SCALAR: bool>(
    model: &Model,
    ws: &Workspace,
    lw: &LaneWorkspace,
    j: usize,
    q: &[F4],
    v: &[F4],
    a: &[F4],
) -> F4 {
    let joint = &model.joints[ws.joint_of::<SCALAR>(j)];
    let tau = lw.axis[j].dot(lw.force[j]) + a[j] * joint.armature + v[j] * joint.damping;
    if joint.kind.is_scalar() {
        tau + (q[ws.qpos_of::<SCALAR>(j)] - F4::splat(joint.springref)) * joint.stiffness
    } else {
        tau
    }
}

with_avx2_copy! {
    /// [`super::inverse_dynamics`] for each loaded lane (after [`forward_kinematics_lanes`] or
    /// [`LaneWorkspace::load`]): lane l's tau goes to `out[l nv .. (l + 1) nv]` (`out` may hold
    /// fewer than [`LANES`]).
    pub fn inverse_dynamics_lanes(
        model: &Model,
        ws: &Workspace,
        lw: &mut LaneWorkspace,
        q: &[F4],
        v: &[F4],
        a: &[F4],
        out: &mut [f64],
    ) {
        by_tree!(ws, lw.nv(), inverse_dynamics_with(model, ws, lw, q, v, a, out))
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn inverse_dynamics_with<const SCALAR: bool>(
    nv: usize,
    model: &Model,
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [f64],
) {
    rnea_with::<SCALAR>(nv, model, ws, lw, v, a);
    for j in 0..nv {
        lw.tau[j] = joint_force::<SCALAR>(model, ws, lw, j, q, v, a);
    }
    for (lane, tau) in out.chunks_exact_mut(nv).enumerate() {
        for j in 0..nv {
            tau[j] = lw.tau[j].0[lane];
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn derivatives_lanes_with<const SCALAR: bool>(
    nv: usize,
    model: &Model,
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    q: &[F4],
    v: &[F4],
    a: &[F4],
    out: &mut [Derivatives],
) {
    rnea_with::<SCALAR>(nv, model, ws, lw, v, a);
    let root = Motion4::splat(super::rnea::root_acceleration(model));
    for j in 0..nv {
        lw.composite[j] = lw.inertia[j];
    }
    for j in (0..nv).rev() {
        if let Some(p) = ws.dof_parent[j] {
            let (head, tail) = lw.composite.split_at_mut(j);
            head[p] += &tail[0];
        }
    }

    // ν, α and the bilinear terms (see `derivatives.rs`: translation-only dofs skip them).
    let root_acc = root;
    for j in 0..nv {
        if ws.translation_only[j] {
            lw.nu_q[j] = Motion4::ZERO;
            lw.alpha_q[j] = Motion4::ZERO;
            continue;
        }
        let s = lw.axis[j];
        let (v_parent, a_parent) = match ws.rate_parent_of::<SCALAR>(j) {
            Some(p) => (lw.vel[p], lw.acc[p]),
            None => (Motion4::ZERO, root_acc),
        };
        let nu = v_parent.cross(s);
        lw.nu_q[j] = nu;
        lw.alpha_q[j] = a_parent.cross(s) - nu.cross(v_parent);
        lw.bilinear[j] = if ws.carries_body[j] {
            lw.inertia[j].velocity_derivative(lw.vel[j])
        } else {
            Bilinear4::ZERO
        };
    }
    velocity_terms::<SCALAR>(nv, ws, lw);
    accumulate_bilinear(nv, ws, lw);

    // No zeroing: every entry that the tree's pattern (ancestor pairs, rotation groups) holds
    // is assigned below, and nothing outside it is ever written (the (v, v) column, which
    // shares `dv`, writes within it after zeroing), so the rest keeps `new`'s zeros.
    for j in 0..nv {
        let joint = &model.joints[ws.joint_of::<SCALAR>(j)];
        let stiffness = if joint.kind.is_scalar() {
            joint.stiffness
        } else {
            0.0
        };
        let s = lw.axis[j];
        let ic = &lw.composite[j];
        lw.tau[j] = joint_force::<SCALAR>(model, ws, lw, j, q, v, a);
        let u = ic.apply(s);
        if ws.translation_only[j] {
            for &k in ws.self_and_ancestors(j) {
                let m = lw.axis[k].dot(u);
                lw.mass[j * nv + k] = m;
                lw.mass[k * nv + j] = m;
            }
            lw.mass[j * nv + j] += F4::splat(joint.armature);
            lw.dq[j * nv + j] = F4::splat(stiffness);
            lw.dv[j * nv + j] = F4::splat(joint.damping);
            continue;
        }
        let bc = &lw.bilinear[j];
        let w = bc.apply_transpose(s);
        for &k in ws.self_and_ancestors(j) {
            let (sk, nu, alpha) = (lw.axis[k], lw.nu_q[k], lw.alpha_q[k]);
            lw.dq[j * nv + k] = alpha.dot(u) + nu.dot(w);
            lw.dv[j * nv + k] = sk.dot(w) + lw.nu_v[k].dot(u);
            let m = sk.dot(u);
            lw.mass[j * nv + k] = m;
            lw.mass[k * nv + j] = m;
        }
        // The later dofs of j's rotation group turn S_j too: the row formula holds for them.
        let group = ws.group_of::<SCALAR>(j);
        if let Some(g) = group {
            for k in j + 1..g + 3 {
                lw.dq[j * nv + k] = lw.alpha_q[k].dot(u) + lw.nu_q[k].dot(w);
            }
        }
        lw.mass[j * nv + j] += F4::splat(joint.armature);
        // Column j, rows k strictly above j (outside j's group, done by its rows).
        let g = s.cross_force(lw.force[j]) + ic.apply(lw.alpha_q[j]) + bc.apply(lw.nu_q[j]);
        let e = bc.apply(s) + ic.apply(lw.nu_v[j]);
        for &k in ws.ancestors(j) {
            let sk = lw.axis[k];
            if group.is_none_or(|g| k < g) {
                lw.dq[k * nv + j] = sk.dot(g);
            }
            lw.dv[k * nv + j] = sk.dot(e);
        }
        lw.dq[j * nv + j] += F4::splat(stiffness);
        lw.dv[j * nv + j] += F4::splat(joint.damping);
    }
    spread(&lw.tau[..nv], out, |d| &mut d.tau);
    spread(&lw.dq[..nv * nv], out, |d| &mut d.dtau_dq);
    spread(&lw.dv[..nv * nv], out, |d| &mut d.dtau_dv);
    spread(&lw.mass[..nv * nv], out, |d| &mut d.mass_matrix);
}

/// Lane l of `from` into `field(out[l])`, for every given lane: for all four at once, one
/// pass over `from`.
#[inline(always)]
fn spread(from: &[F4], out: &mut [Derivatives], field: fn(&mut Derivatives) -> &mut [f64]) {
    if let [a, b, c, d] = out {
        let (a, b, c, d) = (field(a), field(b), field(c), field(d));
        for ((((x, a), b), c), d) in from.iter().zip(a).zip(b).zip(c).zip(d) {
            (*a, *b, *c, *d) = (x.0[0], x.0[1], x.0[2], x.0[3]);
        }
        return;
    }
    for (lane, d) in out.iter_mut().enumerate() {
        for (x, y) in field(d).iter_mut().zip(from) {
            *x = y.0[lane];
        }
    }
}

/// `nu_v` from `nu_q` and the velocities (`derivatives::velocity_terms`).
#[inline(always)]
fn velocity_terms<const SCALAR: bool>(nv: usize, ws: &Workspace, lw: &mut LaneWorkspace) {
    for j in 0..nv {
        lw.nu_v[j] = match ws.group_of::<SCALAR>(j) {
            None => lw.nu_q[j].scale(F4::splat(2.0)),
            Some(g) => {
                let before = ws.rate_parent[j].map_or(Motion4::ZERO, |p| lw.vel[p]);
                let own = lw.vel[g + 2] - before;
                lw.nu_q[j].scale(F4::splat(2.0)) + own.cross(lw.axis[j])
            }
        };
    }
}

/// Composite bilinear terms into rotating dofs (`derivatives::accumulate_bilinear`).
#[inline(always)]
fn accumulate_bilinear(nv: usize, ws: &Workspace, lw: &mut LaneWorkspace) {
    for j in (0..nv).rev() {
        match ws.dof_parent[j] {
            Some(p) if !ws.translation_only[p] => {
                // p < j: the parent comes first (no copy of the 27 lane vectors).
                let (head, tail) = lw.bilinear.split_at_mut(j);
                head[p] += &tail[0];
            }
            _ => {}
        }
    }
}

with_avx2_copy! {
    /// [`super::velocity_hessian_column`] for each lane, after [`derivatives_lanes`] at the same
    /// configurations: lane l's column goes to `out[l n² .. (l + 1) n²]` (`out` may hold fewer
    /// than [`LANES`] columns).
    pub fn velocity_hessian_column_lanes(
        ws: &Workspace,
        lw: &mut LaneWorkspace,
        k: usize,
        out: &mut [f64],
    ) {
        by_tree!(ws, lw.nv(), velocity_column_with(ws, lw, k, out))
    }
}

#[inline(always)]
fn velocity_column_with<const SCALAR: bool>(
    nv: usize,
    ws: &Workspace,
    lw: &mut LaneWorkspace,
    k: usize,
    out: &mut [f64],
) {
    for j in 0..nv {
        let parent = ws.dof_parent[j].map_or(Motion4::ZERO, |p| lw.vel[p]);
        let rate = ws
            .rate_parent_of::<SCALAR>(j)
            .map_or(Motion4::ZERO, |p| lw.vel[p]);
        let s = lw.axis[j];
        lw.nu_q[j] = rate.cross(s);
        lw.vel[j] = if j == k { parent + s } else { parent };
    }
    velocity_terms::<SCALAR>(nv, ws, lw);
    // Outside k's subtree the unit velocity is zero, and so is the bilinear term.
    for j in 0..nv {
        if ws.translation_only[j] {
            continue;
        }
        let moves = ws.carries_body[j] && ws.self_and_ancestors(j).contains(&k);
        lw.bilinear[j] = if moves {
            lw.inertia[j].velocity_derivative(lw.vel[j])
        } else {
            Bilinear4::ZERO
        };
    }
    accumulate_bilinear(nv, ws, lw);
    lw.dv[..nv * nv].fill(F4::ZERO);
    for j in 0..nv {
        if ws.translation_only[j] {
            continue;
        }
        let s = lw.axis[j];
        let ic = &lw.composite[j];
        let bc = &lw.bilinear[j];
        let u = ic.apply(s);
        let w = bc.apply_transpose(s);
        for &l in ws.self_and_ancestors(j) {
            lw.dv[j * nv + l] = lw.axis[l].dot(w) + lw.nu_v[l].dot(u);
        }
        let e = bc.apply(s) + ic.apply(lw.nu_v[j]);
        for &l in ws.ancestors(j) {
            lw.dv[l * nv + j] = lw.axis[l].dot(e);
        }
    }
    for (lane, column) in out.chunks_exact_mut(nv * nv).enumerate() {
        for (x, y) in column.iter_mut().zip(&lw.dv[..nv * nv]) {
            *x = y.0[lane];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{
        forward_kinematics, inverse_dynamics_derivatives, velocity_hessian_column,
    };
    use crate::model::random::{random_tree, with_rotation_groups};

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs())))
    }

    /// Every lane agrees with the scalar pass (to rounding) on random trees with hinges and
    /// slides, and with ball and free joints too, four different states at once, fewer outputs
    /// than lanes included.
    #[test]
    fn lanes_match_the_scalar_pass() {
        let mut with_groups = 0;
        for seed in 0..80u64 {
            let tree = random_tree(1 + seed as usize % 6, seed);
            let model = if seed < 40 {
                tree
            } else {
                with_rotation_groups(tree, seed)
            };
            let (nq, nv) = (model.nq(), model.nv());
            with_groups += usize::from(!model.is_scalar());
            let mut ws = Workspace::new(&model);
            let mut lw = LaneWorkspace::new(&model);
            let mut lw_fk = LaneWorkspace::new(&model);
            let state = |lane: usize, i: usize, kind: f64| {
                ((seed as f64 + 1.0) * 0.37 * kind + lane as f64 * 0.91 + i as f64 * 0.53).sin()
            };
            let (mut q4, mut v4, mut a4) =
                (vec![F4::ZERO; nq], vec![F4::ZERO; nv], vec![F4::ZERO; nv]);
            let mut expected = Vec::new();
            let mut expected_vv = Vec::new();
            for lane in 0..LANES {
                // Quaternions need not be unit: both passes normalize them.
                let q: Vec<f64> = (0..nq).map(|i| state(lane, i, 1.0)).collect();
                let v: Vec<f64> = (0..nv).map(|i| 2.0 * state(lane, i, 2.0)).collect();
                let a: Vec<f64> = (0..nv).map(|i| 3.0 * state(lane, i, 3.0)).collect();
                for i in 0..nq {
                    q4[i].0[lane] = q[i];
                }
                for i in 0..nv {
                    (v4[i].0[lane], a4[i].0[lane]) = (v[i], a[i]);
                }
                let mut d = Derivatives::new(nv);
                inverse_dynamics_derivatives(&model, &mut ws, &q, &v, &a, &mut d).unwrap();
                let columns: Vec<Vec<f64>> = (0..nv)
                    .map(|k| {
                        let mut vv = vec![0.0; nv * nv];
                        velocity_hessian_column(&mut ws, k, &mut vv).unwrap();
                        vv
                    })
                    .collect();
                expected.push(d);
                expected_vv.push(columns);
                forward_kinematics(&model, &mut ws, &q).unwrap();
                lw.load(lane, &ws);
            }
            // Forward kinematics in lanes gives what the scalar one gives, lane by lane.
            forward_kinematics_lanes(&model, &ws, &mut lw_fk, &q4);
            for j in 0..nv {
                for (x, y) in [
                    (lw_fk.axis[j].w, lw.axis[j].w),
                    (lw_fk.axis[j].v, lw.axis[j].v),
                    (lw_fk.inertia[j].h, lw.inertia[j].h),
                    (lw_fk.inertia[j].rot.c[0], lw.inertia[j].rot.c[0]),
                    (lw_fk.inertia[j].rot.c[1], lw.inertia[j].rot.c[1]),
                    (lw_fk.inertia[j].rot.c[2], lw.inertia[j].rot.c[2]),
                ] {
                    for (a, b) in [(x.x, y.x), (x.y, y.y), (x.z, y.z)] {
                        assert!(close(&a.0, &b.0), "seed {seed}: kinematics of dof {j}");
                    }
                }
                assert!(close(&lw_fk.inertia[j].mass.0, &lw.inertia[j].mass.0));
            }
            let used = 1 + (seed as usize % LANES);
            let mut taus = vec![0.0; used * nv];
            inverse_dynamics_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut taus);
            for (got, want) in taus.chunks_exact(nv).zip(&expected) {
                assert!(close(got, &want.tau), "seed {seed}: inverse dynamics");
            }
            let mut out = vec![Derivatives::new(nv); used];
            derivatives_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut out);
            for (got, want) in out.iter().zip(&expected) {
                assert!(close(&got.tau, &want.tau), "seed {seed}: tau");
                assert!(close(&got.dtau_dq, &want.dtau_dq), "seed {seed}: dtau_dq");
                assert!(close(&got.dtau_dv, &want.dtau_dv), "seed {seed}: dtau_dv");
                assert!(close(&got.mass_matrix, &want.mass_matrix), "seed {seed}: M");
            }
            for k in 0..nv {
                let mut columns = vec![0.0; used * nv * nv];
                velocity_hessian_column_lanes(&ws, &mut lw, k, &mut columns);
                for (got, want) in columns.chunks_exact(nv * nv).zip(&expected_vv) {
                    assert!(close(got, &want[k]), "seed {seed}: (v, v) column {k}");
                }
            }
            // Again after the columns (which share the lanes' buffers): the same blocks.
            let mut again = vec![Derivatives::new(nv); used];
            forward_kinematics_lanes(&model, &ws, &mut lw, &q4);
            derivatives_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut again);
            assert_eq!(again, out, "seed {seed}: a second pass");
        }
        assert!(
            with_groups >= 20,
            "only {with_groups} trees with ball or free joints"
        );
    }
}
