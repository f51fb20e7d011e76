//! Sums a problem's [`Residual`]s ([`Problem::for_each_residual`]: the targets and the user's
//! residuals) into the cost and the Gauss-Newton bands, for every evaluator.
//!
//! A residual over the window W = (q_f, …, q_{f+k−1}) adds `|r|²` to the cost, `Jᵀr` to the
//! gradient and `JᵀJ` (plus its curvature `Σ r_i ∇²r_i` for Newton steps, where it has one) to
//! the window's blocks of H.

use super::bands::scatter;
use super::{Bands, Layout};
use crate::dynamics::Workspace;
use crate::problem::Problem;
use crate::residual::{Knots, Residual};

/// Buffers for [`add_residuals`], grown to the largest residual seen.
#[derive(Debug, Default)]
pub(crate) struct TermScratch {
    value: Vec<f64>,
    jacobian: Vec<f64>,
    hw: Vec<f64>,
    gw: Vec<f64>,
    nonzero: Vec<usize>,
}

/// Adds every residual of `problem` at the trajectory `q`, returns their cost `Σ |r|²`; with
/// `bands`, adds their gradient and Hessian terms (before the pinned knots are fixed).
pub(crate) fn add_residuals(
    problem: &Problem,
    layout: &Layout,
    q: &[f64],
    ws: &mut Workspace,
    sc: &mut TermScratch,
    mut bands: Option<&mut Bands>,
    second_order: bool,
) -> f64 {
    let mut cost = 0.0;
    problem.for_each_residual(|residual| {
        let window = residual.window();
        // q holds nq numbers a knot, the variables (tangent increments) nv = layout.nq.
        let nq = problem.model.nq();
        let cols = window.first * nq..(window.first + window.knots) * nq;
        let mut at = Knots::unchecked(&problem.model, problem.timestep, window.first, &q[cols], ws);
        match bands.as_deref_mut() {
            None => cost += value(residual, &mut at, sc),
            Some(b) => {
                cost += normal_equations(residual, &mut at, sc, second_order);
                scatter(layout, b, window.first, window.knots, &sc.hw, &sc.gw);
            }
        }
    });
    cost
}

/// `|r|²` of one residual (no Jacobian).
pub(crate) fn value(residual: &dyn Residual, at: &mut Knots<'_>, sc: &mut TermScratch) -> f64 {
    let rows = residual.rows();
    sc.value.resize(rows, 0.0);
    residual.evaluate(at, &mut sc.value, None);
    sc.value.iter().map(|r| r * r).sum()
}

/// One residual's value and Jacobian (rows × width, row-major) into the scratch, for
/// evaluators with their own assembly (the contacts'): `(|r|², r, J)`.
pub(crate) fn value_and_jacobian<'s>(
    residual: &dyn Residual,
    at: &mut Knots<'_>,
    sc: &'s mut TermScratch,
) -> (f64, &'s [f64], &'s [f64]) {
    let rows = residual.rows();
    let width = at.len() * at.model().nv();
    sc.value.resize(rows, 0.0);
    sc.jacobian.resize(rows * width, 0.0);
    residual.evaluate(at, &mut sc.value, Some(&mut sc.jacobian[..rows * width]));
    let cost = sc.value.iter().map(|r| r * r).sum();
    (cost, &sc.value, &sc.jacobian[..rows * width])
}

/// One residual's value, Jacobian and window terms: `sc.hw` (full, width², row-major) holds
/// `JᵀJ` (+ the curvature with `second_order`), `sc.gw` holds `Jᵀr`; returns `|r|²`. Zero
/// Jacobian entries are skipped (a velocity target's row has two nonzeros in 2·nq).
pub(crate) fn normal_equations(
    residual: &dyn Residual,
    at: &mut Knots<'_>,
    sc: &mut TermScratch,
    second_order: bool,
) -> f64 {
    let width = at.len() * at.model().nv();
    let (cost, _, _) = value_and_jacobian(residual, at, sc);
    sc.hw.clear();
    sc.hw.resize(width * width, 0.0);
    sc.gw.clear();
    sc.gw.resize(width, 0.0);
    for (row, &r) in sc.value.iter().enumerate() {
        let jr = &sc.jacobian[row * width..(row + 1) * width];
        sc.nonzero.clear();
        sc.nonzero.extend((0..width).filter(|&i| jr[i] != 0.0));
        for &a in &sc.nonzero {
            sc.gw[a] += jr[a] * r;
            for &b in &sc.nonzero {
                sc.hw[a * width + b] += jr[a] * jr[b];
            }
        }
    }
    if second_order {
        residual.curvature(at, &sc.value, &mut sc.hw);
    }
    cost
}
