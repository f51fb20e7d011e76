//! Trajectory-optimization problems over knot configurations q_0..q_T.
//!
//! For t = 1..T-1 (h the time step):
//!
//! ```text
//!     v_t   = (q_t − q_{t−1}) / h
//!     a_t   = (q_{t+1} − 2 q_t + q_{t−1}) / h²
//!     tau_t = M(q_t) a_t + bias(q_t, v_t) − passive(q_t, v_t)
//! ```
//!
//! which inverts one semi-implicit Euler step exactly. The actuated rows of tau_t give the controls
//! (`u_k = tau_{j(k)} / gear_k`, one motor per actuated joint); the unactuated rows are the dynamics
//! residual, a hard equality constraint by default. Cost terms are sums of squared weighted
//! residuals (no factor ½): effort `h Σ_k R_k u_k²`, configuration, velocity and site-position
//! targets at chosen knots, and soft control bounds; pinned knots fix q_t outright.

pub mod file;
pub mod transcription;

use crate::dynamics::configuration;
use crate::model::Model;
use crate::residual::{self, Residual};
use std::sync::Arc;

/// Why a problem is not well formed. Each variant names the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// `field` (its path in the problem, e.g. `pins[2].q`) breaks the rule in `message`.
    #[error("{field}: {message}")]
    Invalid {
        /// The offending field's path.
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> ProblemError {
    ProblemError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// A field (by its path in a problem file: `contact.friction`, `robust.bodies[1]`, `effort[0]`)
/// that breaks the rule in `message`: what the contact and ensemble layers report as their
/// `Invalid` errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// The offending field's path.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
    /// The error `message` tells, when it comes from another layer (the plain problem's).
    #[source]
    pub source: Option<ProblemError>,
}

impl FieldError {
    /// `field` breaks the rule in `message`.
    pub(crate) fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        FieldError {
            field: field.into(),
            message: message.into(),
            source: None,
        }
    }

    /// The plain problem, named `problem`, is not well formed.
    pub(crate) fn problem(e: ProblemError) -> Self {
        FieldError {
            field: "problem".into(),
            message: e.to_string(),
            source: Some(e),
        }
    }
}

/// How a family of residuals enters the optimization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Enforcement {
    /// An equality (or, for bounds, inequality) constraint, met by the augmented Lagrangian.
    Hard,
    /// A penalty with this weight (cost `weight * residual²`).
    Soft(f64),
}

/// `q_t = q` exactly at the given knot.
#[derive(Clone, Debug, PartialEq)]
pub struct Pin {
    /// t, in 0..=T.
    pub knot: usize,
    /// The configuration, length nq.
    pub q: Vec<f64>,
}

pub use crate::residual::targets::{SiteTarget, StateTarget};

/// Control bounds `lower ≤ u_t ≤ upper` at every knot 1..T-1.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlBounds {
    /// Per actuator, length nu; `-inf` for none.
    pub lower: Vec<f64>,
    /// Per actuator, length nu; `inf` for none.
    pub upper: Vec<f64>,
    /// Hard inequality or soft penalty on the violation.
    pub enforcement: Enforcement,
}

