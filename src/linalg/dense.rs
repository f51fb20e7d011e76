//! The crate's one dense Cholesky, for small symmetric positive-definite matrices: the mass
//! matrix of a simulation step, the diagonal blocks of the block-tridiagonal factor
//! ([`super::small_blocks`] calls these, monomorphized over the block size), the inner
//! least-squares systems of contacts and the normal equations of the policy gains.
//!
//! Storage: `n × n` column-major, entry (i, j) at `a[i + j n]`. [`cholesky_in_place`] reads the
//! lower triangle of `A` and overwrites it with `G`, `A = G Gᵀ`; the strict upper triangle is
//! left as it was. A symmetric matrix stored row-major is the same array, so row-major callers
//! pass it as is (and find `G(i, j)` at `a[j n + i]`, in their upper triangle).
//!
//! Right-looking, column-oriented (Golub & Van Loan, *Matrix Computations*, 4th ed., Alg. 4.2.2):
//!
//! ```text
//! for j = 0 .. n−1:
//!     G_jj = sqrt(A_jj)                       fails unless A_jj > 0 and finite
//!     G_ij = A_ij / G_jj                      i > j
//!     A_ik −= G_ij G_kj                       i ≥ k > j
//! ```
//!
//! The kernels are `#[inline(always)]`: a caller with a constant `n` gets unrolled loops. This
//! module is a leaf: it imports nothing from the crate.

/// In-place Cholesky `A = G Gᵀ` of the lower triangle of the column-major `n × n` matrix `a`
/// (the strict upper triangle is not touched).
///
/// Fails with the index of the first pivot that is not strictly positive and finite (a NaN or
/// infinite pivot fails too): the matrix is not positive definite, or not finite.
#[inline(always)]
pub(crate) fn cholesky_in_place(a: &mut [f64], n: usize) -> Result<(), usize> {
    for j in 0..n {
        let (left, right) = a.split_at_mut((j + 1) * n);
        let col_j = &mut left[j * n..];
        let pivot = col_j[j];
        if !(pivot > 0.0 && pivot.is_finite()) {
            return Err(j);
        }
        let g_jj = pivot.sqrt();
        col_j[j] = g_jj;
        let inv = 1.0 / g_jj;
        for g_ij in &mut col_j[j + 1..] {
            *g_ij *= inv;
        }
        for k in j + 1..n {
            let g_kj = col_j[k];
            let col_k = &mut right[(k - j - 1) * n + k..(k - j) * n];
            for (a_ik, g_ij) in col_k.iter_mut().zip(&col_j[k..]) {
                *a_ik -= g_ij * g_kj;
            }
        }
    }
    Ok(())
}

/// Solves `G Gᵀ x = b` in place with the factor of [`cholesky_in_place`].
#[inline(always)]
pub(crate) fn cholesky_solve(g: &[f64], n: usize, b: &mut [f64]) {
    solve_lower(g, b, n);
    solve_lower_transpose(g, b, n);
}

/// Solves `G Gᵀ X = Y` in place for `nx` right-hand sides at once, `Y` (`n × nx`) stored
/// row-major: the substitutions of [`cholesky_solve`] a row of X at a time, so each step is an
/// update of a contiguous row.
#[inline(always)]
pub(crate) fn cholesky_solve_rows(g: &[f64], n: usize, y: &mut [f64], nx: usize) {
    for j in 0..n {
        let (done, rest) = y.split_at_mut((j + 1) * nx);
        let xj = &mut done[j * nx..];
        let inv = 1.0 / g[j + j * n];
        xj.iter_mut().for_each(|v| *v *= inv);
        for i in j + 1..n {
            axpy(-g[i + j * n], xj, &mut rest[(i - j - 1) * nx..(i - j) * nx]);
        }
    }
    for j in (0..n).rev() {
        let (head, tail) = y.split_at_mut((j + 1) * nx);
        let xj = &mut head[j * nx..];
        for i in j + 1..n {
            axpy(-g[i + j * n], &tail[(i - j - 1) * nx..(i - j) * nx], xj);
        }
        let inv = 1.0 / g[j + j * n];
        xj.iter_mut().for_each(|v| *v *= inv);
    }
}

/// `b ← G⁻¹ b` for lower-triangular `G` (forward substitution, column-oriented).
#[inline(always)]
pub(crate) fn solve_lower(g: &[f64], b: &mut [f64], n: usize) {
    for j in 0..n {
        let g_col = &g[j * n..(j + 1) * n];
        let x_j = b[j] / g_col[j];
        b[j] = x_j;
        for (b_i, g_ij) in b[j + 1..].iter_mut().zip(&g_col[j + 1..]) {
            *b_i -= g_ij * x_j;
        }
    }
}

/// `b ← G⁻ᵀ b` for lower-triangular `G` (back substitution; row j of `Gᵀ` is column j of `G`).
#[inline(always)]
pub(crate) fn solve_lower_transpose(g: &[f64], b: &mut [f64], n: usize) {
    for j in (0..n).rev() {
        let g_col = &g[j * n..(j + 1) * n];
        b[j] = (b[j] - dot(&g_col[j + 1..], &b[j + 1..])) / g_col[j];
    }
}

/// `y ← y + alpha x` (nothing where `alpha` is 0: the inner problems' matrices are sparse).
#[inline(always)]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    if alpha != 0.0 {
        y.iter_mut().zip(x).for_each(|(y, x)| *y += alpha * x);
    }
}

