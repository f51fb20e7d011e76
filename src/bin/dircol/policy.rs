//! `dircol policy train` and `dircol policy eval`: a feedback policy learned jointly with many
//! optimized trajectories, and its closed-loop evaluation from initial states it never saw.

use crate::{plot, CliError};
use dircol::eval::CpuEvaluator;
use dircol::policy::evaluation::{Evaluation, EvaluationError};
use dircol::policy::file::{self, PolicyFile};
use dircol::policy::online::{Mode, OnlineExperiment, Robots};
use dircol::policy::train::{Event, IterationRecord};
use dircol::policy::{store, train, Method, Output, Policy, TrainOptions};
use dircol::solver::{Solution, Status};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use plotters::prelude::*;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

#[derive(clap::Subcommand)]
pub enum PolicyCommand {
    /// Train a policy on a problem file with a [policy] table (see examples/cartpole_policy.toml).
    Train(TrainArgs),
    /// Roll a policy out closed loop from fresh initial states; print success rate and cost.
    /// `--out` writes {"success_rate", "successes", "costs", ...}; `--plot` draws the
    /// closed-loop trajectories.
    Eval(EvalArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// Alternate batched trajectory solves (with the "stay close to the policy" term) and
    /// regression with noise injection through the feedback gains.
    Joint,
    /// Regression on independently optimized trajectories, no joint term, no noise (baseline).
    Plain,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputArg {
    /// The controls u, applied as torques.
    Controls,
    /// The desired next state (as the acceleration reaching it), realized under a model of the
    /// robot: the interactive policy of `policy eval --online`.
    NextState,
}

#[derive(clap::Args)]
pub struct TrainArgs {
    /// Problem file (TOML) with a [policy] table.
    pub problem: PathBuf,
    /// Trajectories optimized with the policy (overrides policy.trajectories).
    #[arg(long, value_name = "N")]
    pub trajectories: Option<usize>,
    /// Where to write the policy (safetensors).
    #[arg(long, value_name = "POLICY", default_value = "policy.safetensors")]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "joint")]
    pub method: MethodArg,
    /// What the policy outputs (overrides policy.output; default controls).
    #[arg(long, value_enum)]
    pub output: Option<OutputArg>,
    /// Noisy copies per sample and epoch (overrides policy.noise_copies; 0: no noise). The
    /// plain method defaults to 0.
    #[arg(long, value_name = "C")]
    pub noise_copies: Option<usize>,
    /// Alternations (overrides policy.iterations).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Regression epochs per alternation (overrides policy.epochs).
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Seed of training states, weights and noise (overrides policy.seed).
    #[arg(long, value_name = "K")]
    pub seed: Option<u64>,
    /// Draw the learning curve (loss per epoch, validation success per alternation) as SVG.
    #[arg(long, value_name = "CURVE.svg")]
    pub plot: Option<PathBuf>,
    /// Write the learning curve as JSON.
    #[arg(long, value_name = "CURVE.json")]
    pub curve: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct EvalArgs {
    /// Policy file (safetensors) written by `dircol policy train`.
    pub policy: PathBuf,
    /// The problem file the policy was trained on (task, initial-state ranges, success).
    pub problem: PathBuf,
    /// Initial states to evaluate (overrides policy.eval_states).
    #[arg(long, value_name = "E")]
    pub initial_states: Option<usize>,
    /// Seed of the initial states (default: policy.seed + 1; evaluation states come from their
    /// own stream, so even the training seed gives states training never saw).
    #[arg(long, value_name = "K")]
    pub seed: Option<u64>,
    /// Run the online-learning experiment instead: each initial state on a robot whose body
    /// masses are off by up to --mass-spread (or the --true-model), driven four ways (torques;
    /// the desired next state realized under the nominal, the online-identified and the true
    /// model).
    #[arg(long)]
    pub online: bool,
    /// With --online: the relative spread of the robots' masses (each body's mass and inertia
    /// scaled by U(1 − s, 1 + s)).
    #[arg(long, value_name = "S", default_value_t = 0.4, requires = "online")]
    pub mass_spread: f64,
    /// With --online: the largest shift of each body's centre of mass along each axis, in
    /// metres (U(−D, D) per axis).
    #[arg(long, value_name = "D", default_value_t = 0.0, requires = "online")]
    pub com_shift: f64,
    /// With --online: the seed of the robots' masses.
    #[arg(long, value_name = "SEED", default_value_t = 1, requires = "online")]
    pub perturb: u64,
    /// With --online: one true robot for every instance instead of random masses, a model file
    /// (MJCF or URDF) with the problem model's topology, or a problem file (TOML) whose model
    /// is used.
    #[arg(long, value_name = "TRUE", requires = "online", conflicts_with_all = ["mass_spread", "perturb", "com_shift"])]
    pub true_model: Option<PathBuf>,
    /// With --online: the controls policy whose torques are the baseline (row "torque"), when
    /// POLICY is a next-state policy (a controls POLICY is its own baseline).
    #[arg(long, value_name = "TORQUE_POLICY", requires = "online")]
    pub baseline: Option<PathBuf>,
    #[command(flatten)]
    pub outputs: crate::output::Outputs,
}

/// Closed-loop runs drawn by `eval --plot`.
const MAX_PLOTTED: usize = 48;

pub fn run(command: &PolicyCommand) -> Result<(), CliError> {
    match command {
        PolicyCommand::Train(args) => run_train(args),
        PolicyCommand::Eval(args) => run_eval(args),
    }
}

fn load(path: &Path) -> Result<PolicyFile, CliError> {
    file::load(path).map_err(|e| CliError(e.to_string()))
}

fn run_train(args: &TrainArgs) -> Result<(), CliError> {
    crate::output::preflight([
        ("--out", Some(args.out.as_path())),
        ("--plot", args.plot.as_deref()),
        ("--curve", args.curve.as_deref()),
    ])?;
    let mut file = load(&args.problem)?;
    let spec = &mut file.policy;
    for (option, value, max, slot) in [
        (
            "--trajectories",
            args.trajectories,
            file::MAX_TRAJECTORIES,
            &mut spec.trajectories,
        ),
        (
            "--iterations",
            args.iterations,
            file::MAX_ITERATIONS,
            &mut spec.iterations,
        ),
        ("--epochs", args.epochs, file::MAX_EPOCHS, &mut spec.epochs),
    ] {
        if let Some(n) = value {
            file::check_count(n, max).map_err(|e| CliError(format!("{option}: {e}")))?;
            *slot = n;
        }
    }
    if let Some(k) = args.seed {
        spec.seed = k;
    }
    if let Some(output) = args.output {
        spec.output = match output {
            OutputArg::Controls => Output::Controls,
            OutputArg::NextState => Output::NextState,
        };
    }
    let base = file.problem.problems[0].clone();
    let method = match args.method {
        MethodArg::Joint => Method::Joint,
        MethodArg::Plain => Method::Plain,
    };
    if let Some(n) = args.noise_copies {
        file::check_noise_copies(n).map_err(|e| CliError(format!("--noise-copies: {e}")))?;
    }
    let noise_copies = args.noise_copies.unwrap_or(match method {
        Method::Joint => spec.noise_copies,
        Method::Plain => 0,
    });
    if noise_copies > 0 && spec.noise.len() != 2 * base.model.nv() {
        return Err(CliError(format!(
            "--noise-copies: noise injection needs policy.noise in {} ({} standard deviations \
             of (q, v), 2·nv)",
            args.problem.display(),
            2 * base.model.nv()
        )));
    }
    let spec = spec.clone();
    let (iterations, epochs) = match method {
        Method::Joint => (spec.iterations, spec.epochs),
        Method::Plain => (1, spec.iterations * spec.epochs),
    };
    note!(
        "training a {:?} policy ({}) on {} trajectories of {}: {} alternation(s) × {} epochs, \
         {} noisy cop{} per sample",
        method,
        spec.hidden
            .iter()
            .map(|w| w.to_string())
            .collect::<Vec<_>>()
            .join("×"),
        spec.trajectories,
        file.problem.name,
        iterations,
        epochs,
        noise_copies,
        if noise_copies == 1 { "y" } else { "ies" }
    );
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        ProgressBar::with_draw_target(
            Some((iterations * (epochs + 1)) as u64),
            ProgressDrawTarget::stderr(),
        )
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {elapsed} (eta {eta})  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let lines = Mutex::new(Vec::<String>::new());
    let on_event = |event: Event| match event {
        Event::Solving {
            iteration,
            done,
            total,
        } => {
            bar.set_message(format!("alternation {iteration}: solving {done}/{total}"));
            if done == total {
                bar.inc(1);
            }
        }
        Event::Epoch {
            iteration,
            epoch,
            loss,
        } => {
            bar.set_message(format!(
                "alternation {iteration}: epoch {epoch} loss {loss:.3e}"
            ));
            bar.inc(1);
        }
        Event::Iteration(r) => {
            let line = curve_line(&r);
            bar.println(&line);
            if bar.is_hidden() {
                note!("{line}");
            }
            lines
                .lock()
                .expect("no panics while holding the lock")
                .push(line);
        }
    };
    note!("{}", curve_header());
    let report = train(
        &base,
        &file.problem.settings,
        &spec,
        &TrainOptions {
            method,
            noise_copies,
        },
        &CpuEvaluator,
        &on_event,
    )
    .map_err(|e| {
        bar.finish_and_clear();
        CliError(format!(
            "{}: {e} (nothing was written)",
            args.problem.display()
        ))
    })?;
    bar.finish_and_clear();
    // Files first (each through a temporary file renamed over the target), the summary after.
    let bytes = store::to_bytes(&report.policy).map_err(|e| {
        CliError(format!(
            "{}: the trained policy cannot be written: {e}",
            args.problem.display()
        ))
    })?;
    crate::output::write_atomic(&args.out, &bytes)?;
    if let Some(path) = &args.curve {
        let value = json!({
            "method": format!("{method:?}").to_lowercase(),
            "noise_copies": noise_copies,
            "seconds": report.seconds,
            "epoch_losses": report.epoch_losses,
            "iterations": report.iterations.iter().map(|r| json!({
                "iteration": r.iteration,
                "converged": r.converged,
                "trajectory_cost": r.trajectory_cost,
                "trajectory_success": r.trajectory_success,
                "mismatch_before": if r.mismatch_before.is_finite() { json!(r.mismatch_before) } else { json!(null) },
                "mismatch_after": r.mismatch_after,
                "loss": r.loss,
                "validation_success": r.validation_success,
                "seconds": r.seconds,
            })).collect::<Vec<_>>(),
        });
        crate::write_output(Some(path), &serde_json::to_string_pretty(&value)?)?;
    }
    if let Some(path) = &args.plot {
        draw_curve(path, &report.epoch_losses, &report.iterations, epochs)?;
    }
    say!(
        "trained in {:.1} s ({} alternations, final validation success {:.0}%), wrote {}",
        report.seconds,
        report.iterations.len(),
        100.0
            * report
                .iterations
                .last()
                .map_or(0.0, |r| r.validation_success),
        args.out.display()
    );
    if noise_copies > 0 {
        say!(
            "feedback gains: multiplier-fit stationarity residual ≤ {:.1e} (relative)",
            report.gain_stationarity
        );
    }
    for path in [&args.curve, &args.plot].into_iter().flatten() {
        say!("  wrote {}", path.display());
    }
    Ok(())
}

fn curve_header() -> String {
    "alt  converged  traj ok  traj cost  mismatch before → after  loss       validation  time"
        .into()
}

fn curve_line(r: &IterationRecord) -> String {
    let before = if r.mismatch_before.is_finite() {
        format!("{:.2e}", r.mismatch_before)
    } else {
        "—".into()
    };
    format!(
        "{:3}  {:9}  {:6.0}%  {:9.3}  {:>8} → {:.2e}       {:.3e}  {:9.0}%  {:.1} s",
        r.iteration,
        r.converged,
        100.0 * r.trajectory_success,
        r.trajectory_cost,
        before,
        r.mismatch_after,
        r.loss,
        100.0 * r.validation_success,
        r.seconds
    )
}

fn draw_curve(
    path: &Path,
    losses: &[f64],
    records: &[IterationRecord],
    epochs: usize,
) -> Result<(), CliError> {
    plot::svg(path, (900, 360), |root| {
        let panels = root.split_evenly((1, 2));
        let finite: Vec<f64> = losses
            .iter()
            .copied()
            .filter(|l| l.is_finite() && *l > 0.0)
            .collect();
        let (lo, hi) = finite
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &l| (a.min(l), b.max(l)));
        if !finite.is_empty() {
            let mut chart = ChartBuilder::on(&panels[0])
                .caption("training loss per epoch", ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(60)
                .build_cartesian_2d(
                    0f64..losses.len().max(1) as f64,
                    (lo * 0.8..hi * 1.2).log_scale(),
                )
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("epoch")
                .draw()
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(
                    losses
                        .iter()
                        .enumerate()
                        .filter(|(_, l)| l.is_finite() && **l > 0.0)
                        .map(|(i, &l)| (i as f64 + 1.0, l)),
                    BLUE.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
        }
        let mut chart = ChartBuilder::on(&panels[1])
            .caption("closed-loop validation success", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..(records.len() * epochs).max(1) as f64, 0f64..100f64)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("%")
            .draw()
            .map_err(|e| e.to_string())?;
        let points: Vec<(f64, f64)> = records
            .iter()
            .enumerate()
            .map(|(i, r)| (((i + 1) * epochs) as f64, 100.0 * r.validation_success))
            .collect();
        chart
            .draw_series(LineSeries::new(points.iter().copied(), RED.stroke_width(2)))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, RED.filled())))
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

fn run_eval(args: &EvalArgs) -> Result<(), CliError> {
    args.outputs.preflight()?;
    let file = load(&args.problem)?;
    if let Some(n) = args.initial_states {
        file::check_count(n, file::MAX_STATES)
            .map_err(|e| CliError(format!("--initial-states: {e}")))?;
    }
    let policy =
        store::load_for(&args.policy, &file.base().model).map_err(|e| CliError(e.to_string()))?;
    if args.online {
        return run_online(args, &file, &policy);
    }
    if args.baseline.is_some() || args.true_model.is_some() {
        return Err(CliError("--baseline and --true-model need --online".into()));
    }
    let evaluation =
        Evaluation::run(&file, &policy, args.initial_states, args.seed).map_err(|e| match e {
            EvaluationError::Count(e) => CliError(format!("--initial-states: {e}")),
            EvaluationError::Problem(e) => CliError(format!("{}: {e}", args.problem.display())),
            EvaluationError::Policy(e) => CliError(format!("{}: {e}", args.policy.display())),
        })?;
    let (problems, runs, wall) = (
        &evaluation.problems,
        &evaluation.runs,
        evaluation.wall_seconds,
    );
    let count = runs.len();
    let successes = evaluation.successes();
    let rate = evaluation.success_rate();
    let mut costs: Vec<f64> = runs.iter().filter_map(|r| r.cost).collect();
    costs.sort_by(f64::total_cmp);
    let median = if costs.is_empty() {
        f64::NAN
    } else {
        costs[costs.len() / 2]
    };
    if let Some(path) = &args.outputs.out {
        let value = evaluation.to_json();
        crate::write_output(Some(path), &serde_json::to_string_pretty(&value)?)?;
    }
    if let Some(path) = &args.outputs.plot {
        // A representative prefix (the states are i.i.d.), so the figure stays small.
        let shown = runs.len().min(MAX_PLOTTED);
        let solutions: Vec<Solution> = runs[..shown]
            .iter()
            .map(|r| Solution {
                q: r.q.clone(),
                u: r.u.clone(),
                tau: Vec::new(),
                cost: r.cost.unwrap_or(f64::NAN),
                constraint_violation: 0.0,
                iterations: 0,
                outer_iterations: 0,
                status: Status::Converged,
                dynamics_multipliers: None,
                evaluations: Default::default(),
            })
            .collect();
        let title = format!(
            "{} closed loop: {:.0}% of {count} succeed (first {shown} drawn)",
            file.problem.name,
            100.0 * rate
        );
        plot::draw(
            path,
            &title,
            &problems[..shown],
            &solutions,
            solutions.len(),
        )?;
    }
    say!(
        "{}: {} of {count} initial states succeed ({:.1}%), cost median {:.3} (min {:.3}, max {:.3}), {} diverged, {:.2} s",
        file.problem.name,
        successes.iter().filter(|&&s| s).count(),
        100.0 * rate,
        median,
        costs.first().copied().unwrap_or(f64::NAN),
        costs.last().copied().unwrap_or(f64::NAN),
        runs.iter().filter(|r| r.cost.is_none()).count(),
        wall
    );
    args.outputs.say_written();
    Ok(())
}

/// The robot of `--true-model`: a model file, or a problem file's model.
fn true_model(path: &Path) -> Result<dircol::model::Model, CliError> {
    if path.extension().is_some_and(|e| e == "toml") {
        let problem = dircol::problem::file::load(path)
            .map_err(|e| CliError(format!("--true-model: {e}")))?;
        return Ok((*problem.problems[0].model).clone());
    }
    dircol::model::load(path).map_err(|e| CliError(format!("--true-model: {}", e.in_file(path))))
}

/// `policy eval --online`: the four controllers on perturbed robots.
fn run_online(args: &EvalArgs, file: &PolicyFile, policy: &Policy) -> Result<(), CliError> {
    let start = std::time::Instant::now();
    let nominal = &file.base().model;
    let baseline = match &args.baseline {
        Some(path) => Some(store::load_for(path, nominal).map_err(|e| CliError(e.to_string()))?),
        None => None,
    };
    let robots = match &args.true_model {
        Some(path) => {
            let model = true_model(path)?;
            // The same check the policy gets: the robot must have the problem model's topology.
            policy
                .check_model(&model)
                .map_err(|e| CliError(format!("--true-model {}: {e}", path.display())))?;
            Robots::Given(Box::new(model))
        }
        None => Robots::Perturbed {
            spread: args.mass_spread,
            com_shift: args.com_shift,
            seed: args.perturb,
        },
    };
    let experiment = OnlineExperiment::for_file(
        file,
        policy,
        baseline.as_ref(),
        args.initial_states,
        args.seed,
        robots,
    )
    .map_err(|e| CliError(format!("{}: {e}", args.problem.display())))?;
    if let Some(path) = &args.outputs.out {
        let value = serde_json::json!({"online": experiment.to_json()});
        crate::write_output(Some(path), &serde_json::to_string_pretty(&value)?)?;
    }
    if let Some(path) = &args.outputs.plot {
        draw_online(path, &experiment, file.base())?;
    }
    let rates = experiment.success_rates();
    let robots = match &experiment.robots {
        Robots::Perturbed {
            spread,
            com_shift,
            seed,
        } => {
            let shift = if *com_shift > 0.0 {
                format!(", centres of mass moved up to {com_shift} m per axis")
            } else {
                String::new()
            };
            format!("masses within ±{:.0}%{shift} (seed {seed})", 100.0 * spread)
        }
        Robots::Given(model) => format!("the true model '{}'", model.name),
    };
    say!(
        "{}: {} initial states, {robots}, {:.1} s",
        file.problem.name,
        experiment.runs.len(),
        start.elapsed().as_secs_f64()
    );
    for (mode, rate) in Mode::ALL.iter().zip(rates) {
        let what = match mode {
            Mode::Torque => "policy torques",
            Mode::Nominal => "next state, nominal model",
            Mode::Online => "next state, model learned online",
            Mode::True => "next state, true model",
        };
        match rate {
            Some(rate) => say!("  {:<34} {:5.1}% succeed", what, 100.0 * rate),
            None => say!(
                "  {:<34}     –  (no controls policy: give --baseline)",
                what
            ),
        }
    }
    args.outputs.say_written();
    Ok(())
}

/// Closed-loop runs drawn by `eval --online --plot`, per controller.
const MAX_ONLINE_PLOTTED: usize = 24;

/// `eval --online --plot`: what the first robot's online estimate learns, step by step, against
/// the truth (dashed): the total mass and each body's first moment |m·c| (the combinations a
/// motion shows; a link's mass alone often is not); and the last coordinate of the first runs,
/// driven by the policy's torques and by the online-learning controller.
fn draw_online(
    path: &Path,
    experiment: &OnlineExperiment,
    problem: &dircol::problem::Problem,
) -> Result<(), CliError> {
    use dircol::identify::PER_BODY;
    plot::svg(path, (1200, 360), |root| {
        let panels = root.split_evenly((1, 3));
        let h = problem.timestep;
        let model = &problem.model;
        let Some(first) = experiment.runs.first() else {
            return Err("no runs to draw".into());
        };
        let estimates = &first[2].as_ref().ok_or("no online run to draw")?.estimates;
        let end = (estimates.len() as f64 * h).max(h);
        let robot = &experiment.truths[0];
        let truth = dircol::identify::parameters(robot);
        let bodies = model.bodies.len();
        let total = |p: &[f64]| (0..bodies).map(|b| p[PER_BODY * b]).sum::<f64>();
        let moment = |p: &[f64], b: usize| {
            let h = &p[PER_BODY * b + 1..PER_BODY * b + 4];
            (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt()
        };
        // (panel, caption, unit, series: (label, value of a parameter vector)).
        type Of<'a> = Box<dyn Fn(&[f64]) -> f64 + 'a>;
        let moments: Vec<(String, Of)> = (0..bodies)
            .filter(|&b| moment(&truth, b) > 1e-9)
            .map(|b| {
                let of: Of = Box::new(move |p: &[f64]| moment(p, b));
                (model.bodies[b].name.clone(), of)
            })
            .collect();
        let totals: Vec<(String, Of)> = vec![("Σ m".to_string(), Box::new(total))];
        for (panel, caption, unit, series) in [
            (&panels[0], "total mass, identified online", "kg", totals),
            (
                &panels[1],
                "first moments |m·c|, identified online",
                "kg·m",
                moments,
            ),
        ] {
            let top = series
                .iter()
                .flat_map(|(_, of)| estimates.iter().map(|p| of(p)).chain([of(&truth)]))
                .filter(|x| x.is_finite())
                .fold(0.0f64, f64::max);
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(55)
                .build_cartesian_2d(0f64..end, 0f64..top * 1.2 + 1e-9)
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("time (s)")
                .y_desc(unit)
                .draw()
                .map_err(|e| e.to_string())?;
            for (k, (label, of)) in series.iter().enumerate() {
                let colour = Palette99::pick(k).to_rgba();
                let target = of(&truth);
                chart
                    .draw_series(LineSeries::new(
                        estimates
                            .iter()
                            .enumerate()
                            .map(|(t, p)| ((t + 1) as f64 * h, of(p))),
                        colour.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(format!("{label} (true {target:.3}, dashed)"))
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, target), (end, target)],
                        6,
                        4,
                        colour.stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
        let n = model.nq();
        let last = n - 1;
        let shown = &experiment.runs[..experiment.runs.len().min(MAX_ONLINE_PLOTTED)];
        let values = shown
            .iter()
            .flat_map(|r| [&r[0], &r[2]])
            .flatten()
            .flat_map(|run| run.q.iter().skip(last).step_by(n).copied())
            .filter(|x| x.is_finite());
        let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let (lo, hi) = if lo < hi { (lo, hi) } else { (-1.0, 1.0) };
        let span = problem.horizon as f64 * h;
        let rates = experiment.success_rates();
        let mut chart = ChartBuilder::on(&panels[2])
            .caption(
                format!(
                    "{} closed loop: torques {} (red), online {} (blue)",
                    model.qpos_names()[last],
                    rates[0].map_or("–".to_string(), |r| format!("{:.0}%", 100.0 * r)),
                    rates[2].map_or("–".to_string(), |r| format!("{:.0}%", 100.0 * r)),
                ),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..span, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .draw()
            .map_err(|e| e.to_string())?;
        for (mode, colour) in [(0, RED), (2, BLUE)] {
            for run in shown.iter().filter_map(|r| r[mode].as_ref()) {
                chart
                    .draw_series(LineSeries::new(
                        run.q
                            .iter()
                            .skip(last)
                            .step_by(n)
                            .enumerate()
                            .filter(|(_, x)| x.is_finite())
                            .map(|(t, &x)| ((t as f64 - 1.0) * h, x)),
                        colour.mix(0.5).stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    })
}
