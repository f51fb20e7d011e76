//! The experiment `dircol robust` runs (and `dircol.robust` in Python): the nominal plan
//! against the robust plan, both executed open loop on held-out perturbed models.
//!
//! [`Comparison::run`] solves the file's problem on the nominal model (the plain solver),
//! samples `train_samples` perturbed models and solves the coupled robust problem over them
//! (shared controls), samples `eval_samples` fresh models (another seed), executes both control
//! trajectories on each, and compares the task-error distributions by the ratio of medians
//! with a bootstrap interval. [`Comparison::to_json`] is RESULT.json.

use super::experiment::{execute, median_ratio_interval, ErrorMeasure, RatioInterval, Summary};
use super::file::{check_count, RobustFile, RobustSpec, MAX_EVAL_SAMPLES, MAX_TRAIN_SAMPLES};
use super::sampling::ModelSample;
use super::solve::{hold_controls, solve_robust_observed, Method, RobustSolution};
use super::{EnsembleError, RobustProblem};
use crate::eval::CpuEvaluator;
use crate::model::Model;
use crate::problem::{FieldError, Problem};
use crate::solver::{solve_batch_with, Monitor, Observer, Settings, Solution};
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Instant;

/// What a caller may change of a file's `[robust]` table (the command line's
/// `--train-samples`, `--eval-samples`, `--seed`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Overrides {
    /// Models the robust plan is optimized over (`robust.train_samples`).
    pub train_samples: Option<usize>,
    /// Held-out models both plans are executed on (`robust.eval_samples`).
    pub eval_samples: Option<usize>,
    /// Seed of the training models (`robust.seed`).
    pub seed: Option<u64>,
}

impl Overrides {
    /// Sets what is given in `spec`, each count checked against its limit; an error names the
    /// override (`train_samples` or `eval_samples`) and what is wrong.
    pub fn apply(&self, spec: &mut RobustSpec) -> Result<(), (&'static str, String)> {
        for (name, value, max, slot) in [
            (
                "train_samples",
                self.train_samples,
                MAX_TRAIN_SAMPLES,
                &mut spec.train_samples,
            ),
            (
                "eval_samples",
                self.eval_samples,
                MAX_EVAL_SAMPLES,
                &mut spec.eval_samples,
            ),
        ] {
            if let Some(n) = value {
                check_count(n, max).map_err(|e| (name, e))?;
                *slot = n;
            }
        }
        if let Some(k) = self.seed {
            spec.seed = k;
        }
        Ok(())
    }
}

/// The nominal plan: the plain solver's, or, when that does not converge, the same problem
/// finished by the coupled solver with the nominal model as its only sample (the same cost and
/// constraints, stepped in the controls, which is far better conditioned when only the torque
/// effort regularizes the motion).
#[derive(Clone, Debug)]
pub struct NominalPlan {
    /// Configurations, (T+1) × nq row-major.
    pub q: Vec<f64>,
    /// Controls at knots 1..T−1, (T−1) × nu row-major.
    pub u: Vec<f64>,
    /// Σ of the soft cost terms.
    pub cost: f64,
    /// Largest hard-constraint violation.
    pub violation: f64,
    /// Iterations of the solver that gave the plan.
    pub iterations: usize,
    /// [`Status::as_str`](crate::solver::Status::as_str) of that solver.
    pub status: String,
    /// The plain solver's result when the coupled solver finished the job.
    pub refined_from: Option<Solution>,
}

