//! The state of the coupled robust problem between Gauss-Newton steps: trajectories, shared
//! controls, multipliers, the Schur complement onto the controls ([`super::elimination`]), the
//! damped step, and the merit gradient (for tests of optimality).

use super::controls::{control_model, control_terms, for_each_bound};
use super::coupled::{for_each_sample, Sample, SampleMerit, Scratch, Shape};
use super::solve::RobustSolution;
use super::{EnsembleError, RobustProblem};
use crate::dynamics::configuration::retract_trajectory;
use crate::dynamics::simulate::simulate_batch;
use crate::problem::{ControlBounds, Enforcement};
use crate::solver::{driver, Status};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Mat, MatMut, MatRef, Par};
use rayon::prelude::*;

/// ∇Φ per sample (knots 2..T) and over the controls, and the scale of its parts.
#[derive(Clone, Debug, PartialEq)]
pub struct MeritGradient {
    /// Per sample, ∂Φ/∂δ over the free knots 2..T (tangent increments, q ⊕ δ), (T−1) × nv.
    pub x: Vec<Vec<f64>>,
    /// ∂Φ/∂u over the shared controls, (T−1) × nu.
    pub u: Vec<f64>,
    /// The largest magnitude among the gradient's terms (for relative tolerances).
    pub scale: f64,
}

impl MeritGradient {
    /// The Euclidean norm of the whole gradient (samples and controls).
    pub fn norm(&self) -> f64 {
        self.x
            .iter()
            .flatten()
            .chain(&self.u)
            .map(|g| g * g)
            .sum::<f64>()
            .sqrt()
    }
}

/// Totals over all rows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Totals {
    /// Φ, the merit the steps minimize.
    pub merit: f64,
    /// The soft terms: task, effort, soft dynamics and soft bounds.
    pub cost: f64,
    /// The averaged task terms alone.
    pub task: f64,
    /// The effort alone.
    pub effort: f64,
    /// The largest hard-constraint violation over all samples.
    pub violation: f64,
    /// Whether every value was finite.
    pub finite: bool,
}

/// The state of the coupled problem: trajectories, controls, multipliers, and after
/// [`CoupledState::linearize`] the Schur complement onto the controls.
pub struct CoupledState<'a> {
    rp: &'a RobustProblem,
    shape: Shape,
    samples: Vec<Sample>,
    u: Vec<f64>,
    trial_u: Vec<f64>,
    du: Vec<f64>,
    bound_lambda: Vec<f64>,
    /// Penalty ρ.
    pub rho: f64,
    /// Qᵀ of all samples, (T−1)·nu × S·m column-major.
    qt: Vec<f64>,
    hessian: Mat<f64>,
    gradient: Vec<f64>,
    shift: Vec<f64>,
    factor: Mat<f64>,
    scratch: MemBuffer,
}

fn bounds_of(rp: &RobustProblem) -> Option<&ControlBounds> {
    rp.problem.control_bounds.as_ref()
}

impl<'a> CoupledState<'a> {
    /// Trajectories simulated open loop from the pinned start with controls `u`.
    pub fn new(rp: &'a RobustProblem, u: &[f64], rho: f64) -> Result<Self, EnsembleError> {
        let (q0, q1) = rp.start();
        let runs = simulate_batch(&rp.models, rp.open_loop(&q0, &q1, u));
        let mut qs = Vec::with_capacity(runs.len());
        for (sample, run) in runs.into_iter().enumerate() {
            qs.push(run.map_err(|e| EnsembleError::Sample {
                sample,
                message: format!("the initial controls: {e}"),
            })?);
        }
        Self::from_trajectories(rp, qs, u.to_vec(), rho)
    }

