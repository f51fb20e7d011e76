//! Training: joint optimization of the policy and N trajectories by alternation, or plain
//! regression on independently optimized trajectories (the baseline).
//!
//! Joint (iteration k = 0, 1, …): (a) solve the N trajectory problems as one batch — at k = 0
//! plainly, after that with the effort measured from the policy's controls along the previous
//! trajectories (`h Σ R (u_t − π(x_t))²`, the "stay close to the policy" term, R =
//! `consistency`), warm-started from the previous trajectories; (b) regress the policy (warm
//! start, same Adam state) onto the trajectories' (x_t, u_t), with noise injection x_t + ε →
//! u_t + K_t ε when noise is on. It stops after `iterations` alternations, or earlier once the
//! policy reproduces the optimized controls (relative mismatch below 1e-3).
//!
//! The state x_t = (q_t, v_t) is the network's input as the simulator holds it (nq + nv numbers,
//! quaternions as is), with v_t = (q_t ⊖ q_{t−1}) / h. Noise lives on the state's tangent
//! (2·nv numbers, the columns of the gains K_t): the noisy input is (q_t ⊕ ε_q, v_t + ε_v), so
//! a perturbed quaternion stays unit (on hinges and slides this is x_t + ε).
//!
//! A next-state policy ([`super::Output::NextState`]) is trained the same way on the targets
//! a_t = (v_{t+1} − v_t)/h of the trajectories (the desired next state's acceleration): the
//! joint term measures the controls that realize the policy's output under the model, and a
//! noisy sample's target is the model's acceleration at x_t + ε under u_t + K ε.
//!
//! Noise is streamed: every epoch visits each sample once clean and `noise_copies` times with a
//! fresh ε drawn per visit from the seeded generator, so memory is that of the clean data set
//! (N·(T−1) samples with their gains) whatever the number of copies.

// Index loops over layer rows and sample coordinates read like the formulas.
#![allow(clippy::needless_range_loop)]

use super::file::{check_noise_copies, instance, PolicySpec, Stream};
use super::gain::feedback_gains;
use super::mlp::{Adam, Mlp};
use super::realize::Known;
use super::rollout::{rollout, SuccessCriterion};
use super::{Output, Policy, PolicyError};
use crate::dynamics::configuration::{differentiate, integrate};
use crate::eval::Evaluator;
use crate::model::Model;
use crate::problem::Problem;
use crate::solver::{solve_batch, Settings, Solution};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::time::Instant;

/// How the policy is trained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Alternate joint trajectory solves and regression (the lecture's method).
    Joint,
    /// Regress once on independently optimized trajectories (same epochs in total).
    Plain,
}

/// Options beyond the `[policy]` table.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Joint training or plain regression.
    pub method: Method,
    /// Noise copies per sample and epoch (0: no noise injection).
    pub noise_copies: usize,
}

/// What the caller hears during training.
#[derive(Clone, Debug)]
pub enum Event {
    /// A trajectory batch solve progressed.
    Solving {
        /// The alternation (0-based).
        iteration: usize,
        /// Trajectories finished so far.
        done: usize,
        /// Trajectories in the batch.
        total: usize,
    },
    /// An epoch ended with this mean training loss.
    Epoch {
        /// The alternation (0-based).
        iteration: usize,
        /// The epoch within it (0-based).
        epoch: usize,
        /// Mean training loss of the epoch.
        loss: f64,
    },
    /// An alternation ended.
    Iteration(IterationRecord),
}

/// One alternation.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationRecord {
    /// The alternation (0-based).
    pub iteration: usize,
    /// Trajectories that converged (only those are regressed on).
    pub converged: usize,
    /// Mean trajectory cost (with the joint term when present).
    pub trajectory_cost: f64,
    /// Fraction of the optimized trajectories (converged ones) that meet the success criterion.
    pub trajectory_success: f64,
    /// Σ|π(x) − u|² / Σ|u|² over the trajectories, before this iteration's regression.
    pub mismatch_before: f64,
    /// The same after the regression.
    pub mismatch_after: f64,
    /// Mean training loss of the last epoch.
    pub loss: f64,
    /// Closed-loop success rate on the validation states.
    pub validation_success: f64,
    /// Wall time since training began.
    pub seconds: f64,
}

/// The trained policy and its learning curve.
#[derive(Clone, Debug)]
pub struct TrainReport {
    /// The trained policy.
    pub policy: Policy,
    /// One record per alternation.
    pub iterations: Vec<IterationRecord>,
    /// Mean training loss per epoch, all iterations in order.
    pub epoch_losses: Vec<f64>,
    /// Largest relative stationarity residual of the multiplier fits (gains).
    pub gain_stationarity: f64,
    /// Wall time of the whole training.
    pub seconds: f64,
}

