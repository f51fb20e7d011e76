//! Trajectory optimization with a floating base (ball and free joints): the evaluator's
//! gradient with respect to tangent increments against central differences of the merit on
//! the manifold, and the falling-cat example (examples/free_floating_turn.toml).

use dircol::dynamics::configuration::{integrate, retract_trajectory};
use dircol::eval::{Bands, CpuEvaluator, Evaluation, Evaluator, Layout, Multipliers, Request};
use dircol::model::Model;
use dircol::problem::{Enforcement, Pin, Problem, StateTarget};
use std::sync::Arc;

fn cat() -> Arc<Model> {
    Arc::new(dircol::model::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/cat.xml")).unwrap())
}

/// Merit and (with bands) the gradient at q.
fn evaluate(problem: &Problem, q: &[f64], bands: bool) -> (f64, Vec<f64>) {
    let (merit, gradient, _) = evaluate_with(problem, q, bands, false);
    (merit, gradient)
}

/// Merit, gradient and the bands' Hessian (with the Newton curvature when `second_order`).
fn evaluate_with(
    problem: &Problem,
    q: &[f64],
    bands: bool,
    second_order: bool,
) -> (f64, Vec<f64>, Option<Bands>) {
    let layout = Layout::new(problem);
    let mult = Multipliers::new(&layout, 3.0);
    let mut b = Bands::without_curvature_cache(&layout);
    let mut out = Evaluation::default();
    CpuEvaluator.evaluate(&mut [Request {
        problem,
        layout: &layout,
        q,
        multipliers: &mult,
        bands: bands.then_some(&mut b),
        second_order,
        out: &mut out,
    }]);
    (out.merit, b.gradient.clone(), bands.then_some(b))
}

/// A wavy trajectory: each knot the reference configuration moved along a smooth tangent curve.
fn wavy(model: &Model, horizon: usize) -> Vec<f64> {
    let (nq, nv) = (model.nq(), model.nv());
    let mut q = Vec::with_capacity((horizon + 1) * nq);
    for k in 0..=horizon {
        let mut knot = model.reference_configuration();
        let s = k as f64 / horizon as f64;
        let turn: Vec<f64> = (0..nv)
            .map(|i| (3.0 * s + i as f64).sin() * (0.4 + 0.1 * i as f64))
            .collect();
        integrate(model, &mut knot, &turn, 1.0);
        q.extend(knot);
    }
    q
}

#[test]
fn gradient_is_the_tangent_derivative_of_the_merit() {
    let model = cat();
    let (nq, nv, t) = (model.nq(), model.nv(), 12);
    let mut turned = model.reference_configuration();
    integrate(
        &model,
        &mut turned,
        &[0.1, -0.2, 0.3, 0.8, -0.4, 0.6, 0.2, -0.1, 0.3],
        1.0,
    );
    for dynamics in [Enforcement::Hard, Enforcement::Soft(50.0)] {
        let mut problem = Problem::new(model.clone(), t)
            .with_timestep(0.25)
            .with_pin(0, model.reference_configuration());
        problem.dynamics = dynamics;
        problem.effort = vec![0.5, 1.0, 2.0];
        problem.configuration_targets.push(StateTarget {
            knot: t,
            target: turned.clone(),
            weights: (0..nv).map(|i| 1.0 + i as f64).collect(),
        });
        problem.velocity_targets.push(StateTarget {
            knot: t,
            target: vec![0.3; nv],
            weights: vec![2.0; nv],
        });
        problem.validate().unwrap();
        let q = wavy(&model, t);
        assert_eq!(q.len(), (t + 1) * nq);
        let (_, gradient) = evaluate(&problem, &q, true);
        // Central differences of a merit Φ carry a rounding error ~1e-16 Φ/ε besides their
        // O(ε²) truncation: the tolerance allows both.
        let eps = 1e-5;
        let merit = evaluate(&problem, &q, false).0;
        let noise = 1e-15 * merit / eps;
        let mut worst = 0.0f64;
        for i in nv..(t + 1) * nv {
            let mut e = vec![0.0; (t + 1) * nv];
            e[i] = eps;
            let mut plus = vec![0.0; q.len()];
            retract_trajectory(&model, &q, &e, &mut plus);
            e[i] = -eps;
            let mut minus = vec![0.0; q.len()];
            retract_trajectory(&model, &q, &e, &mut minus);
            let fd = (evaluate(&problem, &plus, false).0 - evaluate(&problem, &minus, false).0)
                / (2.0 * eps);
            let scale = fd.abs().max(1.0);
            worst = worst.max((2.0 * gradient[i] - fd).abs() / (scale * 1e-6 + noise));
        }
        assert!(
            worst < 1.0,
            "{dynamics:?}: gradient vs differences {worst:e} (of the tolerance)"
        );
        assert!(noise < 1e-4, "the case is well conditioned: merit {merit}");
    }
}

#[test]
fn pins_keep_their_quaternions() {
    let model = cat();
    let mut end = model.reference_configuration();
    integrate(
        &model,
        &mut end,
        &[0.0, 0.0, 0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0],
        1.0,
    );
    let problem = Problem::new(model.clone(), 10)
        .with_pin(0, model.reference_configuration())
        .with_pin(10, end.clone());
    let q = problem.initial_trajectory();
    let nq = model.nq();
    // The guess slerps: every quaternion unit, halfway turned halfway.
    for k in 0..=10 {
        let r = &q[k * nq + 3..k * nq + 7];
        let n: f64 = r.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-12, "knot {k}: |quat|² = {n}");
    }
    let half = &q[5 * nq + 3..5 * nq + 7];
    assert!((half[0] - 0.3f64.cos()).abs() < 1e-12, "{half:?}");
    assert_eq!(&q[10 * nq..], &end[..]);
    let _ = Pin { knot: 0, q: end };
}

