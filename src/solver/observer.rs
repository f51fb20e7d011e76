//! What a solve reports while it runs: an [`Observer`] receives each [`Iteration`] (and the SQP
//! endgame's [`Trial`] verdicts, and each instance's end). The library prints nothing; the
//! command line's iteration trace and its progress are observers.

use super::Status;

/// Which solver an [`Iteration`] comes from, with what it alone reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[non_exhaustive]
pub enum Kind {
    /// The batch solver's Levenberg-Marquardt on the augmented Lagrangian merit.
    #[default]
    Batch,
    /// The batch solver's SQP endgame (`solver/instance/sqp.rs`): the merit is the ℓ1 merit φ, with
    /// its penalty `l1_penalty`; `newton`: the step uses the second-order Hessian.
    Sqp {
        /// The ℓ1 penalty ν of φ = f + ν ‖c‖₁.
        l1_penalty: f64,
        /// Whether the step is a Newton (not Gauss-Newton) step.
        newton: bool,
    },
    /// The robust solve: `task` is the averaged task terms alone.
    Robust {
        /// The averaged task terms.
        task: f64,
    },
    /// A contact continuation stage (reported once per linearization, after its steps).
    Contact {
        /// The stage's index.
        stage: usize,
    },
}

/// What an observer sees of one iteration.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Iteration {
    /// The instance's index in its batch (0 for the sequential solvers).
    pub instance: usize,
    /// Iterations (linear solves) so far, this one included.
    pub iteration: usize,
    /// The merit at the current point.
    pub merit: f64,
    /// The soft cost at the current point.
    pub cost: f64,
    /// The largest hard-constraint violation at the current point.
    pub violation: f64,
    /// The damping μ of the step.
    pub damping: f64,
    /// The augmented-Lagrangian penalty ρ (0 where there is none).
    pub penalty: f64,
    /// The step's predicted decrease relative to the merit.
    pub predicted: f64,
    /// Which solver, and what it alone reports.
    pub kind: Kind,
}

/// The SQP endgame's verdict on a trial point (`solver/instance/sqp.rs`).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Trial {
    /// The instance's index in its batch.
    pub instance: usize,
    /// The objective f and the violation θ = ‖c‖₁ at the trial point.
    pub objective: f64,
    /// θ = ‖c‖₁ at the trial point.
    pub theta: f64,
    /// Whether it was accepted.
    pub accepted: bool,
    /// Whether it was judged as an objective (Armijo) step.
    pub objective_step: bool,
    /// Whether it was a second-order correction.
    pub corrected: bool,
}

/// Watches a solve: each iteration, each SQP trial, and each instance's end. The library
/// prints nothing; the command line's iteration trace is an observer.
///
/// ```
/// use dircol::solver::{Iteration, Observer};
/// use std::sync::atomic::{AtomicUsize, Ordering};
/// struct Count(AtomicUsize);
/// impl Observer for Count {
///     fn iteration(&self, _: &Iteration) {
///         self.0.fetch_add(1, Ordering::Relaxed);
///     }
/// }
/// let model = std::sync::Arc::new(dircol::model::load("models/cartpole.xml").unwrap());
/// let problem = dircol::problem::Problem::new(model, 20)
///     .with_pin(0, vec![0.0, 0.0])
///     .with_pin(20, vec![0.1, 0.0]);
/// let count = Count(AtomicUsize::new(0));
/// let monitor = dircol::solver::Monitor { observer: Some(&count), ..Default::default() };
/// let solution = dircol::solver::solve_batch_with(
///     std::slice::from_ref(&problem),
///     &dircol::solver::Settings::default(),
///     &dircol::eval::CpuEvaluator,
///     &monitor,
/// );
/// assert_eq!(count.0.load(Ordering::Relaxed), solution[0].iterations);
/// ```
pub trait Observer: Sync {
    /// One iteration, before its step is judged.
    fn iteration(&self, iteration: &Iteration);
    /// An SQP trial point, once judged.
    fn trial(&self, _trial: &Trial) {}
    /// An instance finished with `status` after `iterations`.
    fn finished(&self, _instance: usize, _iterations: usize, _status: &Status) {}
}

