//! Interactive control with online model learning (`policy::online`): the desired-next-state
//! controller reproduces the torque policy under the model the policy was trained on, the
//! true-model controller realizes the nominal model's motion on a perturbed robot, and the
//! online estimate learns the robot's masses from the transitions it sees.

use dircol::identify::PER_BODY;
use dircol::model;
use dircol::policy::online::{online_rollout, perturbed_masses, Mode, OnlineExperiment, Robots};
use dircol::policy::{rollout, store, Output, Policy, SuccessCriterion};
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
    let perturbed = |spread| Robots::Perturbed {
        spread,
        com_shift: 0.0,
        seed: 2,
    };
    let experiment =
        OnlineExperiment::run(&policy, None, &starts, &criterion, perturbed(0.4)).unwrap();
    assert_eq!(experiment.runs.len(), 4);
    assert_eq!(
        experiment.success_rates(),
        [Some(1.0); 4],
        "the loose criterion holds"
    );
    let json = experiment.to_json();
    assert_eq!(json["mass_scales"].as_array().unwrap().len(), 4);
    assert_eq!(
        json["mass_estimates"].as_array().unwrap().len(),
        problem.horizon - 1
    );
    assert!(OnlineExperiment::run(&policy, None, &starts, &criterion, perturbed(1.5)).is_err());
    // One given robot: every instance runs on it, and its mass ratios are reported.
    let heavy = dircol::policy::online::with_mass_scales(&problem.model, &[1.3, 0.8]);
    let given = OnlineExperiment::run(
        &policy,
        None,
        &starts,
        &criterion,
        Robots::Given(Box::new(heavy)),
    )
    .unwrap();
    for scales in &given.mass_scales {
        assert!(close(scales, &[1.3, 0.8], 1e-12), "{scales:?}");
    }
    assert_eq!(given.to_json()["true_model"], "cartpole");
}

/// A next-state policy that always asks for the same acceleration ā: a network with zero
/// weights outputs its output mean.
fn constant_next_state(model: &model::Model, target: &[f64]) -> Policy {
    let mut policy = Policy::for_model_as(model, Output::NextState, &[4], 1).unwrap();
    policy.net.params.iter_mut().for_each(|p| *p = 0.0);
    policy.net.output_mean = target.to_vec();
    policy
}

#[test]
fn a_next_state_policy_is_realized_exactly_on_a_fully_actuated_arm() {
    // arm7 under gravity: u* = M ā + b exactly, so the closed loop's second differences are
    // h² ā at every step, on the nominal robot (rollout) and, with the true-model or online
    // controller, on a robot whose masses are off.
    let model = model::load("tests/data/arm7.xml").unwrap();
    let h = 0.01;
    let q0 = vec![0.1, 0.3, -0.2, 0.5, 0.0, -0.4, 0.2];
    let problem = Problem::new(model.clone().into(), 40)
        .with_timestep(h)
        .with_pin(0, q0.clone())
        .with_pin(1, q0);
    let target = [0.5, -1.0, 0.25, 2.0, -0.5, 1.0, 3.0];
    let policy = constant_next_state(&model, &target);
    let anything = SuccessCriterion {
        target: vec![0.0; 7],
        tolerance: vec![1e9; 7],
        wrap: vec![false; 7],
        from: 0.0,
    };
    let second_differences_are = |q: &[f64], tol: f64| {
        let n = 7;
        for t in 1..problem.horizon {
            for i in 0..n {
                let d = (q[(t + 1) * n + i] - 2.0 * q[t * n + i] + q[(t - 1) * n + i]) / (h * h);
                assert!(
                    (d - target[i]).abs() <= tol * target[i].abs(),
                    "knot {t}, joint {i}: {d} vs {}",
                    target[i]
                );
            }
        }
    };
    let plain = rollout(&policy, &problem, &anything).unwrap();
    second_differences_are(&plain.q, 1e-8);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let (robot, _) = perturbed_masses(&model, 0.4, &mut rng);
    let truth = online_rollout(&policy, &problem, &robot, &anything, Mode::True).unwrap();
    second_differences_are(&truth.q, 1e-8);
    // Under the nominal model on that robot, the motion is not the one asked for.
    let nominal = online_rollout(&policy, &problem, &robot, &anything, Mode::Nominal).unwrap();
    let n = 7;
    let t = problem.horizon - 1;
    let d: f64 = (nominal.q[(t + 1) * n + 3] - 2.0 * nominal.q[t * n + 3]
        + nominal.q[(t - 1) * n + 3])
        / (h * h);
    assert!((d - target[3]).abs() > 1e-3, "nominal realizes {d} exactly");
    // The next-state policy has no torques of its own.
    assert!(online_rollout(&policy, &problem, &robot, &anything, Mode::Torque).is_err());
    let experiment = OnlineExperiment::run(
        &policy,
        None,
        std::slice::from_ref(&problem),
        &anything,
        Robots::Given(Box::new(robot)),
    )
    .unwrap();
    assert_eq!(experiment.success_rates()[0], None);
    assert!(experiment.to_json()["success_rates"]["torque"].is_null());
}

