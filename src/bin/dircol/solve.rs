//! `dircol solve`: read a problem file, solve its instances as one batch, print a summary, and
//! optionally write RESULT.json and an SVG figure.

use crate::{plot, CliError};
use dircol::eval::gpu::{GpuEvaluator, GpuOptions};
use dircol::eval::{CpuEvaluator, Evaluator};
use dircol::problem::file;
use dircol::solver::{solve_batch, Solution};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::time::Instant;

/// Which evaluator runs the residuals and Gauss-Newton bands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// A hardware GPU when there is one and the batch has at least 256 instances
    /// (`AUTO_GPU_MIN_INSTANCES`), else the native CPU path.
    Auto,
    /// The native CPU evaluator (f64).
    Cpu,
    /// The GPU evaluator: a hardware adapter, else the software fallback (llvmpipe).
    Gpu,
}

/// The smallest batch for which `--backend auto` takes a hardware GPU.
///
/// A placeholder, not a measurement: the machine this was written on has no hardware GPU (only
/// llvmpipe, which `auto` never picks), so here `auto` always runs on the CPU. The crossover
/// must be measured on a GPU machine with `dircol bench` (the batch where the `ratio` column
/// passes 1 for the model at hand, with the CPU solve added to both sides) and set here.
pub const AUTO_GPU_MIN_INSTANCES: usize = 256;

/// The evaluator `backend` asks for, for a batch of `instances`. `gpu` without any adapter is an
/// error; `auto` then notes it on stderr and takes the CPU.
pub fn choose_evaluator(
    backend: Backend,
    instances: usize,
) -> Result<Box<dyn Evaluator>, CliError> {
    // GpuEvaluator::new tries a hardware adapter first and falls back to the software one
    // itself, so force_fallback stays off.
    let open = || {
        GpuEvaluator::new(GpuOptions {
            force_fallback: false,
            profile: false,
        })
    };
    match backend {
        Backend::Cpu => Ok(Box::new(CpuEvaluator)),
        Backend::Gpu => match open() {
            Ok(gpu) => Ok(Box::new(gpu)),
            Err(e) => Err(CliError(format!(
                "--backend gpu: {e} (install a Vulkan driver, e.g. Debian's libvulkan1 and \
                 mesa-vulkan-drivers, or use --backend cpu)"
            ))),
        },
        Backend::Auto => {
            if instances < AUTO_GPU_MIN_INSTANCES {
                return Ok(Box::new(CpuEvaluator));
            }
            match open() {
                Ok(gpu) if !gpu.adapter().software => Ok(Box::new(gpu)),
                Ok(_) => Ok(Box::new(CpuEvaluator)),
                Err(e) => {
                    note!("note: {e}; solving on the CPU");
                    Ok(Box::new(CpuEvaluator))
                }
            }
        }
    }
}

#[derive(clap::Args)]
pub struct SolveArgs {
    /// Problem file (TOML); see examples/*.toml and the README for the format.
    pub problem: PathBuf,
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Write every instance's trajectory, controls, forces and status as JSON.
    #[arg(long, value_name = "RESULT.json")]
    pub out: Option<PathBuf>,
    /// Draw q and u over time (a fan for a batch) as SVG.
    #[arg(long, value_name = "FIG.svg")]
    pub plot: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Contact problems: exit non-zero unless every instance meets the contact figures
    /// (unexplained force, force where inactive, loaded sites on the ground and not slipping,
    /// friction cone, and the file's `contact.min_advance`).
    #[arg(long)]
    pub check: bool,
}

