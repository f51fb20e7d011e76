//! One instance's solver state and its round of the batch loop ([`super`]): the damped step,
//! the trial's acceptance and the multiplier updates (the SQP iteration is in `instance/sqp.rs`).

use super::driver::{self, Damping, Scaling, StopTest};
use super::{Iteration, Kind, Observer, Settings, Solution, Status};
use crate::dynamics::configuration::retract_trajectory;
use crate::eval::{Bands, Evaluation, EvaluationCounts, Layout, Multipliers, Request};
use crate::linalg::FactorError;
use crate::problem::Problem;

mod sqp;

/// Newton evaluations between recomputations of a cached curvature.
const CURVATURE_REFRESH: usize = 10;

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Phase {
    /// Needs a bands evaluation at q.
    Evaluate,
    /// Has bands; will compute a step (possibly again with a larger μ).
    Step,
    /// Has a trial point waiting for its merit.
    Trial,
    Done,
}

/// One instance's solver state.
pub(super) struct Instance {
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
    /// Speculative bands at the trial point (see [`crate::eval::Evaluator::speculative_bands`]): an accepted
    /// step adopts them instead of evaluating its new point again. `None` when not used.
    trial_bands: Option<Bands>,
    /// The multipliers a trial point is evaluated with: the ones it would adopt (λ⁺ for SQP).
    trial_mult: Multipliers,
    /// Whether the pending trial evaluation fills `trial_bands`.
    trial_has_bands: bool,
    /// The instance's index in its batch (for observers).
    pub(super) index: usize,
    /// Levenberg-Marquardt damping.
    damping: Damping,
    /// How the damping is scaled ([`Scaling::for_rows`]).
    scaling: Scaling,
    predicted: f64,
    inner_tolerance: f64,
    last_violation: f64,
    pub(super) iterations: usize,
    outer_iterations: usize,
    /// Newton bands evaluations so far (for the curvature-cache refresh schedule).
    newton_evaluations: usize,
    /// Whether steps use the second-order Hessian (switched on once Gauss-Newton has brought
    /// the first inner problem near its minimum, where Newton converges quadratically).
    pub(super) newton: bool,
    pub(super) phase: Phase,
    pub(super) status: Status,
    /// Whether this instance runs the SQP iteration, and its state.
    use_sqp: bool,
    sqp_eligible: bool,
    sqp: sqp::SqpState,
    /// Whether SQP may take over (again, after a recovery).
    sqp_allowed: bool,
    /// The augmented Lagrangian's ρ when SQP took over.
    al_rho: f64,
    /// Recoveries from stalls so far ([`Instance::recover`]).
    recoveries: usize,
    /// Knot evaluations asked of the evaluator so far, by where they ran.
    evaluations: EvaluationCounts,
}

/// The most stalls an instance recovers from.
const MAX_RECOVERIES: usize = 3;

/// A recovery's cut of the penalty.
const RECOVERY_PENALTY_CUT: f64 = 1e-2;

/// The smallest penalty a recovery sets (the least `initial_penalty` a file may ask for).
const LEAST_RECOVERY_PENALTY: f64 = 1e-8;

/// The initial penalty ρ₀ makes the penalty `ρ₀ Σ c²` at the start this many times the cost
/// (when that is below [`Settings::initial_penalty`]), see [`initial_penalty`].
const PENALTY_BALANCE: f64 = 3000.0;

/// As the bounds join, ρ makes the excess `ρ Σ max(0, c)²` (with the equality rows' `ρ Σ c²`)
/// at most the cost ([`Instance::joining_penalty`]). Not [`PENALTY_BALANCE`]: the start's guess
/// is a line through the pins whose cost means little, while the join's point is the optimum
/// without the bounds, whose cost the path into the bounds should weigh as much as the excess.
const JOIN_BALANCE: f64 = 1.0;

/// ρ₀ never falls below this fraction of [`Settings::initial_penalty`].
const LEAST_INITIAL_PENALTY: f64 = 1e-5;

