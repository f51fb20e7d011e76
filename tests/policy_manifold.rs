//! Policies on floating bases and on models with tendon and fluid forces (issue 15): feedback
//! gains on the manifold against re-solved tails, a small training on the falling cat whose
//! rollouts keep unit quaternions, the policy table's sizes (nq, nv, 2·nv), and gains on a
//! model with a tendon spring and fluid forces against re-solved tails.

use dircol::dynamics::configuration::{differentiate, integrate};
use dircol::eval::CpuEvaluator;
use dircol::model::Model;
use dircol::policy::file::{instance, InitialStates, PolicySpec, Stream, SuccessSpec};
use dircol::policy::gain::{feedback_gains, tail_problem};
use dircol::policy::{rollout, store, train, Method, TrainOptions};
use dircol::problem::Problem;
use dircol::solver::{solve_batch, Settings};
use std::sync::Arc;

fn cat() -> Arc<Model> {
    Arc::new(dircol::model::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/cat.xml")).unwrap())
}

/// The cat (free root, three motors at the waist) from rest, asked to roll its front half by
/// 0.4 rad about x and to keep still: a running cost on every knot after the start.
fn cat_task(horizon: usize) -> Problem {
    let model = cat();
    let nv = model.nv();
    let mut goal = model.reference_configuration();
    integrate(
        &model,
        &mut goal,
        &[0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0],
        1.0,
    );
    let weights = [0.1, 0.1, 0.1, 1.0, 1.0, 1.0, 0.3, 0.3, 0.3];
    let rest = model.reference_configuration();
    let mut p = Problem::new(model, horizon)
        .with_timestep(0.05)
        .with_effort(vec![0.1; 3])
        .with_control_bounds(None)
        .with_pin(0, rest.clone())
        .with_pin(1, rest);
    for t in 2..=horizon {
        p = p.with_configuration_target(t, goal.clone(), weights.to_vec());
        p = p.with_velocity_target(t, vec![0.0; nv], vec![0.05; nv]);
    }
    p
}

/// Solver settings tight enough for difference quotients of re-solved tails.
fn tight() -> Settings {
    Settings {
        constraint_tolerance: 1e-11,
        optimality_tolerance: 1e-15,
        max_iterations: 2000,
        ..Settings::default()
    }
}

/// Checks K_t of `problem`'s solution at `knots` against central differences of re-solved
/// tails, perturbing the state on the manifold: q_t ⊕ ±δ e_c or v_t ± δ e_c, then
/// q_{t−1} = q ⊕ (−h v). Returns the worst error relative to the largest gain of the knot.
fn gains_against_re_solved_tails(problem: &Problem, knots: &[usize], delta: f64) -> f64 {
    let model = &*problem.model;
    let (nq, nv, h) = (model.nq(), model.nv(), problem.timestep);
    let solution = solve_batch(std::slice::from_ref(problem), &tight(), &CpuEvaluator, None)
        .pop()
        .unwrap();
    assert!(solution.converged(), "{:?}", solution.status);
    let gains = feedback_gains(problem, &solution.q).unwrap();
    assert_eq!((gains.nu, gains.nx), (model.nu(), 2 * nv));
    assert!(
        gains.stationarity < 1e-6,
        "stationarity {}",
        gains.stationarity
    );
    let mut worst = 0.0f64;
    for &t in knots {
        let k = gains.at(t);
        let (q_prev, q_cur) = (
            &solution.q[(t - 1) * nq..t * nq],
            &solution.q[t * nq..(t + 1) * nq],
        );
        let mut v_cur = vec![0.0; nv];
        differentiate(model, q_prev, q_cur, h, &mut v_cur);
        let scale = k.iter().fold(1e-3f64, |m, x| m.max(x.abs()));
        for col in 0..2 * nv {
            let mut u = [vec![], vec![]];
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                let (mut q, mut v) = (q_cur.to_vec(), v_cur.clone());
                if col < nv {
                    let mut e = vec![0.0; nv];
                    e[col] = sign * delta;
                    integrate(model, &mut q, &e, 1.0);
                } else {
                    v[col - nv] += sign * delta;
                }
                let mut prev = q.clone();
                integrate(model, &mut prev, &v, -h);
                let tail = tail_problem(problem, t, &prev, &q, &solution.q).unwrap();
                let s = solve_batch(std::slice::from_ref(&tail), &tight(), &CpuEvaluator, None)
                    .pop()
                    .unwrap();
                assert!(s.converged(), "tail at {t}: {:?}", s.status);
                u[side] = s.u[..model.nu()].to_vec();
            }
            for r in 0..model.nu() {
                let fd = (u[0][r] - u[1][r]) / (2.0 * delta);
                let err = (k[r * 2 * nv + col] - fd).abs() / scale;
                worst = worst.max(err);
                assert!(
                    err < 1e-3,
                    "knot {t} row {r} column {col}: K {} vs FD {fd} (scale {scale})",
                    k[r * 2 * nv + col]
                );
            }
        }
    }
    worst
}

