//! Feedback policies learned from trajectory optimization (Mordatch & Todorov, "Combining the
//! benefits of function approximation and trajectory optimization", RSS 2014; the lecture's
//! second part).
//!
//! A policy is a small MLP u = π_θ(q, v) ([`mlp`]). Joint training minimizes, over θ and N
//! trajectories X¹..X^N from sampled initial states,
//!
//! ```text
//!     Σ_{i,t} C(x^{i,t}) + R ||π_θ(x^{i,t}) − u^{i,t}||²
//! ```
//!
//! by alternating ([`train()`]): (a) one batched trajectory solve in which the effort term is
//! measured from the policy's controls along the current trajectories (the problem's control
//! reference, "stay close to the policy"), and (b) a regression of the policy onto the
//! trajectories' states and controls. The regression injects noise through the trajectory
//! optimizer's feedback gains: inputs x + ε, targets u + K ε ([`gain`] derives K from the
//! Gauss-Newton/KKT system), streamed per minibatch so memory does not grow with the number of
//! noise copies. [`rollout()`] runs a policy closed loop in the forward simulator; [`store`] saves
//! and loads policies as safetensors; [`mod@file`] reads the `[policy]` table of a problem file.

pub mod evaluation;
pub mod file;
pub mod gain;
pub mod mlp;
pub mod online;
pub(crate) mod realize;
pub mod rollout;
pub mod store;
pub mod train;

pub use gain::{feedback_gains, FeedbackGains};
pub use mlp::Mlp;
pub use rollout::{rollout, Rollout, SuccessCriterion};
pub use train::{train, Method, TrainOptions, TrainReport};

use crate::dynamics::configuration::differentiate;
use crate::model::{Model, Transmission};
use crate::problem::file::TableError;
use std::fmt;

/// Why a policy operation failed; each variant names the field, tensor or file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolicyError {
    /// A bad value: an option, a tensor's shape, a policy for another model.
    #[error("{field}: {message}")]
    Invalid {
        /// The field or tensor.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A field of a policy problem file: `file:line:column: field: message`.
    #[error(transparent)]
    Located(TableError),
    /// The problem part of a policy problem file (the message names file, line and field).
    #[error("{0}")]
    Problem(String),
    /// The bytes are not a safetensors file.
    #[error("not a safetensors file: {0}")]
    Format(String),
    /// A policy file read, but not usable (wrong tensors, another model).
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// A file could not be read or written.
    #[error("cannot access {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// A computation failed: a singular system, a diverging regression.
    #[error("{0}")]
    Numerical(String),
}

impl PolicyError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        PolicyError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// [`PolicyError::Io`] naming `path`.
    pub(crate) fn io(path: &std::path::Path, e: std::io::Error) -> Self {
        PolicyError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    }
}

/// For each of `model`'s nq coordinates, whether it is a quaternion component (a ball joint's
/// four, a free joint's last four).
pub(crate) fn quaternion_coordinates(model: &Model) -> Vec<bool> {
    use crate::model::JointKind;
    let mut out = Vec::with_capacity(model.nq());
    for joint in &model.joints {
        let (linear, rotation) = match joint.kind {
            JointKind::Hinge | JointKind::Slide => (1, 0),
            JointKind::Ball => (0, 4),
            JointKind::Free => (3, 4),
        };
        out.extend(std::iter::repeat_n(false, linear));
        out.extend(std::iter::repeat_n(true, rotation));
    }
    out
}

/// Which model a policy is for: its name, sizes and a hash of its topology (what the policy's
/// inputs and outputs mean). Masses, inertias and lengths are not part of it: a policy trained
/// on the nominal model may be run on a perturbed one.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelIdentity {
    /// The model's name (MJCF `<mujoco model="…">`, URDF `<robot name="…">`).
    pub name: String,
    /// Generalized coordinates.
    pub nq: usize,
    /// Controls.
    pub nu: usize,
    /// 16 hex digits: FNV-1a (64 bit) of the topology in words (each body's parent and joints
    /// with kind and axis, each actuator's joint and gear).
    pub topology: String,
}

