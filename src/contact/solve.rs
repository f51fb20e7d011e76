//! Levenberg-Marquardt over the continuation stages, and the solution's contact report.
//!
//! Each stage minimizes the cost of [`super::eval`] with its weights by steps
//!
//! ```text
//!     (JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr,    gain = (Φ(x) − Φ(x + δ)) / (−2 gᵀδ − δᵀ JᵀJ δ)
//! ```
//!
//! accepted when the gain exceeds 1e-4, with Nielsen's damping update (Madsen, Nielsen &
//! Tingleff 2004, §3.2), as the plain solver does. A stage ends after its iteration budget or
//! when a step predicts less than `tolerance · Φ` decrease. Between stages the free
//! configurations get a small seeded perturbation, smooth in time (the lecture's "small
//! perturbations between stages"), which also breaks the left–right symmetry of a standing
//! start: without it both legs move alike and the optimizer finds hops.

use super::eval::{
    activity, evaluate, fixed_mask, logit, EvalError, KnotReport, Normal, Scratch, StageWeights,
    VariableLayout,
};
use super::inner::InnerError;
use super::{ContactError, ContactProblem};
use crate::linalg::BlockTridiagonal;
use crate::solver::driver::{
    self, run, Counting, DampedProblem, DampingRule, Kind, LoopRule, Observer, Point, Quiet,
    SmallStep, StopTest,
};
use crate::solver::Status;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Sine modes of a stage perturbation.
const PERTURBATION_MODES: usize = 3;

/// Why a contact solve stopped without a solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The problem was rejected before solving.
    #[error(transparent)]
    Invalid(#[from] ContactError),
    /// The cost could not be evaluated at the current point (an inner solve failed or a value
    /// was not finite), so no step can be taken from it.
    #[error("stage {stage}, iteration {iteration}: {source}")]
    Evaluation {
        /// The continuation stage (0-based).
        stage: usize,
        /// The iteration within the stage (0-based).
        iteration: usize,
        /// What failed.
        source: EvalError,
    },
    /// The final trajectory, controls or forces hold a NaN or an infinity.
    #[error("the solution's {what} is not finite")]
    NonFinite {
        /// The part of the solution: `q`, `u`, `contact force`, ...
        what: &'static str,
    },
}

impl SolveError {
    /// One word for RESULT.json's `status`: `invalid` (rejected before solving), `non_finite`
    /// (the plain solver's word: a value became NaN or infinite) or `failed` (an inner solve
    /// was singular).
    pub fn status(&self) -> &'static str {
        match self {
            SolveError::Invalid(_) => "invalid",
            SolveError::Evaluation {
                source:
                    EvalError::Inner {
                        source: InnerError::Singular,
                        ..
                    },
                ..
            } => "failed",
            SolveError::Evaluation { .. } | SolveError::NonFinite { .. } => "non_finite",
        }
    }
}

/// Per stage: iterations used, final cost, and whether it met its tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct StageReport {
    /// Levenberg-Marquardt iterations of the stage.
    pub iterations: usize,
    /// The stage's cost at its end, with its own weights.
    pub cost: f64,
    /// Whether a step predicted less than `contact.tolerance` relative decrease.
    pub converged: bool,
}

/// A solved contact problem. Per-knot arrays cover knots 0..=T (`q`, `activity`, `distance`,
/// `slip`, with `slip` 0 at knot 0) or 1..T−1 where the dynamics are defined (`u`, `force`,
/// `unexplained`).
#[derive(Clone, Debug)]
pub struct ContactSolution {
    /// (T+1) × nq.
    pub q: Vec<f64>,
    /// (T+1) × K, the activity of each site's phase.
    pub activity: Vec<f64>,
    /// (T+1) × K: site height above the ground plane.
    pub distance: Vec<f64>,
    /// (T+1) × K: tangential site speed |(ṗ_x, ṗ_y)| (backward difference).
    pub slip: Vec<f64>,
    /// (T−1) × nu.
    pub u: Vec<f64>,
    /// (T−1) × K × 3: world-frame contact force of each site (y = 0 for planar models).
    pub force: Vec<f64>,
    /// T−1: norm of the generalized force left unexplained, |τ − Bu − Σ Jᵀf|.
    pub unexplained: Vec<f64>,
    /// The final stage's cost.
    pub cost: f64,
    /// Iterations over all stages.
    pub iterations: usize,
    /// Each stage's report, in order.
    pub stages: Vec<StageReport>,
    /// Wall-clock time of the solve (s).
    pub seconds: f64,
}

