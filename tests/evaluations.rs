//! The knot-evaluation accounting: [`Solution::evaluations`] and RESULT.json's
//! `"evaluations": {"gpu_knots": N, "cpu_knots": M}`, against an evaluator wrapped here that
//! counts every request the solver makes (T − 1 knots each) and those the evaluator says the
//! GPU did (trial points and bands of a model the kernels support, but for the bands it
//! evaluated again on the CPU near a stationary point).
//!
//! The GPU tests skip without an adapter unless `DIRCOL_REQUIRE_GPU=1` (CI), as in tests/gpu.rs.

use dircol::eval::gpu::{GpuEvaluator, GpuOptions};
use dircol::eval::{CpuEvaluator, Device, EvaluationCounts, Evaluator, Request};
use dircol::problem::{file, Problem};
use dircol::solver::{solve_batch, Settings, Solution};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

const DIRCOL: &str = env!("CARGO_BIN_EXE_dircol");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("evaluations_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped swing-up batch cut to `count` instances, with an absolute model path, in `dir`.
fn small_batch(dir: &Path, count: usize) -> PathBuf {
    let source =
        std::fs::read_to_string(root().join("examples/cartpole_swingup_batch.toml")).unwrap();
    let model = root().join("models/cartpole.xml");
    let text: Vec<String> = source
        .lines()
        .map(|line| {
            if line.starts_with("model = ") {
                format!("model = {:?}", model.to_str().unwrap())
            } else if line.starts_with("count = ") {
                format!("count = {count}")
            } else {
                line.to_string()
            }
        })
        .collect();
    let text = text.join("\n") + "\n";
    assert!(
        text.contains(&format!("count = {count}\n")),
        "the example changed shape"
    );
    let path = dir.join("batch.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Passes every request on to `inner`, counting the knots asked for and those the GPU takes.
struct Counting<'a> {
    inner: &'a dyn Evaluator,
    requests: AtomicU64,
    knots: AtomicU64,
    gpu_knots: AtomicU64,
}

impl<'a> Counting<'a> {
    fn new(inner: &'a dyn Evaluator) -> Self {
        Counting {
            inner,
            requests: AtomicU64::new(0),
            knots: AtomicU64::new(0),
            gpu_knots: AtomicU64::new(0),
        }
    }

    fn get(counter: &AtomicU64) -> u64 {
        counter.load(Ordering::Relaxed)
    }
}

impl Evaluator for Counting<'_> {
    fn describe(&self) -> String {
        self.inner.describe()
    }

    fn supports_sqp(&self) -> bool {
        self.inner.supports_sqp()
    }

    fn speculative_bands(&self) -> bool {
        self.inner.speculative_bands()
    }

    fn evaluate(&self, requests: &mut [Request<'_>]) {
        self.inner.evaluate(requests);
        for r in requests.iter() {
            let knots = r.problem.horizon as u64 - 1;
            self.requests.fetch_add(1, Ordering::Relaxed);
            self.knots.fetch_add(knots, Ordering::Relaxed);
            if r.out.device == Device::Gpu {
                assert!(GpuEvaluator::supports(&r.problem.model));
                self.gpu_knots.fetch_add(knots, Ordering::Relaxed);
            }
        }
    }
}

fn total(solutions: &[Solution]) -> EvaluationCounts {
    solutions.iter().map(|s| &s.evaluations).sum()
}

/// `dircol solve PROBLEM --backend BACKEND --out …`: its standard output and RESULT.json.
fn solve_cli(problem: &Path, dir: &Path, backend: &str) -> (String, Value) {
    let out = dir.join(format!("result_{backend}.json"));
    let run = Command::new(DIRCOL)
        .args(["solve", problem.to_str().unwrap(), "--backend", backend])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "dircol solve --backend {backend} failed: {stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json = serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
    (stdout, json)
}

fn counts_json(counts: &EvaluationCounts) -> Value {
    json!({"gpu_knots": counts.gpu_knots, "cpu_knots": counts.cpu_knots})
}

/// An adapter (hardware or software), or `None` to skip; a failure with `DIRCOL_REQUIRE_GPU=1`.
fn gpu() -> Option<GpuEvaluator> {
    match GpuEvaluator::new(GpuOptions::default()) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("DIRCOL_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
            panic!("DIRCOL_REQUIRE_GPU=1 but {e}")
        }
        Err(e) => {
            eprintln!(
                "skipping GPU accounting test: {e} (install libvulkan1 and mesa-vulkan-drivers)"
            );
            None
        }
    }
}

#[test]
fn a_cpu_solve_counts_every_request_on_the_cpu() {
    let dir = scratch("cpu");
    let path = small_batch(&dir, 3);
    let source = file::load(&path).unwrap();
    let counting = Counting::new(&CpuEvaluator);
    let solutions = solve_batch(&source.problems, &source.settings, &counting, None);
    assert!(solutions.iter().all(Solution::converged));

    // Every request has T − 1 = 99 knots; more than one request per instance.
    let t = source.problems[0].horizon as u64;
    let requests = Counting::get(&counting.requests);
    assert!(requests > 3 * 2, "{requests} requests");
    let counts = total(&solutions);
    assert_eq!(
        counts,
        EvaluationCounts {
            gpu_knots: 0,
            cpu_knots: requests * (t - 1),
        }
    );
    assert!(solutions.iter().all(|s| s.evaluations.gpu_knots == 0
        && s.evaluations.cpu_knots > 0
        && s.evaluations.cpu_knots % (t - 1) == 0));

    // RESULT.json: the same batch through the command line, summed over its instances; the
    // summary has no GPU line.
    let (stdout, json) = solve_cli(&path, &dir, "cpu");
    assert_eq!(json["evaluations"], counts_json(&counts), "{json:#}");
    assert!(!stdout.contains("on the GPU"), "{stdout}");
}

#[test]
fn a_gpu_solve_counts_what_the_gpu_did_and_the_f64_refinement_on_the_cpu() {
    let Some(gpu) = gpu() else { return };
    let dir = scratch("gpu");
    let path = small_batch(&dir, 4);
    let source = file::load(&path).unwrap();
    let counting = Counting::new(&gpu);
    gpu.take_timings();
    let solutions = solve_batch(&source.problems, &source.settings, &counting, None);
    let timings = gpu.take_timings();
    assert!(solutions.iter().all(Solution::converged));

    let counts = total(&solutions);
    assert_eq!(counts.total(), Counting::get(&counting.knots));
    assert_eq!(counts.gpu_knots, Counting::get(&counting.gpu_knots));
    // The evaluator's own count of what its kernels did.
    assert_eq!(counts.gpu_knots, timings.knots);
    // Trial points and bands on the GPU, but for the f64 refinement near stationary points.
    assert!(counts.gpu_knots > 0 && counts.cpu_knots > 0, "{counts:?}");
    assert_eq!(
        counts.cpu_knots,
        timings.refined * (source.problems[0].horizon as u64 - 1)
    );
    assert!(counts.gpu_share().unwrap() > 0.5, "{counts:?}");
    assert!(solutions.iter().all(|s| s.evaluations.gpu_knots > 0));

    // RESULT.json and the summary of the same batch (the solve is deterministic: no atomics in
    // the kernels, one instance per host task).
    let (stdout, json) = solve_cli(&path, &dir, "gpu");
    assert_eq!(json["evaluations"], counts_json(&counts), "{json:#}");
    let share = 100.0 * counts.gpu_share().unwrap();
    let line = format!(
        "on the GPU   {share:.1}% of {} knot evaluations",
        counts.total()
    );
    assert!(stdout.contains(&line), "{line:?} not in {stdout}");
}

#[test]
fn a_model_the_kernels_cannot_take_counts_on_the_cpu() {
    let Some(gpu) = gpu() else { return };
    let model = dircol::model::random::random_tree(24, 3);
    assert!(!GpuEvaluator::supports(&model), "{} dofs", model.nv());
    let nq = model.nq();
    let horizon = 12;
    let problem = Problem::new(Arc::new(model), horizon)
        .with_pin(0, vec![0.0; nq])
        .with_pin(horizon, vec![0.1; nq]);
    let settings = Settings {
        max_iterations: 3,
        ..Settings::default()
    };
    let counting = Counting::new(&gpu);
    let solutions = solve_batch(&[problem], &settings, &counting, None);
    let knots = Counting::get(&counting.knots);
    assert!(knots >= 3 * (horizon as u64 - 1), "{knots} knots");
    assert_eq!(
        solutions[0].evaluations,
        EvaluationCounts {
            gpu_knots: 0,
            cpu_knots: knots,
        }
    );
}

#[test]
fn evaluations_say_where_they_ran() {
    let Some(gpu) = gpu() else { return };
    let dir = scratch("device");
    let source = file::load(small_batch(&dir, 1)).unwrap();
    let problem = &source.problems[0];
    let layout = dircol::eval::Layout::new(problem);
    let q = problem.initial_trajectory();
    let mult = dircol::eval::Multipliers::new(&layout, 100.0);
    let mut bands = dircol::eval::Bands::new(&layout);
    let mut out = dircol::eval::Evaluation::default();
    let mut run = |evaluator: &dyn Evaluator, with_bands: bool, second_order: bool| {
        evaluator.evaluate(&mut [Request {
            problem,
            layout: &layout,
            q: &q,
            multipliers: &mult,
            bands: with_bands.then_some(&mut bands),
            second_order,
            out: &mut out,
        }]);
        out.device
    };
    assert_eq!(run(&gpu, true, false), Device::Gpu);
    // A trial point's merit comes from the df64 forces kernel.
    assert_eq!(run(&gpu, false, false), Device::Gpu);
    // Newton bands (far from a stationary point: no f64 refinement).
    assert_eq!(run(&gpu, true, true), Device::Gpu);
    assert_eq!(run(&gpu, true, false), Device::Gpu);
    assert_eq!(run(&CpuEvaluator, true, false), Device::Cpu);
    assert_eq!(run(&gpu, false, false), Device::Gpu);
    // Merits from the host's inverse dynamics (the measurement hook) are the CPU's, and so is
    // the Newton phase then; the same output object, evaluated next where the GPU does not go,
    // is reset.
    gpu.set_host_merits(true);
    assert_eq!(run(&gpu, true, true), Device::Cpu);
    assert_eq!(run(&gpu, false, false), Device::Cpu);
    assert_eq!(run(&gpu, true, false), Device::Gpu);
    gpu.set_host_merits(false);
    assert_eq!(run(&gpu, false, false), Device::Gpu);
}
