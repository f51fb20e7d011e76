//! Ball and free joints, and fixed tendons: the derivative blocks with respect to tangent
//! increments (q ⊕ δ, `dynamics::configuration`) against central differences on the manifold,
//! the (v, v) Hessian columns, the site Jacobians, and the tendon terms against their
//! definition. (Agreement with MuJoCo itself: `freeball` in tests/reference.rs.)

use dircol::dynamics::configuration::{differentiate, integrate, normalize};
use dircol::dynamics::{
    forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives, mass_matrix, site_jacobian,
    site_position, velocity_hessian_column, Derivatives, Workspace,
};
use dircol::model::{Model, Tendon};

fn model() -> Model {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
    dircol::model::load(format!("{dir}/freeball.xml")).unwrap()
}

/// The freeball model with a fixed tendon over the elbow and the hip, its length L = 0.7 q_elbow
/// − 0.4 q_hip (stiffness, damping, dead band, armature).
fn with_tendon(mut m: Model) -> Model {
    let (elbow, hip) = (
        m.joint_index("elbow").unwrap(),
        m.joint_index("hip").unwrap(),
    );
    m.tendons.push(Tendon {
        name: "couple".into(),
        joints: vec![(elbow, 0.7), (hip, -0.4)],
        stiffness: 2.0,
        springlength: [0.1, 0.3],
        damping: 0.3,
        armature: 0.05,
    });
    m
}

/// A configuration with rotated quaternions and every scalar joint moved.
fn configuration(m: &Model, seed: f64) -> Vec<f64> {
    let mut q = m.reference_configuration();
    let mut turn = vec![0.0; m.nv()];
    for (i, x) in turn.iter_mut().enumerate() {
        *x = (seed * (i as f64 + 1.3)).sin() * 1.4;
    }
    integrate(m, &mut q, &turn, 1.0);
    normalize(m, &mut q);
    q
}

fn vector(n: usize, seed: f64, scale: f64) -> Vec<f64> {
    (0..n)
        .map(|i| (seed * 1.7 + i as f64 * 0.91).cos() * scale)
        .collect()
}

fn tau(m: &Model, ws: &mut Workspace, q: &[f64], v: &[f64], a: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; m.nv()];
    inverse_dynamics(m, ws, q, v, a, &mut out).unwrap();
    out
}

fn assert_close(name: &str, got: &[f64], want: &[f64], tol: f64) {
    let scale = want.iter().fold(1.0f64, |s, x| s.max(x.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol * scale,
            "{name}[{i}]: analytic {g} vs finite difference {w}"
        );
    }
}

fn check(m: &Model, seed: f64) {
    let nv = m.nv();
    let q = configuration(m, seed);
    let v = vector(nv, seed, 1.5);
    let a = vector(nv, seed + 0.5, 2.0);
    let mut ws = Workspace::new(m);
    let mut d = Derivatives::new(nv);
    inverse_dynamics_derivatives(m, &mut ws, &q, &v, &a, &mut d).unwrap();
    assert_close("tau", &d.tau, &tau(m, &mut ws, &q, &v, &a), 1e-13);
    let h = 1e-6;
    let (mut fq, mut fv, mut fa) = (vec![0.0; nv * nv], vec![0.0; nv * nv], vec![0.0; nv * nv]);
    for k in 0..nv {
        let mut e = vec![0.0; nv];
        e[k] = 1.0;
        let (mut qp, mut qm) = (q.clone(), q.clone());
        integrate(m, &mut qp, &e, h);
        integrate(m, &mut qm, &e, -h);
        let shifted = |x: &[f64], s: f64| -> Vec<f64> {
            x.iter()
                .enumerate()
                .map(|(i, xi)| xi + if i == k { s } else { 0.0 })
                .collect()
        };
        let cols = [
            (
                tau(m, &mut ws, &qp, &v, &a),
                tau(m, &mut ws, &qm, &v, &a),
                &mut fq,
            ),
            (
                tau(m, &mut ws, &q, &shifted(&v, h), &a),
                tau(m, &mut ws, &q, &shifted(&v, -h), &a),
                &mut fv,
            ),
            (
                tau(m, &mut ws, &q, &v, &shifted(&a, h)),
                tau(m, &mut ws, &q, &v, &shifted(&a, -h)),
                &mut fa,
            ),
        ];
        for (plus, minus, out) in cols {
            for j in 0..nv {
                out[j * nv + k] = (plus[j] - minus[j]) / (2.0 * h);
            }
        }
    }
    assert_close("dtau_dq", &d.dtau_dq, &fq, 1e-7);
    assert_close("dtau_dv", &d.dtau_dv, &fv, 1e-7);
    assert_close("M", &d.mass_matrix, &fa, 1e-7);
    let mut mm = vec![0.0; nv * nv];
    mass_matrix(m, &mut ws, &q, &mut mm).unwrap();
    assert_close("mass_matrix", &mm, &d.mass_matrix, 1e-13);

    // (v, v) Hessian columns: differences of ∂τ/∂v along e_k (without fluid forces, which are
    // not quadratic in v: `velocity_hessian_column` documents it).
    for k in (0..nv).filter(|_| !m.fluid.is_active()) {
        inverse_dynamics_derivatives(m, &mut ws, &q, &v, &a, &mut d).unwrap();
        let mut column = vec![0.0; nv * nv];
        velocity_hessian_column(&mut ws, k, &mut column).unwrap();
        let (mut dp, mut dm) = (Derivatives::new(nv), Derivatives::new(nv));
        let mut vp = v.clone();
        vp[k] += 1e-4;
        inverse_dynamics_derivatives(m, &mut ws, &q, &vp, &a, &mut dp).unwrap();
        vp[k] -= 2e-4;
        inverse_dynamics_derivatives(m, &mut ws, &q, &vp, &a, &mut dm).unwrap();
        let fd: Vec<f64> = dp
            .dtau_dv
            .iter()
            .zip(&dm.dtau_dv)
            .map(|(p, n)| (p - n) / 2e-4)
            .collect();
        assert_close(&format!("velocity hessian column {k}"), &column, &fd, 1e-8);
    }

    // Site Jacobians: d/dε p(q ⊕ ε e_k).
    let mut jac = vec![0.0; 3 * nv];
    for s in 0..m.sites.len() {
        forward_kinematics(m, &mut ws, &q).unwrap();
        site_jacobian(m, &ws, s, &mut jac).unwrap();
        let mut fd = vec![0.0; 3 * nv];
        for k in 0..nv {
            let mut e = vec![0.0; nv];
            e[k] = 1.0;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            integrate(m, &mut qp, &e, h);
            integrate(m, &mut qm, &e, -h);
            forward_kinematics(m, &mut ws, &qp).unwrap();
            let p = site_position(m, &ws, s).unwrap();
            forward_kinematics(m, &mut ws, &qm).unwrap();
            let dp = (p - site_position(m, &ws, s).unwrap()) / (2.0 * h);
            for r in 0..3 {
                fd[r * nv + k] = dp[r];
            }
        }
        assert_close(&format!("site {s} jacobian"), &jac, &fd, 1e-8);
    }
}

