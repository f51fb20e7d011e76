//! Problem files: the shipped examples read as documented, batches expand as documented, and
//! bad files give errors that name the line, column and field — without panicking.

use dircol::problem::file::{self, FileError};
use dircol::problem::Enforcement;
use proptest::prelude::*;
use std::f64::consts::PI;
use std::path::PathBuf;

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples")
}

fn cartpole_text() -> String {
    std::fs::read_to_string(examples().join("cartpole_swingup.toml")).unwrap()
}

fn parse(text: &str) -> Result<file::ProblemFile, FileError> {
    file::parse(text, examples())
}

/// The error message of `text`, which must fail.
fn error(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_mentions(message: &str, parts: &[&str]) {
    for part in parts {
        assert!(
            message.contains(part),
            "message does not mention {part:?}:\n{message}"
        );
    }
}

const BASE: &str = r#"model = "../models/cartpole.xml"
horizon = 100
bounds = false

[pins.start]
knots = [0, 1]
q = [0.0, 0.0]

[pins.goal]
knots = [-2, -1]
q = [0.0, 3.141592653589793]
"#;

#[test]
fn cartpole_example_reads_as_the_issue_states() {
    let f = file::load(examples().join("cartpole_swingup.toml")).unwrap();
    assert_eq!(f.name, "cartpole_swingup");
    assert_eq!(f.problems.len(), 1);
    let p = &f.problems[0];
    assert_eq!((p.horizon, p.timestep), (100, 0.02));
    assert_eq!(p.dynamics, Enforcement::Hard);
    assert_eq!(p.effort, vec![1.0]);
    assert!(p.control_bounds.is_none());
    assert!(p.initial_guess.is_none());
    let mut pins: Vec<(usize, Vec<f64>)> = p.pins.iter().map(|p| (p.knot, p.q.clone())).collect();
    pins.sort_by_key(|p| p.0);
    assert_eq!(
        pins,
        vec![
            (0, vec![0.0, 0.0]),
            (1, vec![0.0, 0.0]),
            (99, vec![0.0, PI]),
            (100, vec![0.0, PI])
        ]
    );
    assert_eq!(f.settings, dircol::solver::Settings::default());
}

/// The problem files `dircol solve` ships (other commands' files add their own tables).
const SOLVE_EXAMPLES: [&str; 5] = [
    "particle",
    "cartpole_swingup",
    "cartpole_swingup_batch",
    "acrobot_swingup",
    "arm7_reach",
];

#[test]
fn every_shipped_example_reads() {
    for name in SOLVE_EXAMPLES {
        let path = examples().join(format!("{name}.toml"));
        let f = file::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.name, name);
        assert!(!f.problems.is_empty());
        for p in &f.problems {
            p.validate().unwrap();
        }
    }
}

fn goal_cart_positions(f: &file::ProblemFile) -> Vec<f64> {
    f.problems
        .iter()
        .map(|p| p.pins.iter().find(|pin| pin.knot == p.horizon).unwrap().q[0])
        .collect()
}

#[test]
fn batch_example_is_seeded_uniform_family() {
    let path = examples().join("cartpole_swingup_batch.toml");
    let a = file::load(&path).unwrap();
    let b = file::load(&path).unwrap();
    assert_eq!(a.problems.len(), 1024);
    let (xa, xb) = (goal_cart_positions(&a), goal_cart_positions(&b));
    assert_eq!(xa, xb, "the same seed gives the same instances");
    assert!(xa.iter().all(|x| (-1.0..=1.0).contains(x)));
    let mean = xa.iter().sum::<f64>() / xa.len() as f64;
    assert!(mean.abs() < 0.1, "mean {mean}");
    assert!(xa.iter().any(|&x| x < -0.9) && xa.iter().any(|&x| x > 0.9));
    // Only the sampled value changes.
    for p in &a.problems {
        assert_eq!(p.pins.len(), 4);
        assert!(p.pins.iter().all(|pin| pin.knot <= 1 || pin.q[1] == PI));
    }
    let other_seed = cartpole_text()
        + "[batch]\ncount = 8\nseed = 2\n[batch.uniform]\n\"pins.goal.q[0]\" = [-1.0, 1.0]\n";
    let c = parse(&other_seed).unwrap();
    assert_ne!(goal_cart_positions(&c)[..8], xa[..8]);
}

