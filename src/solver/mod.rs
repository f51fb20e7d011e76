//! Damped Gauss-Newton (Levenberg-Marquardt) with an augmented Lagrangian for hard constraints,
//! over batches of independent instances; when the dynamics rows are the only hard constraints,
//! the augmented Lagrangian's first Gauss-Newton steps hand over to sequential quadratic
//! programming (`solver/sqp.rs`) for a quadratic endgame.
//!
//! Each instance minimizes the merit Φ of [`crate::eval`] by Levenberg-Marquardt steps
//!
//! ```text
//!     (H + μ diag(H)) δ = −g,     gain = (Φ(q) − Φ(q + δ)) / (−2 gᵀδ − δᵀ H δ)
//! ```
//!
//! accepting when the gain ratio exceeds 1e-4 and updating μ by Nielsen's rule (Madsen, Nielsen &
//! Tingleff, "Methods for non-linear least squares problems", 2004, §3.2). When a step predicts
//! less than `inner_tolerance · (1 + Φ)` decrease, the inner problem is solved to that tolerance
//! and the multipliers move, `λ ← λ + ρ c` (equalities) and `λ ← max(0, λ + ρ c)`
//! (inequalities), with ρ growing tenfold whenever the violation fails to fall by 4×
//! (Nocedal & Wright, *Numerical Optimization*, Alg. 17.4 / §17.4 for the PHR form). At a
//! minimizer of Φ, `g = Jᵀr + Cᵀ(λ + ρc)`, the Lagrangian gradient with the updated multipliers.
//!
//! The batch runs in lockstep: every round evaluates the bands of all instances that need them
//! in one [`Evaluator`] call (so a GPU can take them all at once), then factors and solves per
//! instance in parallel, then evaluates all trial points in one call. Converged or failed
//! instances drop out; a non-finite instance is marked and never touches the others.

pub mod report;
mod sqp;

pub use report::{Solution, Status};

use crate::eval::{Bands, Evaluation, Evaluator, Layout, Multipliers, Request};
use crate::linalg::FactorError;
use crate::problem::Problem;
use rayon::prelude::*;

/// Solver settings; [`Settings::default`] reaches a violation ≤ 1e-8.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// Gauss-Newton iterations (linear solves) per instance.
    pub max_iterations: usize,
    /// Largest hard-constraint violation accepted at convergence.
    pub constraint_tolerance: f64,
    /// Converged when a full step predicts less than this relative decrease of Φ (with SQP, a
    /// nearly undamped Newton step predicting under 1e3× this is the last one: its quadratic
    /// endgame leaves the next point far below it).
    pub optimality_tolerance: f64,
    /// First inner (Gauss-Newton) tolerance on the predicted relative decrease.
    pub inner_tolerance: f64,
    /// Initial augmented-Lagrangian penalty ρ.
    pub initial_penalty: f64,
    /// Factor by which ρ grows when the violation does not fall enough.
    pub penalty_growth: f64,
    pub max_penalty: f64,
    /// Initial Levenberg-Marquardt damping μ (relative to diag H).
    pub initial_damping: f64,
    /// Newton steps: add the residual and multiplier curvature Σ r ∇²r to the Gauss-Newton
    /// Hessian (from differences of the analytic Jacobians; costs 2·nv extra derivative
    /// evaluations per knot, and converges quadratically instead of linearly).
    pub second_order: bool,
    /// Hard equality constraints by sequential quadratic programming (`solver/sqp.rs`); `false`, or
    /// hard control bounds, or an evaluator without SQP support: the augmented Lagrangian.
    pub sqp: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iterations: 500,
            constraint_tolerance: 1e-8,
            optimality_tolerance: 1e-12,
            inner_tolerance: 1e-4,
            initial_penalty: 100.0,
            penalty_growth: 10.0,
            max_penalty: 1e12,
            initial_damping: 1e-4,
            second_order: true,
            sqp: true,
        }
    }
}

