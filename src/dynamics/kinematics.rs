//! Forward kinematics: body poses, world-frame joint motion axes, world-frame spatial inertias
//! lumped per degree of freedom, and site positions and Jacobians.
//!
//! Joint transforms follow MuJoCo's `mj_kinematics`: a body's frame is its parent's frame times
//! the body offset `(pos, quat)`, then each of its joints in order, each expressed in the frame left
//! by the previous one. A hinge with axis `a` through `p` rotates by `q − ref` about that line; a
//! slide translates by `(q − ref) a`; a ball joint rotates by its (normalized) quaternion about
//! `p`; a free joint sets the body's world pose to its position and quaternion.
//!
//! Every dof has a world-frame motion axis S (MuJoCo's `cdof`, about the world origin instead of
//! the subtree's centre of mass). A ball joint's three dofs turn about the body frame's axes
//! through the anchor; a free joint's first three translate along the world axes, its last three
//! turn about the body frame's axes through the body origin. The three rotations of a ball or
//! free joint form a *rotation group*: a change of one of their coordinates (a body-frame
//! increment of the quaternion) turns all three axes, and their velocity-product terms use the
//! velocity before the group (MuJoCo's `mj_comVel`: "compute all 3 cdofdots using parent
//! velocity").

use super::spatial::{Force, Inertia, Motion};
use crate::model::{JointKind, Model};
use glam::{DMat3, DQuat, DVec3};

/// Scratch space for one model topology. Make one per thread with [`Workspace::new`] and reuse it
/// for every call; it may be used with any model of the same topology (e.g. perturbed masses).
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Parent degree of freedom of each dof (`None`: attached to the world).
    pub(crate) dof_parent: Vec<Option<usize>>,
    /// The dof whose velocity enters dof j's velocity-product term `v × S_j q̇_j`: the parent,
    /// except in a rotation group, where it is the group's parent (see the module docs).
    pub(crate) rate_parent: Vec<Option<usize>>,
    /// For the dofs of a rotation group (ball, or a free joint's rotations), the group's first
    /// dof.
    pub(crate) rot_group: Vec<Option<usize>>,
    /// The joint of each dof, and each joint's first coordinate and first dof.
    pub(crate) dof_joint: Vec<usize>,
    pub(crate) joint_qpos: Vec<usize>,
    pub(crate) joint_dof: Vec<usize>,
    /// The coordinate of each dof of a hinge or slide (for the spring term); unused otherwise.
    pub(crate) dof_qpos: Vec<usize>,
    /// Dof j and then its strict ancestors, nearest first: `chain[chain_start[j]..chain_start[j + 1]]`.
    pub(crate) chain: Vec<usize>,
    pub(crate) chain_start: Vec<usize>,
    /// The dof each body moves with (`None`: welded to the world).
    pub(crate) body_dof: Vec<Option<usize>>,
    /// Body offset rotations, cached with the quaternion they came from.
    pub(crate) offset_quat: Vec<DQuat>,
    pub(crate) offset_rot: Vec<DMat3>,
    /// World rotation and position of each body frame.
    pub(crate) body_rot: Vec<DMat3>,
    pub(crate) body_pos: Vec<DVec3>,
    /// Whether a body's world rotation is exactly the identity.
    pub(crate) body_identity: Vec<bool>,
    /// World-frame motion axis of each dof.
    pub(crate) axis: Vec<Motion>,
    /// World-frame spatial inertia of all bodies moving with each dof.
    pub(crate) inertia: Vec<Inertia>,
    /// Whether some body moves with the dof (`inertia` is zero otherwise: a free joint's first
    /// five dofs, every joint of a body but its last), so that its own force and bilinear
    /// terms vanish and are skipped.
    pub(crate) carries_body: Vec<bool>,
    // Per-dof recursion buffers.
    pub(crate) vel: Vec<Motion>,
    pub(crate) acc: Vec<Motion>,
    pub(crate) force: Vec<Force>,
    pub(crate) composite: Vec<Inertia>,
    pub(crate) bilinear: Vec<super::spatial::Bilinear>,
    pub(crate) nu_q: Vec<Motion>,
    /// ∂a_i/∂q̇_k's part that is not `−v_i × S_k`: 2ν_k, plus `ω_G × S_k` in a rotation group
    /// G (ω_G the group's own velocity).
    pub(crate) nu_v: Vec<Motion>,
    pub(crate) alpha_q: Vec<Motion>,
    /// Dofs that only translate everything below them (a slide whose ancestors all slide): by
    /// Galilean invariance under uniform gravity, tau and its derivatives do not depend on their
    /// q or v except through the linear spring and damper terms.
    pub(crate) translation_only: Vec<bool>,
    /// Whether `composite` holds the composite inertias of the current kinematics (set by
    /// [`super::rnea::composite_inertias`], cleared by [`forward_kinematics`]): what
    /// [`super::velocity_hessian_column`] reads.
    pub(crate) composites_ready: bool,
    /// Whether [`forward_kinematics`] ran since [`Workspace::new`].
    pub(crate) kinematics_ready: bool,
    /// Whether every joint is a hinge or a slide, so that dof, joint and coordinate indices
    /// coincide: the passes then run a copy compiled without the rotation groups' lookups
    /// (the `SCALAR` parameter of the helpers below).
    pub(crate) scalar: bool,
}

