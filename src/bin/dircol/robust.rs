//! `dircol robust`: the nominal plan against the robust plan, both executed open loop on
//! held-out perturbed models.
//!
//! Solves the file's problem on the nominal model (the plain solver), samples `train_samples`
//! perturbed models and solves the coupled robust problem over them (shared controls), samples
//! `eval_samples` fresh models (another seed), executes both control trajectories on each,
//! and reports the task-error distributions and the ratio of medians with a bootstrap interval.

use crate::CliError;
use dircol::ensemble::experiment::{
    execute, median_ratio_interval, ErrorMeasure, RatioInterval, Summary,
};
use dircol::ensemble::file::{self, RobustSpec};
use dircol::ensemble::sampling::ModelSample;
use dircol::ensemble::solve::{hold_controls, solve_robust_observed, Method, RobustSolution};
use dircol::ensemble::RobustProblem;
use dircol::eval::CpuEvaluator;
use dircol::model::Model;
use dircol::problem::Problem;
use dircol::solver::{solve_batch_with, Monitor, Settings, Solution};
use plotters::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

#[derive(clap::Args)]
pub struct RobustArgs {
    /// Problem file (TOML) with a [robust] table; see examples/*_robust.toml.
    pub problem: PathBuf,
    /// Models the robust plan is optimized over (overrides robust.train_samples).
    #[arg(long, value_name = "S")]
    pub train_samples: Option<usize>,
    /// Held-out models both plans are executed on (overrides robust.eval_samples).
    #[arg(long, value_name = "E")]
    pub eval_samples: Option<usize>,
    /// Seed of the training models (overrides robust.seed; held-out models use seed + 1 unless
    /// the file sets robust.eval_seed).
    #[arg(long, value_name = "K")]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub outputs: crate::output::Outputs,
}

/// One plan executed on the held-out models.
struct Executed {
    trajectories: Vec<Vec<f64>>,
    errors: Vec<f64>,
    summary: Summary,
}

fn executed(
    problem: &Problem,
    models: &[Arc<Model>],
    u: &[f64],
    measure: ErrorMeasure,
) -> Executed {
    let trajectories = execute(problem, models, u);
    let errors: Vec<f64> = trajectories
        .iter()
        .zip(models)
        .map(|(q, m)| measure.error(problem, m, q))
        .collect();
    Executed {
        summary: Summary::of(&errors),
        trajectories,
        errors,
    }
}

/// The nominal plan: the plain solver's, or, when that does not converge, the same problem
/// finished by the coupled solver with the nominal model as its only sample (the same cost and
/// constraints, stepped in the controls, which is far better conditioned when only the torque
/// effort regularizes the motion).
struct NominalPlan {
    q: Vec<f64>,
    u: Vec<f64>,
    cost: f64,
    violation: f64,
    iterations: usize,
    status: String,
    /// The plain solver's result when the coupled solver finished the job.
    refined_from: Option<Solution>,
}

fn nominal_plan(problem: &Problem, settings: &Settings) -> Result<NominalPlan, CliError> {
    let trace = crate::trace::observer();
    let monitor = Monitor {
        observer: Some(trace),
        ..Monitor::default()
    };
    let plain = solve_batch_with(
        std::slice::from_ref(problem),
        settings,
        &CpuEvaluator,
        &monitor,
    )
    .pop()
    .expect("one problem, one solution");
    if plain.q.is_empty() {
        return Err(CliError(format!(
            "the nominal problem: {}",
            plain.status.as_str()
        )));
    }
    if plain.converged() {
        return Ok(NominalPlan {
            q: plain.q,
            u: plain.u,
            cost: plain.cost,
            violation: plain.constraint_violation,
            iterations: plain.iterations,
            status: plain.status.as_str(),
            refined_from: None,
        });
    }
    // From the plain solver's controls (when they execute at all) and from holding still; the
    // lower cost wins, the plain solver's own plan included.
    let alone = RobustProblem::new(problem.clone(), vec![problem.model.clone()])?;
    let mut candidates: Vec<RobustSolution> = [plain.u.clone(), hold_controls(&alone)]
        .iter()
        .filter_map(|u0| {
            solve_robust_observed(&alone, u0, settings, Method::FeasiblePath, trace).ok()
        })
        .filter(|r| r.cost.is_finite())
        .collect();
    candidates.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    let Some(mut refined) = candidates
        .into_iter()
        .next()
        .filter(|r| r.cost < plain.cost)
    else {
        return Ok(NominalPlan {
            q: plain.q.clone(),
            u: plain.u.clone(),
            cost: plain.cost,
            violation: plain.constraint_violation,
            iterations: plain.iterations,
            status: plain.status.as_str(),
            refined_from: None,
        });
    };
    Ok(NominalPlan {
        q: refined.q.pop().expect("one sample"),
        u: refined.u,
        cost: refined.cost,
        violation: refined.constraint_violation,
        iterations: refined.iterations,
        status: refined.status.as_str(),
        refined_from: Some(plain),
    })
}

