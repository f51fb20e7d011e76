//! Residuals of a contact-invariant problem and their Gauss-Newton normal matrix (its storage
//! and the variable layout are in `eval/layout.rs`).
//!
//! # Variables and blocks
//!
//! x holds every knot's configuration q_t (nq numbers, MuJoCo's qpos) and, per contact phase of
//! `P = phase_knots` knots, one logit s per site, with activity `c = 1 / (1 + e^{−s})` (so c
//! stays in (0, 1) without constraints). The variables are each knot's tangent increment δ_t
//! (nv numbers; `q_t ⊕ δ_t`, [`crate::dynamics::configuration`]) and the logits: block b of the
//! normal matrix is the P knots `bP .. bP + P − 1` followed by phase b's logits, `n = P nv + K`
//! variables ([`VariableLayout`]; for hinge and slide models δ is the change of q). Every residual reads at most three consecutive
//! knots and the logits of one phase (or of two neighbouring phases), and P ≥ 2, so it touches
//! at most two neighbouring blocks: the normal matrix is block tridiagonal — the plain problem's
//! knot pairing, with the contact phase riding along. Knots past T in the last block are
//! padding, held fixed like pinned knots.
//!
//! # Residuals (cost = their sum of squares)
//!
//! - dynamics consistency, t = 1..T−1: `√w_phys ρ*_t`, the inner solve's residual
//!   ([`super::inner`]): unexplained force, `√w(c) f`, `√R u`;
//! - contact consistency, per site: `√(w_d c) p_z` (t = 0..T) and `√(w_s c) ṗ_x`, `√(w_s c) ṗ_y`
//!   (t = 1..T, the backward difference; no y row for planar models):
//!   `c (w_d d² + w_s |ṗ_tangential|²)`, the term with weights;
//! - non-penetration `√w_pen min(p_z, 0)` for every site at every knot, whatever c;
//! - joint limits `√w_lim (q − clamp(q, lo, hi))` (hinges and slides);
//! - the plain problem's configuration, velocity and site targets;
//! - activity smoothness between neighbouring phases, `√w_sm (c_b − c_{b−1})`.

use super::cone::Cone;
use super::inner::{bounded_least_squares_from, residual_jacobian, InnerError};
use super::{ContactProblem, Stage};
use crate::dynamics::configuration::{difference_jacobians, rotation_groups};
use crate::dynamics::site_hessian::site_hessian;
use crate::dynamics::unchecked::{
    forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives, site_jacobian,
    site_position,
};
use crate::dynamics::JointState;
use crate::dynamics::{Derivatives, Workspace};
use crate::eval::terms::{self, TermScratch};
use crate::residual::transcription::{
    collocation_jacobian, collocation_jacobian_on_manifold, knot_state_on_manifold,
};
use crate::residual::Knots;
use glam::DMat3;

mod layout;
pub use layout::{fixed_mask, Normal, VariableLayout};

/// The activity `c = 1 / (1 + e^{−s})`.
pub fn activity(s: f64) -> f64 {
    1.0 / (1.0 + (-s).exp())
}

/// Inverse of [`activity`], for c in (0, 1).
pub fn logit(c: f64) -> f64 {
    (c / (1.0 - c)).ln()
}

/// Weights of one continuation stage, resolved.
#[derive(Clone, Copy, Debug)]
pub struct StageWeights {
    /// w_phys ([`Stage::physics`]).
    pub physics: f64,
    /// Scale on the contact-consistency weights ([`Stage::consistency`]).
    pub consistency: f64,
}

impl From<&Stage> for StageWeights {
    fn from(s: &Stage) -> Self {
        StageWeights {
            physics: s.physics,
            consistency: s.consistency,
        }
    }
}

/// Force-regularization weight `w(c) = w_on e^{κ (1 − c)}` and `d√w/dc = −(κ/2) √w`.
///
/// Mordatch et al. use `k0 / (c² + k1)`, whose ratio w(0.1) / w(1) is at most 100: then a
/// site at c = 0.1–0.3 can still carry tens of newtons while off the ground, and the inner
/// solve prefers that to leaving force unexplained. The exponential keeps w(c)/w(1) =
/// e^{κ(1−c)} (5·10⁴ at c = 0.1 for κ = 12), so load sits only where c is near 1.
pub fn force_weight(c: f64, w_on: f64, steepness: f64) -> (f64, f64) {
    let w = w_on * (steepness * (1.0 - c)).exp();
    let sqrt_w = w.sqrt();
    (w, -0.5 * steepness * sqrt_w)
}