impl Workspace {
    /// Builds the dof tree of `model`. Bodies must be stored parents first and joints in body
    /// order, which the loaders guarantee.
    pub fn new(model: &Model) -> Self {
        let topology = Topology::of(model);
        let nv = topology.dof_parent.len();
        let nb = model.bodies.len();
        let Topology {
            dof_parent,
            rate_parent,
            rot_group,
            dof_joint,
            body_dof,
            translation_only,
        } = topology;
        let mut chain = Vec::new();
        let mut chain_start = vec![0];
        for j in 0..nv {
            let mut k = Some(j);
            while let Some(d) = k {
                chain.push(d);
                k = dof_parent[d];
            }
            chain_start.push(chain.len());
        }
        let mut carries_body = vec![false; nv];
        for &d in body_dof.iter().flatten() {
            carries_body[d] = true;
        }
        let joint_qpos = model.qpos_addresses();
        let joint_dof = model.dof_addresses();
        let dof_qpos = dof_joint.iter().map(|&j| joint_qpos[j]).collect();
        Workspace {
            translation_only,
            chain,
            chain_start,
            offset_quat: model.bodies.iter().map(|b| b.quat).collect(),
            offset_rot: model
                .bodies
                .iter()
                .map(|b| DMat3::from_quat(b.quat))
                .collect(),
            dof_parent,
            rate_parent,
            rot_group,
            dof_joint,
            joint_qpos,
            joint_dof,
            dof_qpos,
            body_dof,
            body_rot: vec![DMat3::IDENTITY; nb],
            body_pos: vec![DVec3::ZERO; nb],
            body_identity: vec![true; nb],
            axis: vec![Motion::ZERO; nv],
            inertia: vec![Inertia::ZERO; nv],
            carries_body,
            vel: vec![Motion::ZERO; nv],
            acc: vec![Motion::ZERO; nv],
            force: vec![Force::ZERO; nv],
            composite: vec![Inertia::ZERO; nv],
            bilinear: vec![Default::default(); nv],
            nu_q: vec![Motion::ZERO; nv],
            nu_v: vec![Motion::ZERO; nv],
            alpha_q: vec![Motion::ZERO; nv],
            composites_ready: false,
            kinematics_ready: false,
            scalar: model.is_scalar(),
        }
    }

    /// Whether this workspace was made for `model`'s topology (the same tree of bodies and
    /// joints, the same joint kinds), so that it may serve it: masses, frames and axes may
    /// differ.
    pub fn fits(&self, model: &Model) -> bool {
        if self.body_dof.len() != model.bodies.len()
            || self.dof_joint.len() != model.nv()
            || self.joint_dof.len() != model.joints.len()
        {
            return false;
        }
        if model.bodies.iter().enumerate().any(|(b, body)| {
            body.parent.is_some_and(|p| p >= b)
                || body.joints.iter().any(|&j| j >= self.joint_dof.len())
        }) {
            return false;
        }
        let t = Topology::of(model);
        self.scalar == model.is_scalar()
            && t.dof_parent == self.dof_parent
            && t.rate_parent == self.rate_parent
            && t.rot_group == self.rot_group
            && t.dof_joint == self.dof_joint
            && t.body_dof == self.body_dof
            && t.translation_only == self.translation_only
    }

    /// Number of degrees of freedom this workspace was made for.
    pub fn nv(&self) -> usize {
        self.dof_parent.len()
    }

    /// World position of body `b`'s frame after the last
    /// [`forward_kinematics`](super::forward_kinematics).
    pub fn body_position(&self, b: usize) -> DVec3 {
        self.body_pos[b]
    }

    /// World orientation of body `b`'s frame after the last
    /// [`forward_kinematics`](super::forward_kinematics).
    pub fn body_rotation(&self, b: usize) -> DMat3 {
        self.body_rot[b]
    }

    /// Strict ancestors of dof `j`, nearest first.
    #[inline]
    pub(crate) fn ancestors(&self, j: usize) -> &[usize] {
        &self.chain[self.chain_start[j] + 1..self.chain_start[j + 1]]
    }

    /// Dof `j` followed by its strict ancestors.
    #[inline]
    pub(crate) fn self_and_ancestors(&self, j: usize) -> &[usize] {
        &self.chain[self.chain_start[j]..self.chain_start[j + 1]]
    }

