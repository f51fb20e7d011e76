//! Newton curvature of the dynamics rows at one knot: the (q, v, a) Hessians of tau's rows and
//! their map to the knot window (q_{t−1}, q_t, q_{t+1}).

// Index loops over rows and columns read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::Scratch;

/// Adds `Pᵀ hqva P` (lower triangle) to `out`, where P maps the knot window
/// (q_{t−1}, q_t, q_{t+1}) to (q, v, a) per coordinate: q = q_t, v = (q_t − q_{t−1})/h,
/// a = (q_{t+1} − 2 q_t + q_{t−1})/h². `hqva` is symmetric, 3n × 3n; `g` is 9n² scratch for
/// `hqva P`.
#[inline(always)]
pub(crate) fn knot_window(hqva: &[f64], n: usize, h: f64, g: &mut [f64], out: &mut [f64]) {
    let w3 = 3 * n;
    let (ih, ih2) = (1.0 / h, 1.0 / (h * h));
    // p[x][k]: coefficient of window knot k in x ∈ (q, v, a).
    let p = [[0.0, 1.0, 0.0], [-ih, ih, 0.0], [ih2, -2.0 * ih2, ih2]];
    for r in 0..w3 {
        let row = &hqva[r * w3..(r + 1) * w3];
        let (hq, hv, ha) = (&row[..n], &row[n..2 * n], &row[2 * n..]);
        let grow = &mut g[r * w3..(r + 1) * w3];
        for j in 0..n {
            grow[j] = p[1][0] * hv[j] + p[2][0] * ha[j];
            grow[n + j] = hq[j] + p[1][1] * hv[j] + p[2][1] * ha[j];
            grow[2 * n + j] = p[2][2] * ha[j];
        }
    }
    for ka in 0..3 {
        for i in 0..n {
            let (gq, gv, ga) = (&g[i * w3..], &g[(n + i) * w3..], &g[(2 * n + i) * w3..]);
            let (cq, cv, ca) = (p[0][ka], p[1][ka], p[2][ka]);
            let orow = &mut out[(ka * n + i) * w3..];
            for c in 0..(ka + 1) * n {
                orow[c] += cq * gq[c] + cv * gv[c] + ca * ga[c];
            }
        }
    }
}

/// The (q, v, a) Hessians of every row of tau at knot t, `out[j]` = ∇²tau_j (3n × 3n,
/// symmetric), from the derivative pass of this evaluation (`s.d` holds knot t's, the pass's
/// perturbed derivatives and (v, v) columns are in the scratch): the second-order term
/// Σ_j W_j ∇²tau_j that Gauss-Newton drops (residual curvature and, for constraint rows, the
/// multiplier term λ̃ᵀ∇²c) is their W-weighted sum, carried to the knot window by
/// [`knot_window`]. The q columns come from forward differences of the analytic blocks Dq, Dv,
/// M in q; the (v, v) block exactly from [`crate::dynamics::velocity_hessian_column`] (tau is
/// quadratic in v); the (q, v) block from the q columns by symmetry; a enters tau linearly, so
/// the a column follows by symmetry too and ∂²/∂a² = 0. Unweighted, so a cache can serve later
/// weights.
#[inline(always)]
pub(super) fn tau_hessians(n: usize, s: &Scratch, t: usize, out: &mut [f64]) {
    let w3 = 3 * n;
    let block = w3 * w3;
    let knots = s.knot_d.len();
    out[..n * block].fill(0.0);
    for k in 0..n {
        if s.ws.translation_only[k] {
            // tau is affine in this dof's q and v: its Hessian columns are zero.
            continue;
        }
        let slot = k * knots + t - 1;
        let vv = &s.knot_vv[slot * n * n..(slot + 1) * n * n];
        for j in 0..n {
            for l in 0..n {
                out[j * block + (n + l) * w3 + n + k] = vv[j * n + l];
            }
        }
        let (d2, eps) = (&s.knot_d2[slot], s.knot_eps[slot]);
        let inverse = 1.0 / eps;
        for j in 0..n {
            // Rows r of the (q, v, a) blocks: ∂tau/∂q, ∂tau/∂v, M, each n wide.
            let blocks = [
                (&d2.dtau_dq, &s.d.dtau_dq),
                (&d2.dtau_dv, &s.d.dtau_dv),
                (&d2.mass_matrix, &s.d.mass_matrix),
            ];
            for (part, (after, before)) in blocks.into_iter().enumerate() {
                let (after, before) = (&after[j * n..(j + 1) * n], &before[j * n..(j + 1) * n]);
                for (c, (x, y)) in after.iter().zip(before).enumerate() {
                    out[j * block + (part * n + c) * w3 + k] = (x - y) * inverse;
                }
            }
        }
    }
    for j in 0..n {
        complete_qva(&mut out[j * block..(j + 1) * block], n);
    }
}

/// Completes a (q, v, a) Hessian (3n × 3n row-major) whose q columns (and (v, v) block) are
/// filled: the (q, q) block made symmetric, and the (q, v) and (q, a) rows from the (v, q) and
/// (a, q) rows of the q columns ((v, a) and (a, a) are zero: a enters tau linearly). Also the
/// GPU host's, on the kernel's columns.
#[inline(always)]
pub(crate) fn complete_qva(h: &mut [f64], n: usize) {
    let w3 = 3 * n;
    for i in 0..n {
        for c in 0..i {
            let m = 0.5 * (h[i * w3 + c] + h[c * w3 + i]);
            h[i * w3 + c] = m;
            h[c * w3 + i] = m;
        }
        for c in n..w3 {
            h[i * w3 + c] = h[c * w3 + i];
        }
    }
}
