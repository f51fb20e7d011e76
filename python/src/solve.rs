//! `dircol.solve`: a problem file (or a dict with its structure) solved as `dircol solve`
//! solves it, the instances returned as RESULT.json holds them.

use crate::invalid;
use dircol::eval::gpu::{GpuEvaluator, GpuOptions};
use dircol::eval::{CpuEvaluator, Evaluator};
use dircol::problem::file::Source;
use dircol::problem::Problem;
use dircol::solver::{solve_chunked, Monitor, Solution, Summary, CHUNK_BYTES};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// How often the waiting thread looks for Ctrl-C and redraws the progress line.
const POLL: Duration = Duration::from_millis(50);

/// The most worker threads `threads` accepts per core (as `dircol solve --threads`).
const MAX_THREADS_PER_CORE: usize = 4;

/// A problem's text and how to name it, read while holding the GIL.
pub(crate) struct Request {
    pub(crate) text: String,
    pub(crate) base_dir: PathBuf,
    pub(crate) file: String,
    default_name: String,
}

#[derive(Clone, Copy)]
enum Backend {
    Cpu,
    Gpu,
}

/// Why a solve produced no results.
enum Failure {
    /// The problem is invalid: `ValueError`.
    Problem(String),
    /// The backend could not start: `RuntimeError`.
    Backend(String),
}

/// One instance of RESULT.json, before it becomes a dict.
struct Solved {
    /// `None` for an instance that could not be built (invalid draws).
    shape: Option<Shape>,
    solution: Option<Solution>,
    summary: Summary,
}

struct Shape {
    timestep: f64,
    nq: usize,
    nu: usize,
    nv: usize,
    dofs: Vec<String>,
}

impl Solved {
    fn of(p: &Problem, s: Solution) -> Self {
        Solved {
            shape: Some(Shape {
                timestep: p.timestep,
                nq: p.model.nq(),
                nu: p.model.nu(),
                nv: p.model.nv(),
                dofs: p.model.dof_names(),
            }),
            summary: Summary::of(&s),
            solution: Some(s),
        }
    }

    fn invalid(message: String) -> Self {
        Solved {
            shape: None,
            solution: None,
            summary: Summary::invalid(message),
        }
    }

    /// The dict: RESULT.json's instance with numpy arrays for `q`, `u`, `tau`. An invalid
    /// instance has empty arrays and NaN (JSON's null) for its cost and violation.
    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let out = PyDict::new(py);
        let (q, u, tau) = match (&self.shape, self.solution) {
            (Some(shape), Some(s)) => (
                matrix(py, s.q, shape.nq)?,
                matrix(py, s.u, shape.nu)?,
                matrix(py, s.tau, shape.nv)?,
            ),
            _ => (
                matrix(py, vec![], 0)?,
                matrix(py, vec![], 0)?,
                matrix(py, vec![], 0)?,
            ),
        };
        if let Some(shape) = &self.shape {
            out.set_item("timestep", shape.timestep)?;
        }
        out.set_item("q", q)?;
        out.set_item("u", u)?;
        out.set_item("tau", tau)?;
        if let Some(shape) = self.shape {
            out.set_item("dofs", shape.dofs)?;
        }
        let summary = self.summary;
        out.set_item("cost", summary.cost)?;
        out.set_item("constraint_violation", summary.constraint_violation)?;
        out.set_item("iterations", summary.iterations)?;
        out.set_item("converged", summary.converged)?;
        out.set_item("status", summary.status)?;
        if let Some(message) = summary.message {
            out.set_item("message", message)?;
        }
        Ok(out)
    }
}

