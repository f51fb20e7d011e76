//! `dircol inverse` end to end: MuJoCo's numbers through the command line, and bad input that
//! gets a message naming the field and exit status 2, never a panic.

use proptest::prelude::*;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn run(model: &str, input: &std::path::Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dircol"))
        .args(["inverse", "--model"])
        .arg(data(model))
        .arg("--input")
        .arg(input)
        .output()
        .expect("run dircol");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dircol-inverse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn command_reproduces_mujoco() {
    let reference = data("tests/data/reference/walker.json");
    let (code, stdout, stderr) = run("models/walker.xml", &reference);
    assert_eq!(code, 0, "{stderr}");
    let got: Value = serde_json::from_str(&stdout).unwrap();
    let want: Value = serde_json::from_str(&std::fs::read_to_string(&reference).unwrap()).unwrap();
    let (got, want) = (
        got["samples"].as_array().unwrap(),
        want["samples"].as_array().unwrap(),
    );
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        for field in ["tau", "bias"] {
            for (a, b) in g[field]
                .as_array()
                .unwrap()
                .iter()
                .zip(w[field].as_array().unwrap())
            {
                let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
                assert!(
                    (a - b).abs() <= 1e-9 * b.abs().max(0.1),
                    "{field}: {a} vs {b}"
                );
            }
        }
        let toe = &g["sites"]["toe_l"]["jacp"];
        assert_eq!(toe.as_array().unwrap().len(), 3);
        assert_eq!(toe[0].as_array().unwrap().len(), 9);
    }
}

#[test]
fn bad_input_names_the_field() {
    let cases = [
        (
            r#"{"samples": [{"q": [0, 0], "v": [0, 0], "a": [0]}]}"#,
            "samples[0].a has 1 numbers",
        ),
        (
            r#"{"samples": [{"q": [0, 0], "v": [0, 0]}]}"#,
            "samples[0].a is missing",
        ),
        (
            r#"{"samples": [{"q": [0, "x"], "v": [0, 0], "a": [0, 0]}]}"#,
            "samples[0].q[1]",
        ),
        (
            r#"{"samples": [{"q": [0, 1e999], "v": [0, 0], "a": [0, 0]}]}"#,
            "not valid JSON",
        ),
        (
            r#"{"samples": [{"q": [0, 0], "v": [0, 0], "a": [0, 0]}, {"q": 3}]}"#,
            "samples[1].q",
        ),
        (r#"{"sample": []}"#, "\"samples\""),
        (r#"{"samples": [{"q": [0, 0], "v"#, "not valid JSON"),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let path = temp_file(&format!("case{i}.json"), text);
        let (code, _, stderr) = run("models/cartpole.xml", &path);
        assert_eq!(code, 2, "case {i}: {stderr}");
        assert!(
            stderr.contains(expected),
            "case {i}: expected '{expected}' in: {stderr}"
        );
    }
    let path = temp_file("ok.json", r#"{"samples": []}"#);
    let (code, _, stderr) = run("models/no_such_model.xml", &path);
    assert_eq!(code, 2);
    assert!(stderr.contains("no_such_model.xml"), "{stderr}");
}

fn mutate(text: &str, edits: &[(usize, u8, u8)]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for &(pos, op, byte) in edits {
        if bytes.is_empty() {
            break;
        }
        let i = pos % bytes.len();
        match op % 3 {
            0 => bytes[i] = b"0123456789-.e,[]{}\":naN "[byte as usize % 24],
            1 => {
                bytes.remove(i);
            }
            _ => bytes.insert(i, b"9-.e,]\"n"[byte as usize % 8]),
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn mutated_json_never_panics(edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<u8>()), 1..6)) {
        let base = r#"{"samples": [{"q": [0.1, -0.2], "v": [1.0, 2.0], "a": [0.5, -0.5]}]}"#;
        let path = temp_file("mutated.json", &mutate(base, &edits));
        let (code, _, stderr) = run("models/cartpole.xml", &path);
        prop_assert!(code == 0 || code == 2, "exit {} with {}", code, stderr);
        prop_assert!(!stderr.contains("panicked"), "{}", stderr);
    }
}
