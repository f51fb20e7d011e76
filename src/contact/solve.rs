//! Levenberg-Marquardt over the continuation stages, and the solution's contact report.
//!
//! Each stage minimizes the cost of [`super::eval`] with its weights by steps
//!
//! ```text
//!     (JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr,    gain = (Φ(x) − Φ(x + δ)) / (−2 gᵀδ − δᵀ JᵀJ δ)
//! ```
//!
//! accepted when the gain exceeds 1e-4, with Nielsen's damping update (Madsen, Nielsen &
//! Tingleff 2004, §3.2), as the plain solver does. A stage ends after its iteration budget or
//! when a step predicts less than `tolerance · Φ` decrease. Between stages the free
//! configurations get a small seeded perturbation, smooth in time (the lecture's "small
//! perturbations between stages"), which also breaks the left–right symmetry of a standing
//! start: without it both legs move alike and the optimizer finds hops.

use super::eval::{
    activity, evaluate, fixed_mask, logit, EvalError, KnotReport, Normal, Scratch, StageWeights,
    VariableLayout,
};
use super::inner::InnerError;
use super::{ContactError, ContactProblem};
use crate::linalg::BlockTridiagonal;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::time::Instant;

/// Sine modes of a stage perturbation.
const PERTURBATION_MODES: usize = 3;

/// Why a contact solve stopped without a solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The problem was rejected before solving.
    #[error(transparent)]
    Invalid(#[from] ContactError),
    /// The cost could not be evaluated at the current point (an inner solve failed or a value
    /// was not finite), so no step can be taken from it.
    #[error("stage {stage}, iteration {iteration}: {source}")]
    Evaluation {
        stage: usize,
        iteration: usize,
        source: EvalError,
    },
    /// The final trajectory, controls or forces hold a NaN or an infinity.
    #[error("the solution's {what} is not finite")]
    NonFinite { what: &'static str },
}

impl SolveError {
    /// One word for RESULT.json's `status`: `invalid` (rejected before solving), `non_finite`
    /// (the plain solver's word: a value became NaN or infinite) or `failed` (an inner solve
    /// was singular).
    pub fn status(&self) -> &'static str {
        match self {
            SolveError::Invalid(_) => "invalid",
            SolveError::Evaluation {
                source:
                    EvalError::Inner {
                        source: InnerError::Singular,
                        ..
                    },
                ..
            } => "failed",
            SolveError::Evaluation { .. } | SolveError::NonFinite { .. } => "non_finite",
        }
    }
}

/// Per stage: iterations used, final cost, and whether it met its tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct StageReport {
    pub iterations: usize,
    pub cost: f64,
    pub converged: bool,
}

/// A solved contact problem. Per-knot arrays cover knots 0..=T (`q`, `activity`, `distance`,
/// `slip`, with `slip` 0 at knot 0) or 1..T−1 where the dynamics are defined (`u`, `force`,
/// `unexplained`).
#[derive(Clone, Debug)]
pub struct ContactSolution {
    /// (T+1) × nq.
    pub q: Vec<f64>,
    /// (T+1) × K, the activity of each site's phase.
    pub activity: Vec<f64>,
    /// (T+1) × K: site height above the ground plane.
    pub distance: Vec<f64>,
    /// (T+1) × K: tangential site speed |ṗ_x| (backward difference).
    pub slip: Vec<f64>,
    /// (T−1) × nu.
    pub u: Vec<f64>,
    /// (T−1) × K × 3: world-frame contact force of each site (y = 0: planar).
    pub force: Vec<f64>,
    /// T−1: norm of the generalized force left unexplained, |τ − Bu − Σ Jᵀf|.
    pub unexplained: Vec<f64>,
    /// The final stage's cost.
    pub cost: f64,
    pub iterations: usize,
    pub stages: Vec<StageReport>,
    pub seconds: f64,
}

impl ContactSolution {
    /// Whether the last stage met its tolerance.
    pub fn converged(&self) -> bool {
        self.stages.last().is_some_and(|s| s.converged)
    }
}

