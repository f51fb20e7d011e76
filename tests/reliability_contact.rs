//! Reliability of contact-invariant problem files (`[contact]`) against hostile input: a failing
//! instance is reported and never spoils the others, `contact.phase_knots` is capped, every error
//! from the file's content is `file:line:column: field: message`, duplicate and immovable sites
//! and the plain `dynamics` / `[solver]` keys are refused, and nothing panics. Tiny problems (the
//! walker over 6 knots, a few iterations), so each test runs in well under a second.

use dircol::contact::figures::Figures;
use dircol::contact::file::{self, ContactFile, ContactFileError};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const DIRCOL: &str = env!("CARGO_BIN_EXE_dircol");

fn walker_model() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/models/walker.xml").to_string()
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("reliability_contact_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The plain part of a tiny walker problem: 8 lines, with `top` (whole lines) inserted after
/// line 5.
fn plain(top: &str) -> String {
    format!(
        "model = \"{}\"\nhorizon = 6\ntimestep = 0.02\neffort = 1e-3\nbounds = false\n{top}\
         [pins.start]\nknots = [0, 1]\nq = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
        walker_model()
    )
}

/// A `[contact]` table (line 9 after [`plain`]) whose next line is `first` (line 10), then the
/// sites (line 11) and two short stages.
fn contact(first: &str) -> String {
    format!(
        "[contact]\n{first}\nsites = [\"heel_r\", \"toe_r\", \"heel_l\", \"toe_l\"]\n\
         [[contact.stages]]\nphysics = 1e-2\niterations = 3\n\
         [[contact.stages]]\nphysics = 1.0\niterations = 3\n"
    )
}

fn parse(text: &str) -> Result<ContactFile, ContactFileError> {
    file::parse_as(text, "hostile.toml")
}

fn parse_err(text: &str) -> String {
    match parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn dircol(args: &[&str]) -> Output {
    Command::new(DIRCOL).args(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Writes `problem` into `dir` and runs `dircol solve` on it with `extra` arguments.
fn solve(dir: &Path, problem: &str, extra: &[&str]) -> Output {
    let path = dir.join("problem.toml");
    std::fs::write(&path, problem).unwrap();
    let mut args = vec!["solve", path.to_str().unwrap()];
    args.extend_from_slice(extra);
    dircol(&args)
}

/// Two instances, the first with a time step whose square underflows (its accelerations are
/// 0/0): it must fail alone.
fn batch_with_a_failing_instance() -> String {
    plain("") + "[[instances]]\ntimestep = 1e-300\n[[instances]]\n" + &contact("seed = 0")
}

#[test]
fn a_failing_instance_is_reported_and_the_others_kept() {
    let dir = scratch("failing_instance");
    let out = dir.join("result.json");
    let fig = dir.join("fig.svg");
    let run = solve(
        &dir,
        &batch_with_a_failing_instance(),
        &[
            "--out",
            out.to_str().unwrap(),
            "--plot",
            fig.to_str().unwrap(),
        ],
    );
    let stdout = text(&run.stdout);
    assert!(
        run.status.success(),
        "exit {:?}: {stdout}{}",
        run.status.code(),
        text(&run.stderr)
    );
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let instances = json["instances"].as_array().unwrap();
    assert_eq!(instances.len(), 2);
    let failed = &instances[0];
    assert_eq!(failed["status"], "non_finite", "{failed}");
    assert_eq!(failed["converged"], false);
    assert!(failed["cost"].is_null() && failed["q"].is_null());
    let message = failed["message"].as_str().unwrap();
    assert!(
        message.contains("stage 0") && message.contains("not finite"),
        "{message}"
    );
    let kept = &instances[1];
    assert!(kept["cost"].as_f64().unwrap().is_finite(), "{kept}");
    assert_eq!(kept["q"].as_array().unwrap().len(), 7);
    assert!(kept["message"].is_null());
    // The summary names the failure; the figure shows the first instance with a solution.
    assert!(
        stdout.contains("status       non_finite: stage 0"),
        "{stdout}"
    );
    assert!(
        stdout.contains("failed       1 of 2, without a solution: instance 0"),
        "{stdout}"
    );
    let svg = std::fs::read_to_string(&fig).unwrap();
    assert!(svg.contains("(instance 1)"), "the plot is not instance 1's");
}

#[test]
fn check_names_the_failed_instance() {
    let dir = scratch("check_failed");
    let run = solve(&dir, &batch_with_a_failing_instance(), &["--check"]);
    assert_eq!(run.status.code(), Some(2));
    let stderr = text(&run.stderr);
    assert!(
        stderr.contains("instance 0: non_finite (") && stderr.contains("no solution to check"),
        "{stderr}"
    );
}

#[test]
fn an_absurd_pin_ends_its_instance_with_a_status_and_no_plot_is_invented() {
    let dir = scratch("absurd_pin");
    let problem = plain("").replace("q = [0.0,", "q = [1e300,") + &contact("seed = 0");
    let out = dir.join("result.json");
    let fig = dir.join("fig.svg");
    let run = solve(&dir, &problem, &["--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["instances"][0]["status"], "non_finite");
    assert!(json["instances"][0]["cost"].is_null());
    // Nothing to draw: RESULT.json is still written, the figure is not, and the exit says so,
    // along with what --check found.
    let run = solve(
        &dir,
        &problem,
        &[
            "--out",
            out.to_str().unwrap(),
            "--plot",
            fig.to_str().unwrap(),
            "--check",
        ],
    );
    assert_eq!(run.status.code(), Some(2));
    let stderr = text(&run.stderr);
    assert!(
        stderr.contains("no instance has a solution to draw")
            && stderr.contains("instance 0: non_finite (")
            && stderr.contains("no solution to check"),
        "{stderr}"
    );
    assert!(out.exists() && !fig.exists());
}

#[test]
fn hostile_numbers_end_in_a_status_not_a_panic() {
    let dir = scratch("hostile_numbers");
    for (first, status) in [
        ("friction = 1e300", "non_finite"),
        ("force_steepness = 1e5", "non_finite"),
        ("distance_weight = 1e308", "iteration budget reached"),
        ("tolerance = 1e300", "converged"),
    ] {
        let out = dir.join("result.json");
        let run = solve(
            &dir,
            &(plain("") + &contact(first)),
            &["--out", out.to_str().unwrap()],
        );
        assert!(
            run.status.success(),
            "{first}: exit {:?}: {}",
            run.status.code(),
            text(&run.stderr)
        );
        let json: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let s = &json["instances"][0];
        assert_eq!(s["status"], status, "{first}: {}", s["message"]);
        if status == "non_finite" {
            assert!(s["cost"].is_null());
        } else {
            assert!(s["cost"].as_f64().unwrap().is_finite(), "{first}");
        }
    }
    // A huge perturbation between stages: the second stage starts from a point where nothing
    // is finite.
    let problem = plain("") + &contact("seed = 0") + "perturbation = 1e300\n";
    let out = dir.join("result.json");
    let run = solve(&dir, &problem, &["--out", out.to_str().unwrap()]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let json: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["instances"][0]["status"], "non_finite");
    assert!(json["instances"][0]["message"]
        .as_str()
        .unwrap()
        .starts_with("stage 1, iteration 0"));
}

#[test]
fn nan_figures_miss_every_threshold() {
    let nan = Figures {
        advance: f64::NAN,
        body_weight: 255.0,
        max_unexplained: f64::NAN,
        max_inactive_force: f64::NAN,
        max_loaded_distance: f64::NAN,
        max_loaded_slip: f64::NAN,
        max_cone_violation: f64::NAN,
        cone_friction_loss: 0.0,
        min_root_height: f64::NAN,
        max_penetration: f64::NAN,
        final_root_speed: f64::NAN,
        final_max_angular_speed: f64::NAN,
        schedule: Vec::new(),
    };
    assert_eq!(nan.misses(1.0, 0.9).len(), 9, "{:?}", nan.misses(1.0, 0.9));
    // And a clean set passes, so the count above is the NaNs' doing.
    let clean = Figures {
        advance: 1.1,
        max_unexplained: 0.1,
        max_inactive_force: 0.0,
        max_loaded_distance: 0.0,
        max_loaded_slip: 0.0,
        max_cone_violation: -1.0,
        min_root_height: 1.0,
        max_penetration: 0.0,
        final_root_speed: 0.0,
        final_max_angular_speed: 0.0,
        ..nan
    };
    assert!(
        clean.misses(1.0, 0.9).is_empty(),
        "{:?}",
        clean.misses(1.0, 0.9)
    );
}

#[test]
fn phase_knots_lie_between_2_and_the_horizon() {
    for (value, got) in [
        ("0", "0"),
        ("1", "1"),
        ("7", "7"),
        ("100000000000", "100000000000"),
    ] {
        let err = parse_err(&(plain("") + &contact(&format!("phase_knots = {value}"))));
        assert!(
            err.starts_with(&format!(
                "hostile.toml:10:15: contact.phase_knots: must be between 2 and the horizon \
                 (6), got {got}"
            )),
            "{err}"
        );
    }
    let ok = parse(&(plain("") + &contact("phase_knots = 6"))).unwrap();
    assert_eq!(ok.problems[0].contact.phase_knots, 6);
}

/// Each case: a line in `[contact]` (line 10), or a table with its own sites and stage, and the
/// start of the message it must give.
#[test]
fn contact_errors_name_file_line_column_and_field() {
    let cases = [
        (
            "friction = 0.0",
            "hostile.toml:10:12: contact.friction: must be positive, got 0",
        ),
        (
            "friction = 'steel'",
            "hostile.toml:10:12: contact.friction: invalid type: string",
        ),
        (
            "initial_activity = 1.0",
            "hostile.toml:10:20: contact.initial_activity: must lie strictly between 0 and 1",
        ),
        (
            "slip_weight = -1.0",
            "hostile.toml:10:15: contact.slip_weight: must be non-negative",
        ),
        (
            "seed = -1",
            "hostile.toml:10:8: contact.seed: invalid value",
        ),
        (
            "frction = 1.0",
            "hostile.toml:10:1: contact: unknown field `frction`",
        ),
        (
            "min_advance = [1.0, 2.0]",
            "hostile.toml:10:15: contact.min_advance: lists 2 values for 1 instance",
        ),
        (
            "min_advance = nan",
            "hostile.toml:10:15: contact.min_advance: must be a finite number, got NaN",
        ),
        (
            "min_advance = 'far'",
            "hostile.toml:10:15: contact.min_advance: must be a number",
        ),
        (
            "limits = { knee_r = [0.5, 0.1] }",
            "hostile.toml:10:21: contact.limits.knee_r: need lower ≤ upper",
        ),
        (
            "limits = { knee_r = [nan, 1.0] }",
            "hostile.toml:10:21: contact.limits.knee_r: need lower ≤ upper",
        ),
        (
            "limits = { knee_r = [inf, inf] }",
            "hostile.toml:10:21: contact.limits.knee_r: need lower ≤ upper",
        ),
        (
            "limits = { knee_r = [0.0] }",
            "hostile.toml:10:21: contact.limits.knee_r: invalid length 1",
        ),
        (
            "limits = { kneee = [0.0, 1.0] }",
            "hostile.toml:10:12: contact.limits.kneee: no joint 'kneee' in the model",
        ),
    ];
    for (first, expected) in cases {
        let err = parse_err(&(plain("") + &contact(first)));
        assert!(
            err.starts_with(expected),
            "{first}:\n  {err}\n  expected {expected}"
        );
    }
    // The sites and the stages.
    let table = |sites: &str, stage: &str| {
        plain("") + "[contact]\n" + sites + "\n[[contact.stages]]\n" + stage + "\n"
    };
    let cases = [
        (
            table(
                "sites = [\"heel_r\", \"nose\"]",
                "physics = 1.0\niterations = 2",
            ),
            "hostile.toml:10:20: contact.sites[1]: no site 'nose' in the model (sites: heel_r",
        ),
        (
            table("sites = []", "physics = 1.0\niterations = 2"),
            "hostile.toml:10:9: contact.sites: lists no contact sites",
        ),
        (
            table("sites = [\"heel_r\", 3]", "physics = 1.0\niterations = 2"),
            "hostile.toml:10:20: contact.sites: invalid type: integer",
        ),
        (
            table("sites = [\"heel_r\"]", "physics = nan\niterations = 2"),
            "hostile.toml:12:11: contact.stages[0].physics: must be positive, got NaN",
        ),
        (
            table(
                "sites = [\"heel_r\"]",
                "physics = 1.0\niterations = 2\nperturbation = -1",
            ),
            "hostile.toml:14:16: contact.stages[0].perturbation: must be non-negative",
        ),
        (
            table("sites = [\"heel_r\"]", "physics = 'x'\niterations = 2"),
            "hostile.toml:12:11: contact.stages.physics: invalid type: string",
        ),
        (
            table("sites = [\"heel_r\"]", "physics = 1.0"),
            "hostile.toml:11:1: contact.stages: missing field `iterations`",
        ),
        (
            plain("") + "[contact]\nsites = [\"heel_r\"]\nstages = []\n",
            "hostile.toml:11:10: contact.stages: lists no stages",
        ),
    ];
    for (problem, expected) in cases {
        let err = parse_err(&problem);
        assert!(err.starts_with(expected), "{err}\n  expected {expected}");
    }
    // A plain key that contacts read more strictly: located where the file writes it, inside
    // the `[[instances]]` entry when that states it.
    let err = parse_err(&(plain("").replace("effort = 1e-3", "effort = 0.0") + &contact("")));
    assert!(
        err.starts_with("hostile.toml:4:10: effort[0]: must be positive with contacts"),
        "{err}"
    );
    let problem = plain("") + "[[instances]]\n[[instances]]\neffort = 0.0\n" + &contact("");
    let err = parse_err(&problem);
    assert!(
        err.starts_with("hostile.toml:11:10: instance 1: effort[0]: must be positive"),
        "{err}"
    );
}

#[test]
fn duplicate_and_immovable_sites_are_refused() {
    let err = parse_err(&(plain("") + &contact("").replace("\"toe_l\"", "\"heel_r\"")));
    assert!(
        err.starts_with(
            "hostile.toml:11:39: contact.sites[3]: site 'heel_r' is listed twice \
             (also contact.sites[0])"
        ),
        "{err}"
    );
    // A site on the world and one on a body without joints: neither can move.
    let dir = scratch("immovable_sites");
    let model = std::fs::read_to_string(walker_model()).unwrap().replace(
        "<worldbody>",
        "<worldbody>\n<site name=\"floor\"/>\n\
         <body name=\"post\" pos=\"1 0 0\"><site name=\"post_top\" pos=\"0 0 0.1\"/></body>",
    );
    let model_path = dir.join("walker.xml");
    std::fs::write(&model_path, model).unwrap();
    for (site, column) in [("floor", 20), ("post_top", 20)] {
        let problem = plain("").replace(&walker_model(), model_path.to_str().unwrap())
            + &contact("").replace("\"toe_r\"", &format!("\"{site}\""));
        let err = parse_err(&problem);
        assert!(
            err.starts_with(&format!(
                "hostile.toml:11:{column}: contact.sites[1]: site '{site}' does not move with \
                 the model"
            )),
            "{err}"
        );
    }
}

#[test]
fn dynamics_and_solver_keys_are_refused_with_contacts() {
    for dynamics in ["dynamics = \"hard\"", "dynamics = { soft = 10.0 }"] {
        let err = parse_err(&(plain(&format!("{dynamics}\n")) + &contact("")));
        assert!(
            err.starts_with("hostile.toml:6:12: dynamics: does not apply with contacts")
                && err.contains("physics"),
            "{err}"
        );
    }
    let problem = plain("") + "[[instances]]\n[[instances]]\ndynamics = \"hard\"\n" + &contact("");
    let err = parse_err(&problem);
    assert!(
        err.starts_with("hostile.toml:11:12: instance 1: dynamics: does not apply"),
        "{err}"
    );
    let err = parse_err(&(plain("") + "[solver]\nmax_iterations = 3\n" + &contact("")));
    assert!(
        err.starts_with("hostile.toml:9:1: solver: does not apply with contacts"),
        "{err}"
    );
}

#[test]
fn small_and_plain_inputs_still_solve() {
    // The shortest horizon (one knot of dynamics), a zero-iteration stage, one-sided limits.
    let problem = plain("").replace("horizon = 6", "horizon = 2")
        + &contact("limits = { knee_r = [0.0, inf], knee_l = [-inf, 2.0] }")
        + "[[contact.stages]]\nphysics = 1.0\niterations = 0\n";
    let file = parse(&problem).unwrap();
    let sol = dircol::contact::solve_contact(&file.problems[0]).unwrap();
    assert_eq!(sol.q.len(), 3 * 9);
    assert!(sol.cost.is_finite());
    assert_eq!(sol.stages.len(), 3);
    assert_eq!(sol.stages[2].iterations, 0);
}

#[test]
fn cone_edges_lie_between_8_and_64() {
    for value in ["0", "3", "7", "65", "1000000"] {
        let err = parse_err(&(plain("") + &contact(&format!("cone_edges = {value}"))));
        assert!(
            err.starts_with(&format!(
                "hostile.toml:10:14: contact.cone_edges: must be between 8 and 64, got {value}"
            )),
            "{err}"
        );
    }
    let ok = parse(&(plain("") + &contact("cone_edges = 16"))).unwrap();
    assert_eq!(ok.problems[0].contact.cone_edges, 16);
}

/// `--html` with no solved instance writes nothing and says so (exit 2); on a plain problem it
/// is refused, like `--check`.
#[test]
fn html_needs_a_solution_and_a_contact_file() {
    let dir = scratch("html");
    let page = dir.join("motion.html");
    let absurd = plain("").replace("q = [0.0,", "q = [1e300,") + &contact("seed = 0");
    let run = solve(&dir, &absurd, &["--html", page.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(2));
    assert!(
        text(&run.stderr).contains("no instance has a solution to play; nothing written"),
        "{}",
        text(&run.stderr)
    );
    assert!(!page.exists());
    let plain_file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/cartpole_swingup.toml"
    );
    let run = dircol(&["solve", plain_file, "--html", page.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(2));
    assert!(
        text(&run.stderr).contains("--html applies to problems with a [contact] table"),
        "{}",
        text(&run.stderr)
    );
}
