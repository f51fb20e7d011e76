//! Issue 13, the hostile user: no panic, no lost or half-written result, failures isolated,
//! resources bounded, messages that name file, line, column and field. Each test here failed
//! before its fix.

use serde_json::Value;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const DIRCOL: &str = env!("CARGO_BIN_EXE_dircol");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("reliability_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn dircol(args: &[&str]) -> Output {
    Command::new(DIRCOL).args(args).output().unwrap()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn write(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, body).unwrap();
    path
}

fn cartpole() -> String {
    root().join("models/cartpole.xml").display().to_string()
}

/// A small swing-up (T = 40) that solves in milliseconds.
fn swingup(extra: &str) -> String {
    format!(
        "model = '{}'\nhorizon = 40\ntimestep = 0.05\nbounds = false\n\
         [pins.start]\nknots = [0, 1]\nq = [0.0, 0.0]\n\
         [pins.goal]\nknots = [-2, -1]\nq = [0.0, 3.141592653589793]\n{extra}",
        cartpole()
    )
}

/// Exit 2, no panic, and every part in standard error.
fn fails_with(run: &Output, parts: &[&str]) {
    let stderr = text(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}{}", text(&run.stdout));
    assert!(!stderr.contains("panicked"), "{stderr}");
    for part in parts {
        assert!(stderr.contains(part), "expected '{part}' in: {stderr}");
    }
}

