//! The coupled robust least-squares problem: residuals, Jacobian blocks and the exact
//! Gauss-Newton step by elimination onto the shared controls.
//!
//! # Residuals
//!
//! Variables: per sample s the free knots x^s = (q^s_2, …, q^s_T) (knots 0 and 1 are the pinned
//! start), and the shared controls u = (u_1, …, u_{T−1}). Rows, with σ² = ρ (hard, augmented
//! Lagrangian with multipliers λ) or σ² = w (soft):
//!
//! ```text
//!     dynamics  σ d^s_t,   d^s_t = c^s_t + λ^s_t/ρ (hard) or c^s_t (soft),
//!               c^s_t = tau^s(q_t, v_t, a_t) − B u_t              (all nv rows, t = 1..T−1)
//!     task      sqrt(w/S) (…)  configuration, velocity and site targets of every sample
//!     effort    sqrt(h R_k) u_{t,k};   bounds on u (soft, or hard by the augmented Lagrangian)
//! ```
//!
//! and the merit `Φ = Σ r² − Σ λ²/ρ`, as in [`crate::eval`].
//!
//! # Structure
//!
//! With only the start pinned, each sample's dynamics Jacobian `A^s = ∂c^s/∂x^s` is square and
//! block lower-triangular in knots: constraint t touches q_{t−1}, q_t and q_{t+1}, and its block on
//! q_{t+1} is M(q_t)/h² (positive definite). So `A x = b` is a forward sweep (the linearized
//! simulation) and `Aᵀ y = g` a backward (adjoint) sweep, each one n × n Cholesky solve per knot.
//! The per-sample Gauss-Newton problem in x for a fixed control step δu,
//!
//! ```text
//!     min_x  σ² |d + A x − B δu|² + |r_T + T x|²        (T: task Jacobian, m rows)
//! ```
//!
//! has, with `G = T A⁻¹` (m adjoint sweeps), `r̃ = r_T − G d` and `P = G B`, the minimum
//!
//! ```text
//!     (r̃ + P δu)ᵀ K (r̃ + P δu),     K = (I + G Gᵀ/σ²)⁻¹ = C⁻ᵀ C⁻¹
//! ```
//!
//! where C comes from the QR factorization of `[Gᵀ/σ; I]` (not the Cholesky factor of the
//! formed matrix, whose condition number squares that of the sensitivities).
//!
//! (substitute z = d + A x − B δu, minimize over z, push-through identity). This is exactly the
//! Schur complement of the coupled normal matrix onto u, in factored form: summed over samples,
//!
//! ```text
//!     (Σ_s Q^sᵀ Q^s + E + shift) δu = −(Σ_s Q^sᵀ w^s + e),    Q^s = C⁻¹ P,  w^s = C⁻¹ r̃
//! ```
//!
//! with E, e the effort and bound terms. It is dense ((T−1)·nu square: the controls at every knot
//! move every later state) but its per-sample part has rank m, so forming it costs
//! S·m·((T−1)·nu)² flops, one faer matrix product. Back-substitution per sample:
//! `x = A⁻¹(z − d + B δu)`, `z = Gᵀα = A⁻ᵀ Tᵀ α`, `α = −K (r̃ + P δu)/σ²`.
//!
//! Levenberg-Marquardt damping is applied to u only (x is always determined, since A is
//! invertible). The Gauss-Newton model of the merit after the step is
//! `Σ_s |w^s + Q^s δu|² + |r_u + J_u δu|²`, so the predicted decrease is
//! `Σ_s (Σ r_s² − |w^s|²) − 2 gᵀδu − δuᵀ S δu` (S, g the Schur complement and reduced
//! half-gradient), without the cancellation of summing `(Jδ)(2r + Jδ)` over the rows.

use super::{EnsembleError, RobustProblem};
use crate::dynamics::simulate::{cholesky_in_place, cholesky_solve};
use crate::dynamics::{
    forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives, site_jacobian,
    site_position, Derivatives, Workspace,
};
use crate::eval::cpu::knot_state;
use crate::problem::Enforcement;
use faer::Mat;
use rayon::prelude::*;

