//! Time-bounded mutation fuzzing of every reader of user input: problem files (plain, contact,
//! robust, policy), MJCF, URDF, and the JSON input of `dircol inverse`. Each target mutates
//! the shipped files (bytes replaced, deleted, inserted, chunks duplicated or spliced from
//! another seed file, tokens such as `1e308`, `nan`, `-1`, `]]` dropped in) for
//! `DIRCOL_FUZZ_SECONDS` seconds (default 3; CI runs longer) and fails on the first panic,
//! naming the seed that reproduces it and writing the input to `target/tmp/fuzz-failures/`.
//!
//! Models that parse are also run through the dynamics (inverse dynamics, derivatives, site
//! Jacobians at a random state) and a short solve, since a model that loads but panics later
//! (a model without joints did) is the same defect.
//!
//! Reproduce one case: `DIRCOL_FUZZ_SEED=<seed> cargo test --release --test fuzz <target>`.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn budget() -> Duration {
    let seconds = std::env::var("DIRCOL_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(3.0);
    Duration::from_secs_f64(seconds.clamp(0.1, 3600.0))
}

/// Seed files for a target.
fn corpus(patterns: &[(&str, &str)]) -> Vec<Vec<u8>> {
    let mut files = Vec::new();
    for (dir, ext) in patterns {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == *ext))
            .collect();
        paths.sort();
        files.extend(paths.iter().map(|p| std::fs::read(p).unwrap()));
    }
    assert!(!files.is_empty(), "no seed files in {patterns:?}");
    files
}

const TOKENS: &[&str] = &[
    "0",
    "-1",
    "1e308",
    "-1e308",
    "1e-308",
    "nan",
    "inf",
    "-inf",
    "NaN",
    "1e999",
    "4294967296",
    "18446744073709551616",
    "9999999",
    "\"",
    "'",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    "=",
    ",",
    ".",
    "\n",
    "#",
    "<",
    ">",
    "/>",
    "</body>",
    "<body>",
    "=\"\"",
    "\"0 0 0\"",
    "\"1e308 0 0\"",
    "true",
    "false",
    "\u{feff}",
    "é",
    "\0",
    ":",
    "-0",
    "0x10",
    "[]",
    "{}",
    "null",
];

/// A mutation of `seed` (with `other` for splices): one to eight edits.
fn mutate(rng: &mut ChaCha8Rng, seed: &[u8], other: &[u8]) -> Vec<u8> {
    let mut bytes = seed.to_vec();
    for _ in 0..rng.random_range(1..=8) {
        let len = bytes.len().max(1);
        let at = rng.random_range(0..len).min(bytes.len());
        match rng.random_range(0..9) {
            7 => {
                // Delete a line (a key, an element).
                if let Some(start) = bytes[..at].iter().rposition(|b| *b == b'\n') {
                    let end = bytes[at..]
                        .iter()
                        .position(|b| *b == b'\n')
                        .map_or(bytes.len(), |e| at + e);
                    bytes.drain(start..end);
                }
            }
            8 => {
                // Delete a tag (`<joint .../>`, `<body>`), or the [table] header under `at`.
                if let Some(start) = bytes[at..].iter().position(|b| *b == b'<' || *b == b'[') {
                    let start = at + start;
                    let close = if bytes[start] == b'<' { b'>' } else { b']' };
                    if let Some(end) = bytes[start..].iter().position(|b| *b == close) {
                        bytes.drain(start..=start + end);
                    }
                }
            }
            0 if !bytes.is_empty() => {
                let i = at.min(bytes.len() - 1);
                bytes[i] = rng.random();
            }
            1 if !bytes.is_empty() => {
                let n = rng
                    .random_range(1..=16)
                    .min(bytes.len() - at.min(bytes.len() - 1));
                let i = at.min(bytes.len() - 1);
                bytes.drain(i..(i + n).min(bytes.len()));
            }
            2 | 3 => {
                let token = TOKENS[rng.random_range(0..TOKENS.len())];
                bytes.splice(at..at, token.bytes());
            }
            4 if !bytes.is_empty() => {
                // Duplicate a chunk (a table or element twice).
                let i = at.min(bytes.len() - 1);
                let n = rng.random_range(1..=64).min(bytes.len() - i);
                let chunk = bytes[i..i + n].to_vec();
                let j = rng.random_range(0..=bytes.len());
                bytes.splice(j..j, chunk);
            }
            5 if !other.is_empty() => {
                let i = rng.random_range(0..other.len());
                let n = rng.random_range(1..=128).min(other.len() - i);
                bytes.splice(at..at, other[i..i + n].iter().copied());
            }
            _ => {
                // Replace a number-like run with a token (a value changed, not the syntax).
                if let Some(start) = bytes[at..].iter().position(|b| b.is_ascii_digit()) {
                    let start = at + start;
                    let end = bytes[start..]
                        .iter()
                        .position(|b| !(b.is_ascii_digit() || *b == b'.' || *b == b'e'))
                        .map_or(bytes.len(), |e| start + e);
                    let token = TOKENS[rng.random_range(0..11)];
                    bytes.splice(start..end, token.bytes());
                }
            }
        }
    }
    bytes
}

