//! The native evaluator: f64 Rust, one instance per rayon task, analytic Jacobians through the
//! chain rule of the finite differences:
//!
//! ```text
//!     ∂tau_t/∂q_{t−1} = −Dv/h + M/h²
//!     ∂tau_t/∂q_t     =  Dq + Dv/h − 2M/h²
//!     ∂tau_t/∂q_{t+1} =  M/h²
//! ```
//!
//! with Dq = ∂tau/∂q, Dv = ∂tau/∂v at (q_t, v_t, a_t).

// Index loops over rows and columns read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

mod curvature;
mod passes;

use super::{Bands, Evaluation, Evaluator, Layout, Multipliers, Request};
use crate::dynamics::lanes::{LaneWorkspace, F4};
use crate::dynamics::unchecked::{
    forward_kinematics, inverse_dynamics, site_jacobian, site_position,
};
use crate::dynamics::{Derivatives, Workspace};
use crate::problem::{Enforcement, Problem};
use curvature::{knot_window, tau_hessians};
use passes::{derivative_pass, force_pass};
use rayon::prelude::*;

/// Per-thread scratch space.
pub struct Scratch {
    ws: Workspace,
    d: Derivatives,
    tau: Vec<f64>,
    /// ∂tau/∂(q_{t−1}, q_t, q_{t+1}), nv × 3nv row-major.
    dtau: Vec<f64>,
    /// One knot's residual rows and their Jacobian (rows × 3nv, row-major).
    r: Vec<f64>,
    jac: Vec<f64>,
    site_jac: Vec<f64>,
    /// The 3nv × 3nv window of JᵀJ and its 3nv gradient.
    hw: Vec<f64>,
    gw: Vec<f64>,
    /// The derivative pass of every knot, four knots at a time ([`derivative_pass`]): at the
    /// knots (T − 1), and for the curvature at q_t + ε_k e_k for each dof k (`d2` and `eps`,
    /// k-major: entry `k (T − 1) + t − 1`) with the exact (v, v) columns (`vv`, n² each, same
    /// order); lane buffers (made at the first bands evaluation) and the lanes' q, v, a.
    lanes: Option<LaneWorkspace>,
    knot_d: Vec<Derivatives>,
    /// tau_t of every knot for a merit-only evaluation ([`force_pass`]).
    knot_tau: Vec<f64>,
    knot_d2: Vec<Derivatives>,
    knot_eps: Vec<f64>,
    knot_vv: Vec<f64>,
    lane_q: Vec<F4>,
    lane_v: Vec<F4>,
    lane_a: Vec<F4>,
    pass_v: Vec<f64>,
    pass_a: Vec<f64>,
    /// Second-order terms: W_j = Σ r ∂r/∂tau_j and the (q, v, a) and knot-window Hessians of
    /// Wᵀtau.
    weights: Vec<f64>,
    /// (q, v, a) Hessians of tau's rows when the bands keep no cache, n × (3n)².
    tensors: Vec<f64>,
    /// Their weighted sum Σ W_j ∇²tau_j (3n × 3n) and its product with the window map P.
    hqva: Vec<f64>,
    hqva_p: Vec<f64>,
    /// When recording ([`Scratch::recording_forces`]): tau_t of every knot of the last
    /// evaluation, (T−1) × nv row-major.
    forces: Option<Vec<f64>>,
}

