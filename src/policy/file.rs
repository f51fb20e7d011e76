//! Policy problem files: a problem file ([`crate::problem::file`]) stating one problem (the
//! task from one initial state) plus a `[policy]` table.
//!
//! ```toml
//! [policy]
//! trajectories = 100         # N trajectories optimized jointly with the policy
//! iterations = 6             # alternations (trajectory solve, regression)
//! epochs = 30                # regression epochs per alternation
//! batch_size = 256
//! learning_rate = 1e-3       # Adam
//! hidden = [64, 64]          # tanh hidden widths; inputs (q, v), outputs u
//! noise = [0.05, 0.05, 0.3, 0.3]  # std of ε on (q, v), 2·nv (tangent); targets u + K ε
//! noise_copies = 4           # noisy visits of every sample per epoch (streamed, not stored)
//! consistency = 1.0          # R of the "stay close to the policy" term (default: effort)
//! seed = 0                   # training states, initial weights, shuffling, noise
//! validation_states = 50     # closed-loop success per alternation (the learning curve)
//! eval_states = 200          # `dircol policy eval` default
//! [policy.initial_state]     # uniform ranges; knot 1 holds (q, v), knot 0 = q − h v
//! q_low = [-0.5, -0.5]
//! q_high = [0.5, 0.5]
//! v_low = [-0.3, -0.3]
//! v_high = [0.3, 0.3]
//! [policy.success]           # |q_i − target_i| ≤ tolerance_i at every knot from `from` s on
//! target = [0.0, 3.141592653589793]
//! tolerance = [1.0, 0.1]
//! wrap = [false, true]       # compare modulo 2π
//! from = 3.0
//! ```
//!
//! Sizes (nq coordinates, nv velocities; nv = nq without ball and free joints): `q_low`,
//! `q_high`, `target`, `tolerance` and `wrap` are per coordinate (MuJoCo's qpos, nq), `v_low`
//! and `v_high` per velocity (qvel, nv), `noise` per tangent direction of the state (2·nv: the
//! configuration is perturbed as q ⊕ ε_q, which keeps quaternions unit and matches the gains'
//! columns, then the velocity as v + ε_v). A sampled configuration's quaternions are
//! normalized ([`instance`]): the box bounds each component, the sample is then projected onto
//! the unit sphere.
//!
//! The rest of the file is read by [`crate::problem::file::parse_as`] with the `[policy]` table
//! blanked out line by line, so its errors keep their lines and columns. The table is checked
//! against that problem ([`PolicySpec::validate`]): counts within the `MAX_*` limits below, a
//! learning rate in (0, 1], and a success window that is not empty (`from` at most the last
//! knot's time, (T − 1) h); every refusal reads `file:line:column: field: message`.

use super::mlp::param_count;
use super::rollout::SuccessCriterion;
use super::PolicyError;
use crate::dynamics::configuration;
use crate::problem::file::{self, ExtraTable, ProblemFile};
use crate::problem::{Pin, Problem};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::path::Path;

// Limits: far above real use (the shipped example asks for 100 trajectories, 6 alternations
// of 20 epochs, 2 noise copies, 200 evaluation states), low enough that a typo (`1000000`)
// is refused at once instead of running for days or exhausting memory.

/// Most trajectories optimized with the policy: each is a trajectory solve per alternation and
/// its feedback gains ((T − 1) · nu · 2nv numbers) are kept; 100 take minutes, 10 000 hours.
pub const MAX_TRAJECTORIES: usize = 10_000;
/// Most alternations (trajectory solve, regression).
pub const MAX_ITERATIONS: usize = 1_000;
/// Most regression epochs per alternation (each a pass over every sample).
pub const MAX_EPOCHS: usize = 10_000;
/// Largest minibatch.
pub const MAX_BATCH: usize = 1 << 16;
/// Most validation or evaluation states: each is a closed-loop rollout, all of which are kept
/// (the evaluation writes them to EVAL.json and draws them).
pub const MAX_STATES: usize = 10_000;
/// Most noisy copies per sample and epoch: each copy is one more pass over the data per epoch
/// (time grows linearly; memory does not, the noise is streamed).
pub const MAX_NOISE_COPIES: usize = 64;
/// Largest Adam learning rate: Adam moves every weight by about the rate at every step, and
/// the weights are of order one, so a rate above 1 cannot learn (1e-4 to 1e-2 is usual).
/// Rates below it can still diverge; training checks every epoch and stops with an error.
pub const MAX_LEARNING_RATE: f64 = 1.0;
/// Widest hidden layer.
pub const MAX_WIDTH: usize = 4096;
/// Most hidden layers.
pub const MAX_HIDDEN_LAYERS: usize = 16;
/// Most network parameters (Adam keeps three copies, and every gradient slice one more).
pub const MAX_PARAMETERS: usize = 1 << 22;