pub fn run(args: &SolveArgs) -> Result<(), CliError> {
    crate::output::preflight([
        ("--out", args.out.as_deref()),
        ("--plot", args.plot.as_deref()),
    ])?;
    if let Some(n) = args.threads {
        if n == 0 {
            return Err(CliError("--threads must be at least 1".into()));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| CliError(format!("cannot start {n} threads: {e}")))?;
    }
    // A problem with a [contact] table is a contact-invariant problem (dircol::contact).
    let text = std::fs::read_to_string(&args.problem).map_err(|e| {
        CliError(format!(
            "cannot read problem file {}: {e}",
            args.problem.display()
        ))
    })?;
    if dircol::contact::file::has_contact_table(&text) {
        return crate::contact::run(args, &text);
    }
    if args.check {
        return Err(CliError(
            "--check applies to problems with a [contact] table".into(),
        ));
    }
    let problem_file = file::parse_as(&text, &args.problem)?;
    let total = problem_file.problems.len();
    let evaluator = choose_evaluator(args.backend, total)?;
    let bar = if total > 1 {
        ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} instances  {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let report = |done: usize, _total: usize| bar.set_position(done as u64);
    let start = Instant::now();
    let solutions = solve_batch(
        &problem_file.problems,
        &problem_file.settings,
        evaluator.as_ref(),
        Some(&report),
    );
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let backend = evaluator.describe();
    if let Some(out) = &args.out {
        let text = result_json(&backend, wall, &problem_file.problems, &solutions).to_string();
        crate::output::write_atomic(out, text.as_bytes())?;
    }
    if let Some(fig) = &args.plot {
        plot::draw(fig, &problem_file.name, &problem_file.problems, &solutions)?;
    }
    crate::output::print_stdout(&summary(&problem_file.name, &backend, &solutions, wall));
    for path in [&args.out, &args.plot].into_iter().flatten() {
        say!("  wrote {}", path.display());
    }
    Ok(())
}

/// The value at quantile `p` (nearest rank) of the finite values, or NaN when there are none.
fn quantile(values: &[f64], p: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn duration(seconds: f64) -> String {
    if seconds < 1.0 {
        format!("{:.1} ms", seconds * 1e3)
    } else {
        format!("{seconds:.2} s")
    }
}

/// The terminal summary: counts, cost, violation and iteration statistics, timing, failures.
pub fn summary(name: &str, backend: &str, solutions: &[Solution], wall: f64) -> String {
    let n = solutions.len();
    let converged = solutions.iter().filter(|s| s.converged).count();
    let costs: Vec<f64> = solutions.iter().map(|s| s.cost).collect();
    let violations: Vec<f64> = solutions.iter().map(|s| s.constraint_violation).collect();
    let iterations: Vec<f64> = solutions.iter().map(|s| s.iterations as f64).collect();
    let mut out = format!(
        "{name}: {n} instance{} on {backend}\n",
        if n == 1 { "" } else { "s" }
    );
    out += &format!("  converged    {converged} of {n}\n");
    if n == 1 {
        out += &format!("  cost         {:.6}\n", costs[0]);
        out += &format!("  violation    {:.2e}\n", violations[0]);
        out += &format!("  iterations   {}\n", solutions[0].iterations);
    } else {
        out += &format!(
            "  cost         min {:.6}  median {:.6}  max {:.6}\n",
            quantile(&costs, 0.0),
            quantile(&costs, 0.5),
            quantile(&costs, 1.0)
        );
        out += &format!(
            "  violation    median {:.2e}  max {:.2e}\n",
            quantile(&violations, 0.5),
            quantile(&violations, 1.0)
        );
        out += &format!(
            "  iterations   median {}  max {}\n",
            quantile(&iterations, 0.5),
            quantile(&iterations, 1.0)
        );
    }
    out += &format!(
        "  wall time    {}  ({:.1} instances/s)\n",
        duration(wall),
        n as f64 / wall.max(1e-9)
    );
    let failed: Vec<(usize, &Solution)> = solutions
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.converged)
        .collect();
    if !failed.is_empty() {
        out += &format!("  not converged ({}):\n", failed.len());
        for (i, s) in failed.iter().take(5) {
            out += &format!(
                "    instance {i}: {} (cost {:.6}, violation {:.2e}, {} iterations)\n",
                s.status.as_str(),
                s.cost,
                s.constraint_violation,
                s.iterations
            );
        }
        if failed.len() > 5 {
            out += &format!("    ... and {} more\n", failed.len() - 5);
        }
    }
    out
}

fn rows(values: &[f64], columns: usize) -> Value {
    Value::Array(values.chunks(columns.max(1)).map(|r| json!(r)).collect())
}

/// RESULT.json. serde_json writes non-finite numbers (the NaN cost of an invalid instance) as
/// null.
pub fn result_json(
    backend: &str,
    wall: f64,
    problems: &[dircol::problem::Problem],
    solutions: &[Solution],
) -> Value {
    let instances: Vec<Value> = problems
        .iter()
        .zip(solutions)
        .map(|(p, s)| {
            json!({
                "timestep": p.timestep,
                "q": rows(&s.q, p.model.nq()),
                "u": rows(&s.u, p.model.nu()),
                "tau": rows(&s.tau, p.model.nv()),
                "cost": s.cost,
                "constraint_violation": s.constraint_violation,
                "iterations": s.iterations,
                "converged": s.converged,
                "status": s.status.as_str(),
            })
        })
        .collect();
    json!({"backend": backend, "wall_seconds": wall, "instances": instances})
}