/// One trajectory-optimization instance. Build it with [`Problem::new`] and the `with_*`
/// methods, or from a TOML file ([`file`](mod@file)); [`Problem::validate`] checks it.
///
/// # Example
///
/// ```
/// use dircol::model::mjcf;
/// use dircol::problem::Problem;
///
/// let xml = r#"<mujoco><option timestep="0.02"/><worldbody><body>
///     <joint name="x" type="slide" axis="1 0 0"/><joint name="z" type="slide" axis="0 0 1"/>
///     <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
///   </body></worldbody>
///   <actuator><motor joint="x"/><motor joint="z"/></actuator></mujoco>"#;
/// let model = mjcf::parse(xml).unwrap();
/// let problem = Problem::new(model.into(), 50)
///     .with_pin(0, vec![1.0, 0.5])
///     .with_pin(1, vec![1.0, 0.5]);
/// problem.validate().unwrap();
/// assert_eq!(problem.timestep, 0.02);
/// ```
#[derive(Clone, Debug)]
pub struct Problem {
    /// The robot.
    pub model: Arc<Model>,
    /// T: knots are 0..=T.
    pub horizon: usize,
    /// h.
    pub timestep: f64,
    /// The unactuated rows of tau_t.
    pub dynamics: Enforcement,
    /// R_k per actuator: cost `h Σ_t Σ_k R_k (u_{t,k} − ū_{t,k})²`.
    pub effort: Vec<f64>,
    /// ū: the controls the effort term pulls towards, (T−1) × nu row-major for knots 1..T−1;
    /// `None`: zero (plain effort). A policy's controls make this the "stay close to the
    /// policy" term of joint policy optimization.
    pub control_reference: Option<Vec<f64>>,
    /// Knots whose configuration is fixed.
    pub pins: Vec<Pin>,
    /// Targets on knot configurations q_t.
    pub configuration_targets: Vec<StateTarget>,
    /// Targets on knot velocities v_t.
    pub velocity_targets: Vec<StateTarget>,
    /// Targets on site positions at knots.
    pub site_targets: Vec<SiteTarget>,
    /// Bounds on the controls; `None`: unbounded.
    pub control_bounds: Option<ControlBounds>,
    /// Further cost residuals, a user's own among them ([`Problem::with_residual`]).
    pub residuals: Vec<Arc<dyn Residual>>,
    /// Initial trajectory, (T+1) × nq row-major; `None`: the straight line between the earliest
    /// and latest pinned configurations (or the model's reference pose).
    pub initial_guess: Option<Vec<f64>>,
    /// The muscles that drive the model, when the problem was built by
    /// [`MusclePlan::apply`](crate::muscle::MusclePlan::apply) (its `model` is then the
    /// stand-in, with one unweighted motor per muscle-driven dof).
    pub muscles: Option<Arc<crate::muscle::MusclePlan>>,
}

impl Problem {
    /// A problem with unit effort weights, hard dynamics, the model's time step, the model's
    /// control ranges as hard bounds, and no other terms.
    pub fn new(model: Arc<Model>, horizon: usize) -> Self {
        let nu = model.nu();
        let control_bounds = if model.actuators.iter().any(|a| a.ctrlrange.is_some()) {
            let range = |a: &crate::model::Actuator, i: usize| {
                a.ctrlrange.map_or(
                    if i == 0 {
                        f64::NEG_INFINITY
                    } else {
                        f64::INFINITY
                    },
                    |r| r[i],
                )
            };
            Some(ControlBounds {
                lower: model.actuators.iter().map(|a| range(a, 0)).collect(),
                upper: model.actuators.iter().map(|a| range(a, 1)).collect(),
                enforcement: Enforcement::Hard,
            })
        } else {
            None
        };
        Problem {
            timestep: model.timestep,
            model,
            horizon,
            dynamics: Enforcement::Hard,
            effort: vec![1.0; nu],
            control_reference: None,
            pins: Vec::new(),
            configuration_targets: Vec::new(),
            velocity_targets: Vec::new(),
            site_targets: Vec::new(),
            control_bounds,
            residuals: Vec::new(),
            muscles: None,
            initial_guess: None,
        }
    }

    /// Pins knot `knot` to configuration `q`.
    pub fn with_pin(mut self, knot: usize, q: Vec<f64>) -> Self {
        self.pins.push(Pin { knot, q });
        self
    }

    /// Sets h.
    pub fn with_timestep(mut self, h: f64) -> Self {
        self.timestep = h;
        self
    }

    /// Sets R, one weight per actuator.
    pub fn with_effort(mut self, weights: Vec<f64>) -> Self {
        self.effort = weights;
        self
    }

    /// Effort measured from `reference` ((T−1) × nu, knots 1..T−1) instead of from zero.
    pub fn with_control_reference(mut self, reference: Vec<f64>) -> Self {
        self.control_reference = Some(reference);
        self
    }

    /// Sets how the dynamics residual is enforced.
    pub fn with_dynamics(mut self, dynamics: Enforcement) -> Self {
        self.dynamics = dynamics;
        self
    }

    /// Adds a configuration target `q` (nq numbers) at `knot` with `weights` on the error
    /// `q_t ⊖ q` (one per dof, nv).
    pub fn with_configuration_target(
        mut self,
        knot: usize,
        q: Vec<f64>,
        weights: Vec<f64>,
    ) -> Self {
        self.configuration_targets.push(StateTarget {
            knot,
            target: q,
            weights,
        });
        self
    }