/// What the evaluation reports per knot besides the cost (for results and checks).
#[derive(Clone, Debug, Default)]
pub struct KnotReport {
    /// Per knot 1..T−1: controls (nu).
    pub u: Vec<f64>,
    /// Site forces, K × 3 (world x, y, z) per knot, N.
    pub force: Vec<f64>,
    /// Norm of the force the contacts leave unexplained, one per knot.
    pub unexplained: Vec<f64>,
}

/// Scratch for the evaluations of one contact problem. Besides buffers it keeps each knot's last
/// inner free set as the next solve's warm start, so the round-off of an evaluation (and which
/// of several equivalent edges a degenerate solve frees) depends on the evaluations before it.
pub struct Scratch {
    ws: Workspace,
    deriv: Derivatives,
    site_pos: Vec<[f64; 3]>,
    site_jac: Vec<f64>,
    jac_buf: Vec<f64>,
    hess: Vec<f64>,
    /// One residual's window: its configurations, their columns in x, and the term buffers.
    window_q: Vec<f64>,
    window_cols: Vec<usize>,
    terms: TermScratch,
    /// On the manifold: the rotation groups' first dofs and the difference blocks of the pairs
    /// (q_{t−1}, q_t) and (q_t, q_{t+1}).
    groups: Vec<usize>,
    before: Vec<[DMat3; 2]>,
    after: Vec<[DMat3; 2]>,
    next_v: Vec<f64>,
    /// The friction cone's edges and regularization rows.
    cone: Cone,
    /// How the inner problem's reduced rows map to the full residual ([`RowMap`]).
    rows: RowMap,
    /// Per knot, the free set of its last inner solve: the next solve's warm start.
    free_sets: Vec<Vec<bool>>,
}

impl Scratch {
    /// Buffers sized for `cp`.
    pub fn new(cp: &ContactProblem) -> Self {
        let model = &cp.problem.model;
        let (nv, k, t) = (model.nv(), cp.contact.sites.len(), cp.problem.horizon);
        Scratch {
            ws: Workspace::new(model),
            deriv: Derivatives::new(nv),
            site_pos: vec![[0.0; 3]; (t + 1) * k],
            site_jac: vec![0.0; (t + 1) * k * 3 * nv],
            jac_buf: vec![0.0; 3 * nv],
            hess: vec![0.0; k * 3 * nv * nv],
            window_q: Vec::new(),
            window_cols: Vec::new(),
            terms: TermScratch::default(),
            groups: rotation_groups(model),
            before: Vec::new(),
            after: Vec::new(),
            next_v: vec![0.0; nv],
            cone: Cone::new(model, cp.contact.friction, cp.contact.cone_edges),
            rows: RowMap::of(cp),
            free_sets: vec![Vec::new(); t + 1],
        }
    }
}

/// Why an evaluation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// The inner force solve failed at a knot.
    #[error("knot {knot}: {source}")]
    Inner {
        /// The knot t.
        knot: usize,
        /// Why the inner solve failed.
        source: InnerError,
    },
    /// The cost came out NaN or infinite.
    #[error("the cost is not finite")]
    NonFinite,
}

