//! Interactive control with online model learning (Mordatch, Mishra, Eppner & Abbeel, ICRA
//! 2016, the lecture's last part): a robot whose masses are not the nominal ones, driven by a
//! policy trained on the nominal model.
//!
//! The policy's output is read as a *desired next state*: the velocity the nominal model
//! reaches under the policy's controls, `v̄_{t+1} = v_t + h ā_t` with
//! `ā_t = M₀⁻¹(B π(x_t) − b₀)` (M₀, b₀ the nominal mass matrix and bias − passive at x_t). At
//! every step the controller then solves for the controls that realize that acceleration under
//! *its* model of the robot, `u* = argmin_u ‖M̂⁻¹(B u − b̂) − ā_t‖²` (exact when the model is
//! fully actuated; least squares in acceleration on the unactuated rows), and after the step adds
//! the transition it saw, (q_t, v_t, (v_{t+1} − v_t)/h, B u_t), to a recursive least-squares
//! estimate of the inertial parameters ([`crate::identify`]). The controller's model is one of
//! [`Mode`]: the nominal (no learning), the one learned online, or the robot's true model (the
//! ceiling); [`Mode::Torque`] applies π(x_t) as torques, the baseline.
//!
//! The robot is the forward simulator of [`crate::dynamics::simulate`] with the true model.

use super::realize::{Known, Linearized};
use super::rollout::{step, SuccessCriterion};
use super::{Output, Policy, PolicyError};
use crate::dynamics::configuration::differentiate;
use crate::dynamics::simulate::Simulator;
use crate::identify::{RecursiveIdentification, RecursiveSettings, Sample};
use crate::model::Model;
use crate::problem::Problem;

/// Which model the controller inverts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The policy's output applied as torques (no model: the baseline).
    Torque,
    /// The desired next state realized under the nominal model (no learning).
    Nominal,
    /// The desired next state realized under the model identified online from the transitions
    /// seen so far (recursive least squares, starting at the nominal model).
    Online,
    /// The desired next state realized under the robot's true model (the ceiling).
    True,
}

impl Mode {
    /// All four, in the order of the experiment's table.
    pub const ALL: [Mode; 4] = [Mode::Torque, Mode::Nominal, Mode::Online, Mode::True];

    /// The name in RESULT.json and the tables: `torque`, `nominal`, `online`, `true`.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Torque => "torque",
            Mode::Nominal => "nominal",
            Mode::Online => "online",
            Mode::True => "true",
        }
    }
}

/// One closed-loop run on the true model.
#[derive(Clone, Debug, PartialEq)]
pub struct OnlineRun {
    /// (T+1) × nq; NaN from the knot where the simulation failed.
    pub q: Vec<f64>,
    /// Controls at knots 1..T−1.
    pub u: Vec<f64>,
    /// Whether the run meets the success criterion.
    pub success: bool,
    /// [`Mode::Online`]: the parameter estimate after each step (10 per body), else empty.
    pub estimates: Vec<Vec<f64>>,
}

/// τ(q, v, a) of the model a controller inverts.
enum Inverse {
    Known(Box<Known>),
    Learned(Box<RecursiveIdentification>),
}

impl Inverse {
    /// The model at (q, v), `None` when τ fails or M is not positive definite (a learned
    /// estimate early on can be off).
    fn linearize(&mut self, q: &[f64], v: &[f64]) -> Option<Linearized> {
        match self {
            Inverse::Known(known) => known.linearize(q, v),
            Inverse::Learned(rls) => {
                Linearized::of(v.len(), |a, out| rls.predict(q, v, a, out).is_ok())
            }
        }
    }
}