/// The clean data set: x_t = (q_t, v_t), u_t, the network's target y_t (u_t, or a next-state
/// policy's a_t = (v_{t+1} − v_t)/h) and K_t of every knot 1..T−1 of every trajectory.
struct Dataset {
    /// nq + nv: the network's input.
    nx: usize,
    /// nv: where v starts in x is `nx − nv`.
    nv: usize,
    nu: usize,
    /// The target's width: nu, or nv for a next-state policy.
    ny: usize,
    x: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    /// nu × 2nv per sample (the gains' tangent columns), empty without noise.
    k: Vec<f64>,
}

impl Dataset {
    fn len(&self) -> usize {
        self.u.len() / self.nu
    }
}

fn states_and_controls(
    model: &Model,
    output: Output,
    solution: &Solution,
    h: f64,
    data: &mut Dataset,
) {
    let (n, nu) = (model.nq(), model.nu());
    let t_max = solution.q.len() / n - 1;
    let q = &solution.q;
    let (mut v, mut v_next) = (vec![0.0; model.nv()], vec![0.0; model.nv()]);
    for t in 1..t_max {
        let (prev, cur) = (&q[(t - 1) * n..t * n], &q[t * n..(t + 1) * n]);
        differentiate(model, prev, cur, h, &mut v);
        data.x.extend_from_slice(cur);
        data.x.extend_from_slice(&v);
        let u = &solution.u[(t - 1) * nu..t * nu];
        data.u.extend_from_slice(u);
        match output {
            Output::Controls => data.y.extend_from_slice(u),
            Output::NextState => {
                differentiate(model, cur, &q[(t + 1) * n..(t + 2) * n], h, &mut v_next);
                data.y
                    .extend(v_next.iter().zip(&v).map(|(next, now)| (next - now) / h));
            }
        }
    }
}

/// Σ|π(x) − y|² / Σ|y|².
fn mismatch(policy: &Policy, data: &Dataset) -> f64 {
    let mut ws = policy.net.workspace();
    let mut u = vec![0.0; data.ny];
    let (mut num, mut den) = (0.0, 0.0);
    for s in 0..data.len() {
        policy
            .net
            .forward(&data.x[s * data.nx..(s + 1) * data.nx], &mut ws, &mut u);
        for k in 0..data.ny {
            let target = data.y[s * data.ny + k];
            num += (u[k] - target).powi(2);
            den += target * target;
        }
    }
    num / den.max(1e-300)
}

/// Sets the input and output normalization from the data (mean, std with a floor).
fn normalize(net: &mut Mlp, data: &Dataset) {
    let stats = |values: &[f64], width: usize, j: usize| {
        let count = values.len() / width;
        let mean = (0..count).map(|s| values[s * width + j]).sum::<f64>() / count as f64;
        let var = (0..count)
            .map(|s| (values[s * width + j] - mean).powi(2))
            .sum::<f64>()
            / count as f64;
        (mean, var.sqrt().max(1e-6))
    };
    for j in 0..data.nx {
        (net.input_mean[j], net.input_std[j]) = stats(&data.x, data.nx, j);
    }
    for k in 0..data.ny {
        (net.output_mean[k], net.output_std[k]) = stats(&data.y, data.ny, k);
    }
}

/// The loss of predicting the mean control (y = 0, u = output_mean) on the clean data, in
/// the same normalized units as the training loss: about nu right after [`normalize`].
fn mean_prediction_loss(net: &Mlp, data: &Dataset) -> f64 {
    let mut total = 0.0;
    for s in 0..data.len() {
        for k in 0..data.ny {
            total += ((data.y[s * data.ny + k] - net.output_mean[k]) / net.output_std[k]).powi(2);
        }
    }
    total / data.len().max(1) as f64
}

/// A training loss this many times that of predicting the mean control (and at least this
/// many normalized units) means the regression diverged: a network that fits at all is far
/// below the mean's loss, and one at 10⁴ times it has weights running away.
const DIVERGED_LOSS_FACTOR: f64 = 1e4;

