//! Bad input to `dircol policy` and `dircol robust` (issue 13): every refusal is located as
//! `file:line:column: field: message` (or names the command-line option), exits 2, panics
//! nowhere and leaves existing output files whole.

use dircol::policy::file as policy_file;
use dircol::policy::{rollout, store, ModelIdentity, Policy, PolicyError, SuccessCriterion};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dircol-rel-pr-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Exit code, standard output and standard error of `dircol args` run in `dir`.
fn dircol(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dircol"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        !stderr.contains("panicked"),
        "dircol {args:?} panicked: {stderr}"
    );
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr,
    )
}

/// The error line of a refused run: exit 2, and the message.
fn refused(dir: &Path, args: &[&str]) -> String {
    let (code, _, err) = dircol(dir, args);
    assert_eq!(code, Some(2), "dircol {args:?}: {err}");
    err
}

/// Whether `message` contains `file:line:column: field:` (line and column any numbers).
fn located(message: &str, file: &str, field: &str) -> bool {
    message.match_indices(&format!("{file}:")).any(|(i, m)| {
        let rest = &message[i + m.len()..];
        let mut parts = rest.splitn(3, ':');
        let (line, column, tail) = (parts.next(), parts.next(), parts.next());
        let number = |s: Option<&str>| {
            s.is_some_and(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
        };
        number(line)
            && number(column)
            && tail.is_some_and(|t| t.starts_with(&format!(" {field}: ")))
    })
}

/// The line (1-based) of the first line of `text` that starts with `prefix`.
fn line_of(text: &str, prefix: &str) -> usize {
    1 + text.lines().position(|l| l.starts_with(prefix)).unwrap()
}

/// A policy problem file that trains in a fraction of a second: balancing the cart-pole near
/// upright for T = 20 knots of 0.02 s (the last knot is at (T − 1) h = 0.38 s).
fn policy_text(model: &str) -> String {
    format!(
        r#"model = "{}"
horizon = 20
timestep = 0.02
effort = 0.1
bounds = false

[pins.start]
knots = [0, 1]
q = [0.0, 3.141592653589793]

[targets.upright]
knots = "all"
q = [0.0, 3.141592653589793]
weight = [0.5, 2.0]

[velocity_targets.still]
knots = "all"
v = [0.0, 0.0]
weight = [0.05, 0.05]

[policy]
trajectories = 3
iterations = 1
epochs = 2
batch_size = 16
learning_rate = 1e-3
hidden = [4]
seed = 0
validation_states = 2
eval_states = 4

[policy.initial_state]
q_low = [-0.05, 3.09]
q_high = [0.05, 3.19]
v_low = [-0.05, -0.05]
v_high = [0.05, 0.05]

[policy.success]
target = [0.0, 3.141592653589793]
tolerance = [1.0, 0.5]
wrap = [false, true]
from = 0.38
"#,
        root().join("models").join(model).display()
    )
}

/// A robust problem file that runs in a fraction of a second: move the cart 0.5 m in 1 s with
/// the pole's mass ± 30 %.
fn robust_text() -> String {
    format!(
        r#"model = "{}"
horizon = 20
timestep = 0.05
effort = 0.1
bounds = false

[pins.start]
knots = [0, 1]
q = [0.0, 0.0]

[targets.there]
knots = [-1]
q = [0.5, 0.0]
weight = 100.0

[velocity_targets.still]
knots = [-1]
v = [0.0, 0.0]
weight = 10.0

[robust]
mass_spread = 0.3
bodies = ["pole"]
train_samples = 2
eval_samples = 6
bootstrap = 1000
seed = 1
"#,
        root().join("models/cartpole.xml").display()
    )
}

/// Writes `text` as `dir/name` and returns the name.
fn write<'a>(dir: &Path, name: &'a str, text: &str) -> &'a str {
    std::fs::write(dir.join(name), text).unwrap();
    name
}

fn temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

// ---------------------------------------------------------------------------------- policy

