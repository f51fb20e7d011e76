//! The one Levenberg-Marquardt iteration: the damping rule, the gain-ratio acceptance, the
//! stopping tests and the [`Status`] they give, and the observers that watch it.
//!
//! A damped Gauss-Newton step solves `(H + μ D) δ = −g` with Marquardt's scaling `D = diag(H)`
//! (floored, so flat directions are damped too), or, for problems without hard rows,
//! Levenberg's `D = d̄ I` with `d̄` the mean of `diag(H)` ([`Scaling`]), and is judged by its gain
//! ratio
//!
//! ```text
//!     ϱ = (Φ(x) − Φ(x + δ)) / (−2 gᵀδ − δᵀ H δ)
//! ```
//!
//! accepted when `ϱ >` [`ACCEPT_GAIN`]; then `μ ← μ · max(1/3, 1 − (2ϱ − 1)³)`, `ν ← 2`, and on a
//! rejection `μ ← μ ν`, `ν ← 2ν` (Nielsen's update: Madsen, Nielsen & Tingleff, "Methods for
//! non-linear least squares problems", 2004, §3.2, eq. 3.16). A constrained problem's inner
//! solves end when a nearly undamped step predicts less than the inner tolerance; the
//! multipliers then move and the penalty ρ grows unless the violation fell enough (Nocedal &
//! Wright, *Numerical Optimization*, Alg. 17.4).
//!
//! [`Damping`] and [`StopTest`] are those rules as values: the batch solver's lockstep state
//! machine (`solver/instance.rs`, `solver/instance/sqp.rs`) calls them between its batched evaluations; the
//! sequential loops (the robust solve, the contact stages) implement [`DampedProblem`] and are
//! run by [`run`]. `Converged` always means both documented tests passed: the predicted
//! relative decrease of a nearly undamped step was within the optimality tolerance (or within
//! the merit's rounding, [`ROUNDING`], where the tolerance asks for less than rounding can
//! show) and the violation within the constraint tolerance.

pub use super::observer::{Iteration, Kind, Observer, Quiet, Trial};
use super::Status;

/// Least gain ratio of an accepted step (MNT §3.2 accept at ϱ > 0; a small positive threshold
/// keeps steps whose decrease is rounding from being accepted).
pub const ACCEPT_GAIN: f64 = 1e-4;

/// Nielsen's update (MNT eq. 3.16): an accepted step shrinks μ by at most this factor.
pub const LEAST_SHRINK: f64 = 1.0 / 3.0;

/// Nielsen's ν after an accepted step; each rejection multiplies μ by ν and doubles ν.
pub const INITIAL_NU: f64 = 2.0;

/// Factor μ (and the shift) grows by when the damped matrix does not factor, or when a step
/// predicts an increase beyond rounding (the linearization is ill-conditioned there).
pub const FAILED_STEP_GROWTH: f64 = 10.0;

/// Least diagonal entry the Marquardt shift scales: a zero diagonal (a variable no term
/// touches) still gets a positive shift, so the damped matrix factors.
pub const TINY_DIAGONAL: f64 = 1e-300;

/// Damping at or below which a step is close enough to the Gauss-Newton step that its
/// predicted decrease measures stationarity (the optimality test).
pub const UNDAMPED: f64 = 1.0;

/// Damping at or below which a constrained problem's inner solve may end at the inner
/// tolerance (a step damped more than this predicts too little to say the inner problem is
/// solved).
pub const NEARLY_UNDAMPED: f64 = 1e-2;

/// The violation must fall to this fraction of its value at the last multiplier update, or ρ
/// grows (N&W Alg. 17.4 asks for a decrease; 4× is the classic choice of LANCELOT).
pub const VIOLATION_DECREASE: f64 = 0.25;

/// The inner tolerance shrinks by this factor per multiplier update, down to the optimality
/// tolerance (N&W Alg. 17.4: ω_k ← ω_k / μ_k, here a fixed factor).
pub const INNER_TOLERANCE_DECREASE: f64 = 0.1;

/// Relative changes of the merit below this are rounding (it is a sum over the knots): a
/// prediction this small is as stationary as floating point can show.
pub const ROUNDING: f64 = 1e-13;