/// The Newton Hessian (Gauss-Newton plus `Σ W ∇²tau` on the manifold) against the second
/// directional derivative of the merit along retracted lines, for soft dynamics (the merit is
/// then a plain sum of squares, Φ = |r|², and H ≈ ½ ∇²Φ up to the targets' own curvature,
/// which is zero on hinges and slides and small here).
#[test]
fn newton_hessian_is_the_tangent_hessian_of_the_merit() {
    let model = cat();
    let t = 8;
    let mut problem = Problem::new(model.clone(), t)
        .with_timestep(0.25)
        .with_pin(0, model.reference_configuration());
    problem.dynamics = Enforcement::Soft(20.0);
    problem.effort = vec![0.5, 1.0, 2.0];
    assert_newton_hessian(&problem, &wavy(&model, t));
}

/// The same with configuration and velocity targets far from the trajectory on the free root's
/// rotation: their error `q_t ⊖ x*` is not linear in the increments, and their curvature
/// (`State::curvature` on the manifold) is part of the Hessian (without it the check fails).
#[test]
fn newton_hessian_includes_the_targets_curvature_on_the_manifold() {
    let model = cat();
    let (nv, t) = (model.nv(), 8);
    let mut far = model.reference_configuration();
    let turn: Vec<f64> = (0..nv).map(|i| 1.5 - 0.3 * i as f64).collect();
    integrate(&model, &mut far, &turn, 1.0);
    let spin: Vec<f64> = (0..nv).map(|i| 2.0 + 0.5 * i as f64).collect();
    let mut problem = Problem::new(model.clone(), t)
        .with_timestep(0.25)
        .with_pin(0, model.reference_configuration())
        .with_configuration_target(5, far, vec![300.0; nv])
        .with_velocity_target(t, spin, vec![50.0; nv]);
    problem.dynamics = Enforcement::Soft(20.0);
    problem.effort = vec![0.5, 1.0, 2.0];
    assert_newton_hessian(&problem, &wavy(&model, t));
}

/// `2 dᵀHd` of the Newton bands against the second difference of the merit along retracted
/// lines (three directions; knot 0 pinned), to 1e-4 relative, and Gauss-Newton alone ten times
/// further off (so the curvature is tested, not negligible).
fn assert_newton_hessian(problem: &Problem, q: &[f64]) {
    let model = problem.model.clone();
    let (nv, t) = (model.nv(), problem.horizon);
    let (merit, _, bands) = evaluate_with(problem, q, true, true);
    let (_, _, gauss_newton) = evaluate_with(problem, q, true, false);
    let (hessian, gauss_newton) = (bands.unwrap().hessian, gauss_newton.unwrap().hessian);
    let eps = 1e-4;
    for seed in 0..3 {
        let mut d: Vec<f64> = (0..hessian.dim())
            .map(|i| ((i * 7 + seed * 13) as f64).sin())
            .collect();
        d[..nv].fill(0.0); // knot 0 is pinned
        d[(t + 1) * nv..].fill(0.0); // padding to knot pairs
        let quadratic = |h: &dircol::linalg::BlockTridiagonal| -> f64 {
            h.multiply(&d).iter().zip(&d).map(|(a, b)| a * b).sum()
        };
        let along = |s: f64| -> f64 {
            let step: Vec<f64> = d.iter().map(|x| s * x).collect();
            let mut moved = vec![0.0; q.len()];
            retract_trajectory(&model, q, &step, &mut moved);
            evaluate(problem, &moved, false).0
        };
        let second = (along(eps) - 2.0 * merit + along(-eps)) / (eps * eps);
        let (newton, gn) = (quadratic(&hessian), quadratic(&gauss_newton));
        let err = (2.0 * newton - second).abs() / second.abs();
        assert!(
            err < 1e-4,
            "seed {seed}: 2 dᵀHd = {} vs {second} (Gauss-Newton {})",
            2.0 * newton,
            2.0 * gn
        );
        // The curvature matters here: Gauss-Newton alone misses it by more.
        assert!(
            (2.0 * gn - second).abs() / second.abs() > 10.0 * err,
            "seed {seed}"
        );
    }
}

