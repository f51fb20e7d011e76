//! What the two paths of `dircol solve` share: its arguments, the worker threads, and reading
//! the problem file, which says which path runs (a file with a `[contact]` table goes to
//! [`crate::contact`], any other to [`crate::solve`]). Neither path imports the other.

use crate::CliError;
use std::path::PathBuf;

/// Which evaluator runs the residuals and Gauss-Newton bands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Backend {
    /// A hardware GPU when there is one and the batch has at least 256 instances
    /// ([`crate::solve::AUTO_GPU_MIN_INSTANCES`]), else the native CPU path.
    Auto,
    /// The native CPU evaluator (f64).
    Cpu,
    /// The GPU evaluator: a hardware adapter, else the software fallback (llvmpipe).
    Gpu,
}

#[derive(clap::Args)]
pub struct SolveArgs {
    /// Problem file (TOML); see examples/*.toml and the README for the format.
    pub problem: PathBuf,
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    #[command(flatten)]
    pub outputs: crate::output::Outputs,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Contact problems: exit non-zero unless every instance meets the contact figures
    /// (unexplained force, force where inactive, loaded sites on the ground and not slipping,
    /// friction cone, and the file's `contact.min_advance`).
    #[arg(long)]
    pub check: bool,
    /// Contact problems: write a self-contained page that plays the first solved instance's
    /// motion in 3-D in a browser (three.js inlined; no network needed to view it).
    #[arg(long, value_name = "MOTION.html")]
    pub html: Option<std::path::PathBuf>,
}

/// The most worker threads `--threads` accepts, as a multiple of the cores: more only adds
/// switching (and 100000 threads never start).
pub const MAX_THREADS_PER_CORE: usize = 4;

/// Starts rayon's global pool with `threads` workers, refusing 0 and more than
/// [`MAX_THREADS_PER_CORE`] per core.
pub fn start_threads(threads: Option<usize>) -> Result<(), CliError> {
    let Some(n) = threads else { return Ok(()) };
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let limit = MAX_THREADS_PER_CORE * cores;
    if n == 0 || n > limit {
        return Err(CliError(format!(
            "--threads must be from 1 to {limit} ({MAX_THREADS_PER_CORE} per core on this \
             machine's {cores}), got {n}"
        )));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
        .map_err(|e| CliError(format!("cannot start {n} threads: {e}")))
}

/// A `solve` run's problem file, by the path that solves it.
pub enum ProblemText {
    /// A plain problem file (or batch): [`crate::solve::run`].
    Plain(String),
    /// A file with a `[contact]` table: [`crate::contact::run`].
    Contact(String),
}

/// Checks the output paths, starts the worker threads and reads the problem file.
pub fn read_problem(args: &SolveArgs) -> Result<ProblemText, CliError> {
    crate::output::preflight([
        ("--out", args.outputs.out.as_deref()),
        ("--plot", args.outputs.plot.as_deref()),
        ("--html", args.html.as_deref()),
    ])?;
    start_threads(args.threads)?;
    // A problem with a [contact] table is a contact-invariant problem (dircol::contact).
    let text = std::fs::read_to_string(&args.problem).map_err(|e| {
        CliError(format!(
            "cannot read problem file {}: {e}",
            args.problem.display()
        ))
    })?;
    Ok(if dircol::contact::file::has_contact_table(&text) {
        ProblemText::Contact(text)
    } else {
        ProblemText::Plain(text)
    })
}