#[test]
fn normal_family_over_body_mass_scales_inertia() {
    let text = format!(
        "{BASE}[bodies.pole]\nmass = 0.3\n[batch]\ncount = 200\nseed = 7\n[batch.normal]\n\"bodies.pole.mass\" = [0.3, 0.03]\n"
    );
    let f = parse(&text).unwrap();
    let masses: Vec<f64> = f.problems.iter().map(|p| p.model.bodies[1].mass).collect();
    let mean = masses.iter().sum::<f64>() / 200.0;
    let std = (masses.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / 199.0).sqrt();
    assert!(
        (mean - 0.3).abs() < 0.01 && (std - 0.03).abs() < 0.01,
        "{mean} {std}"
    );
    for p in &f.problems {
        let body = &p.model.bodies[1];
        let ratio = body.inertia.x_axis.x / 0.001;
        assert!((ratio - body.mass / 0.3).abs() < 1e-12);
    }
}

#[test]
fn instances_deep_merge_and_resolve_knots_per_instance() {
    let text = format!(
        "{BASE}[[instances]]\npins.goal.q = [0.5, 3.0]\n[[instances]]\nhorizon = 80\ntimestep = 0.025\n"
    );
    let f = parse(&text).unwrap();
    assert_eq!(f.problems.len(), 2);
    let (a, b) = (&f.problems[0], &f.problems[1]);
    assert_eq!(a.horizon, 100);
    assert!(a
        .pins
        .iter()
        .any(|p| p.knot == 100 && p.q == vec![0.5, 3.0]));
    assert_eq!((b.horizon, b.timestep), (80, 0.025));
    let mut knots: Vec<usize> = b.pins.iter().map(|p| p.knot).collect();
    knots.sort();
    assert_eq!(knots, vec![0, 1, 79, 80]);
    assert!(b.pins.iter().any(|p| p.knot == 80 && p.q[1] == PI));
}

#[test]
fn terms_knots_bounds_and_solver_settings() {
    let text = r#"model = "../models/acrobot.xml"
horizon = 10
timestep = 0.05
dynamics = { soft = 1000.0 }
effort = [2.0]
[pins.start]
knots = 0
q = [0.0, 0.0]
[targets.all]
knots = "all"
q = [1.0, 2.0]
weight = [1.0, 0.5]
[velocity_targets.all]
knots = "all"
v = [0.0, 0.0]
[site_targets.tip]
site = "tip"
knots = [-1, 5]
pos = [0.0, 0.0, 2.0]
weight = 3.0
[bounds]
upper = 4.0
mode = { soft = 10.0 }
[solver]
max_iterations = 7
constraint_tolerance = 1e-6
"#;
    let f = parse(text).unwrap();
    let p = &f.problems[0];
    assert_eq!(p.dynamics, Enforcement::Soft(1000.0));
    assert_eq!(p.effort, vec![2.0]);
    assert_eq!(p.configuration_targets.len(), 11);
    assert_eq!(p.configuration_targets[3].weights, vec![1.0, 0.5]);
    let vk: Vec<usize> = p.velocity_targets.iter().map(|s| s.knot).collect();
    assert_eq!(vk, (1..=10).collect::<Vec<_>>());
    assert_eq!(p.velocity_targets[0].weights, vec![1.0, 1.0]);
    let sk: Vec<usize> = p.site_targets.iter().map(|s| s.knot).collect();
    assert_eq!(sk, vec![10, 5]);
    assert_eq!(p.site_targets[0].site, p.model.site_index("tip").unwrap());
    let b = p.control_bounds.as_ref().unwrap();
    assert_eq!((b.lower[0], b.upper[0]), (f64::NEG_INFINITY, 4.0));
    assert_eq!(b.enforcement, Enforcement::Soft(10.0));
    assert_eq!(f.settings.max_iterations, 7);
    assert_eq!(f.settings.constraint_tolerance, 1e-6);
    assert_eq!(f.settings.initial_penalty, 100.0);
}

#[test]
fn explicit_initial_guess() {
    let rows: Vec<String> = (0..=4).map(|k| format!("[{k}.0, 0.5]")).collect();
    let text = format!(
        "model = \"../models/cartpole.xml\"\nhorizon = 4\ninitial_guess = [{}]\n",
        rows.join(", ")
    );
    let f = parse(&text).unwrap();
    let g = f.problems[0].initial_guess.as_ref().unwrap();
    assert_eq!(g.len(), 10);
    assert_eq!((g[6], g[7]), (3.0, 0.5));
    let short = text.replace("[4.0, 0.5]", "[4.0]");
    assert_mentions(
        &error(&short),
        &["initial_guess[4]", "has 1 numbers, expected 2"],
    );
}

