//! Residuals: the unit of modelling.
//!
//! A residual is a vector function of a few consecutive knot configurations,
//!
//! ```text
//!     r(q_f, …, q_{f+k−1}) ∈ R^m,     1 ≤ k ≤ 3,
//! ```
//!
//! that adds `|r|²` to the cost (weights are folded into r: a weight w on a row e gives the row
//! √w e). It declares its [`Window`] (first knot f and knot count k), its row count m, its value
//! and its Jacobian with respect to the window's configurations (m × k·nq, row-major, the knots
//! in order). The evaluators sum residuals into the Gauss-Newton bands: a window of at most three
//! consecutive knots keeps `JᵀJ` block-tridiagonal after knots are paired, which is what the
//! solver factors (Crocoddyl's `ResidualModel`, adapted from shooting nodes to collocation
//! windows).
//!
//! The built-in cost terms are residuals: [`targets`] (configuration, velocity and site
//! targets, which the evaluators sum through this trait) and [`dynamics`] (effort, the
//! unactuated dynamics rows and control-bound excess, the definitions that the evaluators'
//! fused per-knot path is tested against: those terms share one inverse-dynamics pass per knot,
//! which the fused path computes once). A residual from another crate plugs in the same way:
//! [`Problem::with_residual`](crate::problem::Problem::with_residual).
//!
//! A residual here is a soft cost term. Hard constraints are the dynamics rows and control
//! bounds of the problem (met by SQP or the augmented Lagrangian); residuals over extra
//! variables (per-phase or per-instance) are not part of this trait yet.
//!
//! # Example
//!
//! The cart-pole swing-up with the cart kept within 30 cm of the centre by a residual of its
//! own, one-sided, at every free knot:
//!
//! ```
//! use dircol::problem::Problem;
//! use dircol::residual::{Knots, Residual, Window};
//! use std::f64::consts::PI;
//!
//! /// r = 100 max(0, |x_t| − 0.3): the cart's excursion past 30 cm at knot t.
//! #[derive(Debug)]
//! struct CartLimit { t: usize }
//!
//! impl Residual for CartLimit {
//!     fn name(&self) -> &str { "cart limit" }
//!     fn window(&self) -> Window { Window::knot(self.t) }
//!     fn rows(&self) -> usize { 1 }
//!     fn evaluate(&self, at: &mut Knots<'_>, r: &mut [f64], jacobian: Option<&mut [f64]>) {
//!         let x = at.q(0)[0];
//!         r[0] = 100.0 * (x.abs() - 0.3).max(0.0);
//!         if let Some(j) = jacobian {
//!             j.fill(0.0); // ∂r/∂(x, θ) at the window's one knot
//!             j[0] = if x.abs() > 0.3 { 100.0 * x.signum() } else { 0.0 };
//!         }
//!     }
//! }
//!
//! let model = dircol::model::load("models/cartpole.xml")?;
//! let t = 100;
//! let mut problem = Problem::new(model.into(), t)
//!     .with_timestep(0.02)
//!     .with_pin(0, vec![0.0, 0.0]) // hanging, at rest
//!     .with_pin(1, vec![0.0, 0.0])
//!     .with_pin(t - 1, vec![0.0, PI]) // upright, at rest
//!     .with_pin(t, vec![0.0, PI]);
//! for knot in 2..t - 1 {
//!     problem = problem.with_residual(CartLimit { t: knot });
//! }
//! let solution = dircol::solver::solve(&problem);
//! assert!(solution.converged());
//! let widest = solution.q.chunks(2).map(|q| q[0].abs()).fold(0.0, f64::max);
//! println!("cost {:.3}, the cart within {widest:.3} m", solution.cost);
//! # assert!(widest < 0.31, "{widest}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod dynamics;
pub mod targets;
pub(crate) mod transcription;

use crate::dynamics::unchecked::{forward_kinematics, site_jacobian, site_position};
use crate::dynamics::Workspace;
use crate::model::Model;
use std::fmt;

/// The most consecutive knots a residual may touch (wider windows would break the
/// block-tridiagonal structure of the paired-knot Hessian).
pub const MAX_WINDOW: usize = 3;

