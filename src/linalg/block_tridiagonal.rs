//! [`BlockTridiagonal`]: storage, block Cholesky factor and solve (see the [module docs](super)).
//!
//! # Why one file of ~680 lines
//!
//! Storage, factor and solve stay in one module: moving the factor and solve into a child
//! module (`block_tridiagonal/factor.rs`, tried 2026-12-17) made `cargo bench --bench solver`'s
//! per-iteration times 20–35% slower on the cart-pole and the particle (Gauss-Newton and
//! Newton, T = 100; interleaved runs against the unsplit build), presumably because the split
//! changed which codegen unit the small-block kernels land in. Worth re-trying with
//! `#[inline]` on the kernels or `codegen-units = 1`, measured the same way.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{
    cholesky_in_place, cholesky_in_place_scratch, LltError, LltRegularization,
};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, MatRef, Par};

use super::small_blocks::{self, for_block_size};

/// Why a factorization failed. The assembled blocks are untouched, so the caller can retry with a
/// larger shift.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FactorError {
    /// The eliminated block `D_block (+ shift) − C_{block−1} C_{block−1}ᵀ` has a non-positive (or
    /// NaN) pivot in its row `pivot`: the matrix is not positive definite, or is only barely so
    /// at this shift.
    #[error("block {block} is not positive definite (pivot {pivot} of the eliminated block)")]
    NotPositiveDefinite {
        /// The diagonal block (0-based).
        block: usize,
        /// The row within the block.
        pivot: usize,
    },
    /// An entry of the assembled block at block position (`block_row`, `block_col`) or of the
    /// shift is NaN or infinite, or the factor overflowed there. A larger shift will not help.
    #[error("non-finite value in block ({block_row}, {block_col})")]
    NonFinite {
        /// The block row.
        block_row: usize,
        /// The block column.
        block_col: usize,
    },
}

/// Which dense kernels the factor and solve call on each `n × n` block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// faer's Cholesky, triangular-solve and matmul kernels (`Par::Seq`).
    Faer,
    /// Plain loops over the column-major blocks; faster for tiny blocks, where faer's per-call
    /// dispatch dominates.
    SmallBlocks,
}

impl Kernel {
    /// Largest block size for which [`Kernel::for_block_size`] picks [`Kernel::SmallBlocks`].
    /// From `benches/block_tridiagonal.rs` (factor + solve, N = 100, 2-core x86-64 without
    /// `target-cpu=native`): the loops are 2.5–3.5× faster than faer at n ≤ 10, about even at
    /// n = 12–14, and faer (which dispatches to AVX2/FMA at run time) wins from n = 16 on.
    pub const SMALL_BLOCK_LIMIT: usize = 14;

    /// The faster kernel for blocks of size `n` (measured, see [`Self::SMALL_BLOCK_LIMIT`]).
    pub fn for_block_size(n: usize) -> Self {
        if n <= Self::SMALL_BLOCK_LIMIT {
            Kernel::SmallBlocks
        } else {
            Kernel::Faer
        }
    }
}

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