/// An observer that watches nothing.
pub struct Quiet;

impl Observer for Quiet {
    fn iteration(&self, _: &Iteration) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::Problem;
    use crate::solver::{solve_batch_with, solve_chunked, Monitor, Settings};
    use std::collections::BTreeMap;
    use std::sync::Mutex;

    /// Counts each instance's iterations and records how it finished.
    #[derive(Default)]
    struct Tally {
        iterations: Mutex<BTreeMap<usize, usize>>,
        finished: Mutex<BTreeMap<usize, (usize, Status)>>,
    }

    impl Observer for Tally {
        fn iteration(&self, it: &Iteration) {
            *self
                .iterations
                .lock()
                .unwrap()
                .entry(it.instance)
                .or_default() += 1;
        }
        fn finished(&self, instance: usize, iterations: usize, status: &Status) {
            let mut finished = self.finished.lock().unwrap();
            assert!(finished
                .insert(instance, (iterations, status.clone()))
                .is_none());
        }
    }

    fn swing(target: f64) -> Problem {
        let model = std::sync::Arc::new(crate::model::load("models/cartpole.xml").unwrap());
        Problem::new(model, 40)
            .with_pin(0, vec![0.0, 0.0])
            .with_pin(1, vec![0.0, 0.0])
            .with_pin(39, vec![target, 0.0])
            .with_pin(40, vec![target, 0.0])
    }

    #[test]
    fn the_observer_sees_every_iteration_and_every_end() {
        let problems: Vec<Problem> = [0.1, 0.2, -0.3].map(swing).into();
        let tally = Tally::default();
        let monitor = Monitor {
            observer: Some(&tally),
            ..Monitor::default()
        };
        let solutions = solve_batch_with(
            &problems,
            &Settings::default(),
            &crate::eval::CpuEvaluator,
            &monitor,
        );
        let iterations = tally.iterations.into_inner().unwrap();
        let finished = tally.finished.into_inner().unwrap();
        assert_eq!(iterations.len(), 3);
        for (i, s) in solutions.iter().enumerate() {
            assert!(s.converged(), "{:?}", s.status);
            assert_eq!(iterations[&i], s.iterations);
            assert_eq!(finished[&i], (s.iterations, s.status.clone()));
        }
    }

    #[test]
    fn a_cancelled_chunked_solve_stops_at_the_end_of_its_round() {
        let cancel = std::sync::atomic::AtomicBool::new(false);
        let set = |_: usize, _: usize| cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        let monitor = Monitor {
            progress: Some(&set),
            cancel: Some(&cancel),
            ..Monitor::default()
        };
        let mut seen = Vec::new();
        // One instance a chunk: the first round cancels the first chunk, no second one starts.
        solve_chunked(
            (0..3).map(|i| Ok::<_, ()>(swing(0.1 * i as f64 + 0.1))),
            &Settings::default(),
            &crate::eval::CpuEvaluator,
            1,
            3,
            &monitor,
            |i, r| seen.push((i, r.map(|(_, s)| (s.status, s.iterations)))),
        );
        assert_eq!(seen, [(0, Ok((Status::Cancelled, 1)))]);
    }

    #[test]
    fn chunked_observers_number_instances_in_the_stream() {
        let stream = (0..4).map(|i| {
            if i == 1 {
                Err("broken")
            } else {
                Ok(swing(0.1 * i as f64))
            }
        });
        let tally = Tally::default();
        let monitor = Monitor {
            observer: Some(&tally),
            ..Monitor::default()
        };
        let mut seen = Vec::new();
        // A budget of one byte: one instance a chunk.
        solve_chunked(
            stream,
            &Settings::default(),
            &crate::eval::CpuEvaluator,
            1,
            4,
            &monitor,
            |i, r| seen.push((i, r.map(|(_, s)| s.iterations))),
        );
        let finished = tally.finished.into_inner().unwrap();
        assert_eq!(finished.keys().copied().collect::<Vec<_>>(), [0, 2, 3]);
        for (i, r) in seen {
            if let Ok(iterations) = r {
                assert_eq!(finished[&i].0, iterations);
            }
        }
    }
}
