//! `dircol.robust`: the experiment of `dircol robust` on a problem file with a `[robust]`
//! table (or a dict with its structure), returned as its RESULT.json.

use crate::invalid;
use crate::solve::request;
use dircol::ensemble::comparison::{Comparison, ComparisonError, Overrides};
use dircol::ensemble::file;
use dircol::solver::driver::Quiet;
use pyo3::prelude::*;

/// RESULT.json of `dircol robust PROBLEM --out` as its text (`dircol.robust` reads it into a
/// dict with numpy arrays): the overrides are the command's `--train-samples`,
/// `--eval-samples` and `--seed`. Runs without the GIL.
#[pyfunction]
#[pyo3(signature = (problem, train_samples = None, eval_samples = None, seed = None))]
pub fn robust_json(
    py: Python<'_>,
    problem: &Bound<'_, PyAny>,
    train_samples: Option<usize>,
    eval_samples: Option<usize>,
    seed: Option<u64>,
) -> PyResult<String> {
    let request = request(problem, None)?;
    let overrides = Overrides {
        train_samples,
        eval_samples,
        seed,
    };
    py.detach(|| {
        let mut rf = file::parse(&request.text, &request.base_dir, &request.file)
            .map_err(|e| e.to_string())?;
        overrides
            .apply(&mut rf.robust)
            .map_err(|(name, e)| format!("{name}: {e}"))?;
        // As `dircol robust` words them: the solves' errors name the file.
        let comparison = Comparison::run(&rf, &Quiet).map_err(|e| match e {
            ComparisonError::Setup(e) => e.to_string(),
            ComparisonError::Solve(e) => format!("{}: {e}", request.file),
        })?;
        Ok(comparison.to_json().to_string())
    })
    .map_err(|e: String| invalid(e))
}
