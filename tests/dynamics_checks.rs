//! The argument checks of the public dynamics entry points: every slice of the wrong length,
//! a site past the model's, a workspace of another model and a velocity Hessian column without
//! its derivative pass give an `Err` naming what is wrong; with the right arguments the checked
//! functions give the numbers of the unchecked passes (the four-knot lanes, which have no
//! checks, stand in for them).

use dircol::dynamics::lanes::{
    derivatives_lanes, forward_kinematics_lanes, inverse_dynamics_lanes, LaneWorkspace, F4,
};
use dircol::dynamics::{
    bias_force, forward_kinematics, inverse_dynamics, inverse_dynamics_derivatives,
    inverse_dynamics_derivatives_at_same_q, mass_matrix, site_jacobian, site_position,
    velocity_hessian_column, Derivatives, DynamicsError, Workspace,
};
use dircol::model::{self, Model};

fn arm7() -> Model {
    model::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/arm7.xml")).unwrap()
}

fn state(n: usize, phase: f64) -> Vec<f64> {
    (0..n).map(|i| (phase + 0.7 * i as f64).sin()).collect()
}

fn length(argument: &'static str, expected: usize, actual: usize) -> DynamicsError {
    DynamicsError::Length {
        argument,
        expected,
        actual,
    }
}

#[test]
fn a_short_q_is_an_error_naming_it_not_a_panic() {
    let model = arm7();
    assert_eq!(model.nv(), 7);
    let mut ws = Workspace::new(&model);
    let (v, a, mut tau) = (state(7, 1.0), state(7, 2.0), vec![0.0; 7]);
    let err = inverse_dynamics(&model, &mut ws, &[0.1, 0.2, 0.3], &v, &a, &mut tau).unwrap_err();
    assert_eq!(err, length("q", 7, 3));
    assert_eq!(err.to_string(), "q has length 3, expected 7");
    assert!(
        tau.iter().all(|&t| t == 0.0),
        "nothing is written on an error"
    );
}

#[test]
fn every_wrong_length_is_an_error() {
    let model = arm7();
    let n = model.nv();
    let mut ws = Workspace::new(&model);
    let (q, v, a) = (state(n, 0.3), state(n, 1.0), state(n, 2.0));
    let (short, long) = (vec![0.0; n - 1], vec![0.0; n + 1]);
    let mut d = Derivatives::new(n);
    let mut buf = vec![0.0; n];
    let mut square = vec![0.0; n * n];
    for bad in [&short, &long] {
        let k = bad.len();
        assert_eq!(
            forward_kinematics(&model, &mut ws, bad),
            Err(length("q", n, k))
        );
        for (arg, (q, v, a)) in [
            ("q", (bad, &v, &a)),
            ("v", (&q, bad, &a)),
            ("a", (&q, &v, bad)),
        ] {
            assert_eq!(
                inverse_dynamics(&model, &mut ws, q, v, a, &mut buf),
                Err(length(arg, n, k))
            );
            assert_eq!(
                inverse_dynamics_derivatives(&model, &mut ws, q, v, a, &mut d),
                Err(length(arg, n, k))
            );
            assert_eq!(
                inverse_dynamics_derivatives_at_same_q(&model, &mut ws, q, v, a, &mut d),
                Err(length(arg, n, k))
            );
        }
        let mut out = bad.clone();
        assert_eq!(
            inverse_dynamics(&model, &mut ws, &q, &v, &a, &mut out),
            Err(length("tau", n, k))
        );
        assert_eq!(
            bias_force(&model, &mut ws, bad, &v, &mut buf),
            Err(length("q", n, k))
        );
        assert_eq!(
            bias_force(&model, &mut ws, &q, bad, &mut buf),
            Err(length("v", n, k))
        );
        assert_eq!(
            bias_force(&model, &mut ws, &q, &v, &mut out),
            Err(length("bias", n, k))
        );
        assert_eq!(
            mass_matrix(&model, &mut ws, bad, &mut square),
            Err(length("q", n, k))
        );
        assert_eq!(
            mass_matrix(&model, &mut ws, &q, &mut out),
            Err(length("out", n * n, k))
        );
        assert_eq!(
            site_jacobian(&model, &ws, 0, &mut out),
            Err(length("out", 3 * n, k))
        );
    }
    // Each buffer of a Derivatives of the wrong size.
    let mut small = Derivatives::new(n);
    small.tau.pop();
    assert_eq!(
        inverse_dynamics_derivatives(&model, &mut ws, &q, &v, &a, &mut small),
        Err(length("out.tau", n, n - 1))
    );
    for field in 1..4 {
        let mut d = Derivatives::new(n);
        let (name, x) = match field {
            1 => ("out.dtau_dq", &mut d.dtau_dq),
            2 => ("out.dtau_dv", &mut d.dtau_dv),
            _ => ("out.mass_matrix", &mut d.mass_matrix),
        };
        x.truncate(n);
        assert_eq!(
            inverse_dynamics_derivatives(&model, &mut ws, &q, &v, &a, &mut d),
            Err(length(name, n * n, n))
        );
    }
    forward_kinematics(&model, &mut ws, &q).unwrap();
    assert_eq!(
        velocity_hessian_column(&mut ws, 0, &mut buf),
        Err(length("out", n * n, n))
    );
}

