//! Local feedback gains of an optimized trajectory: how the optimal control at knot t changes
//! when the state at knot t is perturbed.
//!
//! The state at knot t is x_t = (q_t, v_t) with v_t = (q_t − q_{t−1}) / h, so perturbing it
//! perturbs the pinned pair (q_{t−1}, q_t) = (q − h v, q). With that pair fixed, knots before
//! t − 1 and after t decouple (every residual spans three neighbouring knots), and the rest of
//! the optimal trajectory z = (q_{t+1}, …, q_T) solves the tail problem. Its first-order
//! sensitivity comes from the KKT system of the tail at the optimum,
//!
//! ```text
//!     [ H_zz  C_zᵀ ] [dz]     [ H_zp ]
//!     [ C_z    0   ] [dλ] = − [ C_p  ] dp,     dp = (dq_{t−1}, dq_t)
//! ```
//!
//! with H the Hessian of the Lagrangian `½ Σ r_soft² + λᵀc` (Gauss-Newton JᵀJ plus the residual
//! and multiplier curvature Σ r ∇²r + Σ λ ∇²c, the evaluator's Newton bands) and C the Jacobian
//! of the hard dynamics rows. The gains take a bare trajectory (a re-solved tail, a stored plan),
//! so the multipliers are recovered from stationarity, `λ = argmin |g_F + C_Fᵀ λ|` over the free
//! knots F (g = Jᵀr of the soft terms); the residual of that fit is reported and is ~1e-9 of |g|
//! at a converged solution, and the fit agrees with the solver's
//! [`crate::solver::Solution::dynamics_multipliers`] (`tests/policy.rs`).
//!
//! The KKT matrix is ordered by stages y_j = (q_j, λ_{j−1}) (λ_{j−1} belongs to the dynamics
//! rows of knot j − 1, which span q_{j−2}, q_{j−1}, q_j), which makes it block-pentadiagonal
//! with (nq + m)-square blocks (m unactuated joints): symmetric, indefinite, but with invertible
//! pivots at a strict local optimum (the dynamics rows are full rank in q_{j}, through M/h²).
//! One backward block elimination (LU-type pivots, partial pivoting inside the small blocks)
//! gives every t at once, as a Riccati recursion does: after eliminating stages T..t+2 the row
//! of stage t+1 reads `S_{t+1,t+1} dy_{t+1} = −S_{t+1,t} dy_t − S_{t+1,t−1} dy_{t−1}` with only
//! the q parts of y_t, y_{t−1} perturbed (λ_{t−1} belongs to a constant row once the pair is
//! pinned, and no tail stage couples to it, so it gets no fill), so `dq_{t+1} = G_t dq_t +
//! G'_t dq_{t−1}`, and then stage t+1 is eliminated. (A penalty form `H + ρCᵀC` would keep the
//! matrix definite, but a ρ large enough to be accurate makes this recursion cancel
//! catastrophically; the exact KKT recursion has no such scale.) The control
//! u_t = B⁺ ID(q_t, v_t, a_t) depends on (q_{t−1}, q_t, q_{t+1}) through the collocation chain
//! rule `∂tau/∂q_{t−1} = −Dv/h + M/h²`, `∂tau/∂q_t = Dq + Dv/h − 2M/h²`, `∂tau/∂q_{t+1} = M/h²`:
//!
//! ```text
//!     du_t = (U_{t−1} + U_{t+1} G'_t) dq_{t−1} + (U_t + U_{t+1} G_t) dq_t
//!     K_q  = U_{t−1} + U_{t+1} G'_t + U_t + U_{t+1} G_t,     K_v = −h (U_{t−1} + U_{t+1} G'_t)
//! ```
//!
//! On the configuration manifold (ball and free joints) every dq above is a tangent increment
//! δ (nv numbers, q ⊕ δ), the windows are `collocation_jacobian_on_manifold`'s and the
//! Hessian comes from differences of the Lagrangian's gradient along retracted directions
//! (`hessian::on_manifold`: the Newton bands lack the targets' curvature there), all with
//! respect to those increments. The state error is a
//! tangent vector too, (e_q, e_v) = (q ⊖ q_ref, v − v_ref), so K_t is nu × 2nv. With the
//! difference blocks A = ∂(q_t ⊖ q_{t−1})/∂δ_{t−1} and B = ∂(q_t ⊖ q_{t−1})/∂δ_t of
//! [`crate::dynamics::configuration::difference_jacobians`], h e_v = A δ_{t−1} + B e_q, so
//! δ_{t−1} = A⁻¹ (h e_v − B e_q) and, with P = U_{t−1} + U_{t+1} G'_t and
//! C = U_t + U_{t+1} G_t,
//!
//! ```text
//!     K_q = C − P A⁻¹ B,     K_v = h P A⁻¹
//! ```
//!
//! which is the formula above where A = −1 and B = 1 (hinges, slides, a free joint's position).
//! The inverse dynamics are the unchecked ones, with tendon passive forces and fluid forces.
//!
//! Pins are supported at knots 0 and 1 only (the initial state, as policy problems have).
//! Hard control bounds are not supported
//! (an active bound would fix its control; use soft bounds). `tests/policy.rs` (and
//! `tests/policy_manifold.rs` on the falling cat and on a tendon-and-fluid arm) checks K against
//! central differences of re-solved tail problems ([`tail_problem`]).

