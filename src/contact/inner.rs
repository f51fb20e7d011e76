//! The inner solve of contact-invariant optimization: controls and contact forces that best
//! explain one knot's inverse dynamics, and the derivative of what is left over.
//!
//! At knot t, with tau = ID(q_t, v_t, a_t) (gravity included), find the controls u and the
//! contact forces f_k of the sites k,
//!
//! ```text
//!     min_{u, f}  |tau − B u − Σ_k J_kᵀ f_k|² + Σ_k w(c_k) |f_k|² + Σ_a R_a u_a²
//!     subject to  f_k in the friction cone of site k
//! ```
//!
//! (w(c) = w_on e^{κ(1−c)}, see [`super::eval::force_weight`]; Mordatch, Todorov & Popović, "Discovery of complex behaviors through contact-invariant
//! optimization", SIGGRAPH 2012, §4.2). Forces are planar (x, z); the 2-D cone
//! `|f_x| ≤ μ f_z` is exactly the set of non-negative combinations of its two edges
//! `(μ, 1)` and `(−μ, 1)`, so `f_k = α_k1 (μ, 1) + α_k2 (−μ, 1)` with α ≥ 0 and the problem is a
//! bound-constrained linear least-squares problem in z = (u, α):
//!
//! ```text
//!     min_z |b − A z|²,  α ≥ 0,    b = [tau; 0; 0],
//!     A = [ B        Jᵀ E      ]      rows: generalized forces (nv)
//!         [ 0     −√w(c) E     ]            force regularization (2 per site)
//!         [ −√R      0         ]            effort (nu)
//! ```
//!
//! solved exactly by the Lawson–Hanson active-set method (Lawson & Hanson, *Solving Least
//! Squares Problems*, 1974, ch. 23), with u always free. The residual `ρ = b − A z*` is what
//! the outer optimization sees: its first nv rows are the unexplained generalized force.
//!
//! # Derivatives: implicit differentiation
//!
//! With the active set F of the solution held fixed (free u and free α), `z_F* = N⁻¹ A_Fᵀ b`,
//! `N = A_Fᵀ A_F`. Differentiating the normal equations `A_Fᵀ (b − A_F z_F) = 0` gives
//!
//! ```text
//!     dρ* = G − A_F N⁻¹ (A_Fᵀ G + dA_Fᵀ ρ),    G = ∂ρ/∂x at fixed z = db − dA z*
//! ```
//!
//! the exact Jacobian of ρ*(x) wherever the active set is locally constant (everywhere except on
//! the measure-zero set where a force enters or leaves the cone's edge). We use it rather than
//! the envelope argument (Kaufman's variable-projection approximation, which drops the
//! `dA_Fᵀ ρ` term) because it costs one extra small solve per knot and makes the Gauss-Newton
//! model exact to first order even where ρ is large (early stages with weak physics); both give
//! the same gradient, `dρ*ᵀ ρ = Gᵀ ρ`, since `A_Fᵀ ρ = 0` and `N⁻¹` is symmetric — the envelope
//! theorem — which `tests/contact.rs` checks along with the Jacobian itself against finite
//! differences.

use crate::linalg::dense::{cholesky_in_place, cholesky_solve, projected_jacobian};

/// Why the inner solve failed: a NaN or infinity in its matrix or right-hand side (from the
/// knot's accelerations, Jacobians or weights), or a normal matrix that is singular, which only
/// degenerate input (a zero effort weight, zero friction) or round-off at extreme scales makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum InnerError {
    /// The normal matrix of the inner problem is singular.
    #[error("the inner least-squares problem is singular")]
    Singular,
    /// A NaN or infinite input or intermediate.
    #[error(
        "the inner least-squares problem is not finite (a NaN or infinite joint force, \
         acceleration or weight)"
    )]
    NonFinite,
}

/// The least ratio of a pivot of a warm start's Cholesky factor to its column's norm: below it,
/// the warm set's columns count as dependent ([`bounded_least_squares_from`]).
const WARM_INDEPENDENCE: f64 = 1e-6;

