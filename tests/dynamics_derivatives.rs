//! Derivative blocks, mass matrix and site Jacobians against central finite differences, on
//! seeded random trees (hinges and slides, several joints per body, welded bodies, armature,
//! damping, springs).

use dircol::dynamics::{
    bias_force, forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives, mass_matrix,
    site_jacobian, site_position, velocity_hessian_column, Derivatives, Workspace,
};
use dircol::model::random::random_tree;
use dircol::model::Model;
use proptest::prelude::*;

fn random_vec(n: usize, seed: u64, scale: f64) -> Vec<f64> {
    // A small LCG keeps the test independent of rand's stream.
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
        })
        .collect()
}

fn tau(model: &Model, ws: &mut Workspace, q: &[f64], v: &[f64], a: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; model.nv()];
    inverse_dynamics(model, ws, q, v, a, &mut out).unwrap();
    out
}

/// Central differences of τ with respect to one of its arguments, nv × nv row-major.
fn fd_jacobian(
    model: &Model,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    which: usize,
    step: f64,
) -> Vec<f64> {
    let nv = model.nv();
    let mut ws = Workspace::new(model);
    let mut out = vec![0.0; nv * nv];
    for k in 0..nv {
        let mut args = [q.to_vec(), v.to_vec(), a.to_vec()];
        args[which][k] += step;
        let plus = tau(model, &mut ws, &args[0], &args[1], &args[2]);
        args[which][k] -= 2.0 * step;
        let minus = tau(model, &mut ws, &args[0], &args[1], &args[2]);
        for j in 0..nv {
            out[j * nv + k] = (plus[j] - minus[j]) / (2.0 * step);
        }
    }
    out
}

fn assert_close(name: &str, got: &[f64], want: &[f64], rel: f64, abs: f64) {
    let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= rel * scale + abs,
            "{name}[{i}]: analytic {g} vs finite difference {w} (scale {scale})"
        );
    }
}

fn check_model(model: &Model, seed: u64) {
    let nv = model.nv();
    let q = random_vec(nv, seed, 1.5);
    let v = random_vec(nv, seed + 1, 2.0);
    let a = random_vec(nv, seed + 2, 3.0);
    let mut ws = Workspace::new(model);
    let mut d = Derivatives::new(nv);
    inverse_dynamics_derivatives(model, &mut ws, &q, &v, &a, &mut d).unwrap();

    assert_close("tau", &d.tau, &tau(model, &mut ws, &q, &v, &a), 1e-13, 0.0);
    assert_close(
        "dtau_dq",
        &d.dtau_dq,
        &fd_jacobian(model, &q, &v, &a, 0, 1e-6),
        1e-6,
        0.0,
    );
    assert_close(
        "dtau_dv",
        &d.dtau_dv,
        &fd_jacobian(model, &q, &v, &a, 1, 1e-6),
        1e-6,
        0.0,
    );
    assert_close(
        "M",
        &d.mass_matrix,
        &fd_jacobian(model, &q, &v, &a, 2, 1e-3),
        1e-8,
        0.0,
    );

    // The standalone mass matrix and bias agree with the one-pass results.
    let mut m = vec![0.0; nv * nv];
    mass_matrix(model, &mut ws, &q, &mut m).unwrap();
    assert_close("mass_matrix", &m, &d.mass_matrix, 1e-13, 0.0);
    let mut bias = vec![0.0; nv];
    bias_force(model, &mut ws, &q, &v, &mut bias).unwrap();
    let passive: Vec<f64> = model
        .joints
        .iter()
        .enumerate()
        .map(|(j, jt)| jt.damping * v[j] + jt.stiffness * (q[j] - jt.springref))
        .collect();
    let zero = vec![0.0; nv];
    let tau0 = tau(model, &mut ws, &q, &v, &zero);
    let expected: Vec<f64> = tau0.iter().zip(&passive).map(|(t, p)| t - p).collect();
    assert_close("bias", &bias, &expected, 1e-13, 1e-13);

    // M is symmetric positive definite: vᵀ M v > 0 for the random v.
    for j in 0..nv {
        for k in 0..nv {
            assert!((m[j * nv + k] - m[k * nv + j]).abs() < 1e-14 * (1.0 + m[j * nv + k].abs()));
        }
    }
    let vmv: f64 = (0..nv)
        .map(|j| (0..nv).map(|k| v[j] * m[j * nv + k] * v[k]).sum::<f64>())
        .sum();
    assert!(vmv > 0.0, "vᵀMv = {vmv}");

    // Site Jacobians are the derivatives of the site positions.
    let mut jac = vec![0.0; 3 * nv];
    for s in 0..model.sites.len() {
        forward_kinematics(model, &mut ws, &q).unwrap();
        site_jacobian(model, &ws, s, &mut jac).unwrap();
        let mut fd = vec![0.0; 3 * nv];
        for k in 0..nv {
            let h = 1e-6;
            let mut qp = q.clone();
            qp[k] += h;
            forward_kinematics(model, &mut ws, &qp).unwrap();
            let p = site_position(model, &ws, s).unwrap();
            qp[k] -= 2.0 * h;
            forward_kinematics(model, &mut ws, &qp).unwrap();
            let dp = (p - site_position(model, &ws, s).unwrap()) / (2.0 * h);
            for r in 0..3 {
                fd[r * nv + k] = dp[r];
            }
        }
        assert_close("site jacobian", &jac, &fd, 1e-8, 0.0);
    }
}

