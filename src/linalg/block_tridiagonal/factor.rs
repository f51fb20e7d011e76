//! The block Cholesky factor and solve of [`BlockTridiagonal`] (the algorithm is in the
//! [module docs](crate::linalg)).

use super::{BlockTridiagonal, FactorError, Kernel};
use crate::linalg::small_blocks::{self, for_block_size};
use faer::dyn_stack::MemStack;
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, LltError, LltRegularization};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, MatMut, MatRef, Par};

/// The diagonal added to every `D_i` before factoring.
#[derive(Clone, Copy)]
enum Shift<'a> {
    Uniform(f64),
    /// One value per row of the whole matrix.
    PerRow(&'a [f64]),
}

impl Shift<'_> {
    fn at(&self, row: usize) -> f64 {
        match self {
            Shift::Uniform(lambda) => *lambda,
            Shift::PerRow(values) => values[row],
        }
    }
}

impl BlockTridiagonal {
    /// Block Cholesky factorization of the assembled matrix `A`.
    pub fn factor(&mut self) -> Result<(), FactorError> {
        self.factor_with(Shift::Uniform(0.0))
    }

    /// Factors `A + λ I` (Levenberg–Marquardt damping) without changing the assembled blocks, so
    /// a failed or rejected step can retry with a larger `λ`.
    ///
    /// # Example
    ///
    /// ```
    /// use dircol::linalg::{BlockTridiagonal, FactorError};
    ///
    /// // [1 2; 2 1] is indefinite (eigenvalues 3 and −1): damping must exceed 1.
    /// let mut a = BlockTridiagonal::new(2, 1);
    /// a.diagonal_mut(0)[(0, 0)] = 1.0;
    /// a.diagonal_mut(1)[(0, 0)] = 1.0;
    /// a.sub_diagonal_mut(0)[(0, 0)] = 2.0;
    /// let mut lambda = 0.375;
    /// while let Err(FactorError::NotPositiveDefinite { .. }) = a.factor_shifted(lambda) {
    ///     lambda *= 2.0;
    /// }
    /// assert_eq!(lambda, 1.5);
    /// assert_eq!(a.to_dense()[(0, 0)], 1.0, "the assembled matrix is unchanged");
    /// ```
    pub fn factor_shifted(&mut self, lambda: f64) -> Result<(), FactorError> {
        self.factor_with(Shift::Uniform(lambda))
    }

    /// Factors `A + diag(shift)`, `shift.len() == dim()` (e.g. Marquardt's `λ diag(A)`), without
    /// changing the assembled blocks.
    ///
    /// # Panics
    ///
    /// If `shift.len() != self.dim()`.
    pub fn factor_shifted_diagonal(&mut self, shift: &[f64]) -> Result<(), FactorError> {
        assert_eq!(shift.len(), self.dim(), "one shift per row");
        self.factor_with(Shift::PerRow(shift))
    }

    fn factor_with(&mut self, shift: Shift<'_>) -> Result<(), FactorError> {
        match self.kernel {
            Kernel::SmallBlocks => for_block_size!(self.block_size, self.factor_blocks(shift)),
            Kernel::Faer => self.factor_blocks::<0>(shift),
        }
    }

