//! The configuration manifold: MuJoCo's `mj_integratePos` and `mj_differentiatePos`, and the
//! Jacobians of the difference with respect to tangent increments.
//!
//! Hinge and slide coordinates add; a ball joint's quaternion (w, x, y, z) is moved in its body
//! frame, `q ⊕ δ = q · exp(δ)`; a free joint's position adds in the world frame and its
//! quaternion moves as a ball's. The difference is the inverse: `q₂ ⊖ q₁ = log(q₁⁻¹ q₂)` for a
//! quaternion (MuJoCo's `mju_subQuat`, the angle wrapped to [−π, π]), so that
//! `q₁ ⊕ (q₂ ⊖ q₁) = q₂`. A trajectory's velocities are `v_t = (q_t ⊖ q_{t−1}) / h`; the solver's
//! steps are tangent increments δ (nv per knot) applied with ⊕.

use crate::model::{JointKind, Model};
use glam::{DMat3, DQuat, DVec3};

/// `q ← q ⊕ scale·v` (MuJoCo's `mj_integratePos`; quaternions come out normalized). q has nq
/// entries, v nv.
pub fn integrate(model: &Model, q: &mut [f64], v: &[f64], scale: f64) {
    let (mut qa, mut da) = (0, 0);
    for joint in &model.joints {
        match joint.kind {
            JointKind::Hinge | JointKind::Slide => q[qa] += scale * v[da],
            JointKind::Ball => integrate_quaternion(&mut q[qa..qa + 4], &v[da..da + 3], scale),
            JointKind::Free => {
                for i in 0..3 {
                    q[qa + i] += scale * v[da + i];
                }
                integrate_quaternion(&mut q[qa + 3..qa + 7], &v[da + 3..da + 6], scale);
            }
        }
        qa += joint.kind.nq();
        da += joint.kind.nv();
    }
}

/// `v = (q2 ⊖ q1) / h` (MuJoCo's `mj_differentiatePos`). q1, q2 have nq entries, v nv.
pub fn differentiate(model: &Model, q1: &[f64], q2: &[f64], h: f64, v: &mut [f64]) {
    let (mut qa, mut da) = (0, 0);
    for joint in &model.joints {
        match joint.kind {
            JointKind::Hinge | JointKind::Slide => v[da] = (q2[qa] - q1[qa]) / h,
            JointKind::Ball => {
                let w = quaternion_difference(&q1[qa..qa + 4], &q2[qa..qa + 4]) / h;
                v[da..da + 3].copy_from_slice(&w.to_array());
            }
            JointKind::Free => {
                for i in 0..3 {
                    v[da + i] = (q2[qa + i] - q1[qa + i]) / h;
                }
                let w = quaternion_difference(&q1[qa + 3..qa + 7], &q2[qa + 3..qa + 7]) / h;
                v[da + 3..da + 6].copy_from_slice(&w.to_array());
            }
        }
        qa += joint.kind.nq();
        da += joint.kind.nv();
    }
}

/// A step on a trajectory: `out_k = q_k ⊕ step_k` for every knot k of `q` (nq numbers a knot;
/// `step` has nv numbers a knot and may be longer, e.g. padded to knot pairs). For hinge and
/// slide models this is the plain sum.
pub fn retract_trajectory(model: &Model, q: &[f64], step: &[f64], out: &mut [f64]) {
    let (nq, nv) = (model.nq(), model.nv());
    if model.is_scalar() {
        for (o, (x, s)) in out.iter_mut().zip(q.iter().zip(step)) {
            *o = x + s;
        }
        return;
    }
    out.copy_from_slice(q);
    for (k, knot) in out.chunks_exact_mut(nq).enumerate() {
        integrate(model, knot, &step[k * nv..(k + 1) * nv], 1.0);
    }
}

/// [`retract_trajectory`] in place: `q_k ← q_k ⊕ step_k`.
pub fn retract_trajectory_in_place(model: &Model, q: &mut [f64], step: &[f64]) {
    let (nq, nv) = (model.nq(), model.nv());
    if model.is_scalar() {
        q.iter_mut().zip(step).for_each(|(x, s)| *x += s);
        return;
    }
    for (k, knot) in q.chunks_exact_mut(nq).enumerate() {
        integrate(model, knot, &step[k * nv..(k + 1) * nv], 1.0);
    }
}

