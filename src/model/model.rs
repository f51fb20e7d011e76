//! The in-memory model: a kinematic tree of rigid bodies with hinge, slide, ball and free
//! joints, fixed tendons, named sites and actuators. Loaders (MJCF, URDF) produce it; the
//! dynamics consume it.
//!
//! Coordinates follow MuJoCo's `qpos`/`qvel` layout: joint `j` owns
//! [`JointKind::nq`] consecutive entries of q starting at [`Model::qpos_addresses`]`[j]` and
//! [`JointKind::nv`] consecutive entries of v (and of τ) starting at
//! [`Model::dof_addresses`]`[j]`. A hinge or slide has one of each; a ball joint a unit
//! quaternion (w, x, y, z) and three body-frame angular velocities; a free joint a world
//! position and a unit quaternion, then the world-frame linear velocity and the body-frame
//! angular velocity. So nq ≠ nv as soon as a ball or free joint exists.
//!
//! Conventions follow MuJoCo: quaternions are `(w, x, y, z)` and stored as [`DQuat`]
//! (glam's `x, y, z, w` fields), positions and axes are in the parent body's frame,
//! inertias are about the body's centre of mass in the body frame.

use super::muscle::Muscle;
use glam::{DMat3, DQuat, DVec3};

/// What kind of joint connects a body to its parent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about `axis` through `pos`; q is the angle in radians.
    Hinge,
    /// Translation along `axis`; q is the displacement in metres.
    Slide,
    /// Rotation about `pos` in any direction: q is a unit quaternion (w, x, y, z) relative to
    /// the body's reference frame, v the angular velocity in the body frame.
    Ball,
    /// Six degrees of freedom of a child of the world: q is the body frame's world position and
    /// unit quaternion (w, x, y, z) (the body's own `pos`/`quat` are only its reference pose), v
    /// the world-frame linear velocity then the body-frame angular velocity (MuJoCo's layout).
    Free,
}

impl JointKind {
    /// Number of configuration coordinates (1, 1, 4, 7).
    pub fn nq(self) -> usize {
        match self {
            JointKind::Hinge | JointKind::Slide => 1,
            JointKind::Ball => 4,
            JointKind::Free => 7,
        }
    }

    /// Number of degrees of freedom (1, 1, 3, 6).
    pub fn nv(self) -> usize {
        match self {
            JointKind::Hinge | JointKind::Slide => 1,
            JointKind::Ball => 3,
            JointKind::Free => 6,
        }
    }

    /// Whether this joint has one coordinate and one degree of freedom (hinge, slide).
    pub fn is_scalar(self) -> bool {
        matches!(self, JointKind::Hinge | JointKind::Slide)
    }

    /// The name MJCF uses for the kind.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Hinge => "hinge",
            JointKind::Slide => "slide",
            JointKind::Ball => "ball",
            JointKind::Free => "free",
        }
    }
}

/// One joint. Joint `j` owns the coordinates and dofs described in the [`Model`] docs;
/// for a hinge or slide they are one each.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// The joint's name.
    pub name: String,
    /// Hinge or slide.
    pub kind: JointKind,
    /// Index into [`Model::bodies`] of the body this joint moves.
    pub body: usize,
    /// Unit axis in the body frame (hinge and slide only).
    pub axis: DVec3,
    /// Anchor point in the body frame (hinges and ball joints).
    pub pos: DVec3,
    /// MuJoCo's `ref`: the value of q at which the body sits in its reference pose (hinge and
    /// slide only).
    pub reference: f64,
    /// Rotor inertia added to the mass-matrix diagonal (of each of the joint's dofs).
    pub armature: f64,
    /// Viscous damping: passive force `-damping * v` (on each of the joint's dofs).
    pub damping: f64,
    /// Joint spring: passive force `-stiffness * (q - springref)` (hinge and slide; the loaders
    /// refuse a spring on a ball or free joint).
    pub stiffness: f64,
    /// The spring's rest value of q.
    pub springref: f64,
    /// Joint limits, when the joint is limited.
    pub range: Option<[f64; 2]>,
}

