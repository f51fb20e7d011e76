//! The robust solve: Levenberg-Marquardt on the coupled problem, the algorithm of
//! [`crate::solver`] (gain ratio, Nielsen's damping update, PHR multipliers where constraints are
//! left to the augmented Lagrangian) on one coupled instance whose step comes from the Schur
//! complement of [`super::elimination`].
//!
//! The start is dynamically feasible: every sample's trajectory is the open-loop simulation of
//! the initial controls (usually the nominal plan's). Hard dynamics are met by the feasible
//! path by default ([`Method`]): each trial point is re-simulated from its controls.

pub use super::state::{CoupledState, MeritGradient, Totals};
use super::{EnsembleError, RobustProblem};
use crate::dynamics::JointState;
use crate::solver::driver::{run, DampedProblem, Kind, LoopRule, Observer, Point, Quiet};
use crate::solver::{Settings, Status};

/// What the robust solve returns.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustSolution {
    /// Shared controls at knots 1..T−1, (T−1) × nu row-major.
    pub u: Vec<f64>,
    /// Each sample's configurations, (T+1) × nq row-major.
    pub q: Vec<Vec<f64>>,
    /// Σ of the soft terms: averaged task terms, effort, soft dynamics and soft bounds.
    pub cost: f64,
    /// The averaged task terms alone.
    pub task_cost: f64,
    /// The effort alone.
    pub effort_cost: f64,
    /// Largest |c| (dynamics rows) or bound excess over all samples.
    pub constraint_violation: f64,
    /// Gauss-Newton iterations (linear solves).
    pub iterations: usize,
    /// Multiplier updates.
    pub outer_iterations: usize,
    /// How the solve ended; [`RobustSolution::converged`] asks whether it converged.
    pub status: Status,
    /// The penalty ρ and multipliers of the last inner problem (per sample (T−1) × nv; bounds 2
    /// per control, upper then lower): at the answer, the merit with these is stationary.
    pub penalty: f64,
    /// Per sample, the dynamics multipliers, (T−1) × nv.
    pub multipliers: Vec<Vec<f64>>,
    /// The bound multipliers, 2 per control (upper, lower).
    pub bound_multipliers: Vec<f64>,
}

impl RobustSolution {
    /// Whether the solve converged ([`Status::Converged`]: the violation and the predicted
    /// relative decrease passed their tolerances).
    pub fn converged(&self) -> bool {
        self.status == Status::Converged
    }
}

/// Controls that hold the start: at every knot, the actuated forces of the inverse dynamics at
/// (q_1, v_1, a = 0), v_1 = (q_1 ⊖ q_0)/h. From rest at an equilibrium the simulation stays
/// put; it is a benign initial guess when no plan is known, (T−1) × nu.
pub fn hold_controls(rp: &RobustProblem) -> Vec<f64> {
    let p = &rp.problem;
    let model = &p.model;
    let (q0, q1) = rp.start();
    let mut v = vec![0.0; model.nv()];
    crate::dynamics::configuration::differentiate(model, &q0, &q1, p.timestep, &mut v);
    let mut tau = vec![0.0; model.nv()];
    let mut ws = crate::dynamics::Workspace::new(model);
    crate::dynamics::unchecked::inverse_dynamics(
        model,
        &mut ws,
        JointState::new(&q1, &v, &vec![0.0; model.nv()]),
        &mut tau,
    );
    let dofs = model.motor_dofs().unwrap_or_default();
    let u: Vec<f64> = model
        .actuators
        .iter()
        .zip(&dofs)
        .map(|(a, &d)| tau[d] / a.gear)
        .collect();
    u.iter()
        .copied()
        .cycle()
        .take(u.len() * (p.horizon - 1))
        .collect()
}

/// The state at `u0`, or, when `u0` executed open loop makes some sample's simulation fail
/// (a plan too aggressive for a perturbed model), at the first of `hold + α (u0 − hold)`,
/// α = 1/2, 1/4, …, 0 that every sample survives (`hold`: [`hold_controls`]).
fn start<'a>(
    rp: &'a RobustProblem,
    u0: &[f64],
    rho: f64,
) -> Result<CoupledState<'a>, EnsembleError> {
    let first = match CoupledState::new(rp, u0, rho) {
        Ok(st) => return Ok(st),
        Err(e) => e,
    };
    if u0.len() != (rp.problem.horizon - 1) * rp.problem.model.nu() {
        return Err(first);
    }
    let hold = hold_controls(rp);
    for k in 1..=12 {
        let alpha = if k == 12 { 0.0 } else { 0.5f64.powi(k) };
        let u: Vec<f64> = hold
            .iter()
            .zip(u0)
            .map(|(h, u)| h + alpha * (u - h))
            .collect();
        if let Ok(st) = CoupledState::new(rp, &u, rho) {
            return Ok(st);
        }
    }
    Err(first)
}

