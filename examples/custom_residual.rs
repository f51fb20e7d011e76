//! A residual defined outside the crate: keep the seven-joint arm's hand at least 5 cm from a
//! sphere while it reaches, solved for a batch of obstacle positions.
//!
//! The reach is `examples/arm7_reach.toml` built in code. The obstacle term is a smooth
//! one-sided residual at every knot,
//!
//! ```text
//!     d(q_t) = |p_hand(q_t) − c| − R               clearance to the sphere's surface
//!     r_t    = √w · s · softplus((m − d) / s)      m = 5 cm margin, s = 2 mm smoothing
//! ```
//!
//! which is ≈ 0 with the hand well clear and grows linearly (slope √w) inside the margin; its
//! Jacobian is `−√w σ((m − d)/s) (p − c)ᵀ/|p − c| · J_hand`.
//!
//! The spheres sit on the hand's path of the free reach (solved first), so the hand must go
//! around each. Run with `cargo run --release --example custom_residual`. The last line
//! printed is JSON:
//! `{"converged": …, "cost": …, "custom_residual_norm": …, …}` for the first obstacle (the
//! norm of the obstacle residuals stacked over the knots, at the solution).

use dircol::model::{self, Model};
use dircol::problem::Problem;
use dircol::residual::{Knots, Residual, Window};
use dircol::solver::{solve_batch, Settings};
use std::sync::Arc;

/// Clearance margin m (m).
const MARGIN: f64 = 0.05;
/// Smoothing length s of the one-sided residual (m).
const SMOOTHING: f64 = 0.002;
/// Weight w of the obstacle term.
const WEIGHT: f64 = 1e6;

/// The obstacle term at one knot.
#[derive(Debug, Clone)]
struct SphereClearance {
    knot: usize,
    site: usize,
    centre: [f64; 3],
    radius: f64,
}

impl SphereClearance {
    /// (|p − c| − R, (p − c)/|p − c|) at the window's knot.
    fn clearance(&self, at: &mut Knots<'_>) -> (f64, [f64; 3]) {
        let p = at.site_position(0, self.site);
        let e = [0, 1, 2].map(|i| p[i] - self.centre[i]);
        let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        (norm - self.radius, e.map(|x| x / norm))
    }
}

/// softplus(x) = ln(1 + eˣ), without overflow.
fn softplus(x: f64) -> f64 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

impl Residual for SphereClearance {
    fn name(&self) -> &str {
        "sphere clearance"
    }

    fn window(&self) -> Window {
        Window::knot(self.knot)
    }

    fn rows(&self) -> usize {
        1
    }

    fn check(&self, model: &Model) -> Result<(), String> {
        if self.site >= model.sites.len() {
            return Err(format!("no site {}", self.site));
        }
        Ok(())
    }

    fn evaluate(&self, at: &mut Knots<'_>, value: &mut [f64], jacobian: Option<&mut [f64]>) {
        let (d, direction) = self.clearance(at);
        let x = (MARGIN - d) / SMOOTHING;
        value[0] = WEIGHT.sqrt() * SMOOTHING * softplus(x);
        if let Some(jac) = jacobian {
            let nv = at.model().nv();
            let mut hand = vec![0.0; 3 * nv];
            at.site_jacobian(0, self.site, &mut hand);
            let slope = -WEIGHT.sqrt() * sigmoid(x);
            for (k, out) in jac.iter_mut().enumerate() {
                *out = slope * (0..3).map(|r| direction[r] * hand[r * nv + k]).sum::<f64>();
            }
        }
    }
}

/// The reach of `examples/arm7_reach.toml`: from rest straight up to the hand at `goal`, at
/// rest, in 1 s, with light effort and a light velocity cost at every knot.
fn reach(model: Arc<Model>, hand: usize, goal: [f64; 3]) -> Problem {
    let (t, nq) = (100, model.nq());
    let zeros = vec![0.0; nq];
    let mut problem = Problem::new(model, t)
        .with_timestep(0.01)
        .with_effort(vec![0.01; nq])
        .with_pin(0, zeros.clone())
        .with_pin(1, zeros.clone())
        .with_site_target(t, hand, goal, 1e4)
        .with_velocity_target(t, zeros.clone(), vec![100.0; nq]);
    for knot in 1..=t {
        problem = problem.with_velocity_target(knot, zeros.clone(), vec![0.1; nq]);
    }
    problem
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/arm7.xml");
    let model: Arc<Model> = Arc::new(model::load(path)?);
    let hand = model
        .site_index("hand")
        .ok_or("arm7.xml has no site 'hand'")?;
    let goal = [0.55, 0.4, 0.6];
    let base = reach(model.clone(), hand, goal);
    // The free reach first; then spheres of 8 cm radius centred on its hand path at 35 %, 50 %
    // and 65 % of the way, so that the hand must go around each.
    let free = dircol::solver::solve(&base);
    let mut ws = dircol::dynamics::Workspace::new(&model);
    let spheres: Vec<SphereClearance> = [35, 50, 65]
        .iter()
        .map(|&knot| {
            let q = &free.q[knot * model.nq()..(knot + 1) * model.nq()];
            let mut at = Knots::new(&model, base.timestep, knot, q, &mut ws)?;
            Ok(SphereClearance {
                knot: 0,
                site: hand,
                centre: at.site_position(0, hand),
                radius: 0.08,
            })
        })
        .collect::<Result<_, dircol::residual::ResidualError>>()?;
    println!(
        "free reach: {} in {} iterations, cost {:.6}",
        free.status.as_str(),
        free.iterations,
        free.cost
    );
    let problems: Vec<Problem> = spheres
        .iter()
        .map(|sphere| {
            (1..=base.horizon).fold(base.clone(), |p, knot| {
                p.with_residual(SphereClearance {
                    knot,
                    ..sphere.clone()
                })
            })
        })
        .collect();
    let solutions = solve_batch(
        &problems,
        &Settings::default(),
        &dircol::eval::CpuEvaluator,
        None,
    );

    let mut report = Vec::new();
    for (i, (problem, solution)) in problems.iter().zip(&solutions).enumerate() {
        // The obstacle residuals and the clearance at the solution.
        let (mut norm2, mut closest) = (0.0, f64::INFINITY);
        let mut ws = dircol::dynamics::Workspace::new(&model);
        for residual in &problem.residuals {
            let knot = residual.window().first;
            let q = &solution.q[knot * model.nq()..(knot + 1) * model.nq()];
            let mut at = Knots::new(&model, problem.timestep, knot, q, &mut ws)?;
            let mut r = [0.0];
            residual.evaluate(&mut at, &mut r, None);
            norm2 += r[0] * r[0];
            closest = closest.min(spheres[i].clearance(&mut at).0);
        }
        println!(
            "sphere {i} at {:.3?}: {} in {} iterations, cost {:.6}, closest approach {:.1} mm \
             from its surface",
            spheres[i].centre,
            solution.status.as_str(),
            solution.iterations,
            solution.cost,
            closest * 1e3
        );
        report.push((solution.converged(), solution.cost, norm2.sqrt(), closest));
    }
    let (_, cost, norm, closest) = report[0];
    println!(
        "{{\"converged\": {}, \"cost\": {cost}, \"custom_residual_norm\": {norm}, \
         \"closest_approach_m\": {closest}, \"instances\": {}}}",
        report.iter().all(|r| r.0),
        report.len()
    );
    Ok(())
}