impl Joint {
    /// A free joint named `name` on `body` (a child of the world), as MuJoCo's `<freejoint>`:
    /// no damping, spring, armature or range.
    pub(crate) fn free(name: String, body: usize) -> Joint {
        Joint {
            name,
            kind: JointKind::Free,
            body,
            axis: DVec3::Z,
            pos: DVec3::ZERO,
            reference: 0.0,
            armature: 0.0,
            damping: 0.0,
            stiffness: 0.0,
            springref: 0.0,
            range: None,
        }
    }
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

/// A fixed tendon (MJCF `<tendon><fixed>`): a length `L = Σ coef_i q_i` over hinge and slide
/// joints, with MuJoCo's passive spring (dead band `springlength`) and damper, and a rotor
/// inertia `armature` that adds `armature · c cᵀ` to the mass matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Tendon {
    /// The tendon's name.
    pub name: String,
    /// (index into [`Model::joints`], coefficient) per joint; hinge and slide joints only.
    pub joints: Vec<(usize, f64)>,
    /// Spring stiffness (force per unit length outside the dead band).
    pub stiffness: f64,
    /// The spring's dead band [low, high]: no spring force while `low ≤ L ≤ high`.
    pub springlength: [f64; 2],
    /// Viscous damping: force `-damping * dL/dt`.
    pub damping: f64,
    /// Rotor inertia of the tendon.
    pub armature: f64,
}

/// What an actuator pulls on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transmission {
    /// A hinge or slide joint (index into [`Model::joints`]): force `gear · u` on its dof.
    Joint(usize),
    /// A fixed tendon (index into [`Model::tendons`]): force `gear · u` along the tendon, that is
    /// `coef_i · gear · u` on each of its joints.
    Tendon(usize),
}

/// An actuator's activation dynamics (MuJoCo's `dyntype`): how its activation `act` follows the
/// control `u`. With [`Activation::None`] the force uses `u` itself.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    /// No activation state: the force uses the control.
    None,
    /// `d act/dt = (u - act) / timeconst` (MuJoCo's `filter`, integrated by Euler).
    Filter {
        /// Time constant in seconds (MuJoCo's `dynprm[0]`).
        timeconst: f64,
    },
    /// The same filter, integrated exactly over a time step (MuJoCo's `filterexact`).
    FilterExact {
        /// Time constant in seconds (MuJoCo's `dynprm[0]`).
        timeconst: f64,
    },
    /// `d act/dt = u` (MuJoCo's `integrator`).
    Integrator,
    /// MuJoCo's muscle activation ([`super::muscle::activation_rate`]): a first-order lag
    /// whose time constant depends on the activation and on whether it rises or falls.
    Muscle {
        /// Activation time constant in seconds (`dynprm[0]`, `timeconst[0]`, default 0.01).
        activation: f64,
        /// Deactivation time constant in seconds (`dynprm[1]`, `timeconst[1]`, default 0.04).
        deactivation: f64,
        /// Width of the sigmoid that blends the two (`dynprm[2]`, `tausmooth`; 0: a switch).
        smoothing: f64,
    },
}

impl Activation {
    /// d act/dt for control `ctrl` and activation `act` (MuJoCo's `act_dot`; `None` has no
    /// activation and gives 0). The control is taken as given: MuJoCo clamps it to a limited
    /// `ctrlrange` first.
    pub fn rate(&self, ctrl: f64, act: f64) -> f64 {
        match *self {
            Activation::None => 0.0,
            Activation::Filter { timeconst } | Activation::FilterExact { timeconst } => {
                (ctrl - act) / timeconst.max(1e-15)
            }
            Activation::Integrator => ctrl,
            Activation::Muscle {
                activation,
                deactivation,
                smoothing,
            } => super::muscle::activation_rate(ctrl, act, activation, deactivation, smoothing),
        }
    }
}

