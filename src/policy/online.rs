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

use super::rollout::{step, SuccessCriterion};
use super::{Policy, PolicyError};
use crate::dynamics::configuration::differentiate;
use crate::dynamics::simulate::Simulator;
use crate::dynamics::{inverse_dynamics, Workspace};
use crate::identify::{RecursiveIdentification, RecursiveSettings, Sample};
use crate::linalg::dense::{cholesky_in_place, cholesky_solve};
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
    Known(Box<(Model, Workspace)>),
    Learned(Box<RecursiveIdentification>),
}

impl Inverse {
    fn known(model: &Model) -> Self {
        Inverse::Known(Box::new((model.clone(), Workspace::new(model))))
    }

    fn tau(&mut self, q: &[f64], v: &[f64], a: &[f64], out: &mut [f64]) -> bool {
        match self {
            Inverse::Known(known) => {
                let (model, ws) = &mut **known;
                inverse_dynamics(model, ws, q, v, a, out).is_ok()
            }
            Inverse::Learned(rls) => rls.predict(q, v, a, out).is_ok(),
        }
    }

    /// The model at (q, v): τ(q, v, a) = M a + b, from nv + 1 evaluations of τ (exact: τ is
    /// affine in a), with M factored; `None` when τ fails or M is not positive definite (a
    /// learned estimate early on can be off).
    fn linearize(&mut self, q: &[f64], v: &[f64]) -> Option<Linearized> {
        let nv = v.len();
        let (mut e, mut column) = (vec![0.0; nv], vec![0.0; nv]);
        let mut b = vec![0.0; nv];
        let mut factor = vec![0.0; nv * nv]; // column-major
        if !self.tau(q, v, &e, &mut b) {
            return None;
        }
        for i in 0..nv {
            e[i] = 1.0;
            if !self.tau(q, v, &e, &mut column) {
                return None;
            }
            e[i] = 0.0;
            for (r, c) in column.iter().enumerate() {
                factor[i * nv + r] = c - b[r];
            }
        }
        cholesky_in_place(&mut factor, nv).ok()?;
        Some(Linearized { factor, b })
    }
}

/// A model's dynamics at one state, `τ = M a + b`, with M's Cholesky factor.
struct Linearized {
    factor: Vec<f64>,
    b: Vec<f64>,
}

impl Linearized {
    /// The acceleration `M⁻¹(B u − b)` (`actuation` B, nv × nu row-major).
    fn acceleration(&self, actuation: &[f64], u: &[f64]) -> Vec<f64> {
        let (nv, nu) = (self.b.len(), u.len());
        let mut a: Vec<f64> = (0..nv)
            .map(|r| (0..nu).map(|k| actuation[r * nu + k] * u[k]).sum::<f64>() - self.b[r])
            .collect();
        cholesky_solve(&self.factor, nv, &mut a);
        a
    }

    /// `argmin_u ‖M⁻¹(B u − b) − ā‖²`, or `None` when the least-squares system is singular.
    fn realizing_controls(&self, actuation: &[f64], target: &[f64], nu: usize) -> Option<Vec<f64>> {
        let nv = self.b.len();
        // G = M⁻¹ B column by column, and r = ā + M⁻¹ b: minimize ‖G u − r‖².
        let mut g = vec![0.0; nv * nu]; // column-major, nv × nu
        for k in 0..nu {
            let column = &mut g[k * nv..(k + 1) * nv];
            for (r, c) in column.iter_mut().enumerate() {
                *c = actuation[r * nu + k];
            }
            cholesky_solve(&self.factor, nv, column);
        }
        let mut r = self.b.clone();
        cholesky_solve(&self.factor, nv, &mut r);
        r.iter_mut().zip(target).for_each(|(r, t)| *r += t);
        let mut normal = vec![0.0; nu * nu];
        let mut rhs = vec![0.0; nu];
        for i in 0..nu {
            let gi = &g[i * nv..(i + 1) * nv];
            rhs[i] = gi.iter().zip(&r).map(|(a, b)| a * b).sum();
            for j in 0..nu {
                normal[j * nu + i] = gi
                    .iter()
                    .zip(&g[j * nv..(j + 1) * nv])
                    .map(|(a, b)| a * b)
                    .sum();
            }
        }
        cholesky_in_place(&mut normal, nu).ok()?;
        cholesky_solve(&normal, nu, &mut rhs);
        rhs.iter().all(|x| x.is_finite()).then_some(rhs)
    }
}