/// Runs `check` on mutated seeds until the time budget is spent; fails on the first panic.
fn fuzz(target: &str, seeds: &[Vec<u8>], check: impl Fn(&[u8])) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures");
    let fixed: Option<u64> = std::env::var("DIRCOL_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok());
    let start = Instant::now();
    let mut cases = 0u64;
    // Distinct seeds per target and run (reproducible from the printed seed).
    let base = fixed.unwrap_or_else(|| rand::rng().random::<u32>() as u64 * 1_000_000);
    while cases == 0 || (fixed.is_none() && start.elapsed() < budget()) {
        let case_seed = base + cases;
        let mut rng = ChaCha8Rng::seed_from_u64(case_seed);
        let seed = &seeds[rng.random_range(0..seeds.len())];
        let other = &seeds[rng.random_range(0..seeds.len())];
        let input = mutate(&mut rng, seed, other);
        if catch_unwind(AssertUnwindSafe(|| check(&input))).is_err() {
            std::fs::create_dir_all(&dir).unwrap();
            let path = dir.join(format!("{target}-{case_seed}"));
            std::fs::write(&path, &input).unwrap();
            panic!(
                "{target}: a mutated input panicked (DIRCOL_FUZZ_SEED={case_seed}); \
                 the input is in {}",
                path.display()
            );
        }
        cases += 1;
    }
    eprintln!(
        "{target}: {cases} cases in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(cases > 0);
}

/// A model that parsed: its dynamics at a random state, and a short solve, must not panic
/// either (their results may be anything, including an error).
fn exercise(model: dircol::model::Model) {
    use dircol::dynamics::{inverse_dynamics_derivatives, site_jacobian, Derivatives, Workspace};
    let nv = model.nv();
    if nv > 64 {
        return; // a duplicated subtree grew a model too large to solve quickly
    }
    let mut rng = ChaCha8Rng::seed_from_u64(nv as u64);
    let mut state =
        |n: usize| -> Vec<f64> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
    // q has nq numbers (quaternions of ball and free joints), v and a nv.
    let (q, v, a) = (state(model.nq()), state(nv), state(nv));
    let mut ws = Workspace::new(&model);
    let mut d = Derivatives::new(nv);
    inverse_dynamics_derivatives(&model, &mut ws, &q, &v, &a, &mut d).unwrap();
    let mut jac = vec![0.0; 3 * nv];
    for s in 0..model.sites.len() {
        site_jacobian(&model, &ws, s, &mut jac).unwrap();
    }
    let model = std::sync::Arc::new(model);
    let problem = dircol::problem::Problem::new(model, 4);
    let settings = dircol::solver::Settings {
        max_iterations: 3,
        ..Default::default()
    };
    let _ = dircol::solver::solve_batch(
        std::slice::from_ref(&problem),
        &settings,
        &dircol::eval::CpuEvaluator,
        None,
    );
}

#[test]
fn problem_files() {
    let examples = root().join("examples");
    let seeds = corpus(&[("examples", "toml")]);
    fuzz("problem_files", &seeds, |bytes| {
        let text = String::from_utf8_lossy(bytes).into_owned();
        let path = examples.join("fuzzed.toml");
        // Each command's reader; the plain one streams, so a mutated count of a million is
        // not built (only the first instances are).
        if let Ok(source) = dircol::problem::file::Source::new(
            dircol::problem::file::without_table(
                &dircol::problem::file::without_table(
                    &dircol::problem::file::without_table(&text, "contact"),
                    "robust",
                ),
                "policy",
            ),
            &examples,
            "fuzzed.toml",
            "fuzzed",
        ) {
            for p in source.instances().take(2).flatten() {
                let _ = p.validate();
            }
        }
        if text.contains("[contact") {
            let _ = dircol::contact::file::parse_as(&text, &path);
        }
        if text.contains("[robust") {
            let _ = dircol::ensemble::file::parse(&text, &examples, "fuzzed.toml");
        }
        if text.contains("[policy") {
            let _ = dircol::policy::file::parse_as(&text, &path);
        }
    });
}

#[test]
fn mjcf_models() {
    let seeds = corpus(&[
        ("models", "xml"),
        ("tests/data/mjcf", "xml"),
        ("tests/data/mjcf/mujoco", "xml"),
    ]);
    fuzz("mjcf_models", &seeds, |bytes| {
        if let Ok(model) = dircol::model::mjcf::parse(&String::from_utf8_lossy(bytes)) {
            exercise(model);
        }
    });
}

#[test]
fn urdf_models() {
    let seeds = corpus(&[("tests/data/urdf", "urdf")]);
    fuzz("urdf_models", &seeds, |bytes| {
        if let Ok(model) = dircol::model::urdf::parse(&String::from_utf8_lossy(bytes)) {
            exercise(model);
        }
    });
}

#[test]
fn inverse_json() {
    // The reader lives in the command, so each case runs the binary (a few milliseconds).
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-inverse");
    std::fs::create_dir_all(&dir).unwrap();
    let seeds: Vec<Vec<u8>> = ["cartpole", "acrobot"]
        .iter()
        .map(|m| std::fs::read(root().join(format!("tests/data/reference/{m}.json"))).unwrap())
        .map(|text| {
            // The first few samples: the reference files are large.
            let v: serde_json::Value = serde_json::from_slice(&text).unwrap();
            let samples: Vec<_> = v["samples"].as_array().unwrap()[..3]
                .iter()
                .map(|s| serde_json::json!({"q": s["q"], "v": s["v"], "a": s["a"]}))
                .collect();
            serde_json::to_vec_pretty(&serde_json::json!({ "samples": samples })).unwrap()
        })
        .collect();
    let input = dir.join("input.json");
    let model = root().join("models/cartpole.xml");
    fuzz("inverse_json", &seeds, |bytes| {
        std::fs::write(&input, bytes).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_dircol"))
            .args(["inverse", "--model"])
            .arg(&model)
            .arg("--input")
            .arg(&input)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            matches!(out.status.code(), Some(0 | 2)) && !stderr.contains("panicked"),
            "exit {:?}: {stderr}",
            out.status.code()
        );
    });
}
