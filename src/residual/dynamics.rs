//! The terms of the inverse-dynamics rows tau_t at a knot t (window t−1, t, t+1), with
//!
//! ```text
//!     v_t = (q_t − q_{t−1}) / h,   a_t = (q_{t+1} − 2 q_t + q_{t−1}) / h²,
//!     tau_t = M(q_t) a_t + bias(q_t, v_t) − passive(q_t, v_t),   u_k = tau_{j(k)} / gear_k:
//!
//!     effort        r_k = √(h R_k) (u_k − ū_k)            one row per actuator
//!     unactuated    r_j = √w tau_j                        one row per joint without a motor
//!     bound excess  r   = √w max(0, u_k − hi_k), √w max(0, lo_k − u_k)   two rows per actuator
//! ```
//!
//! These are the definitions. The evaluators compute the same rows in one fused pass per knot
//! (one inverse-dynamics derivative evaluation serves all three, and hard rows carry their
//! multipliers), and a test checks the fused pass against these residuals.

use super::{Knots, Residual, Window};
use crate::dynamics::{inverse_dynamics_derivatives, Derivatives};
use crate::eval::cpu::{collocation_jacobian, knot_state};
use crate::model::Model;

/// tau_t and ∂tau_t/∂(q_{t−1}, q_t, q_{t+1}) (nv × 3nv, row-major) of a collocation window.
fn knot_forces(at: &mut Knots<'_>) -> (Vec<f64>, Vec<f64>) {
    let (n, h) = (at.model().nv(), at.timestep());
    let q: Vec<f64> = (0..3).flat_map(|i| at.q(i).to_vec()).collect();
    let (mut v, mut a) = (vec![0.0; n], vec![0.0; n]);
    knot_state(&q, n, 1, h, &mut v, &mut a);
    let mut d = Derivatives::new(n);
    // The window's fields are this module's parent's: borrow the model and the workspace apart.
    at.kinematics = None;
    inverse_dynamics_derivatives(at.model, at.ws, &q[n..2 * n], &v, &a, &mut d);
    let mut dtau = vec![0.0; n * 3 * n];
    collocation_jacobian(&d, h, 3 * n, &mut dtau);
    (d.tau, dtau)
}

/// One actuator of the problem: the joint it drives and its gear.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motor {
    /// The driven joint's dof.
    pub joint: usize,
    /// The gear (generalized force per unit control).
    pub gear: f64,
}

/// The motors of `model`, in actuator order.
pub fn motors(model: &Model) -> Vec<Motor> {
    model
        .actuators
        .iter()
        .map(|a| Motor {
            joint: a.joint,
            gear: a.gear,
        })
        .collect()
}

/// Effort `h Σ_k R_k (u_k − ū_k)²` at one knot.
#[derive(Clone, Debug, PartialEq)]
pub struct Effort {
    /// The knot t (1..T−1).
    pub knot: usize,
    /// R_k per actuator.
    pub weights: Vec<f64>,
    /// ū_k per actuator (zeros for plain effort).
    pub reference: Vec<f64>,
    /// The motors.
    pub motors: Vec<Motor>,
}

/// The unactuated rows of tau_t as a penalty `w Σ_j tau_j²` (soft dynamics).
#[derive(Clone, Debug, PartialEq)]
pub struct Unactuated {
    /// The knot t (1..T−1).
    pub knot: usize,
    /// The joints without a motor.
    pub joints: Vec<usize>,
    /// The weight w.
    pub weight: f64,
}

/// Control-bound excess as a penalty `w Σ_k (max(0, u_k − hi_k)² + max(0, lo_k − u_k)²)`.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundExcess {
    /// The knot t (1..T−1).
    pub knot: usize,
    /// lo_k and hi_k per actuator (infinite: no bound).
    pub lower: Vec<f64>,
    /// See `lower`.
    pub upper: Vec<f64>,
    /// The weight w.
    pub weight: f64,
    /// The motors.
    pub motors: Vec<Motor>,
}

/// Row `coef · dtau[j, :]` of a tau-based residual.
fn tau_row(dtau: &[f64], width: usize, j: usize, coef: f64, out: &mut [f64]) {
    for (o, d) in out.iter_mut().zip(&dtau[j * width..(j + 1) * width]) {
        *o = coef * d;
    }
}

impl Residual for Effort {
    fn name(&self) -> &str {
        "effort"
    }

    fn window(&self) -> Window {
        Window::collocation(self.knot)
    }

    fn rows(&self) -> usize {
        self.motors.len()
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let (tau, dtau) = knot_forces(at);
        let (h, width) = (at.timestep(), 3 * at.model().nv());
        let mut jacobian = jacobian;
        for (k, m) in self.motors.iter().enumerate() {
            let coef = (h * self.weights[k]).sqrt() / m.gear;
            value[k] = coef * (tau[m.joint] - m.gear * self.reference[k]);
            if let Some(j) = jacobian.as_deref_mut() {
                tau_row(
                    &dtau,
                    width,
                    m.joint,
                    coef,
                    &mut j[k * width..(k + 1) * width],
                );
            }
        }
    }
}

impl Residual for Unactuated {
    fn name(&self) -> &str {
        "unactuated dynamics"
    }

    fn window(&self) -> Window {
        Window::collocation(self.knot)
    }

    fn rows(&self) -> usize {
        self.joints.len()
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let (tau, dtau) = knot_forces(at);
        let (w, width) = (self.weight.sqrt(), 3 * at.model().nv());
        let mut jacobian = jacobian;
        for (row, &j) in self.joints.iter().enumerate() {
            value[row] = w * tau[j];
            if let Some(jac) = jacobian.as_deref_mut() {
                tau_row(&dtau, width, j, w, &mut jac[row * width..(row + 1) * width]);
            }
        }
    }
}

impl Residual for BoundExcess {
    fn name(&self) -> &str {
        "control-bound excess"
    }

    fn window(&self) -> Window {
        Window::collocation(self.knot)
    }

    fn rows(&self) -> usize {
        2 * self.motors.len()
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let (tau, dtau) = knot_forces(at);
        let (w, width) = (self.weight.sqrt(), 3 * at.model().nv());
        let mut jacobian = jacobian;
        for (k, m) in self.motors.iter().enumerate() {
            let u = tau[m.joint] / m.gear;
            for (side, sign, limit) in [(0, 1.0, self.upper[k]), (1, -1.0, self.lower[k])] {
                let row = 2 * k + side;
                let excess = sign * (u - limit);
                let active = limit.is_finite() && excess > 0.0;
                value[row] = if active { w * excess } else { 0.0 };
                if let Some(j) = jacobian.as_deref_mut() {
                    let coef = if active { w * sign / m.gear } else { 0.0 };
                    tau_row(
                        &dtau,
                        width,
                        m.joint,
                        coef,
                        &mut j[row * width..(row + 1) * width],
                    );
                }
            }
        }
    }
}
