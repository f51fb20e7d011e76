//! Kernel `knot_forces` (shaders/forces.wgsl): tau at every knot of a chunk in df64 on the GPU,
//! for the merits of trial points and the residuals behind the bands, and its check against the
//! host's f64 inverse dynamics on each topology's first use.

use super::buffers::read_mapped;
use super::host;
use super::kernels::{self, InstanceRecord, Params, Topology};
use super::{scratch_for, GpuError, GpuEvaluator, State};
use crate::dynamics::unchecked::inverse_dynamics;
use crate::dynamics::JointState;
use crate::eval::Request;
use crate::problem::transcription::knot_state;
use rayon::prelude::*;

/// How far the df64 tau may be from the host's f64 tau at a checked knot, relative to the
/// larger of 1 and the knot's largest |tau_j|. df64 carries ~48 bits (~4e-15); the RNEA's sums
/// lose a few more. A compiler that broke the error-free transformations would leave f32
/// accuracy, ~1e-7.
pub(crate) const FORCES_TOLERANCE: f64 = 1e-11;

/// Knots of the first request that the check compares.
const CHECKED_KNOTS: usize = 8;

impl GpuEvaluator {
    /// Kernel `knot_forces` alone, for testing it against the CPU: tau at knots 1..T−1 of the
    /// trajectory `q` ((T+1) × nq) of `problem` ((T−1) × nv), computed in df64.
    #[doc(hidden)] // a test hook (tests/gpu.rs)
    pub fn trajectory_forces(
        &self,
        problem: &crate::problem::Problem,
        q: &[f64],
    ) -> Result<Vec<f64>, GpuError> {
        let model = &problem.model;
        let topo = Topology::require(model)?;
        let layout = crate::eval::Layout::new(problem);
        if q.len() != (layout.horizon + 1) * layout.nq {
            return Err(GpuError::Size(format!(
                "q must hold (T + 1) × {} = {} values, got {}",
                layout.nq,
                (layout.horizon + 1) * layout.nq,
                q.len()
            )));
        }
        let multipliers = crate::eval::Multipliers::new(&layout, 1.0);
        let mut out = crate::eval::Evaluation::default();
        let mut request = Request {
            problem,
            layout: &layout,
            q,
            multipliers: &multipliers,
            bands: None,
            second_order: false,
            out: &mut out,
        };
        let mut st = self.lock();
        self.chunk_forces(&mut st, &topo, &mut [&mut request], None)
    }