    /// The joint of dof `j` (`j` itself in a tree of hinges and slides: `SCALAR`).
    #[inline(always)]
    pub(crate) fn joint_of<const SCALAR: bool>(&self, j: usize) -> usize {
        if SCALAR {
            j
        } else {
            self.dof_joint[j]
        }
    }

    /// The coordinate of dof `j` of a hinge or slide.
    #[inline(always)]
    pub(crate) fn qpos_of<const SCALAR: bool>(&self, j: usize) -> usize {
        if SCALAR {
            j
        } else {
            self.dof_qpos[j]
        }
    }

    /// The dof whose velocity enters dof `j`'s velocity product (the parent outside rotation
    /// groups).
    #[inline(always)]
    pub(crate) fn rate_parent_of<const SCALAR: bool>(&self, j: usize) -> Option<usize> {
        if SCALAR {
            self.dof_parent[j]
        } else {
            self.rate_parent[j]
        }
    }

    /// The first dof of `j`'s rotation group, if it is in one.
    #[inline(always)]
    pub(crate) fn group_of<const SCALAR: bool>(&self, j: usize) -> Option<usize> {
        if SCALAR {
            None
        } else {
            self.rot_group[j]
        }
    }
}

/// The dof tree of a model: what [`Workspace::new`] builds and [`Workspace::fits`] compares.
/// The model's bodies must be stored parents first (the loaders guarantee it; `fits` checks).
struct Topology {
    dof_parent: Vec<Option<usize>>,
    rate_parent: Vec<Option<usize>>,
    rot_group: Vec<Option<usize>>,
    dof_joint: Vec<usize>,
    body_dof: Vec<Option<usize>>,
    translation_only: Vec<bool>,
}

impl Topology {
    fn of(model: &Model) -> Self {
        let nv = model.nv();
        let mut t = Topology {
            dof_parent: vec![None; nv],
            rate_parent: vec![None; nv],
            rot_group: vec![None; nv],
            dof_joint: vec![0; nv],
            body_dof: vec![None; model.bodies.len()],
            translation_only: vec![false; nv],
        };
        let dof_address = model.dof_addresses();
        for (b, body) in model.bodies.iter().enumerate() {
            let mut last = body
                .parent
                .and_then(|p| t.body_dof.get(p).copied().flatten());
            for &j in &body.joints {
                let Some(joint) = model.joints.get(j) else {
                    continue;
                };
                let first = dof_address[j];
                // A free joint's translations, then the rotation group (ball or free).
                let translations = if joint.kind == JointKind::Free { 3 } else { 0 };
                let group_parent = (joint.kind == JointKind::Free).then_some(first + 2);
                for d in first..first + joint.kind.nv() {
                    t.dof_joint[d] = j;
                    t.dof_parent[d] = last;
                    let in_group = !joint.kind.is_scalar() && d >= first + translations;
                    if in_group {
                        t.rot_group[d] = Some(first + translations);
                        t.rate_parent[d] = match joint.kind {
                            JointKind::Free => group_parent,
                            _ => t.dof_parent[first],
                        };
                    } else {
                        t.rate_parent[d] = last;
                    }
                    let slides = joint.kind == JointKind::Slide
                        || (joint.kind == JointKind::Free && d < first + translations);
                    t.translation_only[d] = slides && last.is_none_or(|p| t.translation_only[p]);
                    last = Some(d);
                }
            }
            t.body_dof[b] = last;
        }
        t
    }
}

/// Computes body poses, joint axes and lumped inertias at configuration `q` (length nq).
pub(crate) fn forward_kinematics(model: &Model, ws: &mut Workspace, q: &[f64]) {
    forward_kinematics_inline(model, ws, q)
}

/// [`forward_kinematics`], inlined where it is called (into the derivative pass's AVX2 copy).
#[inline(always)]
pub(crate) fn forward_kinematics_inline(model: &Model, ws: &mut Workspace, q: &[f64]) {
    if ws.scalar {
        kinematics_for::<true>(model, ws, q)
    } else {
        kinematics_for::<false>(model, ws, q)
    }
}