/// The consecutive knots `first..first + knots` a residual reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    /// The first knot.
    pub first: usize,
    /// How many consecutive knots, 1 to [`MAX_WINDOW`].
    pub knots: usize,
}

impl Window {
    /// One knot.
    pub fn knot(t: usize) -> Self {
        Window { first: t, knots: 1 }
    }

    /// Knots t−1 and t (a backward-difference velocity at t). `t` must be at least 1.
    pub fn velocity(t: usize) -> Self {
        Window {
            first: t.saturating_sub(1),
            knots: 2,
        }
    }

    /// Knots t−1, t, t+1 (the collocation window of knot t's velocity and acceleration). `t`
    /// must be at least 1.
    pub fn collocation(t: usize) -> Self {
        Window {
            first: t.saturating_sub(1),
            knots: 3,
        }
    }

    /// The last knot of the window.
    pub fn last(&self) -> usize {
        self.first + self.knots.max(1) - 1
    }
}

/// Why a residual cannot be used in a problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResidualError {
    /// The window is empty, too wide or outside the horizon.
    #[error("residual '{name}': window of {knots} knots from knot {first}: {message}")]
    Window {
        /// The residual's name.
        name: String,
        /// Its window's first knot.
        first: usize,
        /// Its window's knot count.
        knots: usize,
        /// What is wrong.
        message: String,
    },
    /// The residual has no rows.
    #[error("residual '{name}' has no rows")]
    NoRows {
        /// The residual's name.
        name: String,
    },
    /// The residual's own check refused the model ([`Residual::check`]).
    #[error("residual '{name}': {message}")]
    Refused {
        /// The residual's name.
        name: String,
        /// Its message.
        message: String,
    },
    /// [`Knots::new`] got configurations of the wrong length.
    #[error("knots: {actual} numbers for {knots} knots of a model with nq = {nq}")]
    Size {
        /// Numbers given.
        actual: usize,
        /// Knots expected.
        knots: usize,
        /// The model's nq.
        nq: usize,
    },
}

/// A cost term `|r|²` over a window of consecutive knots. See the [module docs](self).
///
/// Implementations must be deterministic and must not panic on finite input; a NaN in the
/// value marks the instance non-finite, as any other NaN does.
pub trait Residual: Send + Sync + fmt::Debug {
    /// A short name for messages and reports.
    fn name(&self) -> &str;

    /// The knots it reads.
    fn window(&self) -> Window;

    /// Its row count m (at least 1).
    fn rows(&self) -> usize;

    /// Checks the residual against the model (a site or joint index, a length); called by
    /// [`Problem::validate`](crate::problem::Problem::validate). The message is reported with
    /// the residual's name.
    fn check(&self, _model: &Model) -> Result<(), String> {
        Ok(())
    }

    /// Writes r (m values) into `value` and, when `jacobian` is given, ∂r/∂(q_first, …,
    /// q_last) into it: m × (knots · nq), row-major, every entry (the slice is not cleared
    /// first).
    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>);

    /// The second-order term `Σ_i w_i ∇²r_i` with respect to the window's configurations,
    /// (knots · nq)² row-major, **added** into `hessian`; returns whether it did. The default
    /// adds nothing (Gauss-Newton for this term), which is exact for residuals linear in q.
    /// Newton steps ([`Settings::second_order`](crate::settings::Settings::second_order)) use it
    /// with `w = r`.
    fn curvature(&self, _at: &mut Knots<'_>, _weights: &[f64], _hessian: &mut [f64]) -> bool {
        false
    }
}

/// The configurations of one residual's window, with the model, the time step and a
/// kinematics workspace: what [`Residual::evaluate`] reads.
pub struct Knots<'a> {
    model: &'a Model,
    timestep: f64,
    first: usize,
    q: &'a [f64],
    ws: &'a mut Workspace,
    /// Which window knot `ws` holds the forward kinematics of.
    kinematics: Option<usize>,
}

