//! Robust problem files: a problem file ([`crate::problem::file`]) plus a `[robust]` table.
//!
//! ```toml
//! [robust]
//! mass_spread = 0.2        # per-body mass factor in [0.8, 1.2] (inertia scales with it)
//! com_spread = 0.01        # COM offset per coordinate, ± metres
//! site_spread = 0.0        # site offset per coordinate, ± metres
//! bodies = ["pole"]        # optional: which bodies vary (default: all with mass)
//! sites = ["hand"]         # optional: which sites move (default: all)
//! train_samples = 32       # S, the models the robust plan is optimized over
//! eval_samples = 200       # E, held-out models both plans are executed on
//! seed = 0                 # training samples; held-out ones use eval_seed (default seed + 1)
//! eval_seed = 1
//! error = "site"           # optional: "site" or "state" (default: site if a site is targeted
//!                          # at the last knot)
//! bootstrap = 2000         # resamples for the interval of the ratio of medians
//! method = "feasible"      # hard dynamics: "feasible" (re-simulate every trial point, the
//!                          # default) or "lagrangian" (augmented Lagrangian, as the solver)
//! max_iterations = 200     # optional overrides of [solver] for the robust solve alone
//! optimality_tolerance = 1e-6
//! ```
//!
//! The rest of the file is read by [`crate::problem::file::parse`] with the `[robust]` table
//! blanked out line by line, so its errors keep their lines and columns.

use super::experiment::ErrorMeasure;
use super::sampling::Perturbation;
use super::solve::Method;
use crate::problem::file::{self, ProblemFile};
use crate::solver::Settings;
use serde::Deserialize;
use std::path::Path;

/// Largest sample count a file may ask for (a guard against typos that would exhaust memory).
pub const MAX_SAMPLES: usize = 1 << 20;

/// The `[robust]` table.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustSpec {
    #[serde(default)]
    pub mass_spread: f64,
    #[serde(default)]
    pub com_spread: f64,
    #[serde(default)]
    pub site_spread: f64,
    pub bodies: Option<Vec<String>>,
    pub sites: Option<Vec<String>>,
    #[serde(default = "default_train")]
    pub train_samples: usize,
    #[serde(default = "default_eval")]
    pub eval_samples: usize,
    #[serde(default)]
    pub seed: u64,
    pub eval_seed: Option<u64>,
    pub error: Option<String>,
    #[serde(default = "default_bootstrap")]
    pub bootstrap: usize,
    pub method: Option<String>,
    pub max_iterations: Option<usize>,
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
    pub fn measure(&self) -> Result<Option<ErrorMeasure>, String> {
        match self.error.as_deref() {
            None => Ok(None),
            Some("site") => Ok(Some(ErrorMeasure::Site)),
            Some("state") => Ok(Some(ErrorMeasure::State)),
            Some(other) => Err(format!(
                "robust.error: must be \"site\" or \"state\", got \"{other}\""
            )),
        }
    }

    /// The solve method named by `method` (default: the feasible path).
    pub fn method(&self) -> Result<Method, String> {
        match self.method.as_deref() {
            None | Some("feasible") => Ok(Method::FeasiblePath),
            Some("lagrangian") => Ok(Method::AugmentedLagrangian),
            Some(other) => Err(format!(
                "robust.method: must be \"feasible\" or \"lagrangian\", got \"{other}\""
            )),
        }
    }

    /// The file's solver settings with this table's overrides, for the robust solve.
    pub fn settings(&self, solver: &Settings) -> Result<Settings, String> {
        let mut s = solver.clone();
        if let Some(n) = self.max_iterations {
            s.max_iterations = n;
        }
        if let Some(t) = self.optimality_tolerance {
            s.optimality_tolerance = t;
        }
        s.validate().map_err(|e| format!("robust: {e}"))?;
        Ok(s)
    }

    /// Checks counts and the names.
    pub fn validate(&self) -> Result<(), String> {
        for (name, n) in [
            ("train_samples", self.train_samples),
            ("eval_samples", self.eval_samples),
        ] {
            if !(1..=MAX_SAMPLES).contains(&n) {
                return Err(format!(
                    "robust.{name}: must be between 1 and {MAX_SAMPLES}, got {n}"
                ));
            }
        }
        self.method()?;
        self.measure().map(|_| ())
    }
}

/// A problem file with its `[robust]` table.
#[derive(Clone, Debug)]
pub struct RobustFile {
    pub problem: ProblemFile,
    pub robust: RobustSpec,
}

/// Why a robust problem file could not be read; displays as `file:line:column: message`.
#[derive(Debug, thiserror::Error)]
pub enum RobustFileError {
    #[error("cannot read problem file {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{0}")]
    Problem(String),
    #[error("{file}{}: {message}", .location.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
    Robust {
        file: String,
        location: Option<(usize, usize)>,
        message: String,
    },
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
    let outer: Outer = toml::from_str(text).map_err(|e| RobustFileError::Robust {
        file: name.to_string(),
        location: e.span().map(|s| file::line_column(text, s.start).into()),
        message: e.message().to_string(),
    })?;
    let robust = outer.robust.ok_or_else(|| RobustFileError::Robust {
        file: name.to_string(),
        location: None,
        message: "no [robust] table (mass_spread, com_spread, train_samples, ...)".into(),
    })?;
    robust
        .validate()
        .map_err(|message| RobustFileError::Robust {
            file: name.to_string(),
            location: None,
            message,
        })?;
    let problem = file::parse(&file::without_table(text, "robust"), base_dir)
        .map_err(|e| RobustFileError::Problem(e.to_string().replacen("<problem>", name, 1)))?;
    if problem.problems.len() != 1 {
        return Err(RobustFileError::Robust {
            file: name.to_string(),
            location: None,
            message: format!(
                "a robust problem file states one problem, not a batch of {}",
                problem.problems.len()
            ),
        });
    }
    Ok(RobustFile { problem, robust })
}

/// Reads a robust problem file; relative model paths resolve against the file's folder.
pub fn load(path: impl AsRef<Path>) -> Result<RobustFile, RobustFileError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|error| RobustFileError::Io {
        path: path.display().to_string(),
        error,
    })?;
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