    /// Adds a velocity target `v` at `knot` with per-dof `weights` (nv numbers each).
    pub fn with_velocity_target(mut self, knot: usize, v: Vec<f64>, weights: Vec<f64>) -> Self {
        self.velocity_targets.push(StateTarget {
            knot,
            target: v,
            weights,
        });
        self
    }

    /// Adds a target world position `pos` for site index `site` at `knot`.
    pub fn with_site_target(
        mut self,
        knot: usize,
        site: usize,
        pos: [f64; 3],
        weight: f64,
    ) -> Self {
        self.site_targets.push(SiteTarget {
            knot,
            site,
            pos,
            weight,
        });
        self
    }

    /// Replaces the control bounds (`None`: unbounded).
    pub fn with_control_bounds(mut self, bounds: Option<ControlBounds>) -> Self {
        self.control_bounds = bounds;
        self
    }

    /// Adds a cost residual `|r|²` (see [`crate::residual`]): a term of this crate's or the
    /// user's own.
    pub fn with_residual(mut self, residual: impl Residual + 'static) -> Self {
        self.residuals.push(Arc::new(residual));
        self
    }

    /// Calls `f` with every cost residual that the evaluators sum through the [`Residual`]
    /// trait: the configuration, velocity and site targets, then [`Problem::residuals`]. (The
    /// effort, dynamics and bound rows are summed by the evaluators' fused per-knot pass.)
    pub fn for_each_residual(&self, mut f: impl FnMut(&dyn Residual)) {
        for t in &self.configuration_targets {
            f(&residual::targets::configuration(t));
        }
        for t in &self.velocity_targets {
            f(&residual::targets::velocity(t));
        }
        for t in &self.site_targets {
            f(t);
        }
        for r in &self.residuals {
            f(r.as_ref());
        }
    }

    /// Sets the initial trajectory, (T+1) × nq row-major.
    pub fn with_initial_guess(mut self, q: Vec<f64>) -> Self {
        self.initial_guess = Some(q);
        self
    }

    /// Configuration dimension of the model.
    pub fn nq(&self) -> usize {
        self.model.nq()
    }

    /// Dof driven by each actuator, and for each dof the actuator driving it (if any). For a
    /// validated problem every actuator drives one dof ([`Problem::validate`]); an actuator
    /// that does not is left out.
    pub fn actuation(&self) -> (Vec<usize>, Vec<Option<usize>>) {
        let dofs = self.model.motor_dofs().unwrap_or_default();
        let mut by_dof = vec![None; self.model.nv()];
        for (k, &d) in dofs.iter().enumerate() {
            by_dof[d] = Some(k);
        }
        (dofs, by_dof)
    }

