//! Policy learning: feedback gains against re-solved trajectories, the MLP gradient against
//! finite differences, policy files, and a small end-to-end training that must improve.

use dircol::eval::CpuEvaluator;
use dircol::policy::file::{self as policy_file, instance, PolicySpec, Stream};
use dircol::policy::gain::{feedback_gains, tail_problem};
use dircol::policy::mlp::Mlp;
use dircol::policy::{store, train, Method, Output, Policy, PolicyError, TrainOptions};
use dircol::problem::Problem;
use dircol::solver::{solve, solve_batch, Settings};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A short cart-pole task: from near hanging toward upright with a running cost (1.2 s).
fn short_cartpole(horizon: usize) -> Problem {
    let model = dircol::model::load(root().join("models/cartpole.xml")).unwrap();
    let mut p = Problem::new(model.into(), horizon)
        .with_timestep(0.02)
        .with_effort(vec![0.1])
        .with_control_bounds(None);
    for t in 2..=horizon {
        p = p.with_configuration_target(t, vec![0.0, std::f64::consts::PI], vec![0.5, 2.0]);
        p = p.with_velocity_target(t, vec![0.0, 0.0], vec![0.05, 0.05]);
    }
    p
}

/// The gains' multiplier fit and the solver's own dynamics multipliers are the same λ at a
/// converged answer (same layout, same sign).
#[test]
fn fitted_multipliers_match_the_solvers() {
    let problem = instance(&short_cartpole(60), &[0.1, 0.3], &[0.1, -0.2]);
    let solution = solve(&problem);
    assert!(solution.converged(), "{:?}", solution.status);
    let gains = feedback_gains(&problem, &solution.q).unwrap();
    let solver = solution
        .dynamics_multipliers
        .expect("the hinge row is hard");
    assert_eq!(gains.multipliers.len(), solver.len());
    let largest = solver.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let gap = gains
        .multipliers
        .iter()
        .zip(&solver)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    // Measured: 1.5e-8 relative.
    assert!(
        largest > 0.0 && gap <= 1e-6 * largest,
        "differ by {gap:e} of {largest:e}"
    );
}

#[test]
fn feedback_gains_match_re_solved_tails() {
    let base = short_cartpole(60);
    let problem = instance(&base, &[0.1, 0.3], &[0.1, -0.2]);
    let solution = solve(&problem);
    assert!(solution.converged(), "{:?}", solution.status);
    let gains = feedback_gains(&problem, &solution.q).unwrap();
    assert!(
        gains.stationarity < 1e-6,
        "stationarity {}",
        gains.stationarity
    );
    let (n, h) = (2, problem.timestep);
    let mut worst = 0.0f64;
    // Tight tolerances: the difference quotient divides the solver's error by delta.
    let tight = Settings {
        constraint_tolerance: 1e-11,
        optimality_tolerance: 1e-15,
        max_iterations: 2000,
        ..Settings::default()
    };
    for t in [1usize, 7, 30, 50] {
        let k = gains.at(t);
        let (q_prev, q_cur) = (
            &solution.q[(t - 1) * n..t * n],
            &solution.q[t * n..(t + 1) * n],
        );
        // Perturb the state x = (q_t, v_t) along each coordinate: q_{t−1} = q − h v.
        for col in 0..2 * n {
            let delta = 1e-3;
            let mut u = [0.0; 2];
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                let mut q = q_cur.to_vec();
                let mut v: Vec<f64> = (0..n).map(|i| (q_cur[i] - q_prev[i]) / h).collect();
                if col < n {
                    q[col] += sign * delta;
                } else {
                    v[col - n] += sign * delta;
                }
                let prev: Vec<f64> = (0..n).map(|i| q[i] - h * v[i]).collect();
                let tail = tail_problem(&problem, t, &prev, &q, &solution.q).unwrap();
                let s = solve_batch(std::slice::from_ref(&tail), &tight, &CpuEvaluator, None)
                    .pop()
                    .unwrap();
                assert!(s.converged(), "tail at {t}: {:?}", s.status);
                u[side] = s.u[0];
            }
            let fd = (u[0] - u[1]) / (2.0 * delta);
            let scale = k.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            let err = (k[col] - fd).abs() / scale;
            worst = worst.max(err);
            assert!(err < 1e-3, "knot {t} column {col}: K {} vs FD {fd}", k[col]);
        }
    }
    eprintln!("worst relative K error {worst:.2e}");
}

