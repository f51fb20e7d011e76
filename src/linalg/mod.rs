//! Linear algebra for the Gauss-Newton step: a symmetric positive-definite block-tridiagonal
//! factor/solve ([`BlockTridiagonal`]) built from faer's dense kernels.
//!
//! # The matrix
//!
//! The Gauss-Newton normal matrix `A = JᵀJ (+ λ I)` of a direct-collocation problem couples only
//! neighbouring knots, so it is block tridiagonal: `N` symmetric diagonal blocks `D_i` and `N − 1`
//! sub-diagonal blocks `L_i` (block row `i + 1`, block column `i`), all `n × n`:
//!
//! ```text
//!     [ D_0  L_0ᵀ                      ]
//!     [ L_0  D_1  L_1ᵀ                 ]
//! A = [      L_1  D_2   ⋱              ]
//!     [            ⋱    ⋱     L_{N−2}ᵀ ]
//!     [               L_{N−2} D_{N−1}  ]
//! ```
//!
//! # Algorithm: block Cholesky
//!
//! `A = 𝓛 𝓛ᵀ` with `𝓛` block lower-bidiagonal, diagonal blocks `G_i` (lower triangular) and
//! sub-diagonal blocks `C_i` (Golub & Van Loan, *Matrix Computations*, 4th ed., §4.5.1):
//!
//! ```text
//! for i = 0 .. N−1:
//!     S_i = D_i (+ shift) − C_{i−1} C_{i−1}ᵀ        (C_{−1} = 0)
//!     S_i = G_i G_iᵀ                                 dense Cholesky; fails ⇔ A not SPD
//!     C_i = L_i G_i⁻ᵀ                                triangular solve (i < N−1)
//! ```
//!
//! Solving `A x = b`: forward `G_i y_i = b_i − C_{i−1} y_{i−1}`, then backward
//! `G_iᵀ x_i = y_i − C_iᵀ x_{i+1}`.
//!
//! # Cost
//!
//! Factor: about `(7/3) N n³` flops (`n³/3` Cholesky, `n³` for `C Cᵀ` of which half is kept,
//! `n³` triangular solve per block); solve: `4 N n²` flops per right-hand side; storage
//! `4 N n²` doubles (assembled blocks kept intact, so a factorization can be retried with a
//! larger shift without re-assembly). No allocation after [`BlockTridiagonal::new`].
//! Everything runs with `faer::Par::Seq`: the matrices are factored one per trajectory, and the
//! batch is parallel across trajectories.
//!
//! # Kernels
//!
//! [`Kernel::Faer`] calls faer's `cholesky_in_place`, `triangular_solve` and `matmul`;
//! [`Kernel::SmallBlocks`] calls plain loops with the same data layout, which are faster for the
//! tiny blocks of a robot arm (n = 7–14), where faer's per-call dispatch dominates; their
//! diagonal-block Cholesky is the crate's one dense Cholesky (`linalg/dense.rs`), which the
//! simulator, the contacts' inner solves, the ensemble elimination and the policy gains call too.
//! [`BlockTridiagonal::new`] picks by block size ([`Kernel::for_block_size`]).

mod block_tridiagonal;
pub(crate) mod dense;
mod small_blocks;

pub use block_tridiagonal::{BlockTridiagonal, FactorError, Kernel};
