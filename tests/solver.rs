//! The collocation solver: analytic gradients and Hessians against finite differences of the
//! merit, the cart-pole swing-up against IPOPT's optimum, batches that isolate failures.

use dircol::eval::cpu::{evaluate_instance, Scratch};
use dircol::eval::{Bands, Evaluation, Layout, Multipliers};
use dircol::model::{self, Model};
use dircol::problem::{ControlBounds, Enforcement, Problem};
use dircol::solver::{solve, solve_batch, Settings, Status};
use std::f64::consts::PI;
use std::sync::Arc;

fn load(name: &str) -> Arc<Model> {
    let path = format!("{}/models/{name}.xml", env!("CARGO_MANIFEST_DIR"));
    Arc::new(model::load(path).unwrap())
}

fn cartpole_swingup() -> Problem {
    let t = 100;
    Problem::new(load("cartpole"), t)
        .with_timestep(0.02)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_pin(t - 1, vec![0.0, PI])
        .with_pin(t, vec![0.0, PI])
}

fn wiggle(q: &mut [f64], seed: u64, scale: f64) {
    let mut s = seed;
    for x in q.iter_mut() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        *x += ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * scale;
    }
}

/// Merit, gradient and Hessian (as a dense matrix) at q.
fn evaluate(
    problem: &Problem,
    q: &[f64],
    mult: &Multipliers,
    second_order: bool,
) -> (f64, Vec<f64>, Vec<f64>) {
    let layout = Layout::new(problem);
    let mut bands = Bands::new(&layout);
    let mut out = Evaluation::default();
    let mut scratch = Scratch::new(problem);
    evaluate_instance(
        problem,
        &layout,
        q,
        mult,
        Some(&mut bands),
        second_order,
        &mut out,
        &mut scratch,
    );
    let dense = bands.hessian.to_dense();
    let n = layout.variables();
    let h = (0..n * n).map(|i| dense[(i / n, i % n)]).collect();
    (out.merit, bands.gradient, h)
}

fn merit(problem: &Problem, q: &[f64], mult: &Multipliers) -> f64 {
    let layout = Layout::new(problem);
    let mut out = Evaluation::default();
    let mut scratch = Scratch::new(problem);
    evaluate_instance(
        problem,
        &layout,
        q,
        mult,
        None,
        false,
        &mut out,
        &mut scratch,
    );
    out.merit
}

/// A problem exercising every term: hard dynamics on a walker-like model, bounds, targets.
fn rich_problem(model: Arc<Model>, horizon: usize) -> Problem {
    let nq = model.nq();
    let nu = model.nu();
    let site = 0;
    Problem::new(model, horizon)
        .with_pin(0, vec![0.1; nq])
        .with_configuration_target(horizon, vec![0.3; nq], vec![2.0; nq])
        .with_velocity_target(horizon, vec![0.0; nq], vec![0.5; nq])
        .with_velocity_target(3, vec![0.2; nq], vec![0.7; nq])
        .with_site_target(horizon - 1, site, [0.2, 0.1, 0.3], 5.0)
        .with_effort(vec![0.5; nu])
        .with_control_bounds(Some(ControlBounds {
            lower: vec![-0.5; nu],
            upper: vec![0.5; nu],
            enforcement: Enforcement::Hard,
        }))
}