    /// A state at given trajectories ((T+1) × nq each; knots 0 and 1 are reset to the start)
    /// and controls, multipliers zero. Quaternions are taken as given (normalize them first).
    pub fn from_trajectories(
        rp: &'a RobustProblem,
        qs: Vec<Vec<f64>>,
        u: Vec<f64>,
        rho: f64,
    ) -> Result<Self, EnsembleError> {
        let shape = Shape::new(rp);
        let (nq, ndu) = (shape.nq, shape.ndu());
        if u.len() != ndu || qs.len() != rp.models.len() {
            return Err(EnsembleError::invalid(
                "initial controls",
                format!(
                    "need {} controls and {} trajectories, got {} and {}",
                    ndu,
                    rp.models.len(),
                    u.len(),
                    qs.len()
                ),
            ));
        }
        let (q0, q1) = rp.start();
        let mut samples = Vec::with_capacity(qs.len());
        for (s, mut q) in qs.into_iter().enumerate() {
            if q.len() != (shape.horizon() + 1) * nq {
                return Err(EnsembleError::Sample {
                    sample: s,
                    message: "trajectory length".into(),
                });
            }
            q[..nq].copy_from_slice(&q0);
            q[nq..2 * nq].copy_from_slice(&q1);
            samples.push(Sample::new(&shape, q));
        }
        let m = shape.m();
        Ok(CoupledState {
            rp,
            qt: vec![0.0; samples.len() * m * ndu],
            samples,
            trial_u: u.clone(),
            du: vec![0.0; ndu],
            bound_lambda: vec![0.0; 2 * ndu],
            u,
            rho,
            hessian: Mat::zeros(ndu, ndu),
            gradient: vec![0.0; ndu],
            shift: vec![0.0; ndu],
            factor: Mat::zeros(ndu, ndu),
            scratch: MemBuffer::new(cholesky_in_place_scratch::<f64>(
                ndu,
                Par::rayon(0),
                Default::default(),
            )),
            shape,
        })
    }

    /// The shared controls, (T−1) × nu.
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// The shared controls, to change (call [`CoupledState::linearize`] after).
    pub fn u_mut(&mut self) -> &mut [f64] {
        &mut self.u
    }

    /// Sample s's configurations, (T+1) × nq (knots 0 and 1 are pinned: leave them).
    pub fn q(&self, s: usize) -> &[f64] {
        &self.samples[s].q
    }

    /// Sample s's configurations, to change (knots 0 and 1 are pinned: leave them).
    pub fn q_mut(&mut self, s: usize) -> &mut [f64] {
        &mut self.samples[s].q
    }

    /// Sets the dynamics multipliers of sample s ((T−1) × nv) and of the bounds (2 per control:
    /// upper, lower).
    pub fn set_multipliers(&mut self, s: usize, lambda: &[f64]) {
        self.samples[s].lambda.copy_from_slice(lambda);
    }

    /// Sets the bound multipliers (2 per control: upper, lower).
    pub fn set_bound_multipliers(&mut self, lambda: &[f64]) {
        self.bound_lambda.copy_from_slice(lambda);
    }

    /// Free variables per sample, (T−1)·nv (tangent increments), and controls, (T−1)·nu.
    pub fn dims(&self) -> (usize, usize) {
        (self.shape.nx(), self.shape.ndu())
    }

    /// Merit and totals at the current point (`trial`: at the trial point); `linearize` also
    /// stores every sample's Jacobian blocks.
    pub fn evaluate(&mut self, trial: bool, linearize: bool) -> Totals {
        let (rp, shape, rho) = (self.rp, &self.shape, self.rho);
        let u = if trial { &self.trial_u } else { &self.u };
        let mut merits = vec![SampleMerit::default(); self.samples.len()];
        let out = std::sync::Mutex::new(&mut merits);
        for_each_sample(rp, shape, &mut self.samples, |i, sample, s| {
            let m = sample.evaluate(
                &rp.models[i],
                &rp.problem,
                shape,
                u,
                rho,
                trial,
                linearize,
                s,
            );
            out.lock().expect("no panics while holding the lock")[i] = m;
        });
        let mut t = Totals {
            finite: true,
            ..Default::default()
        };
        for m in &merits {
            t.merit += m.merit;
            t.cost += m.cost;
            t.task += m.task;
            t.violation = t
                .violation
                .max(if shape.hard() { m.violation } else { 0.0 });
            t.finite &= m.finite;
        }
        let c = control_terms(shape, bounds_of(rp), u, &self.bound_lambda, rho, None);
        t.merit += c.merit;
        t.cost += c.cost;
        t.effort = c.effort;
        t.violation = t.violation.max(c.violation);
        t.finite &= t.merit.is_finite();
        t
    }

    /// The effort and bound terms at the current controls: their Gauss-Newton diagonal
    /// (returned) and half-gradient (added to `half_gradient`).
    fn control_linearization(&self, half_gradient: &mut [f64]) -> Vec<f64> {
        let mut diag = vec![0.0; self.u.len()];
        let (bounds, lin) = (bounds_of(self.rp), Some((&mut diag[..], half_gradient)));
        control_terms(
            &self.shape,
            bounds,
            &self.u,
            &self.bound_lambda,
            self.rho,
            lin,
        );
        diag
    }