/// The nominal plan of `problem` (see [`NominalPlan`]); iterations go to `observer`.
pub fn nominal_plan(
    problem: &Problem,
    settings: &Settings,
    observer: &dyn Observer,
) -> Result<NominalPlan, EnsembleError> {
    let monitor = Monitor {
        observer: Some(observer),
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
        return Err(EnsembleError::Invalid(FieldError::new(
            "the nominal problem",
            plain.status.as_str(),
        )));
    }
    let as_is = |plain: Solution| NominalPlan {
        cost: plain.cost,
        violation: plain.constraint_violation,
        iterations: plain.iterations,
        status: plain.status.as_str(),
        q: plain.q,
        u: plain.u,
        refined_from: None,
    };
    if plain.converged() {
        return Ok(as_is(plain));
    }
    // From the plain solver's controls (when they execute at all) and from holding still; the
    // lower cost wins, the plain solver's own plan included.
    let alone = RobustProblem::new(problem.clone(), vec![problem.model.clone()])?;
    let mut candidates: Vec<RobustSolution> = [plain.u.clone(), hold_controls(&alone)]
        .iter()
        .filter_map(|u0| {
            solve_robust_observed(&alone, u0, settings, Method::FeasiblePath, observer).ok()
        })
        .filter(|r| r.cost.is_finite())
        .collect();
    candidates.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    let Some(mut refined) = candidates
        .into_iter()
        .next()
        .filter(|r| r.cost < plain.cost)
    else {
        return Ok(as_is(plain));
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

/// One plan executed on the held-out models.
#[derive(Clone, Debug)]
pub struct Executed {
    /// Each model's configurations, (T+1) × nq row-major.
    pub trajectories: Vec<Vec<f64>>,
    /// Each model's task error.
    pub errors: Vec<f64>,
    /// The errors' distribution.
    pub summary: Summary,
}

impl Executed {
    /// Controls `u` executed open loop from `problem`'s start on each of `models`.
    pub fn of(problem: &Problem, models: &[Arc<Model>], u: &[f64], measure: ErrorMeasure) -> Self {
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
}

/// The nominal and the robust plan, judged on held-out models.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// The nominal problem.
    pub problem: Problem,
    /// The `[robust]` table it ran with.
    pub spec: RobustSpec,
    /// How the task error is measured.
    pub measure: ErrorMeasure,
    /// The nominal plan.
    pub nominal: NominalPlan,
    /// Wall time of the nominal plan (s).
    pub nominal_seconds: f64,
    /// The robust plan.
    pub robust: RobustSolution,
    /// Wall time of the robust solve (s).
    pub robust_seconds: f64,
    /// The training models' parameters.
    pub train: Vec<ModelSample>,
    /// The held-out models' parameters.
    pub held_out: Vec<ModelSample>,
    /// The held-out models.
    pub eval_models: Vec<Arc<Model>>,
    /// The nominal plan on the held-out models.
    pub nominal_run: Executed,
    /// The robust plan on the held-out models.
    pub robust_run: Executed,
    /// Median error robust / nominal, with its bootstrap interval.
    pub ratio: RatioInterval,
}

/// The error of a stage of [`Comparison::run`]: `Setup` (the table against the problem, the
/// sampling) stands alone; `Solve` (the nominal and the robust solve) is about the problem file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ComparisonError {
    /// The error measure, the sampled models, the robust settings or method.
    #[error(transparent)]
    Setup(EnsembleError),
    /// The nominal plan or the robust solve.
    #[error(transparent)]
    Solve(EnsembleError),
}

fn models_of(nominal: &Model, samples: &[ModelSample]) -> Vec<Arc<Model>> {
    samples.iter().map(|s| Arc::new(s.apply(nominal))).collect()
}

/// At most this many per-sample robust trajectories go into RESULT.json (beyond, the mean).
pub const MAX_SAMPLE_TRAJECTORIES: usize = 64;

fn rows(values: &[f64], columns: usize) -> Value {
    Value::Array(values.chunks(columns.max(1)).map(|r| json!(r)).collect())
}

impl Comparison {
    /// Runs the experiment of a robust problem file (see the module's documentation); the
    /// solvers' iterations go to `observer`.
    pub fn run(file: &RobustFile, observer: &dyn Observer) -> Result<Self, ComparisonError> {
        let spec = file.robust.clone();
        let problem = file.problem.problems[0].clone();
        let settings = &file.problem.settings;
        let setup = ComparisonError::Setup;
        let solving = ComparisonError::Solve;
        // The file's table was checked against its problem when it was read.
        let measure = spec.error_measure(&problem).map_err(setup)?;
        let nominal_model: Model = (*problem.model).clone();
        let perturbation = spec.perturbation();
        let train = perturbation
            .sample(&nominal_model, spec.train_samples, spec.seed)
            .map_err(setup)?;
        let held_out = perturbation
            .sample(&nominal_model, spec.eval_samples, spec.held_out_seed())
            .map_err(setup)?;

        let start = Instant::now();
        let nominal = nominal_plan(&problem, settings, observer).map_err(solving)?;
        let nominal_seconds = start.elapsed().as_secs_f64();
        let start = Instant::now();
        let rp = RobustProblem::new(problem.clone(), models_of(&nominal_model, &train))
            .map_err(setup)?;
        let robust_settings = spec.settings(settings).map_err(setup)?;
        let method = spec.method().map_err(setup)?;
        let robust = solve_robust_observed(&rp, &nominal.u, &robust_settings, method, observer)
            .map_err(solving)?;
        let robust_seconds = start.elapsed().as_secs_f64();

        let eval_models = models_of(&nominal_model, &held_out);
        let nominal_run = Executed::of(&problem, &eval_models, &nominal.u, measure);
        let robust_run = Executed::of(&problem, &eval_models, &robust.u, measure);
        let ratio = median_ratio_interval(
            &nominal_run.errors,
            &robust_run.errors,
            spec.bootstrap,
            0.95,
            spec.seed,
        );
        Ok(Comparison {
            problem,
            spec,
            measure,
            nominal,
            nominal_seconds,
            robust,
            robust_seconds,
            train,
            held_out,
            eval_models,
            nominal_run,
            robust_run,
            ratio,
        })
    }

    /// RESULT.json of `dircol robust --out` (docs/reference/robust.md names its fields).
    pub fn to_json(&self) -> Value {
        let (problem, spec, robust) = (&self.problem, &self.spec, &self.robust);
        let (nominal, nominal_run, robust_run) =
            (&self.nominal, &self.nominal_run, &self.robust_run);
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
            crate::dynamics::configuration::normalize(&problem.model, knot);
        }
        let per_sample = (robust.q.len() <= MAX_SAMPLE_TRAJECTORIES)
            .then(|| Value::Array(robust.q.iter().map(|q| rows(q, nq)).collect()));
        json!({
            "timestep": problem.timestep,
            "horizon": problem.horizon,
            "error_measure": self.measure,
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
                "wall_seconds": self.robust_seconds,
            },
            "train_parameters": self.train,
            "eval_parameters": self.held_out,
            "nominal_errors": nominal_run.errors,
            "robust_errors": robust_run.errors,
            "nominal_summary": nominal_run.summary,
            "robust_summary": robust_run.summary,
            "median_ratio": self.ratio,
        })
    }
}