/// Runs `policy` closed loop on the robot `truth` (same topology as the problem's model, other
/// masses), from the problem's knots 0 and 1, with the controller of `mode`. A controls policy
/// gives its desired next state as the nominal model's acceleration under its controls; a
/// next-state policy ([`Output::NextState`]) gives it directly, and has no [`Mode::Torque`].
pub fn online_rollout(
    policy: &Policy,
    problem: &Problem,
    truth: &Model,
    criterion: &SuccessCriterion,
    mode: Mode,
) -> Result<OnlineRun, PolicyError> {
    let nominal = &*problem.model;
    policy.check_model(nominal)?;
    policy.check_model(truth)?;
    criterion.validate(problem)?;
    if mode == Mode::Torque && policy.output == Output::NextState {
        return Err(PolicyError::invalid(
            "policy",
            "a next-state policy has no torques to apply; the torque baseline needs a controls \
             policy",
        ));
    }
    let (n, nv, nu, h, t_max) = (
        nominal.nq(),
        nominal.nv(),
        nominal.nu(),
        problem.timestep,
        problem.horizon,
    );
    let mut nominal_known = Known::new(nominal);
    let actuation = nominal_known.actuation.clone();
    let mut controller = match mode {
        Mode::Torque | Mode::Nominal => None,
        Mode::True => Some(Inverse::Known(Box::new(Known::new(truth)))),
        Mode::Online => Some(Inverse::Learned(Box::new(
            RecursiveIdentification::new(nominal, &RecursiveSettings::default())
                .map_err(|e| PolicyError::invalid("online identification", e.to_string()))?,
        ))),
    };
    let mut q = problem.initial_trajectory();
    let mut u = vec![0.0; (t_max - 1) * nu];
    let mut sim = Simulator::new(truth);
    let mut ws = policy.net.workspace();
    let (mut x, mut v, mut v_next) = (vec![0.0; n + nv], vec![0.0; nv], vec![0.0; nv]);
    let (mut out, mut response) = (vec![0.0; policy.width()], vec![0.0; nv]);
    let mut solved = vec![0.0; nu];
    let mut window = vec![0.0; 3 * n];
    let mut estimates = Vec::new();
    let mut diverged = false;
    for t in 1..t_max {
        let (prev, cur) = (&q[(t - 1) * n..t * n], &q[t * n..(t + 1) * n]);
        differentiate(truth, prev, cur, h, &mut v);
        let mut u_t = vec![0.0; nu];
        policy.control(cur, &v, &mut x, &mut ws, &mut out);
        if policy.output == Output::Controls {
            u_t.copy_from_slice(&out);
        }
        if mode != Mode::Torque {
            let nominal_now = nominal_known.linearize(cur, &v);
            // The desired acceleration: a next-state policy's output, or what the nominal model
            // does under a controls policy's u (none where the nominal model cannot say).
            let desired = match policy.output {
                Output::NextState => Some(&out[..]),
                Output::Controls => nominal_now.as_ref().map(|m| {
                    m.acceleration(&actuation, &out, &mut response);
                    &response[..]
                }),
            };
            // Realized under the controller's model (the nominal one's linearization serves
            // when it is the nominal model); where that model cannot be inverted (a learned
            // estimate early on), under the nominal model, else the controls stay.
            if let Some(target) = desired {
                let own = controller.as_mut().and_then(|c| c.linearize(cur, &v));
                if own
                    .as_ref()
                    .or(nominal_now.as_ref())
                    .is_some_and(|m| m.realizing_controls(&actuation, target, &mut solved))
                {
                    u_t.copy_from_slice(&solved);
                }
            }
        }
        let ok = step(&mut sim, truth, [prev, cur], &u_t, h, &mut window);
        u[(t - 1) * nu..t * nu].copy_from_slice(&u_t);
        if !ok {
            q[(t + 1) * n..].fill(f64::NAN);
            diverged = true;
            break;
        }
        q[(t + 1) * n..(t + 2) * n].copy_from_slice(&window[2 * n..]);
        if let Some(Inverse::Learned(rls)) = controller.as_mut() {
            // The transition seen: a_t = (v_{t+1} − v_t)/h under the generalized force B u_t.
            differentiate(truth, &window[n..2 * n], &window[2 * n..], h, &mut v_next);
            let a: Vec<f64> = v_next.iter().zip(&v).map(|(w, v)| (w - v) / h).collect();
            let tau: Vec<f64> = (0..nv)
                .map(|r| (0..nu).map(|k| actuation[r * nu + k] * u_t[k]).sum())
                .collect();
            let sample = Sample {
                q: &window[n..2 * n],
                v: &v,
                a: &a,
                tau: &tau,
            };
            // A failed update (a transition too large for f64) keeps the estimate.
            let _ = rls.update(sample);
            estimates.push(rls.parameters());
        }
    }
    Ok(OnlineRun {
        success: !diverged && criterion.holds(&q, h),
        q,
        u,
        estimates,
    })
}