/// A symmetric block-tridiagonal matrix with `N` diagonal blocks `D_i` and `N − 1` sub-diagonal
/// blocks `L_i` (block row `i + 1`, block column `i`), all `n × n`, plus the storage for its
/// block Cholesky factor.
///
/// Only the lower triangle of each `D_i` is read (by [`factor`](Self::factor),
/// [`multiply`](Self::multiply) and [`to_dense`](Self::to_dense)); the strict upper triangle may
/// hold anything. All storage, including faer's scratch, is allocated by [`new`](Self::new):
/// factoring and solving do not allocate.
///
/// # Example
///
/// ```
/// use dircol::linalg::BlockTridiagonal;
///
/// // [ 4 1 0 ]
/// // [ 1 4 1 ]   as three 1×1 blocks.
/// // [ 0 1 4 ]
/// let mut a = BlockTridiagonal::new(3, 1);
/// for i in 0..3 {
///     a.diagonal_mut(i)[(0, 0)] = 4.0;
/// }
/// for i in 0..2 {
///     a.sub_diagonal_mut(i)[(0, 0)] = 1.0;
/// }
/// a.factor().unwrap();
/// let mut x = vec![5.0, 6.0, 5.0];
/// a.solve_in_place(&mut x);
/// assert!(x.iter().all(|x_i| (x_i - 1.0).abs() < 1e-14));
/// ```
pub struct BlockTridiagonal {
    n_blocks: usize,
    block_size: usize,
    kernel: Kernel,
    /// `D_0, …, D_{N−1}`, each `n × n` column-major, back to back.
    diagonal: Vec<f64>,
    /// `L_0, …, L_{N−2}`, same layout.
    sub_diagonal: Vec<f64>,
    /// `G_i` (lower triangle meaningful) after a successful factorization.
    factor_diagonal: Vec<f64>,
    /// `C_i = L_i G_i⁻ᵀ` after a successful factorization.
    factor_sub_diagonal: Vec<f64>,
    /// Scratch for faer's Cholesky, sized once for `n`.
    scratch: MemBuffer,
    factored: bool,
}

impl BlockTridiagonal {
    /// A zero matrix of `n_blocks` diagonal blocks of size `block_size`, with the kernel
    /// [`Kernel::for_block_size`] picks.
    pub fn new(n_blocks: usize, block_size: usize) -> Self {
        Self::with_kernel(n_blocks, block_size, Kernel::for_block_size(block_size))
    }

    /// A zero matrix that factors and solves with `kernel`.
    pub fn with_kernel(n_blocks: usize, block_size: usize, kernel: Kernel) -> Self {
        let block_len = block_size * block_size;
        let n_sub = n_blocks.saturating_sub(1);
        let scratch = MemBuffer::new(cholesky_in_place_scratch::<f64>(
            block_size,
            Par::Seq,
            Default::default(),
        ));
        Self {
            n_blocks,
            block_size,
            kernel,
            diagonal: vec![0.0; n_blocks * block_len],
            sub_diagonal: vec![0.0; n_sub * block_len],
            factor_diagonal: vec![0.0; n_blocks * block_len],
            factor_sub_diagonal: vec![0.0; n_sub * block_len],
            scratch,
            factored: false,
        }
    }

    /// Number of diagonal blocks `N`.
    pub fn n_blocks(&self) -> usize {
        self.n_blocks
    }

    /// Size `n` of every block.
    pub fn block_size(&self) -> usize {
        self.block_size
    }

    /// Order of the whole matrix, `N n`.
    pub fn dim(&self) -> usize {
        self.n_blocks * self.block_size
    }

    /// The kernel [`factor`](Self::factor) and the solves use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Switches kernels; the current factorization stays valid (both share the layout).
    pub fn set_kernel(&mut self, kernel: Kernel) {
        self.kernel = kernel;
    }