/// (1) On the free-floating cat, K_t (nu × 2nv, tangent columns) is the derivative of the
/// re-solved optimal control with respect to the state perturbed on the manifold: the rotation
/// columns are right only with the difference blocks A⁻¹, B of the quaternion pair.
#[test]
fn floating_base_gains_match_re_solved_tails() {
    let base = cat_task(10);
    let model = base.model.clone();
    let mut q = model.reference_configuration();
    integrate(
        &model,
        &mut q,
        &[0.0, 0.0, 0.0, 0.3, -0.2, 0.5, 0.2, -0.1, 0.3],
        1.0,
    );
    let v = [0.05, -0.02, 0.01, 0.4, -0.3, 0.2, 0.1, 0.2, -0.1];
    let problem = instance(&base, &q, &v);
    let worst = gains_against_re_solved_tails(&problem, &[1, 4, 7], 1e-4);
    eprintln!("cat: worst relative K error {worst:.2e}");
}

/// A cat-like arm welded to the world: two hinges coupled by a fixed tendon with a spring and a
/// damper, in a viscous, dense fluid (MuJoCo's inertia-box model), both hinges driven.
const TENDON_FLUID: &str = r#"<mujoco model="tendon_fluid">
  <option timestep="0.02" density="1000" viscosity="0.05" wind="0.2 0 0" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="upper" pos="0 0 1">
      <joint name="shoulder" axis="0 1 0" damping="0.05"/>
      <geom type="box" pos="0.15 0 0" size="0.15 0.04 0.02" mass="1"/>
      <body name="lower" pos="0.3 0 0">
        <joint name="elbow" axis="0 1 0"/>
        <geom type="box" pos="0.12 0 0" size="0.12 0.05 0.015" mass="0.6"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="coupling" stiffness="4" damping="0.3" springlength="0.2">
      <joint joint="shoulder" coef="1"/>
      <joint joint="elbow" coef="-0.6"/>
    </fixed>
  </tendon>
  <actuator>
    <motor joint="shoulder"/>
    <motor joint="elbow"/>
  </actuator>
</mujoco>"#;

/// (3) Tendon forces and fluid forces: accepted by the gains and by rollouts, and the gains
/// match re-solved tails (they would not if the linearization left either force out).
#[test]
fn tendon_and_fluid_models_are_accepted_and_their_gains_match() {
    let model = Arc::new(dircol::model::mjcf::parse(TENDON_FLUID).unwrap());
    assert!(model.fluid.is_active() && !model.tendons.is_empty());
    let horizon = 20;
    let mut base = Problem::new(model.clone(), horizon)
        .with_timestep(0.02)
        .with_effort(vec![0.1, 0.1])
        .with_control_bounds(None)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0]);
    for t in 2..=horizon {
        base = base.with_configuration_target(t, vec![0.5, -0.4], vec![1.0, 1.0]);
        base = base.with_velocity_target(t, vec![0.0, 0.0], vec![0.05, 0.05]);
    }
    let problem = instance(&base, &[0.1, 0.2], &[0.3, -0.2]);
    let worst = gains_against_re_solved_tails(&problem, &[1, 8, 15], 1e-3);
    eprintln!("tendon + fluid: worst relative K error {worst:.2e}");
    // A rollout runs (it refused these models before): a zero policy is the passive motion,
    // which the tendon spring and the fluid move away from the start.
    let mut policy = dircol::policy::Policy::for_model(&model, &[4], 0).unwrap();
    policy.net.params.iter_mut().for_each(|p| *p = 0.0);
    let criterion = dircol::policy::SuccessCriterion {
        target: vec![0.1, 0.2],
        tolerance: vec![1e-9, 1e-9],
        wrap: vec![false, false],
        from: 0.0,
    };
    let run = rollout(&policy, &problem, &criterion).unwrap();
    assert!(run.cost.is_some() && !run.success);
    assert!(run.q.iter().all(|x| x.is_finite()));
}