fn check_derivatives(problem: &Problem, seed: u64) {
    let layout = Layout::new(problem);
    let mut q = problem.initial_trajectory();
    wiggle(&mut q, seed, 0.2);
    for p in &problem.pins {
        let nq = problem.nq();
        q[p.knot * nq..(p.knot + 1) * nq].copy_from_slice(&p.q);
    }
    let mut mult = Multipliers::new(&layout, 30.0);
    wiggle(&mut mult.lambda, seed + 1, 2.0);
    mult.lambda.iter_mut().for_each(|l| *l = l.abs());
    let n = layout.variables();
    let (_, g, h_gn) = evaluate(problem, &q, &mult, false);
    let (_, g2, h_newton) = evaluate(problem, &q, &mult, true);
    assert_eq!(
        g, g2,
        "the second-order option must not change the gradient"
    );
    // Φ = Σ r², gradient 2 Jᵀr = 2g; Newton Hessian ∇²Φ = 2 H.
    let eps = 1e-6;
    let mut max_err = 0.0f64;
    let scale = g.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    for i in 0..n {
        if layout.pinned[i / problem.nq()] {
            assert_eq!(g[i], 0.0);
            continue;
        }
        let mut qp = q.clone();
        qp[i] += eps;
        let fp = merit(problem, &qp, &mult);
        qp[i] -= 2.0 * eps;
        let fm = merit(problem, &qp, &mult);
        let fd = (fp - fm) / (2.0 * eps) / 2.0;
        max_err = max_err.max((fd - g[i]).abs() / scale);
    }
    assert!(
        max_err < 1e-6,
        "gradient vs finite differences: relative error {max_err:e}"
    );

    // Newton Hessian columns against differences of the analytic gradient.
    let hscale = h_newton.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let mut max_err = 0.0f64;
    for i in (0..n)
        .filter(|&i| !layout.pinned[i / problem.nq()])
        .step_by(3)
    {
        let mut qp = q.clone();
        qp[i] += eps;
        let (_, gp, _) = evaluate(problem, &qp, &mult, false);
        qp[i] -= 2.0 * eps;
        let (_, gm, _) = evaluate(problem, &qp, &mult, false);
        for j in (0..n).filter(|&j| !layout.pinned[j / problem.nq()]) {
            let fd = (gp[j] - gm[j]) / (2.0 * eps);
            max_err = max_err.max((fd - h_newton[j * n + i]).abs() / hscale);
        }
    }
    // Site targets included (their curvature from the site Hessian; Gauss-Newton alone missed
    // by 2e-2 on the arm7 and the walker).
    let tol = 1e-5;
    assert!(
        max_err < tol,
        "Newton Hessian vs differences of the gradient: {max_err:e}"
    );
    // Gauss-Newton Hessian is symmetric positive semidefinite.
    for i in 0..n {
        for j in 0..n {
            assert!((h_gn[i * n + j] - h_gn[j * n + i]).abs() <= 1e-9 * hscale);
        }
    }
}

#[test]
fn gradients_and_hessians_match_finite_differences() {
    check_derivatives(&cartpole_swingup(), 1);
    let mut cartpole = rich_problem(load("cartpole"), 12);
    cartpole.site_targets.clear();
    check_derivatives(&cartpole, 2);
    check_derivatives(
        &rich_problem(load("acrobot"), 9).with_dynamics(Enforcement::Soft(3.0)),
        3,
    );
    check_derivatives(&rich_problem(load("arm7"), 8), 4);
    check_derivatives(&rich_problem(load("walker"), 7), 5);
    let mut referenced = rich_problem(load("arm7"), 8);
    let nu = referenced.model.nu();
    let mut reference = vec![0.0; (referenced.horizon - 1) * nu];
    wiggle(&mut reference, 6, 3.0);
    check_derivatives(
        &referenced.clone().with_control_reference(reference.clone()),
        6,
    );
    referenced.control_reference = Some(reference);
    assert!(referenced.validate().is_ok());
}

#[test]
fn a_control_reference_shifts_the_effort() {
    // Pulled towards the swing-up's own optimal controls, the optimum is that same plan at
    // zero effort cost.
    let plain = solve(&cartpole_swingup());
    let referenced = solve(&cartpole_swingup().with_control_reference(plain.u.clone()));
    assert!(referenced.converged(), "{:?}", referenced.status);
    assert!(referenced.cost < 1e-8, "cost {}", referenced.cost);
    let gap = plain
        .q
        .iter()
        .zip(&referenced.q)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(gap < 1e-4, "plans differ by {gap}");
    // Sizes are checked and named.
    let mut wrong = cartpole_swingup().with_control_reference(vec![0.0; 3]);
    let message = wrong.validate().unwrap_err().to_string();
    assert!(message.contains("control_reference"), "{message}");
    wrong.control_reference = Some(vec![f64::NAN; 99]);
    let message = wrong.validate().unwrap_err().to_string();
    assert!(message.contains("control_reference[0]"), "{message}");
}

