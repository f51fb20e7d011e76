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
//!
//! # Floating bases
//!
//! With ball or free joints the trajectories hold nq numbers a knot (MuJoCo's qpos) and the
//! variables are tangent increments δ (nv a knot), applied as q ⊕ δ
//! ([`crate::dynamics::configuration::retract_trajectory`]), exactly as in the plain solve: the
//! velocities are `v_t = (q_t ⊖ q_{t−1})/h`, the dynamics Jacobian is
//! `residual::transcription`'s `collocation_jacobian_on_manifold`, and the
//! configuration and velocity targets are the residuals of [`crate::residual::targets`]
//! (error `q_t ⊖ x*`, nv rows). Hinge and slide models keep the plain sums.

use super::RobustProblem;
use crate::dynamics::configuration::{difference_jacobians, rotation_groups};
use crate::dynamics::unchecked::{
    forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives, site_jacobian,
    site_position,
};
use crate::dynamics::JointState;
use crate::dynamics::{Derivatives, Workspace};
use crate::eval::Layout;
use crate::linalg::dense::cholesky_in_place;
use crate::problem::transcription::{knot_state, knot_state_on_manifold};
use crate::problem::{Enforcement, StateTarget};
use crate::residual::transcription::collocation_jacobian_on_manifold;
use crate::residual::{targets, Knots, Residual};
use glam::DMat3;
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
    /// Row `dof` of the residual [`targets::configuration`] (or [`targets::velocity`]) of
    /// target `index` (models with ball or free joints: the error is a tangent difference, so
    /// a row may read three coordinates); `scale` is then sqrt(1/S), the weight is the
    /// residual's.
    State {
        index: usize,
        velocity: bool,
        dof: usize,
    },
}

/// Sizes and shared data of a robust problem: the plain problem's [`Layout`] and the task rows.
#[derive(Clone, Debug)]
pub(crate) struct Shape {
    pub layout: Layout,
    /// Coordinates per knot of the trajectories (MuJoCo's nq; = nv for hinge and slide models).
    pub nq: usize,
    /// Whether the model has ball or free joints: knots are differenced on the manifold.
    pub manifold: bool,
    /// The first dof of each rotation group ([`rotation_groups`]): where the difference blocks
    /// of the manifold go.
    pub groups: Vec<usize>,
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
        let manifold = !p.model.is_scalar();
        let mut rows = if manifold {
            state_rows_on_manifold(p, s)
        } else {
            Vec::new()
        };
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
        for (targets, kind) in state_targets.into_iter().filter(|_| !manifold) {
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
            nq: p.model.nq(),
            manifold,
            groups: rotation_groups(&p.model),
            h: p.timestep,
            rows,
            feasible: false,
            soft_weight,
            effort: p.effort.clone(),
        }
    }

    /// Dofs per knot (nv): the size of a knot's tangent increment and of its dynamics rows.
    pub fn n(&self) -> usize {
        self.layout.nq
    }

    /// Rotation groups (ball joints, free joints' rotations) per knot.
    pub fn ng(&self) -> usize {
        self.groups.len()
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

    /// Free variables per sample, (T−1)·nv (tangent increments at knots 2..T), = constraint
    /// rows.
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

/// The rows of the configuration and velocity targets on the manifold: one per weighted dof of
/// each target's residual ([`targets::configuration`], [`targets::velocity`]), consecutive per
/// target (so that one evaluation of the residual serves them all).
fn state_rows_on_manifold(p: &crate::problem::Problem, s: f64) -> Vec<TaskRow> {
    let mut rows = Vec::new();
    let lists: [(&[StateTarget], bool); 2] = [
        (&p.configuration_targets, false),
        (&p.velocity_targets, true),
    ];
    for (list, velocity) in lists {
        for (index, target) in list.iter().enumerate() {
            for (dof, &w) in target.weights.iter().enumerate() {
                if w > 0.0 {
                    rows.push(TaskRow {
                        knot: target.knot,
                        kind: TaskKind::State {
                            index,
                            velocity,
                            dof,
                        },
                        scale: (1.0 / s).sqrt(),
                    });
                }
            }
        }
    }
    rows
}

/// One sample's trajectory, multipliers and (after [`Sample::evaluate`] with linearization) its
/// Jacobian blocks and Schur pieces.
#[derive(Clone, Debug)]
pub(crate) struct Sample {
    /// Configurations, (T+1) × nq.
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
    /// On the manifold, per knot t = 1..T−1 and rotation group: the block B_{t+1} of
    /// ∂(q_{t+1} ⊖ q_t)/∂δ_{t+1} and its inverse, so that ∂c_t/∂δ_{t+1} = M(q_t) B_{t+1}/h²
    /// (identity on hinges and slides; empty for models without rotation groups).
    pub b_next: Vec<DMat3>,
    pub b_next_inv: Vec<DMat3>,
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
    /// v_{t+1} of [`knot_state_on_manifold`].
    pub(crate) next: Vec<f64>,
    /// Difference blocks of (q_{t−1}, q_t) and (q_t, q_{t+1}).
    pub(crate) before: Vec<[DMat3; 2]>,
    pub(crate) after: Vec<[DMat3; 2]>,
    /// The n × 3n collocation window on the manifold.
    pub(crate) window: Vec<f64>,
    /// A state target's residual (nv) and Jacobian (nv × 2nv) on the manifold, and which
    /// target (velocity?, index) they belong to.
    pub(crate) state_value: Vec<f64>,
    pub(crate) state_jac: Vec<f64>,
    pub(crate) state_of: Option<(bool, usize)>,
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
            next: vec![0.0; n],
            before: Vec::new(),
            after: Vec::new(),
            window: vec![0.0; 3 * n * n],
            state_value: vec![0.0; n],
            state_jac: vec![0.0; 2 * n * n],
            state_of: None,
            tau: vec![0.0; n],
            site_jac: vec![0.0; 3 * n],
            y: vec![0.0; nx * m],
            w: vec![0.0; (nx + m) * m],
            g: vec![0.0; nx],
            b: vec![0.0; nx],
            tmp: vec![0.0; (2 * n).max(m)],
            row: vec![0.0; m],
        }
    }
}

