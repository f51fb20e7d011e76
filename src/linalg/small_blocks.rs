//! Hand-written dense kernels for tiny column-major blocks (n up to ~14).
//!
//! faer's kernels are the reference path; at n = 7 each call spends most of its time in dispatch
//! (shape binding, SIMD detection, blocking decisions), so the block-tridiagonal factor calls
//! these plain loops instead when [`Kernel::SmallBlocks`](super::Kernel::SmallBlocks) is chosen.
//! Every block is an `n × n` column-major slice: entry (i, j) is `block[i + j * n]`. Inner loops
//! run down a column so they are contiguous. The kernels are `#[inline(always)]` and the callers
//! are monomorphized over the block size ([`for_block_size`]), so for n ≤ 16 every loop bound is
//! a constant and LLVM unrolls and vectorizes them (about 1.7× faster than a run-time `n`).

/// Calls `$self.$method::<N>(args)` with `N` the block size `$n` as a constant when it is small,
/// so that the small-block loops are unrolled for it, and with `N = 0` (run-time size) otherwise.
macro_rules! for_block_size {
    ($n:expr, $self:ident.$method:ident($($arg:expr),*)) => {
        match $n {
            1 => $self.$method::<1>($($arg),*),
            2 => $self.$method::<2>($($arg),*),
            3 => $self.$method::<3>($($arg),*),
            4 => $self.$method::<4>($($arg),*),
            5 => $self.$method::<5>($($arg),*),
            6 => $self.$method::<6>($($arg),*),
            7 => $self.$method::<7>($($arg),*),
            8 => $self.$method::<8>($($arg),*),
            9 => $self.$method::<9>($($arg),*),
            10 => $self.$method::<10>($($arg),*),
            11 => $self.$method::<11>($($arg),*),
            12 => $self.$method::<12>($($arg),*),
            13 => $self.$method::<13>($($arg),*),
            14 => $self.$method::<14>($($arg),*),
            15 => $self.$method::<15>($($arg),*),
            16 => $self.$method::<16>($($arg),*),
            _ => $self.$method::<0>($($arg),*),
        }
    };
}
pub(super) use for_block_size;

// The diagonal blocks' Cholesky and its triangular solves are the crate's one dense Cholesky.
use super::dense::dot;
pub(super) use super::dense::{
    cholesky_in_place as cholesky_lower, solve_lower, solve_lower_transpose,
};

/// `A ← A − C Cᵀ`, lower triangle of `A` only (the strict upper triangle is not touched).
#[inline(always)]
pub(super) fn subtract_outer_lower(a: &mut [f64], c: &[f64], n: usize) {
    for j in 0..n {
        let a_col = &mut a[j * n + j..(j + 1) * n];
        for k in 0..n {
            let c_col = &c[k * n..(k + 1) * n];
            let c_jk = c_col[j];
            for (a_ij, c_ik) in a_col.iter_mut().zip(&c_col[j..]) {
                *a_ij -= c_ik * c_jk;
            }
        }
    }
}

/// `C ← C G⁻ᵀ` for lower-triangular `G`, i.e. solves `X Gᵀ = C` column by column:
/// `X[:, j] = (C[:, j] − Σ_{k<j} X[:, k] G[j, k]) / G[j, j]`.
#[inline(always)]
pub(super) fn solve_right_lower_transpose(g: &[f64], c: &mut [f64], n: usize) {
    for j in 0..n {
        let (done, rest) = c.split_at_mut(j * n);
        let col_j = &mut rest[..n];
        for k in 0..j {
            let g_jk = g[j + k * n];
            for (x_ij, x_ik) in col_j.iter_mut().zip(&done[k * n..(k + 1) * n]) {
                *x_ij -= x_ik * g_jk;
            }
        }
        let inv = 1.0 / g[j + j * n];
        for x_ij in col_j {
            *x_ij *= inv;
        }
    }
}

/// `b ← b − C y`.
#[inline(always)]
pub(super) fn subtract_mul(b: &mut [f64], c: &[f64], y: &[f64], n: usize) {
    for (c_col, &y_k) in c.chunks_exact(n).zip(y) {
        for (b_i, c_ik) in b.iter_mut().zip(c_col) {
            *b_i -= c_ik * y_k;
        }
    }
}

