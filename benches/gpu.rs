//! GPU vs native CPU evaluation throughput: knot evaluations per second (residual rows, Jacobian
//! blocks and band assembly) for cartpole, arm7 and walker at T = 100, with the per-iteration
//! breakdown upload / dispatch / readback / host work, and the CPU block solve for comparison.
//!
//! `cargo bench --bench gpu` (defaults: batches 1, 16, 256, 4096; 3 timed iterations each).
//! Environment: `DIRCOL_BENCH_BATCHES=1,16,256,4096,65536`, `DIRCOL_BENCH_MODELS=cartpole,arm7`,
//! `DIRCOL_BENCH_REPS=5`, `DIRCOL_BENCH_HORIZON=100`, `DIRCOL_FORCE_FALLBACK=1` (software
//! adapter even when a GPU exists), `DIRCOL_ROOT` (where `models/` is, when the binary runs
//! away from the source tree). 65 536 instances of walker need ~35 GB of host memory for
//! the f64 bands, so that size is opt-in.

use dircol::eval::gpu::{benchmark, BenchReport, GpuEvaluator, GpuOptions};
use std::sync::Arc;

fn list(var: &str, default: &str) -> Vec<String> {
    std::env::var(var)
        .unwrap_or_else(|_| default.to_string())
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

fn number(var: &str, default: usize) -> usize {
    std::env::var(var)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let batches: Vec<usize> = list("DIRCOL_BENCH_BATCHES", "1,16,256,4096")
        .iter()
        .filter_map(|s| s.parse().ok())
        .collect();
    let models = list("DIRCOL_BENCH_MODELS", "cartpole,arm7,walker");
    let reps = number("DIRCOL_BENCH_REPS", 3);
    let horizon = number("DIRCOL_BENCH_HORIZON", 100);
    let options = GpuOptions {
        force_fallback: std::env::var("DIRCOL_FORCE_FALLBACK").is_ok_and(|v| v == "1"),
        profile: true,
    };
    let gpu = match GpuEvaluator::new(options) {
        Ok(g) => {
            println!("adapter: {}", g.adapter());
            Some(g)
        }
        Err(e) => {
            println!("no GPU ({e}); CPU figures only");
            None
        }
    };
    println!(
        "CPU: {} rayon threads; T = {horizon}; {reps} timed iterations per row",
        rayon::current_num_threads()
    );
    println!(
        "times in ms per iteration; rates in knot evaluations per second; ratio = gpu/s ÷ cpu/s"
    );
    println!("{}", BenchReport::header());
    for name in &models {
        let root =
            std::env::var("DIRCOL_ROOT").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").to_string());
        let path = format!("{root}/models/{name}.xml");
        let model = match dircol::model::load(&path) {
            Ok(m) => Arc::new(m),
            Err(e) => {
                println!("{name}: {e}");
                continue;
            }
        };
        for &batch in &batches {
            let report = benchmark(gpu.as_ref(), model.clone(), batch, horizon, reps);
            println!("{}", report.row());
        }
    }
}