impl Sample {
    pub fn new(shape: &Shape, q: Vec<f64>) -> Self {
        let (n, nx, m) = (shape.n(), shape.nx(), shape.m());
        let blocks = (shape.horizon() - 1) * shape.ng();
        Sample {
            b_next: vec![DMat3::IDENTITY; blocks],
            b_next_inv: vec![DMat3::IDENTITY; blocks],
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
        problem: &crate::problem::Problem,
        shape: &Shape,
        u: &[f64],
        rho: f64,
        trial: bool,
        linearize: bool,
        s: &mut Scratch,
    ) -> SampleMerit {
        let (n, nq, h, nu) = (shape.n(), shape.nq, shape.h, shape.nu());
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
            if shape.manifold {
                knot_state_on_manifold(rp_model, q, t, h, &mut s.v, &mut s.a, &mut s.next);
            } else {
                knot_state(q, n, t, h, &mut s.v, &mut s.a);
            }
            let q_t = &q[t * nq..(t + 1) * nq];
            let k = (t - 1) * n;
            let state = JointState::new(q_t, &s.v, &s.a);
            if linearize {
                inverse_dynamics_derivatives(rp_model, &mut s.ws, state, &mut s.d);
                s.tau.copy_from_slice(&s.d.tau);
                let blk = (t - 1) * n * n;
                if shape.manifold {
                    manifold_window(rp_model, shape, q, t, s);
                    for j in 0..n {
                        let row = &s.window[j * 3 * n..(j + 1) * 3 * n];
                        let at = blk + j * n..blk + (j + 1) * n;
                        self.a_prev[at.clone()].copy_from_slice(&row[..n]);
                        self.a_mid[at].copy_from_slice(&row[n..2 * n]);
                    }
                    let ng = shape.ng();
                    for (g, [_, b]) in s.after.iter().enumerate() {
                        self.b_next[(t - 1) * ng + g] = *b;
                        self.b_next_inv[(t - 1) * ng + g] = b.inverse();
                    }
                } else {
                    for i in 0..n * n {
                        let (dq, dv, mm) = (s.d.dtau_dq[i], s.d.dtau_dv[i], s.d.mass_matrix[i]);
                        self.a_prev[blk + i] = -dv * ih + mm * ih2;
                        self.a_mid[blk + i] = dq + dv * ih - 2.0 * mm * ih2;
                    }
                }
                let chol = &mut self.chol_m[blk..blk + n * n];
                chol.copy_from_slice(&s.d.mass_matrix);
                if cholesky_in_place(chol, n).is_err() {
                    out.finite = false;
                }
            } else {
                inverse_dynamics(rp_model, &mut s.ws, state, &mut s.tau);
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
        s.state_of = None;
        for (i, row) in shape.rows.iter().enumerate() {
            let t = row.knot;
            let jac = &mut self.task_jac[i * 2 * n..(i + 1) * 2 * n];
            let r = match row.kind {
                TaskKind::Configuration { joint, target } => {
                    if linearize {
                        jac.fill(0.0);
                        jac[joint] = row.scale;
                    }
                    row.scale * (q[t * nq + joint] - target)
                }
                TaskKind::Velocity { joint, target } => {
                    if linearize {
                        jac.fill(0.0);
                        jac[joint] = row.scale * ih;
                        jac[n + joint] = -row.scale * ih;
                    }
                    row.scale * ((q[t * nq + joint] - q[(t - 1) * nq + joint]) * ih - target)
                }
                TaskKind::Site { site, axis, target } => {
                    if fk_knot != t {
                        forward_kinematics(rp_model, &mut s.ws, &q[t * nq..(t + 1) * nq]);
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
                TaskKind::State {
                    index,
                    velocity,
                    dof,
                } => {
                    let list = if velocity {
                        &problem.velocity_targets
                    } else {
                        &problem.configuration_targets
                    };
                    if s.state_of != Some((velocity, index)) {
                        state_residual(rp_model, h, q, &list[index], velocity, s);
                        s.state_of = Some((velocity, index));
                        // The residual had the workspace: no kinematics are cached there now.
                        fk_knot = usize::MAX;
                    }
                    if linearize {
                        // The residual's window is (t) or (t − 1, t); the row's is (t, t − 1).
                        let width = if velocity { 2 * n } else { n };
                        let src = &s.state_jac[dof * width..(dof + 1) * width];
                        let (cur, prev) = if velocity {
                            (&src[n..], Some(&src[..n]))
                        } else {
                            (src, None)
                        };
                        for (j, &x) in jac[..n].iter_mut().zip(cur) {
                            *j = row.scale * x;
                        }
                        match prev {
                            Some(prev) => {
                                for (j, &x) in jac[n..].iter_mut().zip(prev) {
                                    *j = row.scale * x;
                                }
                            }
                            None => jac[n..].fill(0.0),
                        }
                    }
                    row.scale * s.state_value[dof]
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

/// The collocation window of knot t on the manifold (n × 3n, columns δ_{t−1}, δ_t, δ_{t+1};
/// [`collocation_jacobian_on_manifold`]) from the derivatives in `s.d` into `s.window`, with
/// the difference blocks of (q_{t−1}, q_t) and (q_t, q_{t+1}) in `s.before`, `s.after`: the
/// block on δ_{t+1} is M B_{t+1}/h², B_{t+1} = `s.after[g][1]` per rotation group g.
fn manifold_window(
    model: &crate::model::Model,
    shape: &Shape,
    q: &[f64],
    t: usize,
    s: &mut Scratch,
) {
    let (n, nq) = (shape.n(), shape.nq);
    let knot = |k: usize| &q[k * nq..(k + 1) * nq];
    difference_jacobians(model, knot(t - 1), knot(t), &mut s.before);
    difference_jacobians(model, knot(t), knot(t + 1), &mut s.after);
    collocation_jacobian_on_manifold(
        &s.d,
        shape.h,
        &shape.groups,
        &s.before,
        &s.after,
        3 * n,
        &mut s.window,
    );
}

/// The residual of a configuration or velocity target on the manifold and its Jacobian (over
/// the target's window: δ_t, or δ_{t−1} then δ_t) into `s.state_value`, `s.state_jac`.
fn state_residual(
    model: &crate::model::Model,
    h: f64,
    q: &[f64],
    target: &StateTarget,
    velocity: bool,
    s: &mut Scratch,
) {
    let nq = model.nq();
    let (residual, first) = if velocity {
        (targets::velocity(target), target.knot - 1)
    } else {
        (targets::configuration(target), target.knot)
    };
    let window = &q[first * nq..(target.knot + 1) * nq];
    let mut at = Knots::unchecked(model, h, first, window, &mut s.ws);
    residual.evaluate(&mut at, &mut s.state_value, Some(&mut s.state_jac));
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
