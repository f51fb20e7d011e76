//! The GPU evaluator: WGSL compute kernels (`shaders/*.wgsl`) run through wgpu evaluate the
//! Jacobian blocks and Gauss-Newton bands of many instances at once; the block-tridiagonal solve
//! stays on the CPU. Without a hardware GPU it runs on the software adapter (Mesa's llvmpipe
//! through Vulkan), which is a correctness path, not a fast one.
//!
//! # Data flow of one [`Evaluator::evaluate`] call
//!
//! 1. Requests are split: those whose model fits the kernels (16 dofs, 64 bodies, a body's
//!    joints consecutive: [`GpuEvaluator::supports`]) go to the GPU, grouped by kernel topology
//!    (models of one topology may differ in every parameter: masses, inertias, frames, axes,
//!    armature, damping, springs, gravity, and in horizon and time step) and by kind: merit only
//!    (trial points), Gauss-Newton bands, or bands with `second_order` (the Newton phase).
//!    Unsupported models run on the CPU evaluator's code.
//! 2. GPU, df64: kernel `knot_forces` (shaders/forces.wgsl; one invocation per instance × knot)
//!    computes τ_t by forward kinematics and the RNEA in double-f32 arithmetic from inputs the
//!    host formed in f64 (v_t, a_t by differences, the hinge angles' sine and versine). Only τ
//!    comes back.
//! 3. Host, f64, in parallel: from that τ, the merit, cost, violation and constraint values
//!    (the CPU evaluator's own code, `cpu::evaluate_merit_from_forces`; no RNEA on the host)
//!    and for bands the residual weights w, s per knot (`host.rs`). A trial point is done here.
//! 4. GPU, f32: kernel `knot_blocks` (one invocation per instance × knot: forward kinematics,
//!    RNEA, ∂τ/∂q, ∂τ/∂v, M; for Newton also at q_t ± ε_k e_k and v_t + δ_k e_k), then kernel
//!    `assemble_bands` (one invocation per instance × knot pair × row: gathers the three
//!    overlapping knot windows of JᵀJ and Jᵀr into the paired blocks, no atomics), and for
//!    Newton kernel `knot_curvature` (the weighted (q, v, a) Hessian columns of each knot from
//!    differences of those blocks, shaders/curvature.wgsl). Only the bands (and the columns)
//!    come back.
//! 5. Host: widen to f64, add the Newton curvature in the knot windows, the target terms and the
//!    pinned-knot identity rows. Where the f32 gradient is mostly rounding (near a stationary
//!    point; `chunks::GRADIENT_NOISE_LIMIT`) the dynamics rows' gradient is formed again in
//!    df64: central differences of s·τ with kernel `knot_forces` at 6nv moved states a knot
//!    (`host::df64_gradient`, ~1e-10 relative against f32's ~1e-7). Where even that is mostly
//!    rounding, the request is evaluated again on the CPU in f64: the f64 refinement. The
//!    request's
//!    [`Evaluation::device`](crate::eval::Evaluation::device) becomes
//!    [`Device::Gpu`](crate::eval::Device::Gpu) (everything evaluated on the CPU says
//!    [`Device::Cpu`](crate::eval::Device::Cpu)), which the solver counts per instance
//!    ([`crate::solver::Solution::evaluations`]).
//!
//! Buffers persist across calls and grow when needed; a group larger than the adapter's
//! `max_storage_buffer_binding_size` / `max_buffer_size` (capped at 1 GiB) runs in chunks.
//!
//! # Precision
//!
//! WGSL computes in f32. What needs f64 gets f64 or df64:
//!
//! - v = Δq/h and a = Δ²q/h² are formed in f64 before upload (in f32 the second difference of
//!   q ≈ π at h = 0.02 would carry errors of ~1e-3 rad/s²).
//! - τ for the merits and residuals is df64 (~48 bits): the augmented-Lagrangian rows are
//!   √ρ (c + λ/ρ) with ρ up to 1e8, and an f32 c (errors ~1e-6 N·m) would swamp both the
//!   multiplier and the gain ratio near convergence. On every shipped model the df64 τ is
//!   within 8e-14 of the f64 RNEA, relative to the knot's largest force (tests/gpu.rs). Each
//!   topology's first evaluation checks it against the host's RNEA at a few knots
//!   (`forces::FORCES_TOLERANCE`, 1e-11); a driver whose compiler broke the error-free
//!   transformations would fail that check, and its merits then stay on the host.
//! - The gradient weights s = Σ coef·r are f64 values rounded once to f32.
//! - The f32 parts are the derivative blocks, hence H (a model of the merit's curvature, whose
//!   relative error of ~1e-6 only perturbs the step) and g = Σ dtauᵀ s, whose error of
//!   ~1e-7·|dtau|·|s| displaces the fixed point of pure Gauss-Newton slightly.
//! - The Newton curvature is f32 too: central differences of the blocks in q (truncation
//!   ~ε², rounding ~1e-5/ε of the blocks' scale) and a difference in v (exact but for rounding).
//!   The Newton bands agree with the CPU's to ≤ 2.5e-5 of max |H| on the shipped models.
//! - Near a stationary point of an augmented-Lagrangian subproblem ∇f and λ·∇c nearly cancel
//!   and the f32 gradient is mostly rounding; without a remedy the solver creeps (5× the
//!   iterations on the cart-pole). Such bands get the df64 gradient, and where that is still
//!   mostly rounding they are evaluated again on the CPU in f64 (the f64 refinement).
//!
//! Measured on the 16 cart-pole swing-ups to goals x ∈ [−1, 1] of tests/gpu.rs (llvmpipe; the
//! CPU evaluator takes 266 iterations with its SQP endgame, which the GPU evaluator lacks):
//!
//! | strategy | cost vs CPU (relative) | violation | iterations | GPU share |
//! | --- | --- | --- | --- | --- |
//! | f32 bands and curvature, df64 merits and gradient refinement, f64 refinement (default) | ≤ 1.5e-9 | ≤ 5.1e-9 | 735 | 86.8% |
//! | the same without the df64 gradient | ≤ 8.5e-10 | ≤ 3.3e-9 | 670 | 77.2% |
//! | the same without any refinement | ≤ 1.4e-8 | ≤ 9.0e-9 | 3535 | 100% |
//! | f32 Gauss-Newton bands, merits and Newton phase on the CPU (before) | ≤ 1.8e-9 | ≤ 8.2e-9 | 649 | 25.9% |
//!
//! So f32 bands with f64-accurate residuals reach the CPU's optimum; the f64 refinement buys
//! convergence (the stationarity test), not the accuracy. Per
//! kernel, the f32 blocks agree with the f64 dynamics to ≤ 1e-5 of each block's largest entry
//! and the bands to ≤ 1.1e-6 of max |H| on every shipped model.