    /// Linearizes at the current point: every sample's Jacobian blocks and task rows.
    pub fn linearize(&mut self) -> Result<Totals, EnsembleError> {
        let totals = self.evaluate(false, true);
        if !totals.finite {
            return Err(EnsembleError::NonFinite(
                "the residuals or mass matrices".into(),
            ));
        }
        Ok(totals)
    }

    /// The Schur complement onto the controls for damping μ (and its right-hand side).
    fn form_schur(&mut self, mu: f64) -> Result<(), EnsembleError> {
        let (rp, shape, rho) = (self.rp, &self.shape, self.rho);
        let (m, ndu) = (shape.m(), shape.ndu());
        let failed = std::sync::atomic::AtomicBool::new(false);
        let chunk = (m * ndu).max(1);
        let mut blocks: Vec<&mut [f64]> = self.qt.chunks_mut(chunk).collect();
        self.samples
            .par_iter_mut()
            .zip(blocks.par_iter_mut())
            .for_each_init(
                || Scratch::new(rp, shape),
                |s, (sample, qt)| {
                    if sample.eliminate(shape, rho, mu, qt, s).is_err() {
                        failed.store(true, std::sync::atomic::Ordering::Relaxed);
                    }
                },
            );
        if failed.into_inner() {
            return Err(EnsembleError::NonFinite("the task sensitivities".into()));
        }
        let cols = self.samples.len() * m;
        let qt = MatRef::from_column_major_slice(&self.qt, ndu, cols);
        triangular::matmul(
            self.hessian.as_mut(),
            BlockStructure::TriangularLower,
            Accum::Replace,
            qt,
            BlockStructure::Rectangular,
            qt.transpose(),
            BlockStructure::Rectangular,
            1.0,
            Par::rayon(0),
        );
        let w: Vec<f64> = self
            .samples
            .iter()
            .flat_map(|s| s.w.iter().copied())
            .collect();
        let mut g = Mat::<f64>::zeros(ndu, 1);
        faer::linalg::matmul::matmul(
            g.as_mut(),
            Accum::Replace,
            qt,
            MatRef::from_column_major_slice(&w, cols, 1),
            1.0,
            Par::rayon(0),
        );
        let mut gradient = std::mem::take(&mut self.gradient);
        for (gi, gv) in gradient.iter_mut().zip(g.col(0).iter()) {
            *gi = *gv;
        }
        let diag = self.control_linearization(&mut gradient);
        self.gradient = gradient;
        for (i, d) in diag.iter().enumerate() {
            self.hessian[(i, i)] += d;
        }
        if self.gradient.iter().any(|g| !g.is_finite()) {
            return Err(EnsembleError::NonFinite("the gradient".into()));
        }
        Ok(())
    }

    /// The damped Gauss-Newton step at the last linearization (module doc of
    /// [`super::coupled`]): `μ σ² |A δx − B δu|²` on the dynamics residuals and Marquardt's
    /// `μ diag(S)` (with a floor) on the controls. Controls in `du`, configurations by
    /// back-substitution. Returns the predicted merit decrease of the undamped model, or `None`
    /// when the damped Schur complement cannot be factored.
    pub fn step(&mut self, mu: f64) -> Result<Option<f64>, EnsembleError> {
        self.form_schur(mu)?;
        let ndu = self.shape.ndu();
        let diag: Vec<f64> = (0..ndu).map(|i| self.hessian[(i, i)]).collect();
        let floor = diag.iter().fold(0.0f64, |a, &b| a.max(b)) * driver::RELATIVE_FLOOR;
        self.shift = diag
            .iter()
            .map(|&d| driver::marquardt_shift(mu, d, floor))
            .collect();
        self.factor.copy_from(&self.hessian);
        for (i, s) in self.shift.iter().enumerate() {
            self.factor[(i, i)] += s;
        }
        let stack = MemStack::new(&mut self.scratch);
        let params = Default::default();
        if cholesky_in_place(
            self.factor.as_mut(),
            Default::default(),
            Par::rayon(0),
            stack,
            params,
        )
        .is_err()
        {
            return Ok(None);
        }
        let mut rhs: Vec<f64> = self.gradient.iter().map(|g| -g).collect();
        {
            let mut r = MatMut::from_column_major_slice_mut(&mut rhs, ndu, 1);
            solve_lower_triangular_in_place(self.factor.as_ref(), r.as_mut(), Par::Seq);
            solve_upper_triangular_in_place(self.factor.as_ref().transpose(), r.as_mut(), Par::Seq);
        }
        if rhs.iter().any(|x| !x.is_finite()) {
            return Ok(None);
        }
        self.du.copy_from_slice(&rhs);
        let (rp, shape, rho) = (self.rp, &self.shape, self.rho);
        let m = shape.m();
        let (du, qt) = (&self.du, &self.qt);
        let change = std::sync::Mutex::new(0.0);
        for_each_sample(rp, shape, &mut self.samples, |i, sample, s| {
            let block = &qt[i * m * ndu..(i + 1) * m * ndu];
            let c = sample.back_substitute(shape, rho, mu, block, du, s);
            *change.lock().expect("no panics while holding the lock") += c;
        });
        let control = control_model(shape, bounds_of(rp), &self.u, &self.bound_lambda, rho, du);
        Ok(Some(
            -(change.into_inner().expect("not poisoned") + control),
        ))
    }

