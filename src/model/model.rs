//! The in-memory model: a kinematic tree of rigid bodies with hinge and slide joints,
//! named sites and joint motors. Loaders (MJCF, URDF) produce it; the dynamics consume it.
//!
//! Conventions follow MuJoCo: quaternions are `(w, x, y, z)` and stored as [`DQuat`]
//! (glam's `x, y, z, w` fields), positions and axes are in the parent body's frame,
//! inertias are about the body's centre of mass in the body frame.

use glam::{DMat3, DQuat, DVec3};

/// What kind of one-degree-of-freedom joint connects a body to its parent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis` through `pos`; q is the angle in radians.
    Hinge,
    /// Translation along `axis`; q is the displacement in metres.
    Slide,
}

/// One degree of freedom. Joint `i` owns generalized coordinate `q[i]` and velocity `v[i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// The joint's name.
    pub name: String,
    /// Hinge or slide.
    pub kind: JointKind,
    /// Index into [`Model::bodies`] of the body this joint moves.
    pub body: usize,
    /// Unit axis in the body frame.
    pub axis: DVec3,
    /// Anchor point in the body frame (matters for hinges only).
    pub pos: DVec3,
    /// MuJoCo's `ref`: the value of q at which the body sits in its reference pose.
    pub reference: f64,
    /// Rotor inertia added to the mass-matrix diagonal.
    pub armature: f64,
    /// Viscous damping: passive force `-damping * v`.
    pub damping: f64,
    /// Joint spring: passive force `-stiffness * (q - springref)`.
    pub stiffness: f64,
    /// The spring's rest value of q.
    pub springref: f64,
    /// Joint limits, when the joint is limited.
    pub range: Option<[f64; 2]>,
}

/// A rigid body. Bodies are stored parents first (a body's parent has a smaller index).
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// The body's name.
    pub name: String,
    /// Parent body, `None` for children of the world.
    pub parent: Option<usize>,
    /// Frame of this body relative to its parent (at q = reference).
    pub pos: DVec3,
    /// Orientation of this body's frame in its parent's (at q = reference).
    pub quat: DQuat,
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the body frame.
    pub com: DVec3,
    /// Rotational inertia about the centre of mass, in the body frame (symmetric).
    pub inertia: DMat3,
    /// Joints of this body, in the order they are applied (indices into [`Model::joints`]).
    pub joints: Vec<usize>,
}

/// A named point fixed to a body (end effectors, contact points).
#[derive(Clone, Debug, PartialEq)]
pub struct Site {
    /// The site's name.
    pub name: String,
    /// Body the site is fixed to, `None` for the world.
    pub body: Option<usize>,
    /// Position in the body frame.
    pub pos: DVec3,
    /// Orientation in the body frame.
    pub quat: DQuat,
}

/// A motor on one joint: generalized force `gear * u` on that joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    /// The actuator's name.
    pub name: String,
    /// Index into [`Model::joints`] of the joint it drives.
    pub joint: usize,
    /// Generalized force per unit of control.
    pub gear: f64,
    /// Control bounds, when the control is limited.
    pub ctrlrange: Option<[f64; 2]>,
}

/// A kinematic tree of bodies with hinge and slide joints (so nq = nv).
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// The model's name (MJCF `<mujoco model="…">`, URDF `<robot name="…">`).
    pub name: String,
    /// The file's simulation time step in seconds (MJCF `<option timestep>`, else 0.002).
    pub timestep: f64,
    /// Gravitational acceleration in the world frame (m/s²).
    pub gravity: DVec3,
    /// The bodies, parents first.
    pub bodies: Vec<Body>,
    /// The joints; joint `i` is coordinate `q[i]`.
    pub joints: Vec<Joint>,
    /// The named sites.
    pub sites: Vec<Site>,
    /// The motors; actuator `k` is control `u[k]`.
    pub actuators: Vec<Actuator>,
}

impl Model {
    /// Number of generalized coordinates (equal to [`Model::nv`] for hinge and slide joints).
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// Number of degrees of freedom.
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// Number of actuators (controls).
    pub fn nu(&self) -> usize {
        self.actuators.len()
    }

    /// The index of the body named `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// The index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The index of the site named `name`.
    pub fn site_index(&self, name: &str) -> Option<usize> {
        self.sites.iter().position(|s| s.name == name)
    }

    /// The actuation matrix B (nv × nu, row-major): `tau = B u`.
    pub fn actuation_matrix(&self) -> Vec<f64> {
        let (nv, nu) = (self.nv(), self.nu());
        let mut b = vec![0.0; nv * nu];
        for (k, act) in self.actuators.iter().enumerate() {
            b[act.joint * nu + k] += act.gear;
        }
        b
    }

    /// Whether joint `j` is driven by at least one actuator.
    pub fn is_actuated(&self, j: usize) -> bool {
        self.actuators.iter().any(|a| a.joint == j && a.gear != 0.0)
    }

    /// Total mass of all bodies.
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
}
