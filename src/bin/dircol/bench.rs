//! `dircol bench`: knot evaluations per second (residual rows, Jacobian blocks and band
//! assembly) of one Gauss-Newton iteration on the GPU and on the native CPU path, per model and
//! batch, with the per-iteration breakdown (host, upload, dispatch, readback, CPU solve). The
//! timing itself is [`dircol::eval::gpu::benchmark`], shared with `benches/gpu.rs`. Then, with
//! a GPU, the share of a whole solve's knot evaluations that the GPU takes, per model
//! ([`share_row`]).

use crate::solve_args::Backend;
use crate::CliError;
use dircol::eval::gpu::{bench_problems, benchmark, BenchReport, GpuEvaluator, GpuOptions};
use dircol::eval::EvaluationCounts;
use dircol::model::Model;
use dircol::solver::{solve_batch, Settings};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Shipped models to measure (models/NAME.xml), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "cartpole,arm7,walker",
        value_name = "NAMES"
    )]
    pub models: Vec<String>,
    /// Batch sizes (instances), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1,16,256,4096",
        value_name = "SIZES"
    )]
    pub batches: Vec<usize>,
    /// Knots per instance (T).
    #[arg(long, default_value_t = 100, value_name = "T")]
    pub horizon: usize,
    /// Timed iterations per row (after one warm-up).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub reps: usize,
    /// `cpu`: CPU figures only; `gpu`: fail without an adapter; `auto`: the GPU column when
    /// any adapter (the software one included) exists.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Instances of each model's share solve (the GPU's share of a whole solve's knot
    /// evaluations); 0 skips it.
    #[arg(long, default_value_t = 4, value_name = "N")]
    pub share_batch: usize,
}

/// The largest batch measured: the bench holds every instance's bands at once.
const MAX_BATCH: usize = 65536;
/// The longest horizon measured.
const MAX_HORIZON: usize = 10_000;
/// The most timed iterations per row.
const MAX_REPS: usize = 1000;
/// The most rows (models × batches) in one run.
const MAX_ROWS: usize = 64;
/// The largest share solve.
const MAX_SHARE_BATCH: usize = 4096;
/// The iteration budget of a share solve: the benchmark's goals move every coordinate, which a
/// model with unactuated joints (the walker's floating base) cannot follow, so its solve would
/// otherwise run to the default budget of 3000.
const SHARE_MAX_ITERATIONS: usize = 200;