// ---- bad input ----

#[test]
fn syntax_error_has_line_and_column() {
    let text = "model = \"../models/cartpole.xml\"\nhorizon = 100\n[pins.start\nknots = [0]\n";
    let e = parse(text).unwrap_err();
    assert!(matches!(e, FileError::Syntax { .. }), "{e:?}");
    assert_mentions(&e.to_string(), &["<problem>:3:12:", "invalid TOML"]);
}

#[test]
fn unknown_keys_are_named() {
    let e = error(&format!("{BASE}colour = \"red\"\n"));
    assert_mentions(&e, &["<problem>:12:1:", "unknown field `colour`"]);
    let e = error(&BASE.replace("knots = [0, 1]", "knots = [0, 1]\nqq = [1.0, 2.0]"));
    assert_mentions(&e, &["7:1:", "pins.start.qq", "unknown field `qq`"]);
    let e = error(&BASE.replace("bounds = false", "[bounds]\nlowr = 1.0\n"));
    assert_mentions(&e, &["bounds.lowr", "unknown key `lowr`"]);
}

#[test]
fn wrong_length_q_names_the_pin() {
    let e = error(&BASE.replace("q = [0.0, 3.141592653589793]", "q = [0.0, 3.1, 1.0]"));
    assert_mentions(
        &e,
        &[
            "<problem>:11:5:",
            "pins.goal.q",
            "has 3 numbers, expected 2",
            "slider, hinge",
        ],
    );
}

#[test]
fn non_finite_numbers_are_rejected() {
    let e = error(&BASE.replace("q = [0.0, 3.141592653589793]", "q = [0.0, nan]"));
    assert_mentions(&e, &["pins.goal.q[1]", "finite", "NaN"]);
    let e = error(&BASE.replace("bounds = false", "effort = inf"));
    assert_mentions(&e, &["3:10:", "effort", "finite"]);
    let e = error(&format!("timestep = -inf\n{BASE}"));
    assert_mentions(&e, &["1:12:", "timestep", "positive"]);
}

#[test]
fn unknown_site_lists_the_model_sites() {
    let e = error(&format!(
        "{BASE}[site_targets.reach]\nsite = \"hand\"\nknots = [-1]\npos = [0.0, 0.0, 1.0]\n"
    ));
    assert_mentions(&e, &["site_targets.reach.site", "no site 'hand'", "tip"]);
}

#[test]
fn unknown_body_lists_the_model_bodies() {
    let e = error(&format!("{BASE}[bodies.pendulum]\nmass = 1.0\n"));
    assert_mentions(&e, &["bodies.pendulum", "cart, pole"]);
    let e = error(&format!("{BASE}[bodies.pole]\nmass = -1.0\n"));
    assert_mentions(&e, &["bodies.pole.mass", "positive"]);
}

#[test]
fn missing_model_file_is_named_with_its_resolved_path() {
    let e = parse(&BASE.replace("cartpole.xml", "nope.xml")).unwrap_err();
    assert!(matches!(e, FileError::Model { .. }), "{e:?}");
    let resolved = examples().join("../models/nope.xml");
    assert_mentions(
        &e.to_string(),
        &["<problem>:1:9:", "model", &resolved.display().to_string()],
    );
    // Through load, the problem file is named too.
    let e = file::load(examples().join("does_not_exist.toml")).unwrap_err();
    assert_mentions(&e.to_string(), &["does_not_exist.toml"]);
}

#[test]
fn knots_out_of_range_are_named() {
    let e = error(&BASE.replace("knots = [-2, -1]", "knots = [99, 101]"));
    assert_mentions(&e, &["pins.goal.knots[1]", "knot 101 is outside 0..=100"]);
    let e = error(&BASE.replace("knots = [-2, -1]", "knots = [-102]"));
    assert_mentions(&e, &["pins.goal.knots[0]", "knot -102"]);
    let e = error(&format!(
        "{BASE}[velocity_targets.v]\nknots = [0]\nv = [0.0, 0.0]\n"
    ));
    assert_mentions(&e, &["velocity_targets.v.knots[0]", "outside 1..=100"]);
    let e = error(&BASE.replace("knots = [-2, -1]", "knots = [1, -1]"));
    assert_mentions(
        &e,
        &["pins.start.knots", "knot 1 is already pinned by pins.goal"],
    );
}

