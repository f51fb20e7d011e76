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

use crate::dynamics::Derivatives;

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
