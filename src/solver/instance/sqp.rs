//! Sequential quadratic programming for hard equality constraints (the unactuated dynamics).
//!
//! With the merit's conventions (objective `f = Σ r²`, half-gradient `g_f = J_fᵀ r`, Lagrangian
//! `L = f + 2 λᵀc`), each step solves the KKT system of the local quadratic model, regularized by
//! `−I/ρ` in its multiplier block (Nocedal & Wright, *Numerical Optimization*, §18.1; the
//! regularization is what makes it banded and positive definite):
//!
//! ```text
//!     [ H_L   Cᵀ  ] [ δ  ]     [ g_f + Cᵀλ ]
//!     [ C   −I/ρ  ] [ Δλ ] = − [ c         ]
//!
//!     ⇔  (H_L + ρ CᵀC) δ = −(g_f + Cᵀ(λ + ρ c)),     λ⁺ = λ + ρ (c + C δ)
//! ```
//!
//! with `H_L = J_fᵀJ_f + Σ r_f ∇²r_f + Σ λ ∇²c` (Gauss-Newton in `f` until the first steps have
//! settled, then Newton). The left-hand side is exactly the bands an evaluation with
//! [`crate::eval::Multipliers::sqp`] returns, so the block-tridiagonal factorization is
//! unchanged; as ρ grows the step tends to the exact SQP step, and `λ⁺` to its multipliers.
//!
//! Globalization: Levenberg-Marquardt damping of `H_L` alone (μ·diag(H_L), not of the penalty
//! block, which would stall the constraint directions) and a filter (Fletcher & Leyffer 2002; the
//! line-search filter of Wächter & Biegler 2006, §2.3, with damping in place of backtracking):
//! a trial is accepted when no earlier pair (θ, f) of constraint violation `θ = ‖c‖₁` and
//! objective dominates it, θ stays below 10× its value at the hand-over, and it improves on the
//! current point, either by an Armijo decrease of f (when the linear model promises an objective
//! decrease large against θ and θ is already small) or by a small decrease of θ or of f; the
//! latter steps add their point to the filter. A trial is also accepted when it decreases the ℓ1
//! merit `φ = f + ν ‖c‖₁` by a gain ratio above 1e-4 (ν above twice the largest multiplier, the
//! exactness threshold of the ℓ1 penalty, N&W Thm 17.3; predicted decrease
//! `−2 g_fᵀδ − δᵀH_Lδ + ν (‖c‖₁ − ‖c + Cδ‖₁)`, N&W eq. 18.36, which the convergence test also
//! reads): there is no restoration phase, and this descent step is the way out where the
//! filter's history blocks every nearby point. A trial that is rejected and does not lower θ
//! gets a second-order correction first.
//!
//! Why a filter: the ℓ1 merit alone rejected good Newton steps after the hand-over (gains −3 to
//! −28 on steps the filter accepts) and grew μ until the damping slowed the endgame to linear
//! convergence (a swing-up to x = −0.9 m: 38 iterations, 21 with the filter). On the 48-instance
//! batch the filter takes 17% fewer instructions (median 17 against 22 iterations, max 21
//! against 40).

use super::{Instance, Phase};
use crate::dynamics::configuration::{retract_trajectory, retract_trajectory_in_place};
use crate::solver::driver::{self, Iteration, Kind, Observer, StopTest, Trial};
use crate::solver::Settings;
use crate::solver::Status;

/// The regularization ρ of the KKT system's multiplier block.
pub(super) const REGULARIZATION: f64 = 1e6;

/// The augmented-Lagrangian Gauss-Newton phase hands over to SQP when its steps predict less
/// than this relative decrease.
pub(super) const SWITCH: f64 = 1e-2;

/// Changes of φ below [`driver::ROUNDING`] (relative) are rounding (φ is a sum over the knots):
/// a trial must improve f, or θ weighted by ν, by more. Without it the filter accepted noise for
/// 2000 iterations when asked for an optimality tolerance of 1e-15; with it such trials are
/// rejected until the damping gives up, which ends the solve at the rounding floor.
const ROUNDING: f64 = driver::ROUNDING;