#[test]
fn mlp_gradient_matches_central_differences() {
    let mut net = Mlp::new(&[4, 7, 5, 2], 3).unwrap();
    net.input_mean = vec![0.1, -0.2, 0.3, 0.0];
    net.input_std = vec![0.5, 2.0, 1.0, 0.7];
    net.output_mean = vec![1.0, -1.0];
    net.output_std = vec![3.0, 0.5];
    // Non-zero biases so every parameter matters.
    for (i, p) in net.params.iter_mut().enumerate() {
        *p += 0.01 * ((i * 7919) % 13) as f64;
    }
    let samples = [
        ([0.3, -0.1, 0.8, 0.2], [0.5, -0.7]),
        ([-1.2, 0.4, 0.1, -0.6], [2.0, 0.1]),
    ];
    let loss = |net: &Mlp| {
        let mut ws = net.workspace();
        let mut grad = vec![0.0; net.params.len()];
        samples
            .iter()
            .map(|(x, y)| net.accumulate_gradient(x, y, 0.5, &mut ws, &mut grad))
            .sum::<f64>()
    };
    let mut ws = net.workspace();
    let mut grad = vec![0.0; net.params.len()];
    for (x, y) in &samples {
        net.accumulate_gradient(x, y, 0.5, &mut ws, &mut grad);
    }
    // The loss is the same one forward() predicts.
    let mut u = [0.0; 2];
    net.forward(&samples[0].0, &mut ws, &mut u);
    let direct: f64 = (0..2)
        .map(|k| 0.5 * ((u[k] - samples[0].1[k]) / net.output_std[k]).powi(2))
        .sum();
    let mut g0 = vec![0.0; net.params.len()];
    let l0 = net.accumulate_gradient(&samples[0].0, &samples[0].1, 0.5, &mut ws, &mut g0);
    assert!((direct - l0).abs() < 1e-12 * (1.0 + l0));
    for (i, &g) in grad.iter().enumerate() {
        let eps = 1e-6;
        let (mut plus, mut minus) = (net.clone(), net.clone());
        plus.params[i] += eps;
        minus.params[i] -= eps;
        let fd = (loss(&plus) - loss(&minus)) / (2.0 * eps);
        assert!(
            (fd - g).abs() < 1e-7 * (1.0 + fd.abs()),
            "parameter {i}: backprop {g} vs FD {fd}"
        );
    }
}

fn trained_like_policy() -> Policy {
    let model = dircol::model::load(root().join("models/cartpole.xml")).unwrap();
    let mut p = Policy::for_model(&model, &[8, 8], 11).unwrap();
    p.net.input_mean = vec![0.1, 1.5, 0.0, 0.2];
    p.net.input_std = vec![0.4, 1.1, 0.9, 2.5];
    p.net.output_mean = vec![-0.3];
    p.net.output_std = vec![4.0];
    p
}

#[test]
fn policies_round_trip_through_safetensors() {
    let policy = trained_like_policy();
    let bytes = store::to_bytes(&policy).unwrap();
    assert_eq!(store::from_bytes(&bytes).unwrap(), policy);
    let path =
        std::env::temp_dir().join(format!("dircol-policy-{}.safetensors", std::process::id()));
    store::save(&policy, &path).unwrap();
    let loaded = store::load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(loaded, policy);
    // Same controls, bit for bit.
    let (mut x, mut ws, mut u1, mut u2) = (vec![0.0; 4], policy.net.workspace(), [0.0], [0.0]);
    policy.control(&[0.2, 3.0], &[0.1, -0.4], &mut x, &mut ws, &mut u1);
    loaded.control(&[0.2, 3.0], &[0.1, -0.4], &mut x, &mut ws, &mut u2);
    assert_eq!(u1, u2);
}

/// Safetensors bytes with these F64/F32 tensors and metadata.
fn custom_file(tensors: &[(&str, Vec<usize>, Vec<f64>, bool)], meta: &[(&str, &str)]) -> Vec<u8> {
    use safetensors::tensor::{Dtype, TensorView};
    let data: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, _, v, f32)| {
            if *f32 {
                v.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect()
            } else {
                v.iter().flat_map(|x| x.to_le_bytes()).collect()
            }
        })
        .collect();
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .zip(&data)
        .map(|((name, shape, _, f32), d)| {
            let dtype = if *f32 { Dtype::F32 } else { Dtype::F64 };
            (
                name.to_string(),
                TensorView::new(dtype, shape.clone(), d).unwrap(),
            )
        })
        .collect();
    let meta = meta
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    safetensors::serialize(views, Some(meta)).unwrap()
}