mod bench;
mod buffers;
mod chunks;
mod context;
mod forces;
mod host;
#[doc(hidden)] // public for tests/gpu.rs only (the shader sources and their line map)
pub mod kernels;

pub use bench::{bench_problems, benchmark, BenchReport, PhaseTimes};
pub use context::{AdapterSummary, GpuError, GpuOptions};

use context::GpuContext;

use super::cpu::{self, Scratch};
use super::{Evaluator, Request};
use crate::dynamics::Derivatives;
use crate::model::Model;
use buffers::{read_mapped, Buffers};
use chunks::Kind;
use host::HostScratch;
use kernels::{InstanceRecord, Params, SizeClass, Topology};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Where the time of GPU evaluations went, summed since the last [`GpuEvaluator::take_timings`].
/// Without [`GpuOptions::profile`] the transfers overlap the kernels: `upload` is then the time
/// to queue the writes and `dispatch` runs from submit to the mapped readback.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timings {
    /// Host f64 work: merits, knot inputs, widening the bands, targets and pins.
    pub host: Duration,
    /// Writing the knot inputs (and, when they changed, the model records) to the device.
    pub upload: Duration,
    /// The two kernels, from submit to completion.
    pub dispatch: Duration,
    /// Mapping the bands and copying them back.
    pub readback: Duration,
    /// Knots (instance × t) evaluated on the GPU: bands, and trial points' merits.
    pub knots: u64,
    /// Time spent on requests the GPU does not take (Newton steps, unsupported models).
    pub cpu: Duration,
    /// Requests evaluated on the GPU.
    pub gpu_requests: u64,
    /// Requests evaluated on the CPU.
    pub cpu_requests: u64,
    /// Of those, bands requests evaluated again on the CPU because their f32 gradient was
    /// mostly rounding (near a stationary point: the f64 refinement).
    pub refined: u64,
}