    /// Checks sizes, finiteness and knot ranges; every message names the field.
    pub fn validate(&self) -> Result<(), ProblemError> {
        let (nq, nu, t) = (self.nq(), self.model.nu(), self.horizon);
        let finite = |field: &str, xs: &[f64]| -> Result<(), ProblemError> {
            match xs.iter().position(|x| !x.is_finite()) {
                Some(i) => Err(invalid(format!("{field}[{i}]"), "must be a finite number")),
                None => Ok(()),
            }
        };
        let length = |field: &str, xs: &[f64], n: usize| -> Result<(), ProblemError> {
            if xs.len() != n {
                return Err(invalid(
                    field,
                    format!("has {} numbers, expected {n}", xs.len()),
                ));
            }
            finite(field, xs)
        };
        let knot = |field: &str, k: usize, lo: usize| -> Result<(), ProblemError> {
            if k < lo || k > t {
                return Err(invalid(field, format!("knot {k} is outside {lo}..={t}")));
            }
            Ok(())
        };
        if self.model.nv() == 0 {
            return Err(invalid(
                "model",
                format!(
                    "'{}' has no joints, so there is nothing to optimize (a trajectory needs \
                     at least one hinge or slide joint)",
                    self.model.name
                ),
            ));
        }
        if t < 2 {
            return Err(invalid("horizon", format!("must be at least 2, got {t}")));
        }
        if !(self.timestep.is_finite() && self.timestep > 0.0) {
            return Err(invalid(
                "timestep",
                format!("must be positive, got {}", self.timestep),
            ));
        }
        if let Some(a) = self.model.actuators.iter().find(|a| a.muscle.is_some()) {
            return Err(invalid(
                format!("actuator '{}'", a.name),
                "is a muscle: give the problem file a [muscles] table (or build the problem \
                 with muscle::MusclePlan), so the muscles explain the joint forces",
            ));
        }
        let dofs = self.model.motor_dofs().map_err(|k| {
            invalid(
                format!("actuator '{}'", self.model.actuators[k].name),
                "drives a tendon: trajectory optimization supports actuators on single joints \
                 only so far (tendon actuators work in `dircol inverse` and the dynamics API)",
            )
        })?;
        let mut seen = vec![0usize; self.model.nv()];
        for (a, &d) in self.model.actuators.iter().zip(&dofs) {
            seen[d] += 1;
            if a.gear == 0.0 {
                return Err(invalid(
                    format!("actuator '{}'", a.name),
                    "has gear 0; the controls could not be recovered from the joint forces",
                ));
            }
        }
        if let Some(d) = seen.iter().position(|&c| c > 1) {
            // `seen` counts per dof; with ball or free joints a dof is not a joint index.
            let joint = self.model.dof_joints()[d];
            return Err(invalid(
                format!("joint '{}'", self.model.joints[joint].name),
                "is driven by more than one motor; one motor per joint is supported",
            ));
        }
        length("effort", &self.effort, nu)?;
        if let Some(r) = &self.control_reference {
            length("control_reference", r, (t - 1) * nu)?;
        }
        if let Some(i) = self.effort.iter().position(|&w| w < 0.0) {
            return Err(invalid(
                format!("effort[{i}]"),
                "weights must be non-negative",
            ));
        }
        if let Enforcement::Soft(w) = self.dynamics {
            if !(w.is_finite() && w > 0.0) {
                return Err(invalid("dynamics.weight", "must be positive"));
            }
        }
        for (i, p) in self.pins.iter().enumerate() {
            knot(&format!("pins[{i}].knot"), p.knot, 0)?;
            length(&format!("pins[{i}].q"), &p.q, nq)?;
        }
        // A configuration target is a configuration (nq numbers); a velocity target, and the
        // weights of both (on the tangent error), have nv.
        let nv = self.model.nv();
        for (name, targets, lo, size) in [
            ("configuration_targets", &self.configuration_targets, 0, nq),
            ("velocity_targets", &self.velocity_targets, 1, nv),
        ] {
            for (i, s) in targets.iter().enumerate() {
                knot(&format!("{name}[{i}].knot"), s.knot, lo)?;
                length(&format!("{name}[{i}].target"), &s.target, size)?;
                length(&format!("{name}[{i}].weights"), &s.weights, nv)?;
            }
        }
        for (i, s) in self.site_targets.iter().enumerate() {
            knot(&format!("site_targets[{i}].knot"), s.knot, 0)?;
            if s.site >= self.model.sites.len() {
                return Err(invalid(format!("site_targets[{i}].site"), "no such site"));
            }
            finite(&format!("site_targets[{i}].pos"), &s.pos)?;
            finite(&format!("site_targets[{i}].weight"), &[s.weight])?;
        }
        if let Some(b) = &self.control_bounds {
            if b.lower.len() != nu || b.upper.len() != nu {
                return Err(invalid(
                    "control_bounds",
                    format!("need {nu} lower and upper values"),
                ));
            }
            for k in 0..nu {
                if b.lower[k].is_nan() || b.upper[k].is_nan() || b.lower[k] > b.upper[k] {
                    return Err(invalid(
                        format!("control_bounds[{k}]"),
                        "need lower ≤ upper",
                    ));
                }
            }
        }
        if let Some(g) = &self.initial_guess {
            length("initial_guess", g, (t + 1) * nq)?;
        }
        for (i, r) in self.residuals.iter().enumerate() {
            residual::check(r.as_ref(), t, &self.model)
                .map_err(|e| invalid(format!("residuals[{i}]"), e.to_string()))?;
        }
        Ok(())
    }

