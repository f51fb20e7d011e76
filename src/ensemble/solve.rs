//! Levenberg-Marquardt with an augmented Lagrangian on the coupled robust problem, the same
//! algorithm as [`crate::solver`] (gain ratio, Nielsen's damping update, PHR multipliers) on one
//! coupled instance whose step comes from the Schur complement of [`super::coupled`].
//!
//! The start is dynamically feasible: every sample's trajectory is the open-loop simulation of
//! the initial controls (usually the nominal plan's).

use super::coupled::{for_each_sample, Sample, SampleMerit, Scratch, Shape};
use super::{EnsembleError, RobustProblem};
use crate::dynamics::simulate::simulate_batch;
use crate::problem::{ControlBounds, Enforcement};
use crate::solver::{Settings, Status};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// What the robust solve returns.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustSolution {
    /// Shared controls at knots 1..T−1, (T−1) × nu row-major.
    pub u: Vec<f64>,
    /// Each sample's configurations, (T+1) × nq row-major.
    pub q: Vec<Vec<f64>>,
    /// Σ of the soft terms: averaged task terms, effort, soft dynamics and soft bounds.
    pub cost: f64,
    /// The averaged task terms alone, and the effort alone.
    pub task_cost: f64,
    pub effort_cost: f64,
    /// Largest |c| (dynamics rows) or bound excess over all samples.
    pub constraint_violation: f64,
    pub iterations: usize,
    pub outer_iterations: usize,
    pub converged: bool,
    pub status: Status,
}