struct Pipelines {
    knot_blocks: wgpu::ComputePipeline,
    assemble: wgpu::ComputePipeline,
    knot_forces: wgpu::ComputePipeline,
    curvature: wgpu::ComputePipeline,
}

struct State {
    /// Test hook: a smaller chunk limit (floats per buffer) than the adapter's.
    max_chunk_floats: Option<usize>,
    pipelines: HashMap<SizeClass, Pipelines>,
    buffers: Buffers,
    timings: Timings,
    /// Topologies whose df64 forces kernel agreed with the host's f64 inverse dynamics at
    /// their first use, and those where it did not (their merits stay on the host).
    forces_checked: std::collections::HashSet<Topology>,
    forces_on_host: std::collections::HashSet<Topology>,
    /// Test and measurement hook: merits (and the residuals of the bands) from the host's
    /// inverse dynamics instead of the df64 kernel ([`GpuEvaluator::set_host_merits`]).
    host_merits: bool,
    /// Test hook: every bands request takes the df64 gradient and keeps it
    /// ([`GpuEvaluator::set_always_df64_gradient`]).
    always_df64_gradient: bool,
}

/// Per-thread scratch of both halves, for one (nv, nu).
struct ThreadScratch {
    key: (usize, usize),
    cpu: Scratch,
    host: HostScratch,
}

fn scratch_for<'s>(
    slot: &'s mut Option<ThreadScratch>,
    problem: &crate::problem::Problem,
) -> &'s mut ThreadScratch {
    let key = (problem.model.nv(), problem.model.nu());
    if slot
        .as_ref()
        .is_none_or(|s| s.key != key || !s.host.fits(problem))
    {
        *slot = Some(ThreadScratch {
            key,
            cpu: Scratch::new(problem),
            host: HostScratch::new(problem),
        });
    }
    slot.as_mut().expect("just filled")
}

/// The GPU evaluator. See the module documentation.
///
/// # Example
///
/// ```no_run
/// use dircol::eval::gpu::{GpuEvaluator, GpuOptions};
/// use dircol::eval::Evaluator;
///
/// match GpuEvaluator::new(GpuOptions::default()) {
///     Ok(gpu) => println!("evaluating on {}", gpu.describe()),
///     Err(e) => println!("CPU only: {e}"),
/// }
/// ```
pub struct GpuEvaluator {
    ctx: GpuContext,
    profile: AtomicBool,
    state: Mutex<State>,
}

impl GpuEvaluator {
    /// Opens the device (hardware first, then the software fallback).
    pub fn new(options: GpuOptions) -> Result<GpuEvaluator, GpuError> {
        let ctx = GpuContext::new(&options)?;
        Ok(GpuEvaluator {
            ctx,
            profile: AtomicBool::new(options.profile),
            state: Mutex::new(State {
                max_chunk_floats: None,
                pipelines: HashMap::new(),
                buffers: Buffers::new(),
                timings: Timings::default(),
                forces_checked: Default::default(),
                forces_on_host: Default::default(),
                host_merits: false,
                always_df64_gradient: false,
            }),
        })
    }