// Index loops over rows and columns read like the formulas.
#![allow(clippy::needless_range_loop)]

mod hessian;

use super::PolicyError;
use crate::dynamics::configuration::{difference_jacobians, rotation_groups};
use crate::dynamics::unchecked::inverse_dynamics_derivatives;
use crate::dynamics::JointState;
use crate::dynamics::{Derivatives, Workspace};
use crate::eval::cpu::{evaluate_instance, Scratch};
use crate::eval::{Bands, Evaluation, Layout, Multipliers};
use crate::linalg::dense::{cholesky_in_place, cholesky_solve};
use crate::problem::transcription::{collocation_jacobian, knot_state, knot_state_on_manifold};
use crate::problem::{Enforcement, Pin, Problem, StateTarget};
use crate::residual::transcription::collocation_jacobian_on_manifold;
use glam::DVec3;

/// Feedback gains of one trajectory, K_t = ∂u_t/∂(q_t, v_t) for knots t = 1..T−1, with
/// respect to the state's tangent increments (q ⊕ e_q, v + e_v): u ≈ u_t + K_t (q ⊖ q_t, v − v_t).
#[derive(Clone, Debug, PartialEq)]
pub struct FeedbackGains {
    /// Controls per knot (the rows of each K_t).
    pub nu: usize,
    /// 2·nv: the columns are (e_q, e_v) (2·nq on hinge and slide models, where nv = nq).
    pub nx: usize,
    /// (T−1) × nu × 2nv, row-major per knot.
    pub values: Vec<f64>,
    /// |g_F + C_Fᵀλ|_∞ / |g_F|_∞ of the multiplier fit (small at a converged solution).
    pub stationarity: f64,
    /// The fitted multipliers λ of the hard dynamics rows, laid out and signed as
    /// [`crate::solver::Solution::dynamics_multipliers`]; empty without such rows.
    pub multipliers: Vec<f64>,
}

impl FeedbackGains {
    /// K_t (nu × 2nv row-major), t in 1..T−1.
    pub fn at(&self, t: usize) -> &[f64] {
        let len = self.nu * self.nx;
        &self.values[(t - 1) * len..t * len]
    }
}

/// n × n row-major helpers.
fn mat_mul(a: &[f64], b: &[f64], n: usize, out: &mut [f64]) {
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = (0..n).map(|k| a[i * n + k] * b[k * n + j]).sum();
        }
    }
}