impl ModelIdentity {
    /// The identity of `model`.
    pub fn of(model: &Model) -> Self {
        // FNV-1a, 64 bit (Fowler, Noll, Vo): stable across builds and platforms, unlike std's
        // hasher, which is only stable within one build.
        let hash = Self::topology_text(model)
            .bytes()
            .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
            });
        ModelIdentity {
            name: model.name.clone(),
            nq: model.nq(),
            nu: model.nu(),
            topology: format!("{hash:016x}"),
        }
    }

    /// The topology in words: each body's parent and joints (kind, axis), each actuator's
    /// joint and gear. Axes and gears are written to 9 significant digits, so that the same
    /// model file always gives the same text.
    pub(crate) fn topology_text(model: &Model) -> String {
        let number = |x: f64| format!("{:.8e}", x + 0.0); // + 0.0: −0 reads as 0
        let mut text = String::new();
        for body in &model.bodies {
            let parent = body.parent.map_or("world".to_string(), |p| p.to_string());
            text += &format!("body<{parent}:");
            for &j in &body.joints {
                let joint = &model.joints[j];
                let kind = joint.kind.as_str();
                let axis = joint.axis.to_array().map(number).join(",");
                text += &format!(" {j}={kind}({axis})");
            }
            text += ";";
        }
        for a in &model.actuators {
            text += &match a.transmission {
                Transmission::Joint(j) => format!("motor({j},{});", number(a.gear)),
                Transmission::Tendon(t) => format!("tendon_motor({t},{});", number(a.gear)),
            };
        }
        text
    }

    /// Same nq, nu and topology (the name is for messages).
    pub fn matches(&self, other: &ModelIdentity) -> bool {
        self.nq == other.nq && self.nu == other.nu && self.topology == other.topology
    }
}

impl fmt::Display for ModelIdentity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "'{}' (nq = {}, nu = {}, topology {})",
            self.name, self.nq, self.nu, self.topology
        )
    }
}

/// What a policy's network outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Output {
    /// The controls u, nu numbers, applied as they are.
    #[default]
    Controls,
    /// The desired next state (the interactive policies of Mordatch et al., ICRA 2016), as the
    /// acceleration that reaches it, ā_t = (v̄_{t+1} − v_t)/h, nv numbers: v̄_{t+1} = v_t + h ā_t
    /// and q̄_{t+1} = q_t ⊕ h v̄_{t+1}. A controller realizes it under a model of the robot,
    /// u* = argmin_u ‖M⁻¹(B u − b) − ā_t‖² (exact when fully actuated).
    NextState,
}

impl Output {
    /// The name in files and on the command line: `controls`, `next-state`.
    pub fn as_str(self) -> &'static str {
        match self {
            Output::Controls => "controls",
            Output::NextState => "next-state",
        }
    }

    /// The network's output width for a model with `nu` controls and `nv` velocities.
    pub fn width(self, nu: usize, nv: usize) -> usize {
        match self {
            Output::Controls => nu,
            Output::NextState => nv,
        }
    }

    /// The output named `name` ([`Output::as_str`]).
    pub fn parse(name: &str) -> Option<Self> {
        [Output::Controls, Output::NextState]
            .into_iter()
            .find(|o| o.as_str() == name)
    }
}

/// A feedback policy for a model with nq coordinates, nv velocities and nu controls: u = π(q, v)
/// or, with [`Output::NextState`], the desired next state's acceleration ā = π(q, v). The input
/// is (q, v) as the simulator holds them, nq + nv numbers: MuJoCo's qpos (a ball or free
/// joint's unit quaternion as is) and qvel.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    /// The network: input (q, v), output u (nu) or ā (nv).
    pub net: Mlp,
    /// Generalized coordinates (the input's first nq numbers).
    pub nq: usize,
    /// Velocities (the input's last nv numbers; nv = nq without ball and free joints).
    pub nv: usize,
    /// Controls (the output's width).
    pub nu: usize,
    /// The model the policy is for; `None` for one built by hand ([`Policy::new`]) or read
    /// from a file that predates model identity (format version 1).
    pub model: Option<ModelIdentity>,
    /// What the network outputs.
    pub output: Output,
}

impl Policy {
    /// A fresh policy with the given hidden widths (tanh), seeded, for no particular model
    /// (see [`Policy::for_model`]) with nv = nq (hinges and slides).
    pub fn new(nq: usize, nu: usize, hidden: &[usize], seed: u64) -> Result<Self, PolicyError> {
        Self::with_sizes(nq, nq, nu, hidden, seed)
    }