fn models_of(nominal: &Model, samples: &[ModelSample]) -> Vec<Arc<Model>> {
    samples.iter().map(|s| Arc::new(s.apply(nominal))).collect()
}

pub fn run(args: &RobustArgs) -> Result<(), CliError> {
    args.outputs.preflight()?;
    let mut rf = file::load(&args.problem)?;
    let spec: &mut RobustSpec = &mut rf.robust;
    for (option, value, max, slot) in [
        (
            "--train-samples",
            args.train_samples,
            file::MAX_TRAIN_SAMPLES,
            &mut spec.train_samples,
        ),
        (
            "--eval-samples",
            args.eval_samples,
            file::MAX_EVAL_SAMPLES,
            &mut spec.eval_samples,
        ),
    ] {
        if let Some(n) = value {
            file::check_count(n, max).map_err(|e| CliError(format!("{option}: {e}")))?;
            *slot = n;
        }
    }
    if let Some(k) = args.seed {
        spec.seed = k;
    }
    let spec = rf.robust.clone();
    let name = rf.problem.name.clone();
    let problem = rf.problem.problems.remove(0);
    let settings = rf.problem.settings.clone();
    // The file's table was checked against its problem when it was read.
    let measure = spec.error_measure(&problem)?;
    let nominal_model: Model = (*problem.model).clone();
    let perturbation = spec.perturbation();
    let train = perturbation.sample(&nominal_model, spec.train_samples, spec.seed)?;
    let held_out = perturbation.sample(&nominal_model, spec.eval_samples, spec.held_out_seed())?;

    let start = Instant::now();
    let in_file = |e: CliError| CliError(format!("{}: {}", args.problem.display(), e.0));
    let nominal = nominal_plan(&problem, &settings).map_err(in_file)?;
    let nominal_seconds = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let rp = RobustProblem::new(problem.clone(), models_of(&nominal_model, &train))?;
    let robust_settings = spec.settings(&settings)?;
    let method = spec.method()?;
    let robust = solve_robust_observed(
        &rp,
        &nominal.u,
        &robust_settings,
        method,
        crate::trace::observer(),
    )
    .map_err(|e| in_file(e.into()))?;
    let robust_seconds = start.elapsed().as_secs_f64();

    let eval_models = models_of(&nominal_model, &held_out);
    let nominal_run = executed(&problem, &eval_models, &nominal.u, measure);
    let robust_run = executed(&problem, &eval_models, &robust.u, measure);
    let ratio = median_ratio_interval(
        &nominal_run.errors,
        &robust_run.errors,
        spec.bootstrap,
        0.95,
        spec.seed,
    );

    if let Some(out) = &args.outputs.out {
        let text = result_json(
            &problem,
            &spec,
            measure,
            &nominal,
            &robust,
            robust_seconds,
            &train,
            &held_out,
            &nominal_run,
            &robust_run,
            &ratio,
        );
        crate::output::write_atomic(out, text.to_string().as_bytes())?;
    }
    if let Some(fig) = &args.outputs.plot {
        draw(
            fig,
            &name,
            &problem,
            &eval_models,
            measure,
            &nominal_run,
            &robust_run,
            &ratio,
        )
        .map_err(|e| CliError(format!("cannot draw {}: {e}", fig.display())))?;
    }
    let text = summary(
        &name,
        &spec,
        measure,
        &nominal,
        nominal_seconds,
        &robust,
        robust_seconds,
        &nominal_run,
        &robust_run,
        &ratio,
    );
    crate::output::print_stdout(&text);
    args.outputs.say_written();
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn summary(
    name: &str,
    spec: &RobustSpec,
    measure: ErrorMeasure,
    nominal: &NominalPlan,
    nominal_seconds: f64,
    robust: &RobustSolution,
    robust_seconds: f64,
    nominal_run: &Executed,
    robust_run: &Executed,
    ratio: &RatioInterval,
) -> String {
    let mut out = format!(
        "{name}: robust plan over {} models (seed {}), judged on {} held-out models (seed {})\n",
        spec.train_samples,
        spec.seed,
        spec.eval_samples,
        spec.held_out_seed()
    );
    if let Some(plain) = &nominal.refined_from {
        out += &format!(
            "  nominal solve  plain solver: {} (cost {:.6}, {} iterations); finished by the coupled solver on the nominal model:\n",
            plain.status.as_str(),
            plain.cost,
            plain.iterations
        );
    }
    out += &format!(
        "  nominal plan   {}  cost {:.6}  violation {:.1e}  {} iterations  {:.2} s\n",
        nominal.status, nominal.cost, nominal.violation, nominal.iterations, nominal_seconds
    );
    out += &format!(
        "  robust solve   {}  cost {:.6} (task {:.6}, effort {:.6})  violation {:.1e}  {} iterations ({} multiplier updates)  {:.2} s\n",
        robust.status.as_str(),
        robust.cost,
        robust.task_cost,
        robust.effort_cost,
        robust.constraint_violation,
        robust.iterations,
        robust.outer_iterations,
        robust_seconds
    );
    let what = match measure {
        ErrorMeasure::Site => "final site distance to its target (m)",
        ErrorMeasure::State => "final-state error |(q_T − q*, v_T − v*)|",
    };
    out += &format!("  open-loop task error on held-out models: {what}\n");
    out += "                 median      quartiles              worst       mean\n";
    for (label, s) in [
        ("nominal", &nominal_run.summary),
        ("robust", &robust_run.summary),
    ] {
        out += &format!(
            "  {label:<9} {:>11.4e}  [{:.4e}, {:.4e}]  {:>10.4e} {:>10.4e}\n",
            s.median, s.lower_quartile, s.upper_quartile, s.worst, s.mean
        );
    }
    out += &format!(
        "  median ratio robust/nominal {:.3}  ({:.0}% bootstrap interval [{:.3}, {:.3}], {} resamples)\n",
        ratio.ratio,
        100.0 * ratio.level,
        ratio.lower,
        ratio.upper,
        ratio.resamples,
    );
    out
}

fn rows(values: &[f64], columns: usize) -> Value {
    Value::Array(values.chunks(columns.max(1)).map(|r| json!(r)).collect())
}

/// At most this many per-sample robust trajectories go into RESULT.json (beyond, the mean).
const MAX_SAMPLE_TRAJECTORIES: usize = 64;

#[allow(clippy::too_many_arguments)]
fn result_json(
    problem: &Problem,
    spec: &RobustSpec,
    measure: ErrorMeasure,
    nominal: &NominalPlan,
    robust: &RobustSolution,
    robust_seconds: f64,
    train: &[ModelSample],
    held_out: &[ModelSample],
    nominal_run: &Executed,
    robust_run: &Executed,
    ratio: &RatioInterval,
) -> Value {
    let (nq, nu) = (problem.model.nq(), problem.model.nu());
    let len = (problem.horizon + 1) * nq;
    let mut mean = vec![0.0; len];
    for q in &robust.q {
        for (m, x) in mean.iter_mut().zip(q) {
            *m += x / robust.q.len() as f64;
        }
    }
    let per_sample = (robust.q.len() <= MAX_SAMPLE_TRAJECTORIES)
        .then(|| Value::Array(robust.q.iter().map(|q| rows(q, nq)).collect()));
    json!({
        "timestep": problem.timestep,
        "horizon": problem.horizon,
        "error_measure": measure,
        "train_samples": spec.train_samples,
        "eval_samples": spec.eval_samples,
        "seed": spec.seed,
        "eval_seed": spec.held_out_seed(),
        "perturbation": spec.perturbation(),
        "shared_controls": rows(&robust.u, nu),
        "nominal": {
            "q": rows(&nominal.q, nq),
            "u": rows(&nominal.u, nu),
            "cost": nominal.cost,
            "constraint_violation": nominal.violation,
            "iterations": nominal.iterations,
            "status": nominal.status,
            "plain_solver_status": nominal.refined_from.as_ref().map_or(nominal.status.clone(), |p| p.status.as_str()),
            "refined_by_coupled_solver": nominal.refined_from.is_some(),
        },
        "robust": {
            "u": rows(&robust.u, nu),
            "q_mean": rows(&mean, nq),
            "q_samples": per_sample,
            "cost": robust.cost,
            "task_cost": robust.task_cost,
            "effort_cost": robust.effort_cost,
            "constraint_violation": robust.constraint_violation,
            "iterations": robust.iterations,
            "outer_iterations": robust.outer_iterations,
            "status": robust.status.as_str(),
            "wall_seconds": robust_seconds,
        },
        "train_parameters": train,
        "eval_parameters": held_out,
        "nominal_errors": nominal_run.errors,
        "robust_errors": robust_run.errors,
        "nominal_summary": nominal_run.summary,
        "robust_summary": robust_run.summary,
        "median_ratio": ratio,
    })
}

/// At most this many executed trajectories per plan are drawn in the fan.
const MAX_FAN: usize = 100;
const NOMINAL: RGBColor = RGBColor(215, 80, 40);
const ROBUST: RGBColor = RGBColor(30, 100, 190);

type Curve = Vec<(f64, f64)>;
/// A fan panel: title, (x, y) axis descriptions, the (nominal, robust) curves, the target.
type Panel = (
    String,
    (String, String),
    [Vec<Curve>; 2],
    Option<(f64, f64)>,
);

/// The fan panels: for a site error the site's path in the x–z plane (target marked), for a
/// state error every coordinate with a final target against time.
fn fans(
    problem: &Problem,
    models: &[Arc<Model>],
    measure: ErrorMeasure,
    runs: [&Executed; 2],
) -> Vec<Panel> {
    let (n, t_max, h) = (problem.model.nq(), problem.horizon, problem.timestep);
    let mut panels = Vec::new();
    match measure {
        ErrorMeasure::Site => {
            for target in problem.site_targets.iter().filter(|s| s.knot == t_max) {
                let site_name = &problem.model.sites[target.site].name;
                let curves = runs.map(|run| {
                    run.trajectories
                        .iter()
                        .zip(models)
                        .take(MAX_FAN)
                        .map(|(q, m)| {
                            let mut ws = dircol::dynamics::Workspace::new(m);
                            (0..=t_max)
                                .map(|k| {
                                    // A call that does not fit gives no point (filtered below).
                                    dircol::dynamics::forward_kinematics(
                                        m,
                                        &mut ws,
                                        &q[k * n..(k + 1) * n],
                                    )
                                    .and_then(|()| {
                                        dircol::dynamics::site_position(m, &ws, target.site)
                                    })
                                    .map_or((f64::NAN, f64::NAN), |p| (p.x, p.z))
                                })
                                .filter(|(x, z)| x.is_finite() && z.is_finite())
                                .collect()
                        })
                        .collect()
                });
                panels.push((
                    format!("site '{site_name}' path in the x–z plane"),
                    ("x (m)".to_string(), "z (m)".to_string()),
                    curves,
                    Some((target.pos[0], target.pos[2])),
                ));
            }
        }
        ErrorMeasure::State => {
            let mut joints: Vec<usize> = problem
                .configuration_targets
                .iter()
                .chain(&problem.velocity_targets)
                .filter(|s| s.knot == t_max)
                .flat_map(|s| (0..n).filter(|&i| s.weights[i] > 0.0))
                .collect();
            joints.sort_unstable();
            joints.dedup();
            for i in joints {
                let curves = runs.map(|run| {
                    run.trajectories
                        .iter()
                        .take(MAX_FAN)
                        .map(|q| {
                            (0..=t_max)
                                .map(|k| (k as f64 * h, q[k * n + i]))
                                .filter(|p| p.1.is_finite())
                                .collect()
                        })
                        .collect()
                });
                let target = problem
                    .configuration_targets
                    .iter()
                    .find(|s| s.knot == t_max && s.weights[i] > 0.0);
                let joint = &problem.model.joints[i];
                let unit = match joint.kind {
                    dircol::model::JointKind::Slide => "m",
                    _ => "rad",
                };
                panels.push((
                    format!("q[{i}] {} over time", joint.name),
                    ("time (s)".to_string(), format!("q[{i}] ({unit})")),
                    curves,
                    target.map(|s| (t_max as f64 * h, s.target[i])),
                ));
            }
        }
    }
    panels
}

fn bounds(points: impl Iterator<Item = (f64, f64)>) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let pad = |a: f64, b: f64| {
        if !(a.is_finite() && b.is_finite()) {
            return (-1.0, 1.0);
        }
        let p = if b - a > 1e-9 { 0.06 * (b - a) } else { 0.5 };
        (a - p, b + p)
    };
    (pad(x0, x1), pad(y0, y1))
}

