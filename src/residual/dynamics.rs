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
//! ([`KnotDynamics`], one residual per knot, the rows in that order). These are the definitions. The evaluators compute the same rows in one fused pass per knot
//! (one inverse-dynamics derivative evaluation serves all three, and hard rows carry their
//! multipliers), and a test checks the fused pass against these residuals.

use super::transcription::{collocation_jacobian, knot_state};
use super::{Knots, Residual, Window};
use crate::dynamics::unchecked::inverse_dynamics_derivatives;
use crate::dynamics::Derivatives;
use crate::dynamics::JointState;
use crate::model::Model;

/// tau_t and ∂tau_t/∂(q_{t−1}, q_t, q_{t+1}) (nv × 3nv, row-major) of a collocation window.
pub(crate) fn knot_forces(at: &mut Knots<'_>) -> (Vec<f64>, Vec<f64>) {
    let (n, h) = (at.model().nv(), at.timestep());
    let q: Vec<f64> = (0..3).flat_map(|i| at.q(i).to_vec()).collect();
    let (mut v, mut a) = (vec![0.0; n], vec![0.0; n]);
    knot_state(&q, n, 1, h, &mut v, &mut a);
    let mut d = Derivatives::new(n);
    // The window's fields are this module's parent's: borrow the model and the workspace apart.
    at.kinematics = None;
    inverse_dynamics_derivatives(
        at.model,
        at.ws,
        JointState::new(&q[n..2 * n], &v, &a),
        &mut d,
    );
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
///
/// A validated problem's actuators each drive one dof ([`crate::problem::Problem::validate`]);
/// for other models the list is empty.
pub fn motors(model: &Model) -> Vec<Motor> {
    let dofs = model.motor_dofs().unwrap_or_default();
    model
        .actuators
        .iter()
        .zip(dofs)
        .map(|(a, joint)| Motor {
            joint,
            gear: a.gear,
        })
        .collect()
}

/// The rows of tau_t at one knot, in the evaluators' order: effort (one per actuator, when
/// `effort` is given), the unactuated joints' soft rows (when `dynamics_weight` > 0), then the
/// bound excess (upper, lower per actuator, when `lower`/`upper` are given). Hard rows are not
/// residuals (see the [module docs](super)); their soft forms are.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct KnotDynamics {
    /// The knot t (1..T−1).
    pub knot: usize,
    /// The motors ([`motors`]).
    pub motors: Vec<Motor>,
    /// R_k per actuator; empty: no effort rows.
    pub effort: Vec<f64>,
    /// ū_k per actuator; empty: zero.
    pub reference: Vec<f64>,
    /// The joints without a motor, and the weight w of their soft rows (0: no rows).
    pub unactuated: Vec<usize>,
    /// See `unactuated`.
    pub dynamics_weight: f64,
    /// lo_k and hi_k per actuator (infinite: no bound); empty: no bound rows.
    pub lower: Vec<f64>,
    /// See `lower`.
    pub upper: Vec<f64>,
    /// The weight w of the bound rows.
    pub bound_weight: f64,
}

impl KnotDynamics {
    fn effort_rows(&self) -> usize {
        if self.effort.is_empty() {
            0
        } else {
            self.motors.len()
        }
    }

    fn unactuated_rows(&self) -> usize {
        if self.dynamics_weight > 0.0 {
            self.unactuated.len()
        } else {
            0
        }
    }

    fn bound_rows(&self) -> usize {
        if self.lower.is_empty() {
            0
        } else {
            2 * self.motors.len()
        }
    }
}

impl Residual for KnotDynamics {
    fn name(&self) -> &str {
        "knot dynamics"
    }

    fn window(&self) -> Window {
        Window::collocation(self.knot)
    }

    fn rows(&self) -> usize {
        self.effort_rows() + self.unactuated_rows() + self.bound_rows()
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], mut jacobian: Option<&mut [f64]>) {
        let (tau, dtau) = knot_forces(at);
        let (h, width) = (at.timestep(), 3 * at.model().nv());
        // Row `row` = `coef · (tau_j − offset)` with Jacobian `coef · dtau[j, :]`.
        let mut put = |row: usize, j: usize, coef: f64, offset: f64| {
            value[row] = coef * (tau[j] - offset);
            if let Some(jac) = jacobian.as_deref_mut() {
                let (out, d) = (&mut jac[row * width..(row + 1) * width], &dtau[j * width..]);
                out.iter_mut().zip(d).for_each(|(o, d)| *o = coef * d);
            }
        };
        let mut row = 0;
        for k in 0..self.effort_rows() {
            let m = self.motors[k];
            let reference = self.reference.get(k).copied().unwrap_or(0.0);
            put(
                row,
                m.joint,
                (h * self.effort[k]).sqrt() / m.gear,
                m.gear * reference,
            );
            row += 1;
        }
        for &j in &self.unactuated[..self.unactuated_rows()] {
            put(row, j, self.dynamics_weight.sqrt(), 0.0);
            row += 1;
        }
        let w = self.bound_weight.sqrt();
        for k in 0..self.bound_rows() / 2 {
            let m = self.motors[k];
            let u = tau[m.joint] / m.gear;
            for (sign, limit) in [(1.0, self.upper[k]), (-1.0, self.lower[k])] {
                // sign (u − limit) = (sign / gear) (tau_j − gear limit) where it is positive.
                let active = limit.is_finite() && sign * (u - limit) > 0.0;
                let coef = if active { w * sign / m.gear } else { 0.0 };
                put(
                    row,
                    m.joint,
                    coef,
                    if active { m.gear * limit } else { 0.0 },
                );
                row += 1;
            }
        }
    }
}