/// The robot of one experiment instance: `model` with every body's mass and rotational inertia
/// scaled by one factor drawn from U(1 − spread, 1 + spread) (its density changed; centres of
/// mass kept).
pub fn perturbed_masses(model: &Model, spread: f64, rng: &mut impl rand::Rng) -> (Model, Vec<f64>) {
    use rand::RngExt;
    let scales: Vec<f64> = model
        .bodies
        .iter()
        .map(|_| {
            if spread > 0.0 {
                rng.random_range(1.0 - spread..1.0 + spread)
            } else {
                1.0
            }
        })
        .collect();
    (with_mass_scales(model, &scales), scales)
}

/// [`perturbed_masses`], then every body's centre of mass moved by U(−shift, shift) metres along
/// each axis of its frame (its inertia about the centre kept); `shift` = 0 draws nothing more.
pub fn perturbed_robot(
    model: &Model,
    spread: f64,
    com_shift: f64,
    rng: &mut impl rand::Rng,
) -> Model {
    use rand::RngExt;
    let (mut robot, _) = perturbed_masses(model, spread, rng);
    if com_shift > 0.0 {
        for body in &mut robot.bodies {
            let mut d = || rng.random_range(-com_shift..com_shift);
            body.com += glam::DVec3::new(d(), d(), d());
        }
    }
    robot
}

/// `model` with body b's mass and rotational inertia scaled by `scales[b]`.
pub fn with_mass_scales(model: &Model, scales: &[f64]) -> Model {
    let mut out = model.clone();
    for (body, s) in out.bodies.iter_mut().zip(scales) {
        body.mass *= s;
        body.inertia *= s;
    }
    out
}

/// The robots of an experiment.
#[derive(Clone, Debug)]
pub enum Robots {
    /// Each instance's robot is the nominal model with every body's mass and inertia scaled by
    /// its own factor from U(1 − spread, 1 + spread) and its centre of mass moved by up to
    /// `com_shift` per axis ([`perturbed_robot`]), seeded.
    Perturbed {
        /// The relative spread of the masses, in [0, 1).
        spread: f64,
        /// The largest shift of a centre of mass along each axis, metres (≥ 0).
        com_shift: f64,
        /// The seed of the draws.
        seed: u64,
    },
    /// One given true model for every instance (same topology as the nominal one).
    Given(Box<Model>),
}

/// The experiment of issue 20: each mode of [`Mode::ALL`] from the same initial states on the
/// same robots.
#[derive(Clone, Debug)]
pub struct OnlineExperiment {
    /// The robots.
    pub robots: Robots,
    /// Per instance, its robot (the true model).
    pub truths: Vec<Model>,
    /// Per instance, each body's mass on the robot over its nominal mass.
    pub mass_scales: Vec<Vec<f64>>,
    /// Per instance, the run of each mode (in [`Mode::ALL`] order); [`Mode::Torque`] is `None`
    /// when no controls policy was given.
    pub runs: Vec<[Option<OnlineRun>; 4]>,
}

impl OnlineExperiment {
    /// Runs the modes from each of `problems`' starts (one instance each) on its robot, in
    /// parallel: [`Mode::Torque`] with `baseline` (a controls policy) or, without one, with
    /// `policy` when it is a controls policy; the others with `policy`.
    pub fn run(
        policy: &Policy,
        baseline: Option<&Policy>,
        problems: &[Problem],
        criterion: &SuccessCriterion,
        robots: Robots,
    ) -> Result<Self, PolicyError> {
        use rand::SeedableRng;
        use rayon::prelude::*;
        let torque = match baseline {
            Some(b) if b.output != Output::Controls => {
                return Err(PolicyError::invalid(
                    "baseline",
                    "the torque baseline must be a controls policy (policy train without \
                     --output next-state)",
                ))
            }
            Some(b) => Some(b),
            None => (policy.output == Output::Controls).then_some(policy),
        };
        let truths: Vec<Model> = match &robots {
            Robots::Perturbed {
                spread,
                com_shift,
                seed,
            } => {
                if !(spread.is_finite() && (0.0..1.0).contains(spread)) {
                    return Err(PolicyError::invalid(
                        "mass spread",
                        format!("must be in [0, 1), got {spread}"),
                    ));
                }
                if !(com_shift.is_finite() && *com_shift >= 0.0) {
                    return Err(PolicyError::invalid(
                        "com shift",
                        format!("must be a non-negative length in metres, got {com_shift}"),
                    ));
                }
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(*seed);
                problems
                    .iter()
                    .map(|p| perturbed_robot(&p.model, *spread, *com_shift, &mut rng))
                    .collect()
            }
            Robots::Given(model) => problems.iter().map(|_| (**model).clone()).collect(),
        };
        let runs = problems
            .par_iter()
            .zip(&truths)
            .map(|(problem, truth)| {
                let run = |p: &Policy, mode| online_rollout(p, problem, truth, criterion, mode);
                Ok([
                    torque.map(|b| run(b, Mode::Torque)).transpose()?,
                    Some(run(policy, Mode::Nominal)?),
                    Some(run(policy, Mode::Online)?),
                    Some(run(policy, Mode::True)?),
                ])
            })
            .collect::<Result<Vec<_>, PolicyError>>()?;
        let mass_scales = problems
            .iter()
            .zip(&truths)
            .map(|(p, truth)| {
                p.model
                    .bodies
                    .iter()
                    .zip(&truth.bodies)
                    .map(|(b, t)| if b.mass > 0.0 { t.mass / b.mass } else { 1.0 })
                    .collect()
            })
            .collect();
        Ok(OnlineExperiment {
            robots,
            truths,
            mass_scales,
            runs,
        })
    }

