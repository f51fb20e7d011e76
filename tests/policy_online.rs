//! Interactive control with online model learning (`policy::online`): the desired-next-state
//! controller reproduces the torque policy under the model the policy was trained on, the
//! true-model controller realizes the nominal model's motion on a perturbed robot, and the
//! online estimate learns the robot's masses from the transitions it sees.

use dircol::identify::PER_BODY;
use dircol::model;
use dircol::policy::online::{online_rollout, perturbed_masses, Mode, OnlineExperiment};
use dircol::policy::{Policy, SuccessCriterion};
use dircol::problem::Problem;
use rand::SeedableRng;
use std::f64::consts::PI;

/// The cart-pole from hanging, slightly off, for 3 s; a seeded random policy with small weights
/// (its motion is what matters here, not success).
fn setup() -> (Problem, Policy, SuccessCriterion) {
    let model = model::load("tests/data/cartpole.xml").unwrap();
    let h = 0.02;
    let problem = Problem::new(model.clone().into(), 150)
        .with_timestep(h)
        .with_pin(0, vec![0.0, 0.1])
        .with_pin(1, vec![0.01, 0.12]);
    let mut policy = Policy::for_model(&model, &[8], 3).unwrap();
    policy.net.params.iter_mut().for_each(|p| *p *= 2.0);
    let loose = SuccessCriterion {
        target: vec![0.0, PI],
        tolerance: vec![1e9, 1e9],
        wrap: vec![false, true],
        from: 0.0,
    };
    (problem, policy, loose)
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()))
}

#[test]
fn the_nominal_controller_is_the_torque_policy_and_the_true_one_tracks_the_nominal_motion() {
    let (problem, policy, criterion) = setup();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (robot, scales) = perturbed_masses(&problem.model, 0.4, &mut rng);
    assert!(scales.iter().any(|s| (s - 1.0).abs() > 0.05), "{scales:?}");
    let torque = online_rollout(&policy, &problem, &robot, &criterion, Mode::Torque).unwrap();
    let nominal = online_rollout(&policy, &problem, &robot, &criterion, Mode::Nominal).unwrap();
    // Inverting the nominal model for the nominal model's own next state gives back π(x).
    assert!(
        close(&nominal.u, &torque.u, 1e-9),
        "nominal controls differ from the policy's"
    );
    // On the nominal robot itself, the true-model controller is the torque policy too.
    let plain = online_rollout(&policy, &problem, &problem.model, &criterion, Mode::True).unwrap();
    let reference =
        online_rollout(&policy, &problem, &problem.model, &criterion, Mode::Torque).unwrap();
    assert!(close(&plain.q, &reference.q, 1e-9));
    // On the perturbed robot, the true-model controller makes it move as the nominal model
    // would under the policy, so its trajectory is the nominal closed loop's (the cart-pole has
    // one actuator for two dofs: only where the least squares can match both accelerations;
    // here the first steps, before the states part).
    let tracked = online_rollout(&policy, &problem, &robot, &criterion, Mode::True).unwrap();
    let n = problem.nq();
    assert!(
        close(&tracked.q[..6 * n], &reference.q[..6 * n], 1e-3),
        "true-model controller: {:?} vs nominal {:?}",
        &tracked.q[..6 * n],
        &reference.q[..6 * n]
    );
}

#[test]
fn the_online_estimate_learns_the_robots_masses() {
    let (problem, policy, criterion) = setup();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let (robot, _) = perturbed_masses(&problem.model, 0.4, &mut rng);
    let run = online_rollout(&policy, &problem, &robot, &criterion, Mode::Online).unwrap();
    assert_eq!(run.estimates.len(), problem.horizon - 1);
    let last = run.estimates.last().unwrap();
    // The total mass on the rail (cart + pole: the slide's row) and the pole's first moment
    // about the pivot are identifiable from the motion; both come out as the robot's.
    let total: f64 = (0..robot.bodies.len()).map(|b| last[PER_BODY * b]).sum();
    let true_total = robot.total_mass();
    assert!(
        (total - true_total).abs() <= 1e-3 * true_total,
        "total mass {total}, robot {true_total}, nominal {}",
        problem.model.total_mass()
    );
    let pole = robot.body_index("pole").unwrap();
    let true_moment = robot.bodies[pole].mass * robot.bodies[pole].com.z;
    let moment = last[PER_BODY * pole + 3];
    assert!(
        (moment - true_moment).abs() <= 1e-3 * true_moment.abs(),
        "pole m·c_z {moment}, robot {true_moment}"
    );
}

#[test]
fn the_experiment_runs_every_mode_on_the_same_robots() {
    let (problem, policy, criterion) = setup();
    let starts: Vec<Problem> = (0..4)
        .map(|i| {
            let q = vec![0.02 * i as f64, 0.1];
            problem.clone().with_pin(0, q.clone()).with_pin(1, q)
        })
        .collect();
    let experiment = OnlineExperiment::run(&policy, &starts, &criterion, 0.4, 2).unwrap();
    assert_eq!(experiment.runs.len(), 4);
    assert_eq!(
        experiment.success_rates(),
        [1.0; 4],
        "the loose criterion holds"
    );
    let json = experiment.to_json();
    assert_eq!(json["mass_scales"].as_array().unwrap().len(), 4);
    assert_eq!(
        json["mass_estimates"].as_array().unwrap().len(),
        problem.horizon - 1
    );
    assert!(OnlineExperiment::run(&policy, &starts, &criterion, 1.5, 2).is_err());
}