/// How hard dynamics are met.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Every trial point is re-simulated from its controls, so the dynamics hold exactly
    /// (to rounding) at every iterate; the step is the Gauss-Newton step of the coupled problem
    /// with the dynamics linearized as equalities (σ = ∞ in [`super::coupled`]). The merit is
    /// then the task and effort alone: Gauss-Newton on the open-loop objective.
    #[default]
    FeasiblePath,
    /// The dynamics rows are augmented-Lagrangian residuals, as in [`crate::solver`]; iterates
    /// may violate them. Soft dynamics always use this path (with their weight).
    AugmentedLagrangian,
}

/// [`solve_robust_with`] with [`Method::FeasiblePath`].
pub fn solve_robust(
    rp: &RobustProblem,
    u0: &[f64],
    settings: &Settings,
) -> Result<RobustSolution, EnsembleError> {
    solve_robust_with(rp, u0, settings, Method::FeasiblePath)
}

/// Solves the robust problem from the controls `u0` (e.g. the nominal plan's), with the
/// solver's settings (`second_order` is ignored: the steps are Gauss-Newton). The trajectories
/// start as the open-loop simulations of `u0`, so the start is feasible.
///
/// The loop is [`crate::solver::driver::run`]'s, the batch solver's rule: Levenberg-Marquardt
/// steps judged by the gain ratio on the merit, Nielsen's update of μ; when a step predicts less
/// than the inner tolerance the multipliers move (λ ← λ + ρ c) and ρ grows tenfold unless the
/// violation fell by 4×; converged when the violation and the predicted relative decrease are
/// below tolerance.
pub fn solve_robust_with(
    rp: &RobustProblem,
    u0: &[f64],
    settings: &Settings,
    method: Method,
) -> Result<RobustSolution, EnsembleError> {
    solve_robust_observed(rp, u0, settings, method, &Quiet)
}

/// [`solve_robust_with`] reporting each iteration to `observer` (as instance 0).
pub fn solve_robust_observed(
    rp: &RobustProblem,
    u0: &[f64],
    settings: &Settings,
    method: Method,
    observer: &dyn Observer,
) -> Result<RobustSolution, EnsembleError> {
    settings
        .validate()
        .map_err(|e| EnsembleError::invalid("solver", e))?;
    let mut st = start(rp, u0, settings.initial_penalty)?;
    st.set_feasible_path(method == Method::FeasiblePath);
    let mut problem = Robust { st, totals: None };
    let out = run(&mut problem, &LoopRule::robust(settings), observer, 0);
    let Robust { mut st, totals } = problem;
    // A linearization or a step that could not be computed ends the solve as non-finite, with
    // the totals of the last linearization (evaluated afresh where that one failed).
    let status = out.status.unwrap_or(Status::NonFinite);
    let totals = totals.unwrap_or_else(|| st.evaluate(false, false));
    Ok(st.into_solution(totals, out.iterations, out.outer_iterations, status))
}

/// The coupled state as a [`DampedProblem`], with the totals of its last linearization.
struct Robust<'a> {
    st: CoupledState<'a>,
    totals: Option<Totals>,
}

impl DampedProblem for Robust<'_> {
    type Error = EnsembleError;

    fn linearize(&mut self) -> Result<Point, EnsembleError> {
        self.totals = None;
        let t = self.st.linearize()?;
        self.totals = Some(t);
        Ok(Point {
            merit: t.merit,
            cost: t.cost,
            violation: t.violation,
            kind: Kind::Robust { task: t.task },
        })
    }

    fn step(&mut self, mu: f64) -> Result<Option<f64>, EnsembleError> {
        self.st.step(mu)
    }

    fn trial_merit(&mut self) -> Option<f64> {
        self.st.make_trial();
        let trial = self.st.evaluate(true, false);
        trial.finite.then_some(trial.merit)
    }

    fn accept(&mut self) {
        self.st.accept_trial();
    }

    fn constrained(&self) -> bool {
        self.st.has_constraints()
    }

    fn update_multipliers(&mut self) {
        self.st.update_multipliers();
    }

    fn penalty(&self) -> f64 {
        self.st.rho
    }

    fn set_penalty(&mut self, rho: f64) {
        self.st.rho = rho;
    }
}