#[test]
fn batch_paths_that_do_not_exist_are_named() {
    let e = error(&format!(
        "{BASE}[batch]\ncount = 4\n[batch.uniform]\n\"pins.gaol.q[0]\" = [-1.0, 1.0]\n"
    ));
    assert_mentions(
        &e,
        &["batch.uniform.pins.gaol.q[0]", "pins.gaol does not exist"],
    );
    let e = error(&format!(
        "{BASE}[batch]\ncount = 4\n[batch.uniform]\n\"pins.goal.q[2]\" = [-1.0, 1.0]\n"
    ));
    assert_mentions(&e, &["pins.goal.q has 2 elements"]);
    let e = error(&format!(
        "{BASE}[batch]\ncount = 4\n[batch.normal]\n\"bodies.pole.mass\" = [0.3, 0.1]\n"
    ));
    assert_mentions(&e, &["bodies does not exist"]);
    let e = error(&format!(
        "{BASE}[batch]\ncount = 4\n[batch.uniform]\n\"pins.goal.q[0]\" = [1.0, -1.0]\n"
    ));
    assert_mentions(&e, &["lo ≤ hi"]);
    let e = error(&format!("{BASE}[batch]\ncount = 0\n"));
    assert_mentions(&e, &["batch.count"]);
}

#[test]
fn instance_errors_name_the_instance_and_field() {
    let e = error(&format!(
        "{BASE}[[instances]]\nhorizon = 50\n[[instances]]\npins.goal.q = [1.0]\n"
    ));
    assert_mentions(
        &e,
        &[
            "<problem>:15:15:",
            "instance 1",
            "pins.goal.q",
            "has 1 numbers",
        ],
    );
    let e = error(&format!("{BASE}[[instances]]\npins.goal.qq = [1.0, 2.0]\n"));
    assert_mentions(&e, &["instance 0", "pins.goal.qq", "unknown field `qq`"]);
    let e = error(&format!(
        "{BASE}[[instances]]\n[instances.solver]\nmax_iterations = 3\n"
    ));
    assert_mentions(&e, &["instances[0].solver", "whole file"]);
    let e = error(&format!(
        "{BASE}[[instances]]\nhorizon = 2\n[batch]\ncount = 3\n"
    ));
    assert_mentions(&e, &["not both"]);
}

#[test]
fn other_bad_values() {
    let e = error(&BASE.replace("horizon = 100", "horizon = 1"));
    assert_mentions(&e, &["2:11:", "horizon", "between 2 and"]);
    let e = error(&BASE.replace("horizon = 100", "horizon = -5"));
    assert_mentions(&e, &["horizon", "expected usize"]);
    let e = error(&format!("dynamics = \"soft\"\n{BASE}"));
    assert_mentions(&e, &["dynamics", "{ soft = <weight> }"]);
    let e = error(&format!("dynamics = {{ soft = -1.0 }}\n{BASE}"));
    assert_mentions(&e, &["dynamics.soft", "positive"]);
    let e = error(&BASE.replace("bounds = false", "bounds = \"none\""));
    assert_mentions(&e, &["3:10:", "bounds"]);
    let e = error(&BASE.replace("bounds = false", "bounds = { lower = 2.0, upper = 1.0 }"));
    assert_mentions(&e, &["bounds", "exceeds upper"]);
    let e = error(&BASE.replace("bounds = false", "effort = [1.0, 2.0]"));
    assert_mentions(&e, &["effort", "has 2 numbers, expected 1", "push"]);
    let e = error(&format!("{BASE}[solver]\npenalty_growth = 0.5\n"));
    assert_mentions(
        &e,
        &["13:18: solver.penalty_growth: must be a number in [1.01e0, 1e6], got 0.5"],
    );
    let e = error(&format!("{BASE}[solver]\nmax_iter = 5\n"));
    assert_mentions(&e, &["solver.max_iter", "unknown field"]);
    let e = error("horizon = 10\n");
    assert_mentions(&e, &["1:1: model: is required but missing"]);
    let e = error(&BASE.replace("q = [0.0, 0.0]", "q = [0.0, \"up\"]"));
    assert_mentions(&e, &["pins.start.q[1]", "invalid type"]);
}