/// An actuator with MuJoCo's fixed gain and affine bias: its scalar force is
///
/// ```text
/// force = gain · w + bias[0] + bias[1] · L + bias[2] · dL/dt
/// ```
///
/// where w is the control (or the activation, see [`Activation`]) and L the actuator length,
/// `gear` times the joint's position or the tendon's length; the generalized force is `gear ·
/// force` on the joint's dof (`gear · coef_i · force` on a tendon's joints). A plain motor
/// (MJCF `<motor>`, URDF) has gain 1, no bias, no activation: generalized force `gear · u`.
/// A muscle ([`Actuator::muscle`]) has MuJoCo's muscle gain and bias in place of `gain` and
/// `bias`: `force = gain(L, dL/dt) · act + bias(L)` ([`Actuator::force`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    /// The actuator's name.
    pub name: String,
    /// The joint or tendon it drives.
    pub transmission: Transmission,
    /// Transmission ratio (MuJoCo's `gear[0]`).
    pub gear: f64,
    /// Control bounds, when the control is limited.
    pub ctrlrange: Option<[f64; 2]>,
    /// Force per unit of control or activation (MuJoCo's `gainprm[0]`, fixed gain).
    pub gain: f64,
    /// The affine bias (MuJoCo's `biasprm[0..3]`, all zero without a bias): a position servo
    /// has `[0, -kp, -kv]`, a velocity servo `[0, 0, -kv]`.
    pub bias: [f64; 3],
    /// The activation dynamics.
    pub activation: Activation,
    /// Force bounds (MuJoCo clamps the scalar force), when the force is limited.
    pub forcerange: Option<[f64; 2]>,
    /// MuJoCo's muscle force law, which then replaces `gain` and `bias` (both 0).
    pub muscle: Option<Muscle>,
}

impl Actuator {
    /// A plain motor: generalized force `gear · u` through `transmission`.
    pub fn motor(
        name: impl Into<String>,
        transmission: Transmission,
        gear: f64,
        ctrlrange: Option<[f64; 2]>,
    ) -> Self {
        Actuator {
            name: name.into(),
            transmission,
            gear,
            ctrlrange,
            gain: 1.0,
            bias: [0.0; 3],
            activation: Activation::None,
            forcerange: None,
            muscle: None,
        }
    }

    /// The joint it drives, when its transmission is a joint.
    pub fn joint(&self) -> Option<usize> {
        match self.transmission {
            Transmission::Joint(j) => Some(j),
            Transmission::Tendon(_) => None,
        }
    }

    /// Whether its force is `gear · u` exactly: unit gain, no bias, no activation, no force
    /// limits (what the optimization layers assume today).
    pub fn is_plain_motor(&self) -> bool {
        self.gain == 1.0
            && self.bias == [0.0; 3]
            && self.activation == Activation::None
            && self.forcerange.is_none()
            && self.muscle.is_none()
    }

    /// The scalar force (MuJoCo's `actuator_force`) at actuator length `length` and velocity
    /// `velocity` for input `w`: the activation when the actuator has one, else the control
    /// (which MuJoCo clamps to a limited `ctrlrange` first, as
    /// [`crate::dynamics::Actuation::forces`] does). `acc0` matters only for a
    /// muscle whose peak force is `scale / acc0` ([`crate::dynamics::Actuation::acc0`]). The
    /// result is clamped to `forcerange` when the force is limited.
    pub fn force(&self, length: f64, velocity: f64, w: f64, acc0: f64) -> f64 {
        let force = match &self.muscle {
            Some(m) => m.gain(length, velocity, acc0) * w + m.bias(length, acc0),
            None => {
                let [b0, b1, b2] = self.bias;
                self.gain * w + b0 + b1 * length + b2 * velocity
            }
        };
        match self.forcerange {
            // MuJoCo's mju_clip (never panics, unlike f64::clamp with lo > hi).
            Some([lo, hi]) => force.max(lo).min(hi),
            None => force,
        }
    }
}