#[test]
fn a_site_or_dof_past_the_model_and_a_foreign_workspace_are_errors() {
    let model = arm7();
    let n = model.nv();
    let mut ws = Workspace::new(&model);
    forward_kinematics(&model, &mut ws, &state(n, 0.3)).unwrap();
    let sites = model.sites.len();
    let past = DynamicsError::Index {
        argument: "site",
        index: sites,
        count: sites,
    };
    assert_eq!(site_position(&model, &ws, sites), Err(past.clone()));
    let mut jac = vec![0.0; 3 * n];
    assert_eq!(site_jacobian(&model, &ws, sites, &mut jac), Err(past));
    let mut column = vec![0.0; n * n];
    inverse_dynamics_derivatives(
        &model,
        &mut ws,
        &state(n, 0.3),
        &state(n, 1.0),
        &state(n, 2.0),
        &mut Derivatives::new(n),
    )
    .unwrap();
    assert_eq!(
        velocity_hessian_column(&mut ws, n, &mut column),
        Err(DynamicsError::Index {
            argument: "k",
            index: n,
            count: n,
        })
    );

    let cartpole =
        model::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/cartpole.xml")).unwrap();
    let mut other = Workspace::new(&cartpole);
    let err = forward_kinematics(&model, &mut other, &state(n, 0.3)).unwrap_err();
    assert!(
        matches!(
            err,
            DynamicsError::Workspace {
                expected: 7,
                actual: 2,
                ..
            }
        ),
        "{err}"
    );
    assert!(site_position(&model, &other, 0).is_err());
}

#[test]
fn a_velocity_hessian_column_needs_its_derivative_pass() {
    let model = arm7();
    let n = model.nv();
    let (q, v, a) = (state(n, 0.3), state(n, 1.0), state(n, 2.0));
    let mut ws = Workspace::new(&model);
    let mut column = vec![0.0; n * n];
    let mut d = Derivatives::new(n);
    // A fresh workspace has neither kinematics nor composite inertias.
    assert_eq!(
        velocity_hessian_column(&mut ws, 0, &mut column),
        Err(DynamicsError::NoDerivativePass)
    );
    assert_eq!(
        inverse_dynamics_derivatives_at_same_q(&model, &mut ws, &q, &v, &a, &mut d),
        Err(DynamicsError::NoKinematics)
    );
    // Forward kinematics alone is not enough, and it invalidates an earlier pass.
    forward_kinematics(&model, &mut ws, &q).unwrap();
    assert_eq!(
        velocity_hessian_column(&mut ws, 0, &mut column),
        Err(DynamicsError::NoDerivativePass)
    );
    inverse_dynamics_derivatives_at_same_q(&model, &mut ws, &q, &v, &a, &mut d).unwrap();
    velocity_hessian_column(&mut ws, 0, &mut column).unwrap();
    let first = column.clone();
    // Columns may be taken one after another; the mass matrix's pass serves as well.
    velocity_hessian_column(&mut ws, 1, &mut column).unwrap();
    mass_matrix(&model, &mut ws, &q, &mut vec![0.0; n * n]).unwrap();
    velocity_hessian_column(&mut ws, 0, &mut column).unwrap();
    assert_eq!(column, first);
    forward_kinematics(&model, &mut ws, &v).unwrap();
    assert_eq!(
        velocity_hessian_column(&mut ws, 0, &mut column),
        Err(DynamicsError::NoDerivativePass)
    );
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs())))
}

