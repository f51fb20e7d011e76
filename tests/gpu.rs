//! The GPU evaluator against its CPU twin: shaders validated by naga (no adapter needed), the
//! knot kernel against the f64 dynamics on every shipped model and random trees, the bands
//! against the CPU evaluator's, chunking, mixed batches, and the cart-pole swing-up batch solved
//! end to end.
//!
//! Without an adapter the GPU tests print why and pass; with `DIRCOL_REQUIRE_GPU=1` (CI, which
//! installs Mesa's software Vulkan driver) they fail instead.
//!
//! Tolerances (f32 has a unit roundoff of 6e-8; every kernel output is a chain of a few dozen
//! rounded operations on O(1) data): τ, ∂τ/∂q, ∂τ/∂v, M within 5e-5 of each block's largest
//! magnitude (at least 1e-3); bands within 1e-4 of the largest |H| entry (H is
//! dominated by M²/h⁴) and gradients within 1e-4 of Σ|terms| (see `gradient_scale`).

use dircol::dynamics::{inverse_dynamics_derivatives, Derivatives, Workspace};
use dircol::eval::gpu::kernels::{shader_line, shader_source, SizeClass};
use dircol::eval::gpu::{GpuEvaluator, GpuOptions};
use dircol::eval::{Bands, CpuEvaluator, Evaluation, Evaluator, Layout, Multipliers, Request};
use dircol::model::random::random_tree;
use dircol::model::{self, Model};
use dircol::problem::{ControlBounds, Enforcement, Problem};
use dircol::solver::{solve_batch, Settings, Status};
use std::f64::consts::PI;
use std::io::Write;
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

const MODELS: [&str; 6] = [
    "particle", "cartpole", "acrobot", "chain5", "arm7", "walker",
];

/// Models come from `$DIRCOL_ROOT/models` (scripts/device-check.sh runs this binary away from
/// the build tree), else from the crate's own folder.
fn load(name: &str) -> Arc<Model> {
    let root =
        std::env::var("DIRCOL_ROOT").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").to_string());
    let path = format!("{root}/models/{name}.xml");
    Arc::new(model::load(path).unwrap())
}

/// The shared evaluator, or `None` (skip) when there is no adapter and CI did not ask for one.
/// The guard serializes the GPU tests (they read the evaluator's shared counters, and the
/// software adapter uses every core anyway).
fn gpu() -> Option<(MutexGuard<'static, ()>, &'static GpuEvaluator)> {
    static LOCK: Mutex<()> = Mutex::new(());
    let guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    static GPU: OnceLock<Option<GpuEvaluator>> = OnceLock::new();
    let gpu = GPU.get_or_init(|| match GpuEvaluator::new(GpuOptions::default()) {
        Ok(g) => {
            eprintln!("GPU tests on {}", g.describe());
            Some(g)
        }
        Err(e) => {
            if std::env::var("DIRCOL_REQUIRE_GPU").is_ok_and(|v| v == "1") {
                panic!("DIRCOL_REQUIRE_GPU=1 but {e}");
            }
            // Straight to stderr: the harness captures eprintln! of passing tests.
            let _ = writeln!(
                std::io::stderr(),
                "skipping GPU tests: {e} (install libvulkan1 and mesa-vulkan-drivers)"
            );
            None
        }
    });
    gpu.as_ref().map(|g| (guard, g))
}

fn random_vec(n: usize, seed: u64, scale: f64) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * scale
        })
        .collect()
}

/// Largest |gpu − cpu| over a block relative to the block's largest |cpu| entry (at least 1e-3).
fn block_error(got: &[f64], want: &[f64]) -> f64 {
    let scale = want.iter().fold(1e-3f64, |m, x| m.max(x.abs()));
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max)
        / scale
}