/// The floor of the Marquardt diagonal relative to its largest entry, in the batch and robust
/// solvers (contact stages: 1e-9, see `contact/solve.rs`).
pub const RELATIVE_FLOOR: f64 = 1e-10;

/// Marquardt's shift of one diagonal entry `d` for damping μ, `μ max(d, floor)` (MNT eq. 3.14
/// with the diagonal scaling of Marquardt 1963; the floor damps flat directions too).
pub fn marquardt_shift(mu: f64, d: f64, floor: f64) -> f64 {
    mu * d.max(floor).max(TINY_DIAGONAL)
}

/// One solver's damping constants. They differ between the solvers because unifying them would
/// change their optima (each was tuned on its own problems); the rule is the same.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampingRule {
    /// μ of the first step.
    pub initial: f64,
    /// Least μ an accepted step may reach.
    pub least: f64,
    /// The floor of the Marquardt diagonal, relative to its largest entry.
    pub relative_floor: f64,
    /// μ above which rejected steps give up: no descent even for tiny steps.
    pub blow_up: f64,
    /// μ above which a matrix that does not factor gives up.
    pub failed_blow_up: f64,
}

impl DampingRule {
    /// The batch solver's rule (and the robust solve's): floor 1e-10 of the largest diagonal,
    /// μ never below 10⁻⁶ × the initial damping, rejections give up past 1e16, a matrix that
    /// does not factor past 1e20.
    pub fn batch(initial_damping: f64) -> Self {
        DampingRule {
            initial: initial_damping,
            least: initial_damping * 1e-6,
            relative_floor: RELATIVE_FLOOR,
            blow_up: 1e16,
            failed_blow_up: 1e20,
        }
    }

    /// The batch solver's rule for a problem without hard rows (its steps are scaled by
    /// [`Scaling::Levenberg`]): as [`DampingRule::batch`], but μ may fall to 10⁻⁸ × the
    /// initial damping. The smooth motions such a problem converges along have curvatures
    /// 10⁻⁸ to 10⁻¹⁰ of the mean diagonal (the finite differences' 1/Δt⁴ stiffness dominates
    /// it), so a floor of 10⁻¹⁰ kept the endgame linear: the arm7 reach with effort only
    /// crept at μ = 10⁻¹⁰ with predictions falling fivefold per 500 iterations, and ended
    /// quadratically once μ could reach 10⁻¹⁴.
    pub fn unconstrained(initial_damping: f64) -> Self {
        DampingRule {
            least: initial_damping * 1e-8,
            ..DampingRule::batch(initial_damping)
        }
    }
}

/// How the damping term `μ D` of a step is scaled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scaling {
    /// `D = diag(H)` (Marquardt 1963): invariant to the variables' units. The batch solver's
    /// choice with hard rows, where the penalty's `ρ CᵀC` makes the diagonal's entries differ
    /// by orders of magnitude between the rows a constraint touches and the others.
    Marquardt,
    /// `D = d̄ I`, `d̄` the mean of `diag(H)` (Levenberg 1944): a trust region in configuration
    /// space, where the models' nonlinearity lives (sin and cos of the joint angles, on the
    /// same scale for every joint and knot). Without hard rows the diagonal is dominated by
    /// the finite differences' stiffness `(M/Δt²)²`, which is exactly linear and largest on
    /// the heaviest joints, so Marquardt's scaling damped most the joints that must move most:
    /// a five-link chain raised through 90° stopped at `max_iterations` at cost 0.78 with it,
    /// and converges in 83 iterations to 0.135 with this one (`benches/zoo`, `docs/benchmarks.md`).
    Levenberg,
}

impl Scaling {
    /// The scaling of a problem with `hard_rows` hard constraint rows.
    pub fn for_rows(hard_rows: usize) -> Self {
        if hard_rows == 0 {
            Scaling::Levenberg
        } else {
            Scaling::Marquardt
        }
    }

    /// The damping rule that goes with this scaling.
    pub fn rule(self, initial_damping: f64) -> DampingRule {
        match self {
            Scaling::Marquardt => DampingRule::batch(initial_damping),
            Scaling::Levenberg => DampingRule::unconstrained(initial_damping),
        }
    }
}

/// Levenberg-Marquardt damping μ with Nielsen's growth factor ν.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Damping {
    mu: f64,
    nu: f64,
    rule: DampingRule,
    /// The relative prediction of the last step taken with μ ≤ [`UNDAMPED`] (∞ before one).
    last_undamped: f64,
}