/// Why the regression has diverged, if it has: a non-finite loss or weight, or a loss far
/// above that of the mean prediction (`reference`).
fn divergence(net: &Mlp, loss: f64, reference: f64) -> Option<String> {
    if !loss.is_finite() {
        return Some(format!("the training loss is {loss}"));
    }
    if let Some(i) = net.params.iter().position(|p| !p.is_finite()) {
        return Some(format!("weight {i} is {}", net.params[i]));
    }
    let limit = DIVERGED_LOSS_FACTOR * reference.max(1.0);
    (loss > limit).then(|| {
        format!(
            "the training loss {loss:.3e} is over {DIVERGED_LOSS_FACTOR:.0e} times the loss of \
             predicting the mean control, {reference:.3e}"
        )
    })
}

/// A standard normal draw (Box-Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Samples per parallel slice of a minibatch gradient.
const GRADIENT_SLICE: usize = 64;

/// One epoch of minibatch Adam; returns the mean loss over the visits. `manifold` is the model
/// when it has ball or free joints (noisy configurations are then q ⊕ ε_q); `next_state` is
/// the model of a next-state policy, whose noisy target is that model's acceleration at the
/// noisy state under the noisy controls u + K ε.
#[allow(clippy::too_many_arguments)]
fn epoch(
    manifold: Option<&Model>,
    next_state: Option<&Model>,
    net: &mut Mlp,
    adam: &mut Adam,
    data: &Dataset,
    noise: &[f64],
    copies: usize,
    batch: usize,
    rng: &mut ChaCha8Rng,
    order: &mut Vec<usize>,
) -> f64 {
    let (nx, nu, ny, nk) = (data.nx, data.nu, data.ny, 2 * data.nv);
    let nq = nx - data.nv;
    let mut known = next_state.map(Known::new);
    let mut u_noisy = vec![0.0; nu];
    let passes = 1 + if data.k.is_empty() { 0 } else { copies };
    let mut total = 0.0;
    let mut visits = 0usize;
    // Noisy inputs and targets of one minibatch: batch-sized buffers, refilled per batch.
    let mut xb = vec![0.0; batch * nx];
    let mut ub = vec![0.0; batch * ny];
    let mut eps = vec![0.0; nk];
    let mut grad = vec![0.0; net.params.len()];
    for pass in 0..passes {
        order.clear();
        order.extend(0..data.len());
        for i in (1..order.len()).rev() {
            let j = rng.random_range(0..=i);
            order.swap(i, j);
        }
        for chunk in order.chunks(batch) {
            for (b, &s) in chunk.iter().enumerate() {
                let (x, y) = (&mut xb[b * nx..(b + 1) * nx], &mut ub[b * ny..(b + 1) * ny]);
                x.copy_from_slice(&data.x[s * nx..(s + 1) * nx]);
                y.copy_from_slice(&data.y[s * ny..(s + 1) * ny]);
                if pass > 0 {
                    for (e, sd) in eps.iter_mut().zip(noise) {
                        *e = sd * normal(rng);
                    }
                    let k = &data.k[s * nu * nk..(s + 1) * nu * nk];
                    if let Some(model) = manifold {
                        let (q, v) = x.split_at_mut(nq);
                        integrate(model, q, &eps[..data.nv], 1.0);
                        v.iter_mut().zip(&eps[data.nv..]).for_each(|(v, e)| *v += e);
                    } else {
                        for j in 0..nx {
                            x[j] += eps[j];
                        }
                    }
                    u_noisy.copy_from_slice(&data.u[s * nu..(s + 1) * nu]);
                    for c in 0..nu {
                        u_noisy[c] += (0..nk).map(|j| k[c * nk + j] * eps[j]).sum::<f64>();
                    }
                    match known.as_mut() {
                        None => y.copy_from_slice(&u_noisy),
                        Some(known) => {
                            let (q, v) = x.split_at(nq);
                            if !known.accelerate(q, v, &u_noisy, y) {
                                // Not a model's state (M singular): the clean target.
                                y.copy_from_slice(&data.y[s * ny..(s + 1) * ny]);
                            }
                        }
                    }
                }
            }
            let weight = 1.0 / chunk.len() as f64;
            let shared: &Mlp = net;
            // Fixed slices of the minibatch, summed in order: the same gradient bit for bit
            // whatever the thread count or scheduling.
            let parts: Vec<(Vec<f64>, f64)> = (0..chunk.len())
                .collect::<Vec<_>>()
                .par_chunks(GRADIENT_SLICE)
                .map(|slice| {
                    let mut g = vec![0.0; shared.params.len()];
                    let mut ws = shared.workspace();
                    let mut l = 0.0;
                    for &b in slice {
                        l += shared.accumulate_gradient(
                            &xb[b * nx..(b + 1) * nx],
                            &ub[b * ny..(b + 1) * ny],
                            weight,
                            &mut ws,
                            &mut g,
                        );
                    }
                    (g, l)
                })
                .collect();
            grad.fill(0.0);
            let mut loss = 0.0;
            for (g, l) in &parts {
                grad.iter_mut().zip(g).for_each(|(a, b)| *a += b);
                loss += l;
            }
            adam.step(&mut net.params, &grad);
            total += loss * chunk.len() as f64;
            visits += chunk.len();
        }
    }
    total / visits.max(1) as f64
}

