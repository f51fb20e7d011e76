//! `dircol robust`: the nominal plan against the robust plan, both executed open loop on
//! held-out perturbed models.
//!
//! Solves the file's problem on the nominal model (the plain solver), samples `train_samples`
//! perturbed models and solves the coupled robust problem over them (shared controls), samples
//! `eval_samples` fresh models (another seed), executes both control trajectories on each,
//! and reports the task-error distributions and the ratio of medians with a bootstrap interval.
//! The figure (`--plot`) is drawn in `robust/figure.rs`.

use crate::CliError;
use dircol::ensemble::comparison::{Comparison, ComparisonError, Executed, NominalPlan, Overrides};
use dircol::ensemble::experiment::{ErrorMeasure, RatioInterval};
use dircol::ensemble::file::{self, RobustSpec};
use dircol::ensemble::solve::RobustSolution;
use figure::draw;
use std::path::PathBuf;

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

pub fn run(args: &RobustArgs) -> Result<(), CliError> {
    args.outputs.preflight()?;
    let mut rf = file::load(&args.problem)?;
    let overrides = Overrides {
        train_samples: args.train_samples,
        eval_samples: args.eval_samples,
        seed: args.seed,
    };
    overrides
        .apply(&mut rf.robust)
        .map_err(|(name, e)| CliError(format!("--{}: {e}", name.replace('_', "-"))))?;
    let name = rf.problem.name.clone();
    let c = Comparison::run(&rf, crate::trace::observer()).map_err(|e| match e {
        ComparisonError::Setup(e) => CliError(e.to_string()),
        ComparisonError::Solve(e) => CliError(format!("{}: {e}", args.problem.display())),
    })?;
    if let Some(out) = &args.outputs.out {
        crate::output::write_atomic(out, c.to_json().to_string().as_bytes())?;
    }
    if let Some(fig) = &args.outputs.plot {
        draw(
            fig,
            &name,
            &c.problem,
            &c.eval_models,
            c.measure,
            &c.nominal_run,
            &c.robust_run,
            &c.ratio,
        )
        .map_err(|e| CliError(format!("cannot draw {}: {e}", fig.display())))?;
    }
    let text = summary(
        &name,
        &c.spec,
        c.measure,
        &c.nominal,
        c.nominal_seconds,
        &c.robust,
        c.robust_seconds,
        &c.nominal_run,
        &c.robust_run,
        &c.ratio,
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