/// `values` (row-major, `columns` wide) as a 2-D array.
fn matrix(py: Python<'_>, values: Vec<f64>, columns: usize) -> PyResult<Bound<'_, PyAny>> {
    let rows = values.len().checked_div(columns).unwrap_or(0);
    Ok(PyArray1::from_vec(py, values)
        .reshape([rows, columns])?
        .into_any())
}

/// The problem's text: a path to a problem file, or a dict with a problem file's structure
/// (whose relative model paths resolve against `base_dir`, by default the current directory).
pub(crate) fn request(problem: &Bound<'_, PyAny>, base_dir: Option<PathBuf>) -> PyResult<Request> {
    if let Ok(dict) = problem.cast::<PyDict>() {
        let base_dir = match base_dir {
            Some(dir) => dir,
            None => std::env::current_dir()
                .map_err(|e| invalid(format!("problem: no current directory: {e}")))?,
        };
        return Ok(Request {
            text: crate::table::problem_text(dict)?,
            base_dir,
            file: "<problem>".into(),
            default_name: "problem".into(),
        });
    }
    let path: PathBuf = problem.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "problem must be a path or a dict, got {}",
            problem
                .get_type()
                .name()
                .map_or("?".into(), |n| n.to_string())
        ))
    })?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| invalid(format!("cannot read problem file {}: {e}", path.display())))?;
    Ok(Request {
        base_dir: path.parent().map(PathBuf::from).unwrap_or_default(),
        file: path.display().to_string(),
        default_name: path
            .file_stem()
            .map_or("problem".into(), |s| s.to_string_lossy().into_owned()),
        text,
    })
}

/// A rayon pool of `n` workers, refusing 0 and more than [`MAX_THREADS_PER_CORE`] per core.
fn pool(n: usize) -> PyResult<rayon::ThreadPool> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let limit = MAX_THREADS_PER_CORE * cores;
    if n == 0 || n > limit {
        return Err(invalid(format!(
            "threads must be from 1 to {limit} ({MAX_THREADS_PER_CORE} per core on this \
             machine's {cores}), got {n}"
        )));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start {n} threads: {e}")))
}

/// The request's problem file opened (its models loaded, its batch checked).
fn open(request: &Request) -> Result<Source, Failure> {
    if dircol::contact::file::has_contact_table(&request.text) {
        return Err(Failure::Problem(format!(
            "{}: contact: problems with a [contact] table are solved by `dircol solve`, not \
             (yet) by the Python package",
            request.file
        )));
    }
    Source::new(
        request.text.clone(),
        &request.base_dir,
        &request.file,
        &request.default_name,
    )
    .map_err(|e| Failure::Problem(e.to_string()))
}

/// Solves instances `range` (all by default) of the request in chunks as `dircol solve`
/// does, until `stop`. A sampled instance is drawn as in the whole batch (the draws before it
/// are made and dropped), so a slice's results are the whole batch's.
fn run(
    request: &Request,
    range: Option<(usize, usize)>,
    backend: Backend,
    stop: &AtomicBool,
    done: &AtomicUsize,
) -> Result<Vec<Solved>, Failure> {
    let source = open(request)?;
    let (start, end) = range.unwrap_or((0, source.count()));
    if start > end || end > source.count() {
        return Err(Failure::Problem(format!(
            "instances {start}..{end} are not within the problem's {}",
            source.count()
        )));
    }
    let evaluator: Box<dyn Evaluator> = match backend {
        Backend::Cpu => Box::new(CpuEvaluator),
        Backend::Gpu => Box::new(
            GpuEvaluator::new(GpuOptions {
                force_fallback: false,
                profile: false,
            })
            .map_err(|e| Failure::Backend(format!("backend=\"gpu\": {e}")))?,
        ),
    };
    let total = end - start;
    let report = |finished: usize, _total: usize| done.store(finished, Ordering::Relaxed);
    // Ctrl-C sets `stop`: the round being solved finishes, no further one starts.
    let monitor = Monitor {
        progress: Some(&report),
        cancel: Some(stop),
        ..Monitor::default()
    };
    let mut solved = Vec::with_capacity(total);
    solve_chunked(
        source.instances().skip(start).take(total),
        &source.settings,
        evaluator.as_ref(),
        CHUNK_BYTES,
        total,
        &monitor,
        |_, result| {
            solved.push(match result {
                Ok((p, s)) => Solved::of(p, s),
                Err(e) => Solved::invalid(e.to_string()),
            })
        },
    );
    Ok(solved)
}