#[test]
fn shaders_parse_and_validate() {
    for (nv, nb) in [(2, 2), (7, 9), (16, 64)] {
        let class = SizeClass::for_model(nv, nb).unwrap();
        let source = shader_source(class);
        let module = naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| {
            let (file, line) = e
                .location(&source)
                .map_or(("?", 0), |l| shader_line(l.line_number as usize));
            panic!("{file}:{line}: {}", e.emit_to_string(&source));
        });
        let mut validator = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        );
        if let Err(e) = validator.validate(&module) {
            let (file, line) = e
                .location(&source)
                .map_or(("?", 0), |l| shader_line(l.line_number as usize));
            panic!("{file}:{line}: {}", e.emit_to_string(&source));
        }
        for entry in [
            "knot_blocks",
            "assemble_bands",
            "knot_forces",
            "knot_curvature",
        ] {
            assert!(
                module.entry_points.iter().any(|e| e.name == entry),
                "{entry} missing"
            );
        }
    }
}

fn check_knot_kernel(gpu: &GpuEvaluator, model: &Model, seed: u64) -> f64 {
    let (nv, count) = (model.nv(), 24);
    let q = random_vec(count * nv, seed, 1.5);
    let v = random_vec(count * nv, seed + 1, 2.0);
    let a = random_vec(count * nv, seed + 2, 4.0);
    let got = gpu.knot_derivatives(model, &q, &v, &a).unwrap();
    let mut ws = Workspace::new(model);
    let mut want = Derivatives::new(nv);
    let mut worst = 0.0f64;
    for (k, g) in got.iter().enumerate() {
        let r = k * nv..(k + 1) * nv;
        inverse_dynamics_derivatives(
            model,
            &mut ws,
            &q[r.clone()],
            &v[r.clone()],
            &a[r],
            &mut want,
        )
        .unwrap();
        for (name, g, w) in [
            ("tau", &g.tau, &want.tau),
            ("dtau_dq", &g.dtau_dq, &want.dtau_dq),
            ("dtau_dv", &g.dtau_dv, &want.dtau_dv),
            ("M", &g.mass_matrix, &want.mass_matrix),
        ] {
            let e = block_error(g, w);
            assert!(
                e < 5e-5,
                "{}: state {k}: {name} off by {e:.2e} (relative)\n gpu {g:?}\n cpu {w:?}",
                model.name
            );
            worst = worst.max(e);
        }
    }
    worst
}

#[test]
fn knot_kernel_matches_cpu_dynamics_on_every_model() {
    let Some((_guard, gpu)) = gpu() else { return };
    for (i, name) in MODELS.iter().enumerate() {
        let worst = check_knot_kernel(gpu, &load(name), 10 + i as u64);
        eprintln!("{name}: worst relative block error {worst:.2e}");
    }
}

#[test]
fn knot_kernel_matches_cpu_dynamics_on_random_trees() {
    let Some((_guard, gpu)) = gpu() else { return };
    for seed in 0..6 {
        // Several joints per body, welded bodies, slides, armature, damping and springs.
        let model = random_tree(3 + seed as usize, 100 + seed);
        if !GpuEvaluator::supports(&model) {
            continue;
        }
        let worst = check_knot_kernel(gpu, &model, seed);
        eprintln!(
            "random tree {seed} ({} dofs): worst {worst:.2e}",
            model.nv()
        );
    }
}

/// Largest |gpu − cpu| of kernel `knot_forces` (df64) over a random trajectory of `model`,
/// each knot relative to the larger of 1 and its largest |τ_j| (CPU, f64).
fn check_forces_kernel(gpu: &GpuEvaluator, model: Arc<Model>, seed: u64) -> f64 {
    let horizon = 20;
    let problem = Problem::new(model.clone(), horizon).with_timestep(0.02);
    let (nq, nv) = (model.nq(), model.nv());
    let q = random_vec((horizon + 1) * nq, seed, 1.5);
    let got = gpu.trajectory_forces(&problem, &q).unwrap();
    let mut ws = Workspace::new(&model);
    let (mut tau, mut worst) = (vec![0.0; nv], 0.0f64);
    let h = problem.timestep;
    for t in 1..horizon {
        let at = |k: usize| &q[k * nq..(k + 1) * nq];
        let v: Vec<f64> = (0..nv).map(|i| (at(t)[i] - at(t - 1)[i]) / h).collect();
        let a: Vec<f64> = (0..nv)
            .map(|i| (at(t + 1)[i] - 2.0 * at(t)[i] + at(t - 1)[i]) / (h * h))
            .collect();
        dircol::dynamics::inverse_dynamics(&model, &mut ws, at(t), &v, &a, &mut tau).unwrap();
        let g = &got[(t - 1) * nv..t * nv];
        let scale = tau.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let e = g
            .iter()
            .zip(&tau)
            .map(|(g, w)| (g - w).abs())
            .fold(0.0, f64::max)
            / scale;
        assert!(
            e < 1e-12,
            "{}: knot {t}: df64 tau off by {e:.2e} (relative)\n gpu {g:?}\n cpu {tau:?}",
            model.name
        );
        worst = worst.max(e);
    }
    worst
}

