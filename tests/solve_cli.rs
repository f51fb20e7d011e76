//! `dircol solve` end to end: the cart-pole swing-up reaches the IPOPT optimum, a small sampled
//! batch converges, RESULT.json has the documented shape, bad input exits 2 with a message.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const DIRCOL: &str = env!("CARGO_BIN_EXE_dircol");

/// CasADi + IPOPT (tol 1e-8, same discretization and initial guess), from the issue.
const IPOPT_COST: f64 = 68.2252;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("solve_cli_{name}"));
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

/// Runs `dircol solve` and reads RESULT.json.
fn solve(problem: &Path, dir: &Path, extra: &[&str]) -> (String, Value) {
    let out = dir.join("result.json");
    let mut args = vec![
        "solve",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let run = dircol(&args);
    assert!(
        run.status.success(),
        "dircol solve failed: {}{}",
        text(&run.stdout),
        text(&run.stderr)
    );
    let json = serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
    (text(&run.stdout), json)
}

fn shape(rows: &Value) -> (usize, usize) {
    let rows = rows.as_array().unwrap();
    (rows.len(), rows[0].as_array().unwrap().len())
}

#[test]
fn cartpole_swingup_reaches_the_ipopt_optimum() {
    let dir = scratch("cartpole");
    let fig = dir.join("fig.svg");
    let (stdout, json) = solve(
        &root().join("examples/cartpole_swingup.toml"),
        &dir,
        &["--plot", fig.to_str().unwrap(), "--backend", "cpu"],
    );
    assert!(json["backend"].as_str().unwrap().starts_with("cpu"));
    assert!(json["wall_seconds"].as_f64().unwrap() > 0.0);
    let instances = json["instances"].as_array().unwrap();
    assert_eq!(instances.len(), 1);
    let s = &instances[0];
    assert_eq!(s["converged"], Value::Bool(true));
    assert_eq!(s["status"], "converged");
    let cost = s["cost"].as_f64().unwrap();
    assert!(
        (cost - IPOPT_COST).abs() <= 1e-3 * IPOPT_COST,
        "cost {cost} vs IPOPT {IPOPT_COST}"
    );
    assert!(s["constraint_violation"].as_f64().unwrap() <= 1e-6);
    assert!(s["iterations"].as_u64().unwrap() > 0);
    assert_eq!(shape(&s["q"]), (101, 2));
    assert_eq!(shape(&s["u"]), (99, 1));
    assert_eq!(shape(&s["tau"]), (99, 2));
    let q = s["q"].as_array().unwrap();
    assert_eq!(q[100][1].as_f64().unwrap(), std::f64::consts::PI);
    for part in [
        "cartpole_swingup",
        "converged    1 of 1",
        "cost",
        "instances/s",
    ] {
        assert!(stdout.contains(part), "summary lacks {part:?}:\n{stdout}");
    }
    let svg = std::fs::read_to_string(fig).unwrap();
    assert!(svg.contains("<svg") && svg.contains("time (s)"));
}

#[test]
fn small_sampled_batch_converges_with_distinct_goals() {
    let dir = scratch("batch");
    let example = std::fs::read_to_string(root().join("examples/cartpole_swingup_batch.toml"))
        .unwrap()
        .replace("count = 1024", "count = 16")
        .replace(
            "../models/cartpole.xml",
            &root().join("models/cartpole.xml").display().to_string(),
        );
    let problem = dir.join("batch16.toml");
    std::fs::write(&problem, example).unwrap();
    let fig = dir.join("fan.svg");
    let (stdout, json) = solve(
        &problem,
        &dir,
        &["--threads", "2", "--plot", fig.to_str().unwrap()],
    );
    let instances = json["instances"].as_array().unwrap();
    assert_eq!(instances.len(), 16);
    let mut goals = Vec::new();
    for s in instances {
        assert_eq!(s["converged"], Value::Bool(true), "{}", s["status"]);
        assert!(s["constraint_violation"].as_f64().unwrap() <= 1e-6);
        let x = s["q"][100][0].as_f64().unwrap();
        assert!((-1.0..=1.0).contains(&x));
        goals.push(x);
    }
    goals.sort_by(f64::total_cmp);
    assert!(goals.windows(2).all(|w| w[0] < w[1]), "{goals:?}");
    assert!(stdout.contains("converged    16 of 16"), "{stdout}");
    assert!(std::fs::read_to_string(fig)
        .unwrap()
        .contains("16 of 16 instances"));
}

fn fails_with(args: &[&str], parts: &[&str]) {
    let run = dircol(args);
    assert_eq!(
        run.status.code(),
        Some(2),
        "{args:?}: {}",
        text(&run.stdout)
    );
    let stderr = text(&run.stderr);
    for part in parts {
        assert!(stderr.contains(part), "stderr lacks {part:?}:\n{stderr}");
    }
}

#[test]
fn bad_input_exits_2_with_the_message() {
    let dir = scratch("bad");
    let bad = dir.join("bad.toml");
    let base = std::fs::read_to_string(root().join("examples/cartpole_swingup.toml"))
        .unwrap()
        .replace(
            "../models/cartpole.xml",
            &root().join("models/cartpole.xml").display().to_string(),
        );
    std::fs::write(
        &bad,
        base.replace("q = [0.0, 3.141592653589793]", "q = [0.0]"),
    )
    .unwrap();
    let bad = bad.to_str().unwrap();
    fails_with(
        &["solve", bad],
        &["bad.toml:", "pins.goal.q", "has 1 numbers"],
    );
    let missing = dir.join("missing.toml");
    fails_with(
        &["solve", missing.to_str().unwrap()],
        &["cannot read problem file", "missing.toml"],
    );
    let no_model = dir.join("no_model.toml");
    std::fs::write(&no_model, "model = \"nowhere.xml\"\nhorizon = 10\n").unwrap();
    fails_with(
        &["solve", no_model.to_str().unwrap()],
        &["no_model.toml:1:9:", "nowhere.xml"],
    );
    let example = root().join("examples/cartpole_swingup.toml");
    let example = example.to_str().unwrap();
    fails_with(&["solve", example, "--backend", "tpu"], &["--backend"]);
    fails_with(&["solve", example, "--threads", "0"], &["--threads"]);
}
