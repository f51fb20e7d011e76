//! The model layer on the configuration manifold ([`crate::residual::transcription`]'s
//! `_on_manifold` functions), for models with ball or free joints, fluid forces or tendon
//! forces. Where the four-knot lanes model every force (no fluid, no passive tendon:
//! [`Scratch`]'s `lanes_fit`), the passes run four knots at a time, and the Newton curvature
//! four directions at a time; otherwise knot by knot.

use super::passes::{lane_derivatives, LaneSlots};
use super::Scratch;
use crate::dynamics::configuration::difference_jacobians;
use crate::dynamics::lanes::LANES;
use crate::dynamics::unchecked::{inverse_dynamics, inverse_dynamics_derivatives};
use crate::dynamics::Derivatives;
use crate::dynamics::JointState;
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
    let derivatives = |model: &Model, first, count, s: &mut Scratch| {
        lane_derivatives(model, LaneSlots::Knots(first), count, s)
    };
    if lane_groups(model, q, h, t_max, s, derivatives) {
        return;
    }
    for t in 1..t_max {
        knot_state_on_manifold(model, q, t, h, &mut s.pass_v, &mut s.pass_a, &mut s.next_v);
        let q_t = &q[t * nq..(t + 1) * nq];
        inverse_dynamics_derivatives(
            model,
            &mut s.ws,
            JointState::new(q_t, &s.pass_v, &s.pass_a),
            &mut s.knot_d[t - 1],
        );
    }
}

/// tau_t at every knot 1..T−1 into `s.knot_tau` ((T − 1) × nv).
pub(super) fn force_pass(model: &Model, q: &[f64], h: f64, t_max: usize, s: &mut Scratch) {
    let (nv, nq) = (model.nv(), model.nq());
    s.knot_tau.resize((t_max - 1) * nv, 0.0);
    if lane_groups(model, q, h, t_max, s, super::passes::lane_forces) {
        return;
    }
    for t in 1..t_max {
        knot_state_on_manifold(model, q, t, h, &mut s.pass_v, &mut s.pass_a, &mut s.next_v);
        inverse_dynamics(
            model,
            &mut s.ws,
            JointState::new(&q[t * nq..(t + 1) * nq], &s.pass_v, &s.pass_a),
            &mut s.knot_tau[(t - 1) * nv..t * nv],
        );
    }
}

/// Where the lanes model every force (`s.lanes_fit`): `pass` over knots 1..T−1 four at a
/// time, their states on the manifold loaded into the lanes first, and `true`; otherwise
/// `false`, nothing done.
#[inline(always)]
fn lane_groups(
    model: &Model,
    q: &[f64],
    h: f64,
    t_max: usize,
    s: &mut Scratch,
    pass: impl Fn(&Model, usize, usize, &mut Scratch),
) -> bool {
    if !s.lanes_fit {
        return false;
    }
    for first in (1..t_max).step_by(LANES) {
        let count = LANES.min(t_max - first);
        load_knots(model, q, h, first, count, s);
        pass(model, first, count, s);
    }
    true
}

/// Knots `first..first + count` of `q` (their states on the manifold) into the lanes, the last
/// one repeated in unused lanes.
fn load_knots(model: &Model, q: &[f64], h: f64, first: usize, count: usize, s: &mut Scratch) {
    let nq = model.nq();
    for lane in 0..LANES {
        let t = first + lane.min(count - 1);
        knot_state_on_manifold(model, q, t, h, &mut s.pass_v, &mut s.pass_a, &mut s.next_v);
        for (x, &y) in s.lane_q.iter_mut().zip(&q[t * nq..(t + 1) * nq]) {
            x.0[lane] = y;
        }
        set_state_lane(lane, s);
    }
}

/// The configuration at `s.curv_q[at..]` and the state in `s.pass_v`, `s.pass_a` into lane
/// `lane`.
fn set_lane(lane: usize, at: usize, s: &mut Scratch) {
    for (x, &y) in s.lane_q.iter_mut().zip(&s.curv_q[at..]) {
        x.0[lane] = y;
    }
    set_state_lane(lane, s);
}

/// The state in `s.pass_v`, `s.pass_a` into lane `lane`.
fn set_state_lane(lane: usize, s: &mut Scratch) {
    for i in 0..s.pass_v.len() {
        s.lane_v[i].0[lane] = s.pass_v[i];
        s.lane_a[i].0[lane] = s.pass_a[i];
    }
}