/// A negative relative prediction at least this large is rounding (g_f and Cᵀλ cancel), not a
/// predicted increase.
const NEGATIVE_ROUNDING: f64 = -1e-9;

/// A damping this small makes a step a Newton step, not a damped one (for [`FINAL_STEP`]).
const NEWTON_DAMPING: f64 = 1e-6;

/// A full Newton step that predicts at most this many times the optimality tolerance (relative)
/// is the last one: accepted and feasible, its end point is the solution, without another
/// evaluation. Newton's endgame is quadratic (relative predictions 7e-4, 2.5e-6, 2e-11 on the
/// swing-up), so the point after such a step predicts about (1e-9)² — far below the tolerance.
/// Saves the evaluation that only confirmed convergence (with its curvature), a sixteenth of
/// a swing-up.
const FINAL_STEP: f64 = 1e3;

/// Margin of the ℓ1 penalty over ‖2λ‖∞.
const PENALTY_MARGIN: f64 = 2.0;

/// The filter's margins γ_θ = γ_f and Armijo constant η, and the switching condition's exponents
/// s_f and s_θ (Wächter & Biegler 2006, §2.3 and Table 1 of the IPOPT paper).
const FILTER_MARGIN: f64 = 1e-5;
const ARMIJO: f64 = 1e-4;
const SWITCHING_F: f64 = 2.3;
const SWITCHING_THETA: f64 = 1.1;

/// Largest violation a trial may reach, relative to the hand-over point's (IPOPT allows 10⁴×;
/// the hand-over point is nearly feasible, and with 10⁴× a swing-up started from ρ = 1000
/// wandered to 70× its violation and back, stalling 9 of 48 instances).
const THETA_MAX: f64 = 10.0;

/// A guess that meets the hard rows (an earlier answer, another solver's optimum) starts in
/// SQP: with the augmented Lagrangian's λ = 0 its first step would trade feasibility for cost
/// and leave the point (the cart-pole started at its own optimum took 10 iterations to come
/// back). The first step only estimates the multipliers (its λ⁺); if the step from there
/// predicts at most [`SWITCH`], the point is near a solution and SQP goes on, otherwise the
/// solve starts afresh in the augmented Lagrangian as it would have (a feasible guess far from
/// any optimum, such as hanging at rest, converged in fewer iterations that way: the cart-pole
/// with a soft terminal cost failed when SQP went on from rest).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) enum Probe {
    /// Not probing.
    #[default]
    Off,
    /// The next step estimates the multipliers.
    Estimate,
    /// The next step says whether SQP goes on.
    Judge,
}

/// SQP bookkeeping of one instance.
#[derive(Default)]
pub(super) struct SqpState {
    /// The equality rows' multipliers and constraint values (every knot's first `n_eq` rows
    /// of [`crate::eval::Multipliers::lambda`]; the bound rows after them are not used here).
    lambda: Vec<f64>,
    c: Vec<f64>,
    /// λ⁺ of the last computed step, adopted when the step is accepted.
    lambda_next: Vec<f64>,
    /// C δ per equality row.
    jstep: Vec<f64>,
    /// ρ·diag(CᵀC) per variable, to damp H_L alone.
    penalty_diagonal: Vec<f64>,
    /// ℓ1 penalty ν (the merit φ = f + ν θ).
    nu: f64,
    /// Objective f and violation θ = ‖c‖₁ at the current point, and the linear model's
    /// objective decrease −2 g_fᵀδ for the current step.
    f: f64,
    theta: f64,
    decrease_f: f64,
    /// The filter's entries (θ, f), already shifted by their margins, and its bounds on θ.
    filter: Vec<(f64, f64)>,
    theta_max: f64,
    theta_min: f64,
    /// Whether the trial is a second-order correction, and the correction.
    correcting: bool,
    correction: Vec<f64>,
    /// Whether the next step is the first after the hand-over (whose λ⁺ replaces poor
    /// multipliers, see [`Instance::plan_sqp_step`]).
    pub(super) estimate: bool,
    /// Where a feasible guess's trial of SQP stands ([`Probe`]).
    pub(super) probe: Probe,
    /// Whether the trial is expected to be the solution (see [`FINAL_STEP`]): evaluated without
    /// speculative bands, and accepted and feasible it ends the solve.
    pub(super) final_step: bool,
}

