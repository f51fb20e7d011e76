//! Robust problem files: a problem file ([`crate::problem::file`]) plus a `[robust]` table.
//!
//! ```toml
//! [robust]
//! mass_spread = 0.2        # per-body mass factor in [0.8, 1.2] (inertia scales with it)
//! com_spread = 0.01        # COM offset per coordinate, ± metres
//! site_spread = 0.0        # site offset per coordinate, ± metres
//! bodies = ["pole"]        # optional: which bodies vary (default: all with mass); not empty
//! sites = ["hand"]         # optional: which sites move (default: all); not empty
//! train_samples = 32       # S, the models the robust plan is optimized over (1 to 4096)
//! eval_samples = 200       # E, held-out models both plans are executed on (1 to 10000)
//! seed = 0                 # training samples; held-out ones use eval_seed (default seed + 1)
//! eval_seed = 1
//! error = "site"           # optional: "site" or "state" (default: site if a site is targeted
//!                          # at the last knot); the problem must target that at the last knot
//! bootstrap = 2000         # resamples for the interval of the ratio of medians (1000 to 100000)
//! method = "feasible"      # hard dynamics: "feasible" (re-simulate every trial point, the
//!                          # default) or "lagrangian" (augmented Lagrangian, as the solver)
//! max_iterations = 200     # optional overrides of [solver] for the robust solve alone
//! optimality_tolerance = 1e-6
//! ```
//!
//! The rest of the file is read by [`crate::problem::file::parse`] with the `[robust]` table
//! blanked out line by line, so its errors keep their lines and columns. The table is checked
//! against that problem when the file is read ([`RobustSpec::validate_for`]): something must
//! vary, the error measure must measure something, and the problem must pin only the start;
//! every refusal reads `file:line:column: field: message`.

use super::experiment::ErrorMeasure;
use super::sampling::Perturbation;
use super::solve::Method;
use super::{EnsembleError, RobustProblem};
use crate::problem::file::{self, ExtraTable, FileError, ProblemFile, TableError};
use crate::problem::{FieldError, Problem};
use crate::solver::Settings;
use serde::Deserialize;
use std::path::Path;

/// Most models the robust plan may be optimized over. Every sample is a whole trajectory in the
/// coupled solve (memory and time per iteration grow with it); the examples use 64 and 256, and
/// 4096 is a solve of minutes to hours. A typo (`1000000`) is refused instead of exhausting
/// memory.
pub const MAX_TRAIN_SAMPLES: usize = 4096;

/// Most held-out models. Each is one open-loop simulation per plan, but both plans' executed
/// trajectories are kept (E · (T+1) · nq numbers each) and every model's parameters go into
/// RESULT.json; 10 000 models pin a median to about 1 %, which is as far as anyone needs.
pub const MAX_EVAL_SAMPLES: usize = 10_000;

/// Fewest bootstrap resamples: the 95 % percentile interval reads the 2.5 % and 97.5 %
/// quantiles of the resampled ratios, so B resamples leave 0.025 B of them in each tail; Efron &
/// Tibshirani (1993, ch. 13 and 19) ask for B ≥ 1000 for percentile intervals. With fewer the
/// "interval" is noise (a B of 1 gives a point that may exclude the estimate).
pub const MIN_BOOTSTRAP: usize = 1000;

/// Most bootstrap resamples (each sorts two lists of E errors; beyond this the interval does
/// not move and the time does).
pub const MAX_BOOTSTRAP: usize = 100_000;

/// `value` as a count in `1..=max`; the message says the limit.
pub fn check_count(value: usize, max: usize) -> Result<(), String> {
    check_range(value, 1, max)
}

/// `value` in `min..=max`; the message says the limits (only `max` where `min` is 0).
pub fn check_range(value: usize, min: usize, max: usize) -> Result<(), String> {
    match (min..=max).contains(&value) {
        true => Ok(()),
        false if min == 0 => Err(format!("must be at most {max}, got {value}")),
        false => Err(format!("must be between {min} and {max}, got {value}")),
    }
}