#[test]
fn free_and_ball_joint_derivatives_are_tangent_derivatives() {
    let m = model();
    assert_eq!((m.nq(), m.nv()), (14, 12));
    for seed in [0.3, 1.1, 2.9] {
        check(&m, seed);
    }
}

#[test]
fn tendon_terms_enter_tau_and_its_derivatives() {
    let plain = model();
    let m = with_tendon(plain.clone());
    for seed in [0.3, 1.1] {
        check(&m, seed);
    }
    // τ with the tendon = τ without + c (k·stretch + b·L̇ + armature·cᵀa).
    let q = configuration(&m, 0.7);
    let (v, a) = (vector(m.nv(), 0.7, 1.5), vector(m.nv(), 1.2, 2.0));
    let dofs = m.dof_addresses();
    let qpos = m.qpos_addresses();
    let (elbow, hip) = (
        m.joint_index("elbow").unwrap(),
        m.joint_index("hip").unwrap(),
    );
    let c = [(elbow, 0.7), (hip, -0.4)];
    let length: f64 = c.iter().map(|&(j, k)| k * q[qpos[j]]).sum();
    let rate: f64 = c.iter().map(|&(j, k)| k * v[dofs[j]]).sum();
    let accel: f64 = c.iter().map(|&(j, k)| k * a[dofs[j]]).sum();
    let stretch = if length > 0.3 {
        length - 0.3
    } else if length < 0.1 {
        length - 0.1
    } else {
        0.0
    };
    let force = 2.0 * stretch + 0.3 * rate + 0.05 * accel;
    let mut expected = tau(&plain, &mut Workspace::new(&plain), &q, &v, &a);
    for &(j, k) in &c {
        expected[dofs[j]] += k * force;
    }
    let got = tau(&m, &mut Workspace::new(&m), &q, &v, &a);
    assert_close("tau with tendon", &got, &expected, 1e-13);
    assert!(force.abs() > 0.1, "the case exercises the tendon: {force}");
}

#[test]
fn differentiate_inverts_integrate_on_the_model() {
    let m = model();
    let q = configuration(&m, 0.4);
    let v = vector(m.nv(), 0.4, 2.0);
    let mut q2 = q.clone();
    integrate(&m, &mut q2, &v, 0.01);
    let mut back = vec![0.0; m.nv()];
    differentiate(&m, &q, &q2, 0.01, &mut back);
    assert_close("velocity", &back, &v, 1e-10);
}

/// MuJoCo's inertia-box fluid forces (tests/data/fluid.xml: density, viscosity and wind on a
/// free body with a fin): the derivative blocks, which take the fluid term by differences,
/// against central differences of τ; the agreement with MuJoCo is `fluid` in tests/reference.rs.
#[test]
fn fluid_forces_enter_the_derivative_blocks() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
    let m = dircol::model::load(format!("{dir}/fluid.xml")).unwrap();
    assert!(m.fluid.is_active());
    for seed in [0.3, 1.7] {
        check(&m, seed);
    }
}
