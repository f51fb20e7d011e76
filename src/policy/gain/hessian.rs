//! The Lagrangian Hessian of the gains' tail problems on the configuration manifold.

// Index loops over knots and dofs read like the formulas.
#![allow(clippy::needless_range_loop)]

use crate::dynamics::configuration::integrate;
use crate::eval::cpu::{evaluate_instance, Scratch};
use crate::eval::{Bands, Evaluation, Layout, Multipliers};
use crate::problem::Problem;

/// The Hessian of the Lagrangian `½ cost + λᵀc` (λ: `mult`, ρ ≈ 0) with respect to tangent
/// increments, on the manifold, as its lower blocks `H[k][k − d]` (d = 0, 1, 2; n × n row-major,
/// n = nv) for k = 0..=T: forward differences (ε = 1e-7) of the evaluator's gradient at the
/// trajectory retracted along one tangent direction at every fifth knot at once (the gradient
/// at knot k depends on knots k − 2..=k + 2 only), 5·nv + 1 evaluations, symmetrized.
///
/// The evaluator's Newton bands leave out the curvature of the targets on the manifold (the
/// quaternion part of `q ⊖ x*` and of `(q_t ⊖ q_{t−1})/h` is not linear), which moves the gains'
/// rotation columns by about 1 % on the falling cat; the differences have it. Differences of
/// the gradient at retracted points differ from the second derivative of `L(q ⊕ δ)` by a term
/// in the gradient, which vanishes where the gains use it (the free knots, stationary at a
/// solution).
pub(super) fn on_manifold(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    mult: &Multipliers,
    scratch: &mut Scratch,
) -> Vec<f64> {
    const EPS: f64 = 1e-7;
    const COLOURS: usize = 5;
    let model = &*problem.model;
    let (nq, n, t_max) = (model.nq(), model.nv(), layout.horizon);
    let mut bands = Bands::new(layout);
    let mut eval = Evaluation::default();
    let mut gradient = |at: &[f64], out: &mut Vec<f64>| {
        evaluate_instance(
            problem,
            layout,
            at,
            mult,
            Some(&mut bands),
            false,
            &mut eval,
            scratch,
        );
        out.clone_from(&bands.gradient);
    };
    let (mut g0, mut g1) = (Vec::new(), Vec::new());
    gradient(q, &mut g0);
    // full[(k·5 + e)·n² + i·n + j] = ∂g_{k,i}/∂δ_{k+e−2, j}.
    let mut full = vec![0.0; (t_max + 1) * COLOURS * n * n];
    let (mut moved, mut step) = (q.to_vec(), vec![0.0; n]);
    for colour in 0..COLOURS.min(t_max + 1) {
        for j in 0..n {
            moved.copy_from_slice(q);
            step.fill(0.0);
            step[j] = EPS;
            for k in (colour..=t_max).step_by(COLOURS) {
                integrate(model, &mut moved[k * nq..(k + 1) * nq], &step, 1.0);
            }
            gradient(&moved, &mut g1);
            for kp in (colour..=t_max).step_by(COLOURS) {
                for k in kp.saturating_sub(2)..=(kp + 2).min(t_max) {
                    let e = kp + 2 - k;
                    for i in 0..n {
                        full[((k * COLOURS + e) * n + i) * n + j] =
                            (g1[k * n + i] - g0[k * n + i]) / EPS;
                    }
                }
            }
        }
    }
    let mut lower = vec![0.0; (t_max + 1) * 3 * n * n];
    for k in 0..=t_max {
        for d in 0..3.min(k + 1) {
            let kb = k - d;
            for i in 0..n {
                for j in 0..n {
                    let below = full[((k * COLOURS + 2 - d) * n + i) * n + j];
                    let above = full[((kb * COLOURS + 2 + d) * n + j) * n + i];
                    lower[((k * 3 + d) * n + i) * n + j] = 0.5 * (below + above);
                }
            }
        }
    }
    lower
}