/// The medium the bodies move through: MJCF `<option density viscosity wind>`, MuJoCo's
/// inertia-box fluid model ([`crate::dynamics`] applies it). All zero (the default): no fluid.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fluid {
    /// ρ, kg/m³.
    pub density: f64,
    /// μ, Pa·s.
    pub viscosity: f64,
    /// The medium's velocity in the world frame, m/s.
    pub wind: DVec3,
}

impl Fluid {
    /// Whether it exerts any force (MuJoCo skips the model when density and viscosity are 0).
    pub fn is_active(&self) -> bool {
        self.density != 0.0 || self.viscosity != 0.0
    }
}

/// A kinematic tree of bodies and joints with its tendons, sites and actuators.
///
/// Coordinates follow MuJoCo's `qpos`/`qvel` layout: joint `j` owns [`JointKind::nq`]
/// consecutive entries of q from [`Model::qpos_addresses`]`[j]` and [`JointKind::nv`] entries of
/// v (and τ) from [`Model::dof_addresses`]`[j]`: one each for a hinge or slide, a unit quaternion
/// (w, x, y, z) and three body-frame angular velocities for a ball joint, a world position and a
/// unit quaternion, then the world-frame linear and the body-frame angular velocity, for a free
/// joint.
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
    /// The joints, in body order (coordinates and dofs follow this order).
    pub joints: Vec<Joint>,
    /// The fixed tendons.
    pub tendons: Vec<Tendon>,
    /// The fluid medium (none by default).
    pub fluid: Fluid,
    /// The named sites.
    pub sites: Vec<Site>,
    /// The actuators; actuator `k` is control `u[k]`.
    pub actuators: Vec<Actuator>,
    /// What the loader accepted but does not model (dry friction, joint limits, contacts in a
    /// non-contact problem, ...), one line each, naming the element and where it is written
    /// (`line L, column C: <joint> 'knee': frictionloss ignored ...`). The library prints
    /// nothing; the command line writes these once on stderr.
    pub notes: Vec<String>,
}

impl Model {
    /// Number of generalized coordinates (equal to [`Model::nv`] for hinge and slide joints).
    pub fn nq(&self) -> usize {
        self.joints.iter().map(|j| j.kind.nq()).sum()
    }

    /// Number of degrees of freedom.
    pub fn nv(&self) -> usize {
        self.joints.iter().map(|j| j.kind.nv()).sum()
    }

    /// Whether every joint is a hinge or a slide, so that nq = nv and coordinate, dof and joint
    /// indices coincide.
    pub fn is_scalar(&self) -> bool {
        self.joints.iter().all(|j| j.kind.is_scalar())
    }

    /// The first coordinate of each joint (MuJoCo's `jnt_qposadr`).
    pub fn qpos_addresses(&self) -> Vec<usize> {
        addresses(self.joints.iter().map(|j| j.kind.nq()))
    }

    /// The first dof of each joint (MuJoCo's `jnt_dofadr`).
    pub fn dof_addresses(&self) -> Vec<usize> {
        addresses(self.joints.iter().map(|j| j.kind.nv()))
    }

    /// The joint of each dof (MuJoCo's `dof_jntid`).
    pub fn dof_joints(&self) -> Vec<usize> {
        self.joints
            .iter()
            .enumerate()
            .flat_map(|(j, joint)| std::iter::repeat_n(j, joint.kind.nv()))
            .collect()
    }