/// The kinematics, compiled for trees of hinges and slides alone (`SCALAR`) or for any tree.
#[inline(always)]
fn kinematics_for<const SCALAR: bool>(model: &Model, ws: &mut Workspace, q: &[f64]) {
    debug_assert_eq!(q.len(), model.nq());
    ws.composites_ready = false;
    ws.kinematics_ready = true;
    for inertia in ws.inertia.iter_mut() {
        *inertia = Inertia::ZERO;
    }
    for (b, body) in model.bodies.iter().enumerate() {
        // Rotations that are exactly the identity (world children, slide-only chains, bodies
        // without an offset rotation) skip their matrix products.
        let (parent_rot, parent_pos, parent_identity) = match body.parent {
            Some(p) => (ws.body_rot[p], ws.body_pos[p], ws.body_identity[p]),
            None => (DMat3::IDENTITY, DVec3::ZERO, true),
        };
        let offset_identity = body.quat == DQuat::IDENTITY;
        if !offset_identity && ws.offset_quat[b] != body.quat {
            ws.offset_quat[b] = body.quat;
            ws.offset_rot[b] = DMat3::from_quat(body.quat);
        }
        let mut identity = parent_identity && offset_identity;
        let mut rot = match (parent_identity, offset_identity) {
            (_, true) => parent_rot,
            (true, false) => ws.offset_rot[b],
            (false, false) => parent_rot * ws.offset_rot[b],
        };
        let mut pos = if parent_identity {
            parent_pos + body.pos
        } else {
            parent_pos + parent_rot * body.pos
        };
        for &j in &body.joints {
            let joint = &model.joints[j];
            let (d, qa) = if SCALAR {
                (j, j)
            } else {
                (ws.joint_dof[j], ws.joint_qpos[j])
            };
            match joint.kind {
                JointKind::Hinge => {
                    let axis = if identity {
                        joint.axis
                    } else {
                        rot * joint.axis
                    };
                    let anchor = if identity {
                        pos + joint.pos
                    } else {
                        pos + rot * joint.pos
                    };
                    ws.axis[d] = Motion::new(axis, anchor.cross(axis));
                    let turn = DMat3::from_axis_angle(joint.axis, q[qa] - joint.reference);
                    rot = if identity { turn } else { rot * turn };
                    identity = false;
                    pos = anchor - rot * joint.pos;
                }
                JointKind::Slide => {
                    let axis = if identity {
                        joint.axis
                    } else {
                        rot * joint.axis
                    };
                    ws.axis[d] = Motion::new(DVec3::ZERO, axis);
                    pos += axis * (q[qa] - joint.reference);
                }
                JointKind::Ball => {
                    let anchor = pos + rot * joint.pos;
                    rot *= DMat3::from_quat(unit_quaternion(&q[qa..qa + 4]));
                    identity = false;
                    pos = anchor - rot * joint.pos;
                    for k in 0..3 {
                        let axis = rot.col(k);
                        ws.axis[d + k] = Motion::new(axis, anchor.cross(axis));
                    }
                }
                JointKind::Free => {
                    pos = DVec3::new(q[qa], q[qa + 1], q[qa + 2]);
                    rot = DMat3::from_quat(unit_quaternion(&q[qa + 3..qa + 7]));
                    identity = false;
                    for k in 0..3 {
                        ws.axis[d + k] = Motion::new(DVec3::ZERO, DVec3::AXES[k]);
                        let axis = rot.col(k);
                        ws.axis[d + 3 + k] = Motion::new(axis, pos.cross(axis));
                    }
                }
            }
        }
        ws.body_rot[b] = rot;
        ws.body_pos[b] = pos;
        ws.body_identity[b] = identity;
        if let Some(d) = ws.body_dof[b] {
            let (com, inertia_com) = if identity {
                (pos + body.com, body.inertia)
            } else {
                (pos + rot * body.com, rot * body.inertia * rot.transpose())
            };
            ws.inertia[d] += Inertia::from_com(body.mass, com, inertia_com);
        }
    }
}

/// The rotation of a stored quaternion (w, x, y, z), normalized as MuJoCo does (a zero
/// quaternion is the identity).
#[inline]
pub(crate) fn unit_quaternion(q: &[f64]) -> DQuat {
    let r = DQuat::from_xyzw(q[1], q[2], q[3], q[0]);
    let n = r.length();
    if n > 0.0 && n.is_finite() {
        r / n
    } else {
        DQuat::IDENTITY
    }
}

/// World position of site `s` after [`forward_kinematics`].
pub(crate) fn site_position(model: &Model, ws: &Workspace, s: usize) -> DVec3 {
    let site = &model.sites[s];
    match site.body {
        Some(b) => ws.body_pos[b] + ws.body_rot[b] * site.pos,
        None => site.pos,
    }
}

/// Translational Jacobian of site `s` after [`forward_kinematics`]: `out` is 3 × nv, row-major,
/// with `d p / d t = J v`.
pub(crate) fn site_jacobian(model: &Model, ws: &Workspace, s: usize, out: &mut [f64]) {
    let nv = ws.nv();
    debug_assert_eq!(out.len(), 3 * nv);
    out.fill(0.0);
    let p = site_position(model, ws, s);
    let dof = model.sites[s].body.and_then(|b| ws.body_dof[b]);
    let chain = dof.map_or(&[][..], |d| ws.self_and_ancestors(d));
    for &k in chain {
        let col = ws.axis[k].point_velocity(p);
        out[k] = col.x;
        out[nv + k] = col.y;
        out[2 * nv + k] = col.z;
    }
}
