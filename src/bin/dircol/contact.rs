//! `dircol solve` for problem files with a `[contact]` table: contact-invariant optimization
//! ([`dircol::contact`]), one instance per batch entry, solved in parallel.

use crate::solve_args::SolveArgs;
use crate::{filmstrip, CliError};
use dircol::contact::figures::{Figures, Thresholds};
use dircol::contact::file::{self, ContactFile};
use dircol::contact::solve::solve_contact_observed;
use dircol::contact::{ContactProblem, ContactSolution};
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

/// How one instance ended: solved (converged or not), with its figures, or failed without a
/// solution. A failed instance never stops the others.
enum Outcome {
    Solved(Box<(ContactSolution, Figures)>),
    Failed {
        /// RESULT.json's `status`: `failed`, `non_finite`, `invalid` or `panicked`.
        status: &'static str,
        message: String,
    },
}

impl Outcome {
    fn solved(&self) -> Option<(&ContactSolution, &Figures)> {
        match self {
            Outcome::Solved(b) => Some((&b.0, &b.1)),
            Outcome::Failed { .. } => None,
        }
    }
}

/// Solves one instance. A panic is a bug, but it is caught here so that it costs only its own
/// instance (the panic hook has already printed where it happened).
fn solve_one(cp: &ContactProblem) -> Outcome {
    match catch_unwind(AssertUnwindSafe(|| {
        solve_contact_observed(cp, crate::trace::observer())
    })) {
        Ok(Ok(s)) => {
            let f = Figures::of(cp, &s, Thresholds::default());
            Outcome::Solved(Box::new((s, f)))
        }
        Ok(Err(e)) => Outcome::Failed {
            status: e.status(),
            message: e.to_string(),
        },
        Err(payload) => Outcome::Failed {
            status: "panicked",
            message: format!(
                "internal error (please report): {}",
                payload
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic".into())
            ),
        },
    }
}