    /// The adapter the evaluator runs on.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.ctx.adapter
    }

    /// Whether the kernels can evaluate `model` (else its requests run on the CPU).
    pub fn supports(model: &Model) -> bool {
        Topology::of(model).is_some()
    }

    /// Turns [`GpuOptions::profile`] on or off.
    pub fn set_profile(&self, on: bool) {
        self.profile.store(on, Ordering::Relaxed);
    }

    /// Whether [`GpuOptions::profile`] is on.
    pub fn profiling(&self) -> bool {
        self.profile.load(Ordering::Relaxed)
    }

    /// Caps every chunk's buffers at `floats` f32 values (below the adapter's limit), so that
    /// tests can exercise the chunking with small batches. `None` restores the adapter's limit.
    pub fn set_max_chunk_floats(&self, floats: Option<usize>) {
        self.lock().max_chunk_floats = floats;
    }

    /// With `true`, merits and the residuals behind the bands come from the host's f64 inverse
    /// dynamics (every knot through the CPU's RNEA, as before the df64 kernel), and trial
    /// points run on the CPU; `false` (the default) computes tau in df64 on the GPU.
    pub fn set_host_merits(&self, on: bool) {
        self.lock().host_merits = on;
    }

    /// Test hook: with `true`, every bands request's dynamics gradient is computed again in
    /// df64 (central differences of s·τ with the df64 forces kernel) and kept, however small its
    /// f32 rounding; `false` (the default) does so only where the f32 gradient is mostly
    /// rounding.
    #[doc(hidden)] // a test hook (tests/gpu.rs)
    pub fn set_always_df64_gradient(&self, on: bool) {
        self.lock().always_df64_gradient = on;
    }

    /// Returns and resets the accumulated [`Timings`].
    pub fn take_timings(&self) -> Timings {
        std::mem::take(&mut self.lock().timings)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Kernel `knot_blocks` alone, for testing it against the CPU: τ, ∂τ/∂q, ∂τ/∂v and M at each
    /// of the states (q, v, a given as count × nv, row-major), computed in f32.
    #[doc(hidden)] // a test hook (tests/gpu.rs)
    pub fn knot_derivatives(
        &self,
        model: &Model,
        q: &[f64],
        v: &[f64],
        a: &[f64],
    ) -> Result<Vec<Derivatives>, GpuError> {
        let topo = Topology::require(model)?;
        let nv = topo.nv;
        if q.len() % nv != 0 || v.len() != q.len() || a.len() != q.len() {
            return Err(GpuError::Size(format!(
                "q, v and a must each hold count × {nv} values, got {}, {} and {}",
                q.len(),
                v.len(),
                a.len()
            )));
        }
        let count = q.len() / nv;
        let mut records = Vec::new();
        kernels::push_model_record(model, &mut records);
        let inst = [InstanceRecord {
            horizon: count as u32 + 1,
            ..Default::default()
        }];
        let mut knots = vec![0f32; count * kernels::knot_stride(nv)];
        for (k, rec) in knots.chunks_exact_mut(kernels::knot_stride(nv)).enumerate() {
            for (f, src) in [q, v, a].iter().enumerate() {
                for i in 0..nv {
                    rec[f * nv + i] = src[k * nv + i] as f32;
                }
            }
        }
        let owners = vec![0u32; count];
        let mut st = self.lock();
        let st = &mut *st;
        let block_stride = kernels::block_stride(nv);
        let bytes = (count * block_stride * 4) as u64;
        self.upload(st, &topo, &records, &inst, &owners, &knots, count, 0, 0, 0)?;
        st.buffers.staging.ensure(&self.ctx, bytes);
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        self.encode_kernels(st, &topo, &mut encoder, count, 0, 0)?;
        encoder.copy_buffer_to_buffer(
            st.buffers.blocks.buffer(),
            0,
            st.buffers.staging.buffer(),
            0,
            bytes,
        );
        self.ctx.queue.submit([encoder.finish()]);
        read_mapped(&self.ctx, st.buffers.staging.buffer(), bytes, |raw| {
            raw.chunks_exact(block_stride)
                .map(|b| {
                    let wide = |s: &[f32]| s.iter().map(|&x| x as f64).collect::<Vec<f64>>();
                    let n2 = nv * nv;
                    Derivatives {
                        tau: wide(&b[..nv]),
                        dtau_dq: wide(&b[nv..nv + n2]),
                        dtau_dv: wide(&b[nv + n2..nv + 2 * n2]),
                        mass_matrix: wide(&b[nv + 2 * n2..nv + 3 * n2]),
                    }
                })
                .collect()
        })
    }

    /// Compiles (once per size class) and returns the pipelines.
    fn pipelines<'s>(
        &self,
        st: &'s mut State,
        class: SizeClass,
    ) -> Result<&'s Pipelines, GpuError> {
        if let std::collections::hash_map::Entry::Vacant(slot) = st.pipelines.entry(class) {
            let device = &self.ctx.device;
            let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("dircol kernels"),
                source: wgpu::ShaderSource::Wgsl(kernels::shader_source(class).into()),
            });
            let make = |entry: &str| {
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: None,
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                })
            };
            let pipelines = Pipelines {
                knot_blocks: make("knot_blocks"),
                assemble: make("assemble_bands"),
                knot_forces: make("knot_forces"),
                curvature: make("knot_curvature"),
            };
            if let Some(e) = pollster::block_on(scope.pop()) {
                return Err(GpuError::Runtime(format!("compiling the kernels: {e}")));
            }
            slot.insert(pipelines);
        }
        Ok(&st.pipelines[&class])
    }

    /// Writes the inputs of one dispatch and makes room for its outputs.
    #[allow(clippy::too_many_arguments)]
    fn upload(
        &self,
        st: &mut State,
        topo: &Topology,
        models: &[f32],
        instances: &[InstanceRecord],
        owners: &[u32],
        knots: &[f32],
        knot_count: usize,
        row_count: usize,
        band_floats: usize,
        curvature_base: usize,
    ) -> Result<(), GpuError> {
        let nv = topo.nv;
        let params = Params {
            knot_count: knot_count as u32,
            row_count: row_count as u32,
            nv: nv as u32,
            nb: topo.nb as u32,
            knot_stride: kernels::knot_stride(nv) as u32,
            block_stride: kernels::block_stride(nv) as u32,
            pad: 0,
            curvature_base: curvature_base as u32,
        };
        let ctx = &self.ctx;
        let b = &mut st.buffers;
        b.params.write(ctx, &[params]);
        b.topo.write(ctx, &topo.words);
        b.models.write(ctx, models);
        b.instances.write(ctx, instances);
        b.owners.write(ctx, owners);
        b.knots.write(ctx, knots);
        b.blocks
            .ensure(ctx, (knot_count * kernels::block_stride(nv) * 4) as u64);
        b.bands.ensure(ctx, (band_floats * 4) as u64);
        b.curvature
            .ensure(ctx, (curvature_base * 6 * nv * nv * 4) as u64);
        Ok(())
    }

    /// Records kernel `knot_blocks` over `knot_count` items, `assemble_bands` over `row_count`
    /// rows (when > 0), and `knot_curvature` over the first `curvature_base` items (when > 0).
    fn encode_kernels(
        &self,
        st: &mut State,
        topo: &Topology,
        encoder: &mut wgpu::CommandEncoder,
        knot_count: usize,
        row_count: usize,
        curvature_base: usize,
    ) -> Result<(), GpuError> {
        let max_groups = self.ctx.limits.max_compute_workgroups_per_dimension;
        self.pipelines(st, topo.class())?;
        let p = &st.pipelines[&topo.class()];
        let group_a = st.buffers.bind_group(
            &self.ctx,
            &p.knot_blocks.get_bind_group_layout(0),
            &[0, 1, 2, 3, 4, 5, 6],
        );
        let group_b = (row_count > 0).then(|| {
            st.buffers.bind_group(
                &self.ctx,
                &p.assemble.get_bind_group_layout(0),
                &[0, 3, 4, 5, 6, 7],
            )
        });
        let group_c = (curvature_base > 0).then(|| {
            st.buffers.bind_group(
                &self.ctx,
                &p.curvature.get_bind_group_layout(0),
                &[0, 5, 6, 13],
            )
        });
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("dircol"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&p.knot_blocks);
        pass.set_bind_group(0, &group_a, &[]);
        let (x, y) = kernels::workgroups(knot_count, max_groups);
        pass.dispatch_workgroups(x, y, 1);
        if let Some(group_b) = &group_b {
            pass.set_pipeline(&p.assemble);
            pass.set_bind_group(0, group_b, &[]);
            let (x, y) = kernels::workgroups(row_count, max_groups);
            pass.dispatch_workgroups(x, y, 1);
        }
        if let Some(group_c) = &group_c {
            pass.set_pipeline(&p.curvature);
            pass.set_bind_group(0, group_c, &[]);
            let items = curvature_base * 2 * topo.nv;
            let (x, y) = kernels::workgroups(items, max_groups);
            pass.dispatch_workgroups(x, y, 1);
        }
        Ok(())
    }
}