/// `dircol solve PROBLEM --out OUT`, which must succeed.
fn solve_ok(problem: &Path, out: &Path) -> Output {
    let run = dircol(&[
        "solve",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    run
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

// ---- panics ----

#[test]
fn a_model_without_joints_is_refused_not_a_panic() {
    let dir = scratch("no_joints");
    let one_body = write(
        &dir,
        "body.xml",
        r#"<mujoco><worldbody><body name="b"><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody></mujoco>"#,
    );
    let empty = write(&dir, "empty.xml", "<mujoco/>");
    for model in [&one_body, &empty] {
        let problem = write(
            &dir,
            "p.toml",
            &format!(
                "model = '{}'\nhorizon = 10\ntimestep = 0.02\n",
                model.display()
            ),
        );
        for backend in ["cpu", "gpu", "auto"] {
            let run = dircol(&["solve", problem.to_str().unwrap(), "--backend", backend]);
            fails_with(&run, &["p.toml:1:9: model:", "has no joints"]);
        }
        let robust = write(
            &dir,
            "r.toml",
            &format!(
                "model = '{}'\nhorizon = 10\ntimestep = 0.02\n[robust]\nmass_spread = 0.5\nbodies = ['b']\n",
                model.display()
            ),
        );
        let run = dircol(&["robust", robust.to_str().unwrap()]);
        fails_with(&run, &["has no joints"]);
    }
    // Inverse dynamics of a model without joints is well defined: empty vectors.
    let samples = write(
        &dir,
        "s.json",
        r#"{"samples": [{"q": [], "v": [], "a": []}]}"#,
    );
    let out = dir.join("inverse.json");
    let run = dircol(&[
        "inverse",
        "--model",
        empty.to_str().unwrap(),
        "--input",
        samples.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert_eq!(json(&out)["samples"][0]["tau"], serde_json::json!([]));
}

/// Runs `args` with standard output a pipe whose reader is closed at once (`| true`).
fn with_closed_stdout(args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(DIRCOL)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    (child.wait().unwrap().code(), stderr)
}

#[test]
fn a_closed_stdout_stops_the_printing_and_nothing_else() {
    let dir = scratch("closed_stdout");
    let problem = write(&dir, "p.toml", &swingup(""));
    let out = dir.join("r.json");
    let (code, stderr) = with_closed_stdout(&[
        "solve",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(json(&out)["instances"][0]["converged"], true);

    // `dircol inverse … | head`: stops without a panic.
    let (code, stderr) = with_closed_stdout(&[
        "inverse",
        "--model",
        root().join("models/arm7.xml").to_str().unwrap(),
        "--input",
        root()
            .join("tests/data/reference/arm7.json")
            .to_str()
            .unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_full_stdout_keeps_the_files_and_says_so() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return; // not a Linux machine
    };
    let dir = scratch("full_stdout");
    let problem = write(&dir, "p.toml", &swingup(""));
    let out = dir.join("r.json");
    let run = Command::new(DIRCOL)
        .args(["solve", problem.to_str().unwrap(), "--out"])
        .arg(&out)
        .stdout(full)
        .output()
        .unwrap();
    fails_with(&run, &["cannot write to standard output"]);
    assert_eq!(json(&out)["instances"][0]["converged"], true);
}

// ---- lost or corrupt results ----

#[test]
fn output_paths_are_checked_before_any_work() {
    let dir = scratch("preflight");
    // 4096 instances would take seconds; the check must answer at once.
    let problem = write(
        &dir,
        "p.toml",
        &swingup("[batch]\ncount = 4096\n[batch.uniform]\n\"pins.goal.q[0]\" = [-1.0, 1.0]\n"),
    );
    let start = Instant::now();
    let run = dircol(&[
        "solve",
        problem.to_str().unwrap(),
        "--out",
        dir.join("no/such/dir/x.json").to_str().unwrap(),
    ]);
    fails_with(&run, &["--out", "no/such/dir", "does not exist"]);
    assert!(text(&run.stdout).is_empty(), "{}", text(&run.stdout));
    assert!(start.elapsed() < Duration::from_secs(2));
    let run = dircol(&[
        "solve",
        problem.to_str().unwrap(),
        "--plot",
        dir.to_str().unwrap(),
    ]);
    fails_with(&run, &["--plot", "is a folder"]);
    let run = dircol(&[
        "inverse",
        "--model",
        &cartpole(),
        "--input",
        root()
            .join("tests/data/reference/cartpole.json")
            .to_str()
            .unwrap(),
        "--out",
        dir.join("missing/inv.json").to_str().unwrap(),
    ]);
    fails_with(&run, &["--out", "does not exist"]);
}

#[test]
fn a_killed_run_leaves_the_old_result_whole() {
    let dir = scratch("killed");
    let problem = write(
        &dir,
        "p.toml",
        &swingup("[batch]\ncount = 100000\n[batch.uniform]\n\"pins.goal.q[0]\" = [-1.0, 1.0]\n"),
    );
    let out = write(&dir, "r.json", "{\"old\": true}");
    let mut child = Command::new(DIRCOL)
        .args(["solve", problem.to_str().unwrap(), "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // RESULT.json streams while the batch runs: kill it in the middle.
    std::thread::sleep(Duration::from_millis(1500));
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "{\"old\": true}");
    // A finished run replaces it whole and leaves no temporary file behind.
    let small = write(&dir, "small.toml", &swingup(""));
    let run = dircol(&[
        "solve",
        small.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert_eq!(json(&out)["instances"].as_array().unwrap().len(), 1);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    // The killed run's temporary file may remain (SIGKILL runs no clean-up), the finished one's not.
    assert!(leftovers.len() <= 1, "{leftovers:?}");
}

#[test]
fn invalid_draws_belong_to_their_instance() {
    let dir = scratch("invalid_draws");
    // A wide normal draws negative pole masses for some instances.
    let problem = write(
        &dir,
        "p.toml",
        &swingup(
            "[bodies.pole]\nmass = 0.3\n[batch]\ncount = 24\nseed = 3\n\
             [batch.normal]\n\"bodies.pole.mass\" = [0.3, 1.0]\n",
        ),
    );
    let out = dir.join("r.json");
    let run = solve_ok(&problem, &out);
    let result = json(&out);
    let instances = result["instances"].as_array().unwrap();
    assert_eq!(instances.len(), 24);
    let invalid: Vec<&Value> = instances
        .iter()
        .filter(|i| i["status"] == "invalid")
        .collect();
    assert!(
        !invalid.is_empty() && invalid.len() < 24,
        "{}",
        invalid.len()
    );
    for i in &invalid {
        assert!(i["cost"].is_null());
        assert_eq!(i["converged"], false);
        let message = i["message"].as_str().unwrap();
        assert!(
            message.contains("bodies.pole.mass") && message.contains("positive"),
            "{message}"
        );
    }
    assert!(instances
        .iter()
        .filter(|i| i["status"] != "invalid")
        .all(|i| i["converged"] == true));
    assert!(
        text(&run.stdout).contains("invalid"),
        "{}",
        text(&run.stdout)
    );
    // An error of the file itself still exits 2.
    let problem = write(
        &dir,
        "bad.toml",
        &swingup("[bodies.pole]\nmass = -0.3\n[batch]\ncount = 4\n[batch.normal]\n\"bodies.pole.mass\" = [0.3, 0.01]\n"),
    );
    let run = dircol(&["solve", problem.to_str().unwrap()]);
    fails_with(&run, &["bad.toml:", "bodies.pole.mass"]);
}

// ---- silent wrong answers ----

#[test]
fn tolerances_have_sane_ranges() {
    let dir = scratch("tolerances");
    for (key, value) in [
        ("constraint_tolerance", "1e10"),
        ("constraint_tolerance", "0.0"),
        ("optimality_tolerance", "0.5"),
        ("inner_tolerance", "10.0"),
        ("initial_damping", "1e300"),
        ("max_iterations", "100000000"),
    ] {
        let problem = write(
            &dir,
            "p.toml",
            &swingup(&format!("[solver]\n{key} = {value}\n")),
        );
        let run = dircol(&["solve", problem.to_str().unwrap()]);
        fails_with(&run, &["p.toml:12:", &format!("solver.{key}")]);
    }
}

#[test]
fn a_non_finite_instance_reports_no_violation_of_zero() {
    let dir = scratch("non_finite");
    let problem = write(&dir, "p.toml", &swingup("").replace("0.05", "1e-300"));
    let out = dir.join("r.json");
    solve_ok(&problem, &out);
    let instance = &json(&out)["instances"][0];
    assert_eq!(instance["status"], "non_finite");
    assert!(
        instance["constraint_violation"].is_null(),
        "{}",
        instance["constraint_violation"]
    );
    assert!(instance["message"]
        .as_str()
        .unwrap()
        .contains("NaN or infinite"));
}

#[test]
fn non_finite_inverse_outputs_are_named() {
    let dir = scratch("inverse_non_finite");
    let samples = write(
        &dir,
        "s.json",
        r#"{"samples": [{"q": [0, 0], "v": [0, 0], "a": [0, 0]}, {"q": [1e300, 1], "v": [1e300, 1e300], "a": [0, 0]}]}"#,
    );
    let out = dir.join("inv.json");
    let run = dircol(&[
        "inverse",
        "--model",
        &cartpole(),
        "--input",
        samples.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let stderr = text(&run.stderr);
    assert!(
        stderr.contains("1 of 2 samples") && stderr.contains("samples[1]"),
        "{stderr}"
    );
    let result = json(&out);
    assert!(result["samples"][0].get("non_finite").is_none());
    assert!(result["samples"][1]["non_finite"]
        .as_array()
        .unwrap()
        .contains(&Value::from("tau")));
}

// ---- bounded resources ----

#[test]
fn sizes_beyond_what_can_run_are_refused_with_the_limit() {
    let dir = scratch("caps");
    let problem = write(&dir, "p.toml", &swingup(""));
    let run = dircol(&["solve", problem.to_str().unwrap(), "--threads", "100000"]);
    fails_with(&run, &["--threads must be from 1 to", "got 100000"]);
    let run = dircol(&["bench", "--backend", "cpu", "--batches", "100000000"]);
    fails_with(&run, &["--batches", "65536"]);
    let run = dircol(&["bench", "--backend", "cpu", "--horizon", "1000000000"]);
    fails_with(&run, &["--horizon must be from 4 to"]);
}

#[test]
fn a_batch_streams_in_chunks_with_every_instance_in_order() {
    // More instances than one chunk holds (dircol::solver::MAX_CHUNK is 4096), each converged
    // and in its place: instance i's goal is the i-th draw.
    let dir = scratch("stream");
    let short =
        swingup("[batch]\ncount = 4100\n[batch.uniform]\n\"pins.goal.q[0]\" = [-0.2, 0.2]\n")
            .replace("horizon = 40", "horizon = 12")
            .replace("timestep = 0.05", "timestep = 0.1");
    let problem = write(&dir, "p.toml", &short);
    let out = dir.join("r.json");
    solve_ok(&problem, &out);
    let result = json(&out);
    let instances = result["instances"].as_array().unwrap();
    assert_eq!(instances.len(), 4100);
    let file = dircol::problem::file::load(&problem).unwrap();
    for (i, (instance, p)) in instances.iter().zip(&file.problems).enumerate() {
        let goal = p.pins.iter().find(|pin| pin.knot == 12).unwrap().q[0];
        let last = instance["q"].as_array().unwrap().last().unwrap()[0]
            .as_f64()
            .unwrap();
        assert!((last - goal).abs() < 1e-9, "instance {i}: {last} vs {goal}");
    }
}

// ---- error messages ----

#[test]
fn a_missing_key_is_named_at_its_table() {
    let dir = scratch("missing_key");
    let problem = write(
        &dir,
        "p.toml",
        &format!("model = '{}'\ntimestep = 0.02\n", cartpole()),
    );
    let run = dircol(&["solve", problem.to_str().unwrap()]);
    fails_with(&run, &["p.toml:1:1: horizon: is required but missing"]);
    let problem = write(
        &dir,
        "p.toml",
        &format!(
            "model = '{}'\nhorizon = 10\n[pins.start]\nknots = [0]\n",
            cartpole()
        ),
    );
    let run = dircol(&["solve", problem.to_str().unwrap()]);
    fails_with(&run, &["p.toml:3:1: pins.start.q: is required but missing"]);
}

#[test]
fn inverse_errors_have_lines_and_columns() {
    let dir = scratch("inverse_lines");
    let samples = write(
        &dir,
        "s.json",
        "{\"samples\": [\n  {\"q\": [0, 0], \"v\": [0, 0], \"a\": [0]},\n  {\"q\": [0, 0, 0], \"v\": [0, 0], \"a\": [0, 0]},\n  {\"q\": [0, 0], \"v\": [0, 0]}\n]}",
    );
    let run = dircol(&[
        "inverse",
        "--model",
        &cartpole(),
        "--input",
        samples.to_str().unwrap(),
    ]);
    fails_with(
        &run,
        &[
            "s.json:2:30: samples[0].a has 1 numbers",
            "s.json:3:4: samples[1].q has 3 numbers",
            "s.json:4:3: samples[2].a is missing",
        ],
    );
    let broken = write(&dir, "b.json", "{\"samples\": [\n  {\"q\": [0, 0], \"v");
    let run = dircol(&[
        "inverse",
        "--model",
        &cartpole(),
        "--input",
        broken.to_str().unwrap(),
    ]);
    fails_with(&run, &["b.json:2:", "not valid JSON"]);
}

#[test]
fn a_missing_key_of_a_command_table_is_named_at_its_table() {
    let dir = scratch("missing_policy_key");
    let example = std::fs::read_to_string(root().join("examples/cartpole_policy.toml")).unwrap();
    let text: String = example
        .replace("\"../models/cartpole.xml\"", &format!("'{}'", cartpole()))
        .lines()
        .filter(|l| !l.starts_with("from ="))
        .map(|l| format!("{l}\n"))
        .collect();
    let problem = write(&dir, "p.toml", &text);
    // The error points at the `[policy.success]` header (1-based line, column 1).
    let header = 1 + text
        .lines()
        .position(|l| l.starts_with("[policy.success]"))
        .expect("the example has a [policy.success] table");
    let run = dircol(&[
        "policy",
        "eval",
        "nothing.safetensors",
        problem.to_str().unwrap(),
    ]);
    fails_with(
        &run,
        &[
            &format!("p.toml:{header}:1:"),
            "policy.success.from: is required but missing",
        ],
    );
}

#[test]
fn a_figure_that_cannot_be_drawn_keeps_the_result_and_the_summary() {
    let dir = scratch("no_figure");
    // Every draw is a negative mass: nothing to draw, but RESULT.json and the summary stay.
    let problem = write(
        &dir,
        "p.toml",
        &swingup(
            "[bodies.pole]\nmass = 0.3\n[batch]\ncount = 3\n\
             [batch.normal]\n\"bodies.pole.mass\" = [-5.0, 0.01]\n",
        ),
    );
    let out = dir.join("r.json");
    let fig = dir.join("f.svg");
    let run = dircol(&[
        "solve",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--plot",
        fig.to_str().unwrap(),
    ]);
    fails_with(&run, &["cannot draw", "no instance has a trajectory"]);
    assert!(
        text(&run.stdout).contains("converged    0 of 3"),
        "{}",
        text(&run.stdout)
    );
    assert_eq!(json(&out)["instances"].as_array().unwrap().len(), 3);
    assert!(!fig.exists());
}

/// Two motors on one hinge of a free-floating model: refused, naming the hinge (the check
/// counts per dof, and a free joint's six dofs come first, so the dof is not a joint index;
/// the fuzzer found this panic with DIRCOL_FUZZ_SEED=191251262120468).
#[test]
fn two_motors_on_one_joint_of_a_floating_model_are_refused_by_name() {
    let xml = r#"<mujoco><worldbody><body><freejoint/>
        <geom type="sphere" size="0.1" mass="1"/>
        <body><joint name="knee" axis="0 1 0"/><geom type="sphere" size="0.05" mass="0.1"/>
        </body></body></worldbody>
        <actuator><motor joint="knee"/><motor joint="knee"/></actuator></mujoco>"#;
    let model = dircol::model::mjcf::parse(xml).unwrap();
    let e = dircol::problem::Problem::new(model.into(), 10)
        .validate()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint 'knee'") && e.contains("more than one motor"),
        "{e}"
    );
}