/// The solution of `min |b − A z|², z_i ≥ 0 for i ≥ n_free` (A row-major, `m × n`).
#[derive(Clone, Debug)]
pub struct BoundedSolution {
    /// The minimizer, length n.
    pub z: Vec<f64>,
    /// Whether each variable is free (not held at its bound) in the final active set.
    pub free: Vec<bool>,
    /// `ρ = b − A z`.
    pub residual: Vec<f64>,
}

/// Lawson–Hanson active-set solution of a bound-constrained linear least-squares problem whose
/// first `n_free` variables are unconstrained and the rest non-negative. `A` must have full
/// column rank (the regularization rows make it so here).
pub fn bounded_least_squares(
    a: &[f64],
    b: &[f64],
    m: usize,
    n: usize,
    n_free: usize,
) -> Result<BoundedSolution, InnerError> {
    bounded_least_squares_from(a, b, m, n, n_free, None)
}

/// [`bounded_least_squares`] started from the free set `start` (e.g. the last solution's at
/// this knot, which the outer iterations mostly leave unchanged; ignored unless it has n
/// entries): where the minimizer over that set is feasible (its constrained entries positive)
/// and its columns are well independent (every pivot of its Cholesky factor above 1e-6 of its
/// column's norm, so a set of dependent edges is not taken), Lawson–Hanson continues from it,
/// and one factorization often proves it optimal; otherwise it starts cold, from z = 0. Where A
/// has full column rank the minimizer is the same either way; where it does not (more pyramid
/// edges than a site's three directions), the residual ρ is, and z and `free` may differ.
pub fn bounded_least_squares_from(
    a: &[f64],
    b: &[f64],
    m: usize,
    n: usize,
    n_free: usize,
    start: Option<&[bool]>,
) -> Result<BoundedSolution, InnerError> {
    // The problem is min ½ zᵀHz − gᵀz with H = AᵀA, g = Aᵀb. H is never formed whole: each
    // free set's block comes from A's rows (m k² for k free entries), and the multipliers of
    // the bound entries are Aᵀρ at the current residual ρ = b − A z (m n).
    if a[..m * n].iter().chain(&b[..m]).any(|x| !x.is_finite()) {
        return Err(InnerError::NonFinite);
    }
    let (mut g, mut diagonal) = (vec![0.0; n], vec![0.0; n]);
    for r in 0..m {
        for (i, &x) in a[r * n..(r + 1) * n].iter().enumerate() {
            if x != 0.0 {
                g[i] += x * b[r];
                diagonal[i] += x * x;
            }
        }
    }
    if g.iter().chain(&diagonal).any(|x| !x.is_finite()) {
        return Err(InnerError::NonFinite);
    }
    let scale = diagonal.iter().fold(0.0_f64, |s, &x| s.max(x)).max(1e-300);
    let gscale = g.iter().fold(0.0_f64, |s, x| s.max(x.abs())).max(1e-300);
    let tol = 1e-13 * gscale.max(scale);
    let mut free: Vec<bool> = (0..n).map(|i| i < n_free).collect();
    let mut z = vec![0.0; n];
    // Solution of the unconstrained problem restricted to the free set: H_FF from the rows'
    // free nonzeros.
    let mut position = vec![usize::MAX; n];
    let mut nonzero: Vec<(usize, f64)> = Vec::with_capacity(n);
    // Also returns the least ratio of a pivot of the factor to its column's norm (1 for an
    // empty set): near 0 where the free columns are nearly dependent.
    let mut solve_free = |free: &[bool]| -> Result<(Vec<f64>, f64), InnerError> {
        let idx: Vec<usize> = (0..n).filter(|&i| free[i]).collect();
        let k = idx.len();
        let mut s = vec![0.0; n];
        if k == 0 {
            return Ok((s, 1.0));
        }
        for (p, &i) in idx.iter().enumerate() {
            position[i] = p;
        }
        let mut hf = vec![0.0; k * k];
        for r in 0..m {
            let row = &a[r * n..(r + 1) * n];
            nonzero.clear();
            nonzero.extend(
                idx.iter()
                    .filter(|&&i| row[i] != 0.0)
                    .map(|&i| (position[i], row[i])),
            );
            for (u, &(p, x)) in nonzero.iter().enumerate() {
                for &(q, y) in &nonzero[..u] {
                    hf[p * k + q] += x * y;
                    hf[q * k + p] += x * y;
                }
                hf[p * k + p] += x * x;
            }
        }
        let mut rhs: Vec<f64> = idx.iter().map(|&i| g[i]).collect();
        cholesky_in_place(&mut hf, k).map_err(|_| InnerError::Singular)?;
        cholesky_solve(&hf, k, &mut rhs);
        for (p, &i) in idx.iter().enumerate() {
            s[i] = rhs[p];
        }
        let independence = idx
            .iter()
            .enumerate()
            .map(|(p, &i)| hf[p * k + p] / diagonal[i].sqrt())
            .fold(1.0_f64, f64::min);
        Ok((s, independence))
    };
    let residual_at = |z: &[f64]| -> Vec<f64> {
        (0..m)
            .map(|r| b[r] - (0..n).map(|i| a[r * n + i] * z[i]).sum::<f64>())
            .collect()
    };
    let warm = match start.filter(|s| s.len() == n) {
        Some(start) => {
            let set: Vec<bool> = (0..n).map(|i| i < n_free || start[i]).collect();
            // A singular or nearly dependent warm set (e.g. from a regularized solve, where
            // more edges than directions may be free) just starts cold.
            solve_free(&set)
                .ok()
                .filter(|&(ref s, independence)| {
                    independence > WARM_INDEPENDENCE && (n_free..n).all(|i| !set[i] || s[i] > 0.0)
                })
                .map(|(s, _)| (set, s))
        }
        None => None,
    };
    match warm {
        Some((set, s)) => (free, z) = (set, s),
        None => z.copy_from_slice(&solve_free(&free)?.0),
    }
    // Each outer pass frees one variable; each inner pass fixes at least one. 3n passes bound
    // the work against cycling from round-off.
    for _ in 0..3 * n + 3 {
        // w = g − H z = Aᵀρ: the negative gradient; a bound variable with w_j > 0 wants to
        // move up.
        let rho = residual_at(&z);
        let mut best = None;
        let mut best_w = tol;
        for j in n_free..n {
            if free[j] {
                continue;
            }
            let w: f64 = (0..m).map(|r| a[r * n + j] * rho[r]).sum();
            if w > best_w {
                best_w = w;
                best = Some(j);
            }
        }
        let Some(j) = best else { break };
        free[j] = true;
        for _ in 0..n + 1 {
            let (s, _) = solve_free(&free)?;
            let blocking = (n_free..n).filter(|&i| free[i] && s[i] <= 0.0);
            let mut step = 1.0_f64;
            let mut any = false;
            for i in blocking {
                any = true;
                let denom = z[i] - s[i];
                let t = if denom > 0.0 { z[i] / denom } else { 0.0 };
                step = step.min(t);
            }
            if !any {
                z = s;
                break;
            }
            for i in 0..n {
                z[i] += step * (s[i] - z[i]);
            }
            for i in n_free..n {
                if free[i] && z[i] <= 1e-14 * (1.0 + z[i].abs()) {
                    free[i] = false;
                    z[i] = 0.0;
                }
            }
        }
    }
    for i in n_free..n {
        if z[i] < 0.0 {
            z[i] = 0.0;
            free[i] = false;
        }
    }
    let residual = residual_at(&z);
    Ok(BoundedSolution { z, free, residual })
}