/// One knot's inner least-squares problem in the edge weights alone,
/// `min |b − A α|², α ≥ 0` ([`super::inner`]), with the controls eliminated in closed form:
/// the matrix (`m × ncol`, row-major), the right-hand side, the row scales σ, `d√w(c)/ds` per
/// site, and the cone it was built with.
///
/// A motor acts on one dof (`Problem::validate`), so for the joint force left after the
/// contacts, `s_j = τ_j − (Jᵀ f)_j`, the controls on dof j solve
/// `min_u (s_j − Σ_a g_a u_a)² + Σ_a R_a u_a²` in closed form: the unexplained force is
/// `σ_j² s_j` and `u_a = (g_a / R_a) σ_j² s_j`, with `σ_j = (1 + Σ_a g_a² / R_a)^(−1/2)` (1 on
/// unactuated dofs), and the two rows' squares sum to `(σ_j s_j)²`. So the inner problem is the
/// dof rows scaled by σ and the force rows, in α alone; the full residual
/// `[unexplained; √w(c) L α; √R u]` is this one's dof rows scaled by σ (and by `g_a/√R_a σ_j` for
/// the effort rows), with the same sum of squares and, since that map C has `CᵀC = I`, the same
/// Gauss-Newton matrix.
struct InnerProblem {
    a: Vec<f64>,
    b: Vec<f64>,
    m: usize,
    ncol: usize,
    dsqrtw: Vec<f64>,
}

impl InnerProblem {
    /// The problem of knot t with joint forces `tau`, the site Jacobians of `site_jac` (all
    /// knots, [`site_pass`]), `cone` and the dof rows' scales `sigma` ([`RowMap`]).
    #[allow(clippy::too_many_arguments)]
    fn new(
        cp: &ContactProblem,
        layout: &VariableLayout,
        x: &[f64],
        t: usize,
        cone: &Cone,
        sigma: &[f64],
        site_jac: &[f64],
        tau: &[f64],
    ) -> InnerProblem {
        let model = &cp.problem.model;
        let spec = &cp.contact;
        let (nv, kk) = (model.nv(), spec.sites.len());
        let (ne, nr) = (cone.edges.len(), cone.rows_per_site());
        let m = nv + nr * kk;
        let ncol = ne * kk;
        let mut a = vec![0.0; m * ncol];
        let b: Vec<f64> = (0..m)
            .map(|j| if j < nv { sigma[j] * tau[j] } else { 0.0 })
            .collect();
        let mut dsqrtw = vec![0.0; kk];
        let jac_t = t * kk * 3 * nv;
        for k in 0..kk {
            let c = activity(x[layout.s(layout.phase(t), k)]);
            let (w, ds) = force_weight(c, spec.force_weight, spec.force_steepness);
            dsqrtw[k] = ds * c * (1.0 - c);
            let jac = &site_jac[jac_t + k * 3 * nv..jac_t + (k + 1) * 3 * nv];
            for (e, edge) in cone.edges.iter().enumerate() {
                let col = ne * k + e;
                for j in 0..nv {
                    a[j * ncol + col] = sigma[j]
                        * (0..3)
                            .filter(|&d| edge[d] != 0.0)
                            .map(|d| edge[d] * jac[d * nv + j])
                            .sum::<f64>();
                }
                for (r, row) in cone.rows.iter().enumerate() {
                    a[(nv + nr * k + r) * ncol + col] = -w.sqrt() * row[e];
                }
            }
        }
        InnerProblem {
            a,
            b,
            m,
            ncol,
            dsqrtw,
        }
    }
}

/// How the reduced rows of [`InnerProblem`] map to the full residual
/// `[unexplained (nv); force rows; √R u (nu)]`: dof row j times `σ_j`, force rows as they are,
/// effort row a the reduced row of its dof times `g_a σ_j / √R_a`. Fixed for a problem, so
/// [`Scratch`] holds it.
struct RowMap {
    /// `σ_j = (1 + Σ_{motors a on dof j} g_a² / R_a)^(−1/2)` per dof.
    sigma: Vec<f64>,
    /// Per motor: its dof and `g_a σ_j / √R_a`.
    effort: Vec<(usize, f64)>,
}

impl RowMap {
    fn of(cp: &ContactProblem) -> RowMap {
        let model = &cp.problem.model;
        let mut sum = vec![1.0; model.nv()];
        // Validated problems have motors on single dofs (`Problem::validate`).
        let dofs = model.motor_dofs().unwrap_or_default();
        for ((ai, act), &dof) in model.actuators.iter().enumerate().zip(&dofs) {
            sum[dof] += act.gear * act.gear / cp.problem.effort[ai];
        }
        let sigma: Vec<f64> = sum.into_iter().map(|s| 1.0 / s.sqrt()).collect();
        let effort = model
            .actuators
            .iter()
            .enumerate()
            .zip(&dofs)
            .map(|((ai, act), &dof)| (dof, act.gear * sigma[dof] / cp.problem.effort[ai].sqrt()))
            .collect();
        RowMap { sigma, effort }
    }