/// The `[robust]` table.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustSpec {
    /// [`Perturbation::mass_spread`].
    #[serde(default)]
    pub mass_spread: f64,
    /// [`Perturbation::com_spread`] (m).
    #[serde(default)]
    pub com_spread: f64,
    /// [`Perturbation::site_spread`] (m).
    #[serde(default)]
    pub site_spread: f64,
    /// Bodies that vary, by name; `None`: every body with mass.
    pub bodies: Option<Vec<String>>,
    /// Sites that move, by name; `None`: every site.
    pub sites: Option<Vec<String>>,
    /// S: the models the robust plan is optimized over (1 to [`MAX_TRAIN_SAMPLES`]).
    #[serde(default = "default_train")]
    pub train_samples: usize,
    /// E: held-out models both plans are executed on (1 to [`MAX_EVAL_SAMPLES`]).
    #[serde(default = "default_eval")]
    pub eval_samples: usize,
    /// Seed of the training samples.
    #[serde(default)]
    pub seed: u64,
    /// Seed of the held-out samples; `None`: `seed + 1`.
    pub eval_seed: Option<u64>,
    /// The error measure, `"site"` or `"state"`; `None`: site if a site is targeted at the
    /// last knot.
    pub error: Option<String>,
    /// Bootstrap resamples for the interval of the ratio of medians ([`MIN_BOOTSTRAP`] to
    /// [`MAX_BOOTSTRAP`]).
    #[serde(default = "default_bootstrap")]
    pub bootstrap: usize,
    /// `"feasible"` or `"lagrangian"` (hard dynamics); `None`: feasible.
    pub method: Option<String>,
    /// Overrides `[solver] max_iterations` for the robust solve.
    pub max_iterations: Option<usize>,
    /// Overrides `[solver] optimality_tolerance` for the robust solve.
    pub optimality_tolerance: Option<f64>,
}

fn default_train() -> usize {
    32
}

fn default_eval() -> usize {
    200
}

fn default_bootstrap() -> usize {
    2000
}

impl Default for RobustSpec {
    fn default() -> Self {
        RobustSpec {
            mass_spread: 0.0,
            com_spread: 0.0,
            site_spread: 0.0,
            bodies: None,
            sites: None,
            train_samples: default_train(),
            eval_samples: default_eval(),
            seed: 0,
            eval_seed: None,
            error: None,
            bootstrap: default_bootstrap(),
            method: None,
            max_iterations: None,
            optimality_tolerance: None,
        }
    }
}

impl RobustSpec {
    /// The perturbation the spreads, bodies and sites describe.
    pub fn perturbation(&self) -> Perturbation {
        Perturbation {
            mass_spread: self.mass_spread,
            com_spread: self.com_spread,
            site_spread: self.site_spread,
            bodies: self.bodies.clone(),
            sites: self.sites.clone(),
        }
    }

    /// The held-out samples' seed: `eval_seed`, or `seed + 1`.
    pub fn held_out_seed(&self) -> u64 {
        self.eval_seed.unwrap_or(self.seed.wrapping_add(1))
    }

    /// The error measure named by `error`, if any.
    pub fn measure(&self) -> Result<Option<ErrorMeasure>, EnsembleError> {
        match self.error.as_deref() {
            None => Ok(None),
            Some("site") => Ok(Some(ErrorMeasure::Site)),
            Some("state") => Ok(Some(ErrorMeasure::State)),
            Some(other) => Err(EnsembleError::invalid(
                "robust.error",
                format!("must be \"site\" or \"state\", got \"{other}\""),
            )),
        }
    }

    /// The error measure for `problem` (`error`, or the default for the problem), checked to
    /// measure something: a site error needs a site target at the last knot, a state error a
    /// weighted configuration or velocity target there (else every error is 0 and the ratio
    /// of medians 0/0).
    pub fn error_measure(&self, problem: &Problem) -> Result<ErrorMeasure, EnsembleError> {
        let t = problem.horizon;
        let sites = problem.site_targets.iter().any(|s| s.knot == t);
        let states = problem
            .configuration_targets
            .iter()
            .chain(&problem.velocity_targets)
            .any(|s| s.knot == t && s.weights.iter().any(|&w| w > 0.0));
        match self.measure()? {
            Some(ErrorMeasure::Site) if !sites => Err(EnsembleError::invalid(
                "robust.error",
                "\"site\" measures the distance of the sites targeted at the last knot, and \
                 the problem targets none there (add a [site_targets.X] with knots = [-1], or \
                 use \"state\")",
            )),
            Some(ErrorMeasure::State) if !states => Err(EnsembleError::invalid(
                "robust.error",
                "\"state\" measures the final-state error against the configuration and \
                 velocity targets at the last knot, and the problem has none there with a \
                 positive weight (add one with knots = [-1], or use \"site\")",
            )),
            Some(m) => Ok(m),
            None if sites || states => Ok(ErrorMeasure::for_problem(problem)),
            None => Err(EnsembleError::invalid(
                "robust",
                "the task error is measured at the last knot, and the problem targets nothing \
                 there (a site, configuration or velocity target with knots = [-1])",
            )),
        }
    }