/// The task solved from the centre of the initial-state box (with a larger iteration budget):
/// the initial guess of every training trajectory, which are then a warm start away (from the
/// file's straight-line guess a swing-up takes thousands of Gauss-Newton iterations).
fn seed_trajectory(
    base: &Problem,
    solver: &Settings,
    spec: &PolicySpec,
    evaluator: &dyn Evaluator,
) -> Result<Vec<f64>, PolicyError> {
    let s = &spec.initial_state;
    let mid = |lo: &[f64], hi: &[f64]| -> Vec<f64> {
        lo.iter().zip(hi).map(|(a, b)| 0.5 * (a + b)).collect()
    };
    let centre = instance(base, &mid(&s.q_low, &s.q_high), &mid(&s.v_low, &s.v_high));
    let settings = Settings {
        max_iterations: solver.max_iterations.max(SEED_ITERATIONS),
        ..solver.clone()
    };
    let solution = solve_batch(std::slice::from_ref(&centre), &settings, evaluator, None)
        .pop()
        .expect("one problem gives one solution");
    if !solution.converged() {
        return Err(PolicyError::Numerical(format!(
            "the task from the centre of the initial-state box did not converge ({}) in {} \
             iterations; give the problem file an initial_guess",
            solution.status.as_str(),
            solution.iterations
        )));
    }
    Ok(solution.q)
}

/// Iteration budget of the seed solve.
const SEED_ITERATIONS: usize = 10_000;