/// The df64 forces behind the GPU's merits agree with the f64 inverse dynamics to ~1e-14 of
/// the knot's forces (f32 would leave ~1e-7): |a| reaches ~1e4 here (random q at h = 0.02).
#[test]
fn forces_kernel_matches_cpu_in_double_f32() {
    let Some((_guard, gpu)) = gpu() else { return };
    for (i, name) in MODELS.iter().enumerate() {
        let worst = check_forces_kernel(gpu, load(name), 40 + i as u64);
        eprintln!("{name}: df64 forces, worst relative error {worst:.2e}");
    }
    for seed in 0..6 {
        let model = random_tree(3 + seed as usize, 100 + seed);
        if !GpuEvaluator::supports(&model) {
            continue;
        }
        let nv = model.nv();
        let worst = check_forces_kernel(gpu, Arc::new(model), seed);
        eprintln!("random tree {seed} ({nv} dofs): df64 forces, worst {worst:.2e}");
    }
}

/// A problem with every term: hard dynamics, hard bounds, configuration, velocity and site
/// targets, pins, and nonzero multipliers.
fn rich_problem(model: Arc<Model>, horizon: usize, seed: u64) -> (Problem, Vec<f64>, Multipliers) {
    let (nq, nu) = (model.nq(), model.nu());
    let mut problem = Problem::new(model.clone(), horizon)
        .with_pin(0, vec![0.1; nq])
        .with_pin(1, vec![0.1; nq])
        .with_configuration_target(horizon, vec![0.3; nq], vec![2.0; nq])
        .with_velocity_target(horizon, vec![0.0; nq], vec![0.5; nq])
        .with_velocity_target(3, vec![0.2; nq], vec![0.7; nq])
        .with_effort(vec![0.5; nu])
        .with_control_bounds(Some(ControlBounds {
            lower: vec![-0.5; nu],
            upper: vec![0.5; nu],
            enforcement: Enforcement::Hard,
        }));
    if !model.sites.is_empty() {
        problem = problem.with_site_target(horizon - 1, 0, [0.2, 0.1, 0.3], 5.0);
    }
    let layout = Layout::new(&problem);
    let mut q = problem.initial_trajectory();
    let noise = random_vec(q.len(), seed, 0.2);
    for (x, d) in q.iter_mut().zip(noise) {
        *x += d;
    }
    let mut mult = Multipliers::new(&layout, 1e3);
    mult.lambda = random_vec(mult.lambda.len(), seed + 7, 3.0)
        .iter()
        .map(|x| x.abs())
        .collect();
    (problem, q, mult)
}

struct Case {
    problem: Problem,
    layout: Layout,
    q: Vec<f64>,
    mult: Multipliers,
}

impl Case {
    fn new(problem: Problem, q: Vec<f64>, mult: Multipliers) -> Case {
        Case {
            layout: Layout::new(&problem),
            problem,
            q,
            mult,
        }
    }
}

fn evaluate_all(evaluator: &dyn Evaluator, cases: &[Case]) -> Vec<(Bands, Evaluation)> {
    evaluate_all_order(evaluator, cases, false)
}