impl Scratch {
    pub fn new(problem: &Problem) -> Self {
        let nv = problem.model.nv();
        let nu = problem.model.nu();
        let rows = nu + nv + 2 * nu + 3;
        Scratch {
            ws: Workspace::new(&problem.model),
            d: Derivatives::new(nv),
            tau: vec![0.0; nv],
            dtau: vec![0.0; nv * 3 * nv],
            r: vec![0.0; rows],
            jac: vec![0.0; rows * 3 * nv],
            site_jac: vec![0.0; 3 * nv],
            hw: vec![0.0; 9 * nv * nv],
            gw: vec![0.0; 3 * nv],
            lanes: None,
            knot_d: Vec::new(),
            knot_tau: Vec::new(),
            knot_d2: Vec::new(),
            knot_eps: Vec::new(),
            knot_vv: Vec::new(),
            lane_q: vec![F4::ZERO; nv],
            lane_v: vec![F4::ZERO; nv],
            lane_a: vec![F4::ZERO; nv],
            pass_v: vec![0.0; nv],
            pass_a: vec![0.0; nv],
            weights: vec![0.0; nv],
            tensors: vec![0.0; 9 * nv * nv * nv],
            hqva: vec![0.0; 9 * nv * nv],
            hqva_p: vec![0.0; 9 * nv * nv],
            forces: None,
        }
    }

    /// Scratch whose evaluations also keep the generalized forces tau_t of every knot (read
    /// them with [`Scratch::forces`]): a report needs them with the cost, and this saves a
    /// second pass of inverse dynamics.
    pub fn recording_forces(problem: &Problem) -> Self {
        Scratch {
            forces: Some(vec![0.0; (problem.horizon - 1) * problem.model.nv()]),
            ..Scratch::new(problem)
        }
    }

    /// tau_t at knots 1..T−1 of the last evaluation, (T−1) × nv row-major, if recording.
    pub fn forces(&self) -> Option<&[f64]> {
        self.forces.as_deref()
    }
}

/// Finite-difference velocity and acceleration at knot t (1 ≤ t ≤ T−1).
#[inline]
pub fn knot_state(q: &[f64], nq: usize, t: usize, h: f64, v: &mut [f64], a: &mut [f64]) {
    let (prev, cur, next) = (
        &q[(t - 1) * nq..t * nq],
        &q[t * nq..(t + 1) * nq],
        &q[(t + 1) * nq..(t + 2) * nq],
    );
    for i in 0..nq {
        v[i] = (cur[i] - prev[i]) / h;
        a[i] = (next[i] - 2.0 * cur[i] + prev[i]) / (h * h);
    }
}

/// ∂tau_t/∂(q_{t−1}, q_t, q_{t+1}) by the chain rule of the finite differences (the formula in
/// the module docs), from Dq, Dv and M at knot t: row j of the nv × 3nv window goes to
/// `out[j * stride..j * stride + 3 nv]` (a wider `stride` leaves room for more columns).
#[inline(always)]
pub fn collocation_jacobian(d: &Derivatives, h: f64, stride: usize, out: &mut [f64]) {
    collocation_jacobian_sized(d.nv(), d, h, stride, out)
}

#[inline(always)]
fn collocation_jacobian_sized(n: usize, d: &Derivatives, h: f64, stride: usize, out: &mut [f64]) {
    let (ih, ih2) = (1.0 / h, 1.0 / (h * h));
    for j in 0..n {
        let row = &mut out[j * stride..j * stride + 3 * n];
        for k in 0..n {
            let (dq, dv, m) = (
                d.dtau_dq[j * n + k],
                d.dtau_dv[j * n + k],
                d.mass_matrix[j * n + k],
            );
            row[k] = -dv * ih + m * ih2;
            row[n + k] = dq + dv * ih - 2.0 * m * ih2;
            row[2 * n + k] = m * ih2;
        }
    }
}

/// Generalized forces tau_t at knots 1..T-1, (T−1) × nv row-major.
pub fn knot_forces(problem: &Problem, q: &[f64]) -> Vec<f64> {
    let nv = problem.model.nv();
    let t_max = problem.horizon;
    let mut ws = Workspace::new(&problem.model);
    let (mut v, mut a) = (vec![0.0; nv], vec![0.0; nv]);
    let mut tau = vec![0.0; (t_max - 1) * nv];
    for t in 1..t_max {
        knot_state(q, nv, t, problem.timestep, &mut v, &mut a);
        let q_t = &q[t * nv..(t + 1) * nv];
        inverse_dynamics(
            &problem.model,
            &mut ws,
            q_t,
            &v,
            &a,
            &mut tau[(t - 1) * nv..t * nv],
        );
    }
    tau
}