    /// The initial trajectory, (T+1) × nq, with pinned knots set to their pins.
    ///
    /// It never panics, also before [`Problem::validate`]: what validate would reject (a pin
    /// past the horizon or of the wrong length, an initial guess of the wrong length) is left
    /// out, so the result always has (T+1)·nq numbers.
    pub fn initial_trajectory(&self) -> Vec<f64> {
        let (nq, t) = (self.nq(), self.horizon);
        let pins: Vec<&Pin> = self
            .pins
            .iter()
            .filter(|p| p.knot <= t && p.q.len() == nq)
            .collect();
        let guess = self
            .initial_guess
            .as_ref()
            .filter(|g| g.len() == (t + 1) * nq);
        let mut q = match guess {
            Some(g) => g.clone(),
            None => {
                let reference = self.model.reference_configuration();
                let first = pins.iter().min_by_key(|p| p.knot);
                let last = pins.iter().max_by_key(|p| p.knot);
                let (k0, q0) = first.map_or((0, &reference), |p| (p.knot, &p.q));
                let (k1, q1) = last.map_or((t, &reference), |p| (p.knot, &p.q));
                let mut q = vec![0.0; (t + 1) * nq];
                // On the manifold: q0 ⊕ s (q1 ⊖ q0), the straight line for hinges and slides and
                // slerp for quaternions.
                let mut gap = vec![0.0; self.model.nv()];
                configuration::differentiate(&self.model, q0, q1, 1.0, &mut gap);
                for k in 0..=t {
                    let s = if k1 > k0 {
                        ((k as f64 - k0 as f64) / (k1 - k0) as f64).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let knot = &mut q[k * nq..(k + 1) * nq];
                    if self.model.is_scalar() {
                        for i in 0..nq {
                            knot[i] = q0[i] + s * (q1[i] - q0[i]);
                        }
                    } else {
                        knot.copy_from_slice(q0);
                        configuration::integrate(&self.model, knot, &gap, s);
                    }
                }
                q
            }
        };
        for p in pins {
            q[p.knot * nq..(p.knot + 1) * nq].copy_from_slice(&p.q);
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::random::random_tree;

    #[test]
    fn an_invalid_problem_is_an_err_and_its_trajectory_does_not_panic() {
        let model = Arc::new(random_tree(3, 1));
        let (nq, t) = (model.nq(), 10);
        let past = Problem::new(model.clone(), t).with_pin(t + 5, vec![0.1; nq]);
        let e = past.validate().unwrap_err();
        assert!(e.to_string().starts_with("pins[0].knot"), "{e}");
        assert_eq!(past.initial_trajectory().len(), (t + 1) * nq);

        let short = Problem::new(model.clone(), t)
            .with_pin(0, vec![0.1; nq - 1])
            .with_initial_guess(vec![0.0; 3]);
        assert!(short.validate().is_err());
        assert_eq!(short.initial_trajectory().len(), (t + 1) * nq);

        // A valid pin still lands where it is pinned.
        let pinned = Problem::new(model, t).with_pin(t, vec![0.7; nq]);
        assert_eq!(&pinned.initial_trajectory()[t * nq..], &vec![0.7; nq][..]);
    }

    /// A problem file naming a missing model: FileError → ModelError → io::Error, through
    /// `std::error::Error::source`.
    #[test]
    fn a_missing_model_chains_to_the_io_error() {
        let text = "model = \"no/such/model.xml\"\nhorizon = 10\n";
        let e = file::parse(text, std::env::temp_dir()).unwrap_err();
        let mut chain = vec![e.to_string()];
        let mut source = std::error::Error::source(&e);
        let (mut io, mut model) = (None, None);
        while let Some(s) = source {
            chain.push(s.to_string());
            // The model error is boxed in the file error, and the box is the link.
            if let Some(m) = s.downcast_ref::<Box<crate::model::ModelError>>() {
                model = Some(matches!(**m, crate::model::ModelError::Io { .. }));
            }
            io = io.or(s.downcast_ref::<std::io::Error>().map(|e| e.kind()));
            source = s.source();
        }
        assert_eq!(chain.len(), 3, "{chain:?}");
        assert_eq!(io, Some(std::io::ErrorKind::NotFound), "{chain:?}");
        assert_eq!(model, Some(true), "the model's Io error: {chain:?}");
    }
}