/// out −= aᵀ b.
fn sub_transpose_mul(a: &[f64], b: &[f64], n: usize, out: &mut [f64]) {
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] -= (0..n).map(|k| a[k * n + i] * b[k * n + j]).sum::<f64>();
        }
    }
}

/// Inverse by Gauss-Jordan with partial pivoting; None when singular.
fn invert(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut m = a.to_vec();
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    let scale = a.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| m[x * n + c].abs().total_cmp(&m[y * n + c].abs()))?;
        let pivot = m[p * n + c].abs();
        if pivot.is_nan() || pivot <= 1e-14 * scale {
            return None;
        }
        for k in 0..n {
            m.swap(c * n + k, p * n + k);
            inv.swap(c * n + k, p * n + k);
        }
        let d = m[c * n + c];
        for k in 0..n {
            m[c * n + k] /= d;
            inv[c * n + k] /= d;
        }
        for r in 0..n {
            if r != c {
                let f = m[r * n + c];
                if f != 0.0 {
                    for k in 0..n {
                        m[r * n + k] -= f * m[c * n + k];
                        inv[r * n + k] -= f * inv[c * n + k];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// The gains of `problem` along its (converged) trajectory `q`, (T+1) × nq. Any model the
/// solver takes: ball and free joints (on the manifold), tendon forces, fluid forces.
///
/// # Example
///
/// ```
/// use dircol::model::mjcf;
/// use dircol::policy::gain::feedback_gains;
/// use dircol::problem::Problem;
///
/// // A point mass on a slide pulled to the origin: the optimal push opposes the displacement.
/// let xml = r#"<mujoco><option timestep="0.05"/><worldbody><body>
///     <joint name="x" type="slide" axis="1 0 0"/>
///     <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody>
///     <actuator><motor joint="x"/></actuator></mujoco>"#;
/// let model = mjcf::parse(xml).unwrap();
/// let mut problem = Problem::new(model.into(), 40).with_pin(0, vec![1.0]).with_pin(1, vec![1.0]);
/// for t in 2..=40 {
///     problem = problem.with_configuration_target(t, vec![0.0], vec![1.0]);
/// }
/// let solution = dircol::solver::solve(&problem);
/// let gains = feedback_gains(&problem, &solution.q).unwrap();
/// let k = gains.at(5); // [∂u/∂q, ∂u/∂v]
/// assert!(k[0] < 0.0 && k[1] < 0.0);
/// ```
pub fn feedback_gains(problem: &Problem, q: &[f64]) -> Result<FeedbackGains, PolicyError> {
    problem
        .validate()
        .map_err(|e| PolicyError::invalid("problem", e.to_string()))?;
    if matches!(&problem.control_bounds, Some(b) if b.enforcement == Enforcement::Hard) {
        return Err(PolicyError::invalid(
            "bounds",
            "feedback gains need soft control bounds or none (an active hard bound fixes its \
             control); set bounds.mode = { soft = ... } or bounds = false",
        ));
    }
    if let Some(pin) = problem.pins.iter().find(|p| p.knot > 1) {
        return Err(PolicyError::invalid(
            "pins",
            format!(
                "feedback gains support pins at knots 0 and 1 only (the initial state); knot {} \
                 is pinned",
                pin.knot
            ),
        ));
    }
    let model = &*problem.model;
    // n: tangent size (nv), the variables per knot; nq: numbers per knot of q.
    let (nq, n, t_max, h) = (model.nq(), model.nv(), problem.horizon, problem.timestep);
    if q.len() != (t_max + 1) * nq || q.iter().any(|x| !x.is_finite()) {
        return Err(PolicyError::invalid(
            "q",
            format!("need (T+1)·nq = {} finite values", (t_max + 1) * nq),
        ));
    }
    let scalar = model.is_scalar();
    // Difference blocks of every pair (q_{s−1}, q_s), s = 1..=T (s − 1 major, groups minor).
    let groups = rotation_groups(model);
    let ng = groups.len();
    let mut diff = Vec::with_capacity(t_max * ng);
    if !scalar {
        let mut blocks = Vec::new();
        for s in 1..=t_max {
            let (a, b) = (&q[(s - 1) * nq..s * nq], &q[s * nq..(s + 1) * nq]);
            difference_jacobians(model, a, b, &mut blocks);
            diff.extend_from_slice(&blocks);
        }
    }
    let pinned = Layout::new(problem).pinned;
    let mut free_problem = problem.clone();
    free_problem.pins.clear();
    let layout = Layout::new(&free_problem);
    let (nu, w3) = (layout.nu, 3 * n);
    let unactuated = if layout.hard_dynamics {
        layout.unactuated.clone()
    } else {
        Vec::new()
    };
    let m = unactuated.len();

    // Collocation windows ∂tau_t/∂(q_{t−1}, q_t, q_{t+1}), n × 3n per knot.
    let mut windows = vec![0.0; (t_max - 1) * n * w3];
    let (mut ws, mut d) = (Workspace::new(model), Derivatives::new(n));
    let (mut v, mut a, mut next) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for t in 1..t_max {
        if scalar {
            knot_state(q, n, t, h, &mut v, &mut a);
        } else {
            knot_state_on_manifold(model, q, t, h, &mut v, &mut a, &mut next);
        }
        inverse_dynamics_derivatives(
            model,
            &mut ws,
            JointState::new(&q[t * nq..(t + 1) * nq], &v, &a),
            &mut d,
        );
        let window = &mut windows[(t - 1) * n * w3..t * n * w3];
        if scalar {
            collocation_jacobian(&d, h, w3, window);
        } else {
            let (before, after) = (&diff[(t - 1) * ng..t * ng], &diff[t * ng..(t + 1) * ng]);
            collocation_jacobian_on_manifold(&d, h, &groups, before, after, w3, window);
        }
    }
    // Constraint row (t, r): windows[t][unactuated[r]], over knots t−1..t+1.
    let c_row = |t: usize, r: usize| {
        let j = unactuated[r];
        &windows[((t - 1) * n + j) * w3..((t - 1) * n + j + 1) * w3]
    };

    let mut scratch = Scratch::new(&free_problem);
    let mut eval = Evaluation::default();
    let mut bands = Bands::new(&layout);
    let rho_small = 1e-8;
    let mut mult = Multipliers {
        lambda: vec![0.0; layout.constraint_count()],
        rho: rho_small,
        bounds_active: true,
        sqp: false,
    };
    evaluate_instance(
        &free_problem,
        &layout,
        q,
        &mult,
        Some(&mut bands),
        false,
        &mut eval,
        &mut scratch,
    );
    let g = bands.gradient.clone();

    // Multipliers from stationarity: (C_F C_Fᵀ) λ = −C_F g_F.
    let rows = m * (t_max - 1);
    let mut stationarity = 0.0;
    let mut multipliers = Vec::new();
    if rows > 0 {
        let mut normal = vec![0.0; rows * rows];
        let mut rhs = vec![0.0; rows];
        for t in 1..t_max {
            for r in 0..m {
                let ca = c_row(t, r);
                let ia = (t - 1) * m + r;
                for (b, &kb) in [t - 1, t, t + 1].iter().enumerate() {
                    if !pinned[kb] {
                        for i in 0..n {
                            rhs[ia] -= ca[b * n + i] * g[kb * n + i];
                        }
                    }
                }
                for s in t.saturating_sub(2).max(1)..(t + 3).min(t_max) {
                    for r2 in 0..m {
                        let cb = c_row(s, r2);
                        let mut acc = 0.0;
                        for k in (t - 1).max(s - 1)..=(t + 1).min(s + 1) {
                            if pinned[k] {
                                continue;
                            }
                            for i in 0..n {
                                acc += ca[(k + 1 - t) * n + i] * cb[(k + 1 - s) * n + i];
                            }
                        }
                        normal[ia * rows + (s - 1) * m + r2] = acc;
                    }
                }
            }
        }
        // A relative 1e-12 ridge keeps the factorization defined. On a floating base the rows
        // mix forces and torques (a free joint's rows scale with the mass and with the much
        // smaller inertia), so a ridge relative to the largest row swamps the torque rows
        // (stationarity 1e-3 on the falling cat): there each row gets its own. Hinge and slide
        // models keep the ridge they always had, so their gains stay bit for bit.
        let diag_max = (0..rows).map(|i| normal[i * rows + i]).fold(0.0, f64::max);
        for i in 0..rows {
            let scale = if scalar {
                diag_max
            } else {
                normal[i * rows + i]
            };
            normal[i * rows + i] += 1e-12 * scale.max(1e-300);
        }
        cholesky_in_place(&mut normal, rows)
            .map_err(|_| PolicyError::Numerical("the constraint Jacobian is singular".into()))?;
        cholesky_solve(&normal, rows, &mut rhs);
        // Residual of the fit.
        let mut res = g.clone();
        for t in 1..t_max {
            for r in 0..m {
                let ca = c_row(t, r);
                for b in 0..3 {
                    for i in 0..n {
                        res[(t - 1 + b) * n + i] += ca[b * n + i] * rhs[(t - 1) * m + r];
                    }
                }
            }
        }
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for k in 0..=t_max {
            if !pinned[k] {
                for i in 0..n {
                    num = num.max(res[k * n + i].abs());
                    den = den.max(g[k * n + i].abs());
                }
            }
        }
        stationarity = num / den.max(1e-300);
        for t in 1..t_max {
            let per = layout.constraints_per_knot();
            mult.lambda[(t - 1) * per..(t - 1) * per + m].copy_from_slice(&rhs[(t - 1) * m..t * m]);
        }
        multipliers = rhs;
    }

    // The Lagrangian Hessian: the Newton bands at the fitted multipliers, or on the manifold
    // the differences of the Lagrangian's gradient (see `hessian::on_manifold`).
    let mut bands = Bands::new(&layout);
    let on_manifold = if scalar {
        evaluate_instance(
            &free_problem,
            &layout,
            q,
            &mult,
            Some(&mut bands),
            true,
            &mut eval,
            &mut scratch,
        );
        None
    } else {
        Some(hessian::on_manifold(
            &free_problem,
            &layout,
            q,
            &mult,
            &mut scratch,
        ))
    };
    // The tail KKT matrix, block-pentadiagonal over stages j = 0..T with y_j = (q_j, λ_{j−1})
    // (b = n + m; λ_{j−1} is the multiplier of c_{j−1}(q_{j−2}, q_{j−1}, q_j), absent for
    // j < 2, where its slots are an identity). Lower blocks: diag[j] = A_{j,j},
    // l1[j] = A_{j,j−1}, l2[j] = A_{j,j−2}.
    let b = n + m;
    let bb = b * b;
    let (mut diag, mut l1, mut l2) = (
        vec![0.0; (t_max + 1) * bb],
        vec![0.0; (t_max + 1) * bb],
        vec![0.0; (t_max + 1) * bb],
    );
    let entry = |ka: usize, i: usize, kb: usize, j: usize| -> f64 {
        if let Some(lower) = &on_manifold {
            return lower[((ka * 3 + ka - kb) * n + i) * n + j];
        }
        let (pa, pb, oa, ob) = (ka / 2, kb / 2, (ka % 2) * n, (kb % 2) * n);
        if pa == pb {
            bands.hessian.diagonal(pa)[(oa + i, ob + j)]
        } else {
            bands.hessian.sub_diagonal(pb)[(oa + i, ob + j)]
        }
    };
    for k in 0..=t_max {
        for i in 0..n {
            for j in 0..n {
                // Only the lower triangle of a knot's own block is stored.
                diag[k * bb + i * b + j] = entry(k, i.max(j), k, i.min(j));
                if k >= 1 {
                    l1[k * bb + i * b + j] = entry(k, i, k - 1, j);
                }
                if k >= 2 {
                    l2[k * bb + i * b + j] = entry(k, i, k - 2, j);
                }
            }
        }
        for r in 0..m {
            if k < 2 {
                diag[k * bb + (n + r) * b + n + r] = 1.0;
                continue;
            }
            // Row λ_{k−1}: ∂c_{k−1}/∂q_{k−2}, ∂q_{k−1}, ∂q_k (window columns 0, 1, 2).
            let c = c_row(k - 1, r);
            for j in 0..n {
                diag[k * bb + (n + r) * b + j] = c[2 * n + j];
                diag[k * bb + j * b + n + r] = c[2 * n + j];
                l1[k * bb + (n + r) * b + j] = c[n + j];
                l2[k * bb + (n + r) * b + j] = c[j];
            }
        }
    }

    // Backward elimination; dq_{t+1} = G_t dq_t + G'_t dq_{t−1}: gt[t], gp[t] (n × n).
    let nn = n * n;
    let (mut gt, mut gp) = (vec![0.0; (t_max + 1) * nn], vec![0.0; (t_max + 1) * nn]);
    let (mut p_l1, mut p_l2) = (vec![0.0; bb], vec![0.0; bb]);
    for j in (2..=t_max).rev() {
        let p = invert(&diag[j * bb..(j + 1) * bb], b).ok_or_else(|| {
            PolicyError::Numerical(format!(
                "the tail KKT matrix at knot {j} is singular (not a strict local optimum?)"
            ))
        })?;
        let (l1j, l2j) = (
            l1[j * bb..(j + 1) * bb].to_vec(),
            l2[j * bb..(j + 1) * bb].to_vec(),
        );
        mat_mul(&p, &l1j, b, &mut p_l1);
        mat_mul(&p, &l2j, b, &mut p_l2);
        for i in 0..n {
            for c in 0..n {
                gt[(j - 1) * nn + i * n + c] = -p_l1[i * b + c];
                gp[(j - 1) * nn + i * n + c] = -p_l2[i * b + c];
            }
        }
        sub_transpose_mul(&l1j, &p_l1, b, &mut diag[(j - 1) * bb..j * bb]);
        sub_transpose_mul(&l1j, &p_l2, b, &mut l1[(j - 1) * bb..j * bb]);
        sub_transpose_mul(&l2j, &p_l2, b, &mut diag[(j - 2) * bb..(j - 1) * bb]);
        // Keep the Schur complements exactly symmetric: rounding in the asymmetric part is not
        // damped by the recursion (as in Riccati recursions, which symmetrize P every step).
        for k in [j - 1, j - 2] {
            let d = &mut diag[k * bb..(k + 1) * bb];
            for r in 0..b {
                for c in 0..r {
                    let mean = 0.5 * (d[r * b + c] + d[c * b + r]);
                    d[r * b + c] = mean;
                    d[c * b + r] = mean;
                }
            }
        }
    }

    // K_t from the chain rule of the controls: P (`prev`) and C (`cur`) per row.
    let nx = 2 * n;
    let mut values = vec![0.0; (t_max - 1) * nu * nx];
    let (mut prev, mut cur) = (vec![0.0; n], vec![0.0; n]);
    for t in 1..t_max {
        let win = &windows[(t - 1) * n * w3..t * n * w3];
        let (g_t, g_p) = (&gt[t * nn..(t + 1) * nn], &gp[t * nn..(t + 1) * nn]);
        for k in 0..nu {
            let (jk, gear) = (layout.actuated_joint[k], layout.gear[k]);
            let u = |b: usize, c: usize| win[jk * w3 + b * n + c] / gear;
            let row = &mut values[((t - 1) * nu + k) * nx..((t - 1) * nu + k + 1) * nx];
            for c in 0..n {
                (prev[c], cur[c]) = (u(0, c), u(1, c));
                for i in 0..n {
                    prev[c] += u(2, i) * g_p[i * n + c];
                    cur[c] += u(2, i) * g_t[i * n + c];
                }
                // A = −1, B = 1: K_q = C + P, K_v = −h P.
                row[c] = prev[c] + cur[c];
                row[n + c] = -h * prev[c];
            }
            // Rotation groups: K_q = C − P A⁻¹ B, K_v = h P A⁻¹ (row vectors times blocks).
            for (r, &g) in groups.iter().enumerate() {
                let [block_a, block_b] = diff[(t - 1) * ng + r];
                let p = DVec3::new(prev[g], prev[g + 1], prev[g + 2]);
                let c = DVec3::new(cur[g], cur[g + 1], cur[g + 2]);
                let pa = block_a.inverse().transpose() * p;
                let (kq, kv) = (c - block_b.transpose() * pa, h * pa);
                row[g..g + 3].copy_from_slice(&kq.to_array());
                row[n + g..n + g + 3].copy_from_slice(&kv.to_array());
            }
        }
    }
    Ok(FeedbackGains {
        nu,
        nx,
        values,
        stationarity,
        multipliers,
    })
}

/// The tail of `problem` from knot t − 1 on, with (q_{t−1}, q_t) pinned to `q_prev`, `q_cur`:
/// horizon T − t + 1, knot k of the original is knot k − t + 1. Terms that only involve knots
/// up to t (constants once the pair is pinned) are dropped; `guess` ((T+1) × nq, the original
/// trajectory) seeds the initial guess. Its optimal control at knot 1 is u_t of the original
/// problem re-solved from the perturbed state.
pub fn tail_problem(
    problem: &Problem,
    t: usize,
    q_prev: &[f64],
    q_cur: &[f64],
    guess: &[f64],
) -> Result<Problem, PolicyError> {
    let (n, t_max, nu) = (problem.nq(), problem.horizon, problem.model.nu());
    if t == 0 || t + 1 > t_max || guess.len() != (t_max + 1) * n {
        return Err(PolicyError::invalid(
            "knot",
            format!("tail at knot {t} of a horizon {t_max} needs 1 ≤ t ≤ T−1"),
        ));
    }
    if !problem.residuals.is_empty() {
        // A residual names its own knots, so the tail problem could not re-index it.
        return Err(PolicyError::invalid(
            "residuals",
            "feedback gains do not support added residuals yet",
        ));
    }
    let shift = t - 1;
    let keep = |targets: &[StateTarget]| {
        targets
            .iter()
            .filter(|s| s.knot > t)
            .map(|s| StateTarget {
                knot: s.knot - shift,
                ..s.clone()
            })
            .collect::<Vec<_>>()
    };
    let mut tail = problem.clone();
    tail.horizon = t_max - shift;
    tail.configuration_targets = keep(&problem.configuration_targets);
    tail.velocity_targets = keep(&problem.velocity_targets);
    tail.site_targets = problem
        .site_targets
        .iter()
        .filter(|s| s.knot > t)
        .map(|s| crate::problem::SiteTarget {
            knot: s.knot - shift,
            ..s.clone()
        })
        .collect();
    tail.pins = vec![
        Pin {
            knot: 0,
            q: q_prev.to_vec(),
        },
        Pin {
            knot: 1,
            q: q_cur.to_vec(),
        },
    ];
    tail.pins
        .extend(problem.pins.iter().filter(|p| p.knot > t).map(|p| Pin {
            knot: p.knot - shift,
            q: p.q.clone(),
        }));
    tail.control_reference = problem
        .control_reference
        .as_ref()
        .map(|r| r[shift * nu..].to_vec());
    tail.initial_guess = Some(guess[shift * n..].to_vec());
    Ok(tail)
}