#[test]
fn bad_policy_files_are_named_errors() {
    let good_meta = [
        ("format", "dircol-policy"),
        ("version", "1"),
        ("activation", "tanh"),
        ("nq", "1"),
        ("nu", "1"),
    ];
    let ok = |std: f64, f32: bool| {
        vec![
            ("layers.0.weight", vec![1, 2], vec![0.5, -0.5], f32),
            ("layers.0.bias", vec![1], vec![0.1], false),
            ("input_mean", vec![2], vec![0.0, 0.0], false),
            ("input_std", vec![2], vec![1.0, std], false),
            ("output_mean", vec![1], vec![0.0], false),
            ("output_std", vec![1], vec![1.0], false),
        ]
    };
    // The hand-made file itself is fine.
    let policy = store::from_bytes(&custom_file(&ok(1.0, false), &good_meta)).unwrap();
    assert_eq!(policy.net.sizes, vec![2, 1]);
    let message = |bytes: &[u8]| store::from_bytes(bytes).unwrap_err().to_string();
    assert!(message(b"not a policy").starts_with("not a safetensors file"));
    let full = custom_file(&ok(1.0, false), &good_meta);
    assert!(message(&full[..full.len() - 3]).starts_with("not a safetensors file"));
    let e = message(&custom_file(&ok(1.0, true), &good_meta));
    assert!(e.contains("layers.0.weight") && e.contains("F32"), "{e}");
    let e = message(&custom_file(&ok(0.0, false), &good_meta));
    assert!(e.contains("input_std[1]"), "{e}");
    let e = message(&custom_file(&ok(f64::NAN, false), &good_meta));
    assert!(e.contains("input_std[1]"), "{e}");
    let e = message(&custom_file(&ok(1.0, false)[1..], &good_meta));
    assert!(e.contains("layers.0.weight"), "{e}");
    let mut missing = ok(1.0, false);
    missing.retain(|t| t.0 != "output_std");
    let e = message(&custom_file(&missing, &good_meta));
    assert!(e.contains("output_std") && e.contains("missing"), "{e}");
    let mut wrong = good_meta;
    wrong[0] = ("format", "something-else");
    assert!(message(&custom_file(&ok(1.0, false), &wrong)).contains("metadata.format"));
    wrong = good_meta;
    wrong[3] = ("nq", "2");
    let e = message(&custom_file(&ok(1.0, false), &wrong));
    assert!(e.contains("layers.0.weight") && e.contains("shape"), "{e}");
    wrong = good_meta;
    wrong[4] = ("nu", "x");
    assert!(message(&custom_file(&ok(1.0, false), &wrong)).contains("metadata.nu"));
    // A file that cannot be read names its path.
    let e = store::load("/nonexistent/p.safetensors").unwrap_err();
    assert!(
        matches!(e, PolicyError::Io { .. }) && e.to_string().contains("/nonexistent/p.safetensors")
    );
}

#[test]
fn the_shipped_example_reads_and_its_bad_variants_are_named() {
    let path = root().join("examples/cartpole_policy.toml");
    let file = policy_file::load(&path).unwrap();
    assert_eq!(file.base().horizon, 201);
    assert_eq!(file.policy.trajectories, 100);
    let text = std::fs::read_to_string(&path).unwrap();
    let e = policy_file::parse_as(
        &text.replace("noise = [0.02, 0.02, 0.1, 0.1]", "noise = [0.1]"),
        &path,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("policy.noise") && e.contains("expected 4"),
        "{e}"
    );
    let e = policy_file::parse_as(
        &text.replace("q_high = [0.5, 0.5]", "q_high = [-1.0, 0.5]"),
        &path,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("policy.initial_state.q_low[0]"), "{e}");
    let e = policy_file::parse_as(&text.replace("horizon = 201", "horizon = 'x'"), &path)
        .unwrap_err()
        .to_string();
    assert!(e.contains("horizon"), "{e}");
    // Training and evaluation states come from different streams.
    let train = file.policy.initial_states(5, 0, Stream::Training);
    let eval = file.policy.initial_states(5, 0, Stream::Evaluation);
    assert_ne!(train, eval);
    assert_eq!(train, file.policy.initial_states(5, 0, Stream::Training));
}

/// Balancing near upright: small enough for a test, and a policy that has not learned fails.
fn balance_spec() -> (Problem, PolicySpec) {
    let model = dircol::model::load(root().join("models/cartpole.xml")).unwrap();
    let horizon = 100;
    let mut base = Problem::new(model.into(), horizon)
        .with_timestep(0.02)
        .with_effort(vec![0.1])
        .with_control_bounds(None)
        .with_pin(0, vec![0.0, std::f64::consts::PI])
        .with_pin(1, vec![0.0, std::f64::consts::PI]);
    for t in 2..=horizon {
        base = base.with_configuration_target(t, vec![0.0, std::f64::consts::PI], vec![0.5, 2.0]);
        base = base.with_velocity_target(t, vec![0.0, 0.0], vec![0.05, 0.05]);
    }
    let spec = PolicySpec {
        trajectories: 12,
        iterations: 2,
        epochs: 25,
        batch_size: 64,
        learning_rate: 3e-3,
        hidden: vec![16, 16],
        noise: vec![0.02, 0.02, 0.1, 0.1],
        noise_copies: 2,
        output: Output::Controls,
        consistency: None,
        seed: 4,
        validation_states: 20,
        eval_states: 20,
        initial_state: policy_file::InitialStates {
            q_low: vec![-0.2, std::f64::consts::PI - 0.25],
            q_high: vec![0.2, std::f64::consts::PI + 0.25],
            v_low: vec![-0.3, -0.3],
            v_high: vec![0.3, 0.3],
        },
        success: policy_file::SuccessSpec {
            target: vec![0.0, std::f64::consts::PI],
            tolerance: vec![1.0, 0.1],
            wrap: vec![false, true],
            from: 1.0,
        },
    };
    (base, spec)
}