#[test]
fn cartpole_swingup_reaches_the_ipopt_optimum() {
    let solution = solve(&cartpole_swingup());
    assert_eq!(solution.status, Status::Converged);
    // CasADi + IPOPT (tol 1e-8, same discretization and initial guess): 68.2252.
    assert!(
        (solution.cost - 68.2252).abs() <= 68.2252e-3,
        "cost {}",
        solution.cost
    );
    assert!(solution.constraint_violation <= 1e-8);
    // The plan: controls reproduce the hinge dynamics, endpoints as pinned.
    let nq = 2;
    assert_eq!(&solution.q[..2 * nq], &[0.0, 0.0, 0.0, 0.0]);
    assert!((solution.q[100 * nq + 1] - PI).abs() < 1e-15);
    assert_eq!(solution.u.len(), 99);
    for t in 0..99 {
        assert!((solution.tau[t * 2] - solution.u[t]).abs() < 1e-12);
        assert!(solution.tau[t * 2 + 1].abs() <= 1e-8);
    }
}

#[test]
fn a_failing_instance_does_not_disturb_the_batch() {
    let good = cartpole_swingup();
    let mut bad = cartpole_swingup();
    bad.pins[2].q[0] = f64::NAN;
    let mut short = cartpole_swingup();
    short.horizon = 1;
    let mut other_goal = cartpole_swingup();
    other_goal.pins[2].q[0] = 0.5;
    other_goal.pins[3].q[0] = 0.5;
    let batch = vec![good.clone(), bad, other_goal, short];
    let evaluator = dircol::eval::CpuEvaluator;
    let solutions = solve_batch(&batch, &Settings::default(), &evaluator, None);
    let alone = solve(&good);
    assert_eq!(
        solutions[0], alone,
        "a batch neighbour changed an instance's answer"
    );
    assert!(matches!(&solutions[1].status, Status::Invalid(m) if m.contains("pins[2].q[0]")));
    assert!(solutions[2].converged());
    assert!((solutions[2].q[100 * 2] - 0.5).abs() < 1e-15);
    assert!(matches!(&solutions[3].status, Status::Invalid(m) if m.contains("horizon")));
}

#[test]
fn soft_dynamics_approach_hard_as_the_weight_grows() {
    let hard = solve(&cartpole_swingup());
    let mut last_hinge = f64::INFINITY;
    for weight in [10.0, 1e3] {
        let soft = solve(&cartpole_swingup().with_dynamics(Enforcement::Soft(weight)));
        assert!(soft.converged(), "{:?}", soft.status);
        // The soft cost includes the penalty and relaxes the constraint: never above the hard optimum.
        assert!(
            soft.cost <= hard.cost,
            "soft {} vs hard {}",
            soft.cost,
            hard.cost
        );
        let max_hinge = (0..99)
            .map(|t| soft.tau[t * 2 + 1].abs())
            .fold(0.0, f64::max);
        assert!(
            max_hinge < last_hinge,
            "hinge residual {max_hinge} at weight {weight}"
        );
        last_hinge = max_hinge;
    }
    assert!(
        last_hinge < 0.01,
        "soft hinge residual {last_hinge} at weight 1e3"
    );
}

#[test]
fn control_bounds_are_met() {
    let bounded = cartpole_swingup().with_control_bounds(Some(ControlBounds {
        lower: vec![-12.0],
        upper: vec![12.0],
        enforcement: Enforcement::Hard,
    }));
    let solution = solve(&bounded);
    assert!(solution.converged(), "{:?}", solution.status);
    let worst = solution.u.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    assert!(worst <= 12.0 + 1e-7, "|u| reaches {worst}");
    let free = solve(&cartpole_swingup());
    assert!(
        free.u.iter().any(|u| u.abs() > 12.0),
        "the bound should be active"
    );
    assert!(solution.cost >= free.cost);
}

