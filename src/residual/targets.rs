//! Configuration, velocity and site-position targets at chosen knots:
//!
//! ```text
//!     configuration   r_i = √w_i (q_{t,i} − q*_i)                   window {t}
//!     velocity        r_i = √w_i ((q_{t,i} − q_{t−1,i}) / h − v*_i)   window {t−1, t}
//!     site            r   = √w (p_site(q_t) − p*)  (3 rows)          window {t}
//! ```
//!
//! The data types are the problem's ([`crate::problem::Problem::configuration_targets`] and
//! friends); [`State`] views a [`StateTarget`] as one or the other residual ([`configuration()`],
//! [`velocity()`]), and a [`SiteTarget`] is a residual itself.

use super::{Knots, Residual, Window};
use crate::dynamics::configuration;
use crate::dynamics::site_hessian::site_hessian;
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
        self.target.weights.len()
    }

    fn check(&self, model: &Model) -> Result<(), String> {
        if self.velocity && self.target.knot == 0 {
            return Err("knot 0 has no velocity".into());
        }
        // A configuration target x* is a configuration (nq numbers); its error q_t ⊖ x* and a
        // velocity and its target are tangent vectors (nv numbers), and so are the weights.
        let (nq, nv) = (model.nq(), model.nv());
        let want = if self.velocity { nv } else { nq };
        let t = self.target;
        if t.target.len() != want || t.weights.len() != nv {
            return Err(format!(
                "target and weights need {want} and {nv} numbers, got {} and {}",
                t.target.len(),
                t.weights.len()
            ));
        }
        Ok(())
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        if !at.model().is_scalar() {
            return self.evaluate_on_manifold(at, value, jacobian);
        }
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

    /// Hinges and slides: none (the error is linear in q). Rotation groups: the error's
    /// rotation rows are `q_t ⊖ x*` (or a difference of two knots), not linear in the tangent
    /// increments; their `Σ w_i ∇²r_i` comes from central differences of the weighted Jacobian (`State::curvature_on_manifold`).
    fn curvature(&self, at: &mut Knots<'_>, weights: &[f64], hessian: &mut [f64]) -> bool {
        if at.model().is_scalar() {
            return false;
        }
        self.curvature_on_manifold(at, weights, hessian);
        true
    }
}

