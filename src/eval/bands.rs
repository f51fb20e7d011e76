//! Gauss-Newton bands and the helpers every evaluator (CPU, GPU host) uses to fill them: the
//! scatter of a knot window into the paired-knot blocks, the identity rows of pinned knots, and
//! the small per-term helpers both assemble the same way.

// The small per-row helpers are `#[inline]`: they sat beside the evaluation loop that calls
// them per knot and row, and a call per row across codegen units would cost it.

// Index loops over rows and columns read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::Layout;
use crate::linalg::BlockTridiagonal;
use crate::problem::Problem;

/// Gauss-Newton bands: `H = JᵀJ` as paired-knot blocks and `g = Jᵀr`, (T+1)·nq long (pinned
/// knots have identity rows and zero gradient).
pub struct Bands {
    /// H, one 2nq × 2nq block per knot pair ([`Layout::pairs`]).
    pub hessian: BlockTridiagonal,
    /// g, (T+1) × nq.
    pub gradient: Vec<f64>,
    /// Cached (q, v, a) Hessians ∇²tau_j of every knot (n × (3n)² each), for Newton steps that
    /// reuse them; empty when they would take more than [`Bands::CURVATURE_CACHE_BYTES`].
    pub curvature: Vec<f64>,
    /// Whether `curvature` holds values from an earlier evaluation.
    pub curvature_valid: bool,
    /// Set by the solver: recompute the cached curvature at this evaluation.
    pub refresh_curvature: bool,
}

impl Bands {
    /// Largest curvature cache per instance.
    pub const CURVATURE_CACHE_BYTES: usize = 256 * 1024;

    /// Zero bands for `layout`, with a curvature cache when it fits
    /// [`Bands::CURVATURE_CACHE_BYTES`].
    pub fn new(layout: &Layout) -> Self {
        let n = layout.nq;
        let len = (layout.horizon - 1) * n * 9 * n * n;
        Self::with_cache(layout, len * 8 <= Self::CURVATURE_CACHE_BYTES)
    }

    /// Bands without a curvature cache, for evaluations that recompute the curvature every
    /// time (SQP steps, speculative trial points): a cache there would only cost memory and
    /// cache misses.
    pub fn without_curvature_cache(layout: &Layout) -> Self {
        Self::with_cache(layout, false)
    }

    fn with_cache(layout: &Layout, cache: bool) -> Self {
        let n = layout.nq;
        let len = (layout.horizon - 1) * n * 9 * n * n;
        Bands {
            hessian: BlockTridiagonal::new(layout.pairs, 2 * layout.nq),
            gradient: vec![0.0; layout.variables()],
            curvature: if cache { vec![0.0; len] } else { Vec::new() },
            curvature_valid: false,
            refresh_curvature: true,
        }
    }
}

/// Adds the window `hw` (`knots` knots from `first`, lower triangle used) and `gw` into the
/// bands.
pub(crate) fn scatter(
    layout: &Layout,
    bands: &mut Bands,
    first: usize,
    knots: usize,
    hw: &[f64],
    gw: &[f64],
) {
    scatter_any(layout.nq, bands, first, knots, hw, gw)
}

/// [`scatter`] for `n = layout.nq`; inlined into the evaluation's sized copies, where the
/// per-knot window's loops then unroll (with run-time sizes the scatter took a tenth of a
/// cart-pole solve).
#[inline(always)]
pub(crate) fn scatter_any(
    n: usize,
    bands: &mut Bands,
    first: usize,
    knots: usize,
    hw: &[f64],
    gw: &[f64],
) {
    let w = knots * n;
    let bs = 2 * n;
    for a in 0..knots {
        let ka = first + a;
        for i in 0..n {
            bands.gradient[ka * n + i] += gw[a * n + i];
        }
        for b in 0..=a {
            let kb = first + b;
            let (pa, pb) = (ka / 2, kb / 2);
            let (oa, ob) = ((ka % 2) * n, (kb % 2) * n);
            let storage = if pa == pb {
                &mut bands.hessian.diagonal_blocks_mut()[pa * bs * bs..(pa + 1) * bs * bs]
            } else {
                &mut bands.hessian.sub_diagonal_blocks_mut()[pb * bs * bs..(pb + 1) * bs * bs]
            };
            for i in 0..n {
                for j in 0..n {
                    let value = hw[(a * n + i) * w + b * n + j];
                    // Column-major block: (row, col) at row + col * bs.
                    storage[(oa + i) + (ob + j) * bs] += value;
                    if pa == pb && a != b {
                        storage[(ob + j) + (oa + i) * bs] += value;
                    }
                }
            }
        }
    }
}

/// ū_{t,k} of the effort term (zero without a reference).
#[inline]
pub(crate) fn control_reference(problem: &Problem, t: usize, k: usize) -> f64 {
    let nu = problem.effort.len();
    problem
        .control_reference
        .as_ref()
        .map_or(0.0, |r| r[(t - 1) * nu + k])
}

/// The larger of two violations, NaN when either is: `f64::max` would drop a NaN and report a
/// non-finite trajectory as feasible.
#[inline]
pub(crate) fn worst(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Pinned knots (and the padding knot) get identity rows and zero gradient, so their step is 0.
pub(crate) fn fix_pinned(layout: &Layout, bands: &mut Bands) {
    let (n, bs) = (layout.nq, 2 * layout.nq);
    let knots = 2 * layout.pairs;
    for k in 0..knots {
        if k <= layout.horizon && !layout.pinned[k] {
            continue;
        }
        let (p, o) = (k / 2, (k % 2) * n);
        if k <= layout.horizon {
            bands.gradient[k * n..(k + 1) * n].fill(0.0);
        }
        let diag = &mut bands.hessian.diagonal_blocks_mut()[p * bs * bs..(p + 1) * bs * bs];
        for i in 0..n {
            for c in 0..bs {
                diag[(o + i) + c * bs] = 0.0;
                diag[c + (o + i) * bs] = 0.0;
            }
            diag[(o + i) + (o + i) * bs] = 1.0;
        }
        // Couplings to the neighbouring pairs: rows of this knot in L_{p−1}, columns in L_p.
        if p > 0 {
            let sub = &mut bands.hessian.sub_diagonal_blocks_mut()[(p - 1) * bs * bs..p * bs * bs];
            for i in 0..n {
                for c in 0..bs {
                    sub[(o + i) + c * bs] = 0.0;
                }
            }
        }
        if p + 1 < layout.pairs {
            let sub = &mut bands.hessian.sub_diagonal_blocks_mut()[p * bs * bs..(p + 1) * bs * bs];
            for i in 0..n {
                for r in 0..bs {
                    sub[r + (o + i) * bs] = 0.0;
                }
            }
        }
    }
}