    /// [`Policy::new`] for nq coordinates and nv velocities (an input of nq + nv numbers).
    pub fn with_sizes(
        nq: usize,
        nv: usize,
        nu: usize,
        hidden: &[usize],
        seed: u64,
    ) -> Result<Self, PolicyError> {
        Self::build(nq, nv, nu, Output::Controls, hidden, seed)
    }

    /// A fresh network of nq + nv inputs, `hidden` widths and the output's width, for no model.
    fn build(
        nq: usize,
        nv: usize,
        nu: usize,
        output: Output,
        hidden: &[usize],
        seed: u64,
    ) -> Result<Self, PolicyError> {
        let mut sizes = vec![nq + nv];
        sizes.extend_from_slice(hidden);
        sizes.push(output.width(nu, nv));
        Ok(Policy {
            net: Mlp::new(&sizes, seed)?,
            nq,
            nv,
            nu,
            model: None,
            output,
        })
    }

    /// A fresh policy for `model` (its nq, nv and nu, and its identity, which the policy file
    /// records and [`store::load_for`] checks).
    pub fn for_model(model: &Model, hidden: &[usize], seed: u64) -> Result<Self, PolicyError> {
        Self::for_model_as(model, Output::Controls, hidden, seed)
    }

    /// [`Policy::for_model`] with the given output (nu wide for controls, nv for a next state).
    pub fn for_model_as(
        model: &Model,
        output: Output,
        hidden: &[usize],
        seed: u64,
    ) -> Result<Self, PolicyError> {
        Ok(Policy {
            model: Some(ModelIdentity::of(model)),
            ..Self::build(model.nq(), model.nv(), model.nu(), output, hidden, seed)?
        })
    }

    /// The network's output width: nu, or nv for a next-state policy.
    pub fn width(&self) -> usize {
        self.output.width(self.nu, self.nv)
    }

    /// Whether the policy is for `model`: same nq, nu and topology. A policy that records no
    /// model is refused (nothing says what its inputs and outputs mean).
    pub fn check_model(&self, model: &Model) -> Result<(), PolicyError> {
        let theirs = ModelIdentity::of(model);
        match &self.model {
            None => Err(PolicyError::invalid(
                "metadata.model",
                format!(
                    "the policy does not record its model (the file predates model identity, \
                     format version 1), so it cannot be checked against model {theirs}; retrain \
                     it with this version of dircol"
                ),
            )),
            Some(ours) if !ours.matches(&theirs) => Err(PolicyError::invalid(
                "metadata.model",
                format!("the policy was trained on model {ours}, the problem's model is {theirs}"),
            )),
            Some(_) => Ok(()),
        }
    }

    /// The network's output π(q, v) into `u` ([`Policy::width`] long: the controls, or a
    /// next-state policy's acceleration); q has nq numbers, v nv, `x` is scratch of nq + nv.
    pub fn control(
        &self,
        q: &[f64],
        v: &[f64],
        x: &mut [f64],
        ws: &mut mlp::Workspace,
        u: &mut [f64],
    ) {
        x[..self.nq].copy_from_slice(q);
        x[self.nq..].copy_from_slice(v);
        self.net.forward(x, ws, u);
    }

    /// The policy's controls along a trajectory q ((T+1) × nq) of `model`, knots 1..T−1, with
    /// v_t = (q_t ⊖ q_{t−1}) / h (a next state realized under `model`): the control reference
    /// of the next trajectory solve. A knot where a next state cannot be realized gets 0.
    pub(crate) fn controls_along(&self, model: &Model, q: &[f64], h: f64) -> Vec<f64> {
        let n = self.nq;
        let t_max = q.len() / n - 1;
        let mut controller = realize::Controller::new(self, model);
        let mut v = vec![0.0; self.nv];
        let mut out = vec![0.0; (t_max - 1) * self.nu];
        for t in 1..t_max {
            let (prev, cur) = (&q[(t - 1) * n..t * n], &q[t * n..(t + 1) * n]);
            differentiate(model, prev, cur, h, &mut v);
            let u = &mut out[(t - 1) * self.nu..t * self.nu];
            if !controller.controls(cur, &v, u) {
                u.fill(0.0);
            }
        }
        out
    }
}
