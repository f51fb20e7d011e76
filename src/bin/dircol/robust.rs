//! `dircol robust`: the nominal plan against the robust plan, both executed open loop on
//! held-out perturbed models.
//!
//! Solves the file's problem on the nominal model (the plain solver), samples `train_samples`
//! perturbed models and solves the coupled robust problem over them (shared controls), samples
//! `eval_samples` fresh models (another seed), executes both control trajectories on each,
//! and reports the task-error distributions and the ratio of medians with a bootstrap interval.
//! The figure (`--plot`) is drawn in `robust/figure.rs`.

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
use figure::draw;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

mod figure;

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
    // A mean of unit quaternions is not one: normalized, it is their chordal mean.
    for knot in mean.chunks_mut(nq) {
        dircol::dynamics::configuration::normalize(&problem.model, knot);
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