/// One task row (the same for every sample): the knot it reads and what it measures.
#[derive(Clone, Debug)]
pub(crate) struct TaskRow {
    pub knot: usize,
    pub kind: TaskKind,
    /// sqrt(weight / S).
    pub scale: f64,
}

#[derive(Clone, Debug)]
pub(crate) enum TaskKind {
    Configuration {
        joint: usize,
        target: f64,
    },
    /// (q_t − q_{t−1})/h − target: also reads knot t − 1.
    Velocity {
        joint: usize,
        target: f64,
    },
    Site {
        site: usize,
        axis: usize,
        target: f64,
    },
}

/// Sizes and shared data of a robust problem.
#[derive(Clone, Debug)]
pub(crate) struct Shape {
    pub n: usize,
    pub nu: usize,
    pub horizon: usize,
    pub h: f64,
    pub act_joint: Vec<usize>,
    pub gear: Vec<f64>,
    pub rows: Vec<TaskRow>,
    pub hard: bool,
    /// σ² for soft dynamics.
    pub soft_weight: f64,
    pub effort: Vec<f64>,
}

impl Shape {
    pub fn new(rp: &RobustProblem) -> Self {
        let p = &rp.problem;
        let model = &p.model;
        let s = rp.models.len().max(1) as f64;
        let mut rows = Vec::new();
        for target in &p.configuration_targets {
            for (joint, (&w, &goal)) in target.weights.iter().zip(&target.target).enumerate() {
                if w > 0.0 {
                    let kind = TaskKind::Configuration {
                        joint,
                        target: goal,
                    };
                    rows.push(TaskRow {
                        knot: target.knot,
                        kind,
                        scale: (w / s).sqrt(),
                    });
                }
            }
        }
        for target in &p.velocity_targets {
            for (joint, (&w, &goal)) in target.weights.iter().zip(&target.target).enumerate() {
                if w > 0.0 {
                    let kind = TaskKind::Velocity {
                        joint,
                        target: goal,
                    };
                    rows.push(TaskRow {
                        knot: target.knot,
                        kind,
                        scale: (w / s).sqrt(),
                    });
                }
            }
        }
        for target in &p.site_targets {
            if target.weight > 0.0 {
                for axis in 0..3 {
                    let kind = TaskKind::Site {
                        site: target.site,
                        axis,
                        target: target.pos[axis],
                    };
                    let scale = (target.weight / s).sqrt();
                    rows.push(TaskRow {
                        knot: target.knot,
                        kind,
                        scale,
                    });
                }
            }
        }
        let (hard, soft_weight) = match p.dynamics {
            Enforcement::Hard => (true, 0.0),
            Enforcement::Soft(w) => (false, w),
        };
        Shape {
            n: model.nv(),
            nu: model.nu(),
            horizon: p.horizon,
            h: p.timestep,
            act_joint: model.actuators.iter().map(|a| a.joint).collect(),
            gear: model.actuators.iter().map(|a| a.gear).collect(),
            rows,
            hard,
            soft_weight,
            effort: p.effort.clone(),
        }
    }

    /// Free configuration variables per sample, (T−1)·n (knots 2..T), = constraint rows.
    pub fn nx(&self) -> usize {
        (self.horizon - 1) * self.n
    }

    /// Shared control variables, (T−1)·nu.
    pub fn ndu(&self) -> usize {
        (self.horizon - 1) * self.nu
    }

    pub fn m(&self) -> usize {
        self.rows.len()
    }
}