/// Trains a policy for `base` (the task from one initial state) as the `[policy]` table says.
/// Deterministic for a given spec and seed, whatever the thread count (gradient slices are
/// summed in a fixed order).
pub fn train(
    base: &Problem,
    solver: &Settings,
    spec: &PolicySpec,
    options: &TrainOptions,
    evaluator: &dyn Evaluator,
    on_event: &(dyn Fn(Event) + Sync),
) -> Result<TrainReport, PolicyError> {
    let start = Instant::now();
    let model = &*base.model;
    let (nv, nu, h) = (model.nv(), model.nu(), base.timestep);
    base.validate()
        .map_err(|e| PolicyError::invalid("problem", e.to_string()))?;
    spec.validate(base)?;
    let criterion: SuccessCriterion = spec.criterion(base)?;
    check_noise_copies(options.noise_copies)
        .map_err(|m| PolicyError::invalid("noise_copies", m))?;
    let noisy = options.noise_copies > 0;
    if noisy && spec.noise.len() != 2 * nv {
        return Err(PolicyError::invalid(
            "policy.noise",
            format!(
                "noise injection needs {} standard deviations (2·nv, one per tangent direction \
                 of the state)",
                2 * nv
            ),
        ));
    }
    let manifold = (!model.is_scalar()).then_some(model);
    let seed_guess = seed_trajectory(base, solver, spec, evaluator)?;
    let problems: Vec<Problem> = spec
        .initial_states(spec.trajectories, spec.seed, Stream::Training)
        .iter()
        .map(|(q, v)| {
            let mut p = instance(base, q, v);
            if p.initial_guess.is_none() {
                p.initial_guess = Some(seed_guess.clone());
            }
            p
        })
        .collect();
    let validation: Vec<Problem> = spec
        .initial_states(spec.validation_states, spec.seed, Stream::Validation)
        .iter()
        .map(|(q, v)| instance(base, q, v))
        .collect();
    let consistency = spec.consistency.map(|c| vec![c; nu]);
    let mut policy = Policy::for_model_as(&base.model, spec.output, &spec.hidden, spec.seed)?;
    let next_state = (spec.output == Output::NextState).then_some(model);
    let mut adam = Adam::new(policy.net.params.len(), spec.learning_rate);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed.wrapping_add(0x5eed));
    let mut order = Vec::new();
    let (iterations, epochs) = match options.method {
        Method::Joint => (spec.iterations, spec.epochs),
        Method::Plain => (1, spec.iterations * spec.epochs),
    };
    let mut current: Vec<Problem> = problems.clone();
    let mut solutions: Vec<Solution> = Vec::new();
    let mut records = Vec::new();
    let mut epoch_losses = Vec::new();
    let mut gain_stationarity = 0.0f64;
    for it in 0..iterations {
        if it > 0 {
            // The joint term: effort measured from the policy along the current trajectories.
            current = problems
                .iter()
                .zip(&solutions)
                .map(|(p, s)| {
                    let mut p = p.clone();
                    if s.converged() {
                        p.control_reference = Some(policy.controls_along(model, &s.q, h));
                        p.initial_guess = Some(s.q.clone());
                    } else {
                        p.control_reference =
                            Some(policy.controls_along(model, &p.initial_trajectory(), h));
                    }
                    if let Some(r) = &consistency {
                        p.effort = r.clone();
                    }
                    p
                })
                .collect();
        }
        let report = |done: usize, total: usize| {
            on_event(Event::Solving {
                iteration: it,
                done,
                total,
            })
        };
        solutions = solve_batch(&current, solver, evaluator, Some(&report));
        let converged: Vec<usize> = (0..solutions.len())
            .filter(|&i| solutions[i].converged())
            .collect();
        if converged.is_empty() {
            return Err(PolicyError::Numerical(format!(
                "iteration {it}: no trajectory converged"
            )));
        }
        let mut data = Dataset {
            nx: model.nq() + nv,
            nv,
            nu,
            ny: policy.width(),
            x: Vec::new(),
            u: Vec::new(),
            y: Vec::new(),
            k: Vec::new(),
        };
        for &i in &converged {
            states_and_controls(model, spec.output, &solutions[i], h, &mut data);
        }
        if noisy {
            let gains = converged
                .par_iter()
                .map(|&i| feedback_gains(&current[i], &solutions[i].q))
                .collect::<Result<Vec<_>, _>>()?;
            for g in gains {
                gain_stationarity = gain_stationarity.max(g.stationarity);
                data.k.extend_from_slice(&g.values);
            }
        }
        if it == 0 {
            normalize(&mut policy.net, &data);
        }
        let mismatch_before = if it == 0 {
            f64::NAN
        } else {
            mismatch(&policy, &data)
        };
        let reference = mean_prediction_loss(&policy.net, &data);
        let mut loss = f64::NAN;
        for e in 0..epochs {
            loss = epoch(
                manifold,
                next_state,
                &mut policy.net,
                &mut adam,
                &data,
                &spec.noise,
                options.noise_copies,
                spec.batch_size,
                &mut rng,
                &mut order,
            );
            epoch_losses.push(loss);
            if let Some(why) = divergence(&policy.net, loss, reference) {
                let culprit = if noisy {
                    format!(
                        "lower policy.learning_rate (now {:e}; 1e-3 is a safe start) or \
                         policy.noise (the injected noise's standard deviations)",
                        spec.learning_rate
                    )
                } else {
                    format!(
                        "policy.learning_rate = {:e} is too large for this problem (1e-3 is a \
                         safe start)",
                        spec.learning_rate
                    )
                };
                return Err(PolicyError::Numerical(format!(
                    "alternation {it}, epoch {e}: the regression diverged ({why}); {culprit}"
                )));
            }
            on_event(Event::Epoch {
                iteration: it,
                epoch: e,
                loss,
            });
        }
        let mismatch_after = mismatch(&policy, &data);
        let successes = validation
            .par_iter()
            .map(|p| rollout(&policy, p, &criterion).map(|r| r.success))
            .collect::<Result<Vec<_>, _>>()?;
        let record = IterationRecord {
            iteration: it,
            converged: converged.len(),
            trajectory_cost: converged.iter().map(|&i| solutions[i].cost).sum::<f64>()
                / converged.len() as f64,
            trajectory_success: converged
                .iter()
                .filter(|&&i| criterion.holds(&solutions[i].q, h))
                .count() as f64
                / converged.len() as f64,
            mismatch_before,
            mismatch_after,
            loss,
            validation_success: successes.iter().filter(|&&s| s).count() as f64
                / successes.len() as f64,
            seconds: start.elapsed().as_secs_f64(),
        };
        on_event(Event::Iteration(record.clone()));
        records.push(record);
        if it > 0 && mismatch_before < 1e-3 {
            break;
        }
    }
    Ok(TrainReport {
        policy,
        iterations: records,
        epoch_losses,
        gain_stationarity,
        seconds: start.elapsed().as_secs_f64(),
    })
}
