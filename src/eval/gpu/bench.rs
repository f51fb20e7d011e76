//! Throughput of one Gauss-Newton iteration's evaluation on the GPU and on the native CPU path,
//! for `benches/gpu.rs` and the `dircol bench` command.
//!
//! A knot evaluation is everything one knot contributes to an iteration: its residual rows,
//! Jacobian blocks (∂τ/∂q, ∂τ/∂v, M) and their share of the band assembly. The batch is
//! `batch` swing-to-a-random-goal instances of `horizon` knots at random (seeded) trajectories.

use super::{GpuEvaluator, Timings};
use crate::eval::{Bands, CpuEvaluator, Evaluation, Evaluator, Layout, Multipliers, Request};
use crate::model::Model;
use crate::problem::Problem;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Mean time per iteration of each phase.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Host f64 work of the GPU path (merits, knot inputs, widening, targets, pins).
    pub host: Duration,
    /// Writing the inputs to the device (see [`Timings::upload`]).
    pub upload: Duration,
    /// The kernels (see [`Timings::dispatch`]).
    pub dispatch: Duration,
    /// Copying the bands back (see [`Timings::readback`]).
    pub readback: Duration,
    /// Wall time of the whole `evaluate` call.
    pub total: Duration,
}

/// Benchmark figures for one model and batch size.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// The model's name.
    pub model: String,
    /// Instances in the batch.
    pub batch: usize,
    /// Knots per instance (T).
    pub horizon: usize,
    /// Timed iterations (after one warm-up).
    pub reps: usize,
    /// Knot evaluations per iteration: batch × (T − 1).
    pub knots: u64,
    /// The adapter, when a GPU was measured.
    pub adapter: Option<String>,
    /// GPU path, per iteration (split with the evaluator's profiling on).
    pub gpu: Option<PhaseTimes>,
    /// Native CPU evaluator, per iteration.
    pub cpu_evaluate: Duration,
    /// Block-tridiagonal factor and solve of every instance (the solver's CPU part), per
    /// iteration, in parallel over instances.
    pub cpu_solve: Duration,
}

impl BenchReport {
    fn rate(&self, d: Duration) -> f64 {
        self.knots as f64 / d.as_secs_f64().max(1e-12)
    }

    /// Knot evaluations per second of the GPU kernels alone (dispatch phase).
    pub fn gpu_kernel_rate(&self) -> Option<f64> {
        self.gpu.map(|g| self.rate(g.dispatch))
    }

    /// Knot evaluations per second of the whole GPU `evaluate` call.
    pub fn gpu_rate(&self) -> Option<f64> {
        self.gpu.map(|g| self.rate(g.total))
    }

    /// Knot evaluations per second of the native CPU evaluator.
    pub fn cpu_rate(&self) -> f64 {
        self.rate(self.cpu_evaluate)
    }

    /// One line per report, for the terminal and the README.
    pub fn row(&self) -> String {
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let gpu = match self.gpu {
            Some(g) => format!(
                "{:>10.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>11.3e} {:>11.3e}",
                ms(g.host),
                ms(g.upload),
                ms(g.dispatch),
                ms(g.readback),
                ms(g.total),
                self.gpu_kernel_rate().unwrap_or(0.0),
                self.gpu_rate().unwrap_or(0.0)
            ),
            None => format!("{:>77}", "no GPU"),
        };
        format!(
            "{:<9} {:>6} {:>9} {gpu} {:>9.3} {:>11.3e} {:>9.3} {:>6.3}",
            self.model,
            self.batch,
            self.knots,
            ms(self.cpu_evaluate),
            self.cpu_rate(),
            ms(self.cpu_solve),
            self.gpu_rate().map_or(0.0, |g| g / self.cpu_rate()),
        )
    }

    /// Column names of [`BenchReport::row`] (times in ms per iteration, rates in knots/s).
    pub fn header() -> String {
        format!(
            "{:<9} {:>6} {:>9} {:>10} {:>9} {:>9} {:>9} {:>9} {:>11} {:>11} {:>9} {:>11} {:>9} {:>6}",
            "model", "batch", "knots", "gpu_host", "upload", "dispatch", "readback", "gpu_total",
            "kernel/s", "gpu/s", "cpu_eval", "cpu/s", "cpu_solve", "ratio"
        )
    }
}

