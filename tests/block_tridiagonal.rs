//! Block-tridiagonal SPD factor/solve against faer's dense Cholesky and LU.
//!
//! Test matrices are `JᵀJ + εI` for a random block-banded `J` (block row k touches knots k and
//! k + 1), so they are genuinely SPD and block tridiagonal, like a Gauss-Newton normal matrix.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use dircol::linalg::{BlockTridiagonal, FactorError, Kernel};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const KERNELS: [Kernel; 2] = [Kernel::Faer, Kernel::SmallBlocks];
const SIZES: [(usize, usize); 9] = [
    (1, 1),
    (1, 6),
    (6, 1),
    (2, 3),
    (10, 2),
    (25, 7),
    (8, 14),
    (3, 30),
    (40, 4),
];

/// Counts heap allocations made by the current thread, to check that factor/solve do none.
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_allocation() {
    let _ = ALLOCATIONS.try_with(|count| count.set(count.get() + 1));
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// `JᵀJ + εI` as a dense matrix, for `J` with random `n × n` blocks at block positions (k, k) and
/// (k, k + 1).
fn random_normal_matrix(n_blocks: usize, n: usize, epsilon: f64, seed: u64) -> Mat<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dim = n_blocks * n;
    let mut jacobian = Mat::<f64>::zeros(dim, dim);
    for k in 0..n_blocks {
        for block_col in [k, k + 1].into_iter().filter(|&c| c < n_blocks) {
            for r in 0..n {
                for c in 0..n {
                    jacobian[(k * n + r, block_col * n + c)] = rng.random_range(-1.0..1.0);
                }
            }
        }
    }
    let normal = jacobian.transpose() * &jacobian + Mat::<f64>::identity(dim, dim) * epsilon;
    // Exactly symmetric, so that comparisons with `to_dense` (which mirrors the lower triangle)
    // are exact.
    Mat::from_fn(dim, dim, |r, c| normal[(r.max(c), r.min(c))])
}

/// Writes the blocks of a dense block-tridiagonal `dense` into a new [`BlockTridiagonal`]. The
/// strict upper triangles of the diagonal blocks get garbage, which must be ignored.
fn from_dense(dense: &Mat<f64>, n: usize, kernel: Kernel) -> BlockTridiagonal {
    let n_blocks = dense.nrows() / n;
    let mut a = BlockTridiagonal::with_kernel(n_blocks, n, kernel);
    for i in 0..n_blocks {
        let mut d = a.diagonal_mut(i);
        for c in 0..n {
            for r in 0..n {
                d[(r, c)] = if r >= c {
                    dense[(i * n + r, i * n + c)]
                } else {
                    1e300
                };
            }
        }
    }
    for i in 0..n_blocks.saturating_sub(1) {
        let mut l = a.sub_diagonal_mut(i);
        for c in 0..n {
            for r in 0..n {
                l[(r, c)] = dense[((i + 1) * n + r, i * n + c)];
            }
        }
    }
    a
}

