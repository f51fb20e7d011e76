//! Solver throughput: one cart-pole swing-up on one thread, a batch of 1024 on all cores, and the
//! cost of one Gauss-Newton iteration (bands + factor + solve) against T and against DOF.
//! Medians of repeated runs; run on an otherwise idle machine.
//!
//! `cargo bench --bench solver`

use dircol::eval::cpu::{evaluate_instance, Scratch};
use dircol::eval::{Bands, CpuEvaluator, Evaluation, Layout, Multipliers};
use dircol::problem::Problem;
use dircol::solver::{solve_batch, Settings};
use std::f64::consts::PI;
use std::sync::Arc;
use std::time::Instant;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    xs[xs.len() / 2]
}

fn model(name: &str) -> Arc<dircol::model::Model> {
    let path = format!("{}/models/{name}.xml", env!("CARGO_MANIFEST_DIR"));
    Arc::new(dircol::model::load(path).unwrap())
}

fn swingup(goal_x: f64) -> Problem {
    let t = 100;
    Problem::new(model("cartpole"), t)
        .with_timestep(0.02)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_pin(t - 1, vec![goal_x, PI])
        .with_pin(t, vec![goal_x, PI])
}

/// Seconds for one iteration's evaluation (bands) + factor + solve, median over `reps`.
fn iteration_time(problem: &Problem, second_order: bool, reps: usize) -> f64 {
    let layout = Layout::new(problem);
    let mut bands = Bands::new(&layout);
    let mut out = Evaluation::default();
    let mut scratch = Scratch::new(problem);
    let mult = Multipliers::new(&layout, 100.0);
    let q = problem.initial_trajectory();
    let mut rhs = vec![0.0; layout.paired_variables()];
    let times = (0..reps)
        .map(|_| {
            let start = Instant::now();
            evaluate_instance(
                problem,
                &layout,
                &q,
                &mult,
                Some(&mut bands),
                second_order,
                &mut out,
                &mut scratch,
            );
            // The Newton Hessian may be indefinite far from a solution: damp until it factors,
            // as the solver does.
            let mut damping = 1e-6;
            while bands.hessian.factor_shifted(damping).is_err() {
                damping *= 10.0;
            }
            rhs[..layout.variables()].copy_from_slice(&bands.gradient);
            bands.hessian.solve_in_place(&mut rhs);
            start.elapsed().as_secs_f64()
        })
        .collect();
    median(times)
}

fn main() {
    let settings = Settings::default();
    let evaluator = CpuEvaluator;
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let problem = swingup(0.0);
    let times: Vec<f64> = (0..21)
        .map(|_| {
            let start = Instant::now();
            let s = one.install(|| {
                solve_batch(std::slice::from_ref(&problem), &settings, &evaluator, None)
            });
            assert!(s[0].converged());
            start.elapsed().as_secs_f64()
        })
        .collect();
    let sol =
        one.install(|| solve_batch(std::slice::from_ref(&problem), &settings, &evaluator, None));
    println!(
        "cartpole swing-up, one solve, 1 thread: median {:.2} ms ({} iterations, cost {:.4})",
        median(times) * 1e3,
        sol[0].iterations,
        sol[0].cost
    );

    let batch: Vec<Problem> = (0..1024)
        .map(|i| swingup(-1.0 + 2.0 * (i as f64 + 0.5) / 1024.0))
        .collect();
    // Seven runs: this 2-core machine is shared, and single runs vary by ±20%.
    let rates: Vec<f64> = (0..7)
        .map(|_| {
            let start = Instant::now();
            let s = solve_batch(&batch, &settings, &evaluator, None);
            let converged = s.iter().filter(|s| s.converged()).count();
            assert_eq!(converged, batch.len());
            batch.len() as f64 / start.elapsed().as_secs_f64()
        })
        .collect();
    let rate = median(rates);
    println!(
        "cartpole swing-up batch of 1024, {} threads: median {rate:.0} solves/s \
         ({:.1}x the issue's CasADi + IPOPT figure, 127 solves/s on two processes)",
        rayon::current_num_threads(),
        rate / 127.0
    );

    println!("\ntime per iteration (bands + factor + solve, 1 thread) against T, cart-pole:");
    println!(
        "{:>6} {:>14} {:>14} {:>12}",
        "T", "Gauss-Newton", "Newton", "per knot GN"
    );
    for t in [50, 100, 200, 400, 800] {
        let mut p = swingup(0.0);
        p.horizon = t;
        p.pins[2].knot = t - 1;
        p.pins[3].knot = t;
        let (gn, newton) =
            one.install(|| (iteration_time(&p, false, 51), iteration_time(&p, true, 21)));
        println!(
            "{t:>6} {:>11.1} µs {:>11.1} µs {:>9.3} µs",
            gn * 1e6,
            newton * 1e6,
            gn * 1e6 / t as f64
        );
    }
    println!("\ntime per iteration against DOF (T = 100, 1 thread):");
    println!(
        "{:>10} {:>4} {:>14} {:>14}",
        "model", "nv", "Gauss-Newton", "Newton"
    );
    for name in ["particle", "cartpole", "chain5", "arm7", "walker"] {
        let m = model(name);
        let nv = m.nv();
        let p = Problem::new(m, 100)
            .with_pin(0, vec![0.1; nv])
            .with_pin(1, vec![0.1; nv]);
        let (gn, newton) =
            one.install(|| (iteration_time(&p, false, 31), iteration_time(&p, true, 11)));
        println!(
            "{name:>10} {nv:>4} {:>11.1} µs {:>11.1} µs",
            gn * 1e6,
            newton * 1e6
        );
    }
}