impl State<'_> {
    /// `Σ_i w_i ∇²r_i` over the rotation groups' rows, by central differences (ε = 1e-6) of
    /// the weighted Jacobian `Jᵀw` along each rotation increment of the window's moving knots
    /// (the last knot, and the first for a velocity target), symmetrized: the Jacobian at
    /// `q ⊕ εd` is taken in the tangent space there, which differs from `∂/∂ε` of the
    /// Jacobian of `r(q ⊕ δ)` by half a Lie bracket, antisymmetric in the two directions; the
    /// symmetric part is the Hessian of `r(q ⊕ δ)` at δ = 0.
    fn curvature_on_manifold(&self, at: &mut Knots<'_>, weights: &[f64], hessian: &mut [f64]) {
        const EPS: f64 = 1e-6;
        let t = self.target;
        let model = at.model();
        let nv = model.nv();
        let scale = if self.velocity {
            1.0 / at.timestep()
        } else {
            1.0
        };
        let last = at.len() - 1;
        let width = (last + 1) * nv;
        let (from, to) = if self.velocity {
            (at.q(0).to_vec(), at.q(1).to_vec())
        } else {
            (t.target.clone(), at.q(0).to_vec())
        };
        let groups = configuration::rotation_groups(model);
        // u_i = w_i ∂r_i/∂e_i, e = the tangent error before weighting and goal.
        let u: Vec<f64> = (0..nv)
            .map(|i| weights[i] * t.weights[i].sqrt() * scale)
            .collect();
        let mut blocks = Vec::new();
        // Jᵀw over the window's columns at (from, to).
        let mut weighted = |from: &[f64], to: &[f64], out: &mut [f64]| {
            configuration::difference_jacobians(model, from, to, &mut blocks);
            out.fill(0.0);
            for (k, &g) in groups.iter().enumerate() {
                let ug = glam::DVec3::new(u[g], u[g + 1], u[g + 2]);
                let [a, b] = blocks[k];
                let (ga, gb) = (a.transpose() * ug, b.transpose() * ug);
                for c in 0..3 {
                    out[last * nv + g + c] += gb[c];
                    if self.velocity {
                        out[g + c] += ga[c];
                    }
                }
            }
        };
        let moving: &[(usize, bool)] = if self.velocity {
            &[(0, true), (1, false)]
        } else {
            &[(0, false)]
        };
        let mut local = vec![0.0; width * width];
        let (mut plus, mut minus) = (vec![0.0; width], vec![0.0; width]);
        let mut step = vec![0.0; nv];
        for &(knot, is_from) in moving {
            for &g in &groups {
                for c in 0..3 {
                    for (sign, out) in [(1.0, &mut plus), (-1.0, &mut minus)] {
                        step.fill(0.0);
                        step[g + c] = sign * EPS;
                        let (mut f, mut q) = (from.clone(), to.clone());
                        let moved = if is_from { &mut f } else { &mut q };
                        configuration::integrate(model, moved, &step, 1.0);
                        weighted(&f, &q, out);
                    }
                    let col = knot * nv + g + c;
                    for row in 0..width {
                        local[row * width + col] = (plus[row] - minus[row]) / (2.0 * EPS);
                    }
                }
            }
        }
        for a in 0..width {
            for b in 0..width {
                hessian[a * width + b] += 0.5 * (local[a * width + b] + local[b * width + a]);
            }
        }
    }

    /// [`Residual::evaluate`] for models with ball or free joints: the error is
    /// `q_t ⊖ x*` or `(q_t ⊖ q_{t−1})/h − v*`, its Jacobian the blocks of
    /// [`configuration::difference_jacobians`] (±1 on hinges and slides).
    fn evaluate_on_manifold(
        &self,
        at: &mut Knots<'_>,
        value: &mut [f64],
        jacobian: Option<&mut [f64]>,
    ) {
        let t = self.target;
        let model = at.model();
        let nv = model.nv();
        let h = at.timestep();
        let (from, to, scale) = if self.velocity {
            (at.q(0).to_vec(), at.q(1).to_vec(), 1.0 / h)
        } else {
            (t.target.clone(), at.q(0).to_vec(), 1.0)
        };
        let mut x = vec![0.0; nv];
        configuration::differentiate(model, &from, &to, 1.0 / scale, &mut x);
        for i in 0..nv {
            let goal = if self.velocity { t.target[i] } else { 0.0 };
            value[i] = t.weights[i].sqrt() * (x[i] - goal);
        }
        let Some(j) = jacobian else {
            return;
        };
        j.fill(0.0);
        let last = at.len() - 1;
        let width = (last + 1) * nv;
        let mut blocks = Vec::new();
        configuration::difference_jacobians(model, &from, &to, &mut blocks);
        let groups = configuration::rotation_groups(model);
        for i in 0..nv {
            let c = t.weights[i].sqrt() * scale;
            match groups.iter().position(|&g| (g..g + 3).contains(&i)) {
                None => {
                    j[i * width + last * nv + i] = c;
                    if self.velocity {
                        j[i * width + i] = -c;
                    }
                }
                Some(k) => {
                    let g = groups[k];
                    for col in 0..3 {
                        // Row i − g of the block, column col.
                        j[i * width + last * nv + g + col] = c * blocks[k][1].col(col)[i - g];
                        if self.velocity {
                            j[i * width + g + col] = c * blocks[k][0].col(col)[i - g];
                        }
                    }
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

    /// `Σ_c r_c ∇²r_c = √w Σ_c r_c ∇²p_c` with `∇²p_c` the symmetric part of the site
    /// Jacobian's derivative along the tangent increments ([`site_hessian`]: exact for hinges
    /// and slides; within a rotation group the symmetric part is the Hessian of `p(q ⊕ δ)` at
    /// δ = 0). Without it a weighted site target that is not reached at the optimum (the
    /// residual stays finite) left Newton's endgame linear.
    fn curvature(&self, at: &mut Knots<'_>, weights: &[f64], hessian: &mut [f64]) -> bool {
        let nv = at.model().nv();
        at.kinematics_at(0);
        let mut d2 = vec![0.0; 3 * nv * nv];
        site_hessian(at.model, at.ws, self.site, &mut d2);
        let w = self.weight.sqrt();
        for a in 0..nv {
            for b in 0..nv {
                let sum: f64 = (0..3)
                    .map(|c| weights[c] * (d2[(c * nv + a) * nv + b] + d2[(c * nv + b) * nv + a]))
                    .sum();
                hessian[a * nv + b] += 0.5 * w * sum;
            }
        }
        true
    }
}