fn random_vector(dim: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn relative_error(x: &[f64], reference: &[f64]) -> f64 {
    let diff: f64 = x.iter().zip(reference).map(|(a, b)| (a - b).powi(2)).sum();
    let norm: f64 = reference.iter().map(|b| b * b).sum();
    (diff / norm).sqrt()
}

fn dense_llt_solve(dense: &Mat<f64>, b: &[f64]) -> Vec<f64> {
    let rhs = Mat::from_fn(b.len(), 1, |i, _| b[i]);
    let x = dense
        .llt(Side::Lower)
        .expect("reference is SPD")
        .solve(&rhs);
    x.col(0).iter().copied().collect()
}

fn add_diagonal(dense: &Mat<f64>, shift: impl Fn(usize) -> f64) -> Mat<f64> {
    let mut shifted = dense.clone();
    for k in 0..dense.nrows() {
        shifted[(k, k)] += shift(k);
    }
    shifted
}

#[test]
fn solve_matches_dense_cholesky_and_lu() {
    for (seed, &(n_blocks, n)) in SIZES.iter().enumerate() {
        let dense = random_normal_matrix(n_blocks, n, 1e-2, seed as u64);
        let b = random_vector(n_blocks * n, 100 + seed as u64);
        let x_llt = dense_llt_solve(&dense, &b);
        let rhs = Mat::from_fn(b.len(), 1, |i, _| b[i]);
        let x_lu: Vec<f64> = dense
            .partial_piv_lu()
            .solve(&rhs)
            .col(0)
            .iter()
            .copied()
            .collect();
        for kernel in KERNELS {
            let mut a = from_dense(&dense, n, kernel);
            a.factor().unwrap();
            let mut x = b.clone();
            a.solve_in_place(&mut x);
            let (e_llt, e_lu) = (relative_error(&x, &x_llt), relative_error(&x, &x_lu));
            assert!(
                e_llt < 1e-10,
                "{kernel:?} N={n_blocks} n={n}: vs llt {e_llt:e}"
            );
            assert!(
                e_lu < 1e-10,
                "{kernel:?} N={n_blocks} n={n}: vs lu {e_lu:e}"
            );
        }
    }
}

#[test]
fn several_right_hand_sides_match_single_solves() {
    let (n_blocks, n, k) = (12, 5, 3);
    let dense = random_normal_matrix(n_blocks, n, 1e-2, 7);
    let dim = n_blocks * n;
    let b = Mat::from_fn(dim, k, |i, j| ((i * 7 + j * 13) % 17) as f64 - 8.0);
    let reference = dense.llt(Side::Lower).unwrap().solve(&b);
    for kernel in KERNELS {
        let a = {
            let mut a = from_dense(&dense, n, kernel);
            a.factor().unwrap();
            a
        };
        let mut x = b.clone();
        a.solve_columns_in_place(x.as_mut());
        // A row-major view has non-unit row stride: the small-block kernel falls back to faer.
        let mut x_t = b.transpose().to_owned();
        a.solve_columns_in_place(x_t.as_mut().transpose_mut());
        for j in 0..k {
            let want: Vec<f64> = reference.col(j).iter().copied().collect();
            let got: Vec<f64> = x.col(j).iter().copied().collect();
            let got_t: Vec<f64> = x_t.row(j).iter().copied().collect();
            assert!(relative_error(&got, &want) < 1e-10, "{kernel:?} column {j}");
            assert!(
                relative_error(&got_t, &want) < 1e-10,
                "{kernel:?} strided column {j}"
            );
        }
    }
}

#[test]
fn kernels_agree() {
    let dense = random_normal_matrix(30, 9, 1e-3, 11);
    let b = random_vector(30 * 9, 12);
    let solutions: Vec<Vec<f64>> = KERNELS
        .iter()
        .map(|&kernel| {
            let mut a = from_dense(&dense, 9, kernel);
            a.factor().unwrap();
            let mut x = b.clone();
            a.solve_in_place(&mut x);
            x
        })
        .collect();
    assert!(relative_error(&solutions[0], &solutions[1]) < 1e-12);
}

#[test]
fn to_dense_and_multiply_match_the_dense_matrix() {
    for &(n_blocks, n) in &SIZES {
        let dense = random_normal_matrix(n_blocks, n, 1e-2, 3);
        let a = from_dense(&dense, n, Kernel::Faer);
        assert_eq!(a.to_dense(), dense, "N={n_blocks} n={n}");
        let x = random_vector(n_blocks * n, 4);
        let x_mat = Mat::from_fn(x.len(), 1, |i, _| x[i]);
        let want: Vec<f64> = (&dense * &x_mat).col(0).iter().copied().collect();
        assert!(
            relative_error(&a.multiply(&x), &want) < 1e-13,
            "N={n_blocks} n={n}"
        );
    }
}

#[test]
fn shift_is_applied_without_touching_the_assembled_blocks() {
    let (n_blocks, n) = (15, 6);
    let dense = random_normal_matrix(n_blocks, n, 1e-2, 21);
    let b = random_vector(n_blocks * n, 22);
    let per_row: Vec<f64> = (0..n_blocks * n).map(|k| 0.1 + 0.01 * k as f64).collect();
    for kernel in KERNELS {
        let mut a = from_dense(&dense, n, kernel);
        for lambda in [0.0, 1e-3, 1.0, 1e3] {
            a.factor_shifted(lambda).unwrap();
            let mut x = b.clone();
            a.solve_in_place(&mut x);
            let want = dense_llt_solve(&add_diagonal(&dense, |_| lambda), &b);
            assert!(relative_error(&x, &want) < 1e-10, "{kernel:?} λ={lambda}");
        }
        a.factor_shifted_diagonal(&per_row).unwrap();
        let mut x = b.clone();
        a.solve_in_place(&mut x);
        let want = dense_llt_solve(&add_diagonal(&dense, |k| per_row[k]), &b);
        assert!(
            relative_error(&x, &want) < 1e-10,
            "{kernel:?} per-row shift"
        );
        assert_eq!(a.to_dense(), dense, "{kernel:?}: assembled matrix changed");
    }
}

#[test]
fn indefinite_pivot_block_is_named_and_a_larger_shift_recovers() {
    let (n_blocks, n) = (8, 4);
    let mut dense = random_normal_matrix(n_blocks, n, 1e-2, 31);
    // Make block 5 indefinite: its Schur complement loses 100 on one diagonal entry.
    dense[(5 * n + 2, 5 * n + 2)] -= 100.0;
    for kernel in KERNELS {
        let mut a = from_dense(&dense, n, kernel);
        match a.factor() {
            Err(FactorError::NotPositiveDefinite { block: 5, .. }) => {}
            other => panic!("{kernel:?}: expected block 5 to fail, got {other:?}"),
        }
        assert!(!a.is_factored());
        a.factor_shifted(200.0).unwrap();
        assert!(a.is_factored());
    }
}

#[test]
fn indefiniteness_through_the_schur_complement() {
    // [1 2; 2 1]: D_1 − L_0 D_0⁻¹ L_0ᵀ = 1 − 4 < 0, although both diagonal blocks are positive.
    for kernel in KERNELS {
        let mut a = BlockTridiagonal::with_kernel(2, 1, kernel);
        a.diagonal_mut(0)[(0, 0)] = 1.0;
        a.diagonal_mut(1)[(0, 0)] = 1.0;
        a.sub_diagonal_mut(0)[(0, 0)] = 2.0;
        assert_eq!(
            a.factor(),
            Err(FactorError::NotPositiveDefinite { block: 1, pivot: 0 })
        );
    }
}

#[test]
fn non_finite_input_is_an_error_not_garbage() {
    let (n_blocks, n) = (6, 3);
    let dense = random_normal_matrix(n_blocks, n, 1e-2, 41);
    for kernel in KERNELS {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut a = from_dense(&dense, n, kernel);
            a.diagonal_mut(2)[(2, 1)] = bad;
            assert_eq!(
                a.factor(),
                Err(FactorError::NonFinite {
                    block_row: 2,
                    block_col: 2
                })
            );

            let mut a = from_dense(&dense, n, kernel);
            a.sub_diagonal_mut(3)[(0, 2)] = bad;
            assert_eq!(
                a.factor(),
                Err(FactorError::NonFinite {
                    block_row: 4,
                    block_col: 3
                })
            );

            let mut a = from_dense(&dense, n, kernel);
            assert_eq!(
                a.factor_shifted(bad),
                Err(FactorError::NonFinite {
                    block_row: 0,
                    block_col: 0
                })
            );

            // The strict upper triangle of a diagonal block is not part of the matrix.
            let mut a = from_dense(&dense, n, kernel);
            a.diagonal_mut(1)[(0, 2)] = bad;
            assert_eq!(a.factor(), Ok(()));
        }
        // Finite input whose factor overflows.
        let mut a = BlockTridiagonal::with_kernel(2, 1, kernel);
        a.diagonal_mut(0)[(0, 0)] = 1e-300;
        a.diagonal_mut(1)[(0, 0)] = 1.0;
        a.sub_diagonal_mut(0)[(0, 0)] = 1e300;
        assert!(a.factor().is_err(), "{kernel:?}");
    }
}

