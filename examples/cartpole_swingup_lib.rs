//! The cart-pole swing-up solved through the library API (no problem file).
//!
//! Run with `cargo run --release --example cartpole_swingup_lib`.

use dircol::model;
use dircol::problem::Problem;
use std::f64::consts::PI;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cartpole.xml");
    let model = model::load(path)?;
    let t = 100;
    let problem = Problem::new(model.into(), t)
        .with_timestep(0.02)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_pin(t - 1, vec![0.0, PI])
        .with_pin(t, vec![0.0, PI]);
    let start = Instant::now();
    let solution = dircol::solver::solve(&problem);
    println!(
        "status {} cost {:.6} violation {:.2e} iterations {} ({} multiplier updates) in {:.2} ms",
        solution.status.as_str(),
        solution.cost,
        solution.constraint_violation,
        solution.iterations,
        solution.outer_iterations,
        start.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}