/// The SQP evaluation: its Hessian is the Lagrangian's, H_f + Σ λ ∇²c + ρ CᵀC, which equals the
/// (finite-difference-checked) augmented-Lagrangian Hessian at multipliers λ − ρc; its recorded
/// constraint Jacobian matches central differences of c; `merit − penalty` is the cost.
#[test]
fn sqp_evaluation_gives_the_lagrangian_hessian_and_constraint_jacobian() {
    for (problem, seed) in [
        (cartpole_swingup(), 11),
        (
            rich_problem(load("walker"), 7).with_control_bounds(None),
            12,
        ),
    ] {
        let layout = Layout::new(&problem);
        let nq = problem.nq();
        let mut q = problem.initial_trajectory();
        wiggle(&mut q, seed, 0.2);
        let mut mult = Multipliers::new(&layout, 50.0);
        wiggle(&mut mult.lambda, seed + 1, 2.0);
        mult.sqp = true;
        let run = |q: &[f64], mult: &Multipliers| {
            let mut bands = Bands::new(&layout);
            let mut out = Evaluation::default();
            let mut scratch = Scratch::new(&problem);
            evaluate_instance(
                &problem,
                &layout,
                q,
                mult,
                Some(&mut bands),
                true,
                &mut out,
                &mut scratch,
            );
            (bands.hessian.to_dense(), out)
        };
        let (h_sqp, out) = run(&q, &mult);
        assert!(
            (out.merit - out.penalty - out.cost).abs() <= 1e-9 * out.cost.abs().max(1.0),
            "merit {} − penalty {} ≠ cost {}",
            out.merit,
            out.penalty,
            out.cost
        );
        let mut shifted = mult.clone();
        shifted.sqp = false;
        for (l, c) in shifted.lambda.iter_mut().zip(&out.constraints) {
            *l -= mult.rho * c;
        }
        let (h_al, _) = run(&q, &shifted);
        let scale = (0..h_al.nrows())
            .flat_map(|i| (0..h_al.ncols()).map(move |j| (i, j)))
            .fold(0.0f64, |m, (i, j)| m.max(h_al[(i, j)].abs()));
        for i in 0..h_al.nrows() {
            for j in 0..h_al.ncols() {
                let d = (h_sqp[(i, j)] - h_al[(i, j)]).abs();
                assert!(
                    d <= 1e-9 * scale,
                    "H[{i},{j}]: {} vs {}",
                    h_sqp[(i, j)],
                    h_al[(i, j)]
                );
            }
        }
        // Constraint Jacobian rows against central differences of c.
        let n_eq = layout.unactuated.len();
        let width = 3 * nq;
        assert_eq!(
            out.constraint_jacobian.len(),
            (problem.horizon - 1) * n_eq * width
        );
        let eps = 1e-6;
        let mut max_err = 0.0f64;
        for var in (0..layout.variables()).step_by(5) {
            let mut qp = q.clone();
            qp[var] += eps;
            let (_, plus) = run(&qp, &mult);
            qp[var] -= 2.0 * eps;
            let (_, minus) = run(&qp, &mult);
            for (row, jr) in out.constraint_jacobian.chunks_exact(width).enumerate() {
                let first = (row / n_eq) * nq;
                let analytic = if (first..first + width).contains(&var) {
                    jr[var - first]
                } else {
                    0.0
                };
                let fd = (plus.constraints[row] - minus.constraints[row]) / (2.0 * eps);
                max_err = max_err.max((fd - analytic).abs() / (1.0 + analytic.abs()));
            }
        }
        assert!(
            max_err < 1e-5,
            "constraint Jacobian vs differences: {max_err:e}"
        );
    }
}