    /// The factor loop for blocks of compile-time size `N`, or `block_size` when `N == 0`.
    fn factor_blocks<const N: usize>(&mut self, shift: Shift<'_>) -> Result<(), FactorError> {
        self.factored = false;
        let n = if N == 0 { self.block_size } else { N };
        if n == 0 {
            self.factored = true;
            return Ok(());
        }
        let block_len = n * n;
        let stack = MemStack::new(&mut self.scratch);
        let mut previous_c: Option<&[f64]> = None;
        let mut c_blocks = self.factor_sub_diagonal.chunks_exact_mut(block_len);
        let mut l_blocks = self.sub_diagonal.chunks_exact(block_len);
        let g_blocks = self.factor_diagonal.chunks_exact_mut(block_len);
        let d_blocks = self.diagonal.chunks_exact(block_len);
        for (i, (g, d)) in g_blocks.zip(d_blocks).enumerate() {
            copy_shifted_lower(g, d, n, |r| shift.at(i * n + r)).map_err(|()| {
                FactorError::NonFinite {
                    block_row: i,
                    block_col: i,
                }
            })?;
            // G_i G_iᵀ = D_i − C_{i−1} C_{i−1}ᵀ.
            let factored = match self.kernel {
                Kernel::SmallBlocks => {
                    if let Some(c) = previous_c {
                        small_blocks::subtract_outer_lower(g, c, n);
                    }
                    small_blocks::cholesky_lower(g, n)
                }
                Kernel::Faer => {
                    let mut g_mat = MatMut::from_column_major_slice_mut(g, n, n);
                    if let Some(c) = previous_c {
                        let c = MatRef::from_column_major_slice(c, n, n);
                        triangular::matmul(
                            g_mat.rb_mut(),
                            BlockStructure::TriangularLower,
                            Accum::Add,
                            c,
                            BlockStructure::Rectangular,
                            c.transpose(),
                            BlockStructure::Rectangular,
                            -1.0,
                            Par::Seq,
                        );
                    }
                    cholesky_in_place(
                        g_mat,
                        LltRegularization::default(),
                        Par::Seq,
                        stack,
                        Default::default(),
                    )
                    .map(|_| ())
                    .map_err(|LltError::NonPositivePivot { index }| index)
                }
            };
            factored.map_err(|pivot| FactorError::NotPositiveDefinite { block: i, pivot })?;
            // The pivot test passes +∞; overflow must not reach the solve as ∞/∞ = NaN.
            if (0..n).any(|r| !g[r + r * n].is_finite()) {
                return Err(FactorError::NonFinite {
                    block_row: i,
                    block_col: i,
                });
            }

            // C_i = L_i G_i⁻ᵀ.
            let (Some(c), Some(l)) = (c_blocks.next(), l_blocks.next()) else {
                break;
            };
            if l.iter().any(|x| !x.is_finite()) {
                return Err(FactorError::NonFinite {
                    block_row: i + 1,
                    block_col: i,
                });
            }
            c.copy_from_slice(l);
            match self.kernel {
                Kernel::SmallBlocks => small_blocks::solve_right_lower_transpose(g, c, n),
                Kernel::Faer => solve_lower_triangular_in_place(
                    MatRef::from_column_major_slice(&*g, n, n),
                    MatMut::from_column_major_slice_mut(c, n, n).transpose_mut(),
                    Par::Seq,
                ),
            }
            previous_c = Some(c);
        }
        self.factored = true;
        Ok(())
    }

    /// Solves `(A + shift) x = b` in place (`rhs` holds `b` on entry, `x` on return) with the
    /// last factorization: forward substitution `G_i y_i = b_i − C_{i−1} y_{i−1}`, then back
    /// substitution `G_iᵀ x_i = y_i − C_iᵀ x_{i+1}`.
    ///
    /// # Panics
    ///
    /// If the matrix is not factored ([`is_factored`](Self::is_factored)) or
    /// `rhs.len() != self.dim()`.
    pub fn solve_in_place(&self, rhs: &mut [f64]) {
        self.assert_factored();
        assert_eq!(rhs.len(), self.dim(), "right-hand side length");
        match self.kernel {
            Kernel::SmallBlocks => {
                for_block_size!(self.block_size, self.solve_small_blocks(rhs));
            }
            Kernel::Faer => {
                let dim = self.dim();
                self.solve_faer(MatMut::from_column_major_slice_mut(rhs, dim, 1));
            }
        }
    }

    /// Solves for several right-hand sides at once: the columns of `rhs` (`dim()` rows).
    ///
    /// # Panics
    ///
    /// As [`solve_in_place`](Self::solve_in_place), if `rhs.nrows() != self.dim()`.
    pub fn solve_columns_in_place(&self, mut rhs: MatMut<'_, f64>) {
        self.assert_factored();
        assert_eq!(rhs.nrows(), self.dim(), "right-hand side rows");
        match self.kernel {
            Kernel::SmallBlocks if rhs.row_stride() == 1 => {
                for j in 0..rhs.ncols() {
                    let column = rhs.rb_mut().col_mut(j).try_as_col_major_mut();
                    let column = column.expect("unit row stride").as_slice_mut();
                    for_block_size!(self.block_size, self.solve_small_blocks(column));
                }
            }
            _ => self.solve_faer(rhs),
        }
    }