pub use crate::ensemble::file::check_count;

/// `value` as a noise-copy count, at most [`MAX_NOISE_COPIES`].
pub fn check_noise_copies(value: usize) -> Result<(), String> {
    crate::ensemble::file::check_range(value, 0, MAX_NOISE_COPIES)
}

/// Uniform ranges of the initial state (quaternions are normalized after sampling).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialStates {
    /// Lower bounds of q, nq (MuJoCo's qpos).
    pub q_low: Vec<f64>,
    /// Upper bounds of q, nq.
    pub q_high: Vec<f64>,
    /// Lower bounds of v, nv (MuJoCo's qvel).
    pub v_low: Vec<f64>,
    /// Upper bounds of v, nv.
    pub v_high: Vec<f64>,
}

/// The `[policy.success]` table.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessSpec {
    /// Target configuration, nq.
    pub target: Vec<f64>,
    /// Allowed |q_i − target_i|, nq.
    pub tolerance: Vec<f64>,
    /// Which coordinates compare modulo 2π, nq (default: none; never a quaternion component).
    #[serde(default)]
    pub wrap: Vec<bool>,
    /// Start of the success window, in seconds.
    pub from: f64,
}

/// The `[policy]` table.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicySpec {
    /// Trajectories optimized jointly with the policy (default 64).
    #[serde(default = "default_trajectories")]
    pub trajectories: usize,
    /// Alternations of trajectory solve and regression (default 5).
    #[serde(default = "default_iterations")]
    pub iterations: usize,
    /// Regression epochs per alternation (default 20).
    #[serde(default = "default_epochs")]
    pub epochs: usize,
    /// Minibatch size of the regression (default 256).
    #[serde(default = "default_batch")]
    pub batch_size: usize,
    /// Adam's step size (default 1e-3).
    #[serde(default = "default_rate")]
    pub learning_rate: f64,
    /// Widths of the tanh hidden layers (default [64, 64]).
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
    /// Standard deviations of the noise ε on the state's tangent (δq, δv), 2·nv (default:
    /// none).
    #[serde(default)]
    pub noise: Vec<f64>,
    /// Noisy visits of every sample per epoch, targets u + K ε (default 0).
    #[serde(default)]
    pub noise_copies: usize,
    /// What the policy outputs: `"controls"` (default) or `"next-state"` ([`super::Output`]).
    #[serde(default)]
    pub output: super::Output,
    /// R of the "stay close to the policy" term (`None`: the problem's effort).
    pub consistency: Option<f64>,
    /// Seed of the training states, initial weights, shuffling and noise (default 0).
    #[serde(default)]
    pub seed: u64,
    /// States whose closed-loop success is measured after every alternation (default 50).
    #[serde(default = "default_validation")]
    pub validation_states: usize,
    /// States of `dircol policy eval` by default (default 200).
    #[serde(default = "default_eval")]
    pub eval_states: usize,
    /// The `[policy.initial_state]` table.
    pub initial_state: InitialStates,
    /// The `[policy.success]` table.
    pub success: SuccessSpec,
}

fn default_trajectories() -> usize {
    64
}
fn default_iterations() -> usize {
    5
}
fn default_epochs() -> usize {
    20
}
fn default_batch() -> usize {
    256
}
fn default_rate() -> f64 {
    1e-3
}
fn default_hidden() -> Vec<usize> {
    vec![64, 64]
}
fn default_validation() -> usize {
    50
}
fn default_eval() -> usize {
    200
}

/// Which sample stream of a seed: training states, validation states, evaluation states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Initial states of the trajectories optimized with the policy.
    Training = 0,
    /// States of the learning curve, after every alternation.
    Validation = 1,
    /// States of `dircol policy eval`.
    Evaluation = 2,
}