impl Damping {
    /// The initial damping of `rule`.
    pub fn new(rule: DampingRule) -> Self {
        Damping {
            mu: rule.initial,
            nu: INITIAL_NU,
            rule,
            last_undamped: f64::INFINITY,
        }
    }

    /// The current μ.
    pub fn mu(&self) -> f64 {
        self.mu
    }

    /// An accepted step with gain ratio `gain`: μ shrinks by Nielsen's rule.
    pub fn accepted(&mut self, gain: f64) {
        let factor = 1.0 - (2.0 * gain - 1.0).powi(3);
        self.mu = (self.mu * factor.max(LEAST_SHRINK)).max(self.rule.least);
        self.nu = INITIAL_NU;
    }

    /// A rejected step: μ grows by ν, ν doubles. Returns whether μ blew up.
    pub fn rejected(&mut self) -> bool {
        self.mu *= self.nu;
        self.nu *= 2.0;
        self.mu > self.rule.blow_up
    }

    /// A damped matrix that did not factor (or a step predicting an increase beyond rounding):
    /// μ grows tenfold. Returns whether μ blew up (past the rule's `failed_blow_up`).
    pub fn failed(&mut self) -> bool {
        self.mu *= FAILED_STEP_GROWTH;
        self.mu > self.rule.failed_blow_up
    }

    /// The floor of the Marquardt diagonal for a matrix whose largest diagonal entry is
    /// `largest`.
    pub fn floor(&self, largest: f64) -> f64 {
        largest * self.rule.relative_floor
    }

    /// Marquardt's shift of one diagonal entry ([`marquardt_shift`]).
    pub fn shift(&self, diagonal: f64, floor: f64) -> f64 {
        marquardt_shift(self.mu, diagonal, floor)
    }

    /// Records the relative predicted decrease of a step taken with the current μ (for the
    /// verdict of a blow-up, [`StopTest::blown`]).
    pub fn predicted(&mut self, relative: f64) {
        if self.mu <= UNDAMPED {
            self.last_undamped = relative;
        }
    }

    /// The relative prediction of the last step taken with μ ≤ [`UNDAMPED`].
    pub fn last_undamped(&self) -> f64 {
        self.last_undamped
    }
}

/// The stopping tests of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopTest {
    /// Largest relative predicted decrease of a stationary point.
    pub optimality_tolerance: f64,
    /// Largest violation of a feasible point.
    pub constraint_tolerance: f64,
}

impl StopTest {
    /// The tests of `settings`.
    pub fn new(settings: &crate::settings::Settings) -> Self {
        StopTest {
            optimality_tolerance: settings.optimality_tolerance,
            constraint_tolerance: settings.constraint_tolerance,
        }
    }

    /// The optimality test: a step with μ ≤ [`UNDAMPED`] predicting at most the tolerance.
    pub fn optimal(&self, relative: f64, mu: f64) -> bool {
        relative <= self.optimality_tolerance && mu <= UNDAMPED
    }

    /// The feasibility test.
    pub fn feasible(&self, violation: f64) -> bool {
        violation <= self.constraint_tolerance
    }

    /// The status when the damping blew up on rejected steps: `Converged` only when the point
    /// is feasible and the last nearly undamped step predicted no more than the tolerance or
    /// rounding ([`ROUNDING`]: a tolerance below rounding cannot be met, and no step can
    /// improve on such a point); otherwise `Stalled`.
    pub fn blown(&self, damping: &Damping, feasible: bool) -> Status {
        let last = damping.last_undamped();
        if feasible && last <= self.optimality_tolerance.max(ROUNDING) {
            Status::Converged
        } else {
            Status::Stalled
        }
    }
}

/// The merit, cost and violation at a linearization point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Point {
    /// The merit the steps decrease.
    pub merit: f64,
    /// The soft cost.
    pub cost: f64,
    /// The largest hard-constraint violation (0 without constraints).
    pub violation: f64,
    /// What the solver alone reports ([`Kind`]).
    pub kind: Kind,
}