    /// The full rows (a residual, or a Jacobian of `cols` columns a row) from the reduced ones.
    fn full(&self, reduced: &[f64], cols: usize) -> Vec<f64> {
        let nv = self.sigma.len();
        let m_red = reduced.len() / cols;
        let mut out = Vec::with_capacity((m_red + self.effort.len()) * cols);
        for r in 0..m_red {
            let scale = if r < nv { self.sigma[r] } else { 1.0 };
            out.extend(reduced[r * cols..(r + 1) * cols].iter().map(|v| scale * v));
        }
        for &(dof, scale) in &self.effort {
            out.extend(
                reduced[dof * cols..(dof + 1) * cols]
                    .iter()
                    .map(|v| scale * v),
            );
        }
        out
    }
}

/// One knot's inner solve ([`dynamics_knot`]): the full residual ρ* (`[unexplained (nv);
/// force rows; √R u (nu)]`), the forces and controls, and — for [`evaluate`] — the reduced
/// residual of the inner problem in the edge weights alone (the controls eliminated in closed
/// form, see `InnerProblem` in the source) with its Jacobian, which has the full one's sum of squares and
/// Gauss-Newton matrix in nu fewer rows.
pub struct KnotSolution {
    /// ρ*, `m = nv + L K + nu` rows.
    pub residual: Vec<f64>,
    /// Site forces, K × (x, y, z), N.
    pub force: Vec<f64>,
    /// Controls, nu.
    pub u: Vec<f64>,
    reduced: Vec<f64>,
    jacobian: Option<Vec<f64>>,
}

impl KnotSolution {
    /// `(ρ*, its Jacobian when derivatives were asked for (m × (3 nv + K), row-major), forces,
    /// controls)`, with the Jacobian of the full residual.
    #[allow(clippy::type_complexity)]
    pub fn into_parts(
        self,
        cp: &ContactProblem,
    ) -> (Vec<f64>, Option<Vec<f64>>, Vec<f64>, Vec<f64>) {
        let nx = 3 * cp.problem.model.nv() + cp.contact.sites.len();
        let jac = self.jacobian.map(|j| RowMap::of(cp).full(&j, nx));
        (self.residual, jac, self.force, self.u)
    }
}