fn evaluate_all_order(
    evaluator: &dyn Evaluator,
    cases: &[Case],
    second_order: bool,
) -> Vec<(Bands, Evaluation)> {
    let mut outs: Vec<(Bands, Evaluation)> = cases
        .iter()
        .map(|c| (Bands::new(&c.layout), Evaluation::default()))
        .collect();
    let mut requests: Vec<Request<'_>> = cases
        .iter()
        .zip(outs.iter_mut())
        .map(|(c, (b, e))| Request {
            problem: &c.problem,
            layout: &c.layout,
            q: &c.q,
            multipliers: &c.mult,
            bands: Some(b),
            second_order,
            out: e,
        })
        .collect();
    evaluator.evaluate(&mut requests);
    drop(requests);
    outs
}

/// Σ over the gradient's terms of their magnitudes is not available from the outputs; the
/// largest entry of |H| · |q|-scale bounds it: use max |g| and max |H| · 1e-3 together.
fn gradient_scale(g: &[f64], h_max: f64) -> f64 {
    g.iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(h_max * 1e-3)
}

fn compare_bands(
    name: &str,
    case: &Case,
    got: &(Bands, Evaluation),
    want: &(Bands, Evaluation),
) -> (f64, f64) {
    // The merits come from the df64 forces: the CPU's to ~1e-14 of the forces.
    let close = |what: &str, a: f64, b: f64, scale: f64| {
        let e = (a - b).abs() / scale.max(1.0);
        assert!(
            e < 1e-11,
            "{name}: {what} {a} against the CPU's {b} ({e:.1e})"
        );
    };
    let (g, w) = (&got.1, &want.1);
    close("merit", g.merit, w.merit, w.merit.abs());
    close("cost", g.cost, w.cost, w.cost.abs());
    close("penalty", g.penalty, w.penalty, w.penalty.abs());
    let c_scale = w
        .constraints
        .iter()
        .fold(w.violation, |m, x| m.max(x.abs()));
    close("violation", g.violation, w.violation, c_scale);
    assert_eq!(g.constraints.len(), w.constraints.len());
    for (a, b) in g.constraints.iter().zip(&w.constraints) {
        close("constraint", *a, *b, c_scale);
    }
    let (gh, wh) = (got.0.hessian.to_dense(), want.0.hessian.to_dense());
    let n = case.layout.paired_variables();
    let h_max = (0..n * n)
        .map(|i| wh[(i / n, i % n)].abs())
        .fold(0.0, f64::max);
    let mut h_err = 0.0f64;
    for r in 0..n {
        for c in 0..n {
            h_err = h_err.max((gh[(r, c)] - wh[(r, c)]).abs());
        }
    }
    let g_scale = gradient_scale(&want.0.gradient, h_max);
    let g_err = got
        .0
        .gradient
        .iter()
        .zip(&want.0.gradient)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let (h_rel, g_rel) = (h_err / h_max, g_err / g_scale);
    assert!(
        h_rel < 1e-4,
        "{name}: H off by {h_rel:.2e} of max |H| = {h_max:.3e}"
    );
    assert!(
        g_rel < 1e-4,
        "{name}: g off by {g_rel:.2e} of {g_scale:.3e}"
    );
    (h_rel, g_rel)
}

/// A [`rich_problem`] on every shipped model.
fn model_cases() -> Vec<Case> {
    MODELS
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let (p, q, m) = rich_problem(load(name), 12 + i % 2, i as u64);
            Case::new(p, q, m)
        })
        .collect()
}

#[test]
fn bands_match_cpu_on_every_model() {
    let Some((_guard, gpu)) = gpu() else { return };
    let cases = model_cases();
    gpu.take_timings();
    let got = evaluate_all(gpu, &cases);
    assert_eq!(
        gpu.take_timings().gpu_requests,
        cases.len() as u64,
        "every request on the GPU"
    );
    let want = evaluate_all(&CpuEvaluator, &cases);
    for (i, name) in MODELS.iter().enumerate() {
        let (h, g) = compare_bands(name, &cases[i], &got[i], &want[i]);
        eprintln!("{name}: H error {h:.2e}, g error {g:.2e} (relative)");
    }
}

