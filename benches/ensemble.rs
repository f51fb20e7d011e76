//! Robust ensembles: the whole robust solve of `examples/arm7_robust.toml` (T = 100) against the
//! number of training samples S, and the cost of one Gauss-Newton iteration (linearization,
//! Schur complement and step, open-loop trial) against S, plus the batched simulator.
//!
//! `cargo bench --bench ensemble` (add `-- 4096` to include S = 4096). For time and peak memory
//! of the whole experiment:
//!
//! ```text
//! /usr/bin/time -v target/release/dircol robust examples/arm7_robust.toml --train-samples 4096
//! ```

use dircol::dynamics::simulate::{simulate_batch, OpenLoop};
use dircol::ensemble::{file, solve::solve_robust, solve::CoupledState, RobustProblem};
use dircol::model::Model;
use std::sync::Arc;
use std::time::Instant;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/arm7_robust.toml");
    let rf = file::load(path).expect("the example loads");
    let problem = rf.problem.problems[0].clone();
    let nominal = dircol::solver::solve_batch(
        std::slice::from_ref(&problem),
        &rf.problem.settings,
        &dircol::eval::CpuEvaluator,
        None,
    )
    .pop()
    .expect("one solution");
    assert!(
        nominal.converged(),
        "the nominal arm7 plan: {:?}",
        nominal.status
    );
    let settings = rf
        .robust
        .settings(&rf.problem.settings)
        .expect("valid settings");
    let spread = rf.robust.perturbation();
    let nominal_model: Model = (*problem.model).clone();
    let big = std::env::args().any(|a| a == "4096");
    let counts: &[usize] = if big {
        &[64, 256, 1024, 4096]
    } else {
        &[64, 256, 1024]
    };
    println!(
        "arm7 robust reach, T = {}, {} threads",
        problem.horizon,
        rayon::current_num_threads()
    );
    println!("     S   solve (s)  iterations  s/iteration  one iteration (s)  simulate S (ms)");
    for &s in counts {
        let models: Vec<Arc<Model>> = spread
            .sample(&nominal_model, s, rf.robust.seed)
            .expect("valid spread")
            .iter()
            .map(|m| Arc::new(m.apply(&nominal_model)))
            .collect();
        let rp = RobustProblem::new(problem.clone(), models).expect("a robust problem");
        let start = Instant::now();
        let solution = solve_robust(&rp, &nominal.u, &settings).expect("the robust solve runs");
        let solve = start.elapsed().as_secs_f64();
        // One iteration at the start: linearize, Schur complement and step, open-loop trial.
        let reps = if s >= 1024 { 2 } else { 5 };
        let iteration = median(
            (0..reps)
                .map(|_| {
                    let mut st = CoupledState::new(&rp, &nominal.u, 1.0).expect("simulates");
                    st.set_feasible_path(true);
                    let start = Instant::now();
                    st.linearize().expect("finite");
                    st.step(1e-3).expect("finite");
                    st.make_trial();
                    st.evaluate(true, false);
                    start.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let (q0, q1) = rp.start();
        let simulate = median(
            (0..reps)
                .map(|_| {
                    let start = Instant::now();
                    let run = OpenLoop {
                        q0: &q0,
                        q1: &q1,
                        u: &nominal.u,
                        h: problem.timestep,
                        horizon: problem.horizon,
                    };
                    let runs = simulate_batch(&rp.models, run);
                    assert!(runs.iter().all(|r| r.is_ok()));
                    start.elapsed().as_secs_f64()
                })
                .collect(),
        );
        println!(
            "{s:>6}  {solve:>10.2}  {:>10}  {:>11.3}  {iteration:>17.3}  {:>15.1}   ({})",
            solution.iterations,
            solve / solution.iterations.max(1) as f64,
            simulate * 1e3,
            solution.status.as_str()
        );
    }
}