/// `b ← b − Cᵀ x`.
#[inline(always)]
pub(super) fn subtract_mul_transpose(b: &mut [f64], c: &[f64], x: &[f64], n: usize) {
    for (b_j, c_col) in b.iter_mut().zip(c.chunks_exact(n)) {
        *b_j -= dot(c_col, x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::{Mat, Side};

    /// A fixed SPD matrix `M Mᵀ + n I` with an irregular `M`, column-major.
    fn spd(n: usize) -> Mat<f64> {
        let m = Mat::from_fn(n, n, |i, j| ((3 * i + 7 * j + 1) % 11) as f64 / 5.0 - 1.0);
        &m * m.transpose() + Mat::<f64>::identity(n, n) * (n as f64)
    }

    fn to_vec(m: &Mat<f64>) -> Vec<f64> {
        let n = m.nrows();
        (0..n * n).map(|k| m[(k % n, k / n)]).collect()
    }

    #[test]
    fn cholesky_matches_faer() {
        for n in [1, 2, 5, 7, 14] {
            let a = spd(n);
            let mut g = to_vec(&a);
            cholesky_lower(&mut g, n).unwrap();
            let reference = a.llt(Side::Lower).unwrap();
            let l = reference.L();
            for j in 0..n {
                for i in j..n {
                    assert!((g[i + j * n] - l[(i, j)]).abs() < 1e-12, "n={n} ({i},{j})");
                }
            }
        }
    }

    #[test]
    fn cholesky_rejects_indefinite_and_nan() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert_eq!(cholesky_lower(&mut a, 2), Err(1));
        let mut a = vec![f64::NAN, 0.0, 0.0, 1.0];
        assert_eq!(cholesky_lower(&mut a, 2), Err(0));
    }

    #[test]
    fn triangular_solves_invert_their_factor() {
        let n = 6;
        let mut g = to_vec(&spd(n));
        cholesky_lower(&mut g, n).unwrap();
        let g_mat = Mat::from_fn(n, n, |i, j| if i >= j { g[i + j * n] } else { 0.0 });
        let x: Vec<f64> = (0..n).map(|i| i as f64 - 2.5).collect();
        let x_col = Mat::from_fn(n, 1, |i, _| x[i]);

        let mut b: Vec<f64> = (&g_mat * &x_col).col(0).iter().copied().collect();
        solve_lower(&g, &mut b, n);
        let mut bt: Vec<f64> = (g_mat.transpose() * &x_col)
            .col(0)
            .iter()
            .copied()
            .collect();
        solve_lower_transpose(&g, &mut bt, n);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-12);
            assert!((bt[i] - x[i]).abs() < 1e-12);
        }

        // C G⁻ᵀ Gᵀ = C.
        let c = Mat::from_fn(n, n, |i, j| (i * n + j) as f64 / 10.0);
        let mut x = to_vec(&(&c * g_mat.transpose()));
        solve_right_lower_transpose(&g, &mut x, n);
        for (k, x_k) in x.iter().enumerate() {
            assert!((x_k - c[(k % n, k / n)]).abs() < 1e-12);
        }
    }

    #[test]
    fn outer_and_matvec_updates() {
        let n = 4;
        let c = Mat::from_fn(n, n, |i, j| (i as f64 - j as f64 * 0.5).sin());
        let a = spd(n);
        let mut a_vec = to_vec(&a);
        subtract_outer_lower(&mut a_vec, &to_vec(&c), n);
        let expected = &a - &c * c.transpose();
        for j in 0..n {
            for i in 0..n {
                let want = if i >= j { expected[(i, j)] } else { a[(i, j)] };
                assert!((a_vec[i + j * n] - want).abs() < 1e-12);
            }
        }

        let y = [1.0, -2.0, 0.5, 3.0];
        let mut b = [0.0; 4];
        subtract_mul(&mut b, &to_vec(&c), &y, n);
        let mut bt = [0.0; 4];
        subtract_mul_transpose(&mut bt, &to_vec(&c), &y, n);
        for i in 0..n {
            let row: f64 = (0..n).map(|k| c[(i, k)] * y[k]).sum();
            let col: f64 = (0..n).map(|k| c[(k, i)] * y[k]).sum();
            assert!((b[i] + row).abs() < 1e-12);
            assert!((bt[i] + col).abs() < 1e-12);
        }
    }
}