/// A problem a sequential Levenberg-Marquardt loop ([`run`]) can solve: the solver variant
/// says how to linearize and solve one damped step; the driver owns damping, acceptance and
/// stopping.
pub trait DampedProblem {
    /// Why a linearization or a step could not be computed.
    type Error;
    /// Linearizes at the current point.
    fn linearize(&mut self) -> Result<Point, Self::Error>;
    /// Solves the step damped by μ at the last linearization; its predicted merit decrease,
    /// or `None` when the damped matrix does not factor (or the step is not finite).
    fn step(&mut self, mu: f64) -> Result<Option<f64>, Self::Error>;
    /// The merit at the current point plus the last step; `None` where it cannot be evaluated.
    fn trial_merit(&mut self) -> Option<f64>;
    /// Moves to the trial point.
    fn accept(&mut self);
    /// Whether hard constraints are left to the augmented Lagrangian (then the driver moves the
    /// multipliers and the penalty).
    fn constrained(&self) -> bool {
        false
    }
    /// λ ← λ + ρ c at the last linearization.
    fn update_multipliers(&mut self) {}
    /// The penalty ρ (0 without constraints).
    fn penalty(&self) -> f64 {
        0.0
    }
    /// Sets the penalty ρ.
    fn set_penalty(&mut self, _rho: f64) {}
}

/// What counts as one iteration against [`LoopRule::max_iterations`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Counting {
    /// Every step (every linear solve), accepted or not: the batch and robust solvers.
    Steps,
    /// Every linearization, with up to [`LoopRule::tries`] steps each: the contact stages.
    Linearizations,
}

/// What a step whose predicted relative decrease is within the tolerance does while μ >
/// [`UNDAMPED`] (too damped for the optimality test).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SmallStep {
    /// Tries it like any other step (the robust solve).
    Try,
    /// Counts it as rejected: μ grows without a trial (the contact stages).
    Reject,
}

/// The per-solver parts of [`run`]'s loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopRule {
    /// The damping constants.
    pub damping: DampingRule,
    /// The stopping tests.
    pub stop: StopTest,
    /// Iteration budget ([`Counting`] says what an iteration is).
    pub max_iterations: usize,
    /// What counts as an iteration.
    pub counting: Counting,
    /// Steps tried at one linearization before the solve stalls (`usize::MAX`: no limit).
    pub tries: usize,
    /// The relative prediction is `predicted / (merit_offset + |Φ|)`: 1 for a merit that may
    /// reach 0 (relative to 1 + Φ), 0 for a prediction relative to Φ itself.
    pub merit_offset: f64,
    /// A relative prediction below `−uphill` (an increase beyond rounding) is a failed step
    /// (μ grows tenfold); `f64::INFINITY`: every prediction below the tolerance is small.
    pub uphill: f64,
    /// A failed step (no factorization) grows μ tenfold ([`Damping::failed`]) when true, by
    /// Nielsen's rejection ([`Damping::rejected`]) when false.
    pub failed_tenfold: bool,
    /// What a small prediction does while μ > [`UNDAMPED`].
    pub small_step: SmallStep,
    /// The augmented Lagrangian's inner tolerance (first), penalty growth and largest penalty.
    pub inner_tolerance: f64,
    /// Factor ρ grows by when the violation did not fall enough.
    pub penalty_growth: f64,
    /// Largest ρ.
    pub max_penalty: f64,
}

impl LoopRule {
    /// The robust solve's loop with `settings`.
    pub fn robust(settings: &crate::settings::Settings) -> Self {
        LoopRule {
            damping: DampingRule {
                // The tenfold growth of a failed step gives up at the rejection limit.
                failed_blow_up: 1e16,
                ..DampingRule::batch(settings.initial_damping)
            },
            stop: StopTest::new(settings),
            max_iterations: settings.max_iterations,
            counting: Counting::Steps,
            tries: usize::MAX,
            merit_offset: 1.0,
            uphill: settings.optimality_tolerance,
            failed_tenfold: true,
            small_step: SmallStep::Try,
            inner_tolerance: settings.inner_tolerance,
            penalty_growth: settings.penalty_growth,
            max_penalty: settings.max_penalty,
        }
    }
}

/// How [`run`] ended: the status (or the error of a linearization or step), and the counts.
#[derive(Debug)]
pub struct Outcome<E> {
    /// The status, or why a linearization or a step could not be computed.
    pub status: Result<Status, E>,
    /// Iterations ([`Counting`]).
    pub iterations: usize,
    /// Multiplier updates.
    pub outer_iterations: usize,
    /// The last linearization point (default before the first).
    pub point: Point,
    /// The damping at the end.
    pub damping: Damping,
}