/// Evaluates requests with the CPU evaluator's code, in parallel.
pub(super) fn evaluate_on_cpu(requests: &mut [&mut Request<'_>]) {
    requests.par_iter_mut().for_each_init(
        || None,
        |slot, r| {
            let sc = scratch_for(slot, r.problem);
            evaluate_request_on_cpu(r, true, &mut sc.cpu);
        },
    );
}

/// The CPU evaluator's code on one request: its merits, and its bands (and Newton curvature
/// where it asks for them) if `with_bands`.
fn evaluate_request_on_cpu(r: &mut Request<'_>, with_bands: bool, sc: &mut Scratch) {
    let (bands, second_order) = match with_bands {
        true => (r.bands.as_deref_mut(), r.second_order),
        false => (None, false),
    };
    let (problem, layout, q, multipliers) = (r.problem, r.layout, r.q, r.multipliers);
    cpu::evaluate_instance(
        problem,
        layout,
        q,
        multipliers,
        bands,
        second_order,
        r.out,
        sc,
    );
}

impl Evaluator for GpuEvaluator {
    fn describe(&self) -> String {
        format!(
            "gpu: {} (f32 bands and curvature, df64 merits and refined gradients; f64 refinement on the CPU)",
            self.ctx.adapter
        )
    }

    fn evaluate(&self, requests: &mut [Request<'_>]) {
        let mut on_cpu = Vec::new();
        // Groups by topology and kind. With the host-merits hook, only Gauss-Newton bands.
        let mut groups: HashMap<(Topology, Kind), Vec<&mut Request<'_>>> = HashMap::new();
        let host_merits = self.lock().host_merits;
        for r in requests.iter_mut() {
            let kind = match (r.bands.is_some(), r.second_order) {
                (false, _) => Kind::Merits,
                (true, false) => Kind::Bands,
                (true, true) => Kind::Newton,
            };
            let taken = kind == Kind::Bands || !host_merits;
            match taken.then(|| Topology::of(&r.problem.model)).flatten() {
                Some(topo) => groups.entry((topo, kind)).or_default().push(r),
                None => on_cpu.push(r),
            }
        }
        let t0 = Instant::now();
        let cpu_count = on_cpu.len();
        evaluate_on_cpu(&mut on_cpu);
        let cpu_time = t0.elapsed();
        let mut st = self.lock();
        st.timings.cpu_requests += cpu_count as u64;
        st.timings.cpu += cpu_time;
        for ((topo, kind), mut group) in groups {
            if let Err(e) = self.evaluate_group(&mut st, &topo, kind, &mut group) {
                // The device failed (lost, out of memory): these requests still get answers.
                eprintln!("dircol: GPU evaluation failed ({e}); evaluating on the CPU");
                evaluate_on_cpu(&mut group);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without an adapter this skips (unless `DIRCOL_REQUIRE_GPU=1`, as in tests/gpu.rs).
    #[test]
    fn knot_derivatives_refuses_mismatched_lengths() {
        let gpu = match GpuEvaluator::new(GpuOptions::default()) {
            Ok(gpu) => gpu,
            Err(e) if std::env::var("DIRCOL_REQUIRE_GPU").is_ok_and(|v| v == "1") => {
                panic!("DIRCOL_REQUIRE_GPU=1 but {e}")
            }
            Err(_) => return,
        };
        let model = crate::model::random::random_tree(3, 1);
        let nv = model.nv();
        let good = vec![0.0; 2 * nv];
        let short = vec![0.0; 2 * nv - 1];
        for (q, v, a) in [
            (&short, &short, &short),
            (&good, &short, &good),
            (&good, &good, &short),
        ] {
            match gpu.knot_derivatives(&model, q, v, a) {
                Err(GpuError::Size(message)) => assert!(message.contains("count ×"), "{message}"),
                other => panic!("expected a size error, got {:?}", other.map(|d| d.len())),
            }
        }
        assert_eq!(
            gpu.knot_derivatives(&model, &good, &good, &good)
                .unwrap()
                .len(),
            2
        );
    }
}