/// One sample's trajectory, multipliers and (after [`Sample::evaluate`] with linearization) its
/// Jacobian blocks and Schur pieces.
#[derive(Clone, Debug)]
pub(crate) struct Sample {
    pub q: Vec<f64>,
    pub trial: Vec<f64>,
    /// λ^s, laid out like c: (T−1) × n.
    pub lambda: Vec<f64>,
    /// c^s at q.
    pub c: Vec<f64>,
    /// Per knot t = 1..T−1: the Cholesky factor of M(q_t) and ∂c_t/∂q_t, ∂c_t/∂q_{t−1}
    /// (n × n row-major each).
    pub chol_m: Vec<f64>,
    pub a_mid: Vec<f64>,
    pub a_prev: Vec<f64>,
    /// Task residuals and their Jacobian rows: ∂/∂q_k then ∂/∂q_{k−1} (2n per row).
    pub task_r: Vec<f64>,
    pub task_jac: Vec<f64>,
    /// C (m × m lower, row-major) with C Cᵀ = I + G Gᵀ/σ², and w = C⁻¹ r̃.
    pub chol_k: Vec<f64>,
    pub w: Vec<f64>,
    /// Σ r² over this sample's rows minus |w|²: the decrease the configuration step alone
    /// predicts at δu = 0 (zero when the sample is dynamically consistent for its multipliers).
    pub x_only: f64,
    /// The configuration step on knots 2..T.
    pub dx: Vec<f64>,
}

/// Merit pieces of one sample.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SampleMerit {
    pub merit: f64,
    /// Σ of the soft terms (task, averaged; soft dynamics).
    pub cost: f64,
    pub task: f64,
    pub violation: f64,
    pub finite: bool,
}

/// Per-thread scratch.
pub(crate) struct Scratch {
    ws: Workspace,
    d: Derivatives,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
    site_jac: Vec<f64>,
    /// Adjoint vectors y_i = A⁻ᵀ Tᵀ e_i, one per task row, nx each.
    y: Vec<f64>,
    /// [Y/σ; I] for its QR factorization, (nx + m) × m column-major.
    w: Vec<f64>,
    g: Vec<f64>,
    b: Vec<f64>,
    tmp: Vec<f64>,
    row: Vec<f64>,
}

impl Scratch {
    pub fn new(rp: &RobustProblem, shape: &Shape) -> Self {
        let (n, nx, m) = (shape.n, shape.nx(), shape.m());
        Scratch {
            ws: Workspace::new(&rp.problem.model),
            d: Derivatives::new(n),
            v: vec![0.0; n],
            a: vec![0.0; n],
            tau: vec![0.0; n],
            site_jac: vec![0.0; 3 * n],
            y: vec![0.0; nx * m],
            w: vec![0.0; (nx + m) * m],
            g: vec![0.0; nx],
            b: vec![0.0; nx],
            tmp: vec![0.0; n.max(m)],
            row: vec![0.0; m],
        }
    }
}

impl Sample {
    pub fn new(shape: &Shape, q: Vec<f64>) -> Self {
        let (n, nx, m) = (shape.n, shape.nx(), shape.m());
        Sample {
            trial: q.clone(),
            q,
            lambda: vec![0.0; nx],
            c: vec![0.0; nx],
            chol_m: vec![0.0; nx * n],
            a_mid: vec![0.0; nx * n],
            a_prev: vec![0.0; nx * n],
            task_r: vec![0.0; m],
            task_jac: vec![0.0; m * 2 * n],
            chol_k: vec![0.0; m * m],
            w: vec![0.0; m],
            x_only: 0.0,
            dx: vec![0.0; nx],
        }
    }

    /// d = c + λ/ρ (hard) or c (soft), entry i.
    #[inline]
    pub fn shifted(&self, shape: &Shape, rho: f64, i: usize) -> f64 {
        if shape.hard {
            self.c[i] + self.lambda[i] / rho
        } else {
            self.c[i]
        }
    }