/// Runs every stage of `cp` from its initial guess.
///
/// # Example
///
/// ```no_run
/// let file = dircol::contact::file::load("examples/walker_cio.toml").unwrap();
/// let solution = dircol::contact::solve_contact(&file.problems[0]).unwrap();
/// println!("advance {:.3} m", solution.q[100 * 9] - solution.q[0]);
/// ```
#[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN prediction ends the stage too
pub fn solve_contact(cp: &ContactProblem) -> Result<ContactSolution, SolveError> {
    cp.validate()?;
    let start = Instant::now();
    let (nq, kk, big_t) = (cp.problem.nq(), cp.contact.sites.len(), cp.problem.horizon);
    let layout = VariableLayout::new(nq, kk, cp.contact.phase_knots, big_t);
    let fixed = fixed_mask(cp, &layout);
    let mut x = vec![0.0; layout.len()];
    let q0 = cp.problem.initial_trajectory();
    for t in 0..=big_t {
        let at = layout.q(t);
        x[at..at + nq].copy_from_slice(&q0[t * nq..(t + 1) * nq]);
    }
    let s0 = logit(cp.contact.initial_activity);
    for b in 0..layout.blocks {
        for k in 0..kk {
            x[layout.s(b, k)] = s0;
        }
    }
    let mut scratch = Scratch::new(cp);
    let mut normal = Normal::new(&layout);
    let mut matrix = BlockTridiagonal::new(layout.blocks, layout.block);
    let mut rng = ChaCha8Rng::seed_from_u64(cp.contact.seed);
    let mut stages = Vec::new();
    let mut total = 0;
    let mut cost = f64::NAN;
    let trace = std::env::var_os("DIRCOL_TRACE").is_some();
    for (si, stage) in cp.contact.stages.iter().enumerate() {
        if stage.perturbation > 0.0 {
            // Smooth in time (independent noise per knot would only add acceleration spikes
            // that the physics removes at once): per coordinate a random mix of the first
            // three sine modes of the horizon, zero at both ends.
            for i in 0..nq {
                let modes: Vec<f64> = (0..PERTURBATION_MODES)
                    .map(|_| rng.random_range(-1.0..1.0) * stage.perturbation)
                    .collect();
                for t in 0..=big_t {
                    let at = layout.q(t) + i;
                    if fixed[at] {
                        continue;
                    }
                    let phase = std::f64::consts::PI * t as f64 / big_t as f64;
                    x[at] += modes
                        .iter()
                        .enumerate()
                        .map(|(m, a)| a * ((m + 1) as f64 * phase).sin() / (m + 1) as f64)
                        .sum::<f64>();
                }
            }
        }
        let weights = StageWeights::from(stage);
        let (mut lambda, mut nu) = (1e-3, 2.0);
        let mut converged = false;
        let mut iterations = 0;
        let err = |iteration, source| SolveError::Evaluation {
            stage: si,
            iteration,
            source,
        };
        for it in 0..stage.iterations {
            iterations = it + 1;
            cost = evaluate(
                cp,
                &layout,
                &x,
                weights,
                &fixed,
                &mut scratch,
                Some(&mut normal),
                None,
            )
            .map_err(|e| err(it, e))?;
            matrix
                .diagonal_blocks_mut()
                .copy_from_slice(&normal.diagonal);
            matrix
                .sub_diagonal_blocks_mut()
                .copy_from_slice(&normal.sub_diagonal);
            let n = layout.block;
            let diag: Vec<f64> = (0..layout.len())
                .map(|i| normal.diagonal[(i / n) * n * n + (i % n) * (n + 1)])
                .collect();
            let floor = 1e-9 * diag.iter().fold(0.0_f64, |m, d| m.max(*d));
            let mut accepted = false;
            for _ in 0..30 {
                let shift: Vec<f64> = diag.iter().map(|d| lambda * d.max(floor)).collect();
                if matrix.factor_shifted_diagonal(&shift).is_err() {
                    lambda *= nu;
                    nu *= 2.0;
                    continue;
                }
                let mut delta: Vec<f64> = normal.gradient.iter().map(|g| -g).collect();
                matrix.solve_in_place(&mut delta);
                let a_delta = matrix.multiply(&delta);
                let gd: f64 = normal.gradient.iter().zip(&delta).map(|(g, d)| g * d).sum();
                let dad: f64 = delta.iter().zip(&a_delta).map(|(d, a)| d * a).sum();
                let predicted = -2.0 * gd - dad;
                if !(predicted > cp.contact.tolerance * cost) {
                    converged = lambda < 1.0;
                    if converged {
                        break;
                    }
                    lambda *= nu;
                    nu *= 2.0;
                    continue;
                }
                let trial_x: Vec<f64> = x.iter().zip(&delta).map(|(x, d)| x + d).collect();
                let trial = evaluate(
                    cp,
                    &layout,
                    &trial_x,
                    weights,
                    &fixed,
                    &mut scratch,
                    None,
                    None,
                );
                let gain = match trial {
                    Ok(c) => (cost - c) / predicted,
                    Err(_) => f64::NEG_INFINITY,
                };
                if gain > 1e-4 {
                    x = trial_x;
                    lambda *= (1.0 - (2.0 * gain - 1.0).powi(3)).max(1.0 / 3.0);
                    lambda = lambda.max(1e-12);
                    nu = 2.0;
                    accepted = true;
                    break;
                }
                lambda *= nu;
                nu *= 2.0;
            }
            if trace {
                // A developer's trace; a closed or full stderr is no reason to stop.
                let _ = writeln!(
                    std::io::stderr(),
                    "stage {si} iteration {it}: cost {cost:.6e} lambda {lambda:.2e}"
                );
            }
            if converged || !accepted {
                break;
            }
        }
        cost = evaluate(cp, &layout, &x, weights, &fixed, &mut scratch, None, None)
            .map_err(|e| err(iterations, e))?;
        total += iterations;
        stages.push(StageReport {
            iterations,
            cost,
            converged,
        });
    }
    let last = StageWeights::from(cp.contact.stages.last().expect("validated: stages"));
    let mut report = KnotReport::default();
    evaluate(
        cp,
        &layout,
        &x,
        last,
        &fixed,
        &mut scratch,
        None,
        Some(&mut report),
    )
    .map_err(|e| SolveError::Evaluation {
        stage: stages.len(),
        iteration: 0,
        source: e,
    })?;
    let solution = finish(
        cp,
        &layout,
        &x,
        report,
        cost,
        total,
        stages,
        start.elapsed().as_secs_f64(),
    );
    // Every evaluation checks its cost, so this should not trigger; it guards the figures
    // (a NaN compares false, and would pass every threshold) against what the cost misses.
    let all_finite = |xs: &[f64]| xs.iter().all(|v| v.is_finite());
    for (what, values) in [
        ("q", &solution.q),
        ("u", &solution.u),
        ("contact force", &solution.force),
        ("unexplained force", &solution.unexplained),
        ("site distance", &solution.distance),
        ("site slip", &solution.slip),
    ] {
        if !all_finite(values) {
            return Err(SolveError::NonFinite { what });
        }
    }
    if !solution.cost.is_finite() {
        return Err(SolveError::NonFinite { what: "cost" });
    }
    Ok(solution)
}