impl Settings {
    /// Checks that every setting is in its range ([`Settings::RANGES`]); names the field
    /// otherwise. The ranges keep `converged` meaningful: a constraint tolerance of 1e10 would
    /// call an infeasible trajectory converged.
    pub fn validate(&self) -> Result<(), String> {
        let values = [
            self.constraint_tolerance,
            self.optimality_tolerance,
            self.inner_tolerance,
            self.initial_penalty,
            self.penalty_growth,
            self.max_penalty,
            self.initial_damping,
        ];
        for ((name, lo, hi), x) in Self::RANGES.iter().zip(values) {
            if !(x.is_finite() && x >= *lo && x <= *hi) {
                return Err(format!(
                    "solver.{name} must be a number in [{lo:e}, {hi:e}], got {x}"
                ));
            }
        }
        if self.max_penalty < self.initial_penalty {
            return Err(format!(
                "solver.max_penalty must be at least initial_penalty ({}), got {}",
                self.initial_penalty, self.max_penalty
            ));
        }
        if self.max_iterations == 0 || self.max_iterations > Self::MAX_ITERATIONS {
            return Err(format!(
                "solver.max_iterations must be from 1 to {}, got {}",
                Self::MAX_ITERATIONS,
                self.max_iterations
            ));
        }
        Ok(())
    }

    /// The accepted range of each real setting, `(name, lowest, highest)`. The tolerances stop
    /// short of values that would make `converged` meaningless (a violation of 1e-3 in the
    /// dynamics rows is a visible force; a relative decrease of 1e-3 is far from a minimum) and
    /// of values below rounding.
    pub const RANGES: [(&'static str, f64, f64); 7] = [
        ("constraint_tolerance", 1e-14, 1e-3),
        ("optimality_tolerance", 1e-16, 1e-3),
        ("inner_tolerance", 1e-14, 0.5),
        ("initial_penalty", 1e-8, 1e12),
        ("penalty_growth", 1.01, 1e6),
        ("max_penalty", 1e-8, 1e16),
        ("initial_damping", 1e-16, 1e8),
    ];

    /// The most iterations an instance may be given (a guard against typos: a million
    /// iterations of a small problem already take minutes).
    pub const MAX_ITERATIONS: usize = 1_000_000;
}

/// Whether `DIRCOL_TRACE` is set (read once, not per iteration).
fn trace_enabled() -> bool {
    static TRACE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *TRACE.get_or_init(|| std::env::var_os("DIRCOL_TRACE").is_some())
}

/// Newton evaluations between recomputations of a cached curvature.
const CURVATURE_REFRESH: usize = 10;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Needs a bands evaluation at q.
    Evaluate,
    /// Has bands; will compute a step (possibly again with a larger μ).
    Step,
    /// Has a trial point waiting for its merit.
    Trial,
    Done,
}

/// One instance's solver state.
struct Instance {
    problem: Problem,
    layout: Layout,
    q: Vec<f64>,
    trial: Vec<f64>,
    step: Vec<f64>,
    shift: Vec<f64>,
    mult: Multipliers,
    bands: Bands,
    eval: Evaluation,
    trial_eval: Evaluation,
    /// Speculative bands at the trial point (see [`Evaluator::speculative_bands`]): an accepted
    /// step adopts them instead of evaluating its new point again. `None` when not used.
    trial_bands: Option<Bands>,
    /// The multipliers a trial point is evaluated with: the ones it would adopt (λ⁺ for SQP).
    trial_mult: Multipliers,
    /// Whether the pending trial evaluation fills `trial_bands`.
    trial_has_bands: bool,
    /// Levenberg-Marquardt damping and its growth factor.
    mu: f64,
    nu: f64,
    predicted: f64,
    inner_tolerance: f64,
    last_violation: f64,
    iterations: usize,
    outer_iterations: usize,
    /// Newton bands evaluations so far (for the curvature-cache refresh schedule).
    newton_evaluations: usize,
    /// Whether steps use the second-order Hessian (switched on once Gauss-Newton has brought
    /// the first inner problem near its minimum, where Newton converges quadratically).
    newton: bool,
    phase: Phase,
    status: Status,
    /// Whether this instance runs the SQP iteration, and its state.
    use_sqp: bool,
    sqp_eligible: bool,
    sqp: sqp::SqpState,
}