#[test]
fn sqp_and_augmented_lagrangian_reach_the_same_optimum() {
    let evaluator = dircol::eval::CpuEvaluator;
    let mut batch = vec![cartpole_swingup()];
    let mut moved = cartpole_swingup();
    for pin in &mut moved.pins[2..] {
        pin.q[0] = -0.97;
    }
    batch.push(moved);
    let sqp = solve_batch(&batch, &Settings::default(), &evaluator, None);
    let al = solve_batch(
        &batch,
        &Settings {
            sqp: false,
            ..Settings::default()
        },
        &evaluator,
        None,
    );
    for (s, a) in sqp.iter().zip(&al) {
        assert!(
            s.converged() && a.converged(),
            "{:?} {:?}",
            s.status,
            a.status
        );
        assert!(s.constraint_violation <= 1e-8);
        assert!(
            (s.cost - a.cost).abs() <= 1e-7 * a.cost,
            "SQP {} vs AL {}",
            s.cost,
            a.cost
        );
        let gap =
            s.q.iter()
                .zip(&a.q)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(gap < 1e-4, "plans differ by {gap}");
    }
    // The swing-up from rest: SQP's Newton-KKT endgame is quadratic (16–17 iterations against
    // the augmented Lagrangian's 38).
    assert!(
        sqp[0].iterations < al[0].iterations,
        "SQP {} vs AL {} iterations",
        sqp[0].iterations,
        al[0].iterations
    );
}

/// The CPU evaluator keeps each worker thread's scratch between calls; two models of the same
/// sizes but different trees (the cart-pole: slide then hinge; the acrobot: two hinges; both
/// nv = 2, nu = 1) must still get their own workspace. Evaluated alternately on one thread,
/// each must match an evaluation with a fresh scratch exactly.
#[test]
fn the_cpu_evaluator_keeps_trees_of_the_same_size_apart() {
    use dircol::eval::{CpuEvaluator, Evaluator, Request};
    let acrobot = Problem::new(load("acrobot"), 60)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_pin(59, vec![PI, 0.0])
        .with_pin(60, vec![PI, 0.0]);
    let problems = [cartpole_swingup(), acrobot];
    assert_eq!(problems[0].model.nv(), problems[1].model.nv());
    assert_eq!(problems[0].model.nu(), problems[1].model.nu());
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for round in 0..2 {
        for (i, p) in problems.iter().enumerate() {
            let layout = Layout::new(p);
            let mult = Multipliers::new(&layout, 100.0);
            let mut q = p.initial_trajectory();
            wiggle(&mut q, 7 + round, 0.2);
            let (merit, gradient, hessian) = evaluate(p, &q, &mult, true);
            let mut bands = Bands::new(&layout);
            let mut out = Evaluation::default();
            let mut requests = [Request {
                problem: p,
                layout: &layout,
                q: &q,
                multipliers: &mult,
                bands: Some(&mut bands),
                second_order: true,
                out: &mut out,
            }];
            one.install(|| CpuEvaluator.evaluate(&mut requests));
            assert_eq!(out.merit, merit, "problem {i}, round {round}");
            assert_eq!(bands.gradient, gradient, "problem {i}, round {round}");
            let dense = bands.hessian.to_dense();
            let n = layout.variables();
            let h: Vec<f64> = (0..n * n).map(|k| dense[(k / n, k % n)]).collect();
            assert_eq!(h, hessian, "problem {i}, round {round}");
        }
    }
}

