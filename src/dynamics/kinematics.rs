//! Forward kinematics: body poses, world-frame joint motion axes, world-frame spatial inertias
//! lumped per degree of freedom, and site positions and Jacobians.
//!
//! Joint transforms follow MuJoCo's `mj_kinematics`: a body's frame is its parent's frame times
//! the body offset `(pos, quat)`, then each of its joints in order, each expressed in the frame left
//! by the previous one. A hinge with axis `a` through `p` rotates by `q − ref` about that line; a
//! slide translates by `(q − ref) a`.

use super::spatial::{Force, Inertia, Motion};
use crate::model::{JointKind, Model};
use glam::{DMat3, DQuat, DVec3};

/// Scratch space for one model topology. Make one per thread with [`Workspace::new`] and reuse it
/// for every call; it may be used with any model of the same topology (e.g. perturbed masses).
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Parent degree of freedom of each dof (`None`: attached to the world).
    pub(crate) dof_parent: Vec<Option<usize>>,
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
    // Per-dof recursion buffers.
    pub(crate) vel: Vec<Motion>,
    pub(crate) acc: Vec<Motion>,
    pub(crate) force: Vec<Force>,
    pub(crate) composite: Vec<Inertia>,
    pub(crate) bilinear: Vec<super::spatial::Bilinear>,
    pub(crate) nu_q: Vec<Motion>,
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
}

impl Workspace {
    /// Builds the dof tree of `model`. Bodies must be stored parents first and joints in body
    /// order, which the loaders guarantee.
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        let nb = model.bodies.len();
        let mut dof_parent = vec![None; nv];
        let mut body_dof: Vec<Option<usize>> = vec![None; nb];
        for (b, body) in model.bodies.iter().enumerate() {
            let mut last = body.parent.and_then(|p| body_dof[p]);
            for &j in &body.joints {
                dof_parent[j] = last;
                last = Some(j);
            }
            body_dof[b] = last;
        }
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
        let translation_only = (0..nv)
            .map(|j| {
                chain[chain_start[j]..chain_start[j + 1]]
                    .iter()
                    .all(|&k| model.joints[k].kind == JointKind::Slide)
            })
            .collect();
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
            body_dof,
            body_rot: vec![DMat3::IDENTITY; nb],
            body_pos: vec![DVec3::ZERO; nb],
            body_identity: vec![true; nb],
            axis: vec![Motion::ZERO; nv],
            inertia: vec![Inertia::ZERO; nv],
            vel: vec![Motion::ZERO; nv],
            acc: vec![Motion::ZERO; nv],
            force: vec![Force::ZERO; nv],
            composite: vec![Inertia::ZERO; nv],
            bilinear: vec![Default::default(); nv],
            nu_q: vec![Motion::ZERO; nv],
            alpha_q: vec![Motion::ZERO; nv],
            composites_ready: false,
            kinematics_ready: false,
        }
    }

    /// Whether this workspace was made for `model`'s topology (the same tree of bodies and
    /// joints, the same joint kinds), so that it may serve it: masses, frames and axes may
    /// differ.
    pub fn fits(&self, model: &Model) -> bool {
        let nv = model.nv();
        if self.nv() != nv || self.body_dof.len() != model.bodies.len() {
            return false;
        }
        // Walks the tree as `new` does; the bodies before b already matched, so their stored
        // dofs stand for the model's.
        for (b, body) in model.bodies.iter().enumerate() {
            if body.parent.is_some_and(|p| p >= b) {
                return false;
            }
            let mut last = body.parent.and_then(|p| self.body_dof[p]);
            for &j in &body.joints {
                if j >= nv || self.dof_parent[j] != last {
                    return false;
                }
                last = Some(j);
            }
            if self.body_dof[b] != last {
                return false;
            }
        }
        (0..nv).all(|j| {
            let slides = self
                .self_and_ancestors(j)
                .iter()
                .all(|&k| model.joints[k].kind == JointKind::Slide);
            slides == self.translation_only[j]
        })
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
}

/// Computes body poses, joint axes and lumped inertias at configuration `q` (length nq).
pub(crate) fn forward_kinematics(model: &Model, ws: &mut Workspace, q: &[f64]) {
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
            let axis = if identity {
                joint.axis
            } else {
                rot * joint.axis
            };
            let angle = q[j] - joint.reference;
            match joint.kind {
                JointKind::Hinge => {
                    let anchor = if identity {
                        pos + joint.pos
                    } else {
                        pos + rot * joint.pos
                    };
                    ws.axis[j] = Motion::new(axis, anchor.cross(axis));
                    let turn = DMat3::from_axis_angle(joint.axis, angle);
                    rot = if identity { turn } else { rot * turn };
                    identity = false;
                    pos = anchor - rot * joint.pos;
                }
                JointKind::Slide => {
                    ws.axis[j] = Motion::new(DVec3::ZERO, axis);
                    pos += axis * angle;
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
