use dircol::model;
use dircol::problem::Problem;
use dircol::solver::{solve_batch, Settings};
use std::f64::consts::PI;
use std::time::Instant;

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cartpole.xml");
    let model = std::sync::Arc::new(model::load(path).unwrap());
    let t = 100;
    let problem = Problem::new(model, t)
        .with_timestep(0.02)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_pin(t - 1, vec![0.0, PI])
        .with_pin(t, vec![0.0, PI]);
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let mut s = Settings::default();
    s.initial_penalty = env("RHO", s.initial_penalty);
    s.inner_tolerance = env("INNER", s.inner_tolerance);
    s.initial_damping = env("MU", s.initial_damping);
    s.penalty_growth = env("GROW", s.penalty_growth);
    let ev = dircol::eval::CpuEvaluator;
    let mut times = vec![];
    let mut last = None;
    for _ in 0..15 {
        let st = Instant::now();
        let sol = solve_batch(std::slice::from_ref(&problem), &s, &ev, None)
            .pop()
            .unwrap();
        times.push(st.elapsed().as_secs_f64() * 1e3);
        last = Some(sol);
    }
    times.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let sol = last.unwrap();
    println!(
        "status {} cost {:.6} viol {:.2e} it {} outer {} median {:.2} ms",
        sol.status.as_str(),
        sol.cost,
        sol.constraint_violation,
        sol.iterations,
        sol.outer_iterations,
        times[7]
    );
}
