//! `dircol identify` end to end: a wrong prior corrected from MuJoCo's samples, the identified
//! model written as MJCF and replayed through `dircol inverse` on held-out samples; bad input
//! gets a located message and exit status 2.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn dircol(args: &[&str], paths: &[&Path]) -> (i32, String, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_dircol"));
    command.args(args);
    command.args(paths);
    let out = command.output().expect("run dircol");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dircol-identify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `dircol identify --model MODEL --input INPUT ...extra`.
fn identify(model: &Path, input: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_dircol"));
    command
        .args(["identify", "--model"])
        .arg(model)
        .arg("--input")
        .arg(input)
        .args(extra);
    let out = command.output().expect("run dircol");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_wrong_prior_is_corrected_and_the_written_model_predicts_mujoco() {
    let dir = temp_dir();
    let samples = data("tests/data/identify/arm7.json");
    let params = dir.join("params.json");
    let written = dir.join("arm7_identified.xml");
    let (code, stdout, stderr) = identify(
        &data("tests/data/identify/arm7_prior.xml"),
        &samples,
        &[
            "--out",
            params.to_str().unwrap(),
            "--model-out",
            written.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("identifiable combinations"), "{stdout}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&params).unwrap()).unwrap();
    assert_eq!(report["samples"], 60);
    assert_eq!(report["parameters"], 70);
    let rank = report["rank"].as_u64().unwrap();
    assert!(rank > 20 && rank < 70, "rank {rank}");
    assert!(
        report["relative_residual"].as_f64().unwrap() <= 1e-10,
        "{report}"
    );
    // Link 2's first moment across its axis is determined on its own: MuJoCo's 4.0 kg × 0.3 mm,
    // where the prior (3.0 kg) said 0.9 g·m.
    let l2 = &report["bodies"]["l2"];
    assert!(
        l2["identifiable"]
            .as_array()
            .unwrap()
            .contains(&json!("mcx")),
        "{l2}"
    );
    let mcx = l2["parameters"][1].as_f64().unwrap();
    assert!((mcx - 4.0 * 0.0003).abs() <= 1e-9, "{l2}");

    // The written model's inverse dynamics on the held-out samples: MuJoCo's τ.
    let all: Value = serde_json::from_str(&std::fs::read_to_string(&samples).unwrap()).unwrap();
    let fresh = dir.join("fresh.json");
    std::fs::write(&fresh, json!({"samples": all["fresh"]}).to_string()).unwrap();
    let (code, stdout, stderr) = dircol(
        &["inverse", "--model"],
        &[&written, Path::new("--input"), &fresh],
    );
    assert_eq!(code, 0, "{stderr}");
    let replayed: Value = serde_json::from_str(&stdout).unwrap();
    for (got, want) in replayed["samples"]
        .as_array()
        .unwrap()
        .iter()
        .zip(all["fresh"].as_array().unwrap())
    {
        let (got, want) = (
            got["tau"].as_array().unwrap(),
            want["tau"].as_array().unwrap(),
        );
        let norm: f64 = want
            .iter()
            .map(|t| t.as_f64().unwrap().powi(2))
            .sum::<f64>()
            .sqrt();
        let err: f64 = got
            .iter()
            .zip(want)
            .map(|(g, w)| (g.as_f64().unwrap() - w.as_f64().unwrap()).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(
            err <= 1e-8 * norm,
            "held-out τ off by {:e} relative",
            err / norm
        );
    }
}

#[test]
fn the_report_goes_to_standard_output_without_out() {
    let (code, stdout, stderr) = identify(
        &data("tests/data/arm7.xml"),
        &data("tests/data/identify/arm7.json"),
        &["--prior-weight", "0.5"],
    );
    assert_eq!(code, 0, "{stderr}");
    let report: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["prior_weight"], 0.5);
    // The prior is the truth: pulling toward it changes nothing.
    assert!(
        report["relative_residual"].as_f64().unwrap() <= 1e-10,
        "{report}"
    );
}

#[test]
fn bad_samples_get_located_messages() {
    let dir = temp_dir();
    let model = data("tests/data/arm7.xml");
    let zeros = |n: usize| json!(vec![0.0; n]);
    let cases = [
        (
            "missing.json",
            json!({"samples": [{"q": zeros(7), "v": zeros(7), "a": zeros(7)}]}).to_string(),
            "samples[0].tau is missing",
        ),
        (
            "short.json",
            json!({"samples": [{"q": zeros(7), "v": zeros(7), "a": zeros(7), "tau": zeros(6)}]})
                .to_string(),
            "samples[0].tau has 6 numbers, the model needs 7",
        ),
        (
            "empty.json",
            json!({"samples": []}).to_string(),
            "\"samples\" is empty",
        ),
        (
            "broken.json",
            "{\"samples\": [".to_string(),
            "broken.json:1:",
        ),
    ];
    for (name, text, expected) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let (code, _, stderr) = identify(&model, &path, &[]);
        assert_eq!(code, 2, "{name}: {stderr}");
        assert!(stderr.contains(expected), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    }
    let (code, _, stderr) = identify(
        &data("tests/data/fluid.xml"),
        &data("tests/data/identify/arm7.json"),
        &[],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("fluid"), "{stderr}");
    let (code, _, stderr) = identify(
        &model,
        &data("tests/data/identify/arm7.json"),
        &["--prior-weight=-1"],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--prior-weight"), "{stderr}");
}