    /// Whether the last factorization succeeded and the assembled blocks have not been borrowed
    /// mutably since.
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Diagonal block `D_i`.
    pub fn diagonal(&self, i: usize) -> MatRef<'_, f64> {
        block(&self.diagonal, self.block_size, i)
    }

    /// Diagonal block `D_i`, for assembly. Invalidates the factorization.
    pub fn diagonal_mut(&mut self, i: usize) -> MatMut<'_, f64> {
        self.factored = false;
        block_mut(&mut self.diagonal, self.block_size, i)
    }

    /// Sub-diagonal block `L_i` at block position (`i + 1`, `i`), `i < N − 1`.
    pub fn sub_diagonal(&self, i: usize) -> MatRef<'_, f64> {
        block(&self.sub_diagonal, self.block_size, i)
    }

    /// Sub-diagonal block `L_i`, for assembly. Invalidates the factorization.
    pub fn sub_diagonal_mut(&mut self, i: usize) -> MatMut<'_, f64> {
        self.factored = false;
        block_mut(&mut self.sub_diagonal, self.block_size, i)
    }

    /// All diagonal blocks as one slice: `D_i[(r, c)]` is at `i n² + r + c n` (for bulk copies,
    /// e.g. from a GPU buffer). Invalidates the factorization.
    pub fn diagonal_blocks_mut(&mut self) -> &mut [f64] {
        self.factored = false;
        &mut self.diagonal
    }

    /// All sub-diagonal blocks as one slice, laid out like
    /// [`diagonal_blocks_mut`](Self::diagonal_blocks_mut). Invalidates the factorization.
    pub fn sub_diagonal_blocks_mut(&mut self) -> &mut [f64] {
        self.factored = false;
        &mut self.sub_diagonal
    }

    /// Sets every assembled block to zero (before re-assembly).
    pub fn set_zero(&mut self) {
        self.factored = false;
        self.diagonal.fill(0.0);
        self.sub_diagonal.fill(0.0);
    }

    /// Factor block `G_i` of `A + shift = 𝓛 𝓛ᵀ` (lower triangle), valid after a successful factor.
    pub fn factor_diagonal(&self, i: usize) -> MatRef<'_, f64> {
        block(&self.factor_diagonal, self.block_size, i)
    }

    /// Factor block `C_i = L_i G_i⁻ᵀ`, valid after a successful factor.
    pub fn factor_sub_diagonal(&self, i: usize) -> MatRef<'_, f64> {
        block(&self.factor_sub_diagonal, self.block_size, i)
    }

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

    /// `y = A x` with the assembled blocks (no shift).
    ///
    /// # Panics
    ///
    /// If `x.len() != self.dim()`.
    pub fn multiply(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.dim()];
        self.multiply_into(x, &mut y);
        y
    }

    /// `y = A x` into a caller-owned buffer (no allocation).
    ///
    /// # Panics
    ///
    /// If `x.len()` or `y.len()` differs from `self.dim()`.
    pub fn multiply_into(&self, x: &[f64], y: &mut [f64]) {
        let n = self.block_size;
        assert_eq!(x.len(), self.dim(), "x length");
        assert_eq!(y.len(), self.dim(), "y length");
        y.fill(0.0);
        for i in 0..self.n_blocks {
            let d = self.diagonal(i);
            let x_i = &x[i * n..(i + 1) * n];
            let y_i = &mut y[i * n..(i + 1) * n];
            // D_i is symmetric and only its lower triangle is stored.
            for c in 0..n {
                y_i[c] += d[(c, c)] * x_i[c];
                for r in c + 1..n {
                    y_i[r] += d[(r, c)] * x_i[c];
                    y_i[c] += d[(r, c)] * x_i[r];
                }
            }
        }
        for i in 0..self.n_blocks.saturating_sub(1) {
            let l = self.sub_diagonal(i);
            for c in 0..n {
                for r in 0..n {
                    // Block (i+1, i) is L_i, block (i, i+1) is L_iᵀ.
                    y[(i + 1) * n + r] += l[(r, c)] * x[i * n + c];
                    y[i * n + c] += l[(r, c)] * x[(i + 1) * n + r];
                }
            }
        }
    }

    /// The assembled matrix as a dense symmetric `dim() × dim()` matrix (for tests and debugging).
    pub fn to_dense(&self) -> Mat<f64> {
        let n = self.block_size;
        let mut dense = Mat::zeros(self.dim(), self.dim());
        for i in 0..self.n_blocks {
            let d = self.diagonal(i);
            for c in 0..n {
                for r in c..n {
                    dense[(i * n + r, i * n + c)] = d[(r, c)];
                    dense[(i * n + c, i * n + r)] = d[(r, c)];
                }
            }
        }
        for i in 0..self.n_blocks.saturating_sub(1) {
            let l = self.sub_diagonal(i);
            for c in 0..n {
                for r in 0..n {
                    dense[((i + 1) * n + r, i * n + c)] = l[(r, c)];
                    dense[(i * n + c, (i + 1) * n + r)] = l[(r, c)];
                }
            }
        }
        dense
    }
}