    /// The damping the last [`step`](Self::step) added to the Schur diagonal.
    pub fn last_shift(&self) -> &[f64] {
        &self.shift
    }

    /// Sets the trial point: the current point plus the last step (q ⊕ δ on the manifold).
    pub fn make_trial(&mut self) {
        let nq = self.shape.nq;
        for ((t, u), d) in self.trial_u.iter_mut().zip(&self.u).zip(&self.du) {
            *t = u + d;
        }
        if self.shape.feasible {
            let (q0, q1) = self.rp.start();
            let p = &self.rp.problem;
            let (rp, u) = (self.rp, &self.trial_u);
            self.samples.par_iter_mut().enumerate().for_each_init(
                || crate::dynamics::simulate::Simulator::new(&p.model),
                |sim, (i, s)| {
                    let model = &rp.models[i];
                    if sim
                        .run(model, rp.open_loop(&q0, &q1, u), &mut s.trial)
                        .is_err()
                    {
                        s.trial.fill(f64::NAN);
                    }
                },
            );
            return;
        }
        let model = &self.rp.problem.model;
        for s in &mut self.samples {
            s.trial[..2 * nq].copy_from_slice(&s.q[..2 * nq]);
            retract_trajectory(model, &s.q[2 * nq..], &s.dx, &mut s.trial[2 * nq..]);
        }
    }

    /// Moves to the trial point.
    pub fn accept_trial(&mut self) {
        for s in &mut self.samples {
            std::mem::swap(&mut s.q, &mut s.trial);
        }
        std::mem::swap(&mut self.u, &mut self.trial_u);
    }

    /// The merit gradient ∇Φ = 2 Jᵀr at the last linearization: per sample over knots 2..T, and
    /// over the controls; with its scale, the norm of the sum of the absolute values of the
    /// parts it adds up (dynamics, task, effort and bound rows), for a relative measure of
    /// stationarity: at a constrained optimum the task and constraint parts cancel.
    pub fn gradient(&mut self) -> MeritGradient {
        let (shape, rho) = (&self.shape, self.rho);
        let mut scratch = Scratch::new(self.rp, shape);
        let (n, nu, nx, ndu) = (shape.n(), shape.nu(), shape.nx(), shape.ndu());
        let sigma2 = if shape.hard() { rho } else { shape.soft_weight };
        let (mut x, mut scale2) = (Vec::new(), 0.0);
        let mut gu = vec![0.0; ndu];
        let mut u_abs = vec![0.0; ndu];
        let (mut dynamics, mut task) = (vec![0.0; nx], vec![0.0; nx]);
        for s in &self.samples {
            s.gradient(shape, rho, &mut dynamics, &mut task, &mut scratch);
            x.push(
                dynamics
                    .iter()
                    .zip(&task)
                    .map(|(a, b)| 2.0 * (a + b))
                    .collect(),
            );
            scale2 += dynamics
                .iter()
                .zip(&task)
                .map(|(a, b)| (2.0 * (a.abs() + b.abs())).powi(2))
                .sum::<f64>();
            for t in 0..shape.horizon() - 1 {
                for (a, &j) in shape.layout.actuated_joint.iter().enumerate() {
                    let g = -2.0 * sigma2 * shape.layout.gear[a] * s.shifted(shape, rho, t * n + j);
                    gu[t * nu + a] += g;
                    u_abs[t * nu + a] += g.abs();
                }
            }
        }
        let mut half = vec![0.0; ndu];
        self.control_linearization(&mut half);
        for ((g, h), a) in gu.iter_mut().zip(&half).zip(&u_abs) {
            *g += 2.0 * h;
            scale2 += (a + 2.0 * h.abs()).powi(2);
        }
        MeritGradient {
            x,
            u: gu,
            scale: scale2.sqrt(),
        }
    }

