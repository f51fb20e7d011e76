//! The `dircol` command line: `inverse` (inverse dynamics of samples), `solve` (batched
//! trajectory optimization), and friends. Every command exits non-zero with a message naming the
//! offending file and field on bad input; nothing panics on user input.

#[macro_use]
mod output;
#[cfg(feature = "gpu")]
mod bench;
mod contact;
mod filmstrip;
mod identify;
mod inverse;
mod player;
mod plot;
mod policy;
mod robust;
mod samples;
mod solve;
mod solve_args;
mod trace;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dircol",
    version,
    about = "Batched direct-collocation trajectory optimization"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inverse dynamics, mass matrix, bias and site Jacobians for a list of (q, v, a) samples.
    Inverse {
        /// Model file: MJCF (.xml) or URDF (.urdf).
        #[arg(long)]
        model: PathBuf,
        /// JSON file {"samples": [{"q": [...], "v": [...], "a": [...]}, ...]}.
        #[arg(long)]
        input: PathBuf,
        /// Where to write the result (standard output when absent).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Fit a model's inertial parameters (mass, centre of mass, inertia per body) to measured
    /// samples (q, v, a, tau) by least squares; what the samples cannot determine keeps the
    /// model's values.
    Identify {
        /// Model file (MJCF or URDF): the tree, the passive terms and the prior parameters.
        #[arg(long)]
        model: PathBuf,
        /// JSON file {"samples": [{"q": [...], "v": [...], "a": [...], "tau": [...]}, ...]}.
        #[arg(long)]
        input: PathBuf,
        /// Pull toward the model's parameters (0: only along what the samples cannot see).
        #[arg(long, default_value_t = 0.0)]
        prior_weight: f64,
        /// Where to write PARAMS.json (standard output when absent).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the identified model as MJCF (the tree, joints, sites, tendons and
        /// actuators; no geoms).
        #[arg(long)]
        model_out: Option<PathBuf>,
    },
    /// Solve the trajectory-optimization problem (or batch) of a TOML problem file. `--out`
    /// writes every instance's trajectory, controls, forces and status; `--plot` draws q and u
    /// over time (a fan for a batch).
    Solve(solve_args::SolveArgs),
    /// A robust plan over perturbed models against the nominal plan, both executed open loop on
    /// held-out models. `--out` writes controls, plans, sampled parameters and both error lists;
    /// `--plot` draws both error distributions and a fan of executed trajectories.
    Robust(robust::RobustArgs),
    /// Learn a feedback policy jointly with many optimized trajectories, or evaluate one
    /// closed loop.
    #[command(subcommand)]
    Policy(policy::PolicyCommand),
    /// Knot evaluations per second, GPU vs native CPU, per model and batch, with the
    /// per-iteration breakdown (upload, dispatch, readback, CPU solve).
    #[cfg(feature = "gpu")]
    Bench(bench::BenchArgs),
}

/// An error for the terminal: what went wrong, already in words.
#[derive(Debug)]
pub struct CliError(pub String);

impl<E: std::fmt::Display> From<E> for CliError {
    fn from(e: E) -> Self {
        CliError(e.to_string())
    }
}

/// Writes `text` to `out` (atomically), or to standard output when `out` is `None`.
pub fn write_output(out: Option<&PathBuf>, text: &str) -> Result<(), CliError> {
    match out {
        Some(path) => output::write_atomic(path, text.as_bytes()),
        None => {
            say!("{text}");
            Ok(())
        }
    }
}

/// On a headless machine (no Wayland session), Mesa's Vulkan device-select layer tries to reach
/// a Wayland compositor while `--backend auto` probes for a GPU and prints "error:
/// XDG_RUNTIME_DIR is invalid or not set" twice, though nothing failed. The layer only reorders
/// devices for a display, so it is switched off there (unless the variable is already set).
/// Runs first, while the process has one thread.
fn quiet_headless_vulkan() {
    let headless = std::env::var_os("WAYLAND_DISPLAY").is_none()
        && std::env::var_os("XDG_RUNTIME_DIR").is_none();
    if headless && std::env::var_os("NODEVICE_SELECT").is_none() {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

fn main() -> ExitCode {
    quiet_headless_vulkan();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inverse { model, input, out } => inverse::run(&model, &input, out.as_ref()),
        Command::Identify {
            model,
            input,
            prior_weight,
            out,
            model_out,
        } => identify::run(&identify::IdentifyArgs {
            model: &model,
            input: &input,
            prior_weight,
            out: out.as_deref(),
            model_out: model_out.as_deref(),
        }),
        Command::Solve(args) => match solve_args::read_problem(&args) {
            Ok(solve_args::ProblemText::Plain(text)) => solve::run(&args, text),
            Ok(solve_args::ProblemText::Contact(text)) => contact::run(&args, &text),
            Err(e) => Err(e),
        },
        Command::Robust(args) => robust::run(&args),
        Command::Policy(command) => policy::run(&command),
        #[cfg(feature = "gpu")]
        Command::Bench(args) => bench::run(&args),
    };
    match output::finish(result) {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError(message)) => {
            note!("error: {message}");
            ExitCode::from(2)
        }
    }
}

/// A build without the `gpu` feature (`.ci/run` runs these with `--no-default-features
/// --features cli`).
#[cfg(all(test, not(feature = "gpu")))]
mod tests {
    use crate::solve::choose_evaluator;
    use crate::solve_args::Backend;

    #[test]
    fn backend_gpu_says_it_was_built_without_the_gpu_feature() {
        let error = choose_evaluator(Backend::Gpu, 1).err().expect("an error");
        assert!(
            error.0.contains("built without the gpu feature"),
            "{}",
            error.0
        );
        // `auto` still solves, on the CPU.
        let cpu = choose_evaluator(Backend::Auto, 100_000).expect("the CPU");
        assert_eq!(
            cpu.describe(),
            choose_evaluator(Backend::Cpu, 1).unwrap().describe()
        );
    }
}