/// Solves a problem file's instances as one batch, as `dircol solve` does; returns
/// RESULT.json's instances, in order, as dicts (`q`, `u`, `tau` numpy arrays).
#[pyfunction]
#[pyo3(signature = (problem, backend = "cpu", threads = None, progress = false))]
pub fn solve<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    backend: &str,
    threads: Option<usize>,
    progress: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let request = request(problem, None)?;
    solve_request(py, &request, None, backend, threads, progress)
}

/// Instances `start..stop` of [`solve`]'s result, solved alone (for `dircol.ray`); relative
/// model paths of a dict resolve against `base_dir`.
#[pyfunction]
#[pyo3(signature = (problem, base_dir, start, stop, backend = "cpu", threads = None))]
pub fn solve_slice<'py>(
    py: Python<'py>,
    problem: &Bound<'py, PyAny>,
    base_dir: PathBuf,
    start: usize,
    stop: usize,
    backend: &str,
    threads: Option<usize>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let request = request(problem, Some(base_dir))?;
    solve_request(py, &request, Some((start, stop)), backend, threads, false)
}

/// How many instances the problem describes (a dict's models resolve against `base_dir`, by
/// default the current directory).
#[pyfunction]
#[pyo3(signature = (problem, base_dir = None))]
pub fn count(
    py: Python<'_>,
    problem: &Bound<'_, PyAny>,
    base_dir: Option<PathBuf>,
) -> PyResult<usize> {
    let request = request(problem, base_dir)?;
    match py.detach(|| open(&request).map(|s| s.count())) {
        Ok(n) => Ok(n),
        Err(Failure::Problem(m) | Failure::Backend(m)) => Err(PyValueError::new_err(m)),
    }
}

fn solve_request<'py>(
    py: Python<'py>,
    request: &Request,
    range: Option<(usize, usize)>,
    backend: &str,
    threads: Option<usize>,
    progress: bool,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let backend = match backend {
        "cpu" => Backend::Cpu,
        "gpu" => Backend::Gpu,
        other => {
            return Err(invalid(format!(
                "backend must be \"cpu\" or \"gpu\", got {}",
                PyString::new(py, other).repr()?
            )))
        }
    };
    let pool = threads.map(pool).transpose()?;
    let stop = AtomicBool::new(false);
    let done = AtomicUsize::new(0);
    // The solve runs on a worker thread without the GIL; this thread waits for it, looking for
    // Ctrl-C (Python delivers signals to the main thread only) and drawing the progress line.
    let (outcome, interrupted) = py.detach(|| {
        std::thread::scope(|scope| {
            let (finished, wait) = mpsc::channel();
            let (stop, done, pool) = (&stop, &done, &pool);
            let worker = scope.spawn(move || {
                let solve = || run(request, range, backend, stop, done);
                let outcome = match pool {
                    Some(pool) => pool.install(solve),
                    None => solve(),
                };
                // The receiver outlives the worker; a failed send cannot happen.
                let _ = finished.send(());
                outcome
            });
            let mut interrupted = None;
            while let Err(mpsc::RecvTimeoutError::Timeout) = wait.recv_timeout(POLL) {
                if interrupted.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        stop.store(true, Ordering::Relaxed);
                        interrupted = Some(e);
                    }
                }
                if progress {
                    eprint!("\r{} instances solved", done.load(Ordering::Relaxed));
                }
            }
            if progress {
                eprintln!("\r{} instances solved", done.load(Ordering::Relaxed));
            }
            (worker.join(), interrupted)
        })
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    match outcome {
        Ok(Ok(solved)) => solved.into_iter().map(|s| s.into_dict(py)).collect(),
        Ok(Err(Failure::Problem(m))) => Err(PyValueError::new_err(m)),
        Ok(Err(Failure::Backend(m))) => Err(PyRuntimeError::new_err(m)),
        Err(_) => Err(PyRuntimeError::new_err("dircol: the solver panicked")),
    }
}