    /// The solve method named by `method` (default: the feasible path).
    pub fn method(&self) -> Result<Method, EnsembleError> {
        match self.method.as_deref() {
            None | Some("feasible") => Ok(Method::FeasiblePath),
            Some("lagrangian") => Ok(Method::AugmentedLagrangian),
            Some(other) => Err(EnsembleError::invalid(
                "robust.method",
                format!("must be \"feasible\" or \"lagrangian\", got \"{other}\""),
            )),
        }
    }

    /// The file's solver settings with this table's overrides, for the robust solve.
    pub fn settings(&self, solver: &Settings) -> Result<Settings, EnsembleError> {
        let mut s = solver.clone();
        if let Some(n) = self.max_iterations {
            if n == 0 {
                return Err(EnsembleError::invalid(
                    "robust.max_iterations",
                    "must be at least 1",
                ));
            }
            s.max_iterations = n;
        }
        if let Some(t) = self.optimality_tolerance {
            if !(t.is_finite() && t > 0.0) {
                return Err(EnsembleError::invalid(
                    "robust.optimality_tolerance",
                    format!("must be a positive number, got {t}"),
                ));
            }
            s.optimality_tolerance = t;
        }
        s.validate()
            .map_err(|e| EnsembleError::invalid("robust", e))?;
        Ok(s)
    }

    /// Checks the counts, the bootstrap and the names of `error` and `method`.
    pub fn validate(&self) -> Result<(), EnsembleError> {
        for (name, n, max) in [
            ("train_samples", self.train_samples, MAX_TRAIN_SAMPLES),
            ("eval_samples", self.eval_samples, MAX_EVAL_SAMPLES),
        ] {
            check_count(n, max).map_err(|m| EnsembleError::invalid(format!("robust.{name}"), m))?;
        }
        if !(MIN_BOOTSTRAP..=MAX_BOOTSTRAP).contains(&self.bootstrap) {
            return Err(EnsembleError::invalid(
                "robust.bootstrap",
                format!(
                    "must be between {MIN_BOOTSTRAP} and {MAX_BOOTSTRAP} resamples, got {} \
                     (fewer leave too few resamples in the tails of a 95 % percentile interval)",
                    self.bootstrap
                ),
            ));
        }
        self.method()?;
        self.measure().map(|_| ())
    }

    /// Checks the table against the file's problem: everything [`RobustSpec::validate`] checks,
    /// the solver overrides, the perturbation against the model (names, and that something
    /// varies), the error measure against the targets, and that the problem is a robust
    /// problem (start pinned, nothing else). Returns the error measure.
    pub fn validate_for(
        &self,
        problem: &Problem,
        solver: &Settings,
    ) -> Result<ErrorMeasure, EnsembleError> {
        self.validate()?;
        self.settings(solver)?;
        let perturbation = self.perturbation();
        perturbation.validate(&problem.model)?;
        if !perturbation.varies(&problem.model) {
            return Err(EnsembleError::invalid(
                "robust",
                "perturbs nothing: every sample would be the nominal model (give mass_spread or \
                 com_spread for bodies with mass, or site_spread for sites the model has)",
            ));
        }
        let measure = self.error_measure(problem)?;
        RobustProblem::new(problem.clone(), vec![problem.model.clone()])?;
        Ok(measure)
    }
}

/// A problem file with its `[robust]` table.
#[derive(Clone, Debug)]
pub struct RobustFile {
    /// The problem part of the file.
    pub problem: ProblemFile,
    /// The `[robust]` table.
    pub robust: RobustSpec,
}

/// Why a robust problem file could not be read; displays as `file:line:column: field: message`.
#[derive(Debug, thiserror::Error)]
pub enum RobustFileError {
    /// The problem part of the file (everything but `[robust]`), or the file could not be read
    /// ([`FileError::Io`]).
    #[error(transparent)]
    Problem(FileError),
    /// The `[robust]` table, or the problem as a robust problem.
    #[error(transparent)]
    Robust(TableError),
}

