//! Before/after timings of the model layer that survive a noisy machine: per model, the single-
//! knot derivative pass (τ, ∂τ/∂q, ∂τ/∂v, M, forward kinematics included), RNEA alone, and the
//! four-knot lanes per knot, each as the fastest and the median of `ROUNDS` rounds of `CALLS`
//! calls. Written against the API that predates floating bases, so the same file builds at an
//! older commit: build it at both, then run the two binaries alternately and compare the
//! minima (docs/benchmarks.md, "Floating bases").
//!
//! `cargo bench --bench pass_timing -- [CALLS] MODEL.xml...` (CALLS defaults to 3000)

use dircol::dynamics::lanes::{
    derivatives_lanes, forward_kinematics_lanes, LaneWorkspace, F4, LANES,
};
use dircol::dynamics::{inverse_dynamics, inverse_dynamics_derivatives, Derivatives, Workspace};
use std::hint::black_box;
use std::time::Instant;

const ROUNDS: usize = 9;

/// Seeded numbers in [−0.5, 0.5): the state of every call (a quaternion need not be unit: the
/// passes normalize it).
fn state(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

/// Nanoseconds per call of `f` over `calls` calls.
fn time(calls: usize, mut f: impl FnMut()) -> f64 {
    let start = Instant::now();
    for _ in 0..calls {
        f();
    }
    start.elapsed().as_nanos() as f64 / calls as f64
}

fn main() {
    // `cargo bench` passes `--bench`; everything else is a count or a model.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let (calls, models) = match args.first().map(|a| a.parse::<usize>()) {
        Some(Ok(n)) => (n, &args[1..]),
        _ => (3000, &args[..]),
    };
    for path in models {
        let model = match dircol::model::load(path) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("{path}: {e}");
                std::process::exit(1);
            }
        };
        let (nq, nv) = (model.nq(), model.nv());
        let (q, v, a) = (state(nq, 1), state(nv, 2), state(nv, 3));
        let mut ws = Workspace::new(&model);
        let mut d = Derivatives::new(nv);
        let mut tau = vec![0.0; nv];
        let mut lw = LaneWorkspace::new(&model);
        let lanes = |x: &[f64]| x.iter().map(|&x| F4::splat(x)).collect::<Vec<_>>();
        let (q4, v4, a4) = (lanes(&q), lanes(&v), lanes(&a));
        let mut d4 = vec![Derivatives::new(nv); LANES];
        let mut times = [vec![], vec![], vec![]];
        for _ in 0..ROUNDS {
            times[0].push(time(calls, || {
                inverse_dynamics_derivatives(&model, &mut ws, black_box(&q), &v, &a, &mut d)
                    .expect("sizes fit")
            }));
            times[1].push(time(calls, || {
                inverse_dynamics(&model, &mut ws, black_box(&q), &v, &a, &mut tau)
                    .expect("sizes fit")
            }));
            times[2].push(
                time(calls, || {
                    forward_kinematics_lanes(&model, &ws, &mut lw, black_box(&q4));
                    derivatives_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut d4)
                }) / LANES as f64,
            );
        }
        let name = std::path::Path::new(path)
            .file_stem()
            .map_or(path.clone(), |s| s.to_string_lossy().into_owned());
        for (label, t) in ["derivatives", "rnea", "x4_per_knot"]
            .iter()
            .zip(&mut times)
        {
            t.sort_by(f64::total_cmp);
            println!("{name}/{label} {:.1} {:.1}", t[0], t[ROUNDS / 2]);
        }
    }
}