    /// tau_t at knots 1..T−1 of every request of `chunk` ((T−1) × nv row-major per request,
    /// concatenated in chunk order), from kernel `knot_forces`; with `perturbed`, tau at the
    /// 6nv states [`host::gradient_wide_inputs`] makes of each knot instead (their f64 steps
    /// in `steps`, (T−1)·3nv per request).
    pub(super) fn chunk_forces(
        &self,
        st: &mut State,
        topo: &Topology,
        chunk: &mut [&mut Request<'_>],
        perturbed: Option<&mut Vec<f64>>,
    ) -> Result<Vec<f64>, GpuError> {
        let nv = topo.nv;
        let stride = kernels::wide_knot_stride(nv);
        let per_knot = if perturbed.is_some() { 6 * nv } else { 1 };
        let mut wide_models = Vec::new();
        let mut seen: Vec<*const crate::model::Model> = Vec::new();
        let mut instances = Vec::with_capacity(chunk.len());
        let mut owners = Vec::new();
        for (i, r) in chunk.iter().enumerate() {
            let model = &*r.problem.model;
            let at = match seen.iter().position(|&m| std::ptr::eq(m, model)) {
                Some(at) => at,
                None => {
                    seen.push(model);
                    kernels::push_wide_model_record(model, &mut wide_models);
                    seen.len() - 1
                }
            };
            instances.push(InstanceRecord {
                model: (at * topo.model_stride()) as u32,
                horizon: r.layout.horizon as u32,
                ..Default::default()
            });
            owners.extend(std::iter::repeat_n(
                i as u32,
                (r.layout.horizon - 1) * per_knot,
            ));
        }
        let knot_count = owners.len();
        let mut knots = vec![0f32; knot_count * stride];
        let mut slices = Vec::with_capacity(chunk.len());
        let mut rest = &mut knots[..];
        for r in chunk.iter() {
            let (head, tail) = rest.split_at_mut((r.layout.horizon - 1) * per_knot * stride);
            slices.push(head);
            rest = tail;
        }
        let mut step_store = Vec::new();
        let mut step_slices: Vec<&mut [f64]> = Vec::with_capacity(chunk.len());
        if perturbed.is_some() {
            let total: usize = chunk.iter().map(|r| (r.layout.horizon - 1) * 3 * nv).sum();
            step_store = vec![0.0; total];
            let mut rest = &mut step_store[..];
            for r in chunk.iter() {
                let (head, tail) = rest.split_at_mut((r.layout.horizon - 1) * 3 * nv);
                step_slices.push(head);
                rest = tail;
            }
        } else {
            step_slices.resize_with(chunk.len(), || &mut []);
        }
        chunk
            .par_iter_mut()
            .zip(slices.par_iter_mut())
            .zip(step_slices.par_iter_mut())
            .for_each_init(
                || None,
                |slot, ((r, out), steps)| {
                    let sc = &mut scratch_for(slot, r.problem).host;
                    if per_knot == 1 {
                        host::wide_knot_inputs(r.problem, r.layout, r.q, sc, out);
                    } else {
                        host::gradient_wide_inputs(r.problem, r.layout, r.q, sc, out, steps);
                    }
                },
            );
        drop(step_slices);
        if let Some(steps) = perturbed {
            *steps = step_store;
        }
        let params = Params {
            knot_count: knot_count as u32,
            row_count: 0,
            nv: nv as u32,
            nb: topo.nb as u32,
            knot_stride: stride as u32,
            block_stride: 0,
            pad: 0,
            curvature_base: 0,
        };
        let ctx = &self.ctx;
        let b = &mut st.buffers;
        b.params.write(ctx, &[params]);
        b.topo.write(ctx, &topo.words);
        b.wide_models.write(ctx, &wide_models);
        b.instances.write(ctx, &instances);
        b.owners.write(ctx, &owners);
        b.wide_knots.write(ctx, &knots);
        // Sizes and 1.0 from a storage buffer, not the uniform (see forces.wgsl).
        let scratch = kernels::wide_scratch_stride(nv, topo.nb);
        let dims = [
            nv as u32,
            topo.nb as u32,
            1f32.to_bits(),
            knot_count as u32,
            scratch as u32,
        ];
        b.wide_dims.write(ctx, &dims);
        b.wide_scratch
            .ensure(ctx, (knot_count * scratch * 4) as u64);
        let bytes = (knot_count * 2 * nv * 4) as u64;
        b.forces.ensure(ctx, bytes);
        b.staging.ensure(ctx, bytes);
        self.pipelines(st, topo.class())?;
        let pipeline = &st.pipelines[&topo.class()].knot_forces;
        let group = st.buffers.bind_group(
            ctx,
            &pipeline.get_bind_group_layout(0),
            &[0, 1, 3, 4, 8, 9, 10, 11, 12],
        );
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("dircol forces"),
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &group, &[]);
            let max_groups = ctx.limits.max_compute_workgroups_per_dimension;
            let (x, y) = kernels::workgroups(knot_count, max_groups);
            pass.dispatch_workgroups(x, y, 1);
        }
        encoder.copy_buffer_to_buffer(
            st.buffers.forces.buffer(),
            0,
            st.buffers.staging.buffer(),
            0,
            bytes,
        );
        ctx.queue.submit([encoder.finish()]);
        read_mapped(ctx, st.buffers.staging.buffer(), bytes, |raw| {
            raw.chunks_exact(2).map(kernels::join).collect()
        })
    }
}

/// The largest gap between `forces` (tau of the request's knots 1..T−1) and the host's f64
/// inverse dynamics over its first [`CHECKED_KNOTS`] knots, each relative to the larger of 1
/// and that knot's largest |tau_j|.
pub(crate) fn forces_gap(r: &Request<'_>, forces: &[f64]) -> f64 {
    let (problem, layout) = (r.problem, r.layout);
    let (n, h) = (layout.nq, problem.timestep);
    let mut ws = crate::dynamics::Workspace::new(&problem.model);
    let (mut v, mut a, mut tau) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut gap = 0.0f64;
    for t in 1..layout.horizon.min(CHECKED_KNOTS + 1) {
        knot_state(r.q, n, t, h, &mut v, &mut a);
        let q_t = &r.q[t * n..(t + 1) * n];
        inverse_dynamics(
            &problem.model,
            &mut ws,
            JointState::new(q_t, &v, &a),
            &mut tau,
        );
        let got = &forces[(t - 1) * n..t * n];
        let scale = tau.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (x, y) in got.iter().zip(&tau) {
            let d = (x - y).abs() / scale;
            // A NaN on either side where the other is finite fails the check.
            gap = if d.is_nan() && x.is_nan() != y.is_nan() {
                f64::INFINITY
            } else if d.is_nan() {
                gap
            } else {
                gap.max(d)
            };
        }
    }
    gap
}
