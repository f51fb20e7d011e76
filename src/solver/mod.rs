//! Damped Gauss-Newton (Levenberg-Marquardt) with an augmented Lagrangian for hard constraints,
//! over batches of independent instances; when the dynamics rows are the only hard constraints,
//! the augmented Lagrangian's first Gauss-Newton steps hand over to sequential quadratic
//! programming (`solver/instance/sqp.rs`) for a quadratic endgame.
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
mod instance;
mod observer;
pub mod report;
mod summary;

pub use crate::settings::{Settings, SettingsError};
pub use chunked::{approximate_bytes, solve_chunked, CHUNK_BYTES, MAX_CHUNK};
use instance::{Instance, Phase};
pub use observer::{Iteration, Kind, Observer, Trial};
pub use report::{Solution, Status};
pub use summary::Summary;

use crate::eval::{Evaluator, Request};
use crate::problem::Problem;
use rayon::prelude::*;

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
/// [`Observer`]; and a flag that cancels it. The default reports nothing and runs to the end.
#[derive(Clone, Copy, Default)]
pub struct Monitor<'a> {
    /// Receives (instances finished, total instances) after every round.
    pub progress: Option<Progress<'a>>,
    /// Receives every iteration of every instance (instance indices count from the start of
    /// the batch, or of the stream in [`solve_chunked`]).
    pub observer: Option<&'a dyn Observer>,
    /// Cancels the solve once set (e.g. from another thread on Ctrl-C): the batch stops at the
    /// end of its round (one iteration of every instance), its unfinished instances come back
    /// with [`Status::Cancelled`] and their last point, and [`solve_chunked`] starts no further
    /// chunk. See [`Monitor::cancelled`] for an example.
    pub cancel: Option<&'a std::sync::atomic::AtomicBool>,
}

impl Monitor<'_> {
    /// Whether [`Monitor::cancel`] is set.
    ///
    /// ```
    /// use dircol::solver::{solve_batch_with, Monitor, Settings, Status};
    /// use std::sync::atomic::AtomicBool;
    /// let model = std::sync::Arc::new(dircol::model::load("models/cartpole.xml").unwrap());
    /// let problem = dircol::problem::Problem::new(model, 40)
    ///     .with_pin(0, vec![0.0, 0.0])
    ///     .with_pin(40, vec![0.0, std::f64::consts::PI]);
    /// // Set before the solve starts: every instance stops after its first iteration.
    /// let cancel = AtomicBool::new(true);
    /// let monitor = Monitor { cancel: Some(&cancel), ..Monitor::default() };
    /// assert!(monitor.cancelled());
    /// let solution = solve_batch_with(&[problem], &Settings::default(),
    ///     &dircol::eval::CpuEvaluator, &monitor).pop().unwrap();
    /// assert_eq!((solution.status, solution.iterations), (Status::Cancelled, 1));
    /// ```
    pub fn cancelled(&self) -> bool {
        self.cancel
            .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
    }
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
        ..Monitor::default()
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
        if monitor.cancelled() {
            for s in instances.iter_mut().filter(|s| s.phase != Phase::Done) {
                s.finish(Status::Cancelled);
            }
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
    if requests.is_empty() {
        return;
    }
    evaluator.evaluate(&mut requests);
    drop(requests);
    instances
        .iter_mut()
        .filter(|s| s.phase == phase)
        .for_each(Instance::count_evaluation);
}