#[test]
fn a_small_joint_training_improves_the_policy() {
    let (base, spec) = balance_spec();
    let criterion = spec.criterion(&base).unwrap();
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
    let losses = &report.epoch_losses;
    assert_eq!(losses.len(), spec.iterations * spec.epochs);
    assert!(
        losses[losses.len() - 1] < 0.25 * losses[0],
        "loss {} → {}",
        losses[0],
        losses[losses.len() - 1]
    );
    assert!(
        report.gain_stationarity < 1e-5,
        "{}",
        report.gain_stationarity
    );
    // Closed loop on states neither training nor validation saw: the trained policy balances,
    // the same network before training (same normalization) does not.
    let states = spec.initial_states(20, 99, Stream::Evaluation);
    let rate = |policy: &Policy| {
        states
            .iter()
            .filter(|(q, v)| {
                dircol::policy::rollout(policy, &instance(&base, q, v), &criterion)
                    .unwrap()
                    .success
            })
            .count()
    };
    let mut untrained = Policy::new(2, 1, &spec.hidden, spec.seed).unwrap();
    untrained.net.input_mean = report.policy.net.input_mean.clone();
    untrained.net.input_std = report.policy.net.input_std.clone();
    untrained.net.output_mean = report.policy.net.output_mean.clone();
    untrained.net.output_std = report.policy.net.output_std.clone();
    let (before, after) = (rate(&untrained), rate(&report.policy));
    eprintln!("closed-loop success {before}/20 untrained → {after}/20 trained");
    assert!(
        after >= 18 && after > before,
        "success {before}/20 → {after}/20"
    );
    // The policy and the trajectories come to agree.
    let last = report.iterations.last().unwrap();
    assert!(last.mismatch_after < 0.05, "{last:?}");
}

#[test]
fn a_next_state_policy_trains_and_balances_under_its_model() {
    // The same task with the network predicting the next state's acceleration (noisy targets:
    // the model's acceleration under the noisy controls); the rollout realizes it under the
    // problem's model.
    let (base, mut spec) = balance_spec();
    spec.output = Output::NextState;
    let criterion = spec.criterion(&base).unwrap();
    let options = TrainOptions {
        method: Method::Joint,
        noise_copies: spec.noise_copies,
    };
    let report = train(
        &base,
        &Settings::default(),
        &spec,
        &options,
        &CpuEvaluator,
        &|_| {},
    )
    .unwrap();
    assert_eq!(report.policy.output, Output::NextState);
    assert_eq!(report.policy.net.sizes.last(), Some(&2));
    let losses = &report.epoch_losses;
    assert!(
        losses[losses.len() - 1] < 0.25 * losses[0],
        "loss {} → {}",
        losses[0],
        losses[losses.len() - 1]
    );
    let states = spec.initial_states(20, 99, Stream::Evaluation);
    let successes = states
        .iter()
        .filter(|(q, v)| {
            dircol::policy::rollout(&report.policy, &instance(&base, q, v), &criterion)
                .unwrap()
                .success
        })
        .count();
    assert!(successes >= 18, "{successes}/20 balance");
    let last = report.iterations.last().unwrap();
    assert!(last.mismatch_after < 0.05, "{last:?}");
}

#[test]
fn the_binary_names_bad_policy_input_and_exits_2() {
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_dircol"))
            .args(args)
            .current_dir(root())
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = run(&[
        "policy",
        "eval",
        "/nonexistent/p.safetensors",
        "examples/cartpole_policy.toml",
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("/nonexistent/p.safetensors"), "{err}");
    let (code, err) = run(&["policy", "train", "examples/cartpole_swingup.toml"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("no [policy] table"), "{err}");
    let (code, err) = run(&[
        "policy",
        "eval",
        "examples/cartpole_policy.toml",
        "examples/cartpole_policy.toml",
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("not a safetensors file"), "{err}");
}