impl Clone for BlockTridiagonal {
    fn clone(&self) -> Self {
        let mut copy = Self::with_kernel(self.n_blocks, self.block_size, self.kernel);
        copy.diagonal.copy_from_slice(&self.diagonal);
        copy.sub_diagonal.copy_from_slice(&self.sub_diagonal);
        copy.factor_diagonal.copy_from_slice(&self.factor_diagonal);
        copy.factor_sub_diagonal
            .copy_from_slice(&self.factor_sub_diagonal);
        copy.factored = self.factored;
        copy
    }
}

impl std::fmt::Debug for BlockTridiagonal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BlockTridiagonal")
            .field("n_blocks", &self.n_blocks)
            .field("block_size", &self.block_size)
            .field("kernel", &self.kernel)
            .field("factored", &self.factored)
            .finish_non_exhaustive()
    }
}

fn block(storage: &[f64], n: usize, i: usize) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(&storage[i * n * n..(i + 1) * n * n], n, n)
}

fn block_mut(storage: &mut [f64], n: usize, i: usize) -> MatMut<'_, f64> {
    MatMut::from_column_major_slice_mut(&mut storage[i * n * n..(i + 1) * n * n], n, n)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `[[4, 2], [2, 5]]` as two 1×1 blocks: `G_0 = 2`, `C_0 = 1`, `G_1 = 2`.
    fn two_by_two(kernel: Kernel) -> BlockTridiagonal {
        let mut a = BlockTridiagonal::with_kernel(2, 1, kernel);
        a.diagonal_mut(0)[(0, 0)] = 4.0;
        a.diagonal_mut(1)[(0, 0)] = 5.0;
        a.sub_diagonal_mut(0)[(0, 0)] = 2.0;
        a
    }

    #[test]
    fn factor_blocks_by_hand() {
        for kernel in [Kernel::Faer, Kernel::SmallBlocks] {
            let mut a = two_by_two(kernel);
            a.factor().unwrap();
            assert_eq!(a.factor_diagonal(0)[(0, 0)], 2.0);
            assert_eq!(a.factor_sub_diagonal(0)[(0, 0)], 1.0);
            assert_eq!(a.factor_diagonal(1)[(0, 0)], 2.0);
            // [4 2; 2 5] x = [8, 9]  ⇒  x = [22, 20] / 16.
            let mut x = [8.0, 9.0];
            a.solve_in_place(&mut x);
            assert_eq!(x, [1.375, 1.25]);
        }
    }

    #[test]
    fn assembly_invalidates_the_factor_and_clone_keeps_it() {
        let mut a = two_by_two(Kernel::SmallBlocks);
        a.factor().unwrap();
        let copy = a.clone();
        assert!(copy.is_factored());
        let mut x = [8.0, 9.0];
        copy.solve_in_place(&mut x);
        assert_eq!(x, [1.375, 1.25]);
        a.diagonal_mut(0)[(0, 0)] = 3.0;
        assert!(!a.is_factored());
    }

    #[test]
    fn empty_matrices_are_trivial() {
        for (n_blocks, n) in [(0, 3), (3, 0), (0, 0)] {
            for kernel in [Kernel::Faer, Kernel::SmallBlocks] {
                let mut a = BlockTridiagonal::with_kernel(n_blocks, n, kernel);
                a.factor().unwrap();
                a.solve_in_place(&mut []);
                assert_eq!(a.multiply(&[]), Vec::<f64>::new());
            }
        }
    }

    #[test]
    fn kernel_choice_follows_block_size() {
        assert_eq!(Kernel::for_block_size(7), Kernel::SmallBlocks);
        assert_eq!(
            Kernel::for_block_size(Kernel::SMALL_BLOCK_LIMIT + 1),
            Kernel::Faer
        );
    }
}