/// Accumulates a residual row `value` with Jacobian `coef * dtau[j, :]` into (r, jac) at `row`.
#[inline(always)]
fn push_tau_row(s: &mut Scratch, row: usize, width: usize, value: f64, coef: f64, j: usize) {
    s.r[row] = value;
    s.weights[j] += value * coef;
    let src = &s.dtau[j * width..(j + 1) * width];
    for (dst, &x) in s.jac[row * width..(row + 1) * width].iter_mut().zip(src) {
        *dst = coef * x;
    }
}

/// Adds the window `hw` (`knots` knots from `first`, lower triangle used) and `gw` into the
/// bands.
pub(crate) fn scatter(
    layout: &Layout,
    bands: &mut Bands,
    first: usize,
    knots: usize,
    hw: &[f64],
    gw: &[f64],
) {
    scatter_any(layout.nq, bands, first, knots, hw, gw)
}

/// [`scatter`] for `n = layout.nq`; inlined into the evaluation's sized copies, where the
/// per-knot window's loops then unroll (with run-time sizes the scatter took a tenth of a
/// cart-pole solve).
#[inline(always)]
fn scatter_any(n: usize, bands: &mut Bands, first: usize, knots: usize, hw: &[f64], gw: &[f64]) {
    let w = knots * n;
    let bs = 2 * n;
    for a in 0..knots {
        let ka = first + a;
        for i in 0..n {
            bands.gradient[ka * n + i] += gw[a * n + i];
        }
        for b in 0..=a {
            let kb = first + b;
            let (pa, pb) = (ka / 2, kb / 2);
            let (oa, ob) = ((ka % 2) * n, (kb % 2) * n);
            let storage = if pa == pb {
                &mut bands.hessian.diagonal_blocks_mut()[pa * bs * bs..(pa + 1) * bs * bs]
            } else {
                &mut bands.hessian.sub_diagonal_blocks_mut()[pb * bs * bs..(pb + 1) * bs * bs]
            };
            for i in 0..n {
                for j in 0..n {
                    let value = hw[(a * n + i) * w + b * n + j];
                    // Column-major block: (row, col) at row + col * bs.
                    storage[(oa + i) + (ob + j) * bs] += value;
                    if pa == pb && a != b {
                        storage[(ob + j) + (oa + i) * bs] += value;
                    }
                }
            }
        }
    }
}

/// `hw = JᵀJ`, `gw = Jᵀr` for the first `rows` rows of a `width`-column Jacobian.
#[inline(always)]
fn normal_equations(s: &mut Scratch, rows: usize, width: usize) {
    if rows == 0 {
        s.hw[..width * width].fill(0.0);
        s.gw[..width].fill(0.0);
        return;
    }
    // The first row sets the window (no fill to clear it first); the strict upper triangle is
    // zeroed for the curvature, which adds to whole rows.
    let (j0, r0) = (&s.jac[..width], s.r[0]);
    for i in 0..width {
        s.gw[i] = j0[i] * r0;
        let hrow = &mut s.hw[i * width..(i + 1) * width];
        for j in 0..=i {
            hrow[j] = j0[i] * j0[j];
        }
        hrow[i + 1..].fill(0.0);
    }
    for row in 1..rows {
        let jr = &s.jac[row * width..(row + 1) * width];
        let r = s.r[row];
        for i in 0..width {
            // No test for zero entries: the rows are rows of dense Jacobian windows, and the
            // branch cost 2% of a swing-up.
            let ji = jr[i];
            s.gw[i] += ji * r;
            for j in 0..=i {
                s.hw[i * width + j] += ji * jr[j];
            }
        }
    }
}

/// ū_{t,k} of the effort term (zero without a reference).
pub(crate) fn control_reference(problem: &Problem, t: usize, k: usize) -> f64 {
    let nu = problem.effort.len();
    problem
        .control_reference
        .as_ref()
        .map_or(0.0, |r| r[(t - 1) * nu + k])
}

