//! The problem zoo (issue 16): every problem file in `benches/zoo/`, solved with the default
//! settings (no file there has a `[solver]` table) from its straight-line guess and, where a
//! goal is pinned, also from rest (every knot at the start). One table row per start: status,
//! iterations, cost, violation, the median wall time of up to three solves of one instance, and
//! where it converged, the solve started again at its own answer.
//!
//! `cargo bench --bench zoo` (all problems) or `cargo bench --bench zoo -- NAME` (those whose
//! file name contains NAME). One instance at a time, on the rayon pool's threads.

use dircol::eval::CpuEvaluator;
use dircol::problem::Problem;
use dircol::solver::{solve_batch, Settings, Solution};
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let folder = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/zoo");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .expect("benches/zoo")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter(|p| {
            filter
                .as_ref()
                .is_none_or(|f| p.to_string_lossy().contains(f))
        })
        .collect();
    files.sort();
    println!(
        "| problem | start | status | iterations | cost | violation | time | from its answer |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let (mut solved, mut runs) = (0, 0);
    for path in &files {
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let file = match dircol::problem::file::load(path) {
            Ok(f) => f,
            Err(e) => {
                println!("| {name} | | error: {e} | | | | |");
                continue;
            }
        };
        assert_eq!(
            file.settings,
            Settings::default(),
            "{name}: a zoo problem is solved with the default settings"
        );
        for problem in &file.problems {
            for (start, p) in starts(problem) {
                let (solution, seconds) = timed(&p);
                runs += 1;
                solved += usize::from(solution.converged());
                let restart = restarted(&p, &solution);
                println!(
                    "| {name} | {start} | {} | {} | {:.6} | {:.1e} | {} | {restart} |",
                    solution.status.as_str(),
                    solution.iterations,
                    solution.cost,
                    solution.constraint_violation,
                    duration(seconds)
                );
            }
        }
    }
    println!("\n{solved} of {runs} starts converged with the default settings.");
}

/// The straight line, and rest at the start where a goal is pinned (where nothing but the
/// start is pinned the straight line is rest already).
fn starts(problem: &Problem) -> Vec<(&'static str, Problem)> {
    let mut out = vec![("line", problem.clone())];
    let first = problem.pins.iter().map(|p| p.knot).min();
    let last = problem.pins.iter().map(|p| p.knot).max();
    if let (Some(first), Some(last)) = (first, last) {
        if last > first + 1 {
            let nq = problem.nq();
            let line = problem.initial_trajectory();
            let start = &line[first * nq..(first + 1) * nq];
            let rest: Vec<f64> = (0..=problem.horizon).flat_map(|_| start.to_vec()).collect();
            out.push(("rest", problem.clone().with_initial_guess(rest)));
        }
    }
    out
}

/// A converged solve started again at its own answer (which must be recognised at once, issue
/// 16): its status and iterations, and the relative change of the cost where it is above 1e-9.
fn restarted(problem: &Problem, solution: &Solution) -> String {
    if !solution.converged() {
        return String::new();
    }
    let again = dircol::solver::solve(&problem.clone().with_initial_guess(solution.q.clone()));
    let change = (again.cost - solution.cost).abs() / solution.cost.abs().max(1e-300);
    let moved = if change > 1e-9 {
        format!(", cost {change:.0e} off")
    } else {
        String::new()
    };
    format!("{} in {}{moved}", again.status.as_str(), again.iterations)
}

/// The solution and the median wall time of up to three solves (one if the first takes over
/// a second).
fn timed(problem: &Problem) -> (Solution, f64) {
    let settings = Settings::default();
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..3 {
        let start = Instant::now();
        let solution = solve_batch(
            std::slice::from_ref(problem),
            &settings,
            &CpuEvaluator,
            None,
        )
        .pop()
        .expect("one solution");
        times.push(start.elapsed().as_secs_f64());
        last = Some(solution);
        if times[0] > 1.0 {
            break;
        }
    }
    times.sort_by(f64::total_cmp);
    (last.expect("solved once"), times[times.len() / 2])
}

fn duration(seconds: f64) -> String {
    if seconds < 1.0 {
        format!("{:.1} ms", seconds * 1e3)
    } else {
        format!("{seconds:.2} s")
    }
}