/// |∇ℒ|∞ / |∇(½ cost)|∞ over the free knots, with ℒ(q) = ½ cost(q) + Σ λᵀc(q) the Lagrangian
/// of [`dircol::solver::Solution::dynamics_multipliers`], by central differences of the cost
/// and of the dynamics rows (no gradient of the evaluator's).
fn lagrangian_stationarity(problem: &Problem, q: &[f64], lambda: &[f64]) -> f64 {
    let layout = Layout::new(problem);
    let (nq, n_eq, per_knot) = (
        layout.nq,
        layout.unactuated.len(),
        layout.constraints_per_knot(),
    );
    assert_eq!(lambda.len(), (problem.horizon - 1) * n_eq);
    let mult = Multipliers::new(&layout, 1.0);
    let mut scratch = Scratch::new(problem);
    let mut parts = |q: &[f64]| {
        let mut out = Evaluation::default();
        evaluate_instance(
            problem,
            &layout,
            q,
            &mult,
            None,
            false,
            &mut out,
            &mut scratch,
        );
        let dynamics: f64 = out
            .constraints
            .chunks_exact(per_knot)
            .zip(lambda.chunks_exact(n_eq))
            .map(|(c, l)| c[..n_eq].iter().zip(l).map(|(c, l)| c * l).sum::<f64>())
            .sum();
        (0.5 * out.cost, dynamics)
    };
    let (mut worst, mut scale) = (0.0f64, 0.0f64);
    let delta = 1e-6;
    let mut x = q.to_vec();
    for i in 0..q.len() {
        if layout.pinned[i / nq] {
            continue;
        }
        x[i] = q[i] + delta;
        let (f_plus, c_plus) = parts(&x);
        x[i] = q[i] - delta;
        let (f_minus, c_minus) = parts(&x);
        x[i] = q[i];
        let cost_gradient = (f_plus - f_minus) / (2.0 * delta);
        let constraint_part = (c_plus - c_minus) / (2.0 * delta);
        worst = worst.max((cost_gradient + constraint_part).abs());
        scale = scale.max(cost_gradient.abs());
    }
    worst / scale
}

/// The dynamics multipliers of a solution make the swing-up's answer a stationary point of the
/// Lagrangian (both the SQP and the augmented-Lagrangian paths); they are absent without hard
/// dynamics rows.
#[test]
fn dynamics_multipliers_make_the_lagrangian_stationary() {
    let problem = cartpole_swingup();
    let evaluator = dircol::eval::CpuEvaluator;
    let mut found = Vec::new();
    for sqp in [true, false] {
        let settings = Settings {
            sqp,
            ..Settings::default()
        };
        let solution = solve_batch(std::slice::from_ref(&problem), &settings, &evaluator, None)
            .pop()
            .unwrap();
        assert!(solution.converged(), "{:?}", solution.status);
        let lambda = solution
            .dynamics_multipliers
            .expect("the hinge row is hard");
        // Without them the ratio is 1 (the cost gradient alone).
        let residual = lagrangian_stationarity(&problem, &solution.q, &lambda);
        // SQP reaches ~3e-10, the augmented Lagrangian ~3e-7 (its inner tolerance).
        assert!(residual < 1e-5, "sqp {sqp}: |∇ℒ| / |∇f| = {residual:e}");
        found.push(lambda);
    }
    let largest = found[1].iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let gap = found[0]
        .iter()
        .zip(&found[1])
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        gap <= 1e-5 * largest,
        "SQP and AL multipliers differ by {gap:e} of {largest:e}"
    );
    let soft = solve(&problem.with_dynamics(Enforcement::Soft(10.0)));
    assert_eq!(soft.dynamics_multipliers, None);
}

/// The acrobot swing-up from the straight line with the default penalty ρ = 100: the guess's
/// shoulder rows are off by hundreds of N·m, the penalty swamps the effort, and the solver
/// used to stop `stalled` at violation 15 after 41 iterations (an infeasible local minimum of
/// the penalized violation; ρ = 1 converged). A stall at an infeasible point now restarts the
/// augmented Lagrangian with a smaller penalty, and the defaults converge.
#[test]
fn an_infeasible_stall_restarts_with_a_smaller_penalty() {
    let t = 150;
    let problem = Problem::new(load("acrobot"), t)
        .with_timestep(0.02)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_pin(t - 1, vec![PI, 0.0])
        .with_pin(t, vec![PI, 0.0]);
    let solution = solve(&problem);
    assert_eq!(solution.status, Status::Converged);
    assert!(solution.constraint_violation <= 1e-8);
    // The local optima dircol finds from this start with hand-set penalties between 0.01 and
    // 10 (CasADi + IPOPT from the same start: 56.60).
    assert!(
        (44.0..47.0).contains(&solution.cost),
        "cost {}",
        solution.cost
    );
    // The shoulder is unactuated: its row of tau is zero along the plan.
    for t in 0..t - 1 {
        assert!(solution.tau[t * 2].abs() <= 1e-8, "knot {}", t + 1);
    }
}