#[test]
fn a_next_state_policy_survives_its_file() {
    let model = model::load("tests/data/arm7.xml").unwrap();
    let policy = Policy::for_model_as(&model, Output::NextState, &[5], 2).unwrap();
    assert_eq!(policy.width(), 7);
    let bytes = store::to_bytes(&policy).unwrap();
    let back = store::from_bytes(&bytes).unwrap();
    assert_eq!(back, policy);
    assert_eq!(back.output, Output::NextState);
    // A controls policy with a next-state network's width is refused on write.
    let mut wrong = policy.clone();
    wrong.output = Output::Controls;
    wrong.nu = 3;
    wrong.model.as_mut().unwrap().nu = 3;
    let err = store::to_bytes(&wrong).unwrap_err().to_string();
    assert!(err.contains("outputs"), "{err}");
}

#[test]
fn the_online_command_takes_a_baseline_and_a_true_model_and_names_bad_ones() {
    let dir = std::env::temp_dir().join(format!("dircol-online-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cartpole = model::load("models/cartpole.xml").unwrap();
    let next = Policy::for_model_as(&cartpole, Output::NextState, &[4], 1).unwrap();
    let torque = Policy::for_model(&cartpole, &[4], 2).unwrap();
    let (next_path, torque_path) = (dir.join("next.policy"), dir.join("torque.policy"));
    store::save(&next, &next_path).unwrap();
    store::save(&torque, &torque_path).unwrap();
    let heavy = dir.join("heavy.xml");
    std::fs::write(
        &heavy,
        std::fs::read_to_string("models/cartpole.xml")
            .unwrap()
            .replace("mass=\"0.3\"", "mass=\"0.4\""),
    )
    .unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec![
            "policy".to_string(),
            "eval".into(),
            next_path.display().to_string(),
            "examples/cartpole_online.toml".into(),
            "--online".into(),
            "--initial-states".into(),
            "3".into(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        std::process::Command::new(env!("CARGO_BIN_EXE_dircol"))
            .args(&args)
            .output()
            .unwrap()
    };
    let out_json = dir.join("online.json");
    let ok = run(&[
        "--baseline",
        torque_path.to_str().unwrap(),
        "--true-model",
        heavy.to_str().unwrap(),
        "--out",
        out_json.to_str().unwrap(),
    ]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_json).unwrap()).unwrap();
    let online = &json["online"];
    assert_eq!(online["true_model"], "cartpole");
    assert!(online["success_rates"]["torque"].is_number(), "{online}");
    let pole = cartpole.body_index("pole").unwrap();
    let ratio = online["mass_scales"][0][pole].as_f64().unwrap();
    assert!((ratio - 0.4 / 0.3).abs() < 1e-12, "{ratio}");
    // Without a baseline a next-state policy has no torque row.
    let no_baseline = run(&["--out", out_json.to_str().unwrap()]);
    assert!(no_baseline.status.success());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_json).unwrap()).unwrap();
    assert!(json["online"]["success_rates"]["torque"].is_null());
    // A baseline that is itself a next-state policy, and a true model of another robot, are
    // refused with exit 2 and a message naming them.
    let bad = run(&["--baseline", next_path.to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(2));
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(e.contains("baseline"), "{e}");
    let other = run(&["--true-model", "models/arm7.xml"]);
    assert_eq!(other.status.code(), Some(2));
    let e = String::from_utf8_lossy(&other.stderr);
    assert!(e.contains("--true-model") && e.contains("arm7"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn perturbed_robots_move_centres_of_mass_within_the_shift() {
    let model = model::load("tests/data/arm7.xml").unwrap();
    let draw = |shift| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        dircol::policy::online::perturbed_robot(&model, 0.4, shift, &mut rng)
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (masses_only, _) = perturbed_masses(&model, 0.4, &mut rng);
    assert_eq!(draw(0.0), masses_only, "no shift draws nothing more");
    let shifted = draw(0.02);
    let mut largest = 0.0f64;
    for ((a, b), nominal) in shifted
        .bodies
        .iter()
        .zip(&masses_only.bodies)
        .zip(&model.bodies)
    {
        assert_eq!(a.mass, b.mass);
        assert_ne!(a.mass, nominal.mass);
        let d = a.com - nominal.com;
        largest = largest.max(d.abs().max_element());
        assert!(d.abs().max_element() <= 0.02, "{d:?}");
    }
    assert!(largest > 0.005, "the centres moved: {largest}");
}
