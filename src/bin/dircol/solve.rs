//! `dircol solve`: read a problem file, solve its instances as one batch, print a summary, and
//! optionally write RESULT.json and an SVG figure.

use crate::output::AtomicFile;
use crate::solve_args::{Backend, SolveArgs};
use crate::{plot, CliError};
#[cfg(feature = "gpu")]
use dircol::eval::gpu::{GpuEvaluator, GpuOptions};
use dircol::eval::{CpuEvaluator, EvaluationCounts, Evaluator};
use dircol::problem::file;
use dircol::problem::Problem;
use dircol::solver::{solve_chunked, Solution, Summary};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The smallest batch for which `--backend auto` takes a hardware GPU.
///
/// A placeholder, not a measurement: the machine this was written on has no hardware GPU (only
/// llvmpipe, which `auto` never picks), so here `auto` always runs on the CPU. The crossover
/// must be measured on a GPU machine with `dircol bench` (the batch where the `ratio` column
/// passes 1 for the model at hand, with the CPU solve added to both sides) and set here.
#[cfg(feature = "gpu")]
pub const AUTO_GPU_MIN_INSTANCES: usize = 256;

/// The evaluator `backend` asks for, for a batch of `instances`. `gpu` without any adapter is an
/// error; `auto` then notes it on stderr and takes the CPU.
#[cfg(feature = "gpu")]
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

/// The evaluator `backend` asks for, in a build without the `gpu` feature: `gpu` is an error,
/// `auto` is the CPU.
#[cfg(not(feature = "gpu"))]
pub fn choose_evaluator(
    backend: Backend,
    _instances: usize,
) -> Result<Box<dyn Evaluator>, CliError> {
    match backend {
        Backend::Cpu | Backend::Auto => Ok(Box::new(CpuEvaluator)),
        Backend::Gpu => Err(CliError(
            "--backend gpu: this dircol was built without the gpu feature (rebuild with the \
             default features, or use --backend cpu)"
                .into(),
        )),
    }
}

