//! Block-tridiagonal factor + solve, per knot, for arm-sized blocks.
//!
//! ```text
//! cargo bench --bench block_tridiagonal -- --warm-up-time 1 --measurement-time 3
//! ```
//!
//! Throughput is reported in knots (diagonal blocks), so criterion's "elem/s" inverts to the time
//! per knot. n = 7 is the arm7 model unpaired, n = 14 with knots paired.

use std::hint::black_box;

use criterion::measurement::WallTime;
use criterion::{
    criterion_group, criterion_main, BenchmarkGroup, BenchmarkId, Criterion, Throughput,
};
use dircol::linalg::{BlockTridiagonal, Kernel};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N_BLOCKS: usize = 100;
const BLOCK_SIZES: [usize; 2] = [7, 14];
const CROSSOVER_SIZES: [usize; 5] = [4, 10, 12, 16, 24];
const KERNELS: [Kernel; 2] = [Kernel::SmallBlocks, Kernel::Faer];

/// A random SPD block-tridiagonal matrix: entries of `L_i` in [−1, 1], off-diagonal entries of
/// `D_i` in [−0.1, 0.1] and `3n` on the diagonal, so it is diagonally dominant (Gershgorin).
fn assembled(n_blocks: usize, n: usize, kernel: Kernel) -> BlockTridiagonal {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut a = BlockTridiagonal::with_kernel(n_blocks, n, kernel);
    for i in 0..n_blocks {
        let mut d = a.diagonal_mut(i);
        for c in 0..n {
            for r in c..n {
                let value = rng.random_range(-0.1..0.1);
                d[(r, c)] = if r == c { 3.0 * n as f64 } else { value };
            }
        }
    }
    for i in 0..n_blocks - 1 {
        let mut l = a.sub_diagonal_mut(i);
        for c in 0..n {
            for r in 0..n {
                l[(r, c)] = rng.random_range(-1.0..1.0);
            }
        }
    }
    a
}

fn kernel_name(kernel: Kernel) -> &'static str {
    match kernel {
        Kernel::SmallBlocks => "small_blocks",
        Kernel::Faer => "faer",
    }
}

fn bench(c: &mut Criterion) {
    for (step, name) in [
        (Step::FactorSolve, "factor+solve"),
        (Step::Factor, "factor"),
    ] {
        let mut group = c.benchmark_group(format!("{name}/N={N_BLOCKS}"));
        group.throughput(Throughput::Elements(N_BLOCKS as u64));
        for n in BLOCK_SIZES {
            for kernel in KERNELS {
                bench_one(&mut group, step, n, kernel);
            }
        }
        group.finish();
    }
    // Where `Kernel::for_block_size` should switch from the small-block loops to faer.
    let mut group = c.benchmark_group(format!("crossover/N={N_BLOCKS}"));
    group.throughput(Throughput::Elements(N_BLOCKS as u64));
    for n in CROSSOVER_SIZES {
        for kernel in KERNELS {
            bench_one(&mut group, Step::FactorSolve, n, kernel);
        }
    }
    group.finish();
}

fn bench_one(group: &mut BenchmarkGroup<'_, WallTime>, step: Step, n: usize, kernel: Kernel) {
    let mut a = assembled(N_BLOCKS, n, kernel);
    let b: Vec<f64> = (0..a.dim()).map(|k| (k % 5) as f64 - 2.0).collect();
    let mut x = b.clone();
    let id = BenchmarkId::new(kernel_name(kernel), format!("n={n}"));
    group.bench_function(id, |bencher| {
        bencher.iter(|| {
            a.factor_shifted(black_box(1e-3)).unwrap();
            if step == Step::FactorSolve {
                x.copy_from_slice(&b);
                a.solve_in_place(&mut x);
            }
            black_box(&x);
        })
    });
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Step {
    FactorSolve,
    Factor,
}

criterion_group!(benches, bench);
criterion_main!(benches);
