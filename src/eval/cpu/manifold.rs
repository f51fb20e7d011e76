//! The model layer for models with ball or free joints: knot by knot (the four-knot lanes know
//! hinges and slides only), on the configuration manifold
//! ([`crate::residual::transcription`]'s `_on_manifold` functions). Gauss-Newton only: the
//! Newton curvature of the manifold's difference maps is not there yet, so the evaluator turns
//! `second_order` off for these models.

use super::Scratch;
use crate::dynamics::configuration::difference_jacobians;
use crate::dynamics::unchecked::{inverse_dynamics, inverse_dynamics_derivatives};
use crate::dynamics::Derivatives;
use crate::model::Model;
use crate::residual::transcription::knot_state_on_manifold;

/// The derivative pass at knots 1..T−1 into `s.knot_d`, and the difference blocks of every
/// pair (q_{s−1}, q_s), s = 1..=T, into `s.diff` (s − 1 major, rotation groups minor).
pub(super) fn derivative_pass(model: &Model, q: &[f64], h: f64, t_max: usize, s: &mut Scratch) {
    let nv = model.nv();
    let nq = model.nq();
    if s.knot_d.len() != t_max - 1 {
        s.knot_d.resize(t_max - 1, Derivatives::new(nv));
    }
    s.diff.clear();
    for k in 1..=t_max {
        difference_jacobians(
            model,
            &q[(k - 1) * nq..k * nq],
            &q[k * nq..(k + 1) * nq],
            &mut s.diff_knot,
        );
        s.diff.extend_from_slice(&s.diff_knot);
    }
    for t in 1..t_max {
        knot_state_on_manifold(model, q, t, h, &mut s.pass_v, &mut s.pass_a, &mut s.next_v);
        let q_t = &q[t * nq..(t + 1) * nq];
        inverse_dynamics_derivatives(
            model,
            &mut s.ws,
            q_t,
            &s.pass_v,
            &s.pass_a,
            &mut s.knot_d[t - 1],
        );
    }
}

/// tau_t at every knot 1..T−1 into `s.knot_tau` ((T − 1) × nv).
pub(super) fn force_pass(model: &Model, q: &[f64], h: f64, t_max: usize, s: &mut Scratch) {
    let (nv, nq) = (model.nv(), model.nq());
    s.knot_tau.resize((t_max - 1) * nv, 0.0);
    for t in 1..t_max {
        knot_state_on_manifold(model, q, t, h, &mut s.pass_v, &mut s.pass_a, &mut s.next_v);
        inverse_dynamics(
            model,
            &mut s.ws,
            &q[t * nq..(t + 1) * nq],
            &s.pass_v,
            &s.pass_a,
            &mut s.knot_tau[(t - 1) * nv..t * nv],
        );
    }
}
