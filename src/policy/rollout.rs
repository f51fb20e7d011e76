//! Closed-loop rollouts: the policy drives the forward simulator (semi-implicit Euler, the exact
//! inverse of the collocation map), u_t = π(q_t, v_t) (a next-state policy's output realized
//! under the problem's model) with v_t = (q_t ⊖ q_{t−1}) / h (MuJoCo's
//! `mj_differentiatePos`; q_t − q_{t−1} on hinges and slides), from the problem's pinned knots 0
//! and 1 for T knots. Knot t is at time (t − 1) h (knot 1 holds the initial state). The
//! simulator integrates on the configuration manifold, so quaternions stay unit.

use super::realize::Controller;
use super::{quaternion_coordinates, ModelIdentity, Policy, PolicyError};
use crate::dynamics::configuration::differentiate;
use crate::dynamics::simulate::{OpenLoop, Simulator};
use crate::eval::cpu::{evaluate_instance, Scratch};
use crate::eval::{Evaluation, Layout, Multipliers};
use crate::problem::Problem;
use std::f64::consts::PI;

/// Knots within this many seconds before `from` count as in the window (rounding of t·h).
const WINDOW_SLACK: f64 = 1e-9;

/// The time of the last knot, (T − 1) h (knot 1 holds the initial state at time 0).
fn last_time(problem: &Problem) -> f64 {
    problem.horizon.saturating_sub(1) as f64 * problem.timestep
}

/// Success: `|q_i − target_i| ≤ tolerance_i` (modulo 2π where `wrap_i`) at every knot whose time
/// is at least `from` seconds, to the end of the horizon. The coordinates are MuJoCo's qpos, nq
/// of them: a quaternion's four components compare as numbers (q and −q, the same rotation,
/// differ; the simulator never flips the sign along a run), and cannot wrap.
#[derive(Clone, Debug, PartialEq)]
pub struct SuccessCriterion {
    /// Target configuration, nq.
    pub target: Vec<f64>,
    /// Allowed distance from the target, per coordinate, nq.
    pub tolerance: Vec<f64>,
    /// Whether each coordinate compares modulo 2π, nq.
    pub wrap: Vec<bool>,
    /// Start of the success window, in seconds.
    pub from: f64,
}

impl SuccessCriterion {
    /// Checks the criterion against `problem`: one finite target, non-negative tolerance and
    /// wrap flag per coordinate, and a window that is not empty (`from` at or before the time
    /// of the last knot, (T − 1) h: an empty window would make every run a success).
    pub fn validate(&self, problem: &Problem) -> Result<(), PolicyError> {
        let n = problem.nq();
        for (field, len) in [
            ("target", self.target.len()),
            ("tolerance", self.tolerance.len()),
            ("wrap", self.wrap.len()),
        ] {
            if len != n {
                return Err(PolicyError::invalid(
                    format!("policy.success.{field}"),
                    format!("has {len} values, expected {n}"),
                ));
            }
        }
        let quaternion = quaternion_coordinates(&problem.model);
        if let Some(i) = (0..n).find(|&i| self.wrap[i] && quaternion[i]) {
            return Err(PolicyError::invalid(
                format!("policy.success.wrap[{i}]"),
                "is a quaternion component (of a ball or free joint), which cannot compare \
                 modulo 2π; set it to false",
            ));
        }
        if let Some(i) = self.target.iter().position(|x| !x.is_finite()) {
            return Err(PolicyError::invalid(
                format!("policy.success.target[{i}]"),
                "must be finite",
            ));
        }
        if let Some(i) = self
            .tolerance
            .iter()
            .position(|x| !(x.is_finite() && *x >= 0.0))
        {
            return Err(PolicyError::invalid(
                format!("policy.success.tolerance[{i}]"),
                "must be a finite non-negative number",
            ));
        }
        // Rounded to the nanosecond, so that 19 · 0.02 reads 0.38.
        let last = (last_time(problem) * 1e9).round() / 1e9;
        if !(self.from.is_finite() && self.from >= 0.0) {
            return Err(PolicyError::invalid(
                "policy.success.from",
                "must be a non-negative time in seconds",
            ));
        }
        if self.from > last_time(problem) + WINDOW_SLACK {
            return Err(PolicyError::invalid(
                "policy.success.from",
                format!(
                    "{} s is after the last knot (knot T = {} is at (T − 1)·h = {last} s), so \
                     the success window would be empty and every run a success; give at most \
                     {last}",
                    self.from, problem.horizon
                ),
            ));
        }
        Ok(())
    }

    /// Whether the trajectory q ((T+1) × nq, step h) meets the criterion.
    pub fn holds(&self, q: &[f64], h: f64) -> bool {
        let n = self.target.len();
        let t_max = q.len() / n - 1;
        (1..=t_max)
            .filter(|&t| (t - 1) as f64 * h >= self.from - WINDOW_SLACK)
            .all(|t| {
                (0..n).all(|i| {
                    let mut e = q[t * n + i] - self.target[i];
                    if self.wrap[i] {
                        e = (e + PI).rem_euclid(2.0 * PI) - PI;
                    }
                    e.abs() <= self.tolerance[i]
                })
            })
    }
}