/// Text edits for the mutation test.
#[derive(Clone, Debug)]
enum Edit {
    Delete(usize, usize),
    Insert(usize, String),
    DuplicateLine(usize),
    DropLine(usize),
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut s: Vec<char> = text.chars().collect();
    for e in edits {
        match e {
            Edit::Delete(at, len) if !s.is_empty() => {
                let at = at % s.len();
                let end = (at + len).min(s.len());
                s.drain(at..end);
            }
            Edit::Insert(at, piece) => {
                let at = at % (s.len() + 1);
                s.splice(at..at, piece.chars());
            }
            Edit::DuplicateLine(n) | Edit::DropLine(n) => {
                let joined: String = s.iter().collect();
                let mut lines: Vec<&str> = joined.lines().collect();
                if lines.is_empty() {
                    continue;
                }
                let i = n % lines.len();
                if matches!(e, Edit::DropLine(_)) {
                    lines.remove(i);
                } else {
                    lines.insert(i, lines[i]);
                }
                s = lines.join("\n").chars().collect();
            }
            _ => {}
        }
    }
    s.into_iter().collect()
}

fn edit() -> impl Strategy<Value = Edit> {
    let pieces = prop_oneof![
        Just("[".to_string()),
        Just("]".to_string()),
        Just("\"".to_string()),
        Just("=".to_string()),
        Just(",".to_string()),
        Just("\n".to_string()),
        Just("-".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("1e308".to_string()),
        Just("99999999999999999999".to_string()),
        Just("-1".to_string()),
        Just("\"all\"".to_string()),
        Just("{ soft = 1.0 }".to_string()),
        Just("[batch]\ncount = 3\n[batch.uniform]\n\"pins.goal.q[0]\" = [-1, 1]\n".to_string()),
        Just("[[instances]]\nhorizon = 7\n".to_string()),
        Just("[bodies.pole]\nmass = 0.0\n".to_string()),
        Just("[site_targets.s]\nsite = \"tip\"\nknots = -1\npos = [0, 0, 1]\n".to_string()),
        "[a-z_.0-9 ]{1,6}",
    ];
    prop_oneof![
        (any::<usize>(), 1usize..8).prop_map(|(a, l)| Edit::Delete(a, l)),
        (any::<usize>(), pieces).prop_map(|(a, p)| Edit::Insert(a, p)),
        any::<usize>().prop_map(Edit::DuplicateLine),
        any::<usize>().prop_map(Edit::DropLine),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Mutated versions of the cart-pole example never panic: they parse or give an error.
    #[test]
    fn mutated_cartpole_files_never_panic(edits in proptest::collection::vec(edit(), 1..6)) {
        let text = apply(&cartpole_text(), &edits);
        if let Err(e) = parse(&text) {
            prop_assert!(!e.to_string().is_empty());
        }
    }
}

/// A two-joint URDF pendulum, pinned at both ends; `{root}` is replaced by a `root = ...` line.
const URDF_BASE: &str = r#"model = "../tests/data/urdf/pendulum2.urdf"
{root}
horizon = 10
bounds = false

[pins.start]
knots = [0]
q = [0.0, 0.0]
"#;

#[test]
fn root_free_gives_a_urdf_model_a_floating_base() {
    let with = |root: &str| URDF_BASE.replace("{root}", root);
    // Fixed, the default, and said explicitly: q has the two joint angles.
    let default = parse(&with("")).expect("fixed root");
    let fixed = parse(&with("root = \"fixed\"")).expect("fixed root");
    assert_eq!(default.problems[0].model.nq(), 2);
    assert_eq!(fixed.problems[0].model, default.problems[0].model);
    // Free: nq = 7 + 2, the free joint's position and quaternion first.
    let e = error(&with("root = \"free\""));
    assert_mentions(
        &e,
        &[
            "pins.start.q",
            "has 2 numbers, expected 9",
            "root_joint:x, root_joint:y, root_joint:z, root_joint:qw, root_joint:qx, root_joint:qy, root_joint:qz, shoulder, elbow",
        ],
    );
}

#[test]
fn root_is_refused_for_mjcf_and_unknown_values() {
    let e = error(&format!("root = \"free\"\n{BASE}"));
    assert_mentions(&e, &["1:8:", "root", "URDF models only", "<freejoint>"]);
    let e = error(&URDF_BASE.replace("{root}", "root = \"floating\""));
    assert_mentions(&e, &["2:8:", "root", "\"fixed\" or \"free\"", "floating"]);
    let e = error(&URDF_BASE.replace("{root}", "root = 1"));
    assert_mentions(&e, &["2:8:", "root", "\"fixed\" or \"free\""]);
}
