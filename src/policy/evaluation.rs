//! The closed-loop evaluation `dircol policy eval` runs (and `dircol.policy.eval` in Python):
//! a policy rolled out from fresh initial states of its problem file, with its success rate.

use super::file::{check_count, instance, PolicyFile, Stream, MAX_STATES};
use super::{rollout, Policy, PolicyError, Rollout};
use crate::problem::Problem;
use rayon::prelude::*;
use serde_json::{json, Value};
use std::time::Instant;

/// A policy's closed-loop runs from `count` initial states of [`Stream::Evaluation`].
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// The seed of the initial states.
    pub seed: u64,
    /// One problem per initial state (the file's task, pinned at knots 0 and 1).
    pub problems: Vec<Problem>,
    /// The closed-loop run of each.
    pub runs: Vec<Rollout>,
    /// Wall time of the rollouts (s).
    pub wall_seconds: f64,
}

/// The error of a stage of [`Evaluation::run`]: the count or the problem file's success
/// criterion (`Problem`), or the policy on a state (`Policy`).
#[derive(Debug, thiserror::Error)]
pub enum EvaluationError {
    /// The number of initial states is out of range.
    #[error("{0}")]
    Count(String),
    /// The problem file's `[policy]` table does not describe the success test.
    #[error(transparent)]
    Problem(PolicyError),
    /// The policy cannot run on the problem's model.
    #[error(transparent)]
    Policy(PolicyError),
}

impl Evaluation {
    /// Rolls `policy` out from `count` initial states (default: `policy.eval_states`) drawn
    /// with `seed` (default: `policy.seed + 1`), in parallel.
    pub fn run(
        file: &PolicyFile,
        policy: &Policy,
        count: Option<usize>,
        seed: Option<u64>,
    ) -> Result<Self, EvaluationError> {
        let spec = &file.policy;
        let base = file.base();
        if let Some(n) = count {
            check_count(n, MAX_STATES).map_err(EvaluationError::Count)?;
        }
        let count = count.unwrap_or(spec.eval_states);
        let seed = seed.unwrap_or(spec.seed.wrapping_add(1));
        let criterion = spec.criterion(base).map_err(EvaluationError::Problem)?;
        let problems: Vec<Problem> = spec
            .initial_states(count, seed, Stream::Evaluation)
            .iter()
            .map(|(q, v)| instance(base, q, v))
            .collect();
        let start = Instant::now();
        let runs = problems
            .par_iter()
            .map(|p| rollout(policy, p, &criterion))
            .collect::<Result<_, _>>()
            .map_err(EvaluationError::Policy)?;
        Ok(Evaluation {
            seed,
            problems,
            runs,
            wall_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Whether each run met the success test.
    pub fn successes(&self) -> Vec<bool> {
        self.runs.iter().map(|r| r.success).collect()
    }

    /// The share of runs that met the success test.
    pub fn success_rate(&self) -> f64 {
        self.runs.iter().filter(|r| r.success).count() as f64 / self.runs.len() as f64
    }

    /// RESULT.json of `dircol policy eval --out`: `success_rate`, `successes`, `costs` (null
    /// where a run diverged), `seed`, `initial_states` ({`q`, `v`} at knot 1).
    pub fn to_json(&self) -> Value {
        json!({
            "success_rate": self.success_rate(),
            "successes": self.successes(),
            "costs": self.runs.iter().map(|r| r.cost).collect::<Vec<_>>(),
            "seed": self.seed,
            "initial_states": self.problems.iter().map(|p| {
                let h = p.timestep;
                let q1 = &p.pins.iter().find(|pin| pin.knot == 1).expect("instance pins knot 1").q;
                let q0 = &p.pins.iter().find(|pin| pin.knot == 0).expect("instance pins knot 0").q;
                let mut v = vec![0.0; p.model.nv()];
                crate::dynamics::configuration::differentiate(&p.model, q0, q1, h, &mut v);
                json!({"q": q1, "v": v})
            }).collect::<Vec<_>>(),
        })
    }
}