/// The exact Jacobian of ρ*(x) with the active set of `sol` held fixed (see the module docs):
/// `dρ* = G − A_F N⁻¹ (A_Fᵀ G + D)` with `G = ∂ρ/∂x` at fixed z (`m × nx`, row-major) and
/// `D = dA_Fᵀ ρ` given for all n variables (`n × nx`, row-major; rows of bound variables are
/// ignored). Returns `m × nx`, row-major.
pub fn residual_jacobian(
    a: &[f64],
    m: usize,
    n: usize,
    sol: &BoundedSolution,
    g: &[f64],
    d: &[f64],
    nx: usize,
) -> Result<Vec<f64>, InnerError> {
    projected_jacobian(a, m, n, &sol.free, &[], g, d, nx).map_err(|_| InnerError::Singular)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounded_least_squares_meets_the_kkt_conditions() {
        // 5 × 4, first variable free; the unconstrained optimum has negative entries.
        let a = [
            1.0, 0.5, -0.3, 0.2, //
            0.0, 1.0, 0.4, -0.7, //
            0.3, -0.2, 1.0, 0.1, //
            0.1, 0.2, 0.3, 1.0, //
            0.5, 0.5, 0.5, 0.5,
        ];
        let b = [1.0, -2.0, 0.5, -1.0, 0.3];
        let sol = bounded_least_squares(&a, &b, 5, 4, 1).unwrap();
        // Gradient of ½|b − Az|²: −Aᵀρ; zero on free variables, ≥ 0 on bound ones.
        for i in 0..4 {
            let grad: f64 = -(0..5).map(|r| a[r * 4 + i] * sol.residual[r]).sum::<f64>();
            if sol.free[i] {
                assert!(grad.abs() < 1e-12, "free {i}: {grad}");
            } else {
                assert_eq!(sol.z[i], 0.0);
                assert!(grad >= -1e-12, "bound {i}: {grad}");
            }
            if i >= 1 {
                assert!(sol.z[i] >= 0.0);
            }
        }
        assert!(
            sol.free.iter().skip(1).any(|f| !f),
            "some bound must be active"
        );
    }

    /// Warm starts from the right free set, from wrong ones (infeasible there, or missing
    /// entries) and from one of the wrong length all end at the cold start's minimizer.
    #[test]
    fn warm_starts_reach_the_cold_minimizer() {
        let (m, n) = (9, 6);
        let mut state = 7_u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..50 {
            let a: Vec<f64> = (0..m * n).map(|_| next()).collect();
            let b: Vec<f64> = (0..m).map(|_| 3.0 * next()).collect();
            let cold = bounded_least_squares(&a, &b, m, n, 1).unwrap();
            let mut starts = vec![
                cold.free.clone(),
                vec![true; n],
                vec![false; n],
                vec![true; 2],
            ];
            starts.push(cold.free.iter().map(|f| !f).collect());
            for start in &starts {
                let warm = bounded_least_squares_from(&a, &b, m, n, 1, Some(start)).unwrap();
                for (x, y) in warm.z.iter().zip(&cold.z) {
                    assert!(
                        (x - y).abs() <= 1e-10 * (1.0 + y.abs()),
                        "{:?} vs {:?}",
                        warm.z,
                        cold.z
                    );
                }
                assert!(warm.z[1..].iter().all(|&x| x >= 0.0));
            }
        }
        // Rank-deficient, as a pyramid's edges of one site are: the last column is the sum of
        // two others. z need not be unique, ρ is; a warm set freeing all three dependent
        // columns is refused (it would not factor, or barely) and the solve starts cold.
        let mut solved = 0;
        for _ in 0..50 {
            let mut a: Vec<f64> = (0..m * n).map(|_| next()).collect();
            for r in 0..m {
                a[r * n + n - 1] = a[r * n + 2] + a[r * n + 3];
            }
            let b: Vec<f64> = (0..m).map(|_| 3.0 * next()).collect();
            let Ok(cold) = bounded_least_squares(&a, &b, m, n, 1) else {
                continue;
            };
            solved += 1;
            for start in [cold.free.clone(), vec![true; n]] {
                let warm = bounded_least_squares_from(&a, &b, m, n, 1, Some(&start)).unwrap();
                for (x, y) in warm.residual.iter().zip(&cold.residual) {
                    assert!((x - y).abs() <= 1e-9 * (1.0 + y.abs()), "{x} vs {y}");
                }
            }
        }
        assert!(
            solved >= 40,
            "cold starts solved {solved} of 50 rank-deficient problems"
        );
    }
}