/// ‖c‖₁.
fn l1(c: &[f64]) -> f64 {
    c.iter().map(|x| x.abs()).sum()
}

/// The equality rows of a per-knot constraint vector (n_eq of every `per_knot`).
fn equality_rows(full: &[f64], n_eq: usize, per_knot: usize, out: &mut Vec<f64>) {
    out.clear();
    for knot in full.chunks_exact(per_knot) {
        out.extend_from_slice(&knot[..n_eq]);
    }
}

/// The recorded equality-row Jacobians ([`crate::eval::Evaluation::constraint_jacobian`]),
/// each with the index of its window's first variable (knot t − 1 of row (t, r)).
fn constraint_rows<'a>(
    jacobian: &'a [f64],
    layout: &crate::eval::Layout,
) -> impl Iterator<Item = (usize, &'a [f64])> + 'a {
    let (nq, n_eq) = (layout.nq, layout.unactuated.len());
    jacobian
        .chunks_exact(3 * nq)
        .enumerate()
        .map(move |(row, jr)| ((row / n_eq) * nq, jr))
}

impl Instance {
    /// Hands over from the augmented-Lagrangian Gauss-Newton phase: first-order multipliers
    /// `λ + ρc`, the large regularization, Newton curvature.
    pub(super) fn start_sqp(&mut self) {
        let rho = self.mult.rho;
        let (n_eq, per_knot) = (
            self.layout.unactuated.len(),
            self.layout.constraints_per_knot(),
        );
        for (l, c) in self
            .mult
            .lambda
            .chunks_exact_mut(per_knot)
            .zip(self.eval.constraints.chunks_exact(per_knot))
        {
            for (l, c) in l[..n_eq].iter_mut().zip(&c[..n_eq]) {
                *l += rho * c;
            }
        }
        self.sqp_eligible = false;
        self.al_rho = rho;
        self.sqp.filter.clear();
        self.sqp.theta_max = 0.0;
        self.sqp.estimate = true;
        self.mult.rho = REGULARIZATION;
        self.mult.sqp = true;
        self.use_sqp = true;
        self.newton = true;
        self.outer_iterations += 1;
        self.phase = Phase::Evaluate;
    }

    /// After a bands evaluation (or a rejected step): the damped SQP step, its predicted ℓ1
    /// decrease, and the convergence test.
    pub(super) fn plan_sqp_step(&mut self, settings: &Settings, observer: &dyn Observer) {
        let layout = &self.layout;
        let (nq, n) = (layout.nq, layout.variables());
        let width = 3 * nq;
        let n_eq = layout.unactuated.len();
        let rho = self.mult.rho;
        let jac = &self.eval.constraint_jacobian;
        let sqp = &mut self.sqp;
        let per_knot = layout.constraints_per_knot();
        equality_rows(&self.mult.lambda, n_eq, per_knot, &mut sqp.lambda);
        equality_rows(&self.eval.constraints, n_eq, per_knot, &mut sqp.c);
        sqp.penalty_diagonal.clear();
        sqp.penalty_diagonal.resize(n, 0.0);
        for (first, jr) in constraint_rows(jac, layout) {
            for (k, x) in jr.iter().enumerate() {
                sqp.penalty_diagonal[first + k] += rho * x * x;
            }
        }
        let h = &self.bands.hessian;
        let bs = h.block_size();
        let diag = |row: usize| h.diagonal(row / bs)[(row % bs, row % bs)];
        let lagrangian_diag = |row: usize| {
            if row < n && !layout.pinned[row / nq] {
                (diag(row) - sqp.penalty_diagonal[row]).abs()
            } else {
                1.0
            }
        };
        let floor = self
            .damping
            .floor((0..n).map(lagrangian_diag).fold(0.0f64, f64::max));
        for row in 0..layout.paired_variables() {
            self.shift[row] = self.damping.shift(lagrangian_diag(row), floor);
        }
        let Some((g_step, s_h_s)) = self.damped_step(floor, settings) else {
            return;
        };

        // C δ, λ⁺ and the pieces of the predicted decrease.
        let sqp = &mut self.sqp;
        let c = &sqp.c;
        sqp.jstep.clear();
        sqp.jstep.extend(
            constraint_rows(&self.eval.constraint_jacobian, &self.layout).map(|(first, jr)| {
                jr.iter()
                    .zip(&self.step[first..first + width])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
            }),
        );
        sqp.lambda_next.clear();
        sqp.lambda_next.extend(
            sqp.lambda
                .iter()
                .zip(c)
                .zip(&sqp.jstep)
                .map(|((l, c), js)| l + rho * (c + js)),
        );
        // g = g_f + Cᵀ(λ + ρc), so g_fᵀδ = gᵀδ − (λ + ρc)ᵀCδ.
        let multiplier_part: f64 = sqp
            .lambda
            .iter()
            .zip(c)
            .zip(&sqp.jstep)
            .map(|((l, c), js)| (l + rho * c) * js)
            .sum();
        let penalty_part: f64 = rho * sqp.jstep.iter().map(|x| x * x).sum::<f64>();
        let largest = sqp.lambda_next.iter().fold(0.0f64, |m, l| m.max(l.abs()));
        let objective = self.eval.merit - self.eval.penalty;
        let norm = l1(c);
        let linearized: f64 = c.iter().zip(&sqp.jstep).map(|(c, js)| (c + js).abs()).sum();
        let lagrangian_decrease = -2.0 * (g_step - multiplier_part) - (s_h_s - penalty_part);
        // ν large enough that the step is a descent direction of φ with a margin (N&W 18.36):
        // pred ≥ 0.1 ν (‖c‖₁ − ‖c + Cδ‖₁).
        let reduction = norm - linearized;
        let needed = if reduction > 0.0 {
            (-lagrangian_decrease).max(0.0) / (0.9 * reduction)
        } else {
            0.0
        };
        sqp.nu = (PENALTY_MARGIN * 2.0 * largest).max(needed);
        sqp.f = objective;
        sqp.theta = norm;
        sqp.decrease_f = -2.0 * (g_step - multiplier_part);
        if sqp.theta_max == 0.0 {
            // Bounds relative to the hand-over point's violation.
            sqp.theta_max = (THETA_MAX * norm).max(1e-6);
            sqp.theta_min = 1e-4 * norm.max(1.0);
        }
        self.predicted = lagrangian_decrease + sqp.nu * reduction;
        let phi = objective + sqp.nu * norm;
        let relative = self.predicted / (1.0 + phi.abs());
        observer.iteration(&Iteration {
            instance: self.index,
            iteration: self.iterations,
            merit: phi,
            cost: self.eval.cost,
            violation: self.eval.violation,
            damping: self.damping.mu(),
            penalty: self.mult.rho,
            predicted: relative,
            kind: Kind::Sqp {
                l1_penalty: sqp.nu,
                newton: self.newton,
            },
        });
        // A feasible guess's trial of SQP ([`Probe`]).
        match std::mem::take(&mut self.sqp.probe) {
            Probe::Estimate => {
                // λ⁺ as below; this hand-over's estimate is then done.
                copy_equality_rows(&self.sqp.lambda_next, &self.layout, &mut self.mult.lambda);
                self.sqp.estimate = false;
                self.sqp.probe = Probe::Judge;
                self.phase = Phase::Evaluate;
                return;
            }
            Probe::Judge if !(NEGATIVE_ROUNDING..=SWITCH).contains(&relative) => {
                // Not near a solution: the augmented Lagrangian from scratch, as without the
                // probe.
                self.restart_lagrangian(self.al_rho, settings);
                return;
            }
            _ => {}
        }
        // The first step after the hand-over predicts an increase: its multipliers λ + ρc are
        // poor (λ = 0 and c ≈ 0 where the solve reaches SQP from a feasible point), so H_L
        // lacks Σ λ ∇²c, and the filter rejected that step and the next ones until μ reached
        // 1e7 (50 iterations from IPOPT's acrobot optimum). Its λ⁺ is the KKT system's
        // estimate at this point (exact at a KKT point as the regularization grows, whatever
        // H_L): adopt it and evaluate again, without moving.
        if std::mem::take(&mut self.sqp.estimate) && relative < NEGATIVE_ROUNDING {
            copy_equality_rows(&self.sqp.lambda_next, &self.layout, &mut self.mult.lambda);
            self.phase = Phase::Evaluate;
            return;
        }
        // A negative prediction this small is rounding (g_f and Cᵀλ cancel): nothing left to
        // gain; a larger one says nothing about stationarity.
        let rounded = relative.max(0.0);
        self.damping.predicted(if relative >= NEGATIVE_ROUNDING {
            rounded
        } else {
            f64::INFINITY
        });
        let stop = StopTest::new(settings);
        let feasible = stop.feasible(self.eval.violation);
        // Stationary: the whole prediction is within the tolerance, or, at a feasible point,
        // its objective part is. The rest, ν (‖c‖₁ − ‖c + Cδ‖₁) ≤ ν ‖c‖₁, is feasibility's,
        // which the violation test judges: at a feasible point ‖c‖₁ is a sum of rounding over
        // the knots, and ν times it can exceed the tolerance on its own (the acrobot started at
        // IPOPT's optimum: 2.6e-12 relative, against 1e-12).
        let objective_relative = lagrangian_decrease / (1.0 + phi.abs());
        let flat = relative >= NEGATIVE_ROUNDING
            && (stop.optimal(relative, self.damping.mu())
                || feasible && stop.optimal(objective_relative, self.damping.mu()));
        if flat && feasible {
            self.finish(Status::Converged);
            return;
        }
        if settings.second_order && !self.newton && relative.abs() <= self.inner_tolerance {
            // Near the solution of the Gauss-Newton model: redo this point with the curvature.
            self.newton = true;
            self.outer_iterations += 1;
            self.phase = Phase::Evaluate;
            return;
        }
        // Nearly undamped (μ ≤ 1e-6: a Newton step, not a damped one) and in its quadratic
        // endgame.
        self.sqp.final_step = self.newton
            && self.damping.mu() <= NEWTON_DAMPING
            && relative >= NEGATIVE_ROUNDING
            && relative <= FINAL_STEP * settings.optimality_tolerance;
        retract_trajectory(&self.problem.model, &self.q, &self.step, &mut self.trial);
        self.phase = Phase::Trial;
    }

    /// Second-order correction (N&W §18.3, Maratos effect): the constraints are strongly curved
    /// (M(q) a), so c(q + δ) keeps a term ½ δᵀ∇²c δ that the linear model does not see and the
    /// filter rejects good steps. The correction `d` solves
    /// `(H_L + ρCᵀC) d = −ρ Cᵀ c(q + δ)` with the factorization at hand (≈ the least-norm `d`
    /// with `C d = −c(q + δ)` as ρ grows) and the trial moves to q + δ + d.
    fn start_correction(&mut self) {
        let layout = &self.layout;
        let nq = layout.nq;
        let n_eq = layout.unactuated.len();
        let per_knot = layout.constraints_per_knot();
        let rho = self.mult.rho;
        let sqp = &mut self.sqp;
        sqp.correction.clear();
        sqp.correction.resize(layout.paired_variables(), 0.0);
        for (row, (first, jr)) in
            constraint_rows(&self.eval.constraint_jacobian, layout).enumerate()
        {
            let c = self.trial_eval.constraints[(row / n_eq) * per_knot + row % n_eq];
            for (k, x) in jr.iter().enumerate() {
                sqp.correction[first + k] -= rho * x * c;
            }
        }
        for (k, pinned) in layout.pinned.iter().enumerate() {
            if *pinned {
                sqp.correction[k * nq..(k + 1) * nq].fill(0.0);
            }
        }
        self.bands.hessian.solve_in_place(&mut sqp.correction);
        sqp.correcting = true;
        retract_trajectory_in_place(&self.problem.model, &mut self.trial, &sqp.correction);
        self.phase = Phase::Trial;
    }

    /// After the trial evaluation: accept (and adopt λ⁺) or reject by the filter, trying a
    /// second-order correction first when a rejected trial did not lower the violation.
    pub(super) fn judge_sqp_trial(&mut self, settings: &Settings, observer: &dyn Observer) {
        let (n_eq, per_knot) = (
            self.layout.unactuated.len(),
            self.layout.constraints_per_knot(),
        );
        let f_trial = self.trial_eval.merit - self.trial_eval.penalty;
        let theta_trial: f64 = self
            .trial_eval
            .constraints
            .chunks_exact(per_knot)
            .map(|knot| l1(&knot[..n_eq]))
            .sum();
        let sqp = &mut self.sqp;
        let acceptable_to_filter = f_trial.is_finite()
            && theta_trial <= sqp.theta_max
            && sqp
                .filter
                .iter()
                .all(|&(theta, f)| theta_trial <= theta || f_trial <= f);
        // An objective step: the model promises a decrease of f that dominates θ, and θ is small.
        let objective_step = sqp.theta <= sqp.theta_min
            && sqp.decrease_f > 0.0
            && sqp.decrease_f.powf(SWITCHING_F) > sqp.theta.powf(SWITCHING_THETA);
        let f_noise = ROUNDING * (1.0 + sqp.f.abs());
        let theta_noise = f_noise / sqp.nu.max(1e-300);
        let improves = if objective_step {
            f_trial <= sqp.f - ARMIJO * sqp.decrease_f - f_noise
        } else {
            theta_trial <= (1.0 - FILTER_MARGIN) * sqp.theta - theta_noise
                || f_trial <= sqp.f - FILTER_MARGIN * sqp.theta - f_noise
        };
        // Or a sufficient decrease of the ℓ1 merit (a descent step the filter's history blocks).
        let phi = sqp.f + sqp.nu * sqp.theta;
        let gain = (phi - (f_trial + sqp.nu * theta_trial)) / self.predicted;
        let merit_decrease = self.predicted > 0.0 && gain > driver::ACCEPT_GAIN;
        let accept = (acceptable_to_filter && improves) || merit_decrease;
        observer.trial(&Trial {
            instance: self.index,
            objective: f_trial,
            theta: theta_trial,
            accepted: accept,
            objective_step,
            corrected: sqp.correcting,
        });
        let corrected = std::mem::take(&mut sqp.correcting);
        if !accept && !corrected && theta_trial >= sqp.theta && self.predicted > 0.0 {
            self.start_correction();
            return;
        }
        if !accept {
            self.rejected(settings);
            return;
        }
        if !objective_step {
            let entry = (
                (1.0 - FILTER_MARGIN) * sqp.theta,
                sqp.f - FILTER_MARGIN * sqp.theta,
            );
            sqp.filter
                .retain(|&(theta, f)| theta < entry.0 || f < entry.1);
            sqp.filter.push(entry);
        }
        // λ ← λ⁺ on the equality rows.
        copy_equality_rows(&self.sqp.lambda_next, &self.layout, &mut self.mult.lambda);
        // No gain ratio under a filter: an accepted step counts as a full gain (μ shrinks
        // threefold, the most Nielsen's rule allows).
        self.damping.accepted(1.0);
        let finished = std::mem::take(&mut self.sqp.final_step)
            && self.trial_eval.violation <= settings.constraint_tolerance;
        self.adopt_trial();
        if finished {
            // The trial's evaluation (merit, cost, violation) is the current one now.
            std::mem::swap(&mut self.eval, &mut self.trial_eval);
            self.finish(Status::Converged);
        }
    }

    /// The multipliers a speculative trial evaluation uses: the current ones with λ⁺ on the
    /// equality rows, those the step adopts if accepted.
    pub(super) fn prepare_trial_multipliers(&mut self) {
        self.trial_mult.clone_from(&self.mult);
        copy_equality_rows(
            &self.sqp.lambda_next,
            &self.layout,
            &mut self.trial_mult.lambda,
        );
    }
}

/// Writes the equality rows `rows` (n_eq a knot) into a per-knot multiplier vector.
fn copy_equality_rows(rows: &[f64], layout: &crate::eval::Layout, lambda: &mut [f64]) {
    let (n_eq, per_knot) = (layout.unactuated.len(), layout.constraints_per_knot());
    for (full, next) in lambda
        .chunks_exact_mut(per_knot)
        .zip(rows.chunks_exact(n_eq))
    {
        full[..n_eq].copy_from_slice(next);
    }
}