/// `e` naming `name` instead of `<problem>`.
fn named(e: FileError, name: &str) -> FileError {
    match e {
        FileError::Syntax {
            location,
            message,
            source,
            ..
        } => FileError::Syntax {
            file: name.to_string(),
            location,
            message,
            source,
        },
        FileError::Invalid {
            field,
            location,
            instance,
            message,
            ..
        } => FileError::Invalid {
            file: name.to_string(),
            field,
            location,
            instance,
            message,
        },
        FileError::Model {
            path,
            location,
            instance,
            error,
            ..
        } => FileError::Model {
            file: name.to_string(),
            path,
            location,
            instance,
            error,
        },
        e => e,
    }
}

/// The `pins.X.knots` field of the first pin table that pins a knot other than 0 and 1 (where
/// a robust problem's "pins only the start" error points).
fn later_pin(text: &str, horizon: usize) -> Option<String> {
    let table: toml::Table = toml::from_str(text).ok()?;
    let pins = table.get("pins")?.as_table()?;
    let late = |k: &toml::Value| match k {
        toml::Value::Integer(k) => {
            let k = if *k < 0 { horizon as i64 + 1 + k } else { *k };
            k > 1
        }
        toml::Value::String(_) => true,
        _ => false,
    };
    pins.iter()
        .find(|(_, pin)| match pin.get("knots") {
            Some(toml::Value::Array(ks)) => ks.iter().any(late),
            Some(k) => late(k),
            None => false,
        })
        .map(|(name, _)| format!("pins.{name}.knots"))
}

/// Reads a robust problem file from text (`name` is used in messages; relative model paths
/// resolve against `base_dir`).
pub fn parse(
    text: &str,
    base_dir: impl AsRef<Path>,
    name: &str,
) -> Result<RobustFile, RobustFileError> {
    #[derive(Deserialize)]
    struct Outer {
        robust: Option<RobustSpec>,
    }
    let extra = ExtraTable::new(text, name);
    if !extra.is_toml() {
        // The problem reader words the syntax error.
        if let Err(e) = file::parse(text, base_dir.as_ref()) {
            return Err(RobustFileError::Problem(named(e, name)));
        }
    }
    let at = |field: String, message: String| RobustFileError::Robust(extra.at(field, message));
    let missing = "no [robust] table (mass_spread, com_spread, train_samples, ...)";
    let robust = extra
        .read(|o: Outer| o.robust, missing)
        .map_err(RobustFileError::Robust)?;
    let located = |e: EnsembleError| match e {
        EnsembleError::Invalid(FieldError { field, message, .. }) => at(field, message),
        e => at("robust".into(), e.to_string()),
    };
    robust.validate().map_err(located)?;
    let problem = file::parse(&file::without_table(text, "robust"), base_dir)
        .map_err(|e| RobustFileError::Problem(named(e, name)))?;
    extra
        .one_problem("robust", &problem)
        .map_err(RobustFileError::Robust)?;
    let nominal = &problem.problems[0];
    robust
        .validate_for(nominal, &problem.settings)
        .map_err(|e| match e {
            EnsembleError::Invalid(FieldError { field, message, .. })
                if field.starts_with("pins") =>
            {
                at(later_pin(text, nominal.horizon).unwrap_or(field), message)
            }
            e => located(e),
        })?;
    Ok(RobustFile { problem, robust })
}

/// Reads a robust problem file; relative model paths resolve against the file's folder.
pub fn load(path: impl AsRef<Path>) -> Result<RobustFile, RobustFileError> {
    let path = path.as_ref();
    let text = file::read_text(path).map_err(RobustFileError::Problem)?;
    let mut file = parse(
        &text,
        path.parent().unwrap_or(Path::new("")),
        &path.display().to_string(),
    )?;
    if let Some(stem) = path.file_stem() {
        if file.problem.name == "problem" {
            file.problem.name = stem.to_string_lossy().into_owned();
        }
    }
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robust_table_is_blanked_keeping_lines() {
        let text = "a = 1\n[robust]\nseed = 3\n[pins.start]\nknots = [0]\n";
        let out = file::without_table(text, "robust");
        assert_eq!(out, "a = 1\n\n\n[pins.start]\nknots = [0]\n");
    }

    #[test]
    fn errors_in_the_robust_table_have_lines() {
        let text = "model = 'x.xml'\n[robust]\nseed = 'no'\n";
        let e = parse(text, ".", "f.toml").unwrap_err().to_string();
        assert!(e.starts_with("f.toml:3:8"), "{e}");
        let e = parse("[robust]\nmass_sprd = 1\n", ".", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mass_sprd"), "{e}");
    }
}