impl<'a> Knots<'a> {
    /// The window from knot `first` whose configurations are `q` (knots × nq, row-major), with
    /// `ws` made for `model`. Errors when `q` is not a whole number of 1 to [`MAX_WINDOW`]
    /// knots, or `ws` was made for another model.
    pub fn new(
        model: &'a Model,
        timestep: f64,
        first: usize,
        q: &'a [f64],
        ws: &'a mut Workspace,
    ) -> Result<Self, ResidualError> {
        let nq = model.nq();
        let knots = q.len().checked_div(nq).unwrap_or(0);
        if nq == 0 || q.len() % nq != 0 || knots == 0 || knots > MAX_WINDOW || !ws.fits(model) {
            return Err(ResidualError::Size {
                actual: q.len(),
                knots,
                nq,
            });
        }
        Ok(Self::unchecked(model, timestep, first, q, ws))
    }

    /// [`Knots::new`] for the evaluators, which slice `q` from the trajectory themselves.
    pub(crate) fn unchecked(
        model: &'a Model,
        timestep: f64,
        first: usize,
        q: &'a [f64],
        ws: &'a mut Workspace,
    ) -> Self {
        Knots {
            model,
            timestep,
            first,
            q,
            ws,
            kinematics: None,
        }
    }

    /// The model.
    pub fn model(&self) -> &Model {
        self.model
    }

    /// The time step h.
    pub fn timestep(&self) -> f64 {
        self.timestep
    }

    /// The trajectory index of the window's first knot.
    pub fn first(&self) -> usize {
        self.first
    }

    /// The window's knot count.
    pub fn len(&self) -> usize {
        self.q.len() / self.model.nq()
    }

    /// Whether the window is empty (never, for a window the evaluators built).
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }

    /// The configuration of the window's knot `i` (0-based within the window).
    pub fn q(&self, i: usize) -> &[f64] {
        let nq = self.model.nq();
        &self.q[i * nq..(i + 1) * nq]
    }

    /// World position of site `site` at window knot `i`; NaN when there is no such site.
    pub fn site_position(&mut self, i: usize, site: usize) -> [f64; 3] {
        if site >= self.model.sites.len() {
            return [f64::NAN; 3];
        }
        self.kinematics_at(i);
        let p = site_position(self.model, self.ws, site);
        [p.x, p.y, p.z]
    }

    /// The site's translational Jacobian at window knot `i` into `out` (3 × nv, row-major:
    /// `dp/dt = J v`); NaN when there is no such site or `out` is not 3·nv long.
    pub fn site_jacobian(&mut self, i: usize, site: usize, out: &mut [f64]) {
        if site >= self.model.sites.len() || out.len() != 3 * self.model.nv() {
            out.fill(f64::NAN);
            return;
        }
        self.kinematics_at(i);
        site_jacobian(self.model, self.ws, site, out);
    }

    /// The dynamics workspace, for residuals that run [`crate::dynamics`] themselves. Its
    /// kinematics may be those of any window knot: call
    /// [`crate::dynamics::forward_kinematics`] first.
    pub fn workspace(&mut self) -> &mut Workspace {
        self.kinematics = None;
        self.ws
    }

    fn kinematics_at(&mut self, i: usize) {
        if self.kinematics != Some(i) {
            let nq = self.model.nq();
            forward_kinematics(self.model, self.ws, &self.q[i * nq..(i + 1) * nq]);
            self.kinematics = Some(i);
        }
    }
}

/// Checks a residual's window and rows against a horizon T and a model: the window must hold
/// 1 to [`MAX_WINDOW`] knots inside 0..=T, and the residual at least one row.
pub fn check(residual: &dyn Residual, horizon: usize, model: &Model) -> Result<(), ResidualError> {
    let w = residual.window();
    let name = residual.name().to_string();
    let bad = |message: String| ResidualError::Window {
        name: name.clone(),
        first: w.first,
        knots: w.knots,
        message,
    };
    if w.knots == 0 || w.knots > MAX_WINDOW {
        return Err(bad(format!(
            "a residual touches 1 to {MAX_WINDOW} consecutive knots"
        )));
    }
    if w.last() > horizon {
        return Err(bad(format!("ends past the last knot {horizon}")));
    }
    if residual.rows() == 0 {
        return Err(ResidualError::NoRows { name });
    }
    residual
        .check(model)
        .map_err(|message| ResidualError::Refused { name, message })
}