pub fn run(args: &SolveArgs, text: &str) -> Result<(), CliError> {
    let ContactFile {
        name,
        problems,
        min_advance,
        min_root_height,
    } = file::parse_as(text, &args.problem)?;
    let start = Instant::now();
    let outcomes: Vec<Outcome> = problems.par_iter().map(solve_one).collect();
    let wall = start.elapsed().as_secs_f64();
    if let Some(out) = &args.outputs.out {
        let text = result_json(wall, &problems, &outcomes).to_string();
        crate::output::write_atomic(out, text.as_bytes())?;
    }
    // The figure shows the first instance with a solution.
    let drawn = outcomes
        .iter()
        .enumerate()
        .find_map(|(i, o)| Some((i, o.solved()?)));
    // What the exit status must report, after the files and the summary.
    let mut errors = Vec::new();
    if let Some(fig) = &args.outputs.plot {
        match drawn {
            Some((i, (s, _))) => {
                let title = if i == 0 {
                    name.clone()
                } else {
                    format!("{name} (instance {i})")
                };
                filmstrip::draw(fig, &title, &problems[i], s)?;
            }
            None => errors.push(format!(
                "--plot {}: no instance has a solution to draw; nothing written",
                fig.display()
            )),
        }
    }
    if let Some(page) = &args.html {
        match drawn {
            Some((i, (s, _))) => crate::player::write(page, &name, &problems[i], s)?,
            None => errors.push(format!(
                "--html {}: no instance has a solution to play; nothing written",
                page.display()
            )),
        }
    }
    crate::output::print_stdout(&summary(&name, &problems, &outcomes, wall));
    if let Some(out) = &args.outputs.out {
        say!("  wrote {}", out.display());
    }
    if let (Some(page), Some((i, _))) = (&args.html, drawn) {
        let which = if i == 0 {
            String::new()
        } else {
            format!(" (instance {i}, the first with a solution)")
        };
        say!("  wrote {}{which}", page.display());
    }
    if let (Some(fig), Some((i, _))) = (&args.outputs.plot, drawn) {
        let which = if i == 0 {
            String::new()
        } else {
            format!(" (instance {i}, the first with a solution)")
        };
        say!("  wrote {}{which}", fig.display());
    }
    if args.check {
        let mut misses = Vec::new();
        let required = min_advance.iter().zip(&min_root_height);
        for (i, (o, (adv, height))) in outcomes.iter().zip(required).enumerate() {
            match o {
                Outcome::Solved(b) => {
                    let none = f64::NEG_INFINITY;
                    for m in b.1.misses(adv.unwrap_or(none), height.unwrap_or(none)) {
                        misses.push(format!("instance {i}: {m}"));
                    }
                }
                Outcome::Failed { status, message } => misses.push(format!(
                    "instance {i}: {status} ({message}): no solution to check"
                )),
            }
        }
        if misses.is_empty() {
            say!("  check        all figures met");
        } else {
            errors.push(format!(
                "--check: {} figure(s) missed:\n  {}",
                misses.len(),
                misses.join("\n  ")
            ));
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(CliError(errors.join("\n")))
    }
}

fn summary(name: &str, problems: &[ContactProblem], outcomes: &[Outcome], wall: f64) -> String {
    let n = outcomes.len();
    let mut out = format!(
        "{name}: {n} contact-invariant instance{} on the CPU\n",
        if n == 1 { "" } else { "s" }
    );
    for (i, (p, o)) in problems.iter().zip(outcomes).enumerate() {
        if n > 1 {
            out += &format!("  instance {i}\n");
        }
        let (s, f) = match o {
            Outcome::Solved(b) => (&b.0, &b.1),
            Outcome::Failed { status, message } => {
                out += &format!("  status       {status}: {message}\n");
                continue;
            }
        };
        let stages: Vec<String> = s
            .stages
            .iter()
            .map(|st| format!("{}{}", st.iterations, if st.converged { "" } else { "*" }))
            .collect();
        out += &format!(
            "  cost         {}\n  iterations   {} (per stage {}; * = budget reached)\n",
            cost(s.cost),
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
            "  cone         max(|f_t| − μ f_z, −f_z) = {:.2e} N (the solve's cone uses {:.1}% \
             less friction at worst)\n",
            f.max_cone_violation,
            1e2 * f.cone_friction_loss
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
    let failed: Vec<String> = outcomes
        .iter()
        .enumerate()
        .filter_map(|(i, o)| match o {
            Outcome::Failed { status, .. } => Some(format!("instance {i} ({status})")),
            Outcome::Solved(_) => None,
        })
        .collect();
    if !failed.is_empty() {
        out += &format!(
            "  failed       {} of {n}, without a solution: {}\n",
            failed.len(),
            failed.join(", ")
        );
    }
    out
}

/// A cost for the terminal: fixed point in the usual range, else scientific (a hostile weight
/// of 1e300 would otherwise print 300 digits).
fn cost(c: f64) -> String {
    if c == 0.0 || (1e-3..1e7).contains(&c.abs()) {
        format!("{c:.6}")
    } else {
        format!("{c:.6e}")
    }
}

fn rows(values: &[f64], columns: usize) -> Value {
    Value::Array(values.chunks(columns.max(1)).map(|r| json!(r)).collect())
}

fn column(values: &[f64], stride: usize, k: usize) -> Value {
    json!(values.iter().skip(k).step_by(stride).collect::<Vec<_>>())
}

/// RESULT.json. A failed instance keeps its place in `instances`, with `status`, `message`,
/// `converged: false` and nulls where a solution would be.
fn result_json(wall: f64, problems: &[ContactProblem], outcomes: &[Outcome]) -> Value {
    let instances: Vec<Value> = problems
        .iter()
        .zip(outcomes)
        .map(|(p, o)| match o {
            Outcome::Solved(b) => solved_json(p, &b.0, &b.1),
            Outcome::Failed { status, message } => json!({
                "timestep": p.problem.timestep,
                "q": null,
                "u": null,
                "contacts": null,
                "unexplained_force": null,
                "cost": null,
                "iterations": null,
                "converged": false,
                "status": status,
                "message": message,
                "solve_seconds": null,
                "stages": [],
                "figures": null,
            }),
        })
        .collect();
    json!({"backend": "cpu (contact-invariant)", "wall_seconds": wall, "instances": instances})
}

fn solved_json(p: &ContactProblem, s: &ContactSolution, f: &Figures) -> Value {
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
        "status": s.status().code(),
        "message": null,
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
            "cone_friction_loss": f.cone_friction_loss,
            "min_root_height": f.min_root_height,
            "max_penetration": f.max_penetration,
            "final_root_speed": f.final_root_speed,
            "final_max_angular_speed": f.final_max_angular_speed,
            "schedule": f.schedule,
        },
    })
}