/// The df64 gradient (central differences of s·τ with the df64 forces kernel, which the GPU
/// evaluator takes near stationary points where the f32 gradient is mostly rounding): within
/// 1e-9 of the CPU's f64 gradient relative to its scale, against f32's ~1e-7, on every model.
#[test]
fn df64_gradient_matches_cpu_on_every_model() {
    let Some((_guard, gpu)) = gpu() else { return };
    let cases = model_cases();
    gpu.set_always_df64_gradient(true);
    let got = evaluate_all_order(gpu, &cases, true);
    gpu.set_always_df64_gradient(false);
    let f32_gradient = evaluate_all_order(gpu, &cases, true);
    let want = evaluate_all_order(&CpuEvaluator, &cases, true);
    for (i, name) in MODELS.iter().enumerate() {
        let error = |g: &[f64]| {
            let w = &want[i].0.gradient;
            let scale = w.iter().fold(1e-300f64, |m, x| m.max(x.abs()));
            g.iter()
                .zip(w)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / scale
        };
        let (df64, f32) = (
            error(&got[i].0.gradient),
            error(&f32_gradient[i].0.gradient),
        );
        eprintln!("{name}: df64 gradient error {df64:.2e}, f32 {f32:.2e} (of max |g|)");
        assert!(df64 < 1e-9, "{name}: df64 gradient off by {df64:.2e}");
        assert_eq!(got[i].1.device, dircol::eval::Device::Gpu);
    }
}

/// The Newton bands (Gauss-Newton plus the residual curvature Σ W_j ∇²τ_j in the knot
/// windows): central differences of the f32 blocks on the GPU against forward differences of
/// the f64 blocks and the exact (v, v) block on the CPU.
#[test]
fn newton_bands_match_cpu_on_every_model() {
    let Some((_guard, gpu)) = gpu() else { return };
    let cases = model_cases();
    gpu.take_timings();
    let got = evaluate_all_order(gpu, &cases, true);
    assert_eq!(gpu.take_timings().gpu_requests, cases.len() as u64);
    let want = evaluate_all_order(&CpuEvaluator, &cases, true);
    let gauss_newton = evaluate_all(&CpuEvaluator, &cases);
    for (i, name) in MODELS.iter().enumerate() {
        // How much the curvature adds, beside how far the GPU is from the CPU.
        let (w, gn) = (
            want[i].0.hessian.to_dense(),
            gauss_newton[i].0.hessian.to_dense(),
        );
        let n = cases[i].layout.paired_variables();
        let mut added = 0.0f64;
        for r in 0..n {
            for c in 0..n {
                added = added.max((w[(r, c)] - gn[(r, c)]).abs());
            }
        }
        let (h, g) = compare_bands(name, &cases[i], &got[i], &want[i]);
        eprintln!("{name}: Newton H error {h:.2e} (the curvature adds up to {added:.2e}), g error {g:.2e}");
    }
}

#[test]
fn chunked_and_mixed_batches_match_cpu() {
    let Some((_guard, gpu)) = gpu() else { return };
    // Two topologies in one call, models of one topology with different masses and horizons,
    // and chunks forced down to a few instances each.
    let cartpole = load("cartpole");
    let mut heavy = (*cartpole).clone();
    heavy.bodies.iter_mut().for_each(|b| b.mass *= 1.7);
    let heavy = Arc::new(heavy);
    let mut cases = Vec::new();
    for i in 0..9u64 {
        let model = match i % 3 {
            0 => cartpole.clone(),
            1 => heavy.clone(),
            _ => load("acrobot"),
        };
        let (p, q, m) = rich_problem(model, 10 + i as usize, 50 + i);
        cases.push(Case::new(p, q, m));
    }
    // (The df64 forces' scratch, 24 nb + 78 nv floats a knot, is the largest buffer here.)
    gpu.set_max_chunk_floats(Some(8000));
    gpu.take_timings();
    let got = evaluate_all(gpu, &cases);
    assert_eq!(
        gpu.take_timings().gpu_requests,
        cases.len() as u64,
        "every request on the GPU"
    );
    gpu.set_max_chunk_floats(None);
    let want = evaluate_all(&CpuEvaluator, &cases);
    for (i, c) in cases.iter().enumerate() {
        compare_bands(&format!("case {i}"), c, &got[i], &want[i]);
    }
}

