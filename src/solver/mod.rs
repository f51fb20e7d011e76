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

mod chunked;
pub mod driver;
mod observer;
pub mod report;
mod sqp;

pub use crate::settings::{Settings, SettingsError};
pub use chunked::{approximate_bytes, solve_chunked, CHUNK_BYTES, MAX_CHUNK};
use driver::{Damping, DampingRule, StopTest};
pub use observer::{Iteration, Kind, Observer, Trial};
pub use report::{Solution, Status};

use crate::eval::{Bands, Evaluation, Evaluator, Layout, Multipliers, Request};
use crate::linalg::FactorError;
use crate::problem::Problem;
use rayon::prelude::*;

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
    /// The instance's index in its batch (for observers).
    index: usize,
    /// Levenberg-Marquardt damping.
    damping: Damping,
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
    fn new(
        index: usize,
        problem: Problem,
        settings: &Settings,
        evaluator_sqp: bool,
        speculate: bool,
    ) -> Self {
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
            index,
            damping: Damping::new(DampingRule::batch(settings.initial_damping)),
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
        if self.eval.violation > driver::VIOLATION_DECREASE * self.last_violation {
            self.mult.rho = (rho * settings.penalty_growth).min(settings.max_penalty);
        }
        self.last_violation = self.eval.violation;
        self.inner_tolerance = (self.inner_tolerance * driver::INNER_TOLERANCE_DECREASE)
            .max(settings.optimality_tolerance);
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
                    let blown = self.damping.failed();
                    for s in self.shift.iter_mut() {
                        *s = (*s * driver::FAILED_STEP_GROWTH).max(floor);
                    }
                    if blown {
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
    fn plan_step(&mut self, settings: &Settings, observer: &dyn Observer) {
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
            self.plan_sqp_step(settings, observer);
            return;
        }
        // Marquardt scaling with a floor, so flat directions still get damped.
        let h = &self.bands.hessian;
        let bs = h.block_size();
        let diag = |row: usize| h.diagonal(row / bs)[(row % bs, row % bs)];
        let floor = self.damping.floor(
            (0..self.layout.paired_variables())
                .map(diag)
                .fold(0.0f64, f64::max),
        );
        for row in 0..self.layout.paired_variables() {
            self.shift[row] = self.damping.shift(diag(row), floor);
        }
        let Some((g_step, s_h_s)) = self.damped_step(floor) else {
            return;
        };
        self.predicted = -2.0 * g_step - s_h_s;
        let relative = self.predicted / (1.0 + self.eval.merit.abs());
        self.damping.predicted(relative);
        observer.iteration(&Iteration {
            instance: self.index,
            iteration: self.iterations,
            merit: self.eval.merit,
            cost: self.eval.cost,
            violation: self.eval.violation,
            damping: self.damping.mu(),
            penalty: self.mult.rho,
            predicted: relative,
            kind: Kind::Batch,
        });
        let hard = self.layout.constraint_count() > 0;
        let feasible = self.feasible(settings);
        let mu = self.damping.mu();
        if StopTest::new(settings).optimal(relative, mu) {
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
        if self.sqp_eligible && relative <= sqp::SWITCH && mu <= driver::NEARLY_UNDAMPED {
            self.start_sqp();
            return;
        }
        if hard && relative <= self.inner_tolerance && mu <= driver::NEARLY_UNDAMPED {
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
    fn judge_trial(&mut self, settings: &Settings, observer: &dyn Observer) {
        if self.use_sqp {
            self.judge_sqp_trial(settings, observer);
            return;
        }
        let actual = self.eval.merit - self.trial_eval.merit;
        let gain = actual / self.predicted;
        if self.trial_eval.merit.is_finite() && self.predicted > 0.0 && gain > driver::ACCEPT_GAIN {
            self.damping.accepted(gain);
            self.adopt_trial();
        } else {
            self.rejected(settings);
        }
    }

    /// The feasibility test at the current point: no hard constraints, or every one of them
    /// (the bounds included) within the constraint tolerance.
    fn feasible(&self, settings: &Settings) -> bool {
        self.layout.constraint_count() == 0
            || (self.mult.bounds_active && StopTest::new(settings).feasible(self.eval.violation))
    }

    /// A rejected step: μ grows (ν doubling), and the same bands give a shorter step; when μ
    /// blows up, no descent even for tiny steps: converged only if the tests passed
    /// ([`StopTest::blown`]).
    fn rejected(&mut self, settings: &Settings) {
        if self.damping.rejected() {
            let status = StopTest::new(settings).blown(&self.damping, self.feasible(settings));
            self.finish(status);
            return;
        }
        self.phase = Phase::Step;
    }

    /// The multipliers of the hard dynamics rows at the current point ([`Solution`]'s
    /// `dynamics_multipliers`): the augmented Lagrangian's first-order estimate `λ + ρc` (its
    /// next update, which makes `g = g_f + Cᵀ(λ + ρc)` the Lagrangian gradient), or under SQP
    /// the adopted `λ⁺`, whose stationarity residual is `−H_L δ` (see `solver/sqp.rs`).
    fn dynamics_multipliers(&self) -> Option<Vec<f64>> {
        let n_eq = self.layout.unactuated.len();
        if !self.layout.hard_dynamics || n_eq == 0 {
            return None;
        }
        let per_knot = self.layout.constraints_per_knot();
        let shift = if self.use_sqp { 0.0 } else { self.mult.rho };
        let c = &self.eval.constraints;
        let evaluated = c.len() == self.mult.lambda.len();
        Some(
            self.mult
                .lambda
                .chunks_exact(per_knot)
                .enumerate()
                .flat_map(|(k, l)| {
                    (0..n_eq).map(move |r| {
                        let ck = if evaluated { c[k * per_knot + r] } else { 0.0 };
                        l[r] + shift * ck
                    })
                })
                .collect(),
        )
    }

    fn into_solution(self) -> Solution {
        let multipliers = self.dynamics_multipliers();
        Solution::from_trajectory(
            &self.problem,
            self.q,
            self.status,
            self.iterations,
            self.outer_iterations,
            multipliers,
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
/// assert!(solution.converged());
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

/// What a batch solve reports while it runs: its progress, and each iteration to an
/// [`Observer`]. The default reports nothing.
#[derive(Clone, Copy, Default)]
pub struct Monitor<'a> {
    /// Receives (instances finished, total instances) after every round.
    pub progress: Option<Progress<'a>>,
    /// Receives every iteration of every instance (instance indices count from the start of
    /// the batch, or of the stream in [`solve_chunked`]).
    pub observer: Option<&'a dyn Observer>,
}

/// Solves a batch of independent instances in lockstep rounds. Invalid instances come back with
/// [`Status::Invalid`] and are not run; the others never see them.
pub fn solve_batch(
    problems: &[Problem],
    settings: &Settings,
    evaluator: &dyn Evaluator,
    progress: Option<Progress<'_>>,
) -> Vec<Solution> {
    let monitor = Monitor {
        progress,
        observer: None,
    };
    solve_batch_with(problems, settings, evaluator, &monitor)
}

/// [`solve_batch`] reporting to `monitor` (see [`Observer`] for an example).
pub fn solve_batch_with(
    problems: &[Problem],
    settings: &Settings,
    evaluator: &dyn Evaluator,
    monitor: &Monitor<'_>,
) -> Vec<Solution> {
    solve_batch_from(problems, settings, evaluator, monitor, &[])
}

/// [`solve_batch_with`] numbering instance i `numbers[i]` for the observer (i where `numbers`
/// is empty).
pub(super) fn solve_batch_from(
    problems: &[Problem],
    settings: &Settings,
    evaluator: &dyn Evaluator,
    monitor: &Monitor<'_>,
    numbers: &[usize],
) -> Vec<Solution> {
    let observer = monitor.observer.unwrap_or(&driver::Quiet);
    let mut invalid: Vec<Option<String>> = problems
        .iter()
        .map(|p| p.validate().err().map(|e| e.to_string()))
        .collect();
    if let Err(e) = settings.validate() {
        let message = e.to_string();
        invalid
            .iter_mut()
            .for_each(|slot| *slot = Some(message.clone()));
    }
    let mut instances: Vec<Instance> = problems
        .iter()
        .enumerate()
        .zip(&invalid)
        .filter(|(_, bad)| bad.is_none())
        .map(|((index, p), _)| {
            Instance::new(
                numbers.get(index).copied().unwrap_or(index),
                p.clone(),
                settings,
                evaluator.supports_sqp(),
                evaluator.speculative_bands(),
            )
        })
        .collect();
    let total = problems.len();
    loop {
        evaluate_phase(&mut instances, Phase::Evaluate, settings, evaluator);
        instances.par_iter_mut().for_each(|s| {
            if matches!(s.phase, Phase::Evaluate | Phase::Step) {
                s.plan_step(settings, observer);
            }
        });
        evaluate_phase(&mut instances, Phase::Trial, settings, evaluator);
        instances.par_iter_mut().for_each(|s| {
            if s.phase == Phase::Trial {
                s.judge_trial(settings, observer);
            }
        });
        let done = instances.iter().filter(|s| s.phase == Phase::Done).count();
        if let Some(report) = monitor.progress {
            report(done + invalid.iter().filter(|b| b.is_some()).count(), total);
        }
        if done == instances.len() {
            break;
        }
    }
    for s in &instances {
        observer.finished(s.index, s.iterations, &s.status);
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

/// One batched evaluation of the instances in `phase` (Gauss–Newton bands, and Newton
/// curvature where the settings and the instance ask for it).
fn evaluate_phase(
    instances: &mut [Instance],
    phase: Phase,
    settings: &Settings,
    evaluator: &dyn Evaluator,
) {
    let mut requests: Vec<Request<'_>> = instances
        .iter_mut()
        .filter(|s| s.phase == phase)
        .map(|s| {
            let newton = settings.second_order && s.newton;
            s.request(newton)
        })
        .collect();
    if !requests.is_empty() {
        evaluator.evaluate(&mut requests);
    }
}
