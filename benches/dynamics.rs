//! Per-knot cost of the model layer: tau + ∂tau/∂q + ∂tau/∂v + M in one pass, against RNEA alone,
//! for every shipped model, on one core; and the same pass for four knots at once
//! (`derivatives_x4`: `dynamics::lanes`, forward kinematics included), per four knots.
//!
//! `cargo bench --bench dynamics`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use dircol::dynamics::configuration::integrate;
use dircol::dynamics::lanes::{
    derivatives_lanes, forward_kinematics_lanes, LaneWorkspace, F4, LANES,
};
use dircol::dynamics::{inverse_dynamics, inverse_dynamics_derivatives, Derivatives, Workspace};
use std::hint::black_box;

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

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("per_knot");
    let root = env!("CARGO_MANIFEST_DIR");
    let shipped = [
        "particle", "cartpole", "acrobot", "chain5", "arm7", "walker",
    ]
    .map(|name| (name, format!("{root}/models/{name}.xml")));
    // dm_control's humanoid: 27 dofs, a free root (the issue's ≤ 6 µs target).
    let humanoid = (
        "humanoid",
        format!("{root}/tests/data/mjcf/real/dm_control/humanoid.xml"),
    );
    for (name, path) in shipped.into_iter().chain([humanoid]) {
        let model = dircol::model::load(path).unwrap();
        let nv = model.nv();
        // A valid configuration (unit quaternions): the reference one moved along a tangent.
        let mut q = model.reference_configuration();
        integrate(&model, &mut q, &state(nv, 1), 1.0);
        let (v, a) = (state(nv, 2), state(nv, 3));
        let mut ws = Workspace::new(&model);
        let mut d = Derivatives::new(nv);
        group.bench_with_input(BenchmarkId::new("derivatives", name), &(), |b, _| {
            b.iter(|| inverse_dynamics_derivatives(&model, &mut ws, black_box(&q), &v, &a, &mut d))
        });
        let mut tau = vec![0.0; nv];
        group.bench_with_input(BenchmarkId::new("rnea", name), &(), |b, _| {
            b.iter(|| inverse_dynamics(&model, &mut ws, black_box(&q), &v, &a, &mut tau))
        });
        let mut lw = LaneWorkspace::new(&model);
        let lanes = |x: &[f64]| x.iter().map(|&x| F4::splat(x)).collect::<Vec<_>>();
        let (q4, v4, a4) = (lanes(&q), lanes(&v), lanes(&a));
        let mut d4 = vec![Derivatives::new(nv); LANES];
        group.bench_with_input(BenchmarkId::new("derivatives_x4", name), &(), |b, _| {
            b.iter(|| {
                forward_kinematics_lanes(&model, &ws, &mut lw, black_box(&q4));
                derivatives_lanes(&model, &ws, &mut lw, &q4, &v4, &a4, &mut d4)
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