fn cartpole_batch(count: usize) -> Vec<Problem> {
    let model = load("cartpole");
    let t = 100;
    (0..count)
        .map(|i| {
            let x = -1.0 + 2.0 * (i as f64 + 0.5) / count as f64;
            Problem::new(model.clone(), t)
                .with_timestep(0.02)
                .with_pin(0, vec![0.0, 0.0])
                .with_pin(1, vec![0.0, 0.0])
                .with_pin(t - 1, vec![x, PI])
                .with_pin(t, vec![x, PI])
        })
        .collect()
}

#[test]
fn cartpole_swingup_batch_matches_cpu() {
    let Some((_guard, gpu)) = gpu() else { return };
    let problems = cartpole_batch(16);
    let settings = Settings::default();
    gpu.take_timings();
    let on_gpu = solve_batch(&problems, &settings, gpu, None);
    let timings = gpu.take_timings();
    let on_cpu = solve_batch(&problems, &settings, &CpuEvaluator, None);
    // The same on the GPU with the merits from the host's f64 inverse dynamics (as before the
    // df64 kernel): the df64 merits must not change the answers.
    gpu.set_host_merits(true);
    let host_merits = solve_batch(&problems, &settings, gpu, None);
    gpu.set_host_merits(false);
    for (i, (g, h)) in on_gpu.iter().zip(&host_merits).enumerate() {
        let rel = (g.cost - h.cost).abs() / h.cost;
        assert!(
            rel < 1e-6,
            "instance {i}: df64 merits give {} against {}",
            g.cost,
            h.cost
        );
    }
    let mut worst = 0.0f64;
    for (i, (g, c)) in on_gpu.iter().zip(&on_cpu).enumerate() {
        assert_eq!(
            g.status,
            Status::Converged,
            "instance {i} on the GPU: {:?}",
            g.status
        );
        assert_eq!(c.status, Status::Converged);
        let rel = (g.cost - c.cost).abs() / c.cost;
        worst = worst.max(rel);
        assert!(
            rel < 1e-6,
            "instance {i}: cost {} vs {} (relative {rel:.2e})",
            g.cost,
            c.cost
        );
        assert!(
            g.constraint_violation <= 1e-6,
            "instance {i}: violation {}",
            g.constraint_violation
        );
    }
    let violation = on_gpu
        .iter()
        .map(|g| g.constraint_violation)
        .fold(0.0, f64::max);
    let iterations = |s: &[dircol::solver::Solution]| s.iter().map(|x| x.iterations).sum::<usize>();
    let share = |s: &[dircol::solver::Solution]| {
        let counts: dircol::eval::EvaluationCounts = s.iter().map(|x| &x.evaluations).sum();
        100.0 * counts.gpu_share().unwrap_or(0.0)
    };
    eprintln!(
        "cart-pole batch: worst cost difference {worst:.2e}, max violation {violation:.2e}, \
         iterations {} (gpu) vs {} (cpu) vs {} (gpu, host merits); GPU took {} requests ({} \
         knots), CPU {} requests ({} refined); GPU share {:.1}% ({:.1}% with host merits)",
        iterations(&on_gpu),
        iterations(&on_cpu),
        iterations(&host_merits),
        timings.gpu_requests,
        timings.knots,
        timings.cpu_requests,
        timings.refined,
        share(&on_gpu),
        share(&host_merits),
    );
    assert!(
        timings.gpu_requests > 0,
        "the GPU must take the Gauss-Newton evaluations"
    );
}

/// Pure Gauss-Newton (no f64 Newton refinement): every band evaluation on the GPU. Shows what
/// f32 bands alone reach; the figures go in the module doc and the README.
#[test]
fn cartpole_gauss_newton_only_on_the_gpu() {
    let Some((_guard, gpu)) = gpu() else { return };
    let problems = cartpole_batch(4);
    let settings = Settings {
        second_order: false,
        ..Settings::default()
    };
    let on_gpu = solve_batch(&problems, &settings, gpu, None);
    let on_cpu = solve_batch(&problems, &settings, &CpuEvaluator, None);
    for (g, c) in on_gpu.iter().zip(&on_cpu) {
        let rel = (g.cost - c.cost).abs() / c.cost;
        eprintln!(
            "GN only: gpu cost {:.10} ({:?}, {} it, violation {:.2e}) cpu cost {:.10} ({:?}, {} it, violation {:.2e}) relative {rel:.2e}",
            g.cost, g.status, g.iterations, g.constraint_violation, c.cost, c.status, c.iterations, c.constraint_violation
        );
        assert!(rel < 1e-4, "GN-only GPU cost {} vs CPU {}", g.cost, c.cost);
        assert!(g.constraint_violation <= 1e-6);
    }
}