#[test]
fn with_the_right_lengths_the_numbers_are_those_of_the_unchecked_passes() {
    for name in ["cartpole", "acrobot", "arm7", "walker"] {
        let path = format!("{}/models/{name}.xml", env!("CARGO_MANIFEST_DIR"));
        let model = model::load(path).unwrap();
        let n = model.nv();
        let (q, v, a) = (state(n, 0.3), state(n, 1.0), state(n, 2.0));
        let mut ws = Workspace::new(&model);
        let mut d = Derivatives::new(n);
        inverse_dynamics_derivatives(&model, &mut ws, &q, &v, &a, &mut d).unwrap();
        let mut tau = vec![0.0; n];
        inverse_dynamics(&model, &mut ws, &q, &v, &a, &mut tau).unwrap();
        let mut m = vec![0.0; n * n];
        mass_matrix(&model, &mut ws, &q, &mut m).unwrap();
        let mut bias = vec![0.0; n];
        bias_force(&model, &mut ws, &q, &v, &mut bias).unwrap();

        let mut lw = LaneWorkspace::new(&model);
        let lanes = |x: &[f64]| x.iter().map(|&x| F4::splat(x)).collect::<Vec<_>>();
        let (q4, v4, a4) = (lanes(&q), lanes(&v), lanes(&a));
        forward_kinematics_lanes(&model, &ws, &mut lw, &q4);
        let mut unchecked = vec![Derivatives::new(n)];
        derivatives_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut unchecked);
        let want = &unchecked[0];
        assert!(close(&d.tau, &want.tau), "{name}: tau");
        assert!(close(&d.dtau_dq, &want.dtau_dq), "{name}: dtau_dq");
        assert!(close(&d.dtau_dv, &want.dtau_dv), "{name}: dtau_dv");
        assert!(close(&d.mass_matrix, &want.mass_matrix), "{name}: M");
        assert!(close(&tau, &want.tau), "{name}: inverse_dynamics");
        assert!(close(&m, &want.mass_matrix), "{name}: mass_matrix");
        // The bias force is inverse dynamics at a = 0 without the passive and armature terms.
        let zero = vec![F4::ZERO; n];
        let mut tau0 = vec![0.0; n];
        inverse_dynamics_lanes(&model, &ws, &mut lw, &q4, &v4, &zero, &mut tau0);
        for (j, joint) in model.joints.iter().enumerate() {
            tau0[j] -= joint.damping * v[j] + joint.stiffness * (q[j] - joint.springref);
        }
        assert!(close(&bias, &tau0), "{name}: bias_force");

        // Sites: the body frame carries the site; the Jacobian maps v to the site's velocity
        // (a central difference along v).
        let h = 1e-6;
        for (s, site) in model.sites.iter().enumerate() {
            forward_kinematics(&model, &mut ws, &q).unwrap();
            let p = site_position(&model, &ws, s).unwrap();
            let frame = site.body.map_or(site.pos, |b| {
                ws.body_position(b) + ws.body_rotation(b) * site.pos
            });
            assert_eq!(p, frame, "{name}: site {s}");
            let mut jac = vec![0.0; 3 * n];
            site_jacobian(&model, &ws, s, &mut jac).unwrap();
            let at = |t: f64, ws: &mut Workspace| {
                let qt: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q + t * v).collect();
                forward_kinematics(&model, ws, &qt).unwrap();
                site_position(&model, ws, s).unwrap()
            };
            let dp = (at(h, &mut ws) - at(-h, &mut ws)) / (2.0 * h);
            for r in 0..3 {
                let jv: f64 = (0..n).map(|k| jac[r * n + k] * v[k]).sum();
                assert!(
                    (jv - dp[r]).abs() < 1e-6,
                    "{name}: site {s} Jacobian row {r}"
                );
            }
        }
    }
}