    /// The share of instances each mode (in [`Mode::ALL`] order) brought to success; `None`
    /// for a mode that was not run.
    pub fn success_rates(&self) -> [Option<f64>; 4] {
        let n = self.runs.len().max(1) as f64;
        std::array::from_fn(|m| {
            self.runs.first().and_then(|r| r[m].as_ref())?;
            Some(
                self.runs
                    .iter()
                    .filter(|r| r[m].as_ref().is_some_and(|run| run.success))
                    .count() as f64
                    / n,
            )
        })
    }

    /// [`OnlineExperiment::run`] from `count` initial states of `file`'s evaluation stream
    /// (default: `policy.eval_states`, seed `policy.seed + 1`, as `dircol policy eval`).
    pub fn for_file(
        file: &super::file::PolicyFile,
        policy: &Policy,
        baseline: Option<&Policy>,
        count: Option<usize>,
        seed: Option<u64>,
        robots: Robots,
    ) -> Result<Self, PolicyError> {
        use super::file::{check_count, instance, Stream, MAX_STATES};
        let spec = &file.policy;
        let base = file.base();
        if let Some(n) = count {
            check_count(n, MAX_STATES).map_err(|e| PolicyError::invalid("initial states", e))?;
        }
        let count = count.unwrap_or(spec.eval_states);
        let seed = seed.unwrap_or(spec.seed.wrapping_add(1));
        let criterion = spec.criterion(base)?;
        let problems: Vec<Problem> = spec
            .initial_states(count, seed, Stream::Evaluation)
            .iter()
            .map(|(q, v)| instance(base, q, v))
            .collect();
        Self::run(policy, baseline, &problems, &criterion, robots)
    }

    /// `online` of RESULT.json: `mass_spread`, `com_shift` and `perturb_seed` (or `true_model`, the given
    /// robot's name), `success_rates` and `successes` per mode (null for a mode not run),
    /// `mass_scales` per instance, and the first instance's online estimate of each body's mass
    /// after every step (`mass_estimates`, steps × bodies).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::{json, Map, Value};
        let rates = self.success_rates();
        let mut success_rates = Map::new();
        let mut successes = Map::new();
        for (m, mode) in Mode::ALL.iter().enumerate() {
            success_rates.insert(mode.as_str().into(), json!(rates[m]));
            let flags: Option<Vec<bool>> = self
                .runs
                .iter()
                .map(|r| r[m].as_ref().map(|run| run.success))
                .collect();
            successes.insert(mode.as_str().into(), json!(flags));
        }
        let masses: Vec<Vec<f64>> =
            self.runs
                .first()
                .and_then(|r| r[2].as_ref())
                .map_or(Vec::new(), |run| {
                    run.estimates
                        .iter()
                        .map(|p| {
                            p.iter()
                                .step_by(crate::identify::PER_BODY)
                                .copied()
                                .collect()
                        })
                        .collect()
                });
        let mut out = json!({
            "success_rates": Value::Object(success_rates),
            "successes": Value::Object(successes),
            "mass_scales": self.mass_scales,
            "mass_estimates": masses,
        });
        match &self.robots {
            Robots::Perturbed {
                spread,
                com_shift,
                seed,
            } => {
                out["mass_spread"] = json!(spread);
                out["com_shift"] = json!(com_shift);
                out["perturb_seed"] = json!(seed);
            }
            Robots::Given(model) => out["true_model"] = json!(model.name),
        }
        out
    }
}