impl Instance {
    fn new(problem: Problem, settings: &Settings, evaluator_sqp: bool, speculate: bool) -> Self {
        let layout = Layout::new(&problem);
        let q = problem.initial_trajectory();
        let n = layout.paired_variables();
        let sqp_eligible =
        // With hard bounds the augmented Lagrangian stays in charge: SQP from the first inner
        // solve (before the bounds join) switched too early on the acrobot (cost 46.4 after 751
        // iterations, against 44.6 after 315).
            settings.sqp
                && evaluator_sqp
                && layout.hard_dynamics
                && !layout.unactuated.is_empty()
                && !layout.hard_bounds;
        let rho = settings.initial_penalty;
        let mult = Multipliers {
            bounds_active: !layout.hard_bounds,
            ..Multipliers::new(&layout, rho)
        };
        // SQP computes the curvature at every evaluation, so it keeps no cache (the speculative
        // bands, which swap with the current ones, follow the same rule): its endgame is
        // quadratic only with an exact Lagrangian Hessian (with the filter, the batch of 48
        // swing-ups took 6% fewer instructions refreshed every evaluation than every other one:
        // median 17 against 20 iterations).
        let bands = || {
            if sqp_eligible {
                Bands::without_curvature_cache(&layout)
            } else {
                Bands::new(&layout)
            }
        };
        Instance {
            use_sqp: false,
            sqp_eligible,
            sqp: Default::default(),
            trial: q.clone(),
            q,
            step: vec![0.0; n],
            shift: vec![0.0; n],
            trial_mult: mult.clone(),
            mult,
            bands: bands(),
            eval: Evaluation::default(),
            trial_eval: Evaluation::default(),
            trial_bands: speculate.then(bands),
            trial_has_bands: false,
            mu: settings.initial_damping,
            nu: 2.0,
            predicted: 0.0,
            inner_tolerance: settings.inner_tolerance,
            last_violation: f64::INFINITY,
            iterations: 0,
            outer_iterations: 0,
            newton: false,
            newton_evaluations: 0,
            phase: Phase::Evaluate,
            status: Status::MaxIterations,
            layout,
            problem,
        }
    }

