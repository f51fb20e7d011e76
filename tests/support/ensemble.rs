//! Shared by tests/ensemble.rs and tests/ensemble_manifold.rs: model samples, random points of
//! a robust problem, and its damped Gauss-Newton step by the dense coupled solve, to check the
//! Schur step against.

#![allow(dead_code)]

use dircol::ensemble::sampling::Perturbation;
use dircol::ensemble::solve::CoupledState;
use dircol::ensemble::RobustProblem;
use dircol::model::Model;
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// `count` models perturbed by `spread` from `model` (seeded).
pub fn samples(model: &Model, spread: &Perturbation, count: usize, seed: u64) -> Vec<Arc<Model>> {
    spread
        .sample(model, count, seed)
        .unwrap()
        .iter()
        .map(|s| Arc::new(s.apply(model)))
        .collect()
}

/// The largest entrywise difference.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Linearizes `st`, takes the Schur step with damping 0.3, and asserts that it and its
/// predicted decrease are the dense coupled solve's ([`dense_step`]).
pub fn assert_schur_step_is_dense(name: &str, st: &mut CoupledState<'_>, samples: usize) {
    let totals = st.linearize().unwrap();
    let (nx, ndu) = st.dims();
    let mu = 0.3;
    let predicted = st.step(mu).unwrap().unwrap();
    // Damping: μ times the dynamics rows' JᵀJ (σ² |A δx − B δu|²), and the control shift.
    let (dense, step, dense_predicted) = dense_step(st, samples, mu);
    let size = dense.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let err = max_abs_diff(&step, &dense);
    assert!(
        err < 1e-8 * (1.0 + size),
        "{name}: Schur step differs by {err:e} (size {size:e})"
    );
    assert_eq!(step.len(), samples * nx + ndu);
    // The predicted decrease −2 gᵀδ − δᵀ JᵀJ δ of the dense model.
    assert!(
        (predicted - dense_predicted).abs() < 1e-8 * (1.0 + totals.merit.abs()),
        "{name}: predicted {predicted} vs {dense_predicted}"
    );
}

/// The dense solve of the step that [`CoupledState::step`] took with damping `mu` (call it
/// first), from [`CoupledState::dense_system`]: μ times the dynamics rows' JᵀJ
/// (σ² |A δx − B δu|²) and the step's control shift added to JᵀJ. Returns the step (samples'
/// knots, then the controls), the state's own step in the same layout, and the predicted
/// decrease −Σ (Jδ)(2r + Jδ) of the dense model.
pub fn dense_step(st: &CoupledState<'_>, samples: usize, mu: f64) -> (Vec<f64>, Vec<f64>, f64) {
    let (nx, ndu) = st.dims();
    let shift = st.last_shift().to_vec();
    let (j, r) = st.dense_system();
    let cols = j.ncols();
    let mut normal = j.transpose() * &j;
    let m = (j.nrows() - ndu) / samples - nx;
    for s in 0..samples {
        let dynamics = j.subrows(s * (nx + m), nx);
        normal += faer::Scale(mu) * (dynamics.transpose() * dynamics);
    }
    for (i, s) in shift.iter().enumerate() {
        normal[(cols - ndu + i, cols - ndu + i)] += s;
    }
    let rv = Mat::from_fn(r.len(), 1, |i, _| r[i]);
    let g = j.transpose() * &rv;
    let delta = normal.llt(Side::Lower).unwrap().solve(-&g);
    let mut step = Vec::new();
    for s in 0..samples {
        step.extend_from_slice(st.last_step(s).0);
    }
    step.extend_from_slice(st.last_step(0).1);
    let dense: Vec<f64> = (0..cols).map(|i| delta[(i, 0)]).collect();
    let jd = &j * &delta;
    let predicted: f64 = (0..r.len())
        .map(|i| -jd[(i, 0)] * (2.0 * r[i] + jd[(i, 0)]))
        .sum();
    (dense, step, predicted)
}

/// A state of `rp` at a random point (seeded): each knot of each sample from `knot`, controls
/// in ±2, multipliers in ±3.
pub fn random_state<'a>(
    rp: &'a RobustProblem,
    rho: f64,
    seed: u64,
    mut knot: impl FnMut(&mut ChaCha8Rng) -> Vec<f64>,
) -> CoupledState<'a> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = &rp.problem;
    let (nv, t) = (p.model.nv(), p.horizon);
    let qs = (0..rp.models.len())
        .map(|_| (0..=t).flat_map(|_| knot(&mut rng)).collect())
        .collect();
    let u = (0..(t - 1) * p.model.nu())
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    let mut st = CoupledState::from_trajectories(rp, qs, u, rho).unwrap();
    for s in 0..rp.models.len() {
        let lambda: Vec<f64> = (0..(t - 1) * nv)
            .map(|_| rng.random_range(-3.0..3.0))
            .collect();
        st.set_multipliers(s, &lambda);
    }
    st
}
