//! Configuration, velocity and site-position targets at chosen knots:
//!
//! ```text
//!     configuration   r_i = √w_i (q_{t,i} − q*_i)                   window {t}
//!     velocity        r_i = √w_i ((q_{t,i} − q_{t−1,i}) / h − v*_i)   window {t−1, t}
//!     site            r   = √w (p_site(q_t) − p*)  (3 rows)          window {t}
//! ```
//!
//! The data types are the problem's ([`crate::problem::Problem::configuration_targets`] and
//! friends); [`State`] views a [`StateTarget`] as one or the other residual ([`configuration`],
//! [`velocity`]), and a [`SiteTarget`] is a residual itself.

use super::{Knots, Residual, Window};
use crate::model::Model;

/// Cost `Σ_i w_i (x_i − target_i)²` on q_t (configuration) or v_t (velocity, t ≥ 1).
#[derive(Clone, Debug, PartialEq)]
pub struct StateTarget {
    /// The knot t.
    pub knot: usize,
    /// The target x* (nq numbers).
    pub target: Vec<f64>,
    /// The weights w_i (nq numbers).
    pub weights: Vec<f64>,
}

/// Cost `w |p_site(q_t) − pos|²`.
#[derive(Clone, Debug, PartialEq)]
pub struct SiteTarget {
    /// The knot t.
    pub knot: usize,
    /// The site's index in [`Model::sites`].
    pub site: usize,
    /// The target position p* (world frame, m).
    pub pos: [f64; 3],
    /// The weight w.
    pub weight: f64,
}

/// A [`StateTarget`] as a residual on the configuration q_t or the velocity
/// v_t = (q_t − q_{t−1}) / h.
#[derive(Clone, Copy, Debug)]
pub struct State<'a> {
    /// The target.
    pub target: &'a StateTarget,
    /// On v_t rather than q_t.
    pub velocity: bool,
}

/// The configuration target `target`.
pub fn configuration(target: &StateTarget) -> State<'_> {
    State {
        target,
        velocity: false,
    }
}

/// The velocity target `target`.
pub fn velocity(target: &StateTarget) -> State<'_> {
    State {
        target,
        velocity: true,
    }
}

impl Residual for State<'_> {
    fn name(&self) -> &str {
        if self.velocity {
            "velocity target"
        } else {
            "configuration target"
        }
    }

    fn window(&self) -> Window {
        if self.velocity {
            Window::velocity(self.target.knot)
        } else {
            Window::knot(self.target.knot)
        }
    }

    fn rows(&self) -> usize {
        self.target.target.len()
    }

    fn check(&self, model: &Model) -> Result<(), String> {
        if self.velocity && self.target.knot == 0 {
            return Err("knot 0 has no velocity".into());
        }
        let nq = model.nq();
        let t = self.target;
        if t.target.len() != nq || t.weights.len() != nq {
            return Err(format!(
                "target and weights need {nq} numbers each, got {} and {}",
                t.target.len(),
                t.weights.len()
            ));
        }
        Ok(())
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let t = self.target;
        let n = t.target.len();
        // x = q_t, or v_t with ∂v/∂q_{t−1} = −1/h and ∂v/∂q_t = 1/h; the last knot's columns
        // are the window's last n.
        let h = at.timestep();
        let scale = if self.velocity { 1.0 / h } else { 1.0 };
        let last = at.len() - 1;
        for (i, v) in value.iter_mut().enumerate().take(n) {
            let x = if self.velocity {
                (at.q(1)[i] - at.q(0)[i]) / h
            } else {
                at.q(0)[i]
            };
            *v = t.weights[i].sqrt() * (x - t.target[i]);
        }
        if let Some(j) = jacobian {
            j.fill(0.0);
            let width = (last + 1) * n;
            for i in 0..n {
                let c = t.weights[i].sqrt() * scale;
                j[i * width + last * n + i] = c;
                if self.velocity {
                    j[i * width + i] = -c;
                }
            }
        }
    }
}

impl Residual for SiteTarget {
    fn name(&self) -> &str {
        "site target"
    }

    fn window(&self) -> Window {
        Window::knot(self.knot)
    }

    fn rows(&self) -> usize {
        3
    }

    fn check(&self, model: &Model) -> Result<(), String> {
        if self.site >= model.sites.len() {
            return Err(format!(
                "no site {} (the model has {})",
                self.site,
                model.sites.len()
            ));
        }
        Ok(())
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let w = self.weight.sqrt();
        let p = at.site_position(0, self.site);
        for r in 0..3 {
            value[r] = w * (p[r] - self.pos[r]);
        }
        if let Some(j) = jacobian {
            at.site_jacobian(0, self.site, j);
            j.iter_mut().for_each(|x| *x *= w);
        }
    }
}
