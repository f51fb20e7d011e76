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
//! and the merit `Φ = Σ r² − Σ λ²/ρ`, as in [`crate::eval`]. With hard dynamics on the feasible
//! path ([`super::solve::Method::FeasiblePath`]) every iterate is simulated from its controls,
//! c = 0, and the merit is the task and effort alone.
//!
//! The velocities and accelerations are the collocation differences of [`crate::problem`]
//! ([`crate::problem::transcription`]), so the same trajectories that [`crate::dynamics::simulate`]
//! produces satisfy c = 0 exactly. The elimination that gives the exact Gauss-Newton step is in
//! [`super::elimination`].

use super::RobustProblem;
use crate::dynamics::unchecked::{
    forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives, site_jacobian,
    site_position,
};
use crate::dynamics::{Derivatives, Workspace};
use crate::eval::Layout;
use crate::linalg::dense::cholesky_in_place;
use crate::problem::transcription::knot_state;
use crate::problem::Enforcement;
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

/// Sizes and shared data of a robust problem: the plain problem's [`Layout`] and the task rows.
#[derive(Clone, Debug)]
pub(crate) struct Shape {
    pub layout: Layout,
    pub h: f64,
    pub rows: Vec<TaskRow>,
    /// Hard dynamics met exactly by re-simulating every trial point (the feasible-path method of
    /// [`super::solve`]): σ² = ∞ in the elimination.
    pub feasible: bool,
    /// σ² for soft dynamics.
    pub soft_weight: f64,
    pub effort: Vec<f64>,
}

impl Shape {
    pub fn new(rp: &RobustProblem) -> Self {
        let p = &rp.problem;
        let s = rp.models.len().max(1) as f64;
        let mut rows = Vec::new();
        // One row per weighted coordinate of the configuration and velocity targets.
        type Kind = fn(usize, f64) -> TaskKind;
        let state_targets: [(&[crate::problem::StateTarget], Kind); 2] = [
            (&p.configuration_targets, |joint, target| {
                TaskKind::Configuration { joint, target }
            }),
            (&p.velocity_targets, |joint, target| TaskKind::Velocity {
                joint,
                target,
            }),
        ];
        for (targets, kind) in state_targets {
            for target in targets {
                for (joint, (&w, &goal)) in target.weights.iter().zip(&target.target).enumerate() {
                    if w > 0.0 {
                        rows.push(TaskRow {
                            knot: target.knot,
                            kind: kind(joint, goal),
                            scale: (w / s).sqrt(),
                        });
                    }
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
        let soft_weight = match p.dynamics {
            Enforcement::Hard => 0.0,
            Enforcement::Soft(w) => w,
        };
        Shape {
            layout: Layout::new(p),
            h: p.timestep,
            rows,
            feasible: false,
            soft_weight,
            effort: p.effort.clone(),
        }
    }

    /// Dofs per sample (= coordinates: validated problems have hinges and slides only).
    pub fn n(&self) -> usize {
        self.layout.nq
    }

    pub fn nu(&self) -> usize {
        self.layout.nu
    }

    pub fn horizon(&self) -> usize {
        self.layout.horizon
    }

    /// Whether the dynamics rows are hard constraints.
    pub fn hard(&self) -> bool {
        self.layout.hard_dynamics
    }

    /// σ² of the dynamics rows: ρ (hard), w (soft), or ∞ on the feasible path.
    pub fn sigma2(&self, rho: f64) -> f64 {
        match (self.hard(), self.feasible) {
            (true, true) => f64::INFINITY,
            (true, false) => rho,
            (false, _) => self.soft_weight,
        }
    }

    /// Free configuration variables per sample, (T−1)·n (knots 2..T), = constraint rows.
    pub fn nx(&self) -> usize {
        (self.horizon() - 1) * self.n()
    }

    /// Shared control variables, (T−1)·nu.
    pub fn ndu(&self) -> usize {
        (self.horizon() - 1) * self.nu()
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
    /// Per knot t = 1..T−1: the Cholesky factor G of M(q_t) (column-major, lower triangle, as
    /// [`crate::linalg::dense`] leaves it) and ∂c_t/∂q_t, ∂c_t/∂q_{t−1} (n × n row-major each).
    pub chol_m: Vec<f64>,
    pub a_mid: Vec<f64>,
    pub a_prev: Vec<f64>,
    /// Task residuals and their Jacobian rows: ∂/∂q_k then ∂/∂q_{k−1} (2n per row).
    pub task_r: Vec<f64>,
    pub task_jac: Vec<f64>,
    /// C (m × m lower, row-major) with C Cᵀ = I + G Gᵀ/σ², and w = C⁻¹ r̃.
    pub chol_k: Vec<f64>,
    pub w: Vec<f64>,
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
    pub(crate) ws: Workspace,
    pub(crate) d: Derivatives,
    pub(crate) v: Vec<f64>,
    pub(crate) a: Vec<f64>,
    pub(crate) tau: Vec<f64>,
    pub(crate) site_jac: Vec<f64>,
    /// Adjoint vectors y_i = A⁻ᵀ Tᵀ e_i, one per task row, nx each.
    pub(crate) y: Vec<f64>,
    /// [Y/σ; I] for its QR factorization, (nx + m) × m column-major.
    pub(crate) w: Vec<f64>,
    pub(crate) g: Vec<f64>,
    pub(crate) b: Vec<f64>,
    pub(crate) tmp: Vec<f64>,
    pub(crate) row: Vec<f64>,
}

impl Scratch {
    pub fn new(rp: &RobustProblem, shape: &Shape) -> Self {
        let (n, nx, m) = (shape.n(), shape.nx(), shape.m());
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
        let (n, nx, m) = (shape.n(), shape.nx(), shape.m());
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
            dx: vec![0.0; nx],
        }
    }

    /// d = c + λ/ρ (hard) or c (soft), entry i.
    #[inline]
    pub fn shifted(&self, shape: &Shape, rho: f64, i: usize) -> f64 {
        if shape.hard() {
            self.c[i] + self.lambda[i] / rho
        } else {
            self.c[i]
        }
    }

    /// Merit of this sample's rows at `q` (the trial point when `trial`) and the shared `u`;
    /// with `linearize`, also stores c, the Jacobian blocks and the task rows at q. A trial
    /// point on the feasible path was simulated from `u`, so its dynamics rows are skipped.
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
        let (n, h, nu) = (shape.n(), shape.h, shape.nu());
        let sigma2 = if shape.hard() { rho } else { shape.soft_weight };
        let mut out = SampleMerit {
            finite: true,
            ..Default::default()
        };
        let q = if trial { &self.trial } else { &self.q };
        let (ih, ih2) = (1.0 / h, 1.0 / (h * h));
        // A re-simulated trial point meets the dynamics by construction: only its task rows.
        let knots = if trial && shape.feasible {
            1
        } else {
            shape.horizon()
        };
        for t in 1..knots {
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
            for (a, &j) in shape.layout.actuated_joint.iter().enumerate() {
                s.tau[j] -= shape.layout.gear[a] * u[(t - 1) * nu + a];
            }
            for j in 0..n {
                let c = s.tau[j];
                if linearize {
                    self.c[k + j] = c;
                }
                out.violation = out.violation.max(c.abs());
                if shape.hard() {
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
                        for (j, &sj) in jac.iter_mut().zip(&s.site_jac[axis * n..(axis + 1) * n]) {
                            *j = row.scale * sj;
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