/// Normalizes every quaternion of q in place (MuJoCo's `mj_normalizeQuat`); a zero quaternion
/// becomes the identity.
pub fn normalize(model: &Model, q: &mut [f64]) {
    for at in quaternion_addresses(model) {
        let r = super::kinematics::unit_quaternion(&q[at..at + 4]);
        q[at..at + 4].copy_from_slice(&[r.w, r.x, r.y, r.z]);
    }
}

/// Where each rotation group's quaternion starts in q (a ball joint's coordinates, a free
/// joint's last four), in joint order: the order of [`rotation_groups`].
fn quaternion_addresses(model: &Model) -> impl Iterator<Item = usize> + '_ {
    let mut qa = 0;
    model.joints.iter().filter_map(move |joint| {
        let at = match joint.kind {
            JointKind::Ball => Some(qa),
            JointKind::Free => Some(qa + 3),
            _ => None,
        };
        qa += joint.kind.nq();
        at
    })
}

/// The 3 × 3 blocks of `∂(q2 ⊖ q1)/∂δ1` and `∂(q2 ⊖ q1)/∂δ2` for each rotation group
/// (ball, a free joint's rotations), in joint order: `(−J_l⁻¹(θ), J_r⁻¹(θ))` with
/// θ = q2 ⊖ q1. Every other dof's pair is (−1, 1).
pub fn difference_jacobians(model: &Model, q1: &[f64], q2: &[f64], out: &mut Vec<[DMat3; 2]>) {
    out.clear();
    for at in quaternion_addresses(model) {
        let theta = quaternion_difference(&q1[at..at + 4], &q2[at..at + 4]);
        let right = right_jacobian_inverse(theta);
        // J_l⁻¹(θ) = J_r⁻¹(θ)ᵀ.
        out.push([-right.transpose(), right]);
    }
}

/// The first dof of each rotation group (ball joints, free joints' rotations), in joint order:
/// the order of [`difference_jacobians`]' blocks.
pub fn rotation_groups(model: &Model) -> Vec<usize> {
    let mut groups = Vec::new();
    let mut da = 0;
    for joint in &model.joints {
        match joint.kind {
            JointKind::Ball => groups.push(da),
            JointKind::Free => groups.push(da + 3),
            _ => {}
        }
        da += joint.kind.nv();
    }
    groups
}

/// The rotation vector θ with `q1 · exp(θ) = q2` (MuJoCo's `mju_subQuat(·, q2, q1)`).
pub fn quaternion_difference(q1: &[f64], q2: &[f64]) -> DVec3 {
    let a = DQuat::from_xyzw(q1[1], q1[2], q1[3], q1[0]);
    let b = DQuat::from_xyzw(q2[1], q2[2], q2[3], q2[0]);
    // conjugate(a) · b; MuJoCo does not normalize here: the angle below is scale-free.
    let d = a.conjugate() * b;
    let axis = DVec3::new(d.x, d.y, d.z);
    let s = axis.length();
    if s == 0.0 {
        return DVec3::ZERO;
    }
    let mut angle = 2.0 * s.atan2(d.w);
    if angle > std::f64::consts::PI {
        angle -= 2.0 * std::f64::consts::PI;
    }
    axis * (angle / s)
}

/// `q ← normalize(q) · exp(scale·w)` (MuJoCo's `mju_quatIntegrate`).
fn integrate_quaternion(q: &mut [f64], w: &[f64], scale: f64) {
    let r = super::kinematics::unit_quaternion(q);
    let w = DVec3::new(w[0], w[1], w[2]);
    let n = w.length();
    let step = if n > 0.0 {
        DQuat::from_axis_angle(w / n, scale * n)
    } else {
        DQuat::IDENTITY
    };
    let out = r * step;
    q.copy_from_slice(&[out.w, out.x, out.y, out.z]);
}

