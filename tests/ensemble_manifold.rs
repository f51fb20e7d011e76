//! Robust ensembles with floating bases (issue 15): the coupled residual Jacobian with respect to
//! tangent increments against central differences on the manifold, the Schur step against the
//! dense coupled solve, the robust solve of a free-floating model against the plain solve when
//! every sample is the nominal model, and models with tendon forces and fluid.

use dircol::dynamics::configuration::integrate;
use dircol::dynamics::simulate::{simulate, OpenLoop};
use dircol::dynamics::{forward_kinematics, site_position, Workspace};
use dircol::ensemble::sampling::Perturbation;
use dircol::ensemble::solve::{hold_controls, solve_robust, CoupledState};
use dircol::ensemble::RobustProblem;
use dircol::eval::CpuEvaluator;
use dircol::model::{mjcf, Model};
use dircol::problem::{transcription::knot_forces, Enforcement, Problem};
use dircol::solver::{solve_batch, Settings};
use faer::Mat;
use rand::RngExt;
use std::sync::Arc;

#[path = "support/ensemble.rs"]
mod support;
use support::{max_abs_diff, samples};

fn read(path: &str) -> String {
    std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// `path`'s MJCF with `extra` inserted before `</mujoco>`.
fn with(path: &str, extra: &str) -> Model {
    let xml = read(path).replace("</mujoco>", &format!("{extra}</mujoco>"));
    mjcf::parse(&xml).unwrap()
}

/// tests/data/freeball.xml (a free root, a ball joint, hinges and a slide, gravity) with motors
/// on its hinges and slide.
fn freeball() -> Model {
    with(
        "tests/data/freeball.xml",
        r#"<actuator><motor joint="elbow" gear="2"/><motor joint="wrist_slide"/>
           <motor joint="hip"/></actuator>"#,
    )
}

fn cat() -> Model {
    dircol::model::load(format!("{}/models/cat.xml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

/// `q` turned by the tangent vector `d`.
fn turned(model: &Model, q: &[f64], d: &[f64]) -> Vec<f64> {
    let mut q = q.to_vec();
    integrate(model, &mut q, d, 1.0);
    q
}

/// A freeball reach: start at the reference configuration (at rest), targets on the full
/// configuration (nq numbers, tangent error), the velocity and a site.
fn freeball_problem(t: usize, dynamics: Enforcement) -> Problem {
    let model = freeball();
    let (nv, q0) = (model.nv(), model.reference_configuration());
    let hand = model.site_index("hand").unwrap();
    let goal = turned(
        &model,
        &q0,
        &(0..nv).map(|i| 0.3 - 0.05 * i as f64).collect::<Vec<_>>(),
    );
    Problem::new(Arc::new(model), t)
        .with_timestep(0.05)
        .with_pin(0, q0.clone())
        .with_pin(1, q0)
        .with_effort(vec![0.5, 1.0, 2.0])
        .with_dynamics(dynamics)
        .with_configuration_target(t, goal.clone(), (0..nv).map(|i| 1.0 + i as f64).collect())
        .with_configuration_target(t - 2, goal, vec![0.5; nv])
        .with_velocity_target(t, vec![0.1; nv], vec![2.0; nv])
        .with_velocity_target(3, vec![-0.2; nv], vec![1.5; nv])
        .with_site_target(t - 1, hand, [0.4, -0.1, 0.9], 5.0)
}

/// A state at random trajectories (each knot the start turned by a random tangent vector),
/// controls and multipliers.
fn random_state<'a>(rp: &'a RobustProblem, rho: f64, seed: u64) -> CoupledState<'a> {
    let model = &rp.problem.model;
    let (q0, _) = rp.start();
    support::random_state(rp, rho, seed, |rng| {
        let d: Vec<f64> = (0..model.nv())
            .map(|_| rng.random_range(-0.6..0.6))
            .collect();
        turned(model, &q0, &d)
    })
}

fn tiny_problems() -> Vec<(&'static str, RobustProblem)> {
    let spread = Perturbation {
        mass_spread: 0.3,
        com_spread: 0.02,
        site_spread: 0.01,
        ..Default::default()
    };
    let mut problems: Vec<_> = [
        ("hard", Enforcement::Hard),
        ("soft", Enforcement::Soft(30.0)),
    ]
    .into_iter()
    .map(|(name, dynamics)| {
        let problem = freeball_problem(6, dynamics);
        let models = samples(&problem.model, &spread, 2, 3);
        (name, RobustProblem::new(problem, models).unwrap())
    })
    .collect();
    let problem = swimmer_problem(swimmer(), 5, 0.05);
    let models = samples(&problem.model, &spread, 2, 5);
    problems.push((
        "fluid and tendon",
        RobustProblem::new(problem, models).unwrap(),
    ));
    problems
}

/// tests/data/fluid.xml (a free root in a viscous, windy fluid, a hinged fin and a slide) with
/// motors on the fin and the slide and a tendon spring, damper and armature coupling them.
fn swimmer() -> Model {
    let model = with(
        "tests/data/fluid.xml",
        r#"<tendon><fixed name="coupling" stiffness="3" damping="0.2" armature="0.02"
               springlength="0.1"><joint joint="fin" coef="1"/><joint joint="tip" coef="-0.5"/>
           </fixed></tendon>
           <actuator><motor joint="fin"/><motor joint="tip" gear="2"/></actuator>"#,
    );
    assert!(model.fluid.is_active() && model.tendons[0].stiffness > 0.0);
    model
}

/// The swimmer moves its nose from where it drifts to in T·h (with zero controls) by `reach`.
fn swimmer_problem(model: Model, t: usize, reach: f64) -> Problem {
    let h = 0.02;
    let q0 = model.reference_configuration();
    let rest = vec![0.0; (t - 1) * model.nu()];
    let run = OpenLoop {
        q0: &q0,
        q1: &q0,
        u: &rest,
        h,
        horizon: t,
    };
    let drift = simulate(&model, run).unwrap();
    let nose = model.site_index("nose").unwrap();
    let mut ws = Workspace::new(&model);
    forward_kinematics(&model, &mut ws, &drift[t * model.nq()..]).unwrap();
    let p = site_position(&model, &ws, nose).unwrap();
    let nv = model.nv();
    let goal = turned(&model, &q0, &vec![0.1; nv]);
    Problem::new(Arc::new(model), t)
        .with_timestep(h)
        .with_pin(0, q0.clone())
        .with_pin(1, q0)
        .with_effort(vec![0.01; 2])
        .with_site_target(t, nose, [p.x + reach, p.y - reach, p.z], 100.0)
        .with_configuration_target(t - 1, goal, vec![0.1; nv])
        .with_velocity_target(t, vec![0.0; nv], vec![0.01; nv])
}

/// The residual of the dense system at the state's current point.
fn residual(st: &mut CoupledState<'_>) -> Vec<f64> {
    st.linearize().unwrap();
    st.dense_system().1
}

#[test]
fn the_coupled_jacobian_is_the_tangent_derivative_of_the_residuals() {
    for (name, rp) in tiny_problems() {
        let model = rp.problem.model.clone();
        let (nq, nv, t) = (model.nq(), model.nv(), rp.problem.horizon);
        let mut st = random_state(&rp, 7.0, 4);
        st.linearize().unwrap();
        let (j, _) = st.dense_system();
        let (nx, ndu) = st.dims();
        assert_eq!(nx, (t - 1) * nv, "{name}: tangent increments, nv a knot");
        let (samples, eps) = (rp.models.len(), 1e-6);
        let scale = 1.0
            + (0..j.ncols()).fold(0.0f64, |a, c| {
                (0..j.nrows()).fold(a, |a, r| a.max(j[(r, c)].abs()))
            });
        let mut worst = 0.0f64;
        let mut check = |column: usize, plus: Vec<f64>, minus: Vec<f64>| {
            for (r, (p, m)) in plus.iter().zip(&minus).enumerate() {
                let fd = (p - m) / (2.0 * eps);
                worst = worst.max((fd - j[(r, column)]).abs() / scale);
            }
        };
        for s in 0..samples {
            for k in 2..=t {
                for i in 0..nv {
                    let q = st.q(s).to_vec();
                    let mut e = vec![0.0; nv];
                    let mut at = |sign: f64, st: &mut CoupledState<'_>| {
                        e[i] = sign * eps;
                        let knot = turned(&model, &q[k * nq..(k + 1) * nq], &e);
                        st.q_mut(s)[k * nq..(k + 1) * nq].copy_from_slice(&knot);
                        let r = residual(st);
                        st.q_mut(s).copy_from_slice(&q);
                        r
                    };
                    let (plus, minus) = (at(1.0, &mut st), at(-1.0, &mut st));
                    check(s * nx + (k - 2) * nv + i, plus, minus);
                }
            }
        }
        for i in 0..ndu {
            let x = st.u()[i];
            st.u_mut()[i] = x + eps;
            let plus = residual(&mut st);
            st.u_mut()[i] = x - eps;
            let minus = residual(&mut st);
            st.u_mut()[i] = x;
            check(samples * nx + i, plus, minus);
        }
        assert!(
            worst < 1e-6,
            "{name}: Jacobian vs central differences on the manifold: {worst:e} (of {scale:e})"
        );
    }
}

#[test]
fn the_schur_step_and_gradient_match_the_dense_system_on_the_manifold() {
    for (name, rp) in tiny_problems() {
        let mut st = random_state(&rp, 7.0, 5);
        support::assert_schur_step_is_dense(name, &mut st, rp.models.len());
        // ∇Φ = 2 Jᵀr (without the bound rows, of which there are none here).
        let (j, r) = st.dense_system();
        let g = j.transpose() * Mat::from_fn(r.len(), 1, |i, _| r[i]);
        let grad = st.gradient();
        let ours: Vec<f64> = grad.x.iter().flatten().chain(&grad.u).copied().collect();
        let dense: Vec<f64> = (0..j.ncols()).map(|i| 2.0 * g[(i, 0)]).collect();
        let err = max_abs_diff(&ours, &dense);
        assert!(
            err < 1e-9 * (1.0 + grad.scale),
            "{name}: gradient differs by {err:e}"
        );
    }
}

/// The cat (free root, no gravity) bends and twists its halves from rest to a new shape at
/// rest; its root turns as it must (zero angular momentum), untargeted. Every weight is
/// multiplied by `scale`.
fn cat_turn(model: Model, t: usize, scale: f64) -> Problem {
    let q0 = model.reference_configuration();
    let goal = turned(
        &model,
        &q0,
        &[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, -0.2, -1.2],
    );
    let nv = model.nv();
    let shape: Vec<f64> = (0..nv)
        .map(|i| if i < 6 { 0.0 } else { 100.0 * scale })
        .collect();
    Problem::new(Arc::new(model), t)
        .with_timestep(0.04)
        .with_pin(0, q0.clone())
        .with_pin(1, q0)
        .with_effort(vec![0.1 * scale; 3])
        .with_configuration_target(t, goal, shape)
        .with_velocity_target(t, vec![0.0; nv], vec![10.0 * scale; nv])
}

#[test]
fn identical_samples_give_the_plain_solution_of_a_floating_base() {
    // Three copies of the nominal cat: the robust problem is the plain one (task weights w/S
    // summed over S identical samples).
    let problem = cat_turn(cat(), 30, 1.0);
    let model = problem.model.clone();
    let rp = RobustProblem::new(problem.clone(), vec![model.clone(); 3]).unwrap();
    // From controls that hold the start (zero here: no gravity), not from a plan.
    let u0 = hold_controls(&rp);
    assert!(u0.iter().all(|&u| u == 0.0));
    let robust = solve_robust(&rp, &u0, &Settings::default()).unwrap();
    assert!(robust.converged(), "robust: {:?}", robust.status);
    assert!(
        robust.constraint_violation < 1e-10,
        "violation {:e}",
        robust.constraint_violation
    );
    assert!(robust.task_cost < 1e-3, "task {}", robust.task_cost);
    for q in &robust.q[1..] {
        assert_eq!(q, &robust.q[0], "identical samples, identical trajectories");
    }
    // The robust answer is the plain solve's: started there, the plain solve (its own
    // evaluator on the manifold, SQP on the root's six rows) converges without moving.
    let guess = problem.clone().with_initial_guess(robust.q[0].clone());
    let plain = solve_batch(&[guess], &Settings::default(), &CpuEvaluator, None)
        .pop()
        .unwrap();
    assert!(plain.converged(), "plain: {:?}", plain.status);
    // Both stop when a step predicts less than 1e-12 (1 + Φ): the costs agree to that, and
    // the controls to about sqrt(1e-12 / (h R)) ≈ 2e-5 along the flattest direction (the
    // effort's curvature h R = 0.004); a difference in the formulations (a weight, a target's
    // error) would move them by the size of the controls, ~4e-2.
    let size = plain.u.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let du = max_abs_diff(&robust.u, &plain.u);
    let dq = max_abs_diff(&robust.q[0], &plain.q);
    assert!(size > 1e-2, "the cat moves: controls of size {size:e}");
    assert!(
        du < 2e-4 && dq < 2e-4,
        "robust vs plain: controls {du:e} (size {size:e}), trajectory {dq:e}"
    );
    assert!(
        (robust.cost - plain.cost).abs() < 1e-10 * (1.0 + plain.cost),
        "cost {} vs {}",
        robust.cost,
        plain.cost
    );
}

/// A robust plan's trajectories obey the sample's dynamics, tendon and fluid forces included:
/// the unactuated rows of tau vanish and the actuated ones are gear · u.
fn assert_obeys_dynamics(rp: &RobustProblem, u: &[f64], qs: &[Vec<f64>]) {
    for (model, q) in rp.models.iter().zip(qs) {
        let mut problem = rp.problem.clone();
        problem.model = model.clone();
        let tau = knot_forces(&problem, q).unwrap();
        let (nv, nu) = (model.nv(), model.nu());
        let (dofs, _) = problem.actuation();
        for (t, tau_t) in tau.chunks(nv).enumerate() {
            let mut expected = vec![0.0; nv];
            for (k, &d) in dofs.iter().enumerate() {
                expected[d] = model.actuators[k].gear * u[t * nu + k];
            }
            let err = max_abs_diff(tau_t, &expected);
            assert!(err < 1e-8, "knot {}: tau off by {err:e}", t + 1);
        }
    }
}

#[test]
fn tendon_forces_and_fluid_are_accepted_and_solved() {
    // The cat with a tendon spring, damper and armature coupling its bend and twist.
    let tendon = with(
        "models/cat.xml",
        r#"<tendon><fixed name="spine" stiffness="4" damping="0.3" armature="0.01">
           <joint joint="bend_y" coef="1"/><joint joint="twist" coef="0.5"/>
           </fixed></tendon>"#,
    );
    assert!(tendon.tendons[0].stiffness > 0.0);
    let problems = [
        ("tendon", cat_turn(tendon, 25, 1.0), 0.05),
        (
            "fluid and tendon",
            swimmer_problem(swimmer(), 20, 0.05),
            0.2,
        ),
    ];
    for (name, problem, mass_spread) in problems {
        let spread = Perturbation {
            mass_spread,
            ..Default::default()
        };
        let models = samples(&problem.model, &spread, 4, 7);
        let rp = RobustProblem::new(problem, models).unwrap();
        let u0 = hold_controls(&rp);
        let robust = solve_robust(&rp, &u0, &Settings::default()).unwrap();
        assert!(robust.converged(), "{name}: {:?}", robust.status);
        assert!(robust.constraint_violation < 1e-10, "{name}");
        assert_obeys_dynamics(&rp, &robust.u, &robust.q);
        assert!(
            max_abs_diff(&robust.u, &u0) > 1e-2,
            "{name}: the plan is the hold"
        );
        // The task improved on the hold's (every sample simulated from u0).
        let hold = CoupledState::new(&rp, &u0, 1.0)
            .unwrap()
            .evaluate(false, false)
            .task;
        assert!(
            robust.task_cost < 0.5 * hold,
            "{name}: task {} vs the hold's {hold}",
            robust.task_cost
        );
    }
}

#[test]
fn the_floating_base_example_converges_and_beats_the_nominal_plan() {
    let path = format!(
        "{}/examples/free_floating_robust.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let file = dircol::ensemble::file::load(&path).unwrap();
    let problem = file.problem.problems[0].clone();
    assert!(!problem.model.is_scalar());
    let spec = &file.robust;
    let models = samples(
        &problem.model,
        &spec.perturbation(),
        spec.train_samples,
        spec.seed,
    );
    let rp = RobustProblem::new(problem.clone(), models).unwrap();
    let settings = spec.settings(&file.problem.settings).unwrap();
    let robust = solve_robust(&rp, &hold_controls(&rp), &settings).unwrap();
    assert!(robust.converged(), "{:?}", robust.status);
    assert!(robust.constraint_violation < 1e-10);
    // The nominal plan: the coupled solver on the nominal model alone.
    let single = RobustProblem::new(problem.clone(), vec![problem.model.clone()]).unwrap();
    let nominal = solve_robust(&single, &hold_controls(&single), &settings).unwrap();
    assert!(nominal.converged(), "{:?}", nominal.status);
    // Both executed open loop on held-out models (seed + 1): the robust median error is lower.
    let held_out = samples(&problem.model, &spec.perturbation(), 40, spec.seed + 1);
    let measure = dircol::ensemble::experiment::ErrorMeasure::State;
    let median = |u: &[f64]| {
        let runs = dircol::ensemble::experiment::execute(&problem, &held_out, u);
        let errors: Vec<f64> = runs
            .iter()
            .zip(&held_out)
            .map(|(q, m)| measure.error(&problem, m, q))
            .collect();
        dircol::ensemble::experiment::Summary::of(&errors).median
    };
    let (robust_error, nominal_error) = (median(&robust.u), median(&nominal.u));
    assert!(
        robust_error < 0.6 * nominal_error,
        "median final-state error: robust {robust_error:e}, nominal {nominal_error:e}"
    );
}

#[test]
fn the_state_error_is_the_tangent_distance_to_the_targets() {
    let problem = cat_turn(cat(), 4, 1.0);
    let model = &problem.model;
    let (nq, goal) = (model.nq(), problem.configuration_targets[0].target.clone());
    // The last two knots: the target turned by d (root and shape), at rest.
    let d = [0.3, -0.1, 0.2, 0.4, 0.5, -0.6, 0.02, -0.03, 0.06];
    let end = turned(model, &goal, &d);
    let mut q = vec![0.0; 5 * nq];
    for k in 0..5 {
        q[k * nq..(k + 1) * nq].copy_from_slice(&end);
    }
    let error = dircol::ensemble::experiment::ErrorMeasure::State.error(&problem, model, &q);
    // Only the shape is targeted (the root's weights are zero); the velocity is zero.
    let expected = (0.02f64.powi(2) + 0.03f64.powi(2) + 0.06f64.powi(2)).sqrt();
    assert!((error - expected).abs() < 1e-12, "{error} vs {expected}");
}