#[allow(clippy::too_many_arguments)]
fn draw(
    path: &Path,
    name: &str,
    problem: &Problem,
    models: &[Arc<Model>],
    measure: ErrorMeasure,
    nominal: &Executed,
    robust: &Executed,
    ratio: &RatioInterval,
) -> Result<(), String> {
    let panels = fans(problem, models, measure, [nominal, robust]);
    let columns = 1 + panels.len().max(1);
    let file = crate::output::TempPath::new(path);
    let temp = file.path().to_path_buf();
    let root = SVGBackend::new(&temp, (440 * columns as u32, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let title = format!(
        "{name}: open loop on {} held-out models — median ratio robust/nominal {:.2} [{:.2}, {:.2}]",
        nominal.errors.len(),
        ratio.ratio,
        ratio.lower,
        ratio.upper
    );
    let root = root
        .titled(&title, ("sans-serif", 18))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((1, columns));
    draw_errors(&areas[0], measure, nominal, robust)?;
    for (area, (title, (x_desc, y_desc), [nom, rob], target)) in areas[1..].iter().zip(panels) {
        let all = nom.iter().chain(&rob).flatten().copied().chain(target);
        let ((x0, x1), (y0, y1)) = bounds(all);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 15))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .max_light_lines(2)
            .light_line_style(RGBColor(238, 238, 238))
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        let alpha = (8.0 / nom.len().max(1) as f64).clamp(0.08, 0.6);
        for (curves, colour, label) in [
            (&nom, NOMINAL, "nominal plan"),
            (&rob, ROBUST, "robust plan"),
        ] {
            for (i, c) in curves.iter().enumerate() {
                let series = chart
                    .draw_series(LineSeries::new(
                        c.iter().copied(),
                        colour.mix(alpha).stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?;
                if i == 0 {
                    series.label(label).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
                    });
                }
            }
        }
        if let Some(p) = target {
            chart
                .draw_series(std::iter::once(Cross::new(p, 9, BLACK.stroke_width(3))))
                .map_err(|e| e.to_string())?
                .label("target")
                .legend(|(x, y)| Cross::new((x + 9, y), 5, BLACK.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    file.commit().map_err(|e| e.0)
}

/// Box plots (quartiles, median, whiskers to the extremes) with the individual errors as a
/// jittered strip, on a log scale.
fn draw_errors<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    measure: ErrorMeasure,
    nominal: &Executed,
    robust: &Executed,
) -> Result<(), String> {
    let finite = |e: &Executed| {
        e.errors
            .iter()
            .copied()
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect::<Vec<_>>()
    };
    let (nom, rob) = (finite(nominal), finite(robust));
    let lo = nom
        .iter()
        .chain(&rob)
        .copied()
        .fold(f64::INFINITY, f64::min);
    let hi = nom.iter().chain(&rob).copied().fold(0.0, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (lo / 1.5, hi * 1.5)
    } else {
        (1e-6, 1.0)
    };
    let y_desc = match measure {
        ErrorMeasure::Site => "final distance to target (m)",
        ErrorMeasure::State => "final-state error",
    };
    let mut chart = ChartBuilder::on(area)
        .caption("task error, open loop", ("sans-serif", 15))
        .margin(10)
        .x_label_area_size(34)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..2.0, (lo..hi).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(5)
        .x_label_formatter(&|x: &f64| match (*x * 2.0).round() as i64 {
            1 => "nominal".into(),
            3 => "robust".into(),
            _ => String::new(),
        })
        .y_desc(y_desc)
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    for (centre, values, colour, summary) in [
        (0.5, &nom, NOMINAL, &nominal.summary),
        (1.5, &rob, ROBUST, &robust.summary),
    ] {
        let half = 0.22;
        // Deterministic jitter (golden-ratio sequence) keeps the figure reproducible.
        chart
            .draw_series(values.iter().enumerate().map(|(i, &e)| {
                let jitter = ((i as f64 * 0.618_034) % 1.0 - 0.5) * 0.5;
                Circle::new((centre + jitter, e), 2, colour.mix(0.45).filled())
            }))
            .map_err(|e| e.to_string())?;
        let (q1, q3) = (
            summary.lower_quartile.max(lo),
            summary.upper_quartile.max(lo),
        );
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(0.0, f64::max);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(centre - half, q1), (centre + half, q3)],
                colour.stroke_width(2),
            )))
            .map_err(|e| e.to_string())?;
        for (a, b) in [(min, q1), (q3, max)] {
            if a.is_finite() && b.is_finite() {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(centre, a), (centre, b)],
                        colour.stroke_width(1),
                    )))
                    .map_err(|e| e.to_string())?;
            }
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (centre - half, summary.median),
                    (centre + half, summary.median),
                ],
                colour.stroke_width(3),
            )))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}
