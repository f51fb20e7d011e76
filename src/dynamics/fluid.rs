//! MuJoCo's inertia-box fluid model (`mj_inertiaBoxFluidModel`, `<option density viscosity
//! wind>`): each body with mass is a box with its inertia, moving through a still (or windy)
//! medium; in the body's principal inertia frame, with ω and v its angular velocity and the
//! velocity of its centre of mass relative to the wind,
//!
//! ```text
//!     torque_i = −π d³ μ ω_i − ρ b_i (b_j⁴ + b_k⁴)/64 |ω_i| ω_i
//!     force_i  = −3π d μ v_i − ½ ρ b_j b_k |v_i| v_i
//! ```
//!
//! with b the box's sides (`b_0 = √(6 (I_1 + I_2 − I_0)/m)`, ...) and d their mean. The
//! generalized force `Jᵀ(force, torque)` at the centre of mass is passive, so it enters τ with
//! a minus sign. Its derivatives in the derivative pass are central differences (on the
//! manifold for q): fluid models are small and the term is smooth except where a velocity
//! component crosses zero (|x| x is C¹).

// The Jacobi rotations index rows and columns like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::kinematics::{forward_kinematics, Workspace};
use super::spatial::Force;
use crate::model::{Fluid, Model};
use glam::{DMat3, DVec3};

/// Adds `−Jᵀ f_fluid` (the fluid's generalized force, with τ's sign) to `tau`, after
/// [`forward_kinematics`] at q and an RNEA velocity pass (the workspace's `vel` are the bodies'
/// velocities).
pub(crate) fn add_fluid_forces(model: &Model, ws: &Workspace, fluid: &Fluid, tau: &mut [f64]) {
    for (b, body) in model.bodies.iter().enumerate() {
        let Some(dof) = ws.body_dof[b] else {
            continue;
        };
        if body.mass < 1e-15 {
            continue;
        }
        let (moments, axes) = principal(body.inertia);
        let side = |i: usize| {
            let (j, k) = ((i + 1) % 3, (i + 2) % 3);
            ((moments[j] + moments[k] - moments[i]).max(1e-15) / body.mass * 6.0).sqrt()
        };
        let boxes = [side(0), side(1), side(2)];
        let frame = ws.body_rot[b] * axes;
        let com = ws.body_pos[b] + ws.body_rot[b] * body.com;
        let twist = ws.vel[dof];
        let w = frame.transpose() * twist.w;
        let v = frame.transpose() * (twist.point_velocity(com) - fluid.wind);
        let (mut torque, mut force) = (DVec3::ZERO, DVec3::ZERO);
        if fluid.viscosity > 0.0 {
            let d = (boxes[0] + boxes[1] + boxes[2]) / 3.0;
            torque -= w * (std::f64::consts::PI * d * d * d * fluid.viscosity);
            force -= v * (3.0 * std::f64::consts::PI * d * fluid.viscosity);
        }
        if fluid.density > 0.0 {
            let rho = fluid.density;
            for i in 0..3 {
                let (j, k) = ((i + 1) % 3, (i + 2) % 3);
                force[i] -= 0.5 * rho * boxes[j] * boxes[k] * v[i].abs() * v[i];
                let arm = boxes[j].powi(4) + boxes[k].powi(4);
                torque[i] -= rho * boxes[i] * arm * w[i].abs() * w[i] / 64.0;
            }
        }
        let (force, torque) = (frame * force, frame * torque);
        // As a spatial force about the world origin, paired with each dof's axis.
        let spatial = Force {
            n: torque + com.cross(force),
            f: force,
        };
        for &k in ws.self_and_ancestors(dof) {
            tau[k] -= ws.axis[k].dot(spatial);
        }
    }
}

/// ∂/∂q (tangent increments) and ∂/∂v of the fluid term of τ by central differences, added to
/// the blocks (row-major nv × nv). `scratch` is a workspace of the model's topology.
pub(crate) fn add_fluid_derivatives(
    model: &Model,
    fluid: &Fluid,
    scratch: &mut Workspace,
    q: &[f64],
    v: &[f64],
    dq: &mut [f64],
    dv: &mut [f64],
) {
    let nv = model.nv();
    let term = |ws: &mut Workspace, q: &[f64], v: &[f64]| -> Vec<f64> {
        forward_kinematics(model, ws, q);
        super::rnea::rnea_passes(model, ws, v, None);
        let mut out = vec![0.0; nv];
        add_fluid_forces(model, ws, fluid, &mut out);
        out
    };
    let h = 1e-6;
    for k in 0..nv {
        let mut e = vec![0.0; nv];
        e[k] = 1.0;
        let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
        super::configuration::integrate(model, &mut qp, &e, h);
        super::configuration::integrate(model, &mut qm, &e, -h);
        let (plus, minus) = (term(scratch, &qp, v), term(scratch, &qm, v));
        let (mut vp, mut vm) = (v.to_vec(), v.to_vec());
        vp[k] += h;
        vm[k] -= h;
        let (vplus, vminus) = (term(scratch, q, &vp), term(scratch, q, &vm));
        for j in 0..nv {
            dq[j * nv + k] += (plus[j] - minus[j]) / (2.0 * h);
            dv[j * nv + k] += (vplus[j] - vminus[j]) / (2.0 * h);
        }
    }
}

/// Principal moments and axes (columns) of a symmetric 3 × 3 inertia, by cyclic Jacobi
/// rotations.
fn principal(inertia: DMat3) -> ([f64; 3], DMat3) {
    let mut a = inertia.to_cols_array_2d();
    let mut axes = DMat3::IDENTITY.to_cols_array_2d();
    for _ in 0..32 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off < 1e-300 {
            break;
        }
        for (p, r) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][r] == 0.0 {
                continue;
            }
            let theta = (a[r][r] - a[p][p]) / (2.0 * a[p][r]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // a ← Jᵀ a J with J the rotation in the (p, r) plane.
            for k in 0..3 {
                let (akp, akr) = (a[k][p], a[k][r]);
                a[k][p] = c * akp - s * akr;
                a[k][r] = s * akp + c * akr;
            }
            for k in 0..3 {
                let (apk, ark) = (a[p][k], a[r][k]);
                a[p][k] = c * apk - s * ark;
                a[r][k] = s * apk + c * ark;
            }
            for k in 0..3 {
                let (xp, xr) = (axes[p][k], axes[r][k]);
                axes[p][k] = c * xp - s * xr;
                axes[r][k] = s * xp + c * xr;
            }
        }
    }
    (
        [a[0][0], a[1][1], a[2][2]],
        DMat3::from_cols_array_2d(&axes),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_axes_diagonalize_the_inertia() {
        let i = DMat3::from_cols_array(&[0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2]);
        let (m, r) = principal(i);
        let d = r.transpose() * i * r;
        for a in 0..3 {
            for b in 0..3 {
                let want = if a == b { m[a] } else { 0.0 };
                assert!((d.col(b)[a] - want).abs() < 1e-14, "{d:?}");
            }
        }
        assert!((r.determinant().abs() - 1.0).abs() < 1e-14);
    }
}