    fn request(&mut self, second_order: bool) -> Request<'_> {
        if self.phase == Phase::Trial {
            return self.trial_request(second_order);
        }
        if second_order {
            // Refresh cached curvature every few Newton evaluations (it changes slowly once the
            // iterates are near a solution, which is when Newton steps are taken). SQP
            // instances keep no cache: they compute it at every evaluation.
            self.bands.refresh_curvature |= self.newton_evaluations % CURVATURE_REFRESH == 0;
            self.newton_evaluations += 1;
        }
        Request {
            problem: &self.problem,
            layout: &self.layout,
            q: &self.q,
            multipliers: &self.mult,
            bands: Some(&mut self.bands),
            second_order,
            out: &mut self.eval,
        }
    }

    /// The trial point's request: the merit alone, or speculative bands with the multipliers the
    /// step would adopt. Not with a cached curvature that is refreshed only now and then (the
    /// augmented Lagrangian's Newton steps), whose schedule belongs to the current point.
    fn trial_request(&mut self, second_order: bool) -> Request<'_> {
        let has_bands = self.trial_bands.is_some()
            && (!second_order || self.use_sqp)
            && !(self.use_sqp && self.sqp.final_step);
        self.trial_has_bands = has_bands;
        if has_bands && self.use_sqp {
            self.prepare_trial_multipliers();
        }
        let bands = self.trial_bands.as_mut().filter(|_| has_bands);
        Request {
            problem: &self.problem,
            layout: &self.layout,
            q: &self.trial,
            multipliers: if self.trial_has_bands && self.use_sqp {
                &self.trial_mult
            } else {
                &self.mult
            },
            bands,
            second_order,
            out: &mut self.trial_eval,
        }
    }

    /// Moves to the trial point; with speculative bands there, they and its evaluation become
    /// the current ones and the next phase is a step, otherwise a bands evaluation.
    fn adopt_trial(&mut self) {
        std::mem::swap(&mut self.q, &mut self.trial);
        match self.trial_bands.as_mut() {
            Some(trial_bands) if self.trial_has_bands => {
                std::mem::swap(&mut self.bands, trial_bands);
                std::mem::swap(&mut self.eval, &mut self.trial_eval);
                self.phase = Phase::Step;
            }
            _ => self.phase = Phase::Evaluate,
        }
    }

    fn finish(&mut self, status: Status) {
        self.status = status;
        self.phase = Phase::Done;
    }

    /// Moves the multipliers; returns false when the penalty cannot grow any more.
    fn update_multipliers(&mut self, settings: &Settings) {
        let per_knot = self.layout.constraints_per_knot();
        let n_eq = if self.layout.hard_dynamics {
            self.layout.unactuated.len()
        } else {
            0
        };
        let rho = self.mult.rho;
        for (i, (l, c)) in self
            .mult
            .lambda
            .iter_mut()
            .zip(&self.eval.constraints)
            .enumerate()
        {
            if i % per_knot.max(1) < n_eq {
                *l += rho * c;
            } else {
                *l = (*l + rho * c).max(0.0);
            }
        }
        if !self.mult.bounds_active {
            // First inner solve done without the bounds: switch them on (multipliers start at 0).
            self.mult.bounds_active = true;
            self.phase = Phase::Evaluate;
            self.outer_iterations += 1;
            return;
        }
        if self.eval.violation > 0.25 * self.last_violation {
            self.mult.rho = (rho * settings.penalty_growth).min(settings.max_penalty);
        }
        self.last_violation = self.eval.violation;
        self.inner_tolerance = (self.inner_tolerance * 0.1).max(settings.optimality_tolerance);
        self.outer_iterations += 1;
        self.newton = true;
        self.phase = Phase::Evaluate;
    }

    /// Factors `H + diag(shift)` (growing μ and the shift tenfold until it is positive
    /// definite), then solves for the step `δ = −(H + shift)⁻¹ g`. Returns
    /// `(gᵀδ, δᵀHδ)`, or `None` (and finishes the instance) when no damping makes it factor.
    fn damped_step(&mut self, floor: f64) -> Option<(f64, f64)> {
        loop {
            match self.bands.hessian.factor_shifted_diagonal(&self.shift) {
                Ok(()) => break,
                Err(FactorError::NonFinite { .. }) => {
                    self.finish(Status::NonFinite);
                    return None;
                }
                Err(FactorError::NotPositiveDefinite { .. }) => {
                    self.mu *= 10.0;
                    for s in self.shift.iter_mut() {
                        *s = (*s * 10.0).max(floor);
                    }
                    if self.mu > 1e20 {
                        self.finish(Status::Stalled);
                        return None;
                    }
                }
            }
        }
        let n = self.layout.variables();
        self.step[..n]
            .iter_mut()
            .zip(&self.bands.gradient)
            .for_each(|(s, g)| *s = -g);
        self.step[n..].fill(0.0);
        self.bands.hessian.solve_in_place(&mut self.step);
        let g_step: f64 = self
            .bands
            .gradient
            .iter()
            .zip(&self.step)
            .map(|(g, s)| g * s)
            .sum();
        // (H + S) δ = −g, so δᵀHδ = −gᵀδ − δᵀSδ (no product with H needed: that cost as much
        // as the factorization).
        let shifted: f64 = self
            .step
            .iter()
            .zip(&self.shift)
            .map(|(s, d)| d * s * s)
            .sum();
        Some((g_step, -g_step - shifted))
    }

    /// After a bands evaluation (or a rejected step): compute the next step, or move the
    /// multipliers, or stop.
    fn plan_step(&mut self, settings: &Settings) {
        if !self.eval.merit.is_finite() || self.bands.gradient.iter().any(|g| !g.is_finite()) {
            self.finish(Status::NonFinite);
            return;
        }
        if self.iterations >= settings.max_iterations {
            self.finish(Status::MaxIterations);
            return;
        }
        self.iterations += 1;
        if self.use_sqp {
            self.plan_sqp_step(settings);
            return;
        }
        // Marquardt scaling with a floor, so flat directions still get damped.
        let h = &self.bands.hessian;
        let bs = h.block_size();
        let diag = |row: usize| h.diagonal(row / bs)[(row % bs, row % bs)];
        let floor = (0..self.layout.paired_variables())
            .map(diag)
            .fold(0.0f64, f64::max)
            * 1e-10;
        for row in 0..self.layout.paired_variables() {
            self.shift[row] = self.mu * diag(row).max(floor).max(1e-300);
        }
        let Some((g_step, s_h_s)) = self.damped_step(floor) else {
            return;
        };
        self.predicted = -2.0 * g_step - s_h_s;
        let relative = self.predicted / (1.0 + self.eval.merit.abs());
        // DIRCOL_TRACE=1 prints every iteration on stderr (for diagnosing a problem).
        if trace_enabled() {
            eprintln!(
                "it {:3} merit {:.10e} cost {:.8} viol {:.2e} pred {:.2e} mu {:.1e} rho {:.1e}",
                self.iterations,
                self.eval.merit,
                self.eval.cost,
                self.eval.violation,
                relative,
                self.mu,
                self.mult.rho
            );
        }
        let hard = self.layout.constraint_count() > 0;
        let feasible = !hard
            || (self.mult.bounds_active && self.eval.violation <= settings.constraint_tolerance);
        if relative <= settings.optimality_tolerance && self.mu <= 1.0 {
            if feasible {
                self.finish(Status::Converged);
            } else if self.mult.rho >= settings.max_penalty {
                self.finish(Status::Stalled);
            } else {
                self.update_multipliers(settings);
            }
            return;
        }
        if !hard && settings.second_order && !self.newton && relative <= self.inner_tolerance {
            // Close enough for Newton's quadratic convergence: redo this point with curvature.
            self.newton = true;
            self.phase = Phase::Evaluate;
            return;
        }
        if self.sqp_eligible && relative <= sqp::SWITCH && self.mu <= 1e-2 {
            self.start_sqp();
            return;
        }
        if hard && relative <= self.inner_tolerance && self.mu <= 1e-2 {
            if feasible && relative <= settings.optimality_tolerance {
                self.finish(Status::Converged);
            } else {
                self.update_multipliers(settings);
            }
            return;
        }
        for (t, (q, s)) in self.trial.iter_mut().zip(self.q.iter().zip(&self.step)) {
            *t = q + s;
        }
        self.phase = Phase::Trial;
    }

    /// After the trial merit: accept or reject (gain ratio) and adapt μ.
    fn judge_trial(&mut self, settings: &Settings) {
        if self.use_sqp {
            self.judge_sqp_trial(settings);
            return;
        }
        let actual = self.eval.merit - self.trial_eval.merit;
        let gain = actual / self.predicted;
        if self.trial_eval.merit.is_finite() && self.predicted > 0.0 && gain > 1e-4 {
            self.accepted(gain, settings);
            self.adopt_trial();
        } else {
            self.rejected(settings);
        }
    }

    /// An accepted step: μ shrinks by Nielsen's rule.
    fn accepted(&mut self, gain: f64, settings: &Settings) {
        let factor = 1.0 - (2.0 * gain - 1.0).powi(3);
        self.mu = (self.mu * factor.max(1.0 / 3.0)).max(settings.initial_damping * 1e-6);
        self.nu = 2.0;
    }

    /// A rejected step: μ grows (ν doubling), and the same bands give a shorter step.
    fn rejected(&mut self, settings: &Settings) {
        self.mu *= self.nu;
        self.nu *= 2.0;
        if self.mu > 1e16 {
            // No descent even for tiny steps: as good as it gets at this tolerance.
            let feasible = self.eval.violation <= settings.constraint_tolerance;
            self.finish(if feasible {
                Status::Converged
            } else {
                Status::Stalled
            });
            return;
        }
        self.phase = Phase::Step;
    }

    fn into_solution(self) -> Solution {
        Solution::from_trajectory(
            &self.problem,
            self.q,
            self.status,
            self.iterations,
            self.outer_iterations,
        )
    }
}