    /// Merit of this sample's rows at `q` (the trial point when `trial`) and the shared `u`;
    /// with `linearize`, also stores c, the Jacobian blocks and the task rows at q.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &mut self,
        rp_model: &crate::model::Model,
        shape: &Shape,
        u: &[f64],
        rho: f64,
        trial: bool,
        linearize: bool,
        s: &mut Scratch,
    ) -> SampleMerit {
        let (n, h, nu) = (shape.n, shape.h, shape.nu);
        let sigma2 = if shape.hard { rho } else { shape.soft_weight };
        let mut out = SampleMerit {
            finite: true,
            ..Default::default()
        };
        let q = if trial { &self.trial } else { &self.q };
        let (ih, ih2) = (1.0 / h, 1.0 / (h * h));
        for t in 1..shape.horizon {
            knot_state(q, n, t, h, &mut s.v, &mut s.a);
            let q_t = &q[t * n..(t + 1) * n];
            let k = (t - 1) * n;
            if linearize {
                inverse_dynamics_derivatives(rp_model, &mut s.ws, q_t, &s.v, &s.a, &mut s.d);
                s.tau.copy_from_slice(&s.d.tau);
                let blk = (t - 1) * n * n;
                for i in 0..n * n {
                    let (dq, dv, mm) = (s.d.dtau_dq[i], s.d.dtau_dv[i], s.d.mass_matrix[i]);
                    self.a_prev[blk + i] = -dv * ih + mm * ih2;
                    self.a_mid[blk + i] = dq + dv * ih - 2.0 * mm * ih2;
                }
                let chol = &mut self.chol_m[blk..blk + n * n];
                chol.copy_from_slice(&s.d.mass_matrix);
                if cholesky_in_place(chol, n).is_err() {
                    out.finite = false;
                }
            } else {
                inverse_dynamics(rp_model, &mut s.ws, q_t, &s.v, &s.a, &mut s.tau);
            }
            for (a, &j) in shape.act_joint.iter().enumerate() {
                s.tau[j] -= shape.gear[a] * u[(t - 1) * nu + a];
            }
            for j in 0..n {
                let c = s.tau[j];
                if linearize {
                    self.c[k + j] = c;
                }
                out.violation = out.violation.max(c.abs());
                if shape.hard {
                    let lambda = self.lambda[k + j];
                    let shifted = c + lambda / rho;
                    out.merit += rho * shifted * shifted - lambda * lambda / rho;
                } else {
                    out.merit += sigma2 * c * c;
                    out.cost += sigma2 * c * c;
                }
            }
        }
        // Task rows: forward kinematics once per knot that has site rows.
        let mut fk_knot = usize::MAX;
        for (i, row) in shape.rows.iter().enumerate() {
            let t = row.knot;
            let jac = &mut self.task_jac[i * 2 * n..(i + 1) * 2 * n];
            let r = match row.kind {
                TaskKind::Configuration { joint, target } => {
                    if linearize {
                        jac.fill(0.0);
                        jac[joint] = row.scale;
                    }
                    row.scale * (q[t * n + joint] - target)
                }
                TaskKind::Velocity { joint, target } => {
                    if linearize {
                        jac.fill(0.0);
                        jac[joint] = row.scale * ih;
                        jac[n + joint] = -row.scale * ih;
                    }
                    row.scale * ((q[t * n + joint] - q[(t - 1) * n + joint]) * ih - target)
                }
                TaskKind::Site { site, axis, target } => {
                    if fk_knot != t {
                        forward_kinematics(rp_model, &mut s.ws, &q[t * n..(t + 1) * n]);
                        if linearize {
                            site_jacobian(rp_model, &s.ws, site, &mut s.site_jac);
                        }
                        fk_knot = t;
                    } else if linearize && axis == 0 {
                        site_jacobian(rp_model, &s.ws, site, &mut s.site_jac);
                    }
                    if linearize {
                        jac.fill(0.0);
                        for c in 0..n {
                            jac[c] = row.scale * s.site_jac[axis * n + c];
                        }
                    }
                    let p = site_position(rp_model, &s.ws, site);
                    row.scale * (p[axis] - target)
                }
            };
            if linearize {
                self.task_r[i] = r;
            }
            out.merit += r * r;
            out.cost += r * r;
            out.task += r * r;
        }
        if !out.merit.is_finite() {
            out.finite = false;
        }
        out
    }

    /// `A x = b` (b over constraints 1..T−1, x over knots 2..T; both nx long).
    fn forward_solve(&self, shape: &Shape, b: &[f64], x: &mut [f64], tmp: &mut [f64]) {
        let (n, h2) = (shape.n, shape.h * shape.h);
        for t in 1..shape.horizon {
            let rhs = &mut tmp[..n];
            rhs.copy_from_slice(&b[(t - 1) * n..t * n]);
            let blk = (t - 1) * n * n;
            // Known neighbours: x_t (knot t ≥ 2, index t − 2) and x_{t−1} (knot t − 1 ≥ 2).
            if t >= 2 {
                sub_mat_vec(
                    &self.a_mid[blk..blk + n * n],
                    &x[(t - 2) * n..(t - 1) * n],
                    rhs,
                    n,
                );
            }
            if t >= 3 {
                sub_mat_vec(
                    &self.a_prev[blk..blk + n * n],
                    &x[(t - 3) * n..(t - 2) * n],
                    rhs,
                    n,
                );
            }
            cholesky_solve(&self.chol_m[blk..blk + n * n], n, rhs);
            for (xi, r) in x[(t - 1) * n..t * n].iter_mut().zip(rhs.iter()) {
                *xi = h2 * r;
            }
        }
    }

    /// `Aᵀ y = g` (g over knots 2..T, y over constraints 1..T−1), with g zero beyond knot
    /// `last` (so y_t = 0 for t ≥ last).
    fn backward_solve(
        &self,
        shape: &Shape,
        g: &[f64],
        y: &mut [f64],
        last: usize,
        tmp: &mut [f64],
    ) {
        let (n, h2, t_max) = (shape.n, shape.h * shape.h, shape.horizon);
        let last = last.min(t_max);
        if last < 2 {
            y.fill(0.0);
            return;
        }
        y[(last - 1) * n..].fill(0.0);
        // Equation of knot k (2..T): M_{k−1}/h² y_{k−1} + mid_kᵀ y_k + prev_{k+1}ᵀ y_{k+1} = g_k.
        for k in (2..=last).rev() {
            let rhs = &mut tmp[..n];
            rhs.copy_from_slice(&g[(k - 2) * n..(k - 1) * n]);
            if k < t_max {
                let blk = (k - 1) * n * n;
                sub_mat_t_vec(
                    &self.a_mid[blk..blk + n * n],
                    &y[(k - 1) * n..k * n],
                    rhs,
                    n,
                );
            }
            if k + 1 < t_max {
                let blk = k * n * n;
                sub_mat_t_vec(
                    &self.a_prev[blk..blk + n * n],
                    &y[k * n..(k + 1) * n],
                    rhs,
                    n,
                );
            }
            let blk = (k - 2) * n * n;
            cholesky_solve(&self.chol_m[blk..blk + n * n], n, rhs);
            for (yi, r) in y[(k - 2) * n..(k - 1) * n].iter_mut().zip(rhs.iter()) {
                *yi = h2 * r;
            }
        }
    }

    /// `out = A x` (constraint-shaped).
    pub fn multiply(&self, shape: &Shape, x: &[f64], out: &mut [f64], tmp: &mut [f64]) {
        let (n, ih2) = (shape.n, 1.0 / (shape.h * shape.h));
        for t in 1..shape.horizon {
            let blk = (t - 1) * n * n;
            let o = &mut out[(t - 1) * n..t * n];
            // M_t x_{t+1} / h² = L (Lᵀ x) / h².
            let l = &self.chol_m[blk..blk + n * n];
            let xn = &x[(t - 1) * n..t * n];
            let lt = &mut tmp[..n];
            for i in 0..n {
                lt[i] = (i..n).map(|k| l[k * n + i] * xn[k]).sum();
            }
            for i in 0..n {
                o[i] = ih2 * (0..=i).map(|k| l[i * n + k] * lt[k]).sum::<f64>();
            }
            if t >= 2 {
                add_mat_vec(
                    &self.a_mid[blk..blk + n * n],
                    &x[(t - 2) * n..(t - 1) * n],
                    o,
                    n,
                );
            }
            if t >= 3 {
                add_mat_vec(
                    &self.a_prev[blk..blk + n * n],
                    &x[(t - 3) * n..(t - 2) * n],
                    o,
                    n,
                );
            }
        }
    }

    /// `out = Aᵀ y` (variable-shaped).
    pub fn multiply_transpose(&self, shape: &Shape, y: &[f64], out: &mut [f64], tmp: &mut [f64]) {
        let (n, ih2, t_max) = (shape.n, 1.0 / (shape.h * shape.h), shape.horizon);
        out.fill(0.0);
        for t in 1..t_max {
            let blk = (t - 1) * n * n;
            let yt = &y[(t - 1) * n..t * n];
            let l = &self.chol_m[blk..blk + n * n];
            let lt = &mut tmp[..n];
            for i in 0..n {
                lt[i] = (i..n).map(|k| l[k * n + i] * yt[k]).sum();
            }
            let o = &mut out[(t - 1) * n..t * n];
            for i in 0..n {
                o[i] += ih2 * (0..=i).map(|k| l[i * n + k] * lt[k]).sum::<f64>();
            }
            if t >= 2 {
                let o = &mut out[(t - 2) * n..(t - 1) * n];
                add_mat_t_vec(&self.a_mid[blk..blk + n * n], yt, o, n);
            }
            if t >= 3 {
                let o = &mut out[(t - 3) * n..(t - 2) * n];
                add_mat_t_vec(&self.a_prev[blk..blk + n * n], yt, o, n);
            }
        }
    }

    /// Adds `coef · (Tᵀ e_i)` into the variable-shaped `g` (pinned knots dropped).
    fn add_task_row_transpose(&self, shape: &Shape, i: usize, coef: f64, g: &mut [f64]) {
        let n = shape.n;
        let k = shape.rows[i].knot;
        let jac = &self.task_jac[i * 2 * n..(i + 1) * 2 * n];
        if k >= 2 {
            for c in 0..n {
                g[(k - 2) * n + c] += coef * jac[c];
            }
        }
        if k >= 3 {
            for c in 0..n {
                g[(k - 3) * n + c] += coef * jac[n + c];
            }
        }
    }

    /// (T x)_i for the variable-shaped x.
    fn task_row_times(&self, shape: &Shape, i: usize, x: &[f64]) -> f64 {
        let n = shape.n;
        let k = shape.rows[i].knot;
        let jac = &self.task_jac[i * 2 * n..(i + 1) * 2 * n];
        let mut acc = 0.0;
        if k >= 2 {
            acc += (0..n).map(|c| jac[c] * x[(k - 2) * n + c]).sum::<f64>();
        }
        if k >= 3 {
            acc += (0..n).map(|c| jac[n + c] * x[(k - 3) * n + c]).sum::<f64>();
        }
        acc
    }

    /// Schur pieces after a linearization: C, w, and this sample's Qᵀ block (`qt`, column-major
    /// (T−1)·nu × m: column i contiguous). Fails when C cannot be factored (non-finite data).
    pub fn eliminate(
        &mut self,
        shape: &Shape,
        rho: f64,
        qt: &mut [f64],
        s: &mut Scratch,
    ) -> Result<(), EnsembleError> {
        let (n, nx, m, nu, ndu) = (shape.n, shape.nx(), shape.m(), shape.nu, shape.ndu());
        let sigma2 = if shape.hard { rho } else { shape.soft_weight };
        for i in 0..m {
            s.g.fill(0.0);
            self.add_task_row_transpose(shape, i, 1.0, &mut s.g);
            let (y, tmp) = (&mut s.y[i * nx..(i + 1) * nx], &mut s.tmp);
            self.backward_solve(shape, &s.g, y, shape.rows[i].knot, tmp);
        }
        // r̃ = r_T − Yᵀd.
        for i in 0..m {
            let yi = &s.y[i * nx..(i + 1) * nx];
            let gd: f64 = (0..nx).map(|r| yi[r] * self.shifted(shape, rho, r)).sum();
            s.row[i] = self.task_r[i] - gd;
        }
        // C Cᵀ = I + YᵀY/σ² from the QR factorization of [Y/σ; I] (C = Rᵀ), which keeps the
        // accuracy that forming YᵀY would square away when the sensitivities are large.
        let (scale, ld) = (1.0 / sigma2.sqrt(), nx + m);
        for i in 0..m {
            let col = &mut s.w[i * ld..(i + 1) * ld];
            for (x, y) in col.iter_mut().zip(&s.y[i * nx..(i + 1) * nx]) {
                *x = scale * y;
            }
            col[nx..].fill(0.0);
            col[nx + i] = 1.0;
        }
        householder_lower(&mut s.w, ld, m, &mut self.chol_k)
            .map_err(|()| EnsembleError::NonFinite("the task sensitivities".into()))?;
        lower_solve(&self.chol_k, m, &mut s.row);
        self.w.copy_from_slice(&s.row[..m]);
        let dynamics: f64 = (0..nx).map(|r| self.shifted(shape, rho, r).powi(2)).sum();
        let task: f64 = self.task_r.iter().map(|r| r * r).sum();
        self.x_only = sigma2 * dynamics + task - self.w.iter().map(|w| w * w).sum::<f64>();
        // P[i, (t, k)] = gear_k y_i[t, joint_k];  Q = C⁻¹ P, stored transposed.
        for col in 0..ndu {
            let (t, a) = (col / nu, col % nu);
            let p = &mut s.tmp[..m];
            for (i, pi) in p.iter_mut().enumerate() {
                *pi = shape.gear[a] * s.y[i * nx + t * n + shape.act_joint[a]];
            }
            lower_solve(&self.chol_k, m, p);
            for i in 0..m {
                qt[i * ndu + col] = p[i];
            }
        }
        Ok(())
    }

    /// Back-substitution: the configuration step `dx` for the control step `du`, given this
    /// sample's Qᵀ block.
    pub fn back_substitute(
        &mut self,
        shape: &Shape,
        rho: f64,
        qt: &[f64],
        du: &[f64],
        s: &mut Scratch,
    ) {
        let (n, nx, m, nu, ndu) = (shape.n, shape.nx(), shape.m(), shape.nu, shape.ndu());
        let sigma2 = if shape.hard { rho } else { shape.soft_weight };
        // α = −C⁻ᵀ (w + Q δu)/σ².
        let alpha = &mut s.row[..m];
        for i in 0..m {
            let q_du: f64 = qt[i * ndu..(i + 1) * ndu]
                .iter()
                .zip(du)
                .map(|(a, b)| a * b)
                .sum();
            alpha[i] = -(self.w[i] + q_du) / sigma2;
        }
        lower_transpose_solve(&self.chol_k, m, alpha);
        // z = A⁻ᵀ Tᵀ α.
        s.g.fill(0.0);
        let last = shape.rows.iter().map(|r| r.knot).max().unwrap_or(0);
        for i in 0..m {
            let a_i = s.row[i];
            self.add_task_row_transpose(shape, i, a_i, &mut s.g);
        }
        let (z, tmp) = (&mut s.b, &mut s.tmp);
        if last >= 2 {
            self.backward_solve(shape, &s.g, z, last, tmp);
        } else {
            z.fill(0.0);
        }
        // x = A⁻¹(z − d + B δu).
        for r in 0..nx {
            z[r] -= self.shifted(shape, rho, r);
        }
        for t in 0..shape.horizon - 1 {
            for (a, &j) in shape.act_joint.iter().enumerate() {
                z[t * n + j] += shape.gear[a] * du[t * nu + a];
            }
        }
        let mut dx = std::mem::take(&mut self.dx);
        self.forward_solve(shape, &s.b, &mut dx, &mut s.tmp);
        self.dx = dx;
    }

    /// Half the merit gradient in x: σ² Aᵀ d + Tᵀ r_T (variable-shaped).
    pub fn gradient(&self, shape: &Shape, rho: f64, out: &mut [f64], s: &mut Scratch) {
        let sigma2 = if shape.hard { rho } else { shape.soft_weight };
        for r in 0..shape.nx() {
            s.b[r] = sigma2 * self.shifted(shape, rho, r);
        }
        self.multiply_transpose(shape, &s.b, out, &mut s.tmp);
        for i in 0..shape.m() {
            self.add_task_row_transpose(shape, i, self.task_r[i], out);
        }
    }
}