/// Runs `policy` closed loop on the robot `truth` (same topology as the problem's model, other
/// masses), from the problem's knots 0 and 1, with the controller of `mode`.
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
    let (n, nv, nu, h, t_max) = (
        nominal.nq(),
        nominal.nv(),
        nominal.nu(),
        problem.timestep,
        problem.horizon,
    );
    let actuation = nominal.actuation_matrix();
    let mut nominal_inverse = Inverse::known(nominal);
    let mut controller = match mode {
        Mode::Torque | Mode::Nominal => None,
        Mode::True => Some(Inverse::known(truth)),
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
    let mut window = vec![0.0; 3 * n];
    let mut estimates = Vec::new();
    let mut diverged = false;
    for t in 1..t_max {
        let (prev, cur) = (&q[(t - 1) * n..t * n], &q[t * n..(t + 1) * n]);
        differentiate(truth, prev, cur, h, &mut v);
        let mut u_t = vec![0.0; nu];
        policy.control(cur, &v, &mut x, &mut ws, &mut u_t);
        if mode != Mode::Torque {
            // The desired acceleration: what the nominal model does under the policy, realized
            // under the controller's model (the nominal one's linearization serves both when it
            // is the nominal model).
            if let Some(nominal_now) = nominal_inverse.linearize(cur, &v) {
                let desired = nominal_now.acceleration(&actuation, &u_t);
                let own = controller.as_mut().map(|c| c.linearize(cur, &v));
                let model_now = match &own {
                    None => Some(&nominal_now),
                    Some(linearized) => linearized.as_ref(),
                };
                if let Some(solved) =
                    model_now.and_then(|m| m.realizing_controls(&actuation, &desired, nu))
                {
                    u_t = solved;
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

/// `model` with body b's mass and rotational inertia scaled by `scales[b]`.
pub fn with_mass_scales(model: &Model, scales: &[f64]) -> Model {
    let mut out = model.clone();
    for (body, s) in out.bodies.iter_mut().zip(scales) {
        body.mass *= s;
        body.inertia *= s;
    }
    out
}

/// The experiment of issue 20: each mode of [`Mode::ALL`] from the same initial states on the
/// same perturbed robots.
#[derive(Clone, Debug)]
pub struct OnlineExperiment {
    /// The relative spread of the masses.
    pub spread: f64,
    /// The seed of the perturbations.
    pub seed: u64,
    /// Per instance, the mass scale of each body.
    pub mass_scales: Vec<Vec<f64>>,
    /// Per instance, the run of each mode (in [`Mode::ALL`] order).
    pub runs: Vec<[OnlineRun; 4]>,
}

impl OnlineExperiment {
    /// Runs the four modes from each of `problems`' starts (one instance each) on a robot of
    /// [`perturbed_masses`], in parallel.
    pub fn run(
        policy: &Policy,
        problems: &[Problem],
        criterion: &SuccessCriterion,
        spread: f64,
        seed: u64,
    ) -> Result<Self, PolicyError> {
        use rand::SeedableRng;
        use rayon::prelude::*;
        if !(spread.is_finite() && (0.0..1.0).contains(&spread)) {
            return Err(PolicyError::invalid(
                "mass spread",
                format!("must be in [0, 1), got {spread}"),
            ));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let robots: Vec<(Model, Vec<f64>)> = problems
            .iter()
            .map(|p| perturbed_masses(&p.model, spread, &mut rng))
            .collect();
        let runs = problems
            .par_iter()
            .zip(&robots)
            .map(|(problem, (truth, _))| {
                let run = |mode| online_rollout(policy, problem, truth, criterion, mode);
                Ok([
                    run(Mode::Torque)?,
                    run(Mode::Nominal)?,
                    run(Mode::Online)?,
                    run(Mode::True)?,
                ])
            })
            .collect::<Result<Vec<_>, PolicyError>>()?;
        Ok(OnlineExperiment {
            spread,
            seed,
            mass_scales: robots.into_iter().map(|(_, s)| s).collect(),
            runs,
        })
    }

    /// The share of instances each mode (in [`Mode::ALL`] order) brought to success.
    pub fn success_rates(&self) -> [f64; 4] {
        let n = self.runs.len().max(1) as f64;
        std::array::from_fn(|m| self.runs.iter().filter(|r| r[m].success).count() as f64 / n)
    }
}

impl OnlineExperiment {
    /// [`OnlineExperiment::run`] from `count` initial states of `file`'s evaluation stream
    /// (default: `policy.eval_states`, seed `policy.seed + 1`, as `dircol policy eval`), on
    /// robots perturbed with `perturb_seed`.
    pub fn for_file(
        file: &super::file::PolicyFile,
        policy: &Policy,
        count: Option<usize>,
        seed: Option<u64>,
        spread: f64,
        perturb_seed: u64,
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
        Self::run(policy, &problems, &criterion, spread, perturb_seed)
    }

    /// `online` of RESULT.json: `mass_spread`, `perturb_seed`, `success_rates` and `successes`
    /// per mode, `mass_scales` per instance, and the first instance's online estimate of each
    /// body's mass after every step (`mass_estimates`, steps × bodies).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::{json, Map, Value};
        let rates = self.success_rates();
        let mut success_rates = Map::new();
        let mut successes = Map::new();
        for (m, mode) in Mode::ALL.iter().enumerate() {
            success_rates.insert(mode.as_str().into(), json!(rates[m]));
            successes.insert(
                mode.as_str().into(),
                json!(self.runs.iter().map(|r| r[m].success).collect::<Vec<_>>()),
            );
        }
        let masses: Vec<Vec<f64>> = self.runs.first().map_or(Vec::new(), |r| {
            r[2].estimates
                .iter()
                .map(|p| {
                    p.iter()
                        .step_by(crate::identify::PER_BODY)
                        .copied()
                        .collect()
                })
                .collect()
        });
        json!({
            "mass_spread": self.spread,
            "perturb_seed": self.seed,
            "success_rates": Value::Object(success_rates),
            "successes": Value::Object(successes),
            "mass_scales": self.mass_scales,
            "mass_estimates": masses,
        })
    }
}