    /// The reduced half-gradient Σ_s Q^sᵀ w^s + (effort, bounds) at the last linearization:
    /// what the control step drives to zero.
    pub fn reduced_gradient(&self) -> &[f64] {
        &self.gradient
    }

    /// The full coupled Jacobian J and residual r at the last linearization, dense (for tests
    /// on tiny problems): columns x^1..x^S then u; rows per sample (dynamics, task), then the
    /// effort rows. Bound rows are not included.
    pub fn dense_system(&self) -> (Mat<f64>, Vec<f64>) {
        let shape = &self.shape;
        let (nx, ndu, m, n, nu) = (shape.nx(), shape.ndu(), shape.m(), shape.n(), shape.nu());
        let ns = self.samples.len();
        let rows = ns * (nx + m) + ndu;
        let cols = ns * nx + ndu;
        let mut j = Mat::zeros(rows, cols);
        let mut r = vec![0.0; rows];
        let sigma = if shape.hard() {
            self.rho
        } else {
            shape.soft_weight
        }
        .sqrt();
        for (s, sample) in self.samples.iter().enumerate() {
            let (a, t) = super::elimination::dense_blocks(shape, sample);
            let (r0, c0) = (s * (nx + m), s * nx);
            for i in 0..nx {
                r[r0 + i] = sigma * sample.shifted(shape, self.rho, i);
                for k in 0..nx {
                    j[(r0 + i, c0 + k)] = sigma * a[(i, k)];
                }
            }
            for tt in 0..shape.horizon() - 1 {
                for (act, &jt) in shape.layout.actuated_joint.iter().enumerate() {
                    j[(r0 + tt * n + jt, ns * nx + tt * nu + act)] =
                        -sigma * shape.layout.gear[act];
                }
            }
            for i in 0..m {
                r[r0 + nx + i] = sample.task_r[i];
                for k in 0..nx {
                    j[(r0 + nx + i, c0 + k)] = t[(i, k)];
                }
            }
        }
        let r0 = ns * (nx + m);
        for i in 0..ndu {
            let e = (shape.h * shape.effort[i % nu]).sqrt();
            r[r0 + i] = e * self.u[i];
            j[(r0 + i, ns * nx + i)] = e;
        }
        (j, r)
    }

    /// The configuration step of sample s and the control step from the last [`step`](Self::step).
    pub fn last_step(&self, s: usize) -> (&[f64], &[f64]) {
        (&self.samples[s].dx, &self.du)
    }

    /// λ ← λ + ρ c (dynamics), λ ← max(0, λ + ρ g) (bounds), at the last linearization.
    pub(crate) fn update_multipliers(&mut self) {
        let rho = self.rho;
        if self.shape.hard() {
            for s in &mut self.samples {
                for (l, c) in s.lambda.iter_mut().zip(&s.c) {
                    *l += rho * c;
                }
            }
        }
        if let Some(b) = bounds_of(self.rp).filter(|b| b.enforcement == Enforcement::Hard) {
            for_each_bound(&self.shape, b, &self.u, |i, g, _| {
                self.bound_lambda[i] = (self.bound_lambda[i] + rho * g).max(0.0);
            });
        }
    }

    /// Whether any hard constraint rows are left to the augmented Lagrangian.
    pub(crate) fn has_constraints(&self) -> bool {
        self.shape.hard() && !self.shape.feasible
            || bounds_of(self.rp).is_some_and(|b| b.enforcement == Enforcement::Hard)
    }

    /// Meets hard dynamics by re-simulating every trial point (σ = ∞) instead of by the
    /// augmented Lagrangian; see [`super::solve::Method`].
    pub fn set_feasible_path(&mut self, feasible: bool) {
        self.shape.feasible = feasible && self.shape.hard();
    }

    pub(crate) fn into_solution(
        self,
        totals: Totals,
        iterations: usize,
        outer: usize,
        status: Status,
    ) -> RobustSolution {
        RobustSolution {
            u: self.u,
            penalty: self.rho,
            multipliers: self.samples.iter().map(|s| s.lambda.clone()).collect(),
            bound_multipliers: self.bound_lambda,
            q: self.samples.into_iter().map(|s| s.q).collect(),
            cost: totals.cost,
            task_cost: totals.task,
            effort_cost: totals.effort,
            constraint_violation: totals.violation,
            iterations,
            outer_iterations: outer,
            status,
        }
    }
}
