//! The rows that depend on the shared controls alone: effort `sqrt(h R_k) u_{t,k}` and the
//! control bounds (soft penalties, or hard rows of the augmented Lagrangian). Their Jacobian is
//! diagonal in u, so they add to the diagonal of the Schur complement.

use super::coupled::Shape;
use super::state::Totals;
use crate::problem::{ControlBounds, Enforcement};

/// Calls `f(index, g, coef)` for every finite bound row: index 2·i (upper) or 2·i + 1 (lower)
/// of control i, `g = u − hi` or `lo − u` (≤ 0 when met), coef = ∂g/∂u.
pub(crate) fn for_each_bound(
    shape: &Shape,
    b: &ControlBounds,
    u: &[f64],
    mut f: impl FnMut(usize, f64, f64),
) {
    for (i, &ui) in u.iter().enumerate() {
        let k = i % shape.nu();
        if b.upper[k].is_finite() {
            f(2 * i, ui - b.upper[k], 1.0);
        }
        if b.lower[k].is_finite() {
            f(2 * i + 1, b.lower[k] - ui, -1.0);
        }
    }
}

/// Effort and bound terms (they depend on u only). With `lin`, adds their Gauss-Newton diagonal
/// and half-gradient Jᵀr.
pub(crate) fn control_terms(
    shape: &Shape,
    bounds: Option<&ControlBounds>,
    u: &[f64],
    bound_lambda: &[f64],
    rho: f64,
    mut lin: Option<(&mut [f64], &mut [f64])>,
) -> Totals {
    let mut t = Totals {
        finite: true,
        ..Default::default()
    };
    for (i, &ui) in u.iter().enumerate() {
        let w = shape.h * shape.effort[i % shape.nu()];
        t.effort += w * ui * ui;
        if let Some((d, g)) = lin.as_mut() {
            d[i] += w;
            g[i] += w * ui;
        }
    }
    t.merit = t.effort;
    t.cost = t.effort;
    if let Some(b) = bounds {
        for_each_bound(shape, b, u, |idx, g, coef| {
            let i = idx / 2;
            match b.enforcement {
                Enforcement::Hard => {
                    let lambda = bound_lambda[idx];
                    let shifted = (g + lambda / rho).max(0.0);
                    t.merit += rho * shifted * shifted - lambda * lambda / rho;
                    t.violation = t.violation.max(g);
                    if let (Some((d, gr)), true) = (lin.as_mut(), shifted > 0.0) {
                        d[i] += rho;
                        gr[i] += rho * shifted * coef;
                    }
                }
                Enforcement::Soft(w) => {
                    if g > 0.0 {
                        t.merit += w * g * g;
                        t.cost += w * g * g;
                        if let Some((d, gr)) = lin.as_mut() {
                            d[i] += w;
                            gr[i] += w * g * coef;
                        }
                    }
                }
            }
        });
    }
    t
}

/// Σ (Jδ)(2r + Jδ) over the effort and bound rows for the control step `du`.
pub(crate) fn control_model(
    shape: &Shape,
    bounds: Option<&ControlBounds>,
    u: &[f64],
    bound_lambda: &[f64],
    rho: f64,
    du: &[f64],
) -> f64 {
    let mut acc = 0.0;
    for (i, (&ui, &di)) in u.iter().zip(du).enumerate() {
        let w = shape.h * shape.effort[i % shape.nu()];
        acc += w * di * (2.0 * ui + di);
    }
    if let Some(b) = bounds {
        for_each_bound(shape, b, u, |idx, g, coef| {
            let di = coef * du[idx / 2];
            match b.enforcement {
                Enforcement::Hard => {
                    let shifted = (g + bound_lambda[idx] / rho).max(0.0);
                    if shifted > 0.0 {
                        acc += rho * di * (2.0 * shifted + di);
                    }
                }
                Enforcement::Soft(w) => {
                    if g > 0.0 {
                        acc += w * di * (2.0 * g + di);
                    }
                }
            }
        });
    }
    acc
}
