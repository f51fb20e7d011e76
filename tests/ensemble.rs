//! Robust ensembles (issue 5): the forward simulator against the collocation map, the sampler's
//! reproducibility, the coupled problem's derivatives and Schur-complement step against finite
//! differences and a dense solve, and its optimality at the answer.

use dircol::dynamics::simulate::{simulate, simulate_batch, OpenLoop};
use dircol::ensemble::experiment::ErrorMeasure;
use dircol::ensemble::sampling::Perturbation;
use dircol::ensemble::solve::{solve_robust, solve_robust_with, CoupledState, Method};
use dircol::ensemble::RobustProblem;
use dircol::model::{self, Model};
use dircol::problem::{ControlBounds, Enforcement, Problem};
use rand::RngExt;
use std::sync::Arc;

#[path = "support/ensemble.rs"]
mod support;
use support::{max_abs_diff, samples};

fn load(name: &str) -> Model {
    model::load(format!("{}/models/{name}.xml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// Cart-pole: move the cart `distance` in T·h and stop with the pole hanging still.
fn cartpole_move(t: usize, h: f64, distance: f64) -> Problem {
    Problem::new(Arc::new(load("cartpole")), t)
        .with_timestep(h)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_effort(vec![0.1])
        .with_configuration_target(t, vec![distance, 0.0], vec![1000.0, 1000.0])
        .with_velocity_target(t, vec![0.0, 0.0], vec![100.0, 100.0])
}

/// Arm7 reach with velocity smoothing (so that the plain solver converges quickly).
fn arm7_reach(t: usize) -> Problem {
    let model = load("arm7");
    let hand = model.site_index("hand").unwrap();
    let mut p = Problem::new(Arc::new(model), t)
        .with_pin(0, vec![0.0; 7])
        .with_pin(1, vec![0.0; 7])
        .with_effort(vec![0.01; 7])
        .with_site_target(t, hand, [0.55, 0.4, 0.6], 1e4)
        .with_velocity_target(t, vec![0.0; 7], vec![100.0; 7]);
    for k in 1..=t {
        p = p.with_velocity_target(k, vec![0.0; 7], vec![0.1; 7]);
    }
    p
}

#[test]
fn resimulating_a_nominal_plan_reproduces_it() {
    for (name, problem) in [
        ("cart-pole move", cartpole_move(100, 0.02, 1.0)),
        ("arm7 reach", arm7_reach(100)),
    ] {
        let plan = dircol::solver::solve(&problem);
        assert!(plan.converged(), "{name}: {:?}", plan.status);
        let n = problem.model.nq();
        let run = OpenLoop {
            q0: &plan.q[..n],
            q1: &plan.q[n..2 * n],
            u: &plan.u,
            h: problem.timestep,
            horizon: problem.horizon,
        };
        let q = simulate(&problem.model, run).unwrap();
        let err = max_abs_diff(&q, &plan.q);
        assert!(err < 1e-6, "{name}: re-simulation differs by {err:e}");
    }
}

#[test]
fn batched_simulation_matches_single_runs() {
    let model = load("arm7");
    let spread = Perturbation {
        mass_spread: 0.2,
        com_spread: 0.01,
        ..Default::default()
    };
    let models = samples(&model, &spread, 6, 3);
    let (t, h) = (40, 0.01);
    let u: Vec<f64> = (0..(t - 1) * 7).map(|i| (i as f64 * 0.1).sin()).collect();
    let q0 = vec![0.1; 7];
    let run = OpenLoop {
        q0: &q0,
        q1: &q0,
        u: &u,
        h,
        horizon: t,
    };
    let batch = simulate_batch(&models, run);
    for (m, b) in models.iter().zip(&batch) {
        let single = simulate(m, run).unwrap();
        assert_eq!(b.as_ref().unwrap(), &single);
    }
    // Different masses give different motion.
    assert!(max_abs_diff(batch[0].as_ref().unwrap(), batch[1].as_ref().unwrap()) > 1e-6);
}

#[test]
fn the_sampler_is_reproducible_and_serializable() {
    let model = load("arm7");
    let spread = Perturbation {
        mass_spread: 0.2,
        com_spread: 0.01,
        site_spread: 0.005,
        ..Default::default()
    };
    let a = spread.sample(&model, 32, 9).unwrap();
    assert_eq!(a, spread.sample(&model, 32, 9).unwrap());
    assert_eq!(&a[..8], &spread.sample(&model, 8, 9).unwrap()[..]);
    assert_ne!(a, spread.sample(&model, 32, 10).unwrap());
    for s in &a {
        let m = s.apply(&model);
        for (b, (nominal, sampled)) in model.bodies.iter().zip(&m.bodies).enumerate() {
            let scale = sampled.mass / nominal.mass;
            assert!((0.8..=1.2).contains(&scale), "body {b}: {scale}");
            let inertia_scale = sampled.inertia.x_axis.x / nominal.inertia.x_axis.x;
            assert!((inertia_scale - scale).abs() < 1e-12);
            assert!((sampled.com - nominal.com).abs().max_element() <= 0.01);
        }
        assert!((m.sites[0].pos - model.sites[0].pos).abs().max_element() <= 0.005);
    }
    let json = serde_json::to_string(&a).unwrap();
    let back: Vec<dircol::ensemble::sampling::ModelSample> = serde_json::from_str(&json).unwrap();
    for (x, y) in a.iter().zip(&back) {
        assert_eq!(
            (x.index, x.seed, x.bodies.len()),
            (y.index, y.seed, y.bodies.len())
        );
        for (b, c) in x.bodies.iter().zip(&y.bodies) {
            assert!((b.mass_scale - c.mass_scale).abs() < 1e-15 && b.name == c.name);
        }
    }
}

/// A tiny robust problem at a random point: random trajectories, controls and multipliers.
fn random_state<'a>(rp: &'a RobustProblem, rho: f64, seed: u64) -> CoupledState<'a> {
    let n = rp.problem.model.nq();
    support::random_state(rp, rho, seed, |rng| {
        (0..n).map(|_| rng.random_range(-0.5..0.5)).collect()
    })
}

fn tiny_problems() -> Vec<(&'static str, RobustProblem)> {
    let cart = cartpole_move(7, 0.05, 0.5);
    let cart_soft = cart.clone().with_dynamics(Enforcement::Soft(30.0));
    let pole = Perturbation {
        mass_spread: 0.5,
        com_spread: 0.05,
        bodies: Some(vec!["pole".into()]),
        ..Default::default()
    };
    let cart_models = samples(&cart.model, &pole, 3, 1);
    let arm = {
        let model = load("arm7");
        let hand = model.site_index("hand").unwrap();
        Problem::new(Arc::new(model), 5)
            .with_pin(0, vec![0.0; 7])
            .with_pin(1, vec![0.0; 7])
            .with_effort(vec![0.5; 7])
            .with_site_target(5, hand, [0.3, 0.2, 0.8], 50.0)
            .with_site_target(3, hand, [0.1, 0.1, 0.9], 5.0)
            .with_configuration_target(4, vec![0.1; 7], vec![2.0; 7])
            .with_velocity_target(5, vec![0.0; 7], vec![3.0; 7])
    };
    let links = Perturbation {
        mass_spread: 0.2,
        com_spread: 0.01,
        site_spread: 0.01,
        ..Default::default()
    };
    let arm_models = samples(&arm.model, &links, 2, 2);
    vec![
        (
            "cart-pole hard",
            RobustProblem::new(cart, cart_models.clone()).unwrap(),
        ),
        (
            "cart-pole soft",
            RobustProblem::new(cart_soft, cart_models).unwrap(),
        ),
        ("arm7", RobustProblem::new(arm, arm_models).unwrap()),
    ]
}

#[test]
fn the_coupled_gradient_matches_finite_differences() {
    // Plus control bounds, soft and hard (augmented Lagrangian rows on u).
    let mut problems = tiny_problems();
    for (name, enforcement) in [
        ("soft bounds", Enforcement::Soft(50.0)),
        ("hard bounds", Enforcement::Hard),
    ] {
        let cart = &problems[0].1;
        let bounds = ControlBounds {
            lower: vec![-1.0],
            upper: vec![0.5],
            enforcement,
        };
        let problem = cart.problem.clone().with_control_bounds(Some(bounds));
        problems.push((
            name,
            RobustProblem::new(problem, cart.models.clone()).unwrap(),
        ));
    }
    for (name, rp) in problems {
        let mut st = random_state(&rp, 7.0, 4);
        st.linearize().unwrap();
        let grad = st.gradient();
        let (gx, gu) = (&grad.x, &grad.u);
        let n = rp.problem.model.nq();
        let merit = |st: &mut CoupledState<'_>| st.evaluate(false, false).merit;
        let scale = 1.0
            + gu.iter()
                .chain(gx.iter().flatten())
                .fold(0.0f64, |a, b| a.max(b.abs()));
        let eps = 1e-6;
        for (s, g) in gx.iter().enumerate() {
            for (i, &gi) in g.iter().enumerate() {
                let k = 2 * n + i;
                let x = st.q(s)[k];
                st.q_mut(s)[k] = x + eps;
                let up = merit(&mut st);
                st.q_mut(s)[k] = x - eps;
                let down = merit(&mut st);
                st.q_mut(s)[k] = x;
                let fd = (up - down) / (2.0 * eps);
                assert!(
                    (fd - gi).abs() < 1e-6 * scale,
                    "{name}: sample {s} q[{k}]: {gi} vs {fd}"
                );
            }
        }
        for (i, &gi) in gu.iter().enumerate() {
            let x = st.u()[i];
            st.u_mut()[i] = x + eps;
            let up = merit(&mut st);
            st.u_mut()[i] = x - eps;
            let down = merit(&mut st);
            st.u_mut()[i] = x;
            let fd = (up - down) / (2.0 * eps);
            assert!(
                (fd - gi).abs() < 1e-6 * scale,
                "{name}: u[{i}]: {gi} vs {fd}"
            );
        }
    }
}

#[test]
fn the_schur_step_equals_the_dense_coupled_solve() {
    for (name, rp) in tiny_problems() {
        let mut st = random_state(&rp, 7.0, 5);
        support::assert_schur_step_is_dense(name, &mut st, rp.models.len());
    }
}

/// The robust cart-pole of the README in small: 12 pole masses, T = 60.
fn small_robust_cartpole() -> (Problem, Vec<f64>, RobustProblem, Perturbation) {
    let problem = cartpole_move(60, 0.03, 1.0);
    let nominal = dircol::solver::solve(&problem);
    assert!(nominal.converged());
    let pole = Perturbation {
        mass_spread: 0.5,
        bodies: Some(vec!["pole".into()]),
        ..Default::default()
    };
    let rp = RobustProblem::new(problem.clone(), samples(&problem.model, &pole, 12, 1)).unwrap();
    (problem, nominal.u, rp, pole)
}

fn reduced_norm(st: &CoupledState<'_>) -> f64 {
    st.reduced_gradient()
        .iter()
        .map(|g| g * g)
        .sum::<f64>()
        .sqrt()
}

#[test]
fn the_feasible_path_gradient_is_the_open_loop_gradient() {
    // On the feasible path the reduced gradient is ½ ∇J(u), J(u) = Σ_s task(sim_s(u)) + effort.
    let (_, u0, rp, _) = small_robust_cartpole();
    let open_loop = |u: &[f64]| {
        CoupledState::new(&rp, u, 1.0)
            .unwrap()
            .evaluate(false, false)
            .merit
    };
    let mut st = CoupledState::new(&rp, &u0, 1.0).unwrap();
    st.set_feasible_path(true);
    st.linearize().unwrap();
    st.step(0.0).unwrap();
    let g = st.reduced_gradient().to_vec();
    let scale = g.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    for i in (0..u0.len()).step_by(7) {
        let (mut up, mut down) = (u0.clone(), u0.clone());
        up[i] += 1e-6;
        down[i] -= 1e-6;
        let fd = (open_loop(&up) - open_loop(&down)) / 2e-6;
        assert!(
            (fd - 2.0 * g[i]).abs() < 1e-5 * scale,
            "u[{i}]: {} vs {fd}",
            2.0 * g[i]
        );
    }
}

#[test]
fn the_robust_answer_is_stationary_and_beats_the_nominal_plan() {
    let (problem, nominal_u, rp, pole) = small_robust_cartpole();
    let solution = solve_robust(&rp, &nominal_u, &Default::default()).unwrap();
    assert!(solution.converged(), "{:?}", solution.status);
    assert!(
        solution.constraint_violation <= 1e-10,
        "{}",
        solution.constraint_violation
    );
    // Stationarity: the reduced gradient (of the open-loop objective) at the answer is small
    // against the one at the start.
    let mut start = CoupledState::new(&rp, &nominal_u, 1.0).unwrap();
    start.set_feasible_path(true);
    start.linearize().unwrap();
    start.step(0.0).unwrap();
    let mut at = CoupledState::new(&rp, &solution.u, 1.0).unwrap();
    at.set_feasible_path(true);
    at.linearize().unwrap();
    at.step(0.0).unwrap();
    let (g, g0) = (reduced_norm(&at), reduced_norm(&start));
    assert!(
        g < 1e-6 * g0,
        "reduced gradient {g:e} vs {g0:e} at the start"
    );
    // Held-out models: the robust plan's median error is lower.
    let held_out = samples(&problem.model, &pole, 40, 2);
    let measure = ErrorMeasure::for_problem(&problem);
    let median = |u: &[f64]| {
        let mut e: Vec<f64> = dircol::ensemble::experiment::execute(&problem, &held_out, u)
            .iter()
            .zip(&held_out)
            .map(|(q, m)| measure.error(&problem, m, q))
            .collect();
        e.sort_by(f64::total_cmp);
        e[e.len() / 2]
    };
    let (nominal_median, robust_median) = (median(&nominal_u), median(&solution.u));
    assert!(
        robust_median < 0.7 * nominal_median,
        "robust {robust_median} vs nominal {nominal_median}"
    );
}

#[test]
fn the_augmented_lagrangian_answer_is_stationary_and_agrees() {
    let (_, nominal_u, rp, _) = small_robust_cartpole();
    let settings = dircol::solver::Settings::default();
    let feasible = solve_robust(&rp, &nominal_u, &settings).unwrap();
    let al = solve_robust_with(&rp, &nominal_u, &settings, Method::AugmentedLagrangian).unwrap();
    assert!(al.converged(), "{:?}", al.status);
    assert!(al.constraint_violation <= 1e-8);
    // The merit gradient with the last multipliers (= the Lagrangian gradient with the updated
    // ones) is small against the parts it sums.
    let mut at =
        CoupledState::from_trajectories(&rp, al.q.clone(), al.u.clone(), al.penalty).unwrap();
    for (s, l) in al.multipliers.iter().enumerate() {
        at.set_multipliers(s, l);
    }
    at.linearize().unwrap();
    let g = at.gradient();
    assert!(
        g.norm() < 1e-6 * g.scale,
        "|∇Φ| = {:e} against parts of size {:e}",
        g.norm(),
        g.scale
    );
    // Both methods find the same optimum.
    let du = max_abs_diff(&al.u, &feasible.u);
    let size = feasible.u.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(
        du < 1e-4 * size,
        "controls differ by {du:e} (size {size:e})"
    );
    assert!((al.cost - feasible.cost).abs() < 1e-6 * feasible.cost);
}

#[test]
fn robust_problems_reject_end_pins_and_other_topologies() {
    let problem = cartpole_move(20, 0.05, 1.0);
    let model = (*problem.model).clone();
    let pinned = problem.clone().with_pin(20, vec![1.0, 0.0]);
    let e = RobustProblem::new(pinned, vec![Arc::new(model.clone())]).unwrap_err();
    assert!(e.to_string().contains("knot 20"), "{e}");
    let e = RobustProblem::new(problem.clone(), vec![Arc::new(load("arm7"))]).unwrap_err();
    assert!(e.to_string().contains("sample 0"), "{e}");
    assert!(RobustProblem::new(problem, vec![]).is_err());
}