/// examples/free_floating_turn.toml: the cat turns over with its momentum zero (hard rows of
/// the free joint), converging to violation ≤ 1e-8, and its plan replays open loop in the
/// simulator (MuJoCo's semi-implicit Euler on the manifold): tools/replay_mujoco.py does the
/// same in MuJoCo itself (1e-12 over 100 steps with MuJoCo 4.1).
#[test]
fn the_cat_turns_over_and_its_plan_replays() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/free_floating_turn.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let file = dircol::problem::file::parse_as(&text, path).unwrap();
    let problem = file.problems.into_iter().next().unwrap();
    let solution = dircol::solver::solve(&problem);
    assert!(solution.converged(), "{:?}", solution.status);
    assert!(
        solution.constraint_violation <= 1e-8,
        "{}",
        solution.constraint_violation
    );
    let model = &problem.model;
    let (nq, nu, t, h) = (model.nq(), model.nu(), problem.horizon, problem.timestep);
    // Upside down at the end: the root quaternion is (0, 1, 0, 0) (a pin), and every
    // intermediate quaternion is a unit one.
    for k in 0..=t {
        let r = &solution.q[k * nq + 3..k * nq + 7];
        assert!((r.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
    }
    let run = dircol::dynamics::simulate::OpenLoop {
        q0: &solution.q[..nq],
        q1: &solution.q[nq..2 * nq],
        u: &solution.u,
        h,
        horizon: t,
    };
    let replay = dircol::dynamics::simulate::simulate(model, run).unwrap();
    let mut worst = 0.0f64;
    let mut gap = vec![0.0; model.nv()];
    for k in 0..=t {
        dircol::dynamics::configuration::differentiate(
            model,
            &solution.q[k * nq..(k + 1) * nq],
            &replay[k * nq..(k + 1) * nq],
            1.0,
            &mut gap,
        );
        worst = worst.max(gap.iter().fold(0.0f64, |m, x| m.max(x.abs())));
    }
    assert!(worst < 1e-8, "replay drifts by {worst}");
    assert_eq!(solution.u.len(), (t - 1) * nu);
}

/// The knot-by-knot path also serves fluid forces (tests/data/fluid.xml: a free swimmer with a
/// fin in a windy, viscous fluid): the gradient against differences of the merit.
#[test]
fn gradient_with_fluid_forces() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
    let model = Arc::new(dircol::model::load(format!("{dir}/fluid.xml")).unwrap());
    let (nv, t) = (model.nv(), 8);
    let mut problem = Problem::new(model.clone(), t)
        .with_timestep(0.25)
        .with_pin(0, model.reference_configuration());
    problem.dynamics = Enforcement::Soft(5.0);
    problem.validate().unwrap();
    let q = wavy(&model, t);
    let (merit, gradient) = evaluate(&problem, &q, true);
    let eps = 1e-5;
    let noise = 1e-15 * merit / eps;
    let mut worst = 0.0f64;
    for i in nv..(t + 1) * nv {
        let mut e = vec![0.0; (t + 1) * nv];
        let mut moved = [vec![0.0; q.len()], vec![0.0; q.len()]];
        for (side, sign) in [(0, 1.0), (1, -1.0)] {
            e[i] = sign * eps;
            retract_trajectory(&model, &q, &e, &mut moved[side]);
        }
        let fd = (evaluate(&problem, &moved[0], false).0 - evaluate(&problem, &moved[1], false).0)
            / (2.0 * eps);
        worst = worst.max((2.0 * gradient[i] - fd).abs() / (fd.abs().max(1.0) * 1e-5 + noise));
    }
    assert!(
        worst < 1.0,
        "gradient vs differences {worst:e} (of the tolerance)"
    );
    assert!(noise < 1e-3, "merit {merit}");
}