/// Solves one instance on the CPU with default settings.
///
/// # Example
///
/// ```
/// use dircol::model::mjcf;
/// use dircol::problem::Problem;
///
/// // A unit point mass in the x-z plane that starts and ends at rest at the same place 1 s later.
/// let xml = r#"<mujoco><option timestep="0.02"/><worldbody><body>
///     <joint name="x" type="slide" axis="1 0 0"/><joint name="z" type="slide" axis="0 0 1"/>
///     <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
///   </body></worldbody>
///   <actuator><motor joint="x"/><motor joint="z"/></actuator></mujoco>"#;
/// let model = mjcf::parse(xml).unwrap();
/// let problem = Problem::new(model.into(), 50)
///     .with_pin(0, vec![0.0, 1.0])
///     .with_pin(1, vec![0.0, 1.0])
///     .with_pin(49, vec![0.0, 1.0])
///     .with_pin(50, vec![0.0, 1.0]);
/// let solution = dircol::solver::solve(&problem);
/// assert!(solution.converged);
/// // From rest to rest, the vertical impulse balances the weight: mean u_z = m g = 9.81 N.
/// let mean_uz = solution.u.chunks(2).map(|u| u[1]).sum::<f64>() / 49.0;
/// assert!((mean_uz - 9.81).abs() < 1e-9);
/// ```
pub fn solve(problem: &Problem) -> Solution {
    let evaluator = crate::eval::CpuEvaluator;
    solve_batch(
        std::slice::from_ref(problem),
        &Settings::default(),
        &evaluator,
        None,
    )
    .pop()
    .expect("one problem gives one solution")
}