/// Runs `f` on every sample in parallel with a per-thread scratch.
pub(crate) fn for_each_sample<F>(rp: &RobustProblem, shape: &Shape, samples: &mut [Sample], f: F)
where
    F: Fn(usize, &mut Sample, &mut Scratch) + Sync,
{
    samples
        .par_iter_mut()
        .enumerate()
        .for_each_init(|| Scratch::new(rp, shape), |s, (i, sample)| f(i, sample, s));
}

/// Dense copy of one sample's Jacobian blocks (for tests): A (nx × nx) and T (m × nx).
pub(crate) fn dense_blocks(shape: &Shape, sample: &Sample) -> (Mat<f64>, Mat<f64>) {
    let nx = shape.nx();
    let mut s_tmp = vec![0.0; shape.n];
    let mut a = Mat::zeros(nx, nx);
    let mut e = vec![0.0; nx];
    let mut col = vec![0.0; nx];
    for j in 0..nx {
        e.fill(0.0);
        e[j] = 1.0;
        sample.multiply(shape, &e, &mut col, &mut s_tmp);
        for i in 0..nx {
            a[(i, j)] = col[i];
        }
    }
    let mut t = Mat::zeros(shape.m(), nx);
    for i in 0..shape.m() {
        for j in 0..nx {
            e.fill(0.0);
            e[j] = 1.0;
            t[(i, j)] = sample.task_row_times(shape, i, &e);
        }
    }
    (a, t)
}