/// What the solve starts from, read off one evaluation at the guess.
struct Start {
    /// The first penalty ρ₀.
    rho: f64,
    /// Whether the guess meets the hard rows (within the constraint tolerance).
    feasible: bool,
}

/// The start at `q`. The first penalty is [`Settings::initial_penalty`], lowered where the
/// starting guess violates the hard equality rows so much that `ρ Σ c²` would dwarf the cost,
/// to `PENALTY_BALANCE · f₀ / Σ c₀²` (f₀, c₀ at the guess). A penalty that large at the start
/// makes the first steps restore feasibility alone, along whatever path is nearest: the acrobot
/// swung up from the straight-line guess stalled in an infeasible valley with ρ₀ = 100 and
/// needed `initial_penalty = 1` in its file; with the balance it converges by default, and the
/// zoo converges two more starts (`docs/benchmarks.md`). Bounds join later, so only equality
/// rows count.
fn start(problem: &Problem, layout: &Layout, q: &[f64], settings: &Settings) -> Start {
    let cap = settings.initial_penalty;
    if layout.constraint_count() == 0 {
        return Start {
            rho: cap,
            feasible: true,
        };
    }
    let at = unit_penalty_evaluation(problem, layout, q);
    let feasible = at.violation <= settings.constraint_tolerance;
    // With ρ = 1 and no multipliers the equality rows' part of the merit is Σ c².
    Start {
        rho: balanced_penalty(PENALTY_BALANCE * at.cost, at.penalty, cap),
        feasible,
    }
}

/// The evaluation at `q` with ρ = 1, no multipliers and the bounds active (merit only).
fn unit_penalty_evaluation(problem: &Problem, layout: &Layout, q: &[f64]) -> Evaluation {
    let mut at = Evaluation::default();
    crate::eval::cpu::evaluate_instance(
        problem,
        layout,
        q,
        &Multipliers::new(layout, 1.0),
        None,
        false,
        &mut at,
        &mut crate::eval::cpu::Scratch::new(problem),
    );
    at
}

/// `weight / squares` within `[LEAST_INITIAL_PENALTY · cap, cap]` (`cap` where the squares are
/// zero or either is not finite).
fn balanced_penalty(weight: f64, squares: f64, cap: f64) -> f64 {
    if squares > 0.0 && squares.is_finite() && weight.is_finite() {
        (weight / squares).clamp(LEAST_INITIAL_PENALTY * cap, cap)
    } else {
        cap
    }
}

impl Instance {
    pub(super) fn new(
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
        let scaling = Scaling::for_rows(layout.constraint_count());
        let start = start(&problem, &layout, &q, settings);
        let rho = start.rho;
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
        let mut instance = Instance {
            use_sqp: false,
            sqp_allowed: sqp_eligible,
            al_rho: rho,
            recoveries: 0,
            evaluations: EvaluationCounts::default(),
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
            damping: Damping::new(scaling.rule(settings.initial_damping)),
            scaling,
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
        };
        if sqp_eligible && start.feasible {
            // A feasible guess tries SQP first ([`sqp::Probe`]).
            instance.start_sqp();
            instance.sqp.probe = sqp::Probe::Estimate;
        }
        instance
    }

    pub(super) fn request(&mut self, second_order: bool) -> Request<'_> {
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
    pub(super) fn trial_request(&mut self, second_order: bool) -> Request<'_> {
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

    /// Counts the request just evaluated (the one [`Instance::request`] made in this phase):
    /// its T − 1 knots, on the device its evaluation reports.
    pub(super) fn count_evaluation(&mut self) {
        let out = match self.phase {
            Phase::Trial => &self.trial_eval,
            _ => &self.eval,
        };
        let knots = self.layout.horizon.saturating_sub(1) as u64;
        self.evaluations.add(out.device, knots);
    }