/// Progress callback: (finished instances, total instances).
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Solves a batch of independent instances in lockstep rounds. Invalid instances come back with
/// [`Status::Invalid`] and are not run; the others never see them.
pub fn solve_batch(
    problems: &[Problem],
    settings: &Settings,
    evaluator: &dyn Evaluator,
    progress: Option<Progress<'_>>,
) -> Vec<Solution> {
    let mut invalid: Vec<Option<String>> = problems
        .iter()
        .map(|p| p.validate().err().map(|e| e.to_string()))
        .collect();
    if let Err(e) = settings.validate() {
        invalid.iter_mut().for_each(|slot| *slot = Some(e.clone()));
    }
    let mut instances: Vec<Instance> = problems
        .iter()
        .zip(&invalid)
        .filter(|(_, bad)| bad.is_none())
        .map(|(p, _)| {
            Instance::new(
                p.clone(),
                settings,
                evaluator.supports_sqp(),
                evaluator.speculative_bands(),
            )
        })
        .collect();
    let total = problems.len();
    loop {
        let mut requests: Vec<Request<'_>> = instances
            .iter_mut()
            .filter(|s| s.phase == Phase::Evaluate)
            .map(|s| {
                let newton = settings.second_order && s.newton;
                s.request(newton)
            })
            .collect();
        if !requests.is_empty() {
            evaluator.evaluate(&mut requests);
        }
        drop(requests);
        instances.par_iter_mut().for_each(|s| {
            if matches!(s.phase, Phase::Evaluate | Phase::Step) {
                s.plan_step(settings);
            }
        });
        let mut requests: Vec<Request<'_>> = instances
            .iter_mut()
            .filter(|s| s.phase == Phase::Trial)
            .map(|s| {
                let newton = settings.second_order && s.newton;
                s.request(newton)
            })
            .collect();
        if !requests.is_empty() {
            evaluator.evaluate(&mut requests);
        }
        drop(requests);
        instances.par_iter_mut().for_each(|s| {
            if s.phase == Phase::Trial {
                s.judge_trial(settings);
            }
        });
        let done = instances.iter().filter(|s| s.phase == Phase::Done).count();
        if let Some(report) = progress {
            report(done + invalid.iter().filter(|b| b.is_some()).count(), total);
        }
        if done == instances.len() {
            break;
        }
    }
    let mut solved = instances
        .into_par_iter()
        .map(Instance::into_solution)
        .collect::<Vec<_>>()
        .into_iter();
    invalid
        .into_iter()
        .zip(problems)
        .map(|(bad, p)| match bad {
            Some(message) => Solution::invalid(p, message),
            None => solved.next().expect("one solution per valid problem"),
        })
        .collect()
}