    /// A name per dof: the joint's name for hinges and slides, `NAME:x|y|z` for the three
    /// rotations of a ball, `NAME:tx|ty|tz|rx|ry|rz` for a free joint.
    pub fn dof_names(&self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.nv());
        for joint in &self.joints {
            match joint.kind {
                JointKind::Hinge | JointKind::Slide => names.push(joint.name.clone()),
                JointKind::Ball => {
                    names.extend(["x", "y", "z"].map(|a| format!("{}:{a}", joint.name)))
                }
                JointKind::Free => names.extend(
                    ["tx", "ty", "tz", "rx", "ry", "rz"].map(|a| format!("{}:{a}", joint.name)),
                ),
            }
        }
        names
    }

    /// A name per coordinate: the joint's name for hinges and slides, `NAME:qw|qx|qy|qz` for a
    /// ball's quaternion, `NAME:x|y|z|qw|qx|qy|qz` for a free joint.
    pub fn qpos_names(&self) -> Vec<String> {
        let mut names = Vec::with_capacity(self.nq());
        for joint in &self.joints {
            let parts: &[&str] = match joint.kind {
                JointKind::Hinge | JointKind::Slide => {
                    names.push(joint.name.clone());
                    continue;
                }
                JointKind::Ball => &["qw", "qx", "qy", "qz"],
                JointKind::Free => &["x", "y", "z", "qw", "qx", "qy", "qz"],
            };
            names.extend(parts.iter().map(|a| format!("{}:{a}", joint.name)));
        }
        names
    }

    /// The reference configuration (MuJoCo's `qpos0`): `ref` for hinges and slides, the
    /// identity quaternion for ball joints, the body's reference pose for free joints.
    pub fn reference_configuration(&self) -> Vec<f64> {
        let mut q = Vec::with_capacity(self.nq());
        for joint in &self.joints {
            match joint.kind {
                JointKind::Hinge | JointKind::Slide => q.push(joint.reference),
                JointKind::Ball => q.extend([1.0, 0.0, 0.0, 0.0]),
                JointKind::Free => {
                    let body = &self.bodies[joint.body];
                    let (p, r) = (body.pos, body.quat);
                    q.extend([p.x, p.y, p.z, r.w, r.x, r.y, r.z]);
                }
            }
        }
        q
    }

    /// The dof each actuator drives when every actuator drives a hinge or slide joint
    /// directly; otherwise the index of the first that does not (a tendon actuator).
    pub fn motor_dofs(&self) -> Result<Vec<usize>, usize> {
        let dof = self.dof_addresses();
        self.actuators
            .iter()
            .enumerate()
            .map(|(k, a)| a.joint().map(|j| dof[j]).ok_or(k))
            .collect()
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

    /// The actuation matrix B (nv × nu, row-major): `tau = B u` for the gain part of the force
    /// (MuJoCo's actuator moments times the gain: a joint actuator's column holds `gear · gain`
    /// at its dof, a tendon actuator's `coef_i · gear · gain` at its joints' dofs).
    pub fn actuation_matrix(&self) -> Vec<f64> {
        let (nv, nu) = (self.nv(), self.nu());
        let dof = self.dof_addresses();
        let mut b = vec![0.0; nv * nu];
        for (k, act) in self.actuators.iter().enumerate() {
            match act.transmission {
                Transmission::Joint(j) => b[dof[j] * nu + k] += act.gear * act.gain,
                Transmission::Tendon(t) => {
                    for &(j, coef) in &self.tendons[t].joints {
                        b[dof[j] * nu + k] += coef * act.gear * act.gain;
                    }
                }
            }
        }
        b
    }

    /// Whether dof `d` is driven by at least one actuator.
    pub fn is_actuated(&self, d: usize) -> bool {
        let (nu, b) = (self.nu(), self.actuation_matrix());
        (0..nu).any(|k| b[d * nu + k] != 0.0)
    }

    /// Total mass of all bodies.
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }
}

/// Running sums: the start of each block of the given sizes.
fn addresses(sizes: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut next = 0;
    sizes
        .map(|n| {
            let at = next;
            next += n;
            at
        })
        .collect()
}