/// One closed-loop run.
#[derive(Clone, Debug, PartialEq)]
pub struct Rollout {
    /// (T+1) × nq; NaN from the knot where the simulation failed.
    pub q: Vec<f64>,
    /// Controls at knots 1..T−1.
    pub u: Vec<f64>,
    /// The problem's cost of the closed-loop trajectory (effort and targets; the dynamics hold
    /// by construction), `None` when the simulation diverged.
    pub cost: Option<f64>,
    /// Whether the run meets the problem's [`SuccessCriterion`].
    pub success: bool,
}

/// Runs `policy` closed loop on `problem` (its knots 0 and 1 give the start).
///
/// # Example
///
/// ```
/// use dircol::model::mjcf;
/// use dircol::policy::{rollout, Policy, SuccessCriterion};
/// use dircol::problem::Problem;
///
/// let xml = r#"<mujoco><option timestep="0.05"/><worldbody><body>
///     <joint name="x" type="slide" axis="1 0 0"/>
///     <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody>
///     <actuator><motor joint="x"/></actuator></mujoco>"#;
/// let model = mjcf::parse(xml).unwrap();
/// let problem = Problem::new(model.into(), 20).with_pin(0, vec![0.0]).with_pin(1, vec![0.0]);
/// let mut policy = Policy::new(1, 1, &[4], 0).unwrap();
/// policy.net.params.iter_mut().for_each(|p| *p = 0.0); // u = 0: it stays at rest
/// let stays = SuccessCriterion { target: vec![0.0], tolerance: vec![1e-12], wrap: vec![false], from: 0.0 };
/// let run = rollout(&policy, &problem, &stays).unwrap();
/// assert!(run.success && run.cost == Some(0.0));
/// ```
pub fn rollout(
    policy: &Policy,
    problem: &Problem,
    criterion: &SuccessCriterion,
) -> Result<Rollout, PolicyError> {
    let model = &*problem.model;
    let (n, nu, t_max, h) = (problem.nq(), model.nu(), problem.horizon, problem.timestep);
    let nv = model.nv();
    if policy.nq != n || policy.nv != nv || policy.nu != nu {
        return Err(PolicyError::invalid(
            "policy",
            format!(
                "maps (nq, nv) = ({}, {}) to nu = {}; the model has nq = {n}, nv = {nv}, nu = {nu}",
                policy.nq, policy.nv, policy.nu
            ),
        ));
    }
    if let Some(id) = &policy.model {
        let theirs = ModelIdentity::of(model);
        if !id.matches(&theirs) {
            return Err(PolicyError::invalid(
                "policy",
                format!("was trained on model {id}, the problem's model is {theirs}"),
            ));
        }
    }
    problem
        .validate()
        .map_err(|e| PolicyError::invalid("problem", e.to_string()))?;
    criterion.validate(problem)?;
    let mut q = problem.initial_trajectory();
    let mut u = vec![0.0; (t_max - 1) * nu];
    let mut sim = Simulator::new(model);
    let mut controller = Controller::new(policy, model);
    let (mut v, mut window) = (vec![0.0; nv], vec![0.0; 3 * n]);
    let mut diverged = false;
    for t in 1..t_max {
        differentiate(
            model,
            &q[(t - 1) * n..t * n],
            &q[t * n..(t + 1) * n],
            h,
            &mut v,
        );
        let u_t = &mut u[(t - 1) * nu..t * nu];
        // A next state that cannot be realized leaves NaN controls: the step refuses them.
        controller.controls(&q[t * n..(t + 1) * n], &v, u_t);
        let (prev, cur) = (&q[(t - 1) * n..t * n], &q[t * n..(t + 1) * n]);
        if !step(&mut sim, model, [prev, cur], u_t, h, &mut window) {
            q[(t + 1) * n..].fill(f64::NAN);
            diverged = true;
            break;
        }
        q[(t + 1) * n..(t + 2) * n].copy_from_slice(&window[2 * n..]);
    }
    let cost = if diverged {
        None
    } else {
        let mut plain = problem.clone();
        plain.control_reference = None;
        let layout = Layout::new(&plain);
        let mut eval = Evaluation::default();
        evaluate_instance(
            &plain,
            &layout,
            &q,
            &Multipliers::new(&layout, 1.0),
            None,
            false,
            &mut eval,
            &mut Scratch::new(&plain),
        );
        Some(eval.cost)
    };
    Ok(Rollout {
        success: !diverged && criterion.holds(&q, h),
        q,
        u,
        cost,
    })
}

/// One step of the simulator from (q_{t−1}, q_t) = `knots` under `u_t` into `window` (3 nq: the
/// two knots and q_{t+1}); false when the controls or the step are not finite or the state
/// leaves |q| < 1e6 (a diverged run).
pub(crate) fn step(
    sim: &mut Simulator,
    model: &crate::model::Model,
    [q0, q1]: [&[f64]; 2],
    u_t: &[f64],
    h: f64,
    window: &mut [f64],
) -> bool {
    let n = q0.len();
    let open_loop = OpenLoop {
        q0,
        q1,
        u: u_t,
        h,
        horizon: 2,
    };
    u_t.iter().all(|c| c.is_finite())
        && sim.run(model, open_loop, window).is_ok()
        && window[2 * n..].iter().all(|z| z.abs() < 1e6)
}