fn sub_mat_vec(a: &[f64], x: &[f64], out: &mut [f64], n: usize) {
    for i in 0..n {
        out[i] -= (0..n).map(|k| a[i * n + k] * x[k]).sum::<f64>();
    }
}

fn add_mat_vec(a: &[f64], x: &[f64], out: &mut [f64], n: usize) {
    for i in 0..n {
        out[i] += (0..n).map(|k| a[i * n + k] * x[k]).sum::<f64>();
    }
}

fn sub_mat_t_vec(a: &[f64], y: &[f64], out: &mut [f64], n: usize) {
    for k in 0..n {
        let yk = y[k];
        if yk != 0.0 {
            for i in 0..n {
                out[i] -= a[k * n + i] * yk;
            }
        }
    }
}

fn add_mat_t_vec(a: &[f64], y: &[f64], out: &mut [f64], n: usize) {
    for k in 0..n {
        let yk = y[k];
        for i in 0..n {
            out[i] += a[k * n + i] * yk;
        }
    }
}

/// From W ((ld × m), column-major, overwritten) of full column rank, the lower-triangular
/// row-major m × m matrix `c = Rᵀ` of its QR factorization, so that `c cᵀ = WᵀW`, with a
/// positive diagonal. Householder reflections (Golub & Van Loan, *Matrix Computations*, §5.2.1):
/// backward stable, unlike the Cholesky factor of the formed WᵀW.
fn householder_lower(w: &mut [f64], ld: usize, m: usize, c: &mut [f64]) -> Result<(), ()> {
    c.fill(0.0);
    for j in 0..m {
        let (left, right) = w.split_at_mut((j + 1) * ld);
        let v = &mut left[j * ld + j..];
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(());
        }
        let beta = if v[0] > 0.0 { -norm } else { norm };
        v[0] -= beta;
        let tau = 2.0 / v.iter().map(|x| x * x).sum::<f64>();
        // R[j][j] = beta; row j is flipped so that the diagonal is positive.
        let sign = if beta < 0.0 { -1.0 } else { 1.0 };
        c[j * m + j] = sign * beta;
        for k in j + 1..m {
            let col = &mut right[(k - j - 1) * ld + j..(k - j) * ld];
            let s = tau * v.iter().zip(col.iter()).map(|(a, b)| a * b).sum::<f64>();
            col.iter_mut()
                .zip(v.iter())
                .for_each(|(x, vi)| *x -= s * vi);
            c[k * m + j] = sign * col[0];
        }
    }
    Ok(())
}

/// `L y = b` in place (L lower, row-major m × m).
fn lower_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in 0..m {
        let s: f64 = (0..i).map(|k| l[i * m + k] * b[k]).sum();
        b[i] = (b[i] - s) / l[i * m + i];
    }
}

/// `Lᵀ x = b` in place.
fn lower_transpose_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in (0..m).rev() {
        let s: f64 = (i + 1..m).map(|k| l[k * m + i] * b[k]).sum();
        b[i] = (b[i] - s) / l[i * m + i];
    }
}