/// The inner solve of knot t (1 ≤ t ≤ T−1), after [`evaluate`] (or [`site_pass`]) has filled
/// the site data of `scratch` at x: ρ* (`m = nv + L K + nu` rows: unexplained force, `√w(c) f`,
/// `√R u`; L is the cone's regularization rows per site, [`Cone::rows`]), the forces
/// (K × (x, y, z)) and the controls, and when `derivatives` the Jacobian over
/// `[δ_{t−1}, δ_t, δ_{t+1}, s_phase(t)]` ([`KnotSolution::into_parts`]).
///
/// Velocity and acceleration come from the transcription: the finite differences of q for
/// hinge and slide models, `v_t = (q_t ⊖ q_{t−1})/h`, `a_t = (v_{t+1} − v_t)/h` on the
/// manifold otherwise (the same numbers up to round-off for hinges and slides; the scalar form
/// keeps the fixed-base path's numbers). The inverse dynamics include tendon and fluid forces.
pub fn dynamics_knot(
    cp: &ContactProblem,
    layout: &VariableLayout,
    x: &[f64],
    t: usize,
    scratch: &mut Scratch,
    derivatives: bool,
) -> Result<KnotSolution, InnerError> {
    let model = &cp.problem.model;
    let spec = &cp.contact;
    let (nv, nu, kk) = (model.nv(), model.nu(), spec.sites.len());
    let h = cp.problem.timestep;
    let (q0, q1, q2) = (
        layout.configuration(x, t - 1),
        layout.configuration(x, t),
        layout.configuration(x, t + 1),
    );
    let scalar = model.is_scalar();
    let (mut v, mut a) = (vec![0.0; nv], vec![0.0; nv]);
    if scalar {
        for i in 0..nv {
            v[i] = (q1[i] - q0[i]) / h;
            a[i] = (q2[i] - 2.0 * q1[i] + q0[i]) / (h * h);
        }
    } else {
        scratch.window_q.clear();
        for q in [q0, q1, q2] {
            scratch.window_q.extend_from_slice(q);
        }
        knot_state_on_manifold(
            model,
            &scratch.window_q,
            1,
            h,
            &mut v,
            &mut a,
            &mut scratch.next_v,
        );
    }
    let mut tau = vec![0.0; nv];
    let state = JointState::new(q1, &v, &a);
    if derivatives {
        inverse_dynamics_derivatives(model, &mut scratch.ws, state, &mut scratch.deriv);
        tau.copy_from_slice(&scratch.deriv.tau);
    } else {
        inverse_dynamics(model, &mut scratch.ws, state, &mut tau);
    }
    // ws now holds the kinematics at q_t. A singular inner problem (round-off freeing a fourth
    // edge of a pyramid) is solved again with the edges regularized (`cone` module docs).
    let sigma = &scratch.rows.sigma;
    let mut inner = InnerProblem::new(
        cp,
        layout,
        x,
        t,
        &scratch.cone,
        sigma,
        &scratch.site_jac,
        &tau,
    );
    let regularized;
    let warm = scratch.free_sets.get(t).map(Vec::as_slice);
    let solved = bounded_least_squares_from(&inner.a, &inner.b, inner.m, inner.ncol, 0, warm);
    let (sol, cone) = match solved {
        Err(InnerError::Singular) if !scratch.cone.planar => {
            regularized = scratch.cone.regularized();
            inner = InnerProblem::new(
                cp,
                layout,
                x,
                t,
                &regularized,
                sigma,
                &scratch.site_jac,
                &tau,
            );
            let sol = bounded_least_squares_from(&inner.a, &inner.b, inner.m, inner.ncol, 0, None)?;
            (sol, &regularized)
        }
        other => (other?, &scratch.cone),
    };
    // The next solve of this knot starts from this free set, except after a regularized one:
    // that problem may free more edges than a site has directions, which the plain one cannot
    // factor.
    if let Some(slot) = scratch.free_sets.get_mut(t) {
        if std::ptr::eq(cone, &scratch.cone) {
            slot.clone_from(&sol.free);
        } else {
            slot.clear();
        }
    }
    let InnerProblem {
        a: amat,
        m,
        ncol,
        dsqrtw,
        ..
    } = inner;
    let (ne, nr) = (cone.edges.len(), cone.rows_per_site());
    let residual = scratch.rows.full(&sol.residual, 1);
    let u: Vec<f64> = (0..nu)
        .map(|a| residual[nv + nr * kk + a] / cp.problem.effort[a].sqrt())
        .collect();
    let mut force = vec![0.0; 3 * kk];
    for k in 0..kk {
        for (e, edge) in cone.edges.iter().enumerate() {
            let alpha = sol.z[ne * k + e];
            for d in 0..3 {
                force[3 * k + d] += alpha * edge[d];
            }
        }
    }
    if !derivatives {
        return Ok(KnotSolution {
            residual,
            reduced: sol.residual,
            jacobian: None,
            force,
            u,
        });
    }
    // G = ∂ρ/∂x at fixed z, x = [q_{t−1}, q_t, q_{t+1}, s_phase(t)].
    let nx = 3 * nv + kk;
    let d = &scratch.deriv;
    let mut g = vec![0.0; m * nx];
    if scalar {
        collocation_jacobian(d, h, nx, &mut g);
    } else {
        difference_jacobians(model, q0, q1, &mut scratch.before);
        difference_jacobians(model, q1, q2, &mut scratch.after);
        collocation_jacobian_on_manifold(
            d,
            h,
            &scratch.groups,
            &scratch.before,
            &scratch.after,
            nx,
            &mut g,
        );
    }
    // − ∂(Jᵀ f)/∂δ_t and dA_Fᵀ ρ (site_hessian: the Jacobian's derivative along δ_t).
    let dims: Vec<usize> = (0..3)
        .filter(|&d| cone.edges.iter().any(|e| e[d] != 0.0))
        .collect();
    let mut dmat = vec![0.0; ncol * nx];
    let mut pulled = vec![0.0; 3 * nv];
    for (k, &site) in spec.sites.iter().enumerate() {
        let hk = &mut scratch.hess[k * 3 * nv * nv..(k + 1) * 3 * nv * nv];
        site_hessian(model, &scratch.ws, site, hk);
        let f = &force[3 * k..3 * k + 3];
        for &dd in dims.iter().filter(|&&dd| f[dd] != 0.0) {
            for j in 0..nv {
                let hj = &hk[(dd * nv + j) * nv..(dd * nv + j + 1) * nv];
                for (x, h) in g[j * nx + nv..j * nx + 2 * nv].iter_mut().zip(hj) {
                    *x -= f[dd] * h;
                }
            }
        }
        // ρ's regularization rows of site k, and Lα (the rows' values at the solution).
        // dA_colᵀ ρ along δ_t: Σ_j σ_j ρ_j Σ_d edge_d ∂J_dj/∂δ_t, with the sum over j taken
        // once per direction d (`pulled`), not once per edge.
        let reg = nv + nr * k;
        // pulled[d nv + i] = Σ_j σ_j ρ_j ∂J_dj/∂δ_t,i (J the site's Jacobian, d its direction).
        pulled.fill(0.0);
        for &dd in &dims {
            let row = &mut pulled[dd * nv..(dd + 1) * nv];
            for j in 0..nv {
                let weight = sigma[j] * sol.residual[j];
                if weight == 0.0 {
                    continue;
                }
                let hj = &hk[(dd * nv + j) * nv..(dd * nv + j + 1) * nv];
                for (p, h) in row.iter_mut().zip(hj) {
                    *p += weight * h;
                }
            }
        }
        for (e, edge) in cone.edges.iter().enumerate() {
            let col = ne * k + e;
            for i in 0..nv {
                dmat[col * nx + nv + i] =
                    dims.iter().map(|&dd| edge[dd] * pulled[dd * nv + i]).sum();
            }
            dmat[col * nx + 3 * nv + k] = -dsqrtw[k]
                * cone
                    .rows
                    .iter()
                    .enumerate()
                    .map(|(r, row)| row[e] * sol.residual[reg + r])
                    .sum::<f64>();
        }
        for (r, row) in cone.rows.iter().enumerate() {
            let l_alpha: f64 = (0..ne).map(|e| row[e] * sol.z[ne * k + e]).sum();
            g[(reg + r) * nx + 3 * nv + k] = dsqrtw[k] * l_alpha;
        }
    }
    // The dof rows of G so far are ∂(τ − Jᵀ f)/∂x; the reduced problem's are σ times that.
    for (j, &sj) in sigma.iter().enumerate() {
        for v in &mut g[j * nx..(j + 1) * nx] {
            *v *= sj;
        }
    }
    let jac = residual_jacobian(&amat, m, ncol, &sol, &g, &dmat, nx)?;
    Ok(KnotSolution {
        residual,
        reduced: sol.residual,
        jacobian: Some(jac),
        force,
        u,
    })
}

