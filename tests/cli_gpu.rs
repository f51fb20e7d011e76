//! `dircol solve --backend gpu` against `--backend cpu` on a small cart-pole swing-up batch, and
//! `dircol bench` end to end (its rates and, with an adapter, its share of a solve's knot
//! evaluations on the GPU).
//!
//! Without an adapter the GPU test prints why and passes; with `DIRCOL_REQUIRE_GPU=1` (CI, which
//! installs Mesa's software Vulkan driver) it fails instead, as in tests/gpu.rs.

use dircol::eval::gpu::{GpuEvaluator, GpuOptions};
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const DIRCOL: &str = env!("CARGO_BIN_EXE_dircol");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli_gpu_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn dircol(args: &[&str]) -> Output {
    Command::new(DIRCOL)
        .current_dir(root())
        .args(args)
        .output()
        .unwrap()
}

/// Whether an adapter (hardware or software) exists; `false` means skip, unless CI asked for a
/// GPU with `DIRCOL_REQUIRE_GPU=1`, which makes it a failure.
fn have_adapter() -> bool {
    match GpuEvaluator::new(GpuOptions::default()) {
        Ok(g) => {
            eprintln!("GPU CLI tests on {}", g.adapter());
            true
        }
        Err(e) => {
            if std::env::var("DIRCOL_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("DIRCOL_REQUIRE_GPU=1 but {e}");
            }
            let _ = writeln!(
                std::io::stderr(),
                "skipping GPU CLI test: {e} (install libvulkan1 and mesa-vulkan-drivers)"
            );
            false
        }
    }
}

/// The shipped batch example with 8 instances and an absolute model path, in `dir`.
fn small_batch(dir: &Path) -> PathBuf {
    let source =
        std::fs::read_to_string(root().join("examples/cartpole_swingup_batch.toml")).unwrap();
    let model = root().join("models/cartpole.xml");
    let mut replaced_model = false;
    let mut replaced_count = false;
    let lines: Vec<String> = source
        .lines()
        .map(|line| {
            if line.starts_with("model = ") {
                replaced_model = true;
                format!("model = {:?}", model.to_str().unwrap())
            } else if line.starts_with("count = ") {
                replaced_count = true;
                "count = 8".to_string()
            } else {
                line.to_string()
            }
        })
        .collect();
    assert!(
        replaced_model && replaced_count,
        "the example changed shape"
    );
    let path = dir.join("batch.toml");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

fn solve(problem: &Path, dir: &Path, backend: &str) -> (String, Value) {
    let out = dir.join(format!("result_{backend}.json"));
    let run = dircol(&[
        "solve",
        problem.to_str().unwrap(),
        "--backend",
        backend,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "dircol solve --backend {backend} failed: {}{}",
        text(&run.stdout),
        text(&run.stderr)
    );
    let json = serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
    (text(&run.stdout), json)
}

#[test]
fn gpu_backend_matches_cpu_backend() {
    if !have_adapter() {
        return;
    }
    let dir = scratch("match");
    let problem = small_batch(&dir);
    let (gpu_text, gpu) = solve(&problem, &dir, "gpu");
    let (cpu_text, cpu) = solve(&problem, &dir, "cpu");

    let gpu_backend = gpu["backend"].as_str().unwrap();
    let cpu_backend = cpu["backend"].as_str().unwrap();
    assert!(gpu_backend.starts_with("gpu: "), "{gpu_backend}");
    assert!(cpu_backend.starts_with("cpu "), "{cpu_backend}");
    assert!(gpu_text.contains(gpu_backend), "{gpu_text}");
    assert!(cpu_text.contains(cpu_backend), "{cpu_text}");

    let gpu = gpu["instances"].as_array().unwrap();
    let cpu = cpu["instances"].as_array().unwrap();
    assert_eq!(gpu.len(), 8);
    assert_eq!(cpu.len(), 8);
    for (i, (g, c)) in gpu.iter().zip(cpu).enumerate() {
        assert_eq!(g["converged"], c["converged"], "instance {i}");
        assert_eq!(g["converged"], Value::Bool(true), "instance {i}");
        let (gc, cc) = (g["cost"].as_f64().unwrap(), c["cost"].as_f64().unwrap());
        assert!(
            (gc - cc).abs() <= 1e-6 * cc.abs(),
            "instance {i}: gpu cost {gc} vs cpu {cc}"
        );
        let violation = g["constraint_violation"].as_f64().unwrap();
        assert!(violation <= 1e-6, "instance {i}: violation {violation}");
    }
}

#[test]
fn bench_prints_a_rate() {
    let run = dircol(&[
        "bench",
        "--models",
        "cartpole",
        "--batches",
        "1",
        "--reps",
        "1",
    ]);
    let stdout = text(&run.stdout);
    assert!(
        run.status.success(),
        "dircol bench failed: {stdout}{}",
        text(&run.stderr)
    );
    let row = stdout
        .lines()
        .find(|l| l.starts_with("cartpole"))
        .unwrap_or_else(|| panic!("no cartpole row in {stdout}"));
    // Columns from the end: ratio, cpu_solve, cpu/s.
    let fields: Vec<&str> = row.split_whitespace().collect();
    let cpu_rate: f64 = fields[fields.len() - 3].parse().unwrap();
    assert!(cpu_rate > 0.0, "{row}");

    // With an adapter, the share of a solve's knot evaluations: model, batch, converged,
    // iterations, gpu_knots, cpu_knots, the share and the wall time.
    if stdout.contains("gpu: none") {
        return;
    }
    let (_, share) = stdout
        .split_once("share of a solve's knot evaluations on the GPU")
        .unwrap_or_else(|| panic!("no share table in {stdout}"));
    let row = share
        .lines()
        .find(|l| l.starts_with("cartpole"))
        .unwrap_or_else(|| panic!("no cartpole share row in {stdout}"));
    let fields: Vec<&str> = row.split_whitespace().collect();
    let number = |i: usize| -> f64 { fields[i].trim_end_matches('%').parse().unwrap() };
    let (batch, converged, gpu, cpu, percent) =
        (number(1), number(2), number(4), number(5), number(6));
    assert_eq!((batch, converged), (4.0, 4.0), "{row}");
    assert!(gpu > 0.0 && cpu > 0.0, "{row}");
    assert!((percent - 100.0 * gpu / (gpu + cpu)).abs() <= 0.05, "{row}");
}

#[test]
fn bench_rejects_bad_input() {
    for args in [
        &["bench", "--models", "no_such_model", "--batches", "1"][..],
        &["bench", "--batches", "0"][..],
        &["bench", "--horizon", "2"][..],
        &["bench", "--share-batch", "4097"][..],
    ] {
        let run = dircol(args);
        assert_eq!(run.status.code(), Some(2), "{args:?}");
        assert!(text(&run.stderr).contains("error:"), "{args:?}");
    }
}