#[test]
fn an_empty_success_window_is_refused_with_its_location() {
    let text = policy_text("cartpole.xml");
    // The last knot's time is accepted, 0.01 s after it is not (every run would succeed).
    let file = policy_file::parse_as(&text, "p.toml").unwrap();
    let late = text.replace("from = 0.38", "from = 0.39");
    let e = policy_file::parse_as(&late, "p.toml")
        .unwrap_err()
        .to_string();
    let line = line_of(&late, "from = ");
    assert!(
        e.starts_with(&format!("p.toml:{line}:8: policy.success.from: ")),
        "{e}"
    );
    assert!(e.contains("0.38") && e.contains("empty"), "{e}");
    // The library's rollout refuses it too.
    let base = file.base();
    let policy = Policy::for_model(&base.model, &[4], 0).unwrap();
    let mut criterion = file.policy.criterion(base).unwrap();
    criterion.from = 4.01;
    let e = rollout(&policy, base, &criterion).unwrap_err().to_string();
    assert!(e.contains("policy.success.from"), "{e}");
    // And the command line.
    let dir = scratch("window");
    let name = write(&dir, "late.toml", &late);
    let e = refused(&dir, &["policy", "train", name, "--out", "p.safetensors"]);
    assert!(located(&e, name, "policy.success.from"), "{e}");
    assert!(!dir.join("p.safetensors").exists());
}

#[test]
fn a_diverging_regression_fails_and_leaves_the_old_policy_whole() {
    let dir = scratch("diverge");
    let good = write(&dir, "good.toml", &policy_text("cartpole.xml"));
    let (code, out, err) = dircol(&dir, &["policy", "train", good, "--out", "p.safetensors"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("wrote p.safetensors"), "{out}");
    let old = std::fs::read(dir.join("p.safetensors")).unwrap();

    // A rate far out of range is refused where it is written.
    let text = policy_text("cartpole.xml").replace("learning_rate = 1e-3", "learning_rate = 1e300");
    let name = write(&dir, "rate.toml", &text);
    let e = refused(&dir, &["policy", "train", name, "--out", "p.safetensors"]);
    let line = line_of(&text, "learning_rate");
    assert!(
        e.contains(&format!("rate.toml:{line}:17: policy.learning_rate: ")),
        "{e}"
    );

    // Training that blows up at run time (injected noise of 1e300: the noisy targets overflow)
    // fails with the epoch and writes nothing.
    let text = policy_text("cartpole.xml").replace(
        "seed = 0\n",
        "seed = 0\nnoise = [1e300, 1e300, 1e300, 1e300]\nnoise_copies = 1\n",
    );
    let name = write(&dir, "noise.toml", &text);
    let e = refused(&dir, &["policy", "train", name, "--out", "p.safetensors"]);
    assert!(e.contains("diverged") && e.contains("epoch 0"), "{e}");
    assert_eq!(std::fs::read(dir.join("p.safetensors")).unwrap(), old);
    assert!(temp_files(&dir).is_empty());

    // The library refuses to write a policy with a non-finite weight.
    let mut policy = store::load(dir.join("p.safetensors")).unwrap();
    policy.net.params[0] = f64::NAN;
    let e = store::to_bytes(&policy).unwrap_err().to_string();
    assert!(e.contains("params[0]"), "{e}");
    assert!(store::save(&policy, dir.join("p.safetensors")).is_err());
    assert_eq!(std::fs::read(dir.join("p.safetensors")).unwrap(), old);
}

#[test]
fn a_policy_runs_only_on_the_model_it_was_trained_on() {
    let dir = scratch("identity");
    let cartpole = write(&dir, "cartpole.toml", &policy_text("cartpole.xml"));
    let acrobot = write(&dir, "acrobot.toml", &policy_text("acrobot.xml"));
    let (code, _, err) = dircol(
        &dir,
        &["policy", "train", cartpole, "--out", "p.safetensors"],
    );
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) = dircol(&dir, &["policy", "eval", "p.safetensors", cartpole]);
    assert_eq!(code, Some(0), "{err}");
    // The acrobot has nq = 2 and nu = 1 too: only the recorded model tells them apart.
    let e = refused(&dir, &["policy", "eval", "p.safetensors", acrobot]);
    assert!(e.contains("'cartpole'") && e.contains("'acrobot'"), "{e}");
    assert!(e.contains("p.safetensors"), "{e}");

    // The library: the file records the model; load_for checks it.
    let model = |name: &str| dircol::model::load(root().join("models").join(name)).unwrap();
    let (cp, ab) = (model("cartpole.xml"), model("acrobot.xml"));
    let policy = store::load_for(dir.join("p.safetensors"), &cp).unwrap();
    assert_eq!(policy.model, Some(ModelIdentity::of(&cp)));
    assert_ne!(
        ModelIdentity::of(&cp).topology,
        ModelIdentity::of(&ab).topology
    );
    let e = store::load_for(dir.join("p.safetensors"), &ab)
        .unwrap_err()
        .to_string();
    assert!(e.contains("'cartpole'") && e.contains("'acrobot'"), "{e}");
    // A perturbed model (other masses, same topology) is the same model.
    let mut heavier = cp.clone();
    heavier.bodies[1].mass *= 1.3;
    assert!(store::load_for(dir.join("p.safetensors"), &heavier).is_ok());

    // A file that predates model identity (version 1) still reads, but not for a problem.
    let bytes = std::fs::read(dir.join("p.safetensors")).unwrap();
    let old = version_1(&bytes);
    std::fs::write(dir.join("old.safetensors"), &old).unwrap();
    assert_eq!(
        store::load(dir.join("old.safetensors")).unwrap().model,
        None
    );
    let e = store::load_for(dir.join("old.safetensors"), &cp)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("predates model identity") && e.contains("retrain"),
        "{e}"
    );
    let e = refused(&dir, &["policy", "eval", "old.safetensors", cartpole]);
    assert!(e.contains("predates model identity"), "{e}");

    // A policy without a model cannot be written (its file could not be checked).
    let e = store::to_bytes(&Policy::new(2, 1, &[4], 0).unwrap()).unwrap_err();
    assert!(matches!(e, PolicyError::Invalid { .. }), "{e}");
}