/// The shipped 1024-instance swing-up batch, GPU vs CPU, with timings. Slow on the software
/// adapter: `cargo test --release --test gpu -- --ignored --nocapture`.
#[test]
#[ignore]
fn cartpole_1024_batch_timing() {
    let Some((_guard, gpu)) = gpu() else { return };
    let problems = cartpole_batch(1024);
    let settings = Settings::default();
    gpu.take_timings();
    let t = std::time::Instant::now();
    let on_gpu = solve_batch(&problems, &settings, gpu, None);
    let gpu_wall = t.elapsed();
    let tm = gpu.take_timings();
    let t = std::time::Instant::now();
    let on_cpu = solve_batch(&problems, &settings, &CpuEvaluator, None);
    let cpu_wall = t.elapsed();
    let worst = on_gpu
        .iter()
        .zip(&on_cpu)
        .map(|(g, c)| (g.cost - c.cost).abs() / c.cost)
        .fold(0.0, f64::max);
    let violation = on_gpu
        .iter()
        .map(|g| g.constraint_violation)
        .fold(0.0, f64::max);
    let converged = on_gpu.iter().filter(|g| g.converged()).count();
    eprintln!(
        "1024 swing-ups: gpu {gpu_wall:?} (converged {converged}, worst cost difference {worst:.2e}, \
         max violation {violation:.2e}; {} GPU band evaluations: host {:?}, upload {:?}, dispatch {:?}; \
         {} CPU requests {:?}), cpu {cpu_wall:?}",
        tm.gpu_requests, tm.host, tm.upload, tm.dispatch, tm.cpu_requests, tm.cpu
    );
    assert!(worst < 1e-6 && violation <= 1e-6 && converged == 1024);
}

/// A cost residual from outside the crate: the GPU host sums it as the CPU does.
#[derive(Debug)]
struct Pull {
    knot: usize,
}

impl dircol::residual::Residual for Pull {
    fn name(&self) -> &str {
        "pull"
    }
    fn window(&self) -> dircol::residual::Window {
        dircol::residual::Window::velocity(self.knot)
    }
    fn rows(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        at: &mut dircol::residual::Knots<'_>,
        value: &mut [f64],
        jacobian: Option<&mut [f64]>,
    ) {
        let (a, b) = (at.q(0)[0], at.q(1)[0]);
        value[0] = 2.0 * (a * b - 0.3);
        if let Some(j) = jacobian {
            j.fill(0.0);
            j[0] = 2.0 * b;
            j[at.model().nq()] = 2.0 * a;
        }
    }
}

#[test]
fn outside_residual_bands_match_cpu() {
    let Some((_guard, gpu)) = gpu() else { return };
    let cases: Vec<Case> = ["cartpole", "arm7"]
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let (p, q, m) = rich_problem(load(name), 12, 40 + i as u64);
            Case::new(p.with_residual(Pull { knot: 5 }), q, m)
        })
        .collect();
    let got = evaluate_all(gpu, &cases);
    let want = evaluate_all(&CpuEvaluator, &cases);
    for i in 0..cases.len() {
        compare_bands(&format!("case {i}"), &cases[i], &got[i], &want[i]);
    }
    // The residual is in both: without it the CPU's gradient differs at its knots.
    let plain: Vec<Case> = cases
        .iter()
        .map(|c| {
            let mut p = c.problem.clone();
            p.residuals.clear();
            Case::new(p, c.q.clone(), c.mult.clone())
        })
        .collect();
    let without = evaluate_all(&CpuEvaluator, &plain);
    assert_ne!(without[0].0.gradient, want[0].0.gradient);
}
