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
//! block, which would stall the constraint directions) with the gain-ratio test on the ℓ1 merit
//! `φ = f + ν ‖c‖₁`, whose predicted decrease is `−2 g_fᵀδ − δᵀH_Lδ + ν (‖c‖₁ − ‖c + Cδ‖₁)`
//! (N&W eq. 18.36), and ν kept above twice the largest multiplier (`‖2λ‖∞`, the exactness
//! threshold of the ℓ1 penalty, N&W Thm 17.3).

use super::{Instance, Phase, Settings};
use crate::solver::Status;

/// The regularization ρ of the KKT system's multiplier block.
pub(super) const REGULARIZATION: f64 = 1e6;

/// The augmented-Lagrangian Gauss-Newton phase hands over to SQP when its steps predict less
/// than this relative decrease.
pub(super) const SWITCH: f64 = 1e-2;

/// Margin of the ℓ1 penalty over ‖2λ‖∞.
const PENALTY_MARGIN: f64 = 2.0;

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
    /// ℓ1 penalty ν and the merit φ at the current point.
    nu: f64,
    phi: f64,
    /// The uncorrected trial point and its evaluation and gain, while a second-order
    /// correction is being tried.
    first_trial: Vec<f64>,
    first_eval: crate::eval::Evaluation,
    first_gain: Option<f64>,
    correction: Vec<f64>,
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
        self.mult.rho = REGULARIZATION;
        self.mult.sqp = true;
        self.use_sqp = true;
        self.newton = true;
        self.outer_iterations += 1;
        self.phase = Phase::Evaluate;
    }

    /// After a bands evaluation (or a rejected step): the damped SQP step, its predicted ℓ1
    /// decrease, and the convergence test.
    pub(super) fn plan_sqp_step(&mut self, settings: &Settings) {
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
        let floor = (0..n).map(lagrangian_diag).fold(0.0f64, f64::max) * 1e-10;
        for row in 0..layout.paired_variables() {
            self.shift[row] = self.mu * lagrangian_diag(row).max(floor).max(1e-300);
        }
        let Some((g_step, s_h_s)) = self.damped_step(floor) else {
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
        sqp.phi = objective + sqp.nu * norm;
        self.predicted = lagrangian_decrease + sqp.nu * reduction;
        let relative = self.predicted / (1.0 + sqp.phi.abs());
        if super::trace_enabled() {
            eprintln!(
                "sqp {:3} phi {:.10e} cost {:.8} viol {:.2e} pred {:.2e} mu {:.1e} nu {:.1e} {}",
                self.iterations,
                sqp.phi,
                self.eval.cost,
                self.eval.violation,
                relative,
                self.mu,
                sqp.nu,
                if self.newton { "newton" } else { "gn" }
            );
        }
        let feasible = self.eval.violation <= settings.constraint_tolerance;
        // A negative prediction this small is rounding (g_f and Cᵀλ cancel): nothing left to gain.
        let flat = relative <= settings.optimality_tolerance && relative >= -1e-9;
        if flat && self.mu <= 1.0 && feasible {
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
        for (t, (q, s)) in self.trial.iter_mut().zip(self.q.iter().zip(&self.step)) {
            *t = q + s;
        }
        self.phase = Phase::Trial;
    }

    /// Second-order correction (N&W §18.3, Maratos effect): the constraints are strongly curved
    /// (M(q) a), so c(q + δ) keeps a term ½ δᵀ∇²c δ that the linear model does not see and the
    /// ℓ1 merit rejects or shrinks good steps. The correction `d` solves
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
        sqp.first_trial.clone_from(&self.trial);
        std::mem::swap(&mut sqp.first_eval, &mut self.trial_eval);
        for (t, d) in self.trial.iter_mut().zip(&sqp.correction) {
            *t += d;
        }
        self.phase = Phase::Trial;
    }

    /// After the trial evaluation: accept (and adopt λ⁺) or reject by the ℓ1 gain ratio,
    /// trying a second-order correction first when the gain is poor.
    pub(super) fn judge_sqp_trial(&mut self, settings: &Settings) {
        let (n_eq, per_knot) = (
            self.layout.unactuated.len(),
            self.layout.constraints_per_knot(),
        );
        let objective = self.trial_eval.merit - self.trial_eval.penalty;
        let violation: f64 = self
            .trial_eval
            .constraints
            .chunks_exact(per_knot)
            .map(|knot| l1(&knot[..n_eq]))
            .sum();
        let phi_trial = objective + self.sqp.nu * violation;
        let mut gain = if phi_trial.is_finite() && self.predicted > 0.0 {
            (self.sqp.phi - phi_trial) / self.predicted
        } else {
            f64::NEG_INFINITY
        };
        if super::trace_enabled() {
            eprintln!(
                "    gain {gain:.3}{}",
                if self.sqp.first_gain.is_some() {
                    " (corrected)"
                } else {
                    ""
                }
            );
        }
        match self.sqp.first_gain.take() {
            None if gain < 0.75 && self.predicted > 0.0 && self.eval.violation < 1e-2 => {
                self.sqp.first_gain = Some(gain);
                self.start_correction();
                return;
            }
            Some(first) if first > gain => {
                // The correction did worse: judge the uncorrected step.
                std::mem::swap(&mut self.trial, &mut self.sqp.first_trial);
                std::mem::swap(&mut self.trial_eval, &mut self.sqp.first_eval);
                gain = first;
            }
            _ => {}
        }
        if gain > 1e-4 {
            std::mem::swap(&mut self.q, &mut self.trial);
            for (full, next) in self
                .mult
                .lambda
                .chunks_exact_mut(per_knot)
                .zip(self.sqp.lambda_next.chunks_exact(n_eq))
            {
                full[..n_eq].copy_from_slice(next);
            }
            self.accepted(gain, settings);
        } else {
            self.rejected(settings);
        }
    }
}
