//! The transcription: velocities and accelerations of a knot from finite differences of its
//! neighbours, and the collocation Jacobian of the inverse dynamics through them.
//!
//! For knot t (1 ≤ t ≤ T−1) and step h:
//!
//! ```text
//!     v_t = (q_t − q_{t−1}) / h
//!     a_t = (q_{t+1} − 2 q_t + q_{t−1}) / h²
//! ```
//!
//! so by the chain rule of tau_t = ID(q_t, v_t, a_t)
//!
//! ```text
//!     ∂tau_t/∂q_{t−1} = −Dv/h + M/h²
//!     ∂tau_t/∂q_t     =  Dq + Dv/h − 2M/h²
//!     ∂tau_t/∂q_{t+1} =  M/h²
//! ```
//!
//! with Dq = ∂tau/∂q, Dv = ∂tau/∂v and M = ∂tau/∂a at (q_t, v_t, a_t). Every evaluator (CPU,
//! GPU host, contacts, ensembles, policy gains) and the residual definitions of
//! [`super::dynamics`] build their dynamics rows on these two functions. (They sit in the
//! residual layer, below the problem, because residuals need them and problems hold residuals;
//! [`crate::problem::transcription`] re-exports them beside `knot_forces`.)

use crate::dynamics::{configuration, Derivatives};
use crate::model::Model;
use glam::{DMat3, DVec3};

/// Finite-difference velocity and acceleration at knot t (1 ≤ t ≤ T−1).
///
/// A kernel of the evaluators' hot loops: the caller has checked the sizes (q holds knots
/// t−1..=t+1, v and a nq numbers), so it is `pub(crate)`;
/// [`crate::problem::transcription::knot_forces`] is the checked entry.
#[inline]
pub(crate) fn knot_state(q: &[f64], nq: usize, t: usize, h: f64, v: &mut [f64], a: &mut [f64]) {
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
pub(crate) fn collocation_jacobian(d: &Derivatives, h: f64, stride: usize, out: &mut [f64]) {
    collocation_jacobian_sized(d.nv(), d, h, stride, out)
}

/// [`collocation_jacobian`] for `n = d.nv()` passed by the caller, so that a caller compiled
/// for a constant size gets its loops unrolled.
#[inline(always)]
pub(crate) fn collocation_jacobian_sized(
    n: usize,
    d: &Derivatives,
    h: f64,
    stride: usize,
    out: &mut [f64],
) {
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

/// On the configuration manifold (models with ball or free joints): v_t = (q_t ⊖ q_{t−1})/h and
/// a_t = (v_{t+1} − v_t)/h (MuJoCo's semi-implicit Euler step read backwards: q_{t+1} =
/// q_t ⊕ h v_{t+1}), from q holding knots t−1..=t+1 (nq each); v, a and `next` (v_{t+1}) have
/// nv numbers.
pub(crate) fn knot_state_on_manifold(
    model: &Model,
    q: &[f64],
    t: usize,
    h: f64,
    v: &mut [f64],
    a: &mut [f64],
    next: &mut [f64],
) {
    let nq = model.nq();
    let knot = |k: usize| &q[k * nq..(k + 1) * nq];
    configuration::differentiate(model, knot(t - 1), knot(t), h, v);
    configuration::differentiate(model, knot(t), knot(t + 1), h, next);
    for i in 0..v.len() {
        a[i] = (next[i] - v[i]) / h;
    }
}

/// [`collocation_jacobian`] on the manifold: the window's columns are tangent increments
/// δ_{t−1}, δ_t, δ_{t+1} (nv each). With the difference blocks A_s = ∂(q_s ⊖ q_{s−1})/∂δ_{s−1}
/// and B_s = ∂(q_s ⊖ q_{s−1})/∂δ_s (−1 and 1 on hinges and slides; `groups` and `before`,
/// `after` from [`configuration::difference_jacobians`] of (q_{t−1}, q_t) and (q_t, q_{t+1})):
///
/// ```text
///     ∂tau_t/∂δ_{t−1} = (Dv/h − M/h²) A_t
///     ∂tau_t/∂δ_t     = Dq + Dv B_t/h + M (A_{t+1} − B_t)/h²
///     ∂tau_t/∂δ_{t+1} = M B_{t+1}/h²
/// ```
pub(crate) fn collocation_jacobian_on_manifold(
    d: &Derivatives,
    h: f64,
    groups: &[usize],
    before: &[[DMat3; 2]],
    after: &[[DMat3; 2]],
    stride: usize,
    out: &mut [f64],
) {
    let n = d.nv();
    collocation_jacobian_sized(n, d, h, stride, out);
    let (ih, ih2) = (1.0 / h, 1.0 / (h * h));
    for (k, &g) in groups.iter().enumerate() {
        let ([a_t, b_t], [a_next, b_next]) = (before[k], after[k]);
        for j in 0..n {
            let pick = |x: &[f64]| DVec3::new(x[j * n + g], x[j * n + g + 1], x[j * n + g + 2]);
            let (dq, dv, m) = (pick(&d.dtau_dq), pick(&d.dtau_dv), pick(&d.mass_matrix));
            // Row vectors times blocks: (r A)_c = A.col(c) · r, i.e. Aᵀ r.
            let prev = a_t.transpose() * (dv * ih - m * ih2);
            let cur = dq + b_t.transpose() * dv * ih + (a_next - b_t).transpose() * m * ih2;
            let next = b_next.transpose() * m * ih2;
            let row = &mut out[j * stride..j * stride + 3 * n];
            for c in 0..3 {
                row[g + c] = prev[c];
                row[n + g + c] = cur[c];
                row[2 * n + g + c] = next[c];
            }
        }
    }
}