impl ContactSolution {
    /// Whether the last stage met its tolerance.
    pub fn converged(&self) -> bool {
        self.stages.last().is_some_and(|s| s.converged)
    }
}

/// The contact stages' loop: the driver's rule with the constants the stages were tuned with
/// (kept so their optima stay): initial damping 1e-3, least 1e-12, a diagonal floor of 1e-9 of
/// the largest entry, no blow-up limit but at most [`TRIES`] steps per linearization, and an
/// iteration per linearization; a step predicting less than `tolerance · Φ` converges the stage
/// when μ < 1 and counts as rejected otherwise.
fn stage_rule(cp: &ContactProblem, iterations: usize) -> LoopRule {
    LoopRule {
        damping: DampingRule {
            initial: 1e-3,
            least: 1e-12,
            relative_floor: 1e-9,
            blow_up: f64::INFINITY,
            failed_blow_up: f64::INFINITY,
        },
        stop: StopTest {
            optimality_tolerance: cp.contact.tolerance,
            constraint_tolerance: f64::INFINITY,
        },
        max_iterations: iterations,
        counting: Counting::Linearizations,
        tries: TRIES,
        merit_offset: 0.0,
        uphill: f64::INFINITY,
        failed_tenfold: false,
        small_step: SmallStep::Reject,
        inner_tolerance: cp.contact.tolerance,
        penalty_growth: 1.0,
        max_penalty: 0.0,
    }
}

/// Steps tried at one linearization before a stage ends.
const TRIES: usize = 30;

/// One stage's problem for the driver: the point `x` with its weights.
struct Stage<'a> {
    cp: &'a ContactProblem,
    layout: &'a VariableLayout,
    fixed: &'a [bool],
    weights: StageWeights,
    stage: usize,
    x: &'a mut Vec<f64>,
    trial: Vec<f64>,
    delta: Vec<f64>,
    diagonal: Vec<f64>,
    scratch: &'a mut Scratch,
    normal: &'a mut Normal,
    matrix: &'a mut BlockTridiagonal,
}