/// Solves a plain problem file (no `[contact]` table), already read by
/// [`solve_args::read_problem`].
pub fn run(args: &SolveArgs, text: String) -> Result<(), CliError> {
    if args.check {
        return Err(CliError(
            "--check applies to problems with a [contact] table".into(),
        ));
    }
    if args.html.is_some() {
        return Err(CliError(
            "--html applies to problems with a [contact] table".into(),
        ));
    }
    let source = file::open_as(text, &args.problem)?;
    let total = source.count();
    let evaluator = choose_evaluator(args.backend, total)?;
    let backend = evaluator.describe();
    let mut result = match &args.outputs.out {
        Some(path) => Some(ResultWriter::create(path, &backend)?),
        None => None,
    };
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
    let mut records = Vec::with_capacity(total);
    // The first instances with a trajectory, for the fan plot.
    let mut drawn: Vec<(Problem, Solution)> = Vec::new();
    let mut write_error = None;
    let mut evaluations = EvaluationCounts::default();
    let start = Instant::now();
    solve_chunked(
        source.instances(),
        &source.settings,
        evaluator.as_ref(),
        dircol::solver::CHUNK_BYTES,
        total,
        &dircol::solver::Monitor {
            progress: Some(&report),
            observer: Some(crate::trace::observer()),
            ..Default::default()
        },
        |_, solved| {
            let (record, value) = match solved {
                Ok((p, s)) => {
                    evaluations += s.evaluations;
                    let value = result.as_ref().map(|_| instance_json(p, &s));
                    let record = Summary::of(&s);
                    if args.outputs.plot.is_some() && drawn.len() < plot::MAX_FAN && !s.q.is_empty()
                    {
                        drawn.push((p.clone(), s));
                    }
                    (record, value)
                }
                Err(e) => {
                    let record = Summary::invalid(e.to_string());
                    let value = result.as_ref().map(|_| invalid_json(&record));
                    (record, value)
                }
            };
            if let (Some(w), Some(v), None) = (result.as_mut(), value, &write_error) {
                write_error = w.instance(&v).err();
            }
            records.push(record);
        },
    );
    let wall = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(e) = write_error {
        return Err(e);
    }
    if let Some(w) = result {
        w.finish(wall, &evaluations)?;
    }
    // A figure that cannot be drawn (no instance has a trajectory) still leaves RESULT.json
    // and the summary; its error is the exit status.
    let drawing = args.outputs.plot.as_ref().map(|fig| {
        let (problems, solutions): (Vec<Problem>, Vec<Solution>) = drawn.into_iter().unzip();
        plot::draw(fig, &source.name, &problems, &solutions, total)
    });
    // The share is news only where a GPU could take part.
    let shown = (args.backend == Backend::Gpu || evaluations.gpu_knots > 0).then_some(&evaluations);
    crate::output::print_stdout(&summary(&source.name, &backend, &records, wall, shown));
    if let Some(out) = &args.outputs.out {
        say!("  wrote {}", out.display());
    }
    match (drawing, &args.outputs.plot) {
        (Some(Err(e)), _) => Err(e),
        (_, Some(fig)) => {
            say!("  wrote {}", fig.display());
            Ok(())
        }
        _ => Ok(()),
    }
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

/// The terminal summary: counts, cost, violation and iteration statistics, timing, the share of
/// knot evaluations on the GPU (when `evaluations` is given), failures.
pub fn summary(
    name: &str,
    backend: &str,
    records: &[Summary],
    wall: f64,
    evaluations: Option<&EvaluationCounts>,
) -> String {
    let n = records.len();
    let converged = records.iter().filter(|s| s.converged).count();
    let costs: Vec<f64> = records.iter().map(|s| s.cost).collect();
    let violations: Vec<f64> = records.iter().map(|s| s.constraint_violation).collect();
    let iterations: Vec<f64> = records.iter().map(|s| s.iterations as f64).collect();
    let mut out = format!(
        "{name}: {n} instance{} on {backend}\n",
        if n == 1 { "" } else { "s" }
    );
    out += &format!("  converged    {converged} of {n}\n");
    if n == 1 {
        out += &format!("  cost         {:.6}\n", costs[0]);
        out += &format!("  violation    {:.2e}\n", violations[0]);
        out += &format!("  iterations   {}\n", records[0].iterations);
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
    if let Some(e) = evaluations {
        out += &format!(
            "  on the GPU   {:.1}% of {} knot evaluations\n",
            100.0 * e.gpu_share().unwrap_or(0.0),
            e.total()
        );
    }
    let failed: Vec<(usize, &Summary)> = records
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.converged)
        .collect();
    if !failed.is_empty() {
        let invalid = failed.iter().filter(|(_, r)| r.status == "invalid").count();
        out += &format!("  not converged ({}", failed.len());
        if invalid > 0 {
            out += &format!(", {invalid} of them invalid");
        }
        out += "):\n";
        for (i, s) in failed.iter().take(5) {
            if s.status == "invalid" {
                out += &format!("    instance {i}: {}\n", s.message.as_deref().unwrap_or(""));
            } else {
                out += &format!(
                    "    instance {i}: {} (cost {:.6}, violation {:.2e}, {} iterations)\n",
                    s.status, s.cost, s.constraint_violation, s.iterations
                );
            }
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

/// One instance of RESULT.json. serde_json writes non-finite numbers (the NaN cost of a
/// non-finite instance) as null.
pub fn instance_json(p: &Problem, s: &Solution) -> Value {
    let mut value = json!({
        "timestep": p.timestep,
        "q": rows(&s.q, p.model.nq()),
        "u": rows(&s.u, p.model.nu()),
        "tau": rows(&s.tau, p.model.nv()),
        // The names of tau's (and the tangent's) entries; q follows MuJoCo's qpos order.
        "dofs": p.model.dof_names(),
        "cost": s.cost,
        "constraint_violation": s.constraint_violation,
        "iterations": s.iterations,
        "converged": s.converged(),
        "status": s.status.code(),
    });
    if !s.converged() {
        value["message"] = json!(s.status.to_string());
    }
    if let Some(plan) = &p.muscles {
        value["muscles"] = muscles_json(plan, p, &s.q);
    }
    value
}

/// `"muscles"` of a muscle-driven instance: per muscle its activation, force, length, fiber
/// length and metabolic rate at knots 1..T−1, the torque they leave unexplained, and the
/// metabolic energy.
fn muscles_json(plan: &dircol::muscle::MusclePlan, p: &Problem, q: &[f64]) -> Value {
    // The solution is a whole trajectory of the problem's model, so this cannot fail; if it
    // ever did, the instance says why instead of losing its other numbers.
    let knots = match plan.knots(&p.model, q, p.timestep) {
        Ok(knots) => knots,
        Err(e) => return json!({ "error": e.to_string() }),
    };
    let series = |k: usize, pick: fn(&dircol::muscle::KnotMuscles) -> &Vec<f64>| -> Value {
        json!(knots.iter().map(|m| pick(m)[k]).collect::<Vec<f64>>())
    };
    let mut by_name = serde_json::Map::new();
    for (k, a) in plan.model().actuators.iter().enumerate() {
        by_name.insert(
            a.name.clone(),
            json!({
                "activation": series(k, |m| &m.activation),
                "force": series(k, |m| &m.force),
                "length": series(k, |m| &m.length),
                "fiber_length": series(k, |m| &m.fiber_length),
                "metabolic_rate": series(k, |m| &m.metabolic_rate),
            }),
        );
    }
    let worst = knots
        .iter()
        .flat_map(|m| &m.unexplained)
        .fold(0.0f64, |w, x| w.max(x.abs()));
    let dof_names = p.model.dof_names();
    json!({
        "actuators": Value::Object(by_name),
        "dofs": plan.dofs().iter().map(|&d| dof_names[d].clone()).collect::<Vec<_>>(),
        "unexplained": knots.iter().map(|m| m.unexplained.clone()).collect::<Vec<_>>(),
        "max_unexplained": worst,
        "metabolic_energy": dircol::muscle::metabolic_energy(&knots, p.timestep),
    })
}

/// An instance that could not be built (its draws are invalid): no trajectory, its message.
fn invalid_json(record: &Summary) -> Value {
    json!({
        "q": [],
        "u": [],
        "tau": [],
        "cost": null,
        "constraint_violation": null,
        "iterations": 0,
        "converged": false,
        "status": record.status,
        "message": record.message,
    })
}

/// RESULT.json written as the instances finish: `{"backend": …, "instances": [ … ],
/// "evaluations": {"gpu_knots": …, "cpu_knots": …}, "wall_seconds": …}`, one instance per
/// line, through a temporary file that replaces the target only when the batch is complete.
pub struct ResultWriter {
    file: AtomicFile,
    path: PathBuf,
    first: bool,
}

impl ResultWriter {
    pub fn create(path: &Path, backend: &str) -> Result<Self, CliError> {
        let mut file = AtomicFile::create(path)?;
        let head = format!("{{\"backend\":{},\"instances\":[", json!(backend));
        file.write_all(head.as_bytes())
            .map_err(|e| CliError(format!("cannot write {}: {e}", path.display())))?;
        Ok(ResultWriter {
            file,
            path: path.to_path_buf(),
            first: true,
        })
    }

    pub fn instance(&mut self, value: &Value) -> Result<(), CliError> {
        let sep: &[u8] = if self.first { b"\n" } else { b",\n" };
        self.first = false;
        self.file
            .write_all(sep)
            .and_then(|()| serde_json::to_writer(&mut self.file, value).map_err(Into::into))
            .map_err(|e| CliError(format!("cannot write {}: {e}", self.path.display())))
    }

    /// Closes the instance list with the batch's knot evaluations and wall time, and replaces
    /// the target.
    pub fn finish(mut self, wall: f64, evaluations: &EvaluationCounts) -> Result<(), CliError> {
        let counts = json!({
            "gpu_knots": evaluations.gpu_knots,
            "cpu_knots": evaluations.cpu_knots,
        });
        let tail = format!(
            "\n],\"evaluations\":{counts},\"wall_seconds\":{}}}\n",
            json!(wall)
        );
        self.file
            .write_all(tail.as_bytes())
            .map_err(|e| CliError(format!("cannot write {}: {e}", self.path.display())))?;
        self.file.commit()
    }
}