/// Runs the Levenberg-Marquardt loop on `problem` (module doc), reporting each iteration to
/// `observer` as instance `instance`.
pub fn run<P: DampedProblem>(
    problem: &mut P,
    rule: &LoopRule,
    observer: &dyn Observer,
    instance: usize,
) -> Outcome<P::Error> {
    let mut out = Outcome {
        status: Ok(Status::MaxIterations),
        iterations: 0,
        outer_iterations: 0,
        point: Point::default(),
        damping: Damping::new(rule.damping),
    };
    out.status = drive(problem, rule, observer, instance, &mut out);
    if let Ok(status) = &out.status {
        observer.finished(instance, out.iterations, status);
    }
    out
}

fn drive<P: DampedProblem>(
    problem: &mut P,
    rule: &LoopRule,
    observer: &dyn Observer,
    instance: usize,
    out: &mut Outcome<P::Error>,
) -> Result<Status, P::Error> {
    let stop = &rule.stop;
    let hard = problem.constrained();
    let mut inner_tolerance = rule.inner_tolerance;
    let mut last_violation = f64::INFINITY;
    let observe = |point: &Point, iteration, damping: &Damping, penalty, relative| {
        observer.iteration(&Iteration {
            instance,
            iteration,
            merit: point.merit,
            cost: point.cost,
            violation: point.violation,
            damping: damping.mu(),
            penalty,
            predicted: relative,
            kind: point.kind,
        })
    };
    'linearize: loop {
        if rule.counting == Counting::Linearizations {
            if out.iterations >= rule.max_iterations {
                return Ok(Status::MaxIterations);
            }
            out.iterations += 1;
        }
        let point = problem.linearize()?;
        out.point = point;
        let feasible = !hard || stop.feasible(point.violation);
        let damping = &mut out.damping;
        let mut relative = f64::NAN;
        // Observed once per linearization when linearizations are the iterations.
        let per_linearization = rule.counting == Counting::Linearizations;
        let status = 'tries: {
            for _ in 0..rule.tries {
                if rule.counting == Counting::Steps {
                    if out.iterations >= rule.max_iterations {
                        return Ok(Status::MaxIterations);
                    }
                    out.iterations += 1;
                }
                let predicted = problem.step(damping.mu())?;
                relative =
                    predicted.map_or(f64::NAN, |p| p / (rule.merit_offset + point.merit.abs()));
                if !per_linearization {
                    observe(&point, out.iterations, damping, problem.penalty(), relative);
                }
                // A failed factorization, or a model predicting an increase (rounding in an
                // ill-conditioned linearization): damp more.
                if relative.is_nan() || relative < -rule.uphill {
                    let blown = if rule.failed_tenfold {
                        damping.failed()
                    } else {
                        damping.rejected()
                    };
                    if blown {
                        break 'tries Some(Status::Stalled);
                    }
                    continue;
                }
                let predicted = predicted.unwrap_or(0.0).max(0.0);
                relative = relative.max(0.0);
                damping.predicted(relative);
                let optimal = stop.optimal(relative, damping.mu());
                let inner_done = optimal
                    || hard && relative <= inner_tolerance && damping.mu() <= NEARLY_UNDAMPED;
                if inner_done {
                    if feasible && relative <= stop.optimality_tolerance {
                        break 'tries Some(Status::Converged);
                    }
                    if !feasible && problem.penalty() >= rule.max_penalty {
                        break 'tries Some(Status::Stalled);
                    }
                    problem.update_multipliers();
                    if point.violation > VIOLATION_DECREASE * last_violation {
                        let rho = problem.penalty() * rule.penalty_growth;
                        problem.set_penalty(rho.min(rule.max_penalty));
                    }
                    last_violation = point.violation;
                    inner_tolerance =
                        (inner_tolerance * INNER_TOLERANCE_DECREASE).max(stop.optimality_tolerance);
                    out.outer_iterations += 1;
                    if per_linearization {
                        observe(&point, out.iterations, damping, problem.penalty(), relative);
                    }
                    continue 'linearize;
                }
                let small = relative <= stop.optimality_tolerance;
                if !(small && rule.small_step == SmallStep::Reject) {
                    let gain = problem
                        .trial_merit()
                        .map_or(f64::NEG_INFINITY, |trial| (point.merit - trial) / predicted);
                    if predicted > 0.0 && gain > ACCEPT_GAIN {
                        problem.accept();
                        damping.accepted(gain);
                        if per_linearization {
                            observe(&point, out.iterations, damping, problem.penalty(), relative);
                        }
                        continue 'linearize;
                    }
                }
                if damping.rejected() {
                    break 'tries Some(stop.blown(damping, feasible));
                }
            }
            None
        };
        if per_linearization {
            observe(&point, out.iterations, damping, problem.penalty(), relative);
        }
        // Out of tries at one point: no step made progress.
        return Ok(status.unwrap_or(Status::Stalled));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Φ(x) = (x − 1)² + ε sin(x/ε)-like noise: a quadratic whose trial merits, near its
    /// minimum, carry a rounding-sized error that rejects every step, so the damping blows up.
    struct Noisy {
        x: f64,
        trial: f64,
        /// Added to every trial merit: a trial never looks better than the current point.
        noise: f64,
    }

    impl DampedProblem for Noisy {
        type Error = ();
        fn linearize(&mut self) -> Result<Point, ()> {
            Ok(Point {
                merit: (self.x - 1.0).powi(2),
                ..Point::default()
            })
        }
        fn step(&mut self, mu: f64) -> Result<Option<f64>, ()> {
            // H = 1 (half-Hessian of (x−1)²), g = x − 1: δ = −g/(1 + μ).
            let g = self.x - 1.0;
            let d = -g / (1.0 + mu);
            self.trial = self.x + d;
            Ok(Some(-2.0 * g * d - d * d))
        }
        fn trial_merit(&mut self) -> Option<f64> {
            Some((self.trial - 1.0).powi(2) + self.noise)
        }
        fn accept(&mut self) {
            self.x = self.trial;
        }
    }

    fn rule(tol: f64) -> LoopRule {
        let settings = crate::settings::Settings {
            optimality_tolerance: tol,
            ..Default::default()
        };
        LoopRule::robust(&settings)
    }

    #[test]
    fn a_blown_damping_far_from_the_minimum_stalls() {
        // The old rule called every feasible blow-up converged: here the undamped step still
        // predicts a relative decrease of ~0.2, far above any tolerance.
        let mut p = Noisy {
            x: 1.5,
            trial: 0.0,
            noise: 1.0,
        };
        let out = run(&mut p, &rule(1e-12), &Quiet, 0);
        assert_eq!(out.status, Ok(Status::Stalled));
        assert!(out.damping.mu() > 1e16);
    }

    #[test]
    fn a_blown_damping_at_the_rounding_floor_converges() {
        // Predicted 1e-14 relative: below rounding, though above the asked 1e-15.
        let mut p = Noisy {
            x: 1.0 + 1e-7,
            trial: 0.0,
            noise: 1.0,
        };
        let out = run(&mut p, &rule(1e-15), &Quiet, 0);
        assert_eq!(out.status, Ok(Status::Converged));
    }

    #[test]
    fn problems_without_hard_rows_damp_by_levenberg() {
        assert_eq!(Scaling::for_rows(0), Scaling::Levenberg);
        assert_eq!(Scaling::for_rows(3), Scaling::Marquardt);
        assert_eq!(Scaling::Marquardt.rule(1e-4), DampingRule::batch(1e-4));
        let mut least = Damping::new(Scaling::Levenberg.rule(1e-4));
        for _ in 0..100 {
            least.accepted(1.0);
        }
        assert_eq!(least.mu(), 1e-12);
    }

    #[test]
    fn the_damping_follows_nielsen() {
        let mut d = Damping::new(DampingRule::batch(1e-4));
        d.accepted(1.0);
        assert_eq!(d.mu(), 1e-4 / 3.0);
        assert!(!d.rejected());
        assert!(!d.rejected());
        assert_eq!(d.mu(), 1e-4 / 3.0 * 2.0 * 4.0);
        let mut least = Damping::new(DampingRule::batch(1e-4));
        for _ in 0..100 {
            least.accepted(1.0);
        }
        assert_eq!(least.mu(), 1e-10);
    }
}
