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

pub mod file;
pub mod gain;
pub mod mlp;
pub mod rollout;
pub mod store;
pub mod train;

pub use gain::{feedback_gains, FeedbackGains};
pub use mlp::Mlp;
pub use rollout::{rollout, Rollout, SuccessCriterion};
pub use train::{train, Method, TrainOptions, TrainReport};

/// Why a policy operation failed; each variant names the field, tensor or file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolicyError {
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error("not a safetensors file: {0}")]
    Format(String),
    #[error("{path}: {message}")]
    File { path: String, message: String },
    #[error("cannot access {path}: {message}")]
    Io { path: String, message: String },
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
}

/// A feedback policy u = π(q, v) for a model with nq coordinates and nu controls.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    pub net: Mlp,
    pub nq: usize,
    pub nu: usize,
}

impl Policy {
    /// A fresh policy with the given hidden widths (tanh), seeded.
    pub fn new(nq: usize, nu: usize, hidden: &[usize], seed: u64) -> Result<Self, PolicyError> {
        let mut sizes = vec![2 * nq];
        sizes.extend_from_slice(hidden);
        sizes.push(nu);
        Ok(Policy {
            net: Mlp::new(&sizes, seed)?,
            nq,
            nu,
        })
    }

    /// u = π(q, v) into `u` (nu long); `x` is scratch of 2·nq.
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

    /// The policy's controls along a trajectory q ((T+1) × nq), knots 1..T−1, with
    /// v_t = (q_t − q_{t−1}) / h: the control reference of the next trajectory solve.
    pub fn controls_along(&self, q: &[f64], h: f64) -> Vec<f64> {
        let n = self.nq;
        let t_max = q.len() / n - 1;
        let mut ws = self.net.workspace();
        let (mut x, mut v) = (vec![0.0; 2 * n], vec![0.0; n]);
        let mut out = vec![0.0; (t_max - 1) * self.nu];
        for t in 1..t_max {
            for i in 0..n {
                v[i] = (q[t * n + i] - q[(t - 1) * n + i]) / h;
            }
            self.control(
                &q[t * n..(t + 1) * n],
                &v,
                &mut x,
                &mut ws,
                &mut out[(t - 1) * self.nu..t * self.nu],
            );
        }
        out
    }
}