/// Adds the second-order term `Σ_j W_j ∇²tau_j` of knot t (W = `s.weights`) to the window
/// matrix `s.hw` (3nv × 3nv, the lower block triangle as [`super::curvature::knot_window`]
/// fills it), by forward differences of the W-weighted collocation Jacobian
/// `Wᵀ ∂tau_t/∂(δ_{t−1}, δ_t, δ_{t+1})` along each tangent direction of the window: 3nv
/// derivative passes, each at the window retracted by ε = 1e-7 along one direction. The
/// result is symmetrized. (The scalar path differentiates in q once per knot and carries the
/// (q, v, a) Hessians through the linear finite differences; on the manifold the differences
/// are not linear, and this also covers their curvature.)
pub(super) fn add_curvature(model: &Model, q: &[f64], t: usize, h: f64, s: &mut Scratch) {
    const EPS: f64 = 1e-7;
    let (nq, nv) = (model.nq(), model.nv());
    let w3 = 3 * nv;
    // g0 = Wᵀ dtau at the window itself.
    s.curv_g0.clear();
    s.curv_g0.resize(w3, 0.0);
    for (j, &w) in s.weights[..nv].iter().enumerate() {
        for c in 0..w3 {
            s.curv_g0[c] += w * s.dtau[j * w3 + c];
        }
    }
    s.curv_h.clear();
    s.curv_h.resize(w3 * w3, 0.0);
    // Batches of directions: four (one a lane) where the lanes fit the model, else one. Each
    // direction c gets the window retracted along it, `s.curv_q[l 3nq..(l + 1) 3nq]` for its
    // slot l in the batch (unused slots repeat the last direction).
    let batch = if s.lanes_fit { LANES } else { 1 };
    let window = &q[(t - 1) * nq..(t + 2) * nq];
    s.curv_q.resize(batch * 3 * nq, 0.0);
    for first in (0..w3).step_by(batch) {
        let count = batch.min(w3 - first);
        for slot in 0..batch {
            let c = first + slot.min(count - 1);
            let retracted = &mut s.curv_q[slot * 3 * nq..(slot + 1) * 3 * nq];
            retracted.copy_from_slice(window);
            s.curv_e.clear();
            s.curv_e.resize(nv, 0.0);
            s.curv_e[c % nv] = 1.0;
            let knot = c / nv;
            crate::dynamics::configuration::integrate(
                model,
                &mut retracted[knot * nq..(knot + 1) * nq],
                &s.curv_e,
                EPS,
            );
            let retracted = &s.curv_q[slot * 3 * nq..(slot + 1) * 3 * nq];
            knot_state_on_manifold(
                model,
                retracted,
                1,
                h,
                &mut s.pass_v,
                &mut s.pass_a,
                &mut s.next_v,
            );
            if s.lanes_fit {
                set_lane(slot, slot * 3 * nq + nq, s);
            } else {
                inverse_dynamics_derivatives(
                    model,
                    &mut s.ws,
                    JointState::new(&s.curv_q[nq..2 * nq], &s.pass_v, &s.pass_a),
                    &mut s.curv_d[0],
                );
            }
        }
        if s.lanes_fit {
            lane_derivatives(model, LaneSlots::Curvature, count, s);
        }
        for slot in 0..count {
            let retracted = &s.curv_q[slot * 3 * nq..(slot + 1) * 3 * nq];
            s.curv_blocks.clear();
            for k in 0..2 {
                difference_jacobians(
                    model,
                    &retracted[k * nq..(k + 1) * nq],
                    &retracted[(k + 1) * nq..(k + 2) * nq],
                    &mut s.diff_knot,
                );
                s.curv_blocks.extend_from_slice(&s.diff_knot);
            }
            let g = s.groups.len();
            crate::residual::transcription::collocation_jacobian_on_manifold(
                &s.curv_d[slot],
                h,
                &s.groups,
                &s.curv_blocks[..g],
                &s.curv_blocks[g..],
                w3,
                &mut s.curv_dtau,
            );
            let c = first + slot;
            for r in 0..w3 {
                let mut x = 0.0;
                for (j, &w) in s.weights[..nv].iter().enumerate() {
                    x += w * s.curv_dtau[j * w3 + r];
                }
                // Column c of the Hessian, row r.
                s.curv_h[r * w3 + c] = (x - s.curv_g0[r]) / EPS;
            }
        }
    }
    for kr in 0..3 {
        for i in 0..nv {
            let r = kr * nv + i;
            for c in 0..(kr + 1) * nv {
                s.hw[r * w3 + c] += 0.5 * (s.curv_h[r * w3 + c] + s.curv_h[c * w3 + r]);
            }
        }
    }
}
