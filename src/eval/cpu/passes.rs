//! The model layer over all knots of an evaluation, four knots at a time
//! ([`crate::dynamics::lanes`]), before the bands are assembled knot by knot.

use super::Scratch;
use crate::dynamics::lanes::{
    derivatives_lanes, forward_kinematics_lanes, inverse_dynamics_lanes,
    velocity_hessian_column_lanes, LaneWorkspace, LANES,
};
use crate::dynamics::Derivatives;
use crate::problem::transcription::knot_state;

/// The derivative pass (tau, Dq, Dv, M) at every knot 1..T−1 into `s.knot_d`, four knots at
/// a time through [`crate::dynamics::lanes`] (forward kinematics included); with `curvature`,
/// also the pass at q_t + ε e_k for every rotating dof k (forward differences in q for the
/// Newton curvature, ε = 1e-7 max(1, |q_tk|)) and the exact (v, v) Hessian columns. The last
/// group repeats its last knot in the unused lanes.
#[inline(always)]
pub(super) fn derivative_pass(
    n: usize,
    model: &crate::model::Model,
    q: &[f64],
    h: f64,
    t_max: usize,
    curvature: bool,
    s: &mut Scratch,
) {
    let knots = t_max - 1;
    s.lanes.get_or_insert_with(|| LaneWorkspace::new(model));
    if s.knot_d.len() != knots {
        s.knot_d.resize(knots, Derivatives::new(n));
    }
    if curvature && s.knot_d2.len() != n * knots {
        s.knot_d2.resize(n * knots, Derivatives::new(n));
        s.knot_eps.resize(n * knots, 0.0);
        s.knot_vv.resize(n * knots * n * n, 0.0);
    }
    for first in (1..t_max).step_by(LANES) {
        let count = LANES.min(t_max - first);
        load_lane_states(n, q, h, first, count, s);
        lane_derivatives(model, LaneSlots::Knots(first), count, s);
        let lanes = s.lanes.as_mut().expect("made above");
        if !curvature {
            continue;
        }
        // (v, v) columns first: they reuse the pass's velocities and composite inertias.
        for k in 0..n {
            if s.ws.translation_only[k] {
                continue;
            }
            let vv = &mut s.knot_vv[(k * knots + first - 1) * n * n..][..count * n * n];
            velocity_hessian_column_lanes(&s.ws, lanes, k, vv);
        }
        for k in 0..n {
            if s.ws.translation_only[k] {
                continue;
            }
            let saved = s.lane_q[k];
            for lane in 0..LANES {
                let t = first + lane.min(count - 1);
                let x = q[t * n + k];
                let perturbed = x + 1e-7 * x.abs().max(1.0);
                if lane < count {
                    s.knot_eps[k * knots + t - 1] = perturbed - x;
                }
                s.lane_q[k].0[lane] = perturbed;
            }
            lane_derivatives(model, LaneSlots::Perturbed(k * knots + first - 1), count, s);
            s.lane_q[k] = saved;
        }
    }
}

/// Knots `first..first + count` (q, v, a by finite differences) into the lanes' states, the
/// last one repeated in unused lanes.
#[inline(always)]
fn load_lane_states(n: usize, q: &[f64], h: f64, first: usize, count: usize, s: &mut Scratch) {
    for lane in 0..LANES {
        let t = first + lane.min(count - 1);
        knot_state(q, n, t, h, &mut s.pass_v, &mut s.pass_a);
        let q_t = &q[t * n..(t + 1) * n];
        for i in 0..n {
            s.lane_q[i].0[lane] = q_t[i];
            s.lane_v[i].0[lane] = s.pass_v[i];
            s.lane_a[i].0[lane] = s.pass_a[i];
        }
    }
}

/// tau_t at every knot 1..T−1 into `s.knot_tau` ((T − 1) × n), four knots at a time (the
/// merit-only evaluation's [`derivative_pass`]).
#[inline(always)]
pub(super) fn force_pass(
    n: usize,
    model: &crate::model::Model,
    q: &[f64],
    h: f64,
    t_max: usize,
    s: &mut Scratch,
) {
    s.lanes.get_or_insert_with(|| LaneWorkspace::new(model));
    s.knot_tau.resize((t_max - 1) * n, 0.0);
    for first in (1..t_max).step_by(LANES) {
        let count = LANES.min(t_max - first);
        load_lane_states(n, q, h, first, count, s);
        lane_forces(model, first, count, s);
    }
}

/// Where [`lane_derivatives`] writes its `count` results.
#[derive(Clone, Copy)]
pub(super) enum LaneSlots {
    /// `s.knot_d`, from knot `first` (the `usize`) on.
    Knots(usize),
    /// `s.curv_d`, from its start: the Newton curvature's directions ([`super::manifold`]).
    Curvature,
    /// `s.knot_d2`, from this index on: the passes at a perturbed coordinate of q.
    Perturbed(usize),
}

/// The derivative pass of the states in the lanes, forward kinematics included, into `count`
/// slots (also [`super::manifold`]'s).
#[inline(always)]
pub(super) fn lane_derivatives(
    model: &crate::model::Model,
    slots: LaneSlots,
    count: usize,
    s: &mut Scratch,
) {
    let lanes = s.lanes.get_or_insert_with(|| LaneWorkspace::new(model));
    forward_kinematics_lanes(model, &s.ws, lanes, &s.lane_q);
    let out = match slots {
        LaneSlots::Knots(first) => &mut s.knot_d[first - 1..first - 1 + count],
        LaneSlots::Curvature => &mut s.curv_d[..count],
        LaneSlots::Perturbed(start) => &mut s.knot_d2[start..start + count],
    };
    derivatives_lanes(model, &s.ws, lanes, &s.lane_q, &s.lane_v, &s.lane_a, out);
}

/// tau of knots `first..first + count` (their states in the lanes) into `s.knot_tau`.
#[inline(always)]
pub(super) fn lane_forces(
    model: &crate::model::Model,
    first: usize,
    count: usize,
    s: &mut Scratch,
) {
    let n = s.lane_v.len();
    let lanes = s.lanes.get_or_insert_with(|| LaneWorkspace::new(model));
    forward_kinematics_lanes(model, &s.ws, lanes, &s.lane_q);
    inverse_dynamics_lanes(
        model,
        &s.ws,
        lanes,
        &s.lane_q,
        &s.lane_v,
        &s.lane_a,
        &mut s.knot_tau[(first - 1) * n..(first - 1 + count) * n],
    );
}