/// Site positions and Jacobians at every knot of x, into `scratch` (the first pass of
/// [`evaluate`]; [`dynamics_knot`] reads them).
pub fn site_pass(cp: &ContactProblem, layout: &VariableLayout, x: &[f64], scratch: &mut Scratch) {
    let model = &cp.problem.model;
    let (nv, kk) = (model.nv(), cp.contact.sites.len());
    for t in 0..=cp.problem.horizon {
        let q = layout.configuration(x, t);
        forward_kinematics(model, &mut scratch.ws, q);
        for (k, &site) in cp.contact.sites.iter().enumerate() {
            let p = site_position(model, &scratch.ws, site);
            scratch.site_pos[t * kk + k] = [p.x, p.y, p.z];
            site_jacobian(model, &scratch.ws, site, &mut scratch.jac_buf);
            let at = (t * kk + k) * 3 * nv;
            scratch.site_jac[at..at + 3 * nv].copy_from_slice(&scratch.jac_buf);
        }
    }
}

/// Evaluates the cost at x; with `normal`, also assembles JᵀJ and Jᵀr (fixed variables
/// excluded); with `report`, records the per-knot inner solutions.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
pub fn evaluate(
    cp: &ContactProblem,
    layout: &VariableLayout,
    x: &[f64],
    weights: StageWeights,
    fixed: &[bool],
    scratch: &mut Scratch,
    mut normal: Option<&mut Normal>,
    mut report: Option<&mut KnotReport>,
) -> Result<f64, EvalError> {
    let model = &cp.problem.model;
    let spec = &cp.contact;
    let (nv, kk, big_t) = (model.nv(), spec.sites.len(), cp.problem.horizon);
    let h = cp.problem.timestep;
    let want = normal.is_some();
    if let Some(n) = normal.as_deref_mut() {
        n.clear();
    }
    if let Some(r) = report.as_deref_mut() {
        *r = KnotReport::default();
    }
    let mut cost = 0.0;
    site_pass(cp, layout, x, scratch);
    let add = |normal: &mut Option<&mut Normal>, cols: &[usize], jac: &[f64], r: &[f64]| {
        if let Some(n) = normal.as_deref_mut() {
            n.add(cols, jac, r, fixed);
        }
    };
    // Dynamics consistency.
    let sw = weights.physics.sqrt();
    for t in 1..big_t {
        let knot = dynamics_knot(cp, layout, x, t, scratch, want)
            .map_err(|source| EvalError::Inner { knot: t, source })?;
        // The reduced residual has the full one's sum of squares and Gauss-Newton matrix
        // ([`InnerProblem`]) in nu fewer rows.
        let rho = &knot.reduced;
        cost += weights.physics * rho.iter().map(|r| r * r).sum::<f64>();
        if let Some(rep) = report.as_deref_mut() {
            rep.u.extend_from_slice(&knot.u);
            rep.force.extend_from_slice(&knot.force);
            rep.unexplained.push(
                knot.residual[..nv]
                    .iter()
                    .map(|r| r * r)
                    .sum::<f64>()
                    .sqrt(),
            );
        }
        if let Some(jac) = &knot.jacobian {
            let mut cols = Vec::with_capacity(3 * nv + kk);
            for tt in [t - 1, t, t + 1] {
                cols.extend(layout.dq(tt)..layout.dq(tt) + nv);
            }
            cols.extend((0..kk).map(|k| layout.ds(layout.phase(t), k)));
            let r: Vec<f64> = rho.iter().map(|r| r * sw).collect();
            let jac: Vec<f64> = jac.iter().map(|j| j * sw).collect();
            add(&mut normal, &cols, &jac, &r);
        }
    }
    // Contact consistency and non-penetration.
    let (wd, wsl) = (
        spec.distance_weight * weights.consistency,
        spec.slip_weight * weights.consistency,
    );
    let mut cols = Vec::with_capacity(2 * nv + 1);
    let mut jac = Vec::with_capacity(2 * nv + 1);
    for t in 0..=big_t {
        for k in 0..kk {
            let si = layout.ds(layout.phase(t), k);
            let c = activity(x[layout.s(layout.phase(t), k)]);
            let dc = c * (1.0 - c);
            let sqrt_c = c.sqrt();
            let dsqrt_c = 0.5 * dc / sqrt_c.max(1e-300);
            let at = (t * kk + k) * 3 * nv;
            let pz = scratch.site_pos[t * kk + k][2];
            // distance
            let r = (wd).sqrt() * sqrt_c * pz;
            cost += r * r;
            if want {
                cols.clear();
                jac.clear();
                cols.extend(layout.dq(t)..layout.dq(t) + nv);
                cols.push(si);
                for i in 0..nv {
                    jac.push(wd.sqrt() * sqrt_c * scratch.site_jac[at + 2 * nv + i]);
                }
                jac.push(wd.sqrt() * dsqrt_c * pz);
                add(&mut normal, &cols, &jac, &[r]);
            }
            // penetration
            if pz < 0.0 {
                let wp = spec.penetration_weight.sqrt();
                let r = wp * pz;
                cost += r * r;
                if want {
                    cols.clear();
                    jac.clear();
                    cols.extend(layout.dq(t)..layout.dq(t) + nv);
                    for i in 0..nv {
                        jac.push(wp * scratch.site_jac[at + 2 * nv + i]);
                    }
                    add(&mut normal, &cols, &jac, &[r]);
                }
            }
            // slip: x, and y unless the model is planar (its sites never move in y)
            if t >= 1 {
                let prev = ((t - 1) * kk + k) * 3 * nv;
                let dims: &[usize] = if scratch.cone.planar { &[0] } else { &[0, 1] };
                for &d in dims {
                    let vd = (scratch.site_pos[t * kk + k][d]
                        - scratch.site_pos[(t - 1) * kk + k][d])
                        / h;
                    let r = wsl.sqrt() * sqrt_c * vd;
                    cost += r * r;
                    if want {
                        cols.clear();
                        jac.clear();
                        cols.extend(layout.dq(t - 1)..layout.dq(t - 1) + nv);
                        cols.extend(layout.dq(t)..layout.dq(t) + nv);
                        cols.push(si);
                        let f = wsl.sqrt() * sqrt_c / h;
                        for i in 0..nv {
                            jac.push(-f * scratch.site_jac[prev + d * nv + i]);
                        }
                        for i in 0..nv {
                            jac.push(f * scratch.site_jac[at + d * nv + i]);
                        }
                        jac.push(wsl.sqrt() * dsqrt_c * vd);
                        add(&mut normal, &cols, &jac, &[r]);
                    }
                }
            }
        }
    }
    // Joint limits (hinges and slides: `ContactProblem::validate` refuses others).
    let wl = spec.limit_weight.sqrt();
    let (qpos, dofs) = (model.qpos_addresses(), model.dof_addresses());
    for t in 0..=big_t {
        let q = layout.configuration(x, t);
        for lim in &spec.limits {
            let v = q[qpos[lim.joint]];
            let excess = if v > lim.upper {
                v - lim.upper
            } else if v < lim.lower {
                v - lim.lower
            } else {
                continue;
            };
            let r = wl * excess;
            cost += r * r;
            add(&mut normal, &[layout.dq(t) + dofs[lim.joint]], &[wl], &[r]);
        }
    }
    // The plain problem's targets and residuals, through the residual trait: each window's
    // configurations gathered from x, its Jacobian columns mapped to x's.
    let p = &cp.problem;
    let mut failed = false;
    p.for_each_residual(|residual| {
        let w = residual.window();
        scratch.window_q.clear();
        scratch.window_cols.clear();
        for t in w.first..w.first + w.knots {
            scratch
                .window_q
                .extend_from_slice(layout.configuration(x, t));
            scratch.window_cols.extend(layout.dq(t)..layout.dq(t) + nv);
        }
        let mut at = Knots::unchecked(model, h, w.first, &scratch.window_q, &mut scratch.ws);
        if want {
            // The contacts' own assembly forms JᵀJ: the value and Jacobian are all it needs.
            let (c, r, jac) = terms::value_and_jacobian(residual, &mut at, &mut scratch.terms);
            cost += c;
            add(&mut normal, &scratch.window_cols, jac, r);
        } else {
            cost += terms::value(residual, &mut at, &mut scratch.terms);
        }
        failed |= !cost.is_finite();
    });
    if failed {
        return Err(EvalError::NonFinite);
    }
    // Activity smoothness between phases.
    let wsm = spec.activity_smoothness.sqrt();
    if wsm > 0.0 {
        for b in 1..layout.blocks {
            for k in 0..kk {
                let (ca, cb) = (activity(x[layout.s(b - 1, k)]), activity(x[layout.s(b, k)]));
                let r = wsm * (cb - ca);
                cost += r * r;
                add(
                    &mut normal,
                    &[layout.ds(b - 1, k), layout.ds(b, k)],
                    &[-wsm * ca * (1.0 - ca), wsm * cb * (1.0 - cb)],
                    &[r],
                );
            }
        }
    }
    if let Some(n) = normal {
        let nb = n.n;
        for (i, &f) in fixed.iter().enumerate() {
            if f {
                let (b, r) = (i / nb, i % nb);
                n.diagonal[b * nb * nb + r + r * nb] = 1.0;
                n.gradient[i] = 0.0;
            }
        }
    }
    if !cost.is_finite() {
        return Err(EvalError::NonFinite);
    }
    Ok(cost)
}