impl PolicySpec {
    /// Checks counts, rates and sizes against the problem (the task from one initial state);
    /// every message names the field.
    pub fn validate(&self, problem: &Problem) -> Result<(), PolicyError> {
        let (nq, nv) = (problem.nq(), problem.model.nv());
        for (name, n, max) in [
            ("trajectories", self.trajectories, MAX_TRAJECTORIES),
            ("iterations", self.iterations, MAX_ITERATIONS),
            ("epochs", self.epochs, MAX_EPOCHS),
            ("batch_size", self.batch_size, MAX_BATCH),
            ("validation_states", self.validation_states, MAX_STATES),
            ("eval_states", self.eval_states, MAX_STATES),
        ] {
            check_count(n, max).map_err(|m| PolicyError::invalid(format!("policy.{name}"), m))?;
        }
        check_noise_copies(self.noise_copies)
            .map_err(|m| PolicyError::invalid("policy.noise_copies", m))?;
        let rate = self.learning_rate;
        if !(rate.is_finite() && rate > 0.0 && rate <= MAX_LEARNING_RATE) {
            return Err(PolicyError::invalid(
                "policy.learning_rate",
                format!(
                    "must be a number in (0, {MAX_LEARNING_RATE}], got {rate:e} (Adam moves every \
                     weight by about the rate per step; 1e-4 to 1e-2 is usual)"
                ),
            ));
        }
        if self.hidden.is_empty() || self.hidden.len() > MAX_HIDDEN_LAYERS {
            return Err(PolicyError::invalid(
                "policy.hidden",
                format!(
                    "needs between 1 and {MAX_HIDDEN_LAYERS} hidden widths, got {}",
                    self.hidden.len()
                ),
            ));
        }
        if let Some(i) = self.hidden.iter().position(|&w| w == 0 || w > MAX_WIDTH) {
            return Err(PolicyError::invalid(
                format!("policy.hidden[{i}]"),
                format!("must be between 1 and {MAX_WIDTH}, got {}", self.hidden[i]),
            ));
        }
        let mut sizes = vec![nq + nv];
        sizes.extend_from_slice(&self.hidden);
        sizes.push(problem.model.nu());
        let parameters = param_count(&sizes);
        if parameters > MAX_PARAMETERS {
            return Err(PolicyError::invalid(
                "policy.hidden",
                format!("gives {parameters} parameters, more than the limit of {MAX_PARAMETERS}"),
            ));
        }
        if let Some(c) = self.consistency {
            if !(c.is_finite() && c > 0.0) {
                return Err(PolicyError::invalid(
                    "policy.consistency",
                    "must be a positive number",
                ));
            }
        }
        if !self.noise.is_empty() {
            check_len("policy.noise", &self.noise, 2 * nv, NOISE_SIZE)?;
            if let Some(i) = self.noise.iter().position(|&s| s < 0.0) {
                return Err(PolicyError::invalid(
                    format!("policy.noise[{i}]"),
                    "standard deviations must be non-negative",
                ));
            }
        } else if self.noise_copies > 0 {
            return Err(PolicyError::invalid(
                "policy.noise_copies",
                format!(
                    "noise_copies > 0 needs noise: {} standard deviations",
                    2 * nv
                ),
            ));
        }
        let s = &self.initial_state;
        for (name, lo, hi, n, what) in [
            ("q", &s.q_low, &s.q_high, nq, "nq"),
            ("v", &s.v_low, &s.v_high, nv, "nv"),
        ] {
            let size = match what {
                "nq" => "nq, one per coordinate (MuJoCo's qpos, quaternions as w, x, y, z)",
                _ => "nv, one per velocity (MuJoCo's qvel)",
            };
            check_len(&format!("policy.initial_state.{name}_low"), lo, n, size)?;
            check_len(&format!("policy.initial_state.{name}_high"), hi, n, size)?;
            if let Some(i) = (0..n).find(|&i| lo[i] > hi[i]) {
                return Err(PolicyError::invalid(
                    format!("policy.initial_state.{name}_low[{i}]"),
                    "must not exceed the high end",
                ));
            }
        }
        self.criterion(problem).map(|_| ())
    }

    /// The success criterion of `[policy.success]`, checked against the problem (see
    /// [`SuccessCriterion::validate`]).
    pub fn criterion(&self, problem: &Problem) -> Result<SuccessCriterion, PolicyError> {
        let s = &self.success;
        let nq = problem.nq();
        if !s.wrap.is_empty() && s.wrap.len() != nq {
            return Err(PolicyError::invalid(
                "policy.success.wrap",
                format!("has {} values, expected nq = {nq}", s.wrap.len()),
            ));
        }
        let criterion = SuccessCriterion {
            target: s.target.clone(),
            tolerance: s.tolerance.clone(),
            wrap: if s.wrap.is_empty() {
                vec![false; nq]
            } else {
                s.wrap.clone()
            },
            from: s.from,
        };
        criterion.validate(problem)?;
        Ok(criterion)
    }