#[test]
fn derivatives_match_finite_differences_on_random_trees() {
    for seed in 0..40 {
        let model = random_tree(1 + (seed as usize % 7), seed);
        check_model(&model, seed);
    }
}

#[test]
fn kinetic_energy_matches_sum_over_bodies() {
    // ½ vᵀ M v equals Σ_b ½ m_b |v_com|² + ½ ω_bᵀ I_b ω_b, computed from finite-difference
    // body velocities: an independent check of the composite-inertia mass matrix.
    for seed in 100..110 {
        let model = random_tree(5, seed);
        let nv = model.nv();
        let q = random_vec(nv, seed, 1.0);
        let v = random_vec(nv, seed + 7, 1.0);
        let mut ws = Workspace::new(&model);
        let mut m = vec![0.0; nv * nv];
        mass_matrix(&model, &mut ws, &q, &mut m).unwrap();
        let armature: f64 = (0..nv)
            .map(|j| model.joints[j].armature * v[j] * v[j])
            .sum();
        let vmv: f64 = (0..nv)
            .map(|j| (0..nv).map(|k| v[j] * m[j * nv + k] * v[k]).sum::<f64>())
            .sum::<f64>()
            - armature;
        let h = 1e-6;
        let qp: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q + h * v).collect();
        let qm: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q - h * v).collect();
        let mut ws_p = Workspace::new(&model);
        let mut ws_m = Workspace::new(&model);
        forward_kinematics(&model, &mut ws, &q).unwrap();
        forward_kinematics(&model, &mut ws_p, &qp).unwrap();
        forward_kinematics(&model, &mut ws_m, &qm).unwrap();
        let mut energy2 = 0.0;
        for (b, body) in model.bodies.iter().enumerate() {
            let com = |w: &Workspace| w.body_position(b) + w.body_rotation(b) * body.com;
            let vcom = (com(&ws_p) - com(&ws_m)) / (2.0 * h);
            // ω from the rotation's derivative: [ω] = Ṙ Rᵀ.
            let rdot = (ws_p.body_rotation(b) - ws_m.body_rotation(b)) * (0.5 / h);
            let r = ws.body_rotation(b);
            let skew = rdot * r.transpose();
            let omega = glam::DVec3::new(skew.y_axis.z, skew.z_axis.x, skew.x_axis.y);
            let inertia = r * body.inertia * r.transpose();
            energy2 += body.mass * vcom.length_squared() + omega.dot(inertia * omega);
        }
        assert!(
            (vmv - energy2).abs() < 1e-6 * (1.0 + energy2.abs()),
            "vᵀMv {vmv} vs 2T {energy2}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn derivatives_match_finite_differences_proptest(n in 1usize..9, seed in 1000u64..100000) {
        let model = random_tree(n, seed);
        check_model(&model, seed);
    }
}

#[test]
fn velocity_hessian_columns_match_differences_of_the_velocity_jacobian() {
    // ∂τ/∂v is affine in v, so a central difference of it is exact up to rounding.
    for seed in 0..40u64 {
        let model = random_tree(1 + (seed as usize % 7), seed);
        let nv = model.nv();
        let q = random_vec(nv, seed + 1, 1.5);
        let v = random_vec(nv, seed + 2, 2.0);
        let a = random_vec(nv, seed + 3, 3.0);
        let mut ws = Workspace::new(&model);
        let mut d = Derivatives::new(nv);
        let mut column = vec![0.0; nv * nv];
        for k in 0..nv {
            let step = 1e-3;
            let mut dv = |v: &[f64]| {
                inverse_dynamics_derivatives(&model, &mut ws, &q, v, &a, &mut d).unwrap();
                d.dtau_dv.clone()
            };
            let (mut plus, mut minus) = (v.clone(), v.clone());
            plus[k] += step;
            minus[k] -= step;
            let (hi, lo) = (dv(&plus), dv(&minus));
            let want: Vec<f64> = hi
                .iter()
                .zip(&lo)
                .map(|(p, m)| (p - m) / (2.0 * step))
                .collect();
            // The column reuses the kinematics of the last derivative pass (any v at this q).
            inverse_dynamics_derivatives(&model, &mut ws, &q, &v, &a, &mut d).unwrap();
            velocity_hessian_column(&mut ws, k, &mut column).unwrap();
            assert_close(
                &format!("seed {seed} column {k}"),
                &column,
                &want,
                1e-8,
                1e-8,
            );
        }
    }
}
