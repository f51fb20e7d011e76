//! The lecture's particle (examples/particle.toml) against its analytic optimum.
//!
//! A point mass m in the x-z plane with both axes driven has M = m I and
//! tau_t = m a_t − m g (g = (0, −9.81) in x-z), and every row is actuated, so there is no
//! constraint: the problem is linear least squares in the free knots q_2..q_T. With
//! v_t = (q_t − q_{t−1})/h and a_t = (q_{t+1} − 2 q_t + q_{t−1})/h², the cost is
//!
//! ```text
//!     Σ_{t=0}^{T} w_q |q_t|² + Σ_{t=1}^{T} w_v |v_t|² + h R Σ_{t=1}^{T−1} |m a_t − m g|²
//! ```
//!
//! which separates by axis. This test builds the dense matrix A and vector b of each axis from
//! that formula alone (not from the crate's evaluator), solves the normal equations by a
//! hand-written Cholesky factorization, and compares trajectory, controls and cost.

use dircol::problem::file;

const EXAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/particle.toml");

/// Solves the symmetric positive definite system `a x = b` (a is n × n, row-major).
fn cholesky_solve(mut a: Vec<f64>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for j in 0..n {
        let d = (a[j * n + j] - (0..j).map(|k| a[j * n + k].powi(2)).sum::<f64>()).sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let s: f64 = (0..j).map(|k| a[i * n + k] * a[j * n + k]).sum();
            a[i * n + j] = (a[i * n + j] - s) / d;
        }
    }
    for i in 0..n {
        let s: f64 = (0..i).map(|k| a[i * n + k] * b[k]).sum();
        b[i] = (b[i] - s) / a[i * n + i];
    }
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| a[k * n + i] * b[k]).sum();
        b[i] = (b[i] - s) / a[i * n + i];
    }
    b
}

/// One axis of the particle: start position (pinned at knots 0 and 1) and the gravity
/// component along the axis.
struct Axis {
    start: f64,
    gravity: f64,
}

/// The optimal positions q_0..q_T along one axis, and that axis's cost.
fn optimum(axis: &Axis, t: usize, h: f64, m: f64, wq: f64, wv: f64, r: f64) -> (Vec<f64>, f64) {
    let n = t - 1; // unknowns q_2..q_T
                   // Each residual is Σ_j coeff_j q_j + constant over knots j; known knots fold into b.
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    for k in 0..=t {
        rows.push((vec![(k, wq.sqrt())], 0.0));
    }
    for k in 1..=t {
        let s = wv.sqrt() / h;
        rows.push((vec![(k, s), (k - 1, -s)], 0.0));
    }
    for k in 1..t {
        let s = (h * r).sqrt() * m / (h * h);
        let constant = -(h * r).sqrt() * m * axis.gravity;
        rows.push((vec![(k + 1, s), (k, -2.0 * s), (k - 1, s)], constant));
    }
    let mut a = vec![0.0; rows.len() * n];
    let mut b = vec![0.0; rows.len()];
    for (i, (terms, constant)) in rows.iter().enumerate() {
        b[i] = -constant;
        for &(k, c) in terms {
            if k >= 2 {
                a[i * n + k - 2] += c;
            } else {
                b[i] -= c * axis.start;
            }
        }
    }
    let m_rows = rows.len();
    let mut ata = vec![0.0; n * n];
    let mut atb = vec![0.0; n];
    for i in 0..m_rows {
        for p in 0..n {
            let ap = a[i * n + p];
            if ap == 0.0 {
                continue;
            }
            atb[p] += ap * b[i];
            for q in 0..n {
                ata[p * n + q] += ap * a[i * n + q];
            }
        }
    }
    let y = cholesky_solve(ata, atb);
    let cost: f64 = (0..m_rows)
        .map(|i| {
            let ay: f64 = (0..n).map(|p| a[i * n + p] * y[p]).sum();
            (ay - b[i]).powi(2)
        })
        .sum();
    let mut q = vec![axis.start, axis.start];
    q.extend(y);
    (q, cost)
}

#[test]
fn particle_matches_the_analytic_least_squares_optimum() {
    let problem_file = file::load(EXAMPLE).unwrap();
    let problem = &problem_file.problems[0];
    let solution = dircol::solver::solve(problem);
    assert!(solution.converged(), "{:?}", solution.status);

    // The data of the example file and model, read back.
    let (t, h) = (problem.horizon, problem.timestep);
    let m = problem.model.bodies[0].mass;
    let g = problem.model.gravity;
    let (wq, wv) = (
        problem.configuration_targets[0].weights[0],
        problem.velocity_targets[0].weights[0],
    );
    let r = problem.effort[0];
    assert_eq!(problem.configuration_targets.len(), t + 1);
    assert_eq!(problem.velocity_targets.len(), t);
    let start = &problem.pins[0].q;
    let axes = [
        Axis {
            start: start[0],
            gravity: g.x,
        },
        Axis {
            start: start[1],
            gravity: g.z,
        },
    ];

    let mut total = 0.0;
    for (i, axis) in axes.iter().enumerate() {
        let (q, cost) = optimum(axis, t, h, m, wq, wv, r);
        total += cost;
        for (k, expected) in q.iter().enumerate() {
            let got = solution.q[k * 2 + i];
            assert!(
                (got - expected).abs() < 1e-6,
                "axis {i} knot {k}: {got} vs {expected}"
            );
        }
        for k in 1..t {
            let u = m * ((q[k + 1] - 2.0 * q[k] + q[k - 1]) / (h * h) - axis.gravity);
            let got = solution.u[(k - 1) * 2 + i];
            assert!(
                (got - u).abs() < 1e-6,
                "axis {i} u at knot {k}: {got} vs {u}"
            );
        }
    }
    assert!(
        (solution.cost - total).abs() < 1e-6 * total,
        "cost {} vs {total}",
        solution.cost
    );

    // The states go to 0 and the controls become gravity compensation, u → (0, m g).
    let k = 80;
    assert!(solution.q[k * 2].abs() < 0.01 && solution.q[k * 2 + 1].abs() < 0.01);
    let u = &solution.u[(k - 1) * 2..k * 2];
    assert!(u[0].abs() < 0.1, "u_x = {}", u[0]);
    assert!((u[1] - m * 9.81).abs() < 0.1, "u_z = {}", u[1]);
}
