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
    /// The averaged task terms alone, and the effort alone.
    pub task_cost: f64,
    pub effort_cost: f64,
    /// Largest |c| (dynamics rows) or bound excess over all samples.
    pub constraint_violation: f64,
    pub iterations: usize,
    pub outer_iterations: usize,
    pub converged: bool,
    pub status: Status,
    /// The penalty ρ and multipliers of the last inner problem (per sample (T−1) × nv; bounds 2
    /// per control, upper then lower): at the answer, the merit with these is stationary.
    pub penalty: f64,
    pub multipliers: Vec<Vec<f64>>,
    pub bound_multipliers: Vec<f64>,
}

/// Controls that hold the start: at every knot, the actuated forces of the inverse dynamics at
/// (q_1, v_1, a = 0), v_1 = (q_1 − q_0)/h. From rest at an equilibrium the simulation stays
/// put; it is a benign initial guess when no plan is known, (T−1) × nu.
pub fn hold_controls(rp: &RobustProblem) -> Vec<f64> {
    let p = &rp.problem;
    let model = &p.model;
    let (q0, q1) = rp.start();
    let v: Vec<f64> = q0
        .iter()
        .zip(&q1)
        .map(|(a, b)| (b - a) / p.timestep)
        .collect();
    let mut tau = vec![0.0; model.nv()];
    let mut ws = crate::dynamics::Workspace::new(model);
    crate::dynamics::unchecked::inverse_dynamics(
        model,
        &mut ws,
        &q1,
        &v,
        &vec![0.0; model.nv()],
        &mut tau,
    );
    let u: Vec<f64> = model
        .actuators
        .iter()
        .map(|a| tau[a.joint] / a.gear)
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
/// The loop is [`crate::solver`]'s: Levenberg-Marquardt steps judged by the gain ratio on the
/// merit, Nielsen's update of μ; when a step predicts less than the inner tolerance the
/// multipliers move (λ ← λ + ρ c) and ρ grows tenfold unless the violation fell by 4×;
/// converged when the violation and the predicted relative decrease are below tolerance.
pub fn solve_robust_with(
    rp: &RobustProblem,
    u0: &[f64],
    settings: &Settings,
    method: Method,
) -> Result<RobustSolution, EnsembleError> {
    settings
        .validate()
        .map_err(|e| EnsembleError::invalid("solver", e))?;
    let mut st = start(rp, u0, settings.initial_penalty)?;
    st.set_feasible_path(method == Method::FeasiblePath);
    let hard = st.has_constraints();
    let trace = std::env::var_os("DIRCOL_TRACE").is_some();
    let (mut mu, mut nu) = (settings.initial_damping, 2.0);
    let mut inner_tolerance = settings.inner_tolerance;
    let mut last_violation = f64::INFINITY;
    let (mut iterations, mut outer) = (0, 0);
    let finish = |st: CoupledState<'_>, totals, it, outer, status| {
        Ok(st.into_solution(totals, it, outer, status))
    };
    'linearize: loop {
        let totals = match st.linearize() {
            Ok(t) => t,
            Err(_) => {
                let t = st.evaluate(false, false);
                return finish(st, t, iterations, outer, Status::NonFinite);
            }
        };
        loop {
            if iterations >= settings.max_iterations {
                return finish(st, totals, iterations, outer, Status::MaxIterations);
            }
            iterations += 1;
            let feasible = !hard || totals.violation <= settings.constraint_tolerance;
            let predicted = match st.step(mu) {
                Ok(Some(p)) => p,
                Ok(None) => f64::NAN,
                Err(_) => return finish(st, totals, iterations, outer, Status::NonFinite),
            };
            let relative = predicted / (1.0 + totals.merit.abs());
            if trace {
                eprintln!(
                    "robust it {iterations:3} merit {:.10e} task {:.6e} viol {:.2e} pred {relative:.2e} mu {mu:.1e} rho {:.1e}",
                    totals.merit, totals.task, totals.violation, st.rho
                );
            }
            // A failed factorization, or a model predicting an increase (rounding in an
            // ill-conditioned linearization): damp more.
            if relative.is_nan() || relative < -settings.optimality_tolerance {
                mu *= 10.0;
                if mu > 1e16 {
                    return finish(st, totals, iterations, outer, Status::Stalled);
                }
                continue;
            }
            let (predicted, relative) = (predicted.max(0.0), relative.max(0.0));
            let inner_done = relative <= settings.optimality_tolerance && mu <= 1.0
                || hard && relative <= inner_tolerance && mu <= 1e-2;
            if inner_done {
                if feasible && relative <= settings.optimality_tolerance {
                    return finish(st, totals, iterations, outer, Status::Converged);
                }
                if st.rho >= settings.max_penalty && !feasible {
                    return finish(st, totals, iterations, outer, Status::Stalled);
                }
                st.update_multipliers();
                if totals.violation > 0.25 * last_violation {
                    st.rho = (st.rho * settings.penalty_growth).min(settings.max_penalty);
                }
                last_violation = totals.violation;
                inner_tolerance = (inner_tolerance * 0.1).max(settings.optimality_tolerance);
                outer += 1;
                continue 'linearize;
            }
            st.make_trial();
            let trial = st.evaluate(true, false);
            let gain = (totals.merit - trial.merit) / predicted;
            if trial.finite && predicted > 0.0 && gain > 1e-4 {
                st.accept_trial();
                let factor = 1.0 - (2.0 * gain - 1.0).powi(3);
                mu = (mu * factor.max(1.0 / 3.0)).max(settings.initial_damping * 1e-6);
                nu = 2.0;
                continue 'linearize;
            }
            mu *= nu;
            nu *= 2.0;
            if mu > 1e16 {
                // No descent even for tiny steps: as good as it gets in floating point.
                let status = if feasible && relative <= settings.inner_tolerance {
                    Status::Converged
                } else {
                    Status::Stalled
                };
                return finish(st, totals, iterations, outer, status);
            }
        }
    }
}