/// About how many bytes the solver holds for `problem` while it is solved: the bands, their
/// factor, the Jacobian blocks and the curvature, per knot roughly 2.5·nv³ + 14·nv² + 30
/// numbers (fitted to peak memory measured on the cart-pole, 85 KB at nv = 2, T = 100, and
/// the 7-link arm, 750 KB at nv = 7; this formula over-estimates the arm by 1.7×).
pub fn approximate_bytes(problem: &Problem) -> usize {
    let nv = problem.model.nv() as f64;
    let per_knot = 2.5 * nv * nv * nv + 14.0 * nv * nv + 30.0;
    (8.0 * per_knot * (problem.horizon + 1) as f64) as usize
}

/// The most instances [`solve_chunked`] solves at once, however small: enough to keep every
/// thread (or a GPU) busy to the end of a chunk.
pub const MAX_CHUNK: usize = 4096;

/// The default memory budget of a chunk in [`solve_chunked`]: 256 MiB.
pub const CHUNK_BYTES: usize = 256 << 20;

/// Solves a stream of problems a chunk at a time with [`solve_batch`], handing each result to
/// `each` in order, so the memory of a batch is bounded by the chunk and not by its count. A
/// chunk takes instances until their [`approximate_bytes`] reach `budget` (at least one, at
/// most [`MAX_CHUNK`]).
///
/// `problems` may carry instances that could not be built (`Err(e)`, e.g. a sampled instance
/// whose draws are invalid): they reach `each` as `Err(e)` in their place and do not disturb
/// the others. `progress` receives (instances finished, `total`).
///
/// ```
/// use dircol::solver::{solve_chunked, Settings};
/// let model = std::sync::Arc::new(dircol::model::load("models/cartpole.xml").unwrap());
/// let problems = (0..5).map(|i| {
///     let p = dircol::problem::Problem::new(model.clone(), 20)
///         .with_pin(0, vec![0.0, 0.0])
///         .with_pin(20, vec![0.1 * i as f64, 0.0]);
///     if i == 2 { Err("instance 2 is broken") } else { Ok(p) }
/// });
/// let mut seen = Vec::new();
/// // A budget this small solves one instance at a time.
/// solve_chunked(problems, &Settings::default(), &dircol::eval::CpuEvaluator, 1, 5, None,
///     |i, result| seen.push((i, result.map(|(_, s)| s.converged))));
/// assert_eq!(seen.len(), 5);
/// assert_eq!(seen[2], (2, Err("instance 2 is broken")));
/// assert!(seen.iter().filter(|(i, _)| *i != 2).all(|(_, r)| *r == Ok(true)));
/// ```
pub fn solve_chunked<E>(
    problems: impl IntoIterator<Item = Result<Problem, E>>,
    settings: &Settings,
    evaluator: &dyn Evaluator,
    budget: usize,
    total: usize,
    progress: Option<Progress<'_>>,
    mut each: impl FnMut(usize, Result<(&Problem, Solution), E>),
) {
    let mut problems = problems.into_iter();
    let mut index = 0;
    loop {
        let mut valid = Vec::new();
        let mut slots: Vec<Option<E>> = Vec::new();
        let mut bytes = 0;
        while slots.len() < MAX_CHUNK && (slots.is_empty() || bytes < budget) {
            match problems.next() {
                Some(Ok(p)) => {
                    bytes += approximate_bytes(&p);
                    valid.push(p);
                    slots.push(None);
                }
                Some(Err(e)) => slots.push(Some(e)),
                None => break,
            }
        }
        if slots.is_empty() {
            break;
        }
        let before = index + slots.iter().filter(|s| s.is_some()).count();
        let report = |done: usize, _chunk_total: usize| {
            if let Some(report) = progress {
                report(before + done, total);
            }
        };
        let solutions = solve_batch(&valid, settings, evaluator, Some(&report));
        let mut solved = valid.iter().zip(solutions);
        for slot in slots {
            match slot {
                Some(e) => each(index, Err(e)),
                None => {
                    let (p, s) = solved.next().expect("one solution per valid problem");
                    each(index, Ok((p, s)));
                }
            }
            index += 1;
        }
    }
}
