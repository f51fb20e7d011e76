//! Configuration, velocity and site-position targets at chosen knots:
//!
//! ```text
//!     configuration   r_i = √w_i (q_{t,i} − q*_i)                   window {t}
//!     velocity        r_i = √w_i ((q_{t,i} − q_{t−1,i}) / h − v*_i)   window {t−1, t}
//!     site            r   = √w (p_site(q_t) − p*)  (3 rows)          window {t}
//! ```
//!
//! The data types are the problem's ([`crate::problem::Problem::configuration_targets`] and
//! friends); [`Configuration`] and [`Velocity`] view a [`StateTarget`] as one or the other
//! residual, and a [`SiteTarget`] is a residual itself.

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

/// A [`StateTarget`] on the configuration q_t.
#[derive(Clone, Copy, Debug)]
pub struct Configuration<'a>(pub &'a StateTarget);

/// A [`StateTarget`] on the velocity v_t = (q_t − q_{t−1}) / h.
#[derive(Clone, Copy, Debug)]
pub struct Velocity<'a>(pub &'a StateTarget);

impl Residual for Configuration<'_> {
    fn name(&self) -> &str {
        "configuration target"
    }

    fn window(&self) -> Window {
        Window::knot(self.0.knot)
    }

    fn rows(&self) -> usize {
        self.0.target.len()
    }

    fn check(&self, model: &Model) -> Result<(), String> {
        lengths(self.0, model)
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let n = self.0.target.len();
        let q = at.q(0);
        for i in 0..n {
            value[i] = self.0.weights[i].sqrt() * (q[i] - self.0.target[i]);
        }
        if let Some(j) = jacobian {
            j.fill(0.0);
            for i in 0..n {
                j[i * n + i] = self.0.weights[i].sqrt();
            }
        }
    }
}

impl Residual for Velocity<'_> {
    fn name(&self) -> &str {
        "velocity target"
    }

    fn window(&self) -> Window {
        Window::velocity(self.0.knot)
    }

    fn rows(&self) -> usize {
        self.0.target.len()
    }

    fn check(&self, model: &Model) -> Result<(), String> {
        if self.0.knot == 0 {
            return Err("knot 0 has no velocity".into());
        }
        lengths(self.0, model)
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let (n, h) = (self.0.target.len(), at.timestep());
        let (before, now) = (at.q(0), at.q(1));
        for i in 0..n {
            let v = (now[i] - before[i]) / h;
            value[i] = self.0.weights[i].sqrt() * (v - self.0.target[i]);
        }
        if let Some(j) = jacobian {
            j.fill(0.0);
            for i in 0..n {
                let c = self.0.weights[i].sqrt() / h;
                j[i * 2 * n + i] = -c;
                j[i * 2 * n + n + i] = c;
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

fn lengths(target: &StateTarget, model: &Model) -> Result<(), String> {
    let nq = model.nq();
    if target.target.len() != nq || target.weights.len() != nq {
        return Err(format!(
            "target and weights need {nq} numbers each, got {} and {}",
            target.target.len(),
            target.weights.len()
        ));
    }
    Ok(())
}