/// The cat's policy table: q boxes per coordinate (the quaternion's box deliberately not on the
/// unit sphere: samples are normalized), v boxes per velocity, noise on the tangent.
fn cat_spec(model: &Model) -> PolicySpec {
    let (nq, nv) = (model.nq(), model.nv());
    let mut q_low = vec![0.0; nq];
    let mut q_high = vec![0.0; nq];
    // Root position 0..3, quaternion 3..7 (w, x, y, z), waist joints 7..10.
    (q_low[3], q_high[3]) = (0.9, 1.0);
    for i in 4..7 {
        (q_low[i], q_high[i]) = (-0.15, 0.15);
    }
    for i in 7..10 {
        (q_low[i], q_high[i]) = (-0.2, 0.2);
    }
    let mut noise = vec![0.01; nv];
    noise.extend(vec![0.05; nv]);
    PolicySpec {
        trajectories: 4,
        iterations: 2,
        epochs: 10,
        batch_size: 16,
        learning_rate: 3e-3,
        hidden: vec![8],
        noise,
        noise_copies: 1,
        output: dircol::policy::Output::Controls,
        consistency: None,
        seed: 1,
        validation_states: 2,
        eval_states: 2,
        initial_state: InitialStates {
            q_low,
            q_high,
            v_low: vec![-0.1; nv],
            v_high: vec![0.1; nv],
        },
        success: SuccessSpec {
            target: model.reference_configuration(),
            tolerance: vec![10.0; nq],
            wrap: vec![],
            from: 0.0,
        },
    }
}

/// (2) A tiny joint training on the cat (with noise injected on the tangent) runs, its input is
/// (q, v) with nq + nv numbers, it survives the policy file, and its closed-loop rollouts from
/// fresh states keep unit quaternions at every knot (the start included: the box's samples are
/// off the unit sphere until normalized).
#[test]
fn a_floating_base_policy_trains_and_its_rollouts_keep_unit_quaternions() {
    let base = cat_task(12);
    let model = base.model.clone();
    let (nq, nv) = (model.nq(), model.nv());
    let spec = cat_spec(&model);
    spec.validate(&base).unwrap();
    let report = train(
        &base,
        &Settings::default(),
        &spec,
        &TrainOptions {
            method: Method::Joint,
            noise_copies: spec.noise_copies,
        },
        &CpuEvaluator,
        &|_| {},
    )
    .unwrap();
    let policy = &report.policy;
    assert_eq!(
        (policy.nq, policy.nv, policy.net.sizes[0]),
        (nq, nv, nq + nv)
    );
    let losses = &report.epoch_losses;
    assert!(losses.iter().all(|l| l.is_finite()), "{losses:?}");
    assert!(
        losses[losses.len() - 1] < losses[0],
        "loss {} → {}",
        losses[0],
        losses[losses.len() - 1]
    );
    assert!(
        report.gain_stationarity < 1e-5,
        "{}",
        report.gain_stationarity
    );
    let bytes = store::to_bytes(policy).unwrap();
    assert_eq!(&store::from_bytes(&bytes).unwrap(), policy);
    let criterion = spec.criterion(&base).unwrap();
    for (q, v) in spec.initial_states(3, 7, Stream::Evaluation) {
        let raw: f64 = q[3..7].iter().map(|x| x * x).sum();
        assert!((raw - 1.0).abs() > 1e-6, "the sample is not already unit");
        let run = rollout(policy, &instance(&base, &q, &v), &criterion).unwrap();
        assert!(run.cost.is_some(), "the rollout diverged");
        assert!(run.u.iter().any(|u| u.abs() > 1e-6), "the policy acts");
        for (k, knot) in run.q.chunks_exact(nq).enumerate() {
            let norm: f64 = knot[3..7].iter().map(|x| x * x).sum();
            assert!((norm - 1.0).abs() < 1e-12, "knot {k}: |quat|² = {norm}");
        }
    }
}

/// Sizes of the policy table on a floating base name the field and the expected size: q
/// boxes nq, v boxes nv, noise 2·nv; a quaternion component cannot wrap.
#[test]
fn policy_table_sizes_follow_nq_and_nv() {
    let base = cat_task(12);
    let model = base.model.clone();
    let (nq, nv) = (model.nq(), model.nv());
    type Edit = Box<dyn Fn(&mut PolicySpec)>;
    let cases: Vec<(Edit, String, String)> = vec![
        (
            Box::new(move |s| s.noise = vec![0.01; 2 * nq]),
            "policy.noise".into(),
            format!("expected {} (2·nv", 2 * nv),
        ),
        (
            Box::new(move |s| s.initial_state.v_low = vec![0.0; nq]),
            "policy.initial_state.v_low".into(),
            format!("expected {nv} (nv"),
        ),
        (
            Box::new(move |s| s.initial_state.q_high = vec![0.0; nv]),
            "policy.initial_state.q_high".into(),
            format!("expected {nq} (nq"),
        ),
        (
            Box::new(move |s| {
                s.success.wrap = vec![false; nq];
                s.success.wrap[4] = true;
            }),
            "policy.success.wrap[4]".into(),
            "quaternion".into(),
        ),
    ];
    for (edit, field, says) in cases {
        let mut spec = cat_spec(&model);
        edit(&mut spec);
        let e = spec.validate(&base).unwrap_err().to_string();
        assert!(e.contains(&field) && e.contains(&says), "{e}");
    }
}