impl DampedProblem for Stage<'_> {
    type Error = EvalError;

    fn linearize(&mut self) -> Result<Point, EvalError> {
        let cost = evaluate(
            self.cp,
            self.layout,
            self.x,
            self.weights,
            self.fixed,
            self.scratch,
            Some(self.normal),
            None,
        )?;
        let normal = &self.normal;
        self.matrix
            .diagonal_blocks_mut()
            .copy_from_slice(&normal.diagonal);
        self.matrix
            .sub_diagonal_blocks_mut()
            .copy_from_slice(&normal.sub_diagonal);
        let n = self.layout.block;
        self.diagonal.clear();
        self.diagonal.extend(
            (0..self.layout.len()).map(|i| normal.diagonal[(i / n) * n * n + (i % n) * (n + 1)]),
        );
        Ok(Point {
            merit: cost,
            cost,
            violation: 0.0,
            kind: Kind::Contact { stage: self.stage },
        })
    }

    fn step(&mut self, mu: f64) -> Result<Option<f64>, EvalError> {
        let largest = self.diagonal.iter().fold(0.0_f64, |m, d| m.max(*d));
        let floor = 1e-9 * largest;
        let shift: Vec<f64> = self
            .diagonal
            .iter()
            .map(|&d| driver::marquardt_shift(mu, d, floor))
            .collect();
        if self.matrix.factor_shifted_diagonal(&shift).is_err() {
            return Ok(None);
        }
        self.delta.clear();
        self.delta.extend(self.normal.gradient.iter().map(|g| -g));
        self.matrix.solve_in_place(&mut self.delta);
        let a_delta = self.matrix.multiply(&self.delta);
        let gd: f64 = dot(&self.normal.gradient, &self.delta);
        let dad: f64 = dot(&self.delta, &a_delta);
        Ok(Some(-2.0 * gd - dad))
    }

    fn trial_merit(&mut self) -> Option<f64> {
        self.trial.resize(self.x.len(), 0.0);
        self.layout
            .retract(&self.cp.problem.model, self.x, &self.delta, &mut self.trial);
        evaluate(
            self.cp,
            self.layout,
            &self.trial,
            self.weights,
            self.fixed,
            self.scratch,
            None,
            None,
        )
        .ok()
    }

    fn accept(&mut self) {
        std::mem::swap(self.x, &mut self.trial);
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// Runs every stage of `cp` from its initial guess.
///
/// # Example
///
/// ```no_run
/// let file = dircol::contact::file::load("examples/walker_cio.toml").unwrap();
/// let solution = dircol::contact::solve_contact(&file.problems[0]).unwrap();
/// println!("advance {:.3} m", solution.q[100 * 9] - solution.q[0]);
/// ```
pub fn solve_contact(cp: &ContactProblem) -> Result<ContactSolution, SolveError> {
    solve_contact_observed(cp, &Quiet)
}

/// [`solve_contact`] reporting each linearization of every stage to `observer`.
pub fn solve_contact_observed(
    cp: &ContactProblem,
    observer: &dyn Observer,
) -> Result<ContactSolution, SolveError> {
    cp.validate()?;
    let start = Instant::now();
    let model = &cp.problem.model;
    let (nq, nv, kk, big_t) = (
        model.nq(),
        model.nv(),
        cp.contact.sites.len(),
        cp.problem.horizon,
    );
    let layout = VariableLayout::of(cp);
    let fixed = fixed_mask(cp, &layout);
    let mut x = vec![0.0; layout.point_len()];
    let q0 = cp.problem.initial_trajectory();
    for t in 0..=big_t {
        let at = layout.q(t);
        x[at..at + nq].copy_from_slice(&q0[t * nq..(t + 1) * nq]);
    }
    let s0 = logit(cp.contact.initial_activity);
    for b in 0..layout.blocks {
        for k in 0..kk {
            x[layout.s(b, k)] = s0;
        }
    }
    let mut scratch = Scratch::new(cp);
    let mut normal = Normal::new(&layout);
    let mut matrix = BlockTridiagonal::new(layout.blocks, layout.block);
    let mut rng = ChaCha8Rng::seed_from_u64(cp.contact.seed);
    let mut stages = Vec::new();
    let mut total = 0;
    let mut cost = f64::NAN;
    for (si, stage) in cp.contact.stages.iter().enumerate() {
        if stage.perturbation > 0.0 {
            // Smooth in time (independent noise per knot would only add acceleration spikes
            // that the physics removes at once): per dof a random mix of the first three sine
            // modes of the horizon, zero at both ends, as a step retracted onto the manifold.
            let mut step = vec![0.0; layout.len()];
            for i in 0..nv {
                let modes: Vec<f64> = (0..PERTURBATION_MODES)
                    .map(|_| rng.random_range(-1.0..1.0) * stage.perturbation)
                    .collect();
                for t in 0..=big_t {
                    let at = layout.dq(t) + i;
                    if fixed[at] {
                        continue;
                    }
                    let phase = std::f64::consts::PI * t as f64 / big_t as f64;
                    step[at] = modes
                        .iter()
                        .enumerate()
                        .map(|(m, a)| a * ((m + 1) as f64 * phase).sin() / (m + 1) as f64)
                        .sum::<f64>();
                }
            }
            let from = x.clone();
            layout.retract(model, &from, &step, &mut x);
        }
        let weights = StageWeights::from(stage);
        let err = |iteration, source| SolveError::Evaluation {
            stage: si,
            iteration,
            source,
        };
        let mut state = Stage {
            cp,
            layout: &layout,
            fixed: &fixed,
            weights,
            stage: si,
            x: &mut x,
            trial: Vec::new(),
            delta: Vec::new(),
            diagonal: Vec::new(),
            scratch: &mut scratch,
            normal: &mut normal,
            matrix: &mut matrix,
        };
        let out = run(&mut state, &stage_rule(cp, stage.iterations), observer, 0);
        let iterations = out.iterations;
        let converged = match out.status {
            Ok(status) => status == Status::Converged,
            Err(e) => return Err(err(iterations - 1, e)),
        };
        cost = evaluate(cp, &layout, &x, weights, &fixed, &mut scratch, None, None)
            .map_err(|e| err(iterations, e))?;
        total += iterations;
        stages.push(StageReport {
            iterations,
            cost,
            converged,
        });
    }
    let last = StageWeights::from(cp.contact.stages.last().expect("validated: stages"));
    let mut report = KnotReport::default();
    evaluate(
        cp,
        &layout,
        &x,
        last,
        &fixed,
        &mut scratch,
        None,
        Some(&mut report),
    )
    .map_err(|e| SolveError::Evaluation {
        stage: stages.len(),
        iteration: 0,
        source: e,
    })?;
    let solution = finish(
        cp,
        &layout,
        &x,
        report,
        cost,
        total,
        stages,
        start.elapsed().as_secs_f64(),
    );
    // Every evaluation checks its cost, so this should not trigger; it guards the figures
    // (a NaN compares false, and would pass every threshold) against what the cost misses.
    let all_finite = |xs: &[f64]| xs.iter().all(|v| v.is_finite());
    for (what, values) in [
        ("q", &solution.q),
        ("u", &solution.u),
        ("contact force", &solution.force),
        ("unexplained force", &solution.unexplained),
        ("site distance", &solution.distance),
        ("site slip", &solution.slip),
    ] {
        if !all_finite(values) {
            return Err(SolveError::NonFinite { what });
        }
    }
    if !solution.cost.is_finite() {
        return Err(SolveError::NonFinite { what: "cost" });
    }
    Ok(solution)
}

#[allow(clippy::too_many_arguments)]
fn finish(
    cp: &ContactProblem,
    layout: &VariableLayout,
    x: &[f64],
    report: KnotReport,
    cost: f64,
    iterations: usize,
    stages: Vec<StageReport>,
    seconds: f64,
) -> ContactSolution {
    use crate::dynamics::kinematics::{forward_kinematics, site_position, Workspace};
    let model = &cp.problem.model;
    let (nq, kk, big_t) = (model.nq(), cp.contact.sites.len(), cp.problem.horizon);
    let h = cp.problem.timestep;
    let mut ws = Workspace::new(model);
    let mut q = Vec::with_capacity((big_t + 1) * nq);
    let mut act = Vec::with_capacity((big_t + 1) * kk);
    let mut pos = Vec::with_capacity((big_t + 1) * kk);
    for t in 0..=big_t {
        let qt = layout.configuration(x, t);
        q.extend_from_slice(qt);
        forward_kinematics(model, &mut ws, qt);
        for (k, &s) in cp.contact.sites.iter().enumerate() {
            act.push(activity(x[layout.s(layout.phase(t), k)]));
            pos.push(site_position(model, &ws, s));
        }
    }
    let distance = pos.iter().map(|p| p.z).collect();
    let slip = (0..=big_t)
        .flat_map(|t| {
            let pos = &pos;
            (0..kk).map(move |k| {
                if t == 0 {
                    0.0
                } else {
                    let d = pos[t * kk + k] - pos[(t - 1) * kk + k];
                    d.x.hypot(d.y) / h
                }
            })
        })
        .collect();
    ContactSolution {
        q,
        activity: act,
        distance,
        slip,
        u: report.u,
        force: report.force,
        unexplained: report.unexplained,
        cost,
        iterations,
        stages,
        seconds,
    }
}
