//! Streams of instances solved a chunk at a time, so a batch's memory is bounded by the chunk.

use super::{solve_batch_from, Monitor, Settings, Solution};
use crate::eval::Evaluator;
use crate::problem::Problem;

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

/// Solves a stream of problems a chunk at a time with [`solve_batch`](super::solve_batch),
/// handing each result to `each` in order, so the memory of a batch is bounded by the chunk and
/// not by its count. A chunk takes instances until their [`approximate_bytes`] reach `budget`
/// (at least one, at most [`MAX_CHUNK`]).
///
/// Once `monitor` is [cancelled](Monitor::cancel), the chunk being solved returns (its
/// unfinished instances [`Status::Cancelled`](super::Status::Cancelled)) and `each` sees no
/// instance after it.
///
/// `problems` may carry instances that could not be built (`Err(e)`, e.g. a sampled instance
/// whose draws are invalid): they reach `each` as `Err(e)` in their place and do not disturb
/// the others. `monitor`'s progress receives (instances finished, `total`), its observer every
/// iteration, with the instances numbered from the start of the stream.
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
/// let quiet = dircol::solver::Monitor::default();
/// solve_chunked(problems, &Settings::default(), &dircol::eval::CpuEvaluator, 1, 5, &quiet,
///     |i, result| seen.push((i, result.map(|(_, s)| s.converged()))));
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
    monitor: &Monitor<'_>,
    mut each: impl FnMut(usize, Result<(&Problem, Solution), E>),
) {
    let mut problems = problems.into_iter();
    let mut index = 0;
    // A cancelled solve starts no further chunk (the one cancelled returns its instances).
    while !monitor.cancelled() {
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
            if let Some(report) = monitor.progress {
                report(before + done, total);
            }
        };
        let chunk_monitor = Monitor {
            progress: Some(&report),
            ..*monitor
        };
        // The observer numbers instances in the stream, where the failed slots count too.
        let numbers: Vec<usize> = (index..)
            .zip(&slots)
            .filter(|(_, slot)| slot.is_none())
            .map(|(i, _)| i)
            .collect();
        let solutions = solve_batch_from(&valid, settings, evaluator, &chunk_monitor, &numbers);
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