/// `models/NAME.xml` under `$DIRCOL_ROOT`, else the current folder, else the source tree the
/// binary was built from.
fn model_path(name: &str) -> PathBuf {
    let file = PathBuf::from("models").join(format!("{name}.xml"));
    if let Ok(root) = std::env::var("DIRCOL_ROOT") {
        return PathBuf::from(root).join(file);
    }
    if file.exists() {
        return file;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(file)
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    if args.models.is_empty() || args.batches.is_empty() {
        return Err(CliError(
            "--models and --batches need at least one entry".into(),
        ));
    }
    if let Some(b) = args.batches.iter().find(|&&b| b == 0 || b > MAX_BATCH) {
        return Err(CliError(format!(
            "--batches: every batch must have from 1 to {MAX_BATCH} instances, got {b}"
        )));
    }
    // The benchmark pins knots 0, 1, T - 1 and T; fewer than 4 knots leave nothing to solve.
    if !(4..=MAX_HORIZON).contains(&args.horizon) {
        return Err(CliError(format!(
            "--horizon must be from 4 to {MAX_HORIZON}, got {}",
            args.horizon
        )));
    }
    if !(1..=MAX_REPS).contains(&args.reps) {
        return Err(CliError(format!(
            "--reps must be from 1 to {MAX_REPS}, got {}",
            args.reps
        )));
    }
    if args.share_batch > MAX_SHARE_BATCH {
        return Err(CliError(format!(
            "--share-batch must be from 0 to {MAX_SHARE_BATCH}, got {}",
            args.share_batch
        )));
    }
    if args.batches.len() * args.models.len() > MAX_ROWS {
        return Err(CliError(format!(
            "--models × --batches asks for {} rows; at most {MAX_ROWS}",
            args.batches.len() * args.models.len()
        )));
    }
    // Load every model before the (slow) measurements, so a bad name fails at once.
    let mut models = Vec::with_capacity(args.models.len());
    for name in &args.models {
        let path = model_path(name);
        let model = dircol::model::load(&path)
            .map_err(|e| CliError(format!("--models {name}: {}", e.in_file(&path))))?;
        models.push(Arc::new(model));
    }
    let options = GpuOptions {
        force_fallback: false,
        profile: true,
    };
    let gpu = match args.backend {
        Backend::Cpu => None,
        Backend::Gpu => {
            Some(GpuEvaluator::new(options).map_err(|e| CliError(format!("--backend gpu: {e}")))?)
        }
        Backend::Auto => match GpuEvaluator::new(options) {
            Ok(g) => Some(g),
            Err(e) => {
                note!("note: {e}; CPU figures only");
                None
            }
        },
    };
    match &gpu {
        Some(g) => say!("gpu: {}", g.adapter()),
        None => say!("gpu: none"),
    }
    say!(
        "cpu: {} rayon threads; T = {}; {} timed iterations per row",
        rayon::current_num_threads(),
        args.horizon,
        args.reps
    );
    say!("times in ms per iteration; rates in knot evaluations per second; ratio = gpu/s / cpu/s");
    say!("{}", BenchReport::header());
    for model in &models {
        for &batch in &args.batches {
            let report = benchmark(gpu.as_ref(), model.clone(), batch, args.horizon, args.reps);
            say!("{}", report.row());
        }
    }
    if let Some(gpu) = gpu.as_ref().filter(|_| args.share_batch > 0) {
        say!(
            "share of a solve's knot evaluations on the GPU: {} instances per model, default \
             settings but at most {SHARE_MAX_ITERATIONS} iterations",
            args.share_batch
        );
        say!("{}", share_header());
        for model in &models {
            say!("{}", share_row(gpu, model, args.share_batch, args.horizon));
        }
    }
    Ok(())
}

/// Column names of [`share_row`].
fn share_header() -> String {
    format!(
        "{:<9} {:>6} {:>9} {:>10} {:>12} {:>12} {:>9} {:>9}",
        "model",
        "batch",
        "converged",
        "iterations",
        "gpu_knots",
        "cpu_knots",
        "gpu_share",
        "wall_s"
    )
}

/// Solves `batch` of the benchmark's problems ([`bench_problems`], the seed of the throughput
/// rows) on `gpu` and reports where their knot evaluations ran ([`EvaluationCounts`]): trial
/// points and Newton steps on the CPU, Gauss-Newton bands on the GPU.
fn share_row(gpu: &GpuEvaluator, model: &Arc<Model>, batch: usize, horizon: usize) -> String {
    let problems = bench_problems(model, batch, horizon, 7);
    let settings = Settings {
        max_iterations: SHARE_MAX_ITERATIONS,
        ..Settings::default()
    };
    // Profiling synchronizes every transfer; a solve's wall time should not pay for it.
    let profiling = gpu.profiling();
    gpu.set_profile(false);
    let start = Instant::now();
    let solutions = solve_batch(&problems, &settings, gpu, None);
    let wall = start.elapsed().as_secs_f64();
    gpu.set_profile(profiling);
    let counts: EvaluationCounts = solutions.iter().map(|s| &s.evaluations).sum();
    let converged = solutions.iter().filter(|s| s.converged()).count();
    let iterations: usize = solutions.iter().map(|s| s.iterations).sum();
    format!(
        "{:<9} {:>6} {:>9} {:>10} {:>12} {:>12} {:>8.1}% {:>9.3}",
        model.name,
        batch,
        converged,
        iterations,
        counts.gpu_knots,
        counts.cpu_knots,
        100.0 * counts.gpu_share().unwrap_or(0.0),
        wall
    )
}