/// The same safetensors file written as version 1: without the model keys.
fn version_1(bytes: &[u8]) -> Vec<u8> {
    use safetensors::SafeTensors;
    let (_, header) = SafeTensors::read_metadata(bytes).unwrap();
    let st = SafeTensors::deserialize(bytes).unwrap();
    let mut meta = header.metadata().clone().unwrap();
    meta.remove("model");
    meta.remove("model_topology");
    meta.insert("version".into(), "1".into());
    let tensors: Vec<(String, safetensors::tensor::TensorView<'_>)> = st.tensors();
    safetensors::serialize(tensors, Some(meta)).unwrap()
}

#[test]
fn policy_saves_replace_the_file_and_leave_no_temporary_files() {
    let dir = scratch("save");
    let model = dircol::model::load(root().join("models/cartpole.xml")).unwrap();
    let first = Policy::for_model(&model, &[4], 1).unwrap();
    let second = Policy::for_model(&model, &[4], 2).unwrap();
    let path = dir.join("p.safetensors");
    store::save(&first, &path).unwrap();
    store::save(&second, &path).unwrap();
    assert_eq!(store::load(&path).unwrap(), second);
    // A target that cannot be replaced (a folder) fails, leaving no stray file.
    std::fs::create_dir(dir.join("folder.safetensors")).unwrap();
    let e = store::save(&first, dir.join("folder.safetensors")).unwrap_err();
    assert!(matches!(e, PolicyError::Io { .. }), "{e}");
    assert!(temp_files(&dir).is_empty(), "{:?}", temp_files(&dir));
}

#[test]
fn policy_sizes_are_capped_and_name_the_limit() {
    let dir = scratch("caps");
    let text = policy_text("cartpole.xml");
    let name = write(&dir, "p.toml", &text);
    for (args, expect) in [
        (
            vec!["--noise-copies", "1000000"],
            "--noise-copies: must be at most 64",
        ),
        (
            vec!["--trajectories", "1000000"],
            "--trajectories: must be between 1 and 10000",
        ),
        (
            vec!["--trajectories", "0"],
            "--trajectories: must be between 1 and 10000",
        ),
        (
            vec!["--epochs", "0"],
            "--epochs: must be between 1 and 10000",
        ),
        (
            vec!["--iterations", "0"],
            "--iterations: must be between 1 and 1000",
        ),
    ] {
        let mut all = vec!["policy", "train", name, "--out", "x.safetensors"];
        all.extend(args);
        let e = refused(&dir, &all);
        assert!(e.contains(expect), "{e}");
    }
    let e = refused(
        &dir,
        &[
            "policy",
            "eval",
            "x.safetensors",
            name,
            "--initial-states",
            "0",
        ],
    );
    assert!(
        e.contains("--initial-states: must be between 1 and 10000"),
        "{e}"
    );
    for (from, to, field, limit) in [
        (
            "trajectories = 3",
            "trajectories = 1000000",
            "policy.trajectories",
            "10000",
        ),
        (
            "seed = 0\n",
            "seed = 0\nnoise_copies = 1000\n",
            "policy.noise_copies",
            "64",
        ),
        (
            "eval_states = 4",
            "eval_states = 1000000",
            "policy.eval_states",
            "10000",
        ),
        (
            "hidden = [4]",
            "hidden = [4096, 4096, 4096]",
            "policy.hidden",
            "4194304",
        ),
    ] {
        let text = text.replace(from, to);
        let e = policy_file::parse_as(&text, "p.toml")
            .unwrap_err()
            .to_string();
        assert!(located(&e, "p.toml", field) && e.contains(limit), "{e}");
    }
    assert!(!dir.join("x.safetensors").exists());
}

#[test]
fn hostile_policy_files_are_located_errors() {
    let text = policy_text("cartpole.xml");
    for (from, to, field) in [
        ("hidden = [4]", "hidden = []", "policy.hidden"),
        ("hidden = [4]", "hidden = [4, 0]", "policy.hidden[1]"),
        ("batch_size = 16", "batch_size = 0", "policy.batch_size"),
        ("epochs = 2", "epochs = 0", "policy.epochs"),
        (
            "trajectories = 3",
            "trajectories = -3",
            "policy.trajectories",
        ),
        (
            "tolerance = [1.0, 0.5]",
            "tolerance = [1.0, nan]",
            "policy.success.tolerance[1]",
        ),
        (
            "tolerance = [1.0, 0.5]",
            "tolerance = [1.0, -0.5]",
            "policy.success.tolerance[1]",
        ),
        (
            "target = [0.0, 3.141592653589793]",
            "target = [0.0]",
            "policy.success.target",
        ),
        (
            "q_low = [-0.05, 3.09]",
            "q_low = [nan, 3.09]",
            "policy.initial_state.q_low[0]",
        ),
        (
            "v_high = [0.05, 0.05]",
            "v_high = [0.05]",
            "policy.initial_state.v_high",
        ),
        (
            "wrap = [false, true]",
            "wrap = [true]",
            "policy.success.wrap",
        ),
        ("from = 0.38", "from = -1.0", "policy.success.from"),
        (
            "seed = 0\n",
            "seed = 0\nnoise = [0.1, 0.1, 0.1, -0.1]\n",
            "policy.noise[3]",
        ),
        (
            "seed = 0\n",
            "seed = 0\nnoise_copies = 2\n",
            "policy.noise_copies",
        ),
        (
            "seed = 0\n",
            "seed = 0\nconsistency = 0.0\n",
            "policy.consistency",
        ),
        (
            "learning_rate = 1e-3",
            "learning_rate = inf",
            "policy.learning_rate",
        ),
        (
            "learning_rate = 1e-3",
            "learning_rate = 0.0",
            "policy.learning_rate",
        ),
        ("trajectories = 3", "trajectorys = 3", "policy.trajectorys"),
        ("horizon = 20", "horizon = 'x'", "horizon"),
    ] {
        let bad = text.replace(from, to);
        assert_ne!(bad, text, "{from}");
        let e = policy_file::parse_as(&bad, "p.toml")
            .unwrap_err()
            .to_string();
        assert!(located(&e, "p.toml", field), "{to}: {e}");
        // The file is named once, not twice.
        assert_eq!(e.matches("p.toml").count(), 1, "{e}");
    }
}

#[test]
fn bad_policy_files_on_the_command_line_are_named() {
    let dir = scratch("files");
    let name = write(&dir, "p.toml", &policy_text("cartpole.xml"));
    let (code, _, err) = dircol(&dir, &["policy", "train", name, "--out", "p.safetensors"]);
    assert_eq!(code, Some(0), "{err}");
    let bytes = std::fs::read(dir.join("p.safetensors")).unwrap();
    std::fs::write(dir.join("cut.safetensors"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(dir.join("empty.safetensors"), b"").unwrap();
    let mut flipped = bytes.clone();
    flipped[0] ^= 0x40; // the header length
    std::fs::write(dir.join("flipped.safetensors"), &flipped).unwrap();
    for policy in [
        "cut.safetensors",
        "empty.safetensors",
        "flipped.safetensors",
        "missing.safetensors",
        "p.toml",
    ] {
        let e = refused(&dir, &["policy", "eval", policy, name]);
        assert!(e.contains(policy), "{e}");
    }
}

// ---------------------------------------------------------------------------------- robust

#[test]
fn robust_runs_and_its_interval_contains_the_ratio() {
    let dir = scratch("robust-ok");
    let name = write(&dir, "r.toml", &robust_text());
    let (code, out, err) = dircol(&dir, &["robust", name, "--out", "r.json"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("wrote r.json"), "{out}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    let r = &json["median_ratio"];
    let (ratio, lower, upper) = (
        r["ratio"].as_f64().unwrap(),
        r["lower"].as_f64().unwrap(),
        r["upper"].as_f64().unwrap(),
    );
    assert!(ratio.is_finite() && lower <= ratio && ratio <= upper, "{r}");
    assert_eq!(r["resamples"], 1000);
}

/// The falling cat's robust example (a free root): RESULT.json's mean trajectory keeps unit
/// quaternions (an arithmetic mean of the samples' would not be).
#[test]
fn robust_means_of_floating_bases_are_configurations() {
    let dir = scratch("robust-cat");
    let example = root().join("examples/free_floating_robust.toml");
    let (code, _, err) = dircol(
        &dir,
        &["robust", example.to_str().unwrap(), "--out", "r.json"],
    );
    assert_eq!(code, Some(0), "{err}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r.json")).unwrap()).unwrap();
    let rows = json["robust"]["q_mean"].as_array().unwrap();
    assert!(rows.len() > 2);
    for row in rows {
        // The cat's free root: position (3), then the quaternion (4).
        let quat: Vec<f64> = row.as_array().unwrap()[3..7]
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let norm = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12, "|quaternion| = {norm}");
    }
}

#[test]
fn robust_tables_that_measure_or_perturb_nothing_are_refused() {
    let dir = scratch("robust-bad");
    let text = robust_text();
    for (from, to, field, words) in [
        (
            "seed = 1\n",
            "seed = 1\nerror = \"site\"\n",
            "robust.error",
            "targets none",
        ),
        (
            "bodies = [\"pole\"]",
            "bodies = []",
            "robust.bodies",
            "nothing would be perturbed",
        ),
        (
            "bodies = [\"pole\"]",
            "bodies = [\"pole\", \"pole\"]",
            "robust.bodies[1]",
            "twice",
        ),
        (
            "bodies = [\"pole\"]",
            "bodies = [\"pool\"]",
            "robust.bodies[0]",
            "no body 'pool'",
        ),
        (
            "seed = 1\n",
            "seed = 1\nsites = []\n",
            "robust.sites",
            "nothing would be perturbed",
        ),
        (
            "bootstrap = 1000",
            "bootstrap = 1",
            "robust.bootstrap",
            "between 1000 and 100000",
        ),
        (
            "bootstrap = 1000",
            "bootstrap = 999",
            "robust.bootstrap",
            "1000",
        ),
        (
            "mass_spread = 0.3",
            "mass_spread = 0.0",
            "robust",
            "perturbs nothing",
        ),
        (
            "mass_spread = 0.3",
            "mass_spread = nan",
            "robust.mass_spread",
            "[0, 1)",
        ),
        (
            "mass_spread = 0.3",
            "mass_spread = 1.0",
            "robust.mass_spread",
            "[0, 1)",
        ),
        (
            "seed = 1\n",
            "seed = 1\nmethod = \"newton\"\n",
            "robust.method",
            "feasible",
        ),
        (
            "seed = 1\n",
            "seed = 1\nerror = \"final\"\n",
            "robust.error",
            "\"site\" or \"state\"",
        ),
        (
            "seed = 1\n",
            "seed = 1\nmax_iterations = 0\n",
            "robust.max_iterations",
            "at least 1",
        ),
        (
            "seed = 1\n",
            "seed = 1\noptimality_tolerance = -1.0\n",
            "robust.optimality_tolerance",
            "positive",
        ),
        (
            "seed = 1\n",
            "seed = 1\nbodys = []\n",
            "robust.bodys",
            "unknown field",
        ),
        (
            "train_samples = 2",
            "train_samples = 0",
            "robust.train_samples",
            "between 1 and 4096",
        ),
        (
            "train_samples = 2",
            "train_samples = 1000000",
            "robust.train_samples",
            "between 1 and 4096",
        ),
        (
            "eval_samples = 6",
            "eval_samples = 1000000",
            "robust.eval_samples",
            "between 1 and 10000",
        ),
        (
            "weight = 10.0\n",
            "weight = 10.0\n[pins.end]\nknots = [-1]\nq = [0.5, 0.0]\n",
            "pins.end.knots",
            "pins only the start",
        ),
        ("timestep = 0.05", "timestep = -0.05", "timestep", ""),
    ] {
        let bad = text.replace(from, to);
        assert_ne!(bad, text, "{from}");
        let name = write(&dir, "bad.toml", &bad);
        let e = refused(&dir, &["robust", name]);
        assert!(located(&e, name, field) && e.contains(words), "{to}: {e}");
        assert_eq!(e.matches("bad.toml").count(), 1, "{e}");
    }
    // A state error needs a state target at the last knot, a site error a site target.
    let no_target = text
        .replace(
            "[targets.there]\nknots = [-1]",
            "[targets.there]\nknots = [5]",
        )
        .replace(
            "[velocity_targets.still]\nknots = [-1]",
            "[velocity_targets.still]\nknots = [5]",
        );
    let name = write(&dir, "none.toml", &no_target);
    let e = refused(&dir, &["robust", name]);
    assert!(
        located(&e, name, "robust") && e.contains("targets nothing"),
        "{e}"
    );
    let name = write(
        &dir,
        "state.toml",
        &no_target.replace("seed = 1\n", "seed = 1\nerror = \"state\"\n"),
    );
    let e = refused(&dir, &["robust", name]);
    assert!(located(&e, name, "robust.error"), "{e}");
}

#[test]
fn robust_sample_counts_on_the_command_line_name_the_option() {
    let dir = scratch("robust-caps");
    let name = write(&dir, "r.toml", &robust_text());
    for (option, value, limit) in [
        ("--train-samples", "1000000", "4096"),
        ("--train-samples", "0", "4096"),
        ("--eval-samples", "1000000", "10000"),
        ("--eval-samples", "0", "10000"),
    ] {
        let e = refused(&dir, &["robust", name, option, value, "--out", "r.json"]);
        assert!(
            e.contains(&format!("{option}: must be between 1 and {limit}")),
            "{e}"
        );
    }
    assert!(!dir.join("r.json").exists());
}

#[test]
fn the_library_refuses_empty_success_windows_and_unknown_models() {
    let file = policy_file::parse_as(&policy_text("cartpole.xml"), "p.toml").unwrap();
    let base = file.base();
    let ok = SuccessCriterion {
        target: vec![0.0, std::f64::consts::PI],
        tolerance: vec![1.0, 0.5],
        wrap: vec![false, true],
        from: 0.38,
    };
    assert!(ok.validate(base).is_ok());
    let late = SuccessCriterion {
        from: 0.3801,
        ..ok.clone()
    };
    assert!(late.validate(base).is_err());
    // A rollout of a policy made for another model is refused.
    let acrobot = dircol::model::load(root().join("models/acrobot.xml")).unwrap();
    let policy = Policy::for_model(&acrobot, &[4], 0).unwrap();
    let e = rollout(&policy, base, &ok).unwrap_err().to_string();
    assert!(e.contains("'acrobot'") && e.contains("'cartpole'"), "{e}");
}
