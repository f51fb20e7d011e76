//! `dircol.policy.eval`: the closed-loop evaluation of `dircol policy eval` on a policy file and
//! the problem file it was trained on (or a dict with its structure), as its RESULT.json.

use crate::invalid;
use crate::solve::request;
use dircol::policy::evaluation::{Evaluation, EvaluationError};
use dircol::policy::{file, store};
use pyo3::prelude::*;
use std::path::PathBuf;

/// RESULT.json of `dircol policy eval POLICY PROBLEM --out` as its text (`dircol.policy.eval`
/// reads it into a dict with numpy arrays): the overrides are the command's
/// `--initial-states` and `--seed`. Runs without the GIL.
#[pyfunction]
#[pyo3(signature = (policy, problem, initial_states = None, seed = None))]
pub fn policy_eval_json(
    py: Python<'_>,
    policy: PathBuf,
    problem: &Bound<'_, PyAny>,
    initial_states: Option<usize>,
    seed: Option<u64>,
) -> PyResult<String> {
    let request = request(problem, None)?;
    py.detach(|| {
        // A file's models resolve against its folder; a dict's against the current directory.
        let file = file::parse_as(&request.text, &request.file).map_err(|e| e.to_string())?;
        if let Some(n) = initial_states {
            file::check_count(n, file::MAX_STATES).map_err(|e| format!("initial_states: {e}"))?;
        }
        let trained = store::load_for(&policy, &file.base().model).map_err(|e| e.to_string())?;
        let evaluation =
            Evaluation::run(&file, &trained, initial_states, seed).map_err(|e| match e {
                EvaluationError::Count(e) => format!("initial_states: {e}"),
                EvaluationError::Problem(e) => format!("{}: {e}", request.file),
                EvaluationError::Policy(e) => format!("{}: {e}", policy.display()),
            })?;
        Ok(evaluation.to_json().to_string())
    })
    .map_err(|e: String| invalid(e))
}