    /// Moves to the trial point; with speculative bands there, they and its evaluation become
    /// the current ones and the next phase is a step, otherwise a bands evaluation.
    pub(super) fn adopt_trial(&mut self) {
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

    pub(super) fn finish(&mut self, status: Status) {
        self.status = status;
        self.phase = Phase::Done;
    }

    /// Moves the multipliers; returns false when the penalty cannot grow any more.
    pub(super) fn update_multipliers(&mut self, settings: &Settings) {
        let per_knot = self.layout.constraints_per_knot();
        let n_eq = self.layout.equality_rows_per_knot();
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
            self.mult.rho = self.mult.rho.min(self.joining_penalty());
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

    /// The penalty as the bounds join: the start's balance ([`start`]) at the current point,
    /// the bound rows' excess `Σ max(0, c)²` counted with the equality rows' `Σ c²`. The first
    /// inner solve ran without the bounds, so its answer may exceed them by far: the double
    /// pendulum swung up from rest exceeded its 10 N·m by 51 N·m there, and with the start's
    /// ρ = 100 the merit (1.7e6 against a cost of 1.2e3) pushed the path onto the bounds
    /// along the nearest way, which ended at `max_iterations` with cost 4.4e4 and violation
    /// 1.6 (IPOPT: 1.9e3).
    fn joining_penalty(&self) -> f64 {
        let at = unit_penalty_evaluation(&self.problem, &self.layout, &self.q);
        let per_knot = self.layout.constraints_per_knot().max(1);
        let n_eq = self.layout.equality_rows_per_knot();
        let excess: f64 = at
            .constraints
            .iter()
            .enumerate()
            .filter(|(i, _)| i % per_knot >= n_eq)
            .map(|(_, c)| c.max(0.0).powi(2))
            .sum();
        balanced_penalty(JOIN_BALANCE * at.cost, at.penalty + excess, self.mult.rho)
    }

    /// Factors `H + diag(shift)` (growing μ and the shift tenfold until it is positive
    /// definite), then solves for the step `δ = −(H + shift)⁻¹ g`. Returns
    /// `(gᵀδ, δᵀHδ)`, or `None` when no damping makes it factor (a stall: [`Instance::stall`]).
    pub(super) fn damped_step(&mut self, floor: f64, settings: &Settings) -> Option<(f64, f64)> {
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
                        self.stall(settings);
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
    pub(super) fn plan_step(&mut self, settings: &Settings, observer: &dyn Observer) {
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
        // Marquardt's or Levenberg's scaling ([`Scaling`]), with a floor, so flat directions
        // still get damped.
        let h = &self.bands.hessian;
        let bs = h.block_size();
        let rows = self.layout.paired_variables();
        let diag = |row: usize| h.diagonal(row / bs)[(row % bs, row % bs)];
        let floor = self
            .damping
            .floor((0..rows).map(diag).fold(0.0f64, f64::max));
        let mean = (0..rows).map(diag).sum::<f64>() / rows.max(1) as f64;
        for row in 0..rows {
            let scale = match self.scaling {
                Scaling::Marquardt => diag(row),
                Scaling::Levenberg => mean,
            };
            self.shift[row] = self.damping.shift(scale, floor);
        }
        let Some((g_step, s_h_s)) = self.damped_step(floor, settings) else {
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
        // Rows that are not in the merit yet (hard bounds before they join) do not make this a
        // constrained step: the first inner solve of a problem whose only hard rows are bounds
        // is unconstrained, and gets Newton's endgame like one (before, it stayed Gauss-Newton
        // and the arm7 reach under effort bounds crept to `max_iterations`).
        let hard = self.rows_in_merit();
        let feasible = self.feasible(settings);
        let mu = self.damping.mu();
        if StopTest::new(settings).optimal(relative, mu) {
            if feasible {
                self.finish(Status::Converged);
            } else if self.mult.rho >= settings.max_penalty {
                self.stall(settings);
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
        retract_trajectory(&self.problem.model, &self.q, &self.step, &mut self.trial);
        self.phase = Phase::Trial;
    }

    /// After the trial merit: accept or reject (gain ratio) and adapt μ.
    pub(super) fn judge_trial(&mut self, settings: &Settings, observer: &dyn Observer) {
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

    /// A stall at an infeasible point (the damping blew up, or the penalty reached its largest
    /// value) is a local minimum of the penalized violation, typically because the penalty
    /// swamped the cost far from feasibility (the acrobot swing-up from the straight line with
    /// ρ = 100 stalls at violation 15). Restarts the augmented Lagrangian from the current point
    /// with ρ cut a hundredfold, zero multipliers and fresh damping, SQP allowed again, so the
    /// cost can shape the path out of that valley. Returns false (the caller finishes the
    /// instance) at a feasible point, without hard rows, or after [`MAX_RECOVERIES`].
    fn recover(&mut self, settings: &Settings) -> bool {
        if self.recoveries >= MAX_RECOVERIES
            || self.layout.constraint_count() == 0
            || self.feasible(settings)
        {
            return false;
        }
        self.recoveries += 1;
        let rho = if self.use_sqp {
            self.al_rho
        } else {
            self.mult.rho
        };
        self.restart_lagrangian(
            (rho * RECOVERY_PENALTY_CUT).max(LEAST_RECOVERY_PENALTY),
            settings,
        );
        self.outer_iterations += 1;
        true
    }

    /// The augmented Lagrangian from the current point as at a fresh start: penalty `rho`,
    /// zero multipliers, fresh damping and inner tolerance, Gauss-Newton, SQP allowed again.
    pub(super) fn restart_lagrangian(&mut self, rho: f64, settings: &Settings) {
        self.mult = Multipliers {
            bounds_active: self.mult.bounds_active,
            ..Multipliers::new(&self.layout, rho)
        };
        self.use_sqp = false;
        self.sqp_eligible = self.sqp_allowed;
        self.newton = false;
        self.damping = Damping::new(self.scaling.rule(settings.initial_damping));
        self.inner_tolerance = settings.inner_tolerance;
        self.last_violation = f64::INFINITY;
        self.phase = Phase::Evaluate;
    }

    /// An infeasible stall: a recovery ([`Instance::recover`]) if one is left, otherwise the
    /// instance ends `Stalled`.
    fn stall(&mut self, settings: &Settings) {
        if !self.recover(settings) {
            self.finish(Status::Stalled);
        }
    }

    /// Whether hard rows take part in the merit now: the equality rows always, the bound rows
    /// once they joined ([`Multipliers::bounds_active`]).
    fn rows_in_merit(&self) -> bool {
        let equalities = self.layout.hard_dynamics && !self.layout.unactuated.is_empty();
        equalities || (self.layout.hard_bounds && self.mult.bounds_active)
    }

    /// The feasibility test at the current point: no hard constraints, or every one of them
    /// (the bounds included) within the constraint tolerance.
    pub(super) fn feasible(&self, settings: &Settings) -> bool {
        self.layout.constraint_count() == 0
            || (self.mult.bounds_active && StopTest::new(settings).feasible(self.eval.violation))
    }

    /// A rejected step: μ grows (ν doubling), and the same bands give a shorter step; when μ
    /// blows up, no descent even for tiny steps: converged only if the tests passed
    /// ([`StopTest::blown`]).
    pub(super) fn rejected(&mut self, settings: &Settings) {
        if self.damping.rejected() {
            let status = StopTest::new(settings).blown(&self.damping, self.feasible(settings));
            match status {
                Status::Stalled => self.stall(settings),
                status => self.finish(status),
            }
            return;
        }
        self.phase = Phase::Step;
    }

    /// The multipliers of the hard dynamics rows at the current point ([`Solution`]'s
    /// `dynamics_multipliers`): the augmented Lagrangian's first-order estimate `λ + ρc` (its
    /// next update, which makes `g = g_f + Cᵀ(λ + ρc)` the Lagrangian gradient), or under SQP
    /// the adopted `λ⁺`, whose stationarity residual is `−H_L δ` (see `solver/instance/sqp.rs`).
    pub(super) fn dynamics_multipliers(&self) -> Option<Vec<f64>> {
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

    pub(super) fn into_solution(self) -> Solution {
        let multipliers = self.dynamics_multipliers();
        Solution {
            evaluations: self.evaluations,
            ..Solution::from_trajectory(
                &self.problem,
                self.q,
                self.status,
                self.iterations,
                self.outer_iterations,
                multipliers,
            )
        }
    }
}