/// The inverse right Jacobian of SO(3) (series near 0):
///
/// ```text
///     J_r⁻¹(θ) = I + ½ K + (1/|θ|² − (1 + cos|θ|)/(2|θ| sin|θ|)) K²,   K = skew(θ)
/// ```
pub fn right_jacobian_inverse(theta: DVec3) -> DMat3 {
    let t2 = theta.length_squared();
    let k = skew(theta);
    let c = if t2 < 1e-8 {
        1.0 / 12.0 + t2 / 720.0
    } else {
        let t = t2.sqrt();
        1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    DMat3::IDENTITY + k * 0.5 + (k * k) * c
}

fn skew(w: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, w.z, -w.y),
        DVec3::new(-w.z, 0.0, w.x),
        DVec3::new(w.y, -w.x, 0.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ball_model() -> Model {
        let xml = r#"<mujoco><worldbody><body><freejoint/><geom size="0.1"/>
            <body pos="0 0 0.3"><joint type="ball"/><geom size="0.1"/>
            <body pos="0 0 0.3"><joint axis="0 1 0"/><geom size="0.1"/></body></body></body>
            </worldbody></mujoco>"#;
        crate::model::mjcf::parse(xml).unwrap()
    }

    /// The ball model's reference configuration with the free joint's quaternion set to
    /// `quat`, normalized.
    fn ball_configuration(m: &Model, quat: [f64; 4]) -> Vec<f64> {
        let mut q = m.reference_configuration();
        q[3..7].copy_from_slice(&quat);
        normalize(m, &mut q);
        q
    }

    #[test]
    fn integrate_then_differentiate_gives_back_the_velocity() {
        let m = ball_model();
        let q = ball_configuration(&m, [0.9, 0.1, -0.3, 0.2]);
        let v = [0.3, -0.2, 0.1, 1.2, -0.7, 0.4, 0.5, 0.9, -1.1, 0.8];
        let mut q2 = q.clone();
        integrate(&m, &mut q2, &v, 0.1);
        let mut back = [0.0; 10];
        differentiate(&m, &q, &q2, 0.1, &mut back);
        for (a, b) in v.iter().zip(back) {
            assert!((a - b).abs() < 1e-12, "{a} {b}");
        }
    }

    #[test]
    fn difference_jacobians_match_central_differences() {
        let m = ball_model();
        let q1 = ball_configuration(&m, [0.8, 0.3, -0.2, 0.4]);
        let mut q2 = q1.clone();
        integrate(
            &m,
            &mut q2,
            &[0.1, 0.2, 0.3, 1.5, -0.9, 0.6, 0.7, -1.3, 0.4, 0.2],
            1.0,
        );
        let mut blocks = Vec::new();
        difference_jacobians(&m, &q1, &q2, &mut blocks);
        let eps = 1e-6;
        for (which, base) in [(0usize, &q1), (1, &q2)] {
            for d in 0..m.nv() {
                let mut e = vec![0.0; m.nv()];
                e[d] = eps;
                let (mut plus, mut minus) = (base.clone(), base.clone());
                integrate(&m, &mut plus, &e, 1.0);
                integrate(&m, &mut minus, &e, -1.0);
                let (mut vp, mut vm) = (vec![0.0; m.nv()], vec![0.0; m.nv()]);
                let pair = |p: &Vec<f64>| {
                    if which == 0 {
                        (p.clone(), q2.clone())
                    } else {
                        (q1.clone(), p.clone())
                    }
                };
                let (a, b) = pair(&plus);
                differentiate(&m, &a, &b, 1.0, &mut vp);
                let (a, b) = pair(&minus);
                differentiate(&m, &a, &b, 1.0, &mut vm);
                for r in 0..m.nv() {
                    let fd = (vp[r] - vm[r]) / (2.0 * eps);
                    // Analytic: groups at dofs 3..6 (free rotations) and 6..9 (ball).
                    let group = |lo: usize, g: usize| -> Option<f64> {
                        ((lo..lo + 3).contains(&r) && (lo..lo + 3).contains(&d))
                            .then(|| blocks[g][which].col(d - lo)[r - lo])
                    };
                    let want = group(3, 0).or_else(|| group(6, 1)).unwrap_or(if r == d {
                        if which == 0 {
                            -1.0
                        } else {
                            1.0
                        }
                    } else {
                        0.0
                    });
                    assert!(
                        (fd - want).abs() < 1e-7,
                        "side {which} d{d} r{r}: {fd} vs {want}"
                    );
                }
            }
        }
    }
}