    fn assert_factored(&self) {
        assert!(
            self.factored,
            "BlockTridiagonal::solve before a successful factor"
        );
    }

    /// Forward and back substitution for blocks of compile-time size `N` (`block_size` when
    /// `N == 0`).
    fn solve_small_blocks<const N: usize>(&self, rhs: &mut [f64]) {
        let n = if N == 0 { self.block_size } else { N };
        if rhs.is_empty() {
            return;
        }
        let block_len = n * n;
        let g_blocks = || self.factor_diagonal.chunks_exact(block_len);
        let c_blocks = self.factor_sub_diagonal.chunks_exact(block_len);
        // Forward: 𝓛 y = b.
        let (first, rest) = rhs.split_at_mut(n);
        small_blocks::solve_lower(&self.factor_diagonal[..block_len], first, n);
        let mut previous = first;
        for ((b, g), c) in rest
            .chunks_exact_mut(n)
            .zip(g_blocks().skip(1))
            .zip(c_blocks.clone())
        {
            small_blocks::subtract_mul(b, c, previous, n);
            small_blocks::solve_lower(g, b, n);
            previous = b;
        }
        // Backward: 𝓛ᵀ x = y.
        let (rest, last) = rhs.split_at_mut(rhs.len() - n);
        small_blocks::solve_lower_transpose(g_blocks().last().expect("N ≥ 1"), last, n);
        let mut next = last;
        let blocks = rest.chunks_exact_mut(n).zip(g_blocks()).zip(c_blocks);
        for ((y, g), c) in blocks.rev() {
            small_blocks::subtract_mul_transpose(y, c, next, n);
            small_blocks::solve_lower_transpose(g, y, n);
            next = y;
        }
    }

    fn solve_faer(&self, mut rhs: MatMut<'_, f64>) {
        let n = self.block_size;
        for i in 0..self.n_blocks {
            let g = self.factor_diagonal(i);
            let (done, mut todo) = rhs.rb_mut().split_at_row_mut(i * n);
            let mut b = todo.rb_mut().subrows_mut(0, n);
            if i > 0 {
                let previous = done.rb().subrows((i - 1) * n, n);
                let c = self.factor_sub_diagonal(i - 1);
                matmul(b.rb_mut(), Accum::Add, c, previous, -1.0, Par::Seq);
            }
            solve_lower_triangular_in_place(g, b, Par::Seq);
        }
        for i in (0..self.n_blocks).rev() {
            let g = self.factor_diagonal(i);
            let (mut todo, done) = rhs.rb_mut().split_at_row_mut((i + 1) * n);
            let mut y = todo.rb_mut().subrows_mut(i * n, n);
            if i + 1 < self.n_blocks {
                let next = done.rb().subrows(0, n);
                let c = self.factor_sub_diagonal(i);
                matmul(y.rb_mut(), Accum::Add, c.transpose(), next, -1.0, Par::Seq);
            }
            solve_upper_triangular_in_place(g.transpose(), y, Par::Seq);
        }
    }
}

/// Copies the lower triangle of `d` into `g` and adds `shift(r)` to diagonal entry `r`; fails if
/// any copied value is not finite.
fn copy_shifted_lower(
    g: &mut [f64],
    d: &[f64],
    n: usize,
    shift: impl Fn(usize) -> f64,
) -> Result<(), ()> {
    let mut finite = true;
    for c in 0..n {
        let range = c * n + c..(c + 1) * n;
        let g_col = &mut g[range.clone()];
        g_col.copy_from_slice(&d[range]);
        g_col[0] += shift(c);
        finite &= g_col.iter().all(|x| x.is_finite());
    }
    if finite {
        Ok(())
    } else {
        Err(())
    }
}