#[test]
#[should_panic(expected = "before a successful factor")]
fn solve_after_failed_factor_panics() {
    let mut a = BlockTridiagonal::new(2, 2);
    a.diagonal_mut(0)[(0, 0)] = -1.0;
    assert!(a.factor().is_err());
    a.solve_in_place(&mut [0.0; 4]);
}

#[test]
fn factor_and_solve_do_not_allocate() {
    let before = allocations();
    std::hint::black_box(vec![0u8; 16]);
    assert!(
        allocations() > before,
        "the counting allocator is not counting"
    );
    for (n_blocks, n) in [(50, 7), (20, 14), (5, 40)] {
        let dense = random_normal_matrix(n_blocks, n, 1e-2, 51);
        let b = random_vector(n_blocks * n, 52);
        let per_row = vec![0.5; n_blocks * n];
        for kernel in KERNELS {
            let mut a = from_dense(&dense, n, kernel);
            let mut x = b.clone();
            let mut y = vec![0.0; b.len()];
            let mut columns = Mat::<f64>::zeros(b.len(), 2);
            let before = allocations();
            a.factor().unwrap();
            a.factor_shifted(1e-3).unwrap();
            a.factor_shifted_diagonal(&per_row).unwrap();
            a.solve_in_place(&mut x);
            a.solve_columns_in_place(columns.as_mut());
            a.multiply_into(&x, &mut y);
            let during = allocations() - before;
            assert_eq!(
                during, 0,
                "{kernel:?} N={n_blocks} n={n}: {during} allocations"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn solve_inverts_multiply(
        n_blocks in 1usize..12,
        n in 1usize..10,
        seed in any::<u64>(),
        small_blocks in any::<bool>(),
    ) {
        let kernel = if small_blocks { Kernel::SmallBlocks } else { Kernel::Faer };
        let dense = random_normal_matrix(n_blocks, n, 1e-2, seed);
        let mut a = from_dense(&dense, n, kernel);
        let x_true = random_vector(n_blocks * n, seed.wrapping_add(1));
        let mut x = a.multiply(&x_true);
        let want = dense_llt_solve(&dense, &x);
        a.factor().unwrap();
        a.solve_in_place(&mut x);
        prop_assert!(relative_error(&x, &want) < 1e-10);
        prop_assert!(relative_error(&x, &x_true) < 1e-8);
    }
}