/// The benchmark batch: `batch` swing-ups of `horizon` knots from the reference pose at rest to
/// random goals at rest (every coordinate moved by up to ±1), each starting from the straight
/// line between them perturbed by up to ±0.1 at the free knots; `seed` draws the goals and the
/// perturbations. [`benchmark`] evaluates these with seed 7. (A model with unactuated joints,
/// like the walker's floating base, cannot reach most of these goals: a solve of it stops at
/// its iteration budget.)
///
/// ```
/// let model = std::sync::Arc::new(dircol::model::load("models/cartpole.xml").unwrap());
/// let problems = dircol::eval::gpu::bench_problems(&model, 3, 40, 7);
/// assert_eq!(problems.len(), 3);
/// assert!(problems.iter().all(|p| p.horizon == 40 && p.validate().is_ok()));
/// ```
pub fn bench_problems(model: &Arc<Model>, batch: usize, horizon: usize, seed: u64) -> Vec<Problem> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let nq = model.nq();
    (0..batch)
        .map(|_| {
            let start: Vec<f64> = model.joints.iter().map(|j| j.reference).collect();
            let goal: Vec<f64> = start
                .iter()
                .map(|s| s + rng.random_range(-1.0..1.0))
                .collect();
            let mut p = Problem::new(model.clone(), horizon)
                .with_pin(0, start.clone())
                .with_pin(1, start)
                .with_pin(horizon - 1, goal.clone())
                .with_pin(horizon, goal);
            let mut q = p.initial_trajectory();
            for x in q[2 * nq..(horizon - 1) * nq].iter_mut() {
                *x += rng.random_range(-0.1..0.1);
            }
            p = p.with_initial_guess(q);
            p
        })
        .collect()
}

/// Times `reps` iterations' evaluations (after one warm-up) of a `batch` × `horizon` batch of
/// `model` on the GPU (when given) and on the CPU, and the CPU block solve.
pub fn benchmark(
    gpu: Option<&GpuEvaluator>,
    model: Arc<Model>,
    batch: usize,
    horizon: usize,
    reps: usize,
) -> BenchReport {
    let problems = bench_problems(&model, batch, horizon, 7);
    let layouts: Vec<Layout> = problems.iter().map(Layout::new).collect();
    let qs: Vec<Vec<f64>> = problems.iter().map(Problem::initial_trajectory).collect();
    let mults: Vec<Multipliers> = layouts.iter().map(|l| Multipliers::new(l, 100.0)).collect();
    let mut bands: Vec<Bands> = layouts.iter().map(Bands::new).collect();
    let mut outs = vec![Evaluation::default(); batch];
    let reps = reps.max(1);

    let mut run = |evaluator: &dyn Evaluator, bands: &mut [Bands]| -> Duration {
        let mut requests: Vec<Request<'_>> = problems
            .iter()
            .zip(&layouts)
            .zip(&qs)
            .zip(&mults)
            .zip(bands.iter_mut().zip(outs.iter_mut()))
            .map(
                |((((problem, layout), q), multipliers), (b, out))| Request {
                    problem,
                    layout,
                    q,
                    multipliers,
                    bands: Some(b),
                    second_order: false,
                    out,
                },
            )
            .collect();
        let t = Instant::now();
        evaluator.evaluate(&mut requests);
        t.elapsed()
    };

    let gpu_times = gpu.map(|g| {
        let was = g.profiling();
        g.set_profile(true);
        run(g, &mut bands);
        g.take_timings();
        let mut total = Duration::ZERO;
        for _ in 0..reps {
            total += run(g, &mut bands);
        }
        let t: Timings = g.take_timings();
        g.set_profile(was);
        let per = |d: Duration| d / reps as u32;
        PhaseTimes {
            host: per(t.host),
            upload: per(t.upload),
            dispatch: per(t.dispatch),
            readback: per(t.readback),
            total: per(total),
        }
    });
    run(&CpuEvaluator, &mut bands);
    let mut cpu = Duration::ZERO;
    for _ in 0..reps {
        cpu += run(&CpuEvaluator, &mut bands);
    }
    let mut solve = Duration::ZERO;
    for _ in 0..reps {
        let t = Instant::now();
        bands.par_iter_mut().for_each(|b| {
            let mut x: Vec<f64> = b.gradient.clone();
            x.resize(b.hessian.dim(), 0.0);
            if b.hessian.factor_shifted(1e-6).is_ok() {
                b.hessian.solve_in_place(&mut x);
            }
        });
        solve += t.elapsed();
    }
    BenchReport {
        model: model.name.clone(),
        batch,
        horizon,
        reps,
        knots: (batch * (horizon - 1)) as u64,
        adapter: gpu.map(|g| g.adapter().to_string()),
        gpu: gpu_times,
        cpu_evaluate: cpu / reps as u32,
        cpu_solve: solve / reps as u32,
    }
}