/// A problem file shipped with the crate (`path` relative to its root).
fn shipped(path: &str) -> dircol::problem::file::ProblemFile {
    let path = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
    dircol::problem::file::load(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A shipped file that leaves every solver setting at its default.
fn with_defaults(path: &str) -> dircol::problem::file::ProblemFile {
    let file = shipped(path);
    assert_eq!(file.settings, Settings::default(), "{path} sets [solver]");
    file
}

/// The solution of `problem`, which must have converged and met its hard rows.
fn converged(problem: &dircol::problem::Problem) -> dircol::solver::Solution {
    let solution = solve(problem);
    assert_eq!(solution.status, Status::Converged, "{:?}", solution.status);
    assert!(
        solution.constraint_violation <= 1e-8,
        "violation {}",
        solution.constraint_violation
    );
    solution
}

/// The largest |u_k| over the knots (`u` is (T−1) × nu row-major).
fn largest_control(u: &[f64], nu: usize, k: usize) -> f64 {
    u.chunks(nu).fold(0.0f64, |m, row| m.max(row[k].abs()))
}

/// A fully actuated five-link chain raised through 90° in 1 s (no hard rows: an unconstrained
/// least-squares problem, `benches/zoo/chain5_raise.toml`). With Marquardt's scaling of the
/// damping it crept and stopped at `max_iterations` at cost 0.78; Levenberg's scaling
/// (`solver::driver::Scaling`) converges in 83 iterations to 0.1349.
#[test]
fn an_unconstrained_raise_converges_with_the_defaults() {
    let file = with_defaults("benches/zoo/chain5_raise.toml");
    let solution = converged(&file.problems[0]);
    assert!(
        solution.iterations <= 150,
        "{} iterations",
        solution.iterations
    );
    assert!(solution.cost < 0.14, "cost {}", solution.cost);
}

/// A fully actuated arm reach whose only hard rows are torque bounds (±15 N·m,
/// `benches/zoo/arm7_bounded.toml`). The bounds join after a first inner solve without them,
/// which is an unconstrained problem; it was run as a constrained one (Gauss-Newton until the
/// multipliers move), crept, and stopped at `max_iterations` at violation 19. With Newton's
/// endgame in that first solve it converges (290 iterations, cost 0.526; the largest torque
/// is then 13.2 N·m, so the bounds are inactive at this answer).
#[test]
fn a_reach_whose_only_hard_rows_are_bounds_converges_with_the_defaults() {
    let file = with_defaults("benches/zoo/arm7_bounded.toml");
    let solution = converged(&file.problems[0]);
    let largest = (0..7).fold(0.0f64, |m, k| m.max(largest_control(&solution.u, 7, k)));
    assert!(largest <= 15.0 + 1e-6, "a torque of {largest} N·m");
    assert!(solution.cost < 0.6, "cost {}", solution.cost);
}

/// The double pendulum (URDF, `benches/zoo/pendulum2_swingup.toml`) swung up from rest: its only
/// hard rows are the shoulder's ±10 N·m bounds, which join after a first solve without them. That
/// solve ends 51 N·m over the bound, and with the start's ρ = 100 the penalty dwarfed the cost
/// (1.7e6 against 1.2e3): the solve ended at `max_iterations`, cost 4.4e4, violation 1.6
/// (IPOPT from the same start: 1901.8). The penalty at the join now weighs the excess at most
/// as much as the cost (`Instance::joining_penalty`): about 760 iterations, cost 105.7.
#[test]
fn bounds_joining_far_from_feasible_weigh_no_more_than_the_cost() {
    let file = with_defaults("benches/zoo/pendulum2_swingup.toml");
    let problem = &file.problems[0];
    let nq = problem.nq();
    let start = problem.initial_trajectory()[..nq].to_vec();
    let rest = (0..=problem.horizon).flat_map(|_| start.clone()).collect();
    let solution = converged(&problem.clone().with_initial_guess(rest));
    let shoulder = largest_control(&solution.u, 2, 0);
    assert!(
        shoulder <= 10.0 + 1e-6,
        "a shoulder torque of {shoulder} N·m"
    );
    assert!(solution.cost < 200.0, "cost {}", solution.cost);
}

/// The arm7 reach with effort only (`benches/zoo/arm7_effort_only.toml`, no hard rows) creeps
/// along a curved valley: it converges in about 1700 iterations (cost 0.36; IPOPT: 1.0718 after 240),
/// and stopped unconverged at the former cap of 500. The default cap is IPOPT's 3000.
#[test]
fn an_effort_only_reach_converges_within_the_default_cap() {
    let file = with_defaults("benches/zoo/arm7_effort_only.toml");
    let solution = converged(&file.problems[0]);
    assert!(solution.cost < 1.0, "cost {}", solution.cost);
}

/// Started at a local optimum another solver found (IPOPT's, from the straight line, on
/// `benches/zoo/acrobot_hard.toml`: `tests/data/zoo/acrobot_hard_from_ipopt.toml`), the solve
/// must say so in a few iterations and stay there. It took 50: the hand-over to SQP came with
/// multipliers λ + ρc ≈ 0 (λ starts at 0, and c ≈ 0 at a feasible point), so the Lagrangian
/// Hessian lacked Σ λ ∇²c and the filter rejected every step until μ reached 1e7. Now 2.
#[test]
fn started_at_another_solvers_optimum_the_solve_converges_at_once() {
    let file = with_defaults("tests/data/zoo/acrobot_hard_from_ipopt.toml");
    let solution = converged(&file.problems[0]);
    assert!(
        solution.iterations <= 3,
        "{} iterations",
        solution.iterations
    );
    // IPOPT's objective there (tol 1e-8): the point is kept, not left for another optimum.
    let ipopt = 107.212424;
    assert!(
        (solution.cost - ipopt).abs() <= 1e-6 * ipopt,
        "cost {}",
        solution.cost
    );
}

/// Started at its own optimum, the solve converges at once too. A feasible guess tries SQP
/// first, with multipliers from one KKT solve: with the augmented Lagrangian's λ = 0 the first
/// step traded feasibility for cost and left the point (cart-pole 10 iterations, acrobot 40).
#[test]
fn started_at_its_own_optimum_the_solve_converges_at_once() {
    for name in ["acrobot_hard", "cartpole_hard", "cartpole_soft_terminal"] {
        let file = shipped(&format!("benches/zoo/{name}.toml"));
        let first = solve(&file.problems[0]);
        assert_eq!(first.status, Status::Converged, "{name}");
        let again = solve(&file.problems[0].clone().with_initial_guess(first.q.clone()));
        assert_eq!(
            again.status,
            Status::Converged,
            "{name}: {:?}",
            again.status
        );
        assert!(
            again.iterations <= 3,
            "{name}: {} iterations",
            again.iterations
        );
        assert!(
            (again.cost - first.cost).abs() <= 1e-9 * first.cost,
            "{name}: {} against {}",
            again.cost,
            first.cost
        );
    }
}

/// The acrobot swing-up from the straight-line guess with hard torque bounds
/// (`examples/acrobot_swingup.toml`, which has no `[solver]` table): the guess violates the
/// shoulder's dynamics by hundreds of N·m, and with the first penalty at its cap of 100 the
/// solver sank into an infeasible valley (violation 789 after 500 iterations); balanced
/// against the cost at the guess it converges (366 iterations, cost 45.01; IPOPT finds 56.6
/// on the version without bounds).
#[test]
fn the_acrobot_swings_up_with_the_defaults() {
    let file = with_defaults("examples/acrobot_swingup.toml");
    let solution = converged(&file.problems[0]);
    assert!(solution.cost < 50.0, "cost {}", solution.cost);
}