    /// `count` initial states (q, v) of `stream` of `seed`: the same arguments give the same
    /// states, and a count's states are a prefix of a larger count's. Each number is drawn
    /// from its box; [`instance`] normalizes the quaternions of q.
    pub fn initial_states(
        &self,
        count: usize,
        seed: u64,
        stream: Stream,
    ) -> Vec<(Vec<f64>, Vec<f64>)> {
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (stream as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let s = &self.initial_state;
        let mut draw = |lo: &[f64], hi: &[f64]| -> Vec<f64> {
            lo.iter()
                .zip(hi)
                .map(|(&a, &b)| if b > a { rng.random_range(a..b) } else { a })
                .collect()
        };
        (0..count)
            .map(|_| {
                let q = draw(&s.q_low, &s.q_high);
                let v = draw(&s.v_low, &s.v_high);
                (q, v)
            })
            .collect()
    }
}

/// What `policy.noise` holds, for its size errors.
const NOISE_SIZE: &str = "2·nv, one per tangent direction of the state (δq, δv)";

/// `xs` has `n` finite values; `size` says what n is (`"nq, one per coordinate"`).
fn check_len(field: &str, xs: &[f64], n: usize, size: &str) -> Result<(), PolicyError> {
    if xs.len() != n {
        return Err(PolicyError::invalid(
            field,
            format!("has {} values, expected {n} ({size})", xs.len()),
        ));
    }
    if let Some(i) = xs.iter().position(|x| !x.is_finite()) {
        return Err(PolicyError::invalid(
            format!("{field}[{i}]"),
            "must be finite",
        ));
    }
    Ok(())
}

/// `base` started from (q, v) at knot 1 (q nq numbers, v nv): q_1 = q with its quaternions
/// normalized and q_0 = q_1 ⊕ (−h v) (q − h v on hinges and slides, so that
/// (q_1 ⊖ q_0) / h = v) replace the pins at knots 0 and 1.
pub fn instance(base: &Problem, q: &[f64], v: &[f64]) -> Problem {
    let model = &base.model;
    let h = base.timestep;
    let mut p = base.clone();
    let mut q1 = q.to_vec();
    let on_manifold = !model.is_scalar() && q.len() == model.nq() && v.len() == model.nv();
    let q0 = if on_manifold {
        configuration::normalize(model, &mut q1);
        let mut q0 = q1.clone();
        configuration::integrate(model, &mut q0, v, -h);
        q0
    } else {
        // Hinges and slides (or sizes that `Problem::validate` will refuse, naming the pin).
        q.iter().zip(v).map(|(q, v)| q - h * v).collect()
    };
    p.pins.retain(|pin| pin.knot > 1);
    p.pins.push(Pin { knot: 0, q: q0 });
    p.pins.push(Pin { knot: 1, q: q1 });
    p
}

/// A problem file with its `[policy]` table.
#[derive(Clone, Debug)]
pub struct PolicyFile {
    /// The file without its `[policy]` table.
    pub problem: ProblemFile,
    /// The `[policy]` table.
    pub policy: PolicySpec,
}

impl PolicyFile {
    /// The file's one problem (the task from one initial state).
    pub fn base(&self) -> &Problem {
        &self.problem.problems[0]
    }
}

/// Reads a policy problem file from `text` as if it were at `path` (models resolve against
/// its folder; errors name it as `file:line:column: field: message`).
pub fn parse_as(text: &str, path: impl AsRef<Path>) -> Result<PolicyFile, PolicyError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    #[derive(Deserialize)]
    struct Outer {
        policy: Option<PolicySpec>,
    }
    let problem_error = |e: file::FileError| PolicyError::Problem(e.to_string());
    let extra = ExtraTable::new(text, &name);
    if !extra.is_toml() {
        // The problem reader words the syntax error.
        return Err(file::parse_as(text, path).map_or_else(problem_error, |_| {
            PolicyError::Problem(format!("{name}: not a TOML file"))
        }));
    }
    let at = |field: String, message: String| PolicyError::Located(extra.at(field, message));
    let missing = "no [policy] table (trajectories, initial_state, success, ...)";
    let policy = extra
        .read(|o: Outer| o.policy, missing)
        .map_err(PolicyError::Located)?;
    let problem =
        file::parse_as(&file::without_table(text, "policy"), path).map_err(problem_error)?;
    extra
        .one_problem("policy", &problem)
        .map_err(PolicyError::Located)?;
    policy.validate(&problem.problems[0]).map_err(|e| match e {
        PolicyError::Invalid { field, message } => at(field, message),
        e => at("policy".into(), e.to_string()),
    })?;
    Ok(PolicyFile { problem, policy })
}

/// Reads a policy problem file.
pub fn load(path: impl AsRef<Path>) -> Result<PolicyFile, PolicyError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| PolicyError::io(path, e))?;
    parse_as(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_table_is_blanked_keeping_lines() {
        let text =
            "a = 1\n[policy]\nseed = 3\n[policy.success]\nfrom = 1\n[pins.start]\nknots = [0]\n";
        let out = file::without_table(text, "policy");
        assert_eq!(out, "a = 1\n\n\n\n\n[pins.start]\nknots = [0]\n");
    }

    #[test]
    fn errors_in_the_policy_table_have_lines_and_fields() {
        let e = parse_as("model = 'x.xml'\n[policy]\nseed = 'no'\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("f.toml:3:8"), "{e}");
        let e = parse_as("[policy]\ntrajectorys = 1\n", "f.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("trajectorys"), "{e}");
    }
}