#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The Jacobian of the residual ρ*(x) = A(x) z*(x) + c(x) of a bound-constrained least-squares
/// problem, its active set held fixed (the free entries re-optimized): `dρ* = G − A_F N⁻¹
/// (A_Fᵀ G + D)`, `N = A_Fᵀ A_F`, with `A` (m × n, row-major), `G = ∂ρ/∂x` at fixed z (m × nx,
/// row-major) and `D = (∂A/∂x)ᵀ ρ` (n × nx, row-major; rows of entries at a bound are
/// ignored). Rows nonlinear in z take A = ∂ρ/∂z, D = Σ_r ρ_r ∂²ρ_r/∂z∂x, and the diagonal
/// `curvature` = Σ_r ρ_r ∂²ρ_r/∂z_i² (separable rows; empty: none) added to N. Returns m × nx,
/// row-major; fails where `N` is not positive definite. The inner solves of contacts and of
/// muscles use it.
#[allow(clippy::too_many_arguments)]
pub(crate) fn projected_jacobian(
    a: &[f64],
    m: usize,
    n: usize,
    free: &[bool],
    curvature: &[f64],
    g: &[f64],
    d: &[f64],
    nx: usize,
) -> Result<Vec<f64>, usize> {
    let idx: Vec<usize> = (0..n).filter(|&i| free[i]).collect();
    let k = idx.len();
    let mut out = g.to_vec();
    if k == 0 {
        return Ok(out);
    }
    let mut nmat = vec![0.0; k * k];
    for r in 0..m {
        for (p, &i) in idx.iter().enumerate() {
            let ai = a[r * n + i];
            if ai == 0.0 {
                continue;
            }
            for (q, &j) in idx.iter().enumerate() {
                nmat[p * k + q] += ai * a[r * n + j];
            }
        }
    }
    if !curvature.is_empty() {
        for (p, &i) in idx.iter().enumerate() {
            nmat[p * k + p] += curvature[i];
        }
    }
    cholesky_in_place(&mut nmat, k)?;
    let l = nmat;
    // Y = A_Fᵀ G + D_F (k × nx, row-major), X = N⁻¹ Y in place (N = L Lᵀ), out = G − A_F X:
    // row operations of length nx throughout (contiguous, unlike a column of G at a time).
    let mut y = vec![0.0; k * nx];
    for (p, &i) in idx.iter().enumerate() {
        let yp = &mut y[p * nx..(p + 1) * nx];
        yp.copy_from_slice(&d[i * nx..(i + 1) * nx]);
        for r in 0..m {
            axpy(a[r * n + i], &g[r * nx..(r + 1) * nx], yp);
        }
    }
    cholesky_solve_rows(&l, k, &mut y, nx);
    for r in 0..m {
        let row = &mut out[r * nx..(r + 1) * nx];
        for (p, &i) in idx.iter().enumerate() {
            axpy(-a[r * n + i], &y[p * nx..(p + 1) * nx], row);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::{Mat, Side};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random SPD matrix `M Mᵀ + I` (seeded), column-major.
    fn random_spd(n: usize, rng: &mut ChaCha8Rng) -> Mat<f64> {
        let m = Mat::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        &m * m.transpose() + Mat::<f64>::identity(n, n)
    }

    fn to_vec(m: &Mat<f64>) -> Vec<f64> {
        let n = m.nrows();
        (0..n * n).map(|k| m[(k % n, k / n)]).collect()
    }

    #[test]
    fn the_factor_matches_faer_and_solves() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        for n in [1, 2, 3, 7, 12, 30] {
            let a = random_spd(n, &mut rng);
            let mut g = to_vec(&a);
            cholesky_in_place(&mut g, n).unwrap();
            let l = a.llt(Side::Lower).unwrap();
            let l = l.L();
            for j in 0..n {
                for i in 0..n {
                    if i >= j {
                        assert!((g[i + j * n] - l[(i, j)]).abs() < 1e-12, "n={n} ({i},{j})");
                    } else {
                        // The strict upper triangle keeps A.
                        assert_eq!(g[i + j * n], a[(i, j)]);
                    }
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut x = b.clone();
            cholesky_solve(&g, n, &mut x);
            for i in 0..n {
                let ax: f64 = (0..n).map(|j| a[(i, j)] * x[j]).sum();
                assert!((ax - b[i]).abs() < 1e-10, "n={n} row {i}: {ax} vs {}", b[i]);
            }
            // Three right-hand sides at once, b in the middle column: each column as alone.
            let mut rows: Vec<f64> = b.iter().flat_map(|&v| [1.0, v, -2.0 * v]).collect();
            cholesky_solve_rows(&g, n, &mut rows, 3);
            for i in 0..n {
                assert!((rows[3 * i + 1] - x[i]).abs() < 1e-12, "n={n} row {i}");
                assert!(
                    (rows[3 * i + 2] + 2.0 * x[i]).abs() < 1e-11,
                    "n={n} row {i}"
                );
            }
        }
    }

    #[test]
    fn a_row_major_symmetric_matrix_solves_as_is() {
        let mut a = vec![4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0];
        let full = a.clone();
        cholesky_in_place(&mut a, 3).unwrap();
        let mut x = vec![1.0, 2.0, 3.0];
        cholesky_solve(&a, 3, &mut x);
        for i in 0..3 {
            let ax: f64 = (0..3).map(|j| full[i * 3 + j] * x[j]).sum();
            assert!((ax - [1.0, 2.0, 3.0][i]).abs() < 1e-12);
        }
    }

    #[test]
    fn indefinite_and_non_finite_matrices_fail_at_their_pivot() {
        assert_eq!(cholesky_in_place(&mut [1.0, 2.0, 2.0, 1.0], 2), Err(1));
        assert_eq!(cholesky_in_place(&mut [f64::NAN, 0.0, 0.0, 1.0], 2), Err(0));
        assert_eq!(
            cholesky_in_place(&mut [1.0, 0.0, 0.0, f64::INFINITY], 2),
            Err(1)
        );
        assert_eq!(cholesky_in_place(&mut [0.0], 1), Err(0));
    }
}