/// Totals over all rows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Totals {
    pub merit: f64,
    pub cost: f64,
    pub task: f64,
    pub effort: f64,
    pub violation: f64,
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
        let p = &rp.problem;
        let runs = simulate_batch(&rp.models, &q0, &q1, u, p.timestep, p.horizon);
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
    /// and controls, multipliers zero.
    pub fn from_trajectories(
        rp: &'a RobustProblem,
        qs: Vec<Vec<f64>>,
        u: Vec<f64>,
        rho: f64,
    ) -> Result<Self, EnsembleError> {
        let shape = Shape::new(rp);
        let (n, ndu) = (shape.n, shape.ndu());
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
            if q.len() != (shape.horizon + 1) * n {
                return Err(EnsembleError::Sample {
                    sample: s,
                    message: "trajectory length".into(),
                });
            }
            q[..n].copy_from_slice(&q0);
            q[n..2 * n].copy_from_slice(&q1);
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
            factor: Mat::zeros(ndu, ndu),
            scratch: MemBuffer::new(cholesky_in_place_scratch::<f64>(
                ndu,
                Par::rayon(0),
                Default::default(),
            )),
            shape,
        })
    }

    pub fn u(&self) -> &[f64] {
        &self.u
    }

    pub fn u_mut(&mut self) -> &mut [f64] {
        &mut self.u
    }

    /// Sample s's configurations, (T+1) × nq (knots 0 and 1 are pinned: leave them).
    pub fn q(&self, s: usize) -> &[f64] {
        &self.samples[s].q
    }

    pub fn q_mut(&mut self, s: usize) -> &mut [f64] {
        &mut self.samples[s].q
    }

    /// Sets the dynamics multipliers of sample s ((T−1) × nv) and of the bounds (2 per control:
    /// upper, lower).
    pub fn set_multipliers(&mut self, s: usize, lambda: &[f64]) {
        self.samples[s].lambda.copy_from_slice(lambda);
    }

    pub fn set_bound_multipliers(&mut self, lambda: &[f64]) {
        self.bound_lambda.copy_from_slice(lambda);
    }

    /// Free variables per sample, (T−1)·nq, and controls, (T−1)·nu.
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
            let m = sample.evaluate(&rp.models[i], shape, u, rho, trial, linearize, s);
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
            t.violation = t.violation.max(if shape.hard { m.violation } else { 0.0 });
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

    /// Linearizes at the current point and forms the Schur complement onto the controls.
    pub fn linearize(&mut self) -> Result<Totals, EnsembleError> {
        let totals = self.evaluate(false, true);
        if !totals.finite {
            return Err(EnsembleError::NonFinite(
                "the residuals or mass matrices".into(),
            ));
        }
        let (rp, shape, rho) = (self.rp, &self.shape, self.rho);
        let (m, ndu) = (shape.m(), shape.ndu());
        let failed = std::sync::atomic::AtomicBool::new(false);
        let chunk = (m * ndu).max(1);
        let mut blocks: Vec<&mut [f64]> = self.qt.chunks_mut(chunk).collect();
        use rayon::prelude::*;
        self.samples
            .par_iter_mut()
            .zip(blocks.par_iter_mut())
            .for_each_init(
                || Scratch::new(rp, shape),
                |s, (sample, qt)| {
                    if sample.eliminate(shape, rho, qt, s).is_err() {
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
        let mut diag = vec![0.0; ndu];
        for (gi, gv) in self.gradient.iter_mut().zip(g.col(0).iter()) {
            *gi = *gv;
        }
        control_terms(
            shape,
            bounds_of(rp),
            &self.u,
            &self.bound_lambda,
            rho,
            Some((&mut diag, &mut self.gradient)),
        );
        for (i, d) in diag.iter().enumerate() {
            self.hessian[(i, i)] += d;
        }
        if self.gradient.iter().any(|g| !g.is_finite()) {
            return Err(EnsembleError::NonFinite("the gradient".into()));
        }
        Ok(totals)
    }

    /// Diagonal of the Schur complement (for Marquardt scaling).
    pub fn schur_diagonal(&self) -> Vec<f64> {
        (0..self.shape.ndu())
            .map(|i| self.hessian[(i, i)])
            .collect()
    }

    /// The Gauss-Newton step for damping `shift` (added to the Schur diagonal): controls in
    /// `du`, configurations by back-substitution. Returns the predicted merit decrease, or
    /// `None` when the damped Schur complement is not positive definite.
    pub fn step(&mut self, shift: &[f64]) -> Option<f64> {
        let ndu = self.shape.ndu();
        self.factor.copy_from(&self.hessian);
        for (i, s) in shift.iter().enumerate() {
            self.factor[(i, i)] += s;
        }
        let stack = MemStack::new(&mut self.scratch);
        cholesky_in_place(
            self.factor.as_mut(),
            Default::default(),
            Par::rayon(0),
            stack,
            Default::default(),
        )
        .ok()?;
        let mut rhs: Vec<f64> = self.gradient.iter().map(|g| -g).collect();
        {
            let mut r = MatMut::from_column_major_slice_mut(&mut rhs, ndu, 1);
            solve_lower_triangular_in_place(self.factor.as_ref(), r.as_mut(), Par::Seq);
            solve_upper_triangular_in_place(self.factor.as_ref().transpose(), r.as_mut(), Par::Seq);
        }
        if rhs.iter().any(|x| !x.is_finite()) {
            return None;
        }
        self.du.copy_from_slice(&rhs);
        let (rp, shape, rho) = (self.rp, &self.shape, self.rho);
        let m = shape.m();
        let du = &self.du;
        let qt = &self.qt;
        for_each_sample(rp, shape, &mut self.samples, |i, sample, s| {
            let block = &qt[i * m * ndu..(i + 1) * m * ndu];
            sample.back_substitute(shape, rho, block, du, s);
        });
        // −2 gᵀδu − δuᵀ S δu with S stored as its lower triangle.
        let mut quadratic = 0.0;
        for j in 0..ndu {
            let col = self.hessian.col(j);
            let mut acc = 0.5 * col[j] * du[j];
            for i in j + 1..ndu {
                acc += col[i] * du[i];
            }
            quadratic += 2.0 * acc * du[j];
        }
        let linear: f64 = self.gradient.iter().zip(du).map(|(g, d)| g * d).sum();
        let x_only: f64 = self.samples.iter().map(|s| s.x_only).sum();
        Some(x_only - 2.0 * linear - quadratic)
    }

    /// Sets the trial point: the current point plus the last step.
    pub fn make_trial(&mut self) {
        let n = self.shape.n;
        for s in &mut self.samples {
            s.trial[..2 * n].copy_from_slice(&s.q[..2 * n]);
            for ((t, q), d) in s.trial[2 * n..].iter_mut().zip(&s.q[2 * n..]).zip(&s.dx) {
                *t = q + d;
            }
        }
        for ((t, u), d) in self.trial_u.iter_mut().zip(&self.u).zip(&self.du) {
            *t = u + d;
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
    /// over the controls.
    pub fn gradient(&mut self) -> (Vec<Vec<f64>>, Vec<f64>) {
        let (shape, rho) = (&self.shape, self.rho);
        let mut scratch = Scratch::new(self.rp, shape);
        let mut gx = Vec::new();
        let (n, nu) = (shape.n, shape.nu);
        let sigma2 = if shape.hard { rho } else { shape.soft_weight };
        let mut gu = vec![0.0; shape.ndu()];
        for s in &self.samples {
            let mut g = vec![0.0; shape.nx()];
            s.gradient(shape, rho, &mut g, &mut scratch);
            gx.push(g.iter().map(|x| 2.0 * x).collect());
            for t in 0..shape.horizon - 1 {
                for (a, &j) in shape.act_joint.iter().enumerate() {
                    gu[t * nu + a] -=
                        2.0 * sigma2 * shape.gear[a] * s.shifted(shape, rho, t * n + j);
                }
            }
        }
        let mut diag = vec![0.0; shape.ndu()];
        let mut half = vec![0.0; shape.ndu()];
        control_terms(
            shape,
            bounds_of(self.rp),
            &self.u,
            &self.bound_lambda,
            rho,
            Some((&mut diag, &mut half)),
        );
        for (g, h) in gu.iter_mut().zip(&half) {
            *g += 2.0 * h;
        }
        (gx, gu)
    }

    /// The full coupled Jacobian J and residual r at the last linearization, dense (for tests
    /// on tiny problems): columns x^1..x^S then u; rows per sample (dynamics, task), then the
    /// effort rows. Bound rows are not included.
    pub fn dense_system(&self) -> (Mat<f64>, Vec<f64>) {
        let shape = &self.shape;
        let (nx, ndu, m, n, nu) = (shape.nx(), shape.ndu(), shape.m(), shape.n, shape.nu);
        let ns = self.samples.len();
        let rows = ns * (nx + m) + ndu;
        let cols = ns * nx + ndu;
        let mut j = Mat::zeros(rows, cols);
        let mut r = vec![0.0; rows];
        let sigma = if shape.hard {
            self.rho
        } else {
            shape.soft_weight
        }
        .sqrt();
        for (s, sample) in self.samples.iter().enumerate() {
            let (a, t) = super::coupled::dense_blocks(shape, sample);
            let (r0, c0) = (s * (nx + m), s * nx);
            for i in 0..nx {
                r[r0 + i] = sigma * sample.shifted(shape, self.rho, i);
                for k in 0..nx {
                    j[(r0 + i, c0 + k)] = sigma * a[(i, k)];
                }
            }
            for tt in 0..shape.horizon - 1 {
                for (act, &jt) in shape.act_joint.iter().enumerate() {
                    j[(r0 + tt * n + jt, ns * nx + tt * nu + act)] = -sigma * shape.gear[act];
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
    fn update_multipliers(&mut self) {
        let rho = self.rho;
        if self.shape.hard {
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

    /// Whether any hard constraint rows exist.
    fn has_constraints(&self) -> bool {
        self.shape.hard || bounds_of(self.rp).is_some_and(|b| b.enforcement == Enforcement::Hard)
    }

    fn into_solution(
        self,
        totals: Totals,
        iterations: usize,
        outer: usize,
        status: Status,
    ) -> RobustSolution {
        RobustSolution {
            u: self.u,
            q: self.samples.into_iter().map(|s| s.q).collect(),
            cost: totals.cost,
            task_cost: totals.task,
            effort_cost: totals.effort,
            constraint_violation: totals.violation,
            iterations,
            outer_iterations: outer,
            converged: status == Status::Converged,
            status,
        }
    }
}

/// Calls `f(index, g, coef)` for every finite bound row: index 2·i (upper) or 2·i + 1 (lower)
/// of control i, `g = u − hi` or `lo − u` (≤ 0 when met), coef = ∂g/∂u.
fn for_each_bound(shape: &Shape, b: &ControlBounds, u: &[f64], mut f: impl FnMut(usize, f64, f64)) {
    for (i, &ui) in u.iter().enumerate() {
        let k = i % shape.nu;
        if b.upper[k].is_finite() {
            f(2 * i, ui - b.upper[k], 1.0);
        }
        if b.lower[k].is_finite() {
            f(2 * i + 1, b.lower[k] - ui, -1.0);
        }
    }
}

/// Effort and bound terms (they depend on u only). With `lin`, adds their Gauss-Newton diagonal
/// and half-gradient Jᵀr.
fn control_terms(
    shape: &Shape,
    bounds: Option<&ControlBounds>,
    u: &[f64],
    bound_lambda: &[f64],
    rho: f64,
    mut lin: Option<(&mut [f64], &mut [f64])>,
) -> Totals {
    let mut t = Totals {
        finite: true,
        ..Default::default()
    };
    for (i, &ui) in u.iter().enumerate() {
        let w = shape.h * shape.effort[i % shape.nu];
        t.effort += w * ui * ui;
        if let Some((d, g)) = lin.as_mut() {
            d[i] += w;
            g[i] += w * ui;
        }
    }
    t.merit = t.effort;
    t.cost = t.effort;
    if let Some(b) = bounds {
        for_each_bound(shape, b, u, |idx, g, coef| {
            let i = idx / 2;
            match b.enforcement {
                Enforcement::Hard => {
                    let lambda = bound_lambda[idx];
                    let shifted = (g + lambda / rho).max(0.0);
                    t.merit += rho * shifted * shifted - lambda * lambda / rho;
                    t.violation = t.violation.max(g);
                    if let (Some((d, gr)), true) = (lin.as_mut(), shifted > 0.0) {
                        d[i] += rho;
                        gr[i] += rho * shifted * coef;
                    }
                }
                Enforcement::Soft(w) => {
                    if g > 0.0 {
                        t.merit += w * g * g;
                        t.cost += w * g * g;
                        if let Some((d, gr)) = lin.as_mut() {
                            d[i] += w;
                            gr[i] += w * g * coef;
                        }
                    }
                }
            }
        });
    }
    t
}

/// Controls that hold the start: at every knot, the actuated forces of the inverse dynamics at
/// (q_1, v_1, a = 0), v_1 = (q_1 − q_0)/h. From rest at an equilibrium the simulation stays
/// put; it is a benign initial guess when no plan is known, (T−1) × nu.
pub fn hold_controls(rp: &RobustProblem) -> Vec<f64> {
    let p = &rp.problem;
    let model = &p.model;
    let (q0, q1) = rp.start();
    let v: Vec<f64> = q0
        .iter()
        .zip(&q1)
        .map(|(a, b)| (b - a) / p.timestep)
        .collect();
    let mut tau = vec![0.0; model.nv()];
    let mut ws = crate::dynamics::Workspace::new(model);
    crate::dynamics::inverse_dynamics(model, &mut ws, &q1, &v, &vec![0.0; model.nv()], &mut tau);
    let u: Vec<f64> = model
        .actuators
        .iter()
        .map(|a| tau[a.joint] / a.gear)
        .collect();
    u.iter()
        .copied()
        .cycle()
        .take(u.len() * (p.horizon - 1))
        .collect()
}

/// Solves the robust problem from the controls `u0` (e.g. the nominal plan's), with the
/// solver's settings (`second_order` is ignored: the steps are Gauss-Newton).
pub fn solve_robust(
    rp: &RobustProblem,
    u0: &[f64],
    settings: &Settings,
) -> Result<RobustSolution, EnsembleError> {
    settings
        .validate()
        .map_err(|e| EnsembleError::invalid("solver", e))?;
    let mut st = CoupledState::new(rp, u0, settings.initial_penalty)?;
    let hard = st.has_constraints();
    let trace = std::env::var_os("DIRCOL_TRACE").is_some();
    let (mut mu, mut nu) = (settings.initial_damping, 2.0);
    let mut inner_tolerance = settings.inner_tolerance;
    let mut last_violation = f64::INFINITY;
    let (mut iterations, mut outer) = (0, 0);
    let finish = |st: CoupledState<'_>, totals, it, outer, status| {
        Ok(st.into_solution(totals, it, outer, status))
    };
    'linearize: loop {
        let totals = match st.linearize() {
            Ok(t) => t,
            Err(_) => {
                let t = st.evaluate(false, false);
                return finish(st, t, iterations, outer, Status::NonFinite);
            }
        };
        loop {
            if iterations >= settings.max_iterations {
                return finish(st, totals, iterations, outer, Status::MaxIterations);
            }
            iterations += 1;
            let diag = st.schur_diagonal();
            let floor = diag.iter().fold(0.0f64, |a, &b| a.max(b)) * 1e-10;
            let shift: Vec<f64> = diag.iter().map(|d| mu * d.max(floor).max(1e-300)).collect();
            let Some(predicted) = st.step(&shift) else {
                mu *= 10.0;
                if mu > 1e20 {
                    return finish(st, totals, iterations, outer, Status::Stalled);
                }
                continue;
            };
            let relative = predicted / (1.0 + totals.merit.abs());
            if !(relative >= -settings.optimality_tolerance) {
                // A model that predicts an increase: rounding in an ill-conditioned linearization.
                mu *= 10.0;
                if mu > 1e16 {
                    return finish(st, totals, iterations, outer, Status::Stalled);
                }
                continue;
            }
            let (predicted, relative) = (predicted.max(0.0), relative.max(0.0));
            if trace {
                eprintln!("robust it {iterations:3} merit {:.10e} task {:.6e} viol {:.2e} pred {relative:.2e} mu {mu:.1e} rho {:.1e}", totals.merit, totals.task, totals.violation, st.rho);
            }
            let feasible = !hard || totals.violation <= settings.constraint_tolerance;
            let inner_done = relative <= settings.optimality_tolerance && mu <= 1.0
                || hard && relative <= inner_tolerance && mu <= 1e-2;
            if inner_done {
                if feasible && relative <= settings.optimality_tolerance {
                    return finish(st, totals, iterations, outer, Status::Converged);
                }
                if !hard || st.rho >= settings.max_penalty && !feasible {
                    let status = if feasible {
                        Status::Converged
                    } else {
                        Status::Stalled
                    };
                    return finish(st, totals, iterations, outer, status);
                }
                st.update_multipliers();
                if totals.violation > 0.25 * last_violation {
                    st.rho = (st.rho * settings.penalty_growth).min(settings.max_penalty);
                }
                last_violation = totals.violation;
                inner_tolerance = (inner_tolerance * 0.1).max(settings.optimality_tolerance);
                outer += 1;
                continue 'linearize;
            }
            st.make_trial();
            let trial = st.evaluate(true, false);
            let gain = (totals.merit - trial.merit) / predicted;
            if trial.finite && predicted > 0.0 && gain > 1e-4 {
                st.accept_trial();
                let factor = 1.0 - (2.0 * gain - 1.0).powi(3);
                mu = (mu * factor.max(1.0 / 3.0)).max(settings.initial_damping * 1e-6);
                nu = 2.0;
                continue 'linearize;
            }
            mu *= nu;
            nu *= 2.0;
            if mu > 1e16 {
                let status = if feasible {
                    Status::Converged
                } else {
                    Status::Stalled
                };
                return finish(st, totals, iterations, outer, status);
            }
        }
    }
}