/// The larger of two violations, NaN when either is: `f64::max` would drop a NaN and report a
/// non-finite trajectory as feasible.
pub(crate) fn worst(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Evaluates one instance: merit, cost, constraints and (when `bands` is given) the bands.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_instance(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    mult: &Multipliers,
    bands: Option<&mut Bands>,
    second_order: bool,
    out: &mut Evaluation,
    s: &mut Scratch,
) {
    // Small models get a copy compiled for their size (the per-knot loops unroll; a cart-pole
    // evaluation spent more on loop control than on arithmetic with run-time sizes).
    let args = (problem, layout, q, mult, bands, second_order, out, s);
    match layout.nq {
        1 => evaluate_sized::<1>(args),
        2 => evaluate_sized::<2>(args),
        3 => evaluate_sized::<3>(args),
        4 => evaluate_sized::<4>(args),
        n => evaluate_with(n, args),
    }
}

type EvaluateArgs<'a, 'b> = (
    &'a Problem,
    &'a Layout,
    &'a [f64],
    &'a Multipliers,
    Option<&'b mut Bands>,
    bool,
    &'b mut Evaluation,
    &'b mut Scratch,
);

fn evaluate_sized<const N: usize>(args: EvaluateArgs<'_, '_>) {
    evaluate_with(N, args)
}

/// [`evaluate_instance`] for `n = layout.nq` (a constant in the sized copies).
#[inline(always)]
fn evaluate_with(n: usize, args: EvaluateArgs<'_, '_>) {
    let (problem, layout, q, mult, mut bands, second_order, out, s) = args;
    let model = &*problem.model;
    let (h, t_max) = (problem.timestep, layout.horizon);
    let width = 3 * n;
    let rho = mult.rho;
    let per_knot = layout.constraints_per_knot();
    out.constraints.resize(layout.constraint_count(), 0.0);
    let (mut merit, mut cost, mut violation, mut penalty) = (0.0, 0.0, 0.0f64, 0.0);
    let n_eq = if layout.hard_dynamics {
        layout.unactuated.len()
    } else {
        0
    };
    let record_jacobian = mult.sqp && bands.is_some();
    if record_jacobian {
        out.constraint_jacobian
            .resize((t_max - 1) * n_eq * width, 0.0);
    }
    if let Some(b) = bands.as_deref_mut() {
        b.hessian.set_zero();
        b.gradient.fill(0.0);
    }
    let bounds = problem.control_bounds.as_ref();
    // Curvature is computed at this evaluation unless a cache serves it.
    let fresh_curvature = second_order
        && bands
            .as_deref()
            .is_some_and(|b| b.curvature.is_empty() || b.refresh_curvature || !b.curvature_valid);
    if bands.is_some() {
        derivative_pass(n, model, q, h, t_max, fresh_curvature, s);
    } else {
        force_pass(n, model, q, h, t_max, s);
    }
    for t in 1..t_max {
        if bands.is_some() {
            // This knot's derivatives (the pass's slot gets the old ones: it is refilled at
            // every evaluation).
            std::mem::swap(&mut s.d, &mut s.knot_d[t - 1]);
            s.tau.copy_from_slice(&s.d.tau);
            collocation_jacobian_sized(n, &s.d, h, width, &mut s.dtau);
        } else {
            s.tau[..n].copy_from_slice(&s.knot_tau[(t - 1) * n..t * n]);
        }
        if let Some(forces) = s.forces.as_mut() {
            forces[(t - 1) * n..t * n].copy_from_slice(&s.tau[..n]);
        }
        let mut rows = 0;
        s.weights[..n].fill(0.0);
        // Effort: sqrt(h R_k) u_k with u_k = tau_j / gear_k.
        for k in 0..layout.nu {
            let j = layout.actuated_joint[k];
            let coef = (h * problem.effort[k]).sqrt() / layout.gear[k];
            let r = coef * (s.tau[j] - layout.gear[k] * control_reference(problem, t, k));
            cost += r * r;
            merit += r * r;
            if bands.is_some() {
                push_tau_row(s, rows, width, r, coef, j);
                rows += 1;
            }
        }
        let c_knot = &mut out.constraints[(t - 1) * per_knot..t * per_knot];
        let l_knot = &mult.lambda[(t - 1) * per_knot..t * per_knot];
        let mut c_row = 0;
        // Unactuated dynamics rows.
        for &j in &layout.unactuated {
            let c = s.tau[j];
            match problem.dynamics {
                Enforcement::Hard => {
                    let lambda = l_knot[c_row];
                    c_knot[c_row] = c;
                    c_row += 1;
                    violation = worst(violation, c.abs());
                    let shifted = c + lambda / rho;
                    merit += rho * shifted * shifted - lambda * lambda / rho;
                    penalty += rho * c * c + 2.0 * lambda * c;
                    if bands.is_some() {
                        push_tau_row(s, rows, width, rho.sqrt() * shifted, rho.sqrt(), j);
                        rows += 1;
                    }
                    if record_jacobian {
                        // Lagrangian curvature: λ ∇²c rather than (λ + ρ c) ∇²c.
                        s.weights[j] -= rho * c;
                        let row = ((t - 1) * n_eq + c_row - 1) * width;
                        out.constraint_jacobian[row..row + width]
                            .copy_from_slice(&s.dtau[j * width..(j + 1) * width]);
                    }
                }
                Enforcement::Soft(w) => {
                    let r = w.sqrt() * c;
                    cost += r * r;
                    merit += r * r;
                    if bands.is_some() {
                        push_tau_row(s, rows, width, r, w.sqrt(), j);
                        rows += 1;
                    }
                }
            }
        }
        // Control bounds: upper u − hi ≤ 0, lower lo − u ≤ 0.
        if let Some(b) = bounds.filter(|b| mult.bounds_active || b.enforcement != Enforcement::Hard)
        {
            for k in 0..layout.nu {
                let j = layout.actuated_joint[k];
                let u = s.tau[j] / layout.gear[k];
                for (side, sign, limit) in [(0, 1.0, b.upper[k]), (1, -1.0, b.lower[k])] {
                    let g = if limit.is_finite() {
                        sign * (u - limit)
                    } else {
                        f64::NEG_INFINITY
                    };
                    let coef = sign / layout.gear[k];
                    match b.enforcement {
                        Enforcement::Hard => {
                            let idx = c_row + 2 * k + side;
                            let lambda = l_knot[idx];
                            c_knot[idx] = if g.is_finite() { g } else { -1e300 };
                            if g.is_nan() {
                                // u is NaN: the violation is unknown, not zero.
                                violation = f64::NAN;
                            } else if g.is_finite() {
                                violation = worst(violation, g);
                                let shifted = (g + lambda / rho).max(0.0);
                                merit += rho * shifted * shifted - lambda * lambda / rho;
                                if shifted > 0.0 && bands.is_some() {
                                    push_tau_row(
                                        s,
                                        rows,
                                        width,
                                        rho.sqrt() * shifted,
                                        rho.sqrt() * coef,
                                        j,
                                    );
                                    rows += 1;
                                }
                            }
                        }
                        Enforcement::Soft(w) => {
                            if g > 0.0 {
                                let r = w.sqrt() * g;
                                cost += r * r;
                                merit += r * r;
                                if bands.is_some() {
                                    push_tau_row(s, rows, width, r, w.sqrt() * coef, j);
                                    rows += 1;
                                }
                            }
                        }
                    }
                }
            }
        }
        if let Some(b) = bands.as_deref_mut() {
            normal_equations(s, rows, width);
            if second_order {
                let block = width * width;
                let cached = !b.curvature.is_empty();
                let mut fresh = std::mem::take(&mut s.tensors);
                let slot = if cached {
                    &mut b.curvature[(t - 1) * n * block..t * n * block]
                } else {
                    &mut fresh[..]
                };
                if fresh_curvature {
                    tau_hessians(n, s, t, slot);
                }
                // Σ_j W_j ∇²tau_j, the first term setting the sum (no fill first).
                let mut empty = true;
                for (j, &w) in s.weights.iter().enumerate() {
                    if w != 0.0 {
                        let tensor = &slot[j * block..(j + 1) * block];
                        let sum = s.hqva[..block].iter_mut().zip(tensor);
                        if empty {
                            sum.for_each(|(hw, c)| *hw = w * c);
                        } else {
                            sum.for_each(|(hw, c)| *hw += w * c);
                        }
                        empty = false;
                    }
                }
                if empty {
                    s.hqva[..block].fill(0.0);
                }
                knot_window(&s.hqva, n, h, &mut s.hqva_p, &mut s.hw);
                s.tensors = fresh;
            }
            scatter_any(n, b, t - 1, 3, &s.hw, &s.gw);
        }
    }

    // Configuration targets: sqrt(w_i) (q_i − target_i) at one knot.
    for target in &problem.configuration_targets {
        let q_t = &q[target.knot * n..(target.knot + 1) * n];
        for i in 0..n {
            let w = target.weights[i];
            let e = q_t[i] - target.target[i];
            cost += w * e * e;
            merit += w * e * e;
            if let Some(b) = bands.as_deref_mut() {
                b.gradient[target.knot * n + i] += w * e;
                add_to_diagonal(layout, b, target.knot, i, i, w);
            }
        }
    }
    // Velocity targets: sqrt(w_i) ((q_t − q_{t−1})/h − v_i), two knots.
    for target in &problem.velocity_targets {
        let t = target.knot;
        s.hw[..4 * n * n].fill(0.0);
        s.gw[..2 * n].fill(0.0);
        for i in 0..n {
            let w = target.weights[i];
            let e = (q[t * n + i] - q[(t - 1) * n + i]) / h - target.target[i];
            cost += w * e * e;
            merit += w * e * e;
            let (w2, row) = (w / (h * h), 2 * n);
            s.gw[i] -= w * e / h;
            s.gw[n + i] += w * e / h;
            s.hw[i * row + i] += w2;
            s.hw[(n + i) * row + n + i] += w2;
            s.hw[(n + i) * row + i] -= w2;
        }
        if let Some(b) = bands.as_deref_mut() {
            scatter(layout, b, t - 1, 2, &s.hw, &s.gw);
        }
    }
    // Site targets: sqrt(w) (p(q_t) − p*).
    for target in &problem.site_targets {
        let t = target.knot;
        forward_kinematics(model, &mut s.ws, &q[t * n..(t + 1) * n]);
        let p = site_position(model, &s.ws, target.site);
        let e = [
            p.x - target.pos[0],
            p.y - target.pos[1],
            p.z - target.pos[2],
        ];
        let w = target.weight;
        cost += w * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        merit += w * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        if let Some(b) = bands.as_deref_mut() {
            site_jacobian(model, &s.ws, target.site, &mut s.site_jac);
            s.hw[..n * n].fill(0.0);
            s.gw[..n].fill(0.0);
            for i in 0..n {
                for r in 0..3 {
                    s.gw[i] += w * s.site_jac[r * n + i] * e[r];
                }
                for j in 0..=i {
                    let mut acc = 0.0;
                    for r in 0..3 {
                        acc += s.site_jac[r * n + i] * s.site_jac[r * n + j];
                    }
                    s.hw[i * n + j] += w * acc;
                }
            }
            scatter(layout, b, t, 1, &s.hw, &s.gw);
        }
    }

    if let Some(b) = bands {
        if second_order && !b.curvature.is_empty() {
            b.curvature_valid = true;
            b.refresh_curvature = false;
        }
        fix_pinned(layout, b);
    }
    out.merit = merit;
    out.cost = cost;
    out.violation = violation;
    out.penalty = penalty;
}

fn add_to_diagonal(
    layout: &Layout,
    bands: &mut Bands,
    knot: usize,
    i: usize,
    j: usize,
    value: f64,
) {
    let (n, bs) = (layout.nq, 2 * layout.nq);
    let (p, o) = (knot / 2, (knot % 2) * n);
    bands.hessian.diagonal_blocks_mut()[p * bs * bs + (o + i) + (o + j) * bs] += value;
}

/// Pinned knots (and the padding knot) get identity rows and zero gradient, so their step is 0.
pub(crate) fn fix_pinned(layout: &Layout, bands: &mut Bands) {
    let (n, bs) = (layout.nq, 2 * layout.nq);
    let knots = 2 * layout.pairs;
    for k in 0..knots {
        if k <= layout.horizon && !layout.pinned[k] {
            continue;
        }
        let (p, o) = (k / 2, (k % 2) * n);
        if k <= layout.horizon {
            bands.gradient[k * n..(k + 1) * n].fill(0.0);
        }
        let diag = &mut bands.hessian.diagonal_blocks_mut()[p * bs * bs..(p + 1) * bs * bs];
        for i in 0..n {
            for c in 0..bs {
                diag[(o + i) + c * bs] = 0.0;
                diag[c + (o + i) * bs] = 0.0;
            }
            diag[(o + i) + (o + i) * bs] = 1.0;
        }
        // Couplings to the neighbouring pairs: rows of this knot in L_{p−1}, columns in L_p.
        if p > 0 {
            let sub = &mut bands.hessian.sub_diagonal_blocks_mut()[(p - 1) * bs * bs..p * bs * bs];
            for i in 0..n {
                for c in 0..bs {
                    sub[(o + i) + c * bs] = 0.0;
                }
            }
        }
        if p + 1 < layout.pairs {
            let sub = &mut bands.hessian.sub_diagonal_blocks_mut()[p * bs * bs..(p + 1) * bs * bs];
            for i in 0..n {
                for r in 0..bs {
                    sub[r + (o + i) * bs] = 0.0;
                }
            }
        }
    }
}

/// The native evaluator: every request on the rayon pool, one scratch per task.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuEvaluator;

impl Evaluator for CpuEvaluator {
    fn describe(&self) -> String {
        format!("cpu (native f64, {} threads)", rayon::current_num_threads())
    }

    fn supports_sqp(&self) -> bool {
        true
    }

    /// Bands cost about three merit evaluations here (derivatives against RNEA alone), and with
    /// the SQP filter nearly every step is accepted.
    fn speculative_bands(&self) -> bool {
        true
    }

    fn evaluate(&self, requests: &mut [Request<'_>]) {
        requests.par_iter_mut().for_each(|req| {
            SCRATCH.with(|cell| {
                let mut slot = cell.borrow_mut();
                // The scratch serves every problem of the same shape and tree.
                let model = &req.problem.model;
                let fits = slot.as_ref().is_some_and(|s| {
                    s.tau.len() == model.nv()
                        && s.r.len() == model.nu() * 3 + model.nv() + 3
                        && s.ws.fits(model)
                });
                if !fits {
                    *slot = Some(Scratch::new(req.problem));
                }
                let scratch = slot.as_mut().expect("scratch was just made");
                evaluate_instance(
                    req.problem,
                    req.layout,
                    req.q,
                    req.multipliers,
                    req.bands.as_deref_mut(),
                    req.second_order,
                    req.out,
                    scratch,
                );
            })
        });
    }
}

thread_local! {
    /// Each worker thread's scratch, kept between calls: rayon's `for_each_init` makes one per
    /// split job (hundreds per solve of a batch), and with the lane buffers and per-knot
    /// derivative storage that cost 2% of a swing-up batch.
    static SCRATCH: std::cell::RefCell<Option<Scratch>> = const { std::cell::RefCell::new(None) };
}
