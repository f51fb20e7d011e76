//! `dircol solve` for problem files with a `[contact]` table: contact-invariant optimization
//! ([`dircol::contact`]), one instance per batch entry, solved in parallel.

use crate::solve::SolveArgs;
use crate::{filmstrip, CliError};
use dircol::contact::figures::{Figures, Thresholds};
use dircol::contact::file::{self, ContactFile};
use dircol::contact::{solve_contact, ContactProblem, ContactSolution};
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::time::Instant;

pub fn run(args: &SolveArgs, text: &str) -> Result<(), CliError> {
    let ContactFile {
        name,
        problems,
        min_advance,
    } = file::parse_as(text, &args.problem)?;
    let start = Instant::now();
    let results: Vec<_> = problems.par_iter().map(solve_contact).collect();
    let wall = start.elapsed().as_secs_f64();
    let mut solutions = Vec::with_capacity(results.len());
    for (i, r) in results.into_iter().enumerate() {
        solutions.push(r.map_err(|e| CliError(format!("instance {i}: {e}")))?);
    }
    let figures: Vec<Figures> = problems
        .iter()
        .zip(&solutions)
        .map(|(p, s)| Figures::of(p, s, Thresholds::default()))
        .collect();
    if let Some(out) = &args.out {
        let text = result_json(wall, &problems, &solutions, &figures).to_string();
        crate::output::write_atomic(out, text.as_bytes())?;
    }
    if let Some(fig) = &args.plot {
        filmstrip::draw(fig, &name, &problems[0], &solutions[0])?;
    }
    crate::output::print_stdout(&summary(&name, &problems, &solutions, &figures, wall));
    for path in [&args.out, &args.plot].into_iter().flatten() {
        say!("  wrote {}", path.display());
    }
    if args.check {
        let mut misses = Vec::new();
        for (i, (f, adv)) in figures.iter().zip(&min_advance).enumerate() {
            for m in f.misses(adv.unwrap_or(f64::NEG_INFINITY)) {
                misses.push(format!("instance {i}: {m}"));
            }
        }
        if !misses.is_empty() {
            return Err(CliError(format!(
                "--check: {} figure(s) missed:\n  {}",
                misses.len(),
                misses.join("\n  ")
            )));
        }
        say!("  check        all figures met");
    }
    Ok(())
}

fn summary(
    name: &str,
    problems: &[ContactProblem],
    solutions: &[ContactSolution],
    figures: &[Figures],
    wall: f64,
) -> String {
    let n = solutions.len();
    let mut out = format!(
        "{name}: {n} contact-invariant instance{} on the CPU\n",
        if n == 1 { "" } else { "s" }
    );
    for (i, ((p, s), f)) in problems.iter().zip(solutions).zip(figures).enumerate() {
        if n > 1 {
            out += &format!("  instance {i}\n");
        }
        let stages: Vec<String> = s
            .stages
            .iter()
            .map(|st| format!("{}{}", st.iterations, if st.converged { "" } else { "*" }))
            .collect();
        out += &format!(
            "  cost         {:.6}\n  iterations   {} (per stage {}; * = budget reached)\n",
            s.cost,
            s.iterations,
            stages.join(" + ")
        );
        out += &format!("  solve time   {:.2} s\n", s.seconds);
        out += &format!("  advance      {:.4} m\n", f.advance);
        out += &format!(
            "  unexplained  max {:.3} N = {:.3}% of body weight ({:.1} N)\n",
            f.max_unexplained,
            100.0 * f.max_unexplained / f.body_weight,
            f.body_weight
        );
        out += &format!(
            "  inactive     max |f| {:.3} N where c < 0.1\n",
            f.max_inactive_force
        );
        out += &format!(
            "  loaded sites max distance {:.2} mm, max slip {:.2} cm/s (|f| > 5 N)\n",
            1e3 * f.max_loaded_distance,
            1e2 * f.max_loaded_slip
        );
        out += &format!(
            "  cone         max(|f_x| − μ f_z, −f_z) = {:.2e} N\n",
            f.max_cone_violation
        );
        out += &format!(
            "  torso        origin min height {:.3} m; deepest site below ground {:.2} mm\n",
            f.min_root_height,
            1e3 * f.max_penetration
        );
        out += &format!(
            "  final speed  torso {:.4} m/s, max hinge {:.4} rad/s (last knot)\n",
            f.final_root_speed, f.final_max_angular_speed
        );
        out += "  schedule     (# = carries > 5 N, knots 1..T−1)\n";
        for (k, &site) in p.contact.sites.iter().enumerate() {
            out += &format!(
                "    {:<8} {}\n",
                p.problem.model.sites[site].name, f.schedule[k]
            );
        }
    }
    out += &format!("  wall time    {:.2} s\n", wall);
    out
}

fn rows(values: &[f64], columns: usize) -> Value {
    Value::Array(values.chunks(columns.max(1)).map(|r| json!(r)).collect())
}

fn column(values: &[f64], stride: usize, k: usize) -> Value {
    json!(values.iter().skip(k).step_by(stride).collect::<Vec<_>>())
}

fn result_json(
    wall: f64,
    problems: &[ContactProblem],
    solutions: &[ContactSolution],
    figures: &[Figures],
) -> Value {
    let instances: Vec<Value> = problems
        .iter()
        .zip(solutions)
        .zip(figures)
        .map(|((p, s), f)| {
            let kk = p.contact.sites.len();
            let mut contacts = Map::new();
            for (k, &site) in p.contact.sites.iter().enumerate() {
                let force: Vec<Value> = s
                    .force
                    .chunks(3)
                    .skip(k)
                    .step_by(kk)
                    .map(|f| json!(f))
                    .collect();
                contacts.insert(
                    p.problem.model.sites[site].name.clone(),
                    json!({
                        "activity": column(&s.activity, kk, k),
                        "force": force,
                        "distance": column(&s.distance, kk, k),
                        "slip": column(&s.slip, kk, k),
                    }),
                );
            }
            json!({
                "timestep": p.problem.timestep,
                "q": rows(&s.q, p.problem.nq()),
                "u": rows(&s.u, p.problem.model.nu()),
                "contacts": contacts,
                "unexplained_force": s.unexplained,
                "cost": s.cost,
                "iterations": s.iterations,
                "converged": s.converged(),
                "status": if s.converged() { "converged" } else { "iteration budget reached" },
                "solve_seconds": s.seconds,
                "stages": s.stages.iter().map(|st| json!({
                    "iterations": st.iterations, "cost": st.cost, "converged": st.converged,
                })).collect::<Vec<_>>(),
                "figures": {
                    "advance": f.advance,
                    "body_weight": f.body_weight,
                    "max_unexplained_force": f.max_unexplained,
                    "max_inactive_force": f.max_inactive_force,
                    "max_loaded_distance": f.max_loaded_distance,
                    "max_loaded_slip": f.max_loaded_slip,
                    "max_cone_violation": f.max_cone_violation,
                    "min_root_height": f.min_root_height,
                    "max_penetration": f.max_penetration,
                    "final_root_speed": f.final_root_speed,
                    "final_max_angular_speed": f.final_max_angular_speed,
                    "schedule": f.schedule,
                },
            })
        })
        .collect();
    json!({"backend": "cpu (contact-invariant)", "wall_seconds": wall, "instances": instances})
}
