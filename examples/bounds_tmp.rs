use dircol::problem::{ControlBounds, Enforcement, Problem};
use std::f64::consts::PI;
fn main() {
    let m = std::sync::Arc::new(
        dircol::model::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/cartpole.xml")).unwrap(),
    );
    let t = 100;
    let mut p = Problem::new(m, t)
        .with_timestep(0.02)
        .with_pin(0, vec![0.0, 0.0])
        .with_pin(1, vec![0.0, 0.0])
        .with_pin(t - 1, vec![0.0, PI])
        .with_pin(t, vec![0.0, PI]);
    if std::env::var_os("SOFT").is_some() {
        p = p.with_dynamics(Enforcement::Soft(
            std::env::var("W")
                .map(|w| w.parse().unwrap())
                .unwrap_or(1e3),
        ));
    } else {
        p = p.with_control_bounds(Some(ControlBounds {
            lower: vec![-12.0],
            upper: vec![12.0],
            enforcement: Enforcement::Hard,
        }));
    }
    let mut set = dircol::solver::Settings::default();
    set.second_order = std::env::var_os("GN").is_none();
    if let Ok(b) = std::env::var("BOUND") {
        let b: f64 = b.parse().unwrap();
        p.control_bounds.as_mut().unwrap().lower[0] = -b;
        p.control_bounds.as_mut().unwrap().upper[0] = b;
    }
    let s = dircol::solver::solve_batch(
        std::slice::from_ref(&p),
        &set,
        &dircol::eval::CpuEvaluator,
        None,
    )
    .pop()
    .unwrap();
    let hinge = (0..s.tau.len() / 2)
        .map(|t| s.tau[2 * t + 1].abs())
        .fold(0.0f64, f64::max);
    let umax = s.u.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    println!("max hinge {hinge:.3} max u {umax:.3}");
    println!(
        "{} cost {} viol {:e} it {} outer {}",
        s.status.as_str(),
        s.cost,
        s.constraint_violation,
        s.iterations,
        s.outer_iterations
    );
}