#[allow(clippy::too_many_arguments)]
fn finish(
    cp: &ContactProblem,
    layout: &VariableLayout,
    x: &[f64],
    report: KnotReport,
    cost: f64,
    iterations: usize,
    stages: Vec<StageReport>,
    seconds: f64,
) -> ContactSolution {
    use crate::dynamics::kinematics::{forward_kinematics, site_position, Workspace};
    let model = &cp.problem.model;
    let (nq, kk, big_t) = (model.nq(), cp.contact.sites.len(), cp.problem.horizon);
    let h = cp.problem.timestep;
    let mut ws = Workspace::new(model);
    let mut q = Vec::with_capacity((big_t + 1) * nq);
    let mut act = Vec::with_capacity((big_t + 1) * kk);
    let mut pos = Vec::with_capacity((big_t + 1) * kk);
    for t in 0..=big_t {
        let qt = layout.configuration(x, t);
        q.extend_from_slice(qt);
        forward_kinematics(model, &mut ws, qt);
        for (k, &s) in cp.contact.sites.iter().enumerate() {
            act.push(activity(x[layout.s(layout.phase(t), k)]));
            pos.push(site_position(model, &ws, s));
        }
    }
    let distance = pos.iter().map(|p| p.z).collect();
    let slip = (0..=big_t)
        .flat_map(|t| {
            let pos = &pos;
            (0..kk).map(move |k| {
                if t == 0 {
                    0.0
                } else {
                    ((pos[t * kk + k].x - pos[(t - 1) * kk + k].x) / h).abs()
                }
            })
        })
        .collect();
    let force = report
        .force
        .chunks(2)
        .flat_map(|f| [f[0], 0.0, f[1]])
        .collect();
    ContactSolution {
        q,
        activity: act,
        distance,
        slip,
        u: report.u,
        force,
        unexplained: report.unexplained,
        cost,
        iterations,
        stages,
        seconds,
    }
}
