//! Running one topology group: splitting it into chunks that fit the adapter's binding limits,
//! the host f64 half of each chunk, upload, both kernels, readback and the host finish.

use super::buffers::{read_mapped, wait};
use super::host;
use super::kernels::{self, InstanceRecord, Topology};
use super::{cpu, forces, scratch_for, GpuError, GpuEvaluator, State};
use crate::eval::{Device, Request};
use crate::model::Model;
use rayon::prelude::*;
use std::collections::HashMap;
use std::time::Instant;

/// The largest rounding share of the f32 gradient ([`host::finish_bands`]'s bound ‖δg‖/‖g‖)
/// at which GPU bands are used as they are. Beyond it, near a stationary point, the dynamics
/// rows' gradient is computed again in df64 on the GPU ([`host::df64_gradient`]), and where
/// that is not precise enough either ([`DF64_NOISE_LIMIT`]), the request is evaluated on the
/// CPU in f64 (the f64 refinement), so that the solver's stationarity test can be met.
///
/// The shipped pair (0.1, then 0.01) was chosen on the 16 cart-pole swing-ups of tests/gpu.rs:
/// 735 iterations, 173 CPU requests, 86.8% of the knot evaluations on the GPU; the table of
/// the pairs tried is in docs/design/gpu.md. Without any refinement the solver creeps (3535
/// iterations): once the augmented Lagrangian's λ·∇c and ∇f nearly cancel, the f32 gradient is
/// rounding.
pub(super) const GRADIENT_NOISE_LIMIT: f64 = 1e-1;

/// The largest rounding share of the df64 gradient ([`host::DF64_GRADIENT_ROUNDING`]) at which
/// the GPU's bands are kept; see [`GRADIENT_NOISE_LIMIT`].
pub(super) const DF64_NOISE_LIMIT: f64 = 1e-2;

/// What a group of requests asks of the GPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Kind {
    /// Merits only (trial points): kernel `knot_forces`.
    Merits,
    /// Gauss-Newton bands: then `knot_blocks` and `assemble_bands`.
    Bands,
    /// Bands with the Newton curvature: `knot_blocks` also at 3nv perturbed states a knot,
    /// then `knot_curvature`.
    Newton,
}

impl GpuEvaluator {
    /// Splits one topology group of one [`Kind`] into chunks that fit the binding limits and
    /// runs them.
    pub(super) fn evaluate_group(
        &self,
        st: &mut State,
        topo: &Topology,
        kind: Kind,
        reqs: &mut [&mut Request<'_>],
    ) -> Result<(), GpuError> {
        let nv = topo.nv;
        let adapter_max = self.ctx.max_binding() as usize / 4;
        let max = st
            .max_chunk_floats
            .map_or(adapter_max, |m| m.min(adapter_max));
        let mut start = 0;
        while start < reqs.len() {
            let (mut knots, mut rows, mut band) = (0usize, 0usize, 0usize);
            let mut end = start;
            while end < reqs.len() {
                let layout = reqs[end].layout;
                let (k, r, b) = match kind {
                    Kind::Bands | Kind::Newton => (
                        layout.horizon - 1,
                        layout.pairs * 2 * nv,
                        kernels::band_len(nv, layout.horizon),
                    ),
                    Kind::Merits => (layout.horizon - 1, 0, 0),
                };
                let (k2, r2, b2) = (knots + k, rows + r, band + b);
                // Knot items of kernel `knot_blocks` (the perturbed ones too) and the
                // curvature columns.
                let (items, columns) = match kind {
                    Kind::Newton => (k2 * (1 + 3 * nv), k2 * 6 * nv * nv),
                    _ => (k2, 0),
                };
                // The largest buffers: blocks, knot records, bands with the curvature columns,
                // owners; the df64 kernel's knot records and scratch; its (double) model records.
                let fits = items * kernels::block_stride(nv) <= max
                    && items * kernels::knot_stride(nv) <= max
                    && b2 + columns <= max
                    && items + r2 <= max
                    && k2 * kernels::wide_knot_stride(nv) <= max
                    && k2 * kernels::wide_scratch_stride(nv, topo.nb) <= max
                    && 2 * (end - start + 1) * topo.model_stride() <= max;
                if !fits {
                    if end == start {
                        return Err(GpuError::Unsupported(format!(
                            "one instance needs more than {} floats",
                            max
                        )));
                    }
                    break;
                }
                (knots, rows, band) = (k2, r2, b2);
                end += 1;
            }
            self.run_chunk(st, topo, kind, &mut reqs[start..end], knots, rows, band)?;
            start = end;
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn run_chunk(
        &self,
        st: &mut State,
        topo: &Topology,
        kind: Kind,
        chunk: &mut [&mut Request<'_>],
        knot_count: usize,
        row_count: usize,
        band_floats: usize,
    ) -> Result<(), GpuError> {
        let nv = topo.nv;
        let profile = self.profiling();
        let t0 = Instant::now();
        let mut models = Vec::new();
        let mut model_at: HashMap<*const Model, u32> = HashMap::new();
        let mut instances = Vec::with_capacity(chunk.len());
        let mut owners = Vec::with_capacity(knot_count + row_count);
        let (mut knot_base, mut row_base, mut out_base) = (0usize, 0usize, 0usize);
        for (i, r) in chunk.iter().enumerate() {
            let model = &*r.problem.model;
            let at = *model_at.entry(model as *const Model).or_insert_with(|| {
                let at = models.len() as u32;
                kernels::push_model_record(model, &mut models);
                at
            });
            let (t, h) = (r.layout.horizon, r.problem.timestep);
            instances.push(InstanceRecord {
                model: at,
                knot_base: knot_base as u32,
                horizon: t as u32,
                pairs: r.layout.pairs as u32,
                row_base: row_base as u32,
                out_base: out_base as u32,
                ih: (1.0 / h) as f32,
                ih2: (1.0 / (h * h)) as f32,
            });
            owners.extend(std::iter::repeat_n(i as u32, t - 1));
            knot_base += t - 1;
            row_base += r.layout.pairs * 2 * nv;
            out_base += kernels::band_len(nv, t);
        }
        // Owners of the perturbed items (Newton), then of the assembly rows.
        let newton = kind == Kind::Newton;
        if newton {
            for (i, r) in chunk.iter().enumerate() {
                owners.extend(std::iter::repeat_n(
                    i as u32,
                    (r.layout.horizon - 1) * 3 * nv,
                ));
            }
        }
        if kind != Kind::Merits {
            for (i, r) in chunk.iter().enumerate() {
                owners.extend(std::iter::repeat_n(i as u32, r.layout.pairs * 2 * nv));
            }
        }
        // tau of every knot in df64 on the GPU, unless this topology failed its check.
        let t_forces = Instant::now();
        let use_kernel = !st.host_merits && !st.forces_on_host.contains(topo);
        let mut forces = match use_kernel {
            true => Some(self.chunk_forces(st, topo, chunk, None)?),
            false => None,
        };
        if let Some(tau) = forces
            .as_ref()
            .filter(|_| !st.forces_checked.contains(topo))
        {
            let gap = forces::forces_gap(chunk[0], tau);
            if gap <= forces::FORCES_TOLERANCE {
                st.forces_checked.insert(topo.clone());
            } else {
                eprintln!(
                    "dircol: the GPU's df64 forces are {gap:.1e} (relative) from the CPU's \
                     on this adapter; merits stay on the CPU"
                );
                st.forces_on_host.insert(topo.clone());
                forces = None;
            }
        }
        let forces_time = t_forces.elapsed();
        let mut force_slices = Vec::with_capacity(chunk.len());
        if let Some(tau) = forces.as_deref() {
            let mut rest = tau;
            for r in chunk.iter() {
                let (head, tail) = rest.split_at((r.layout.horizon - 1) * nv);
                force_slices.push(Some(head));
                rest = tail;
            }
        } else {
            force_slices.resize(chunk.len(), None);
        }
        let device = match forces.is_some() {
            true => Device::Gpu,
            false => Device::Cpu,
        };
        if kind == Kind::Merits {
            // Trial points: the merits from the kernel's tau (no RNEA on the host).
            let t0 = Instant::now();
            chunk
                .par_iter_mut()
                .zip(force_slices.par_iter())
                .for_each_init(
                    || None,
                    |slot, (r, tau)| {
                        let sc = scratch_for(slot, r.problem);
                        match tau {
                            Some(tau) => {
                                let (p, l, q, m) = (r.problem, r.layout, r.q, r.multipliers);
                                cpu::evaluate_merit_from_forces(p, l, q, m, tau, r.out, &mut sc.cpu)
                            }
                            None => super::evaluate_request_on_cpu(r, false, &mut sc.cpu),
                        }
                        r.out.device = device;
                    },
                );
            let tm = &mut st.timings;
            tm.host += t0.elapsed();
            tm.dispatch += forces_time;
            match device {
                Device::Gpu => {
                    tm.gpu_requests += chunk.len() as u64;
                    tm.knots += knot_count as u64;
                }
                Device::Cpu => tm.cpu_requests += chunk.len() as u64,
            }
            return Ok(());
        }
        // Host f64 half: merits (the CPU evaluator's own code) and the knot inputs, then for
        // Newton the perturbed records after all of them.
        let stride = kernels::knot_stride(nv);
        let extra = if newton { 3 * nv } else { 0 };
        let item_count = knot_count * (1 + extra);
        let mut knots = vec![0f32; item_count * stride];
        let mut slices = Vec::with_capacity(chunk.len());
        let (mut rest, mut rest_extra) = knots.split_at_mut(knot_count * stride);
        for r in chunk.iter() {
            let len = (r.layout.horizon - 1) * stride;
            let (head, tail) = rest.split_at_mut(len);
            let (extra_head, extra_tail) = rest_extra.split_at_mut(len * extra);
            slices.push((head, extra_head));
            rest = tail;
            rest_extra = extra_tail;
        }
        chunk
            .par_iter_mut()
            .zip(slices.par_iter_mut())
            .zip(force_slices.par_iter())
            .for_each_init(
                || None,
                |slot, ((r, (out, out_extra)), tau)| {
                    let sc = scratch_for(slot, r.problem);
                    let (p, l, q, m) = (r.problem, r.layout, r.q, r.multipliers);
                    match tau {
                        Some(tau) => {
                            cpu::evaluate_merit_from_forces(p, l, q, m, tau, r.out, &mut sc.cpu)
                        }
                        None => super::evaluate_request_on_cpu(r, false, &mut sc.cpu),
                    }
                    host::knot_inputs(p, l, q, m, *tau, &mut sc.host, out);
                    if newton {
                        host::curvature_inputs(nv, out, out_extra);
                    }
                },
            );
        let t1 = Instant::now();
        self.upload(
            st,
            topo,
            &models,
            &instances,
            &owners,
            &knots,
            item_count,
            row_count,
            band_floats,
            if newton { knot_count } else { 0 },
        )?;
        let column_floats = if newton { knot_count * 6 * nv * nv } else { 0 };
        let bytes = (band_floats * 4) as u64;
        let column_bytes = (column_floats * 4) as u64;
        st.buffers.staging.ensure(&self.ctx, bytes + column_bytes);
        if profile {
            self.ctx.queue.submit([]);
            wait(&self.ctx)?;
        }
        let t2 = Instant::now();
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        let curvature_base = if newton { knot_count } else { 0 };
        self.encode_kernels(
            st,
            topo,
            &mut encoder,
            item_count,
            row_count,
            curvature_base,
        )?;
        if profile {
            self.ctx.queue.submit([encoder.finish()]);
            wait(&self.ctx)?;
            encoder = self.ctx.device.create_command_encoder(&Default::default());
        }
        let t3 = Instant::now();
        encoder.copy_buffer_to_buffer(
            st.buffers.bands.buffer(),
            0,
            st.buffers.staging.buffer(),
            0,
            bytes,
        );
        if newton {
            encoder.copy_buffer_to_buffer(
                st.buffers.curvature.buffer(),
                0,
                st.buffers.staging.buffer(),
                bytes,
                column_bytes,
            );
        }
        self.ctx.queue.submit([encoder.finish()]);
        let mut mapped = t3;
        let mut noisy = Vec::with_capacity(chunk.len());
        let always = st.always_df64_gradient;
        let f32_limit = if always { -1.0 } else { GRADIENT_NOISE_LIMIT };
        let df64_limit = if always {
            f64::INFINITY
        } else {
            DF64_NOISE_LIMIT
        };
        let total = bytes + column_bytes;
        read_mapped(&self.ctx, st.buffers.staging.buffer(), total, |raw| {
            mapped = Instant::now();
            let (raw, columns) = raw.split_at(band_floats);
            let mut parts = Vec::with_capacity(chunk.len());
            let (mut rest, mut rest_columns) = (raw, columns);
            for r in chunk.iter() {
                let (head, tail) = rest.split_at(kernels::band_len(nv, r.layout.horizon));
                let (column_head, column_tail) = match newton {
                    true => rest_columns.split_at((r.layout.horizon - 1) * 6 * nv * nv),
                    false => (&rest_columns[..0], rest_columns),
                };
                parts.push((head, newton.then_some(column_head)));
                rest = tail;
                rest_columns = column_tail;
            }
            chunk
                .par_iter_mut()
                .zip(parts.par_iter())
                .map_init(
                    || None,
                    |slot, (r, (raw, columns))| {
                        let sc = scratch_for(slot, r.problem);
                        let bands = r.bands.as_deref_mut().expect("GPU requests have bands");
                        let (p, l, q) = (r.problem, r.layout, r.q);
                        let noise = host::finish_bands(p, l, q, raw, *columns, bands, &mut sc.host);
                        // The host half above set `Device::Cpu`; the bands are the kernels'. A
                        // later chunk's failure re-evaluates the group on the CPU, which
                        // resets it.
                        r.out.device = Device::Gpu;
                        // Mostly rounding: keep the f32 gradient for the df64 one.
                        (noise > f32_limit).then(|| {
                            let (g32, magnitudes) = host::raw_gradient(l, raw);
                            (g32.to_vec(), magnitudes.to_vec())
                        })
                    },
                )
                .collect_into_vec(&mut noisy);
        })?;
        // Near a stationary point the f32 gradient is mostly rounding: the df64 gradient on the
        // GPU where the forces are df64, and where that is not enough either, the CPU in f64.
        let mut precise = vec![true; chunk.len()];
        let mut refine_gpu = Vec::new();
        let mut refine_cpu = Vec::new();
        for ((i, r), (noise, tau)) in chunk
            .iter_mut()
            .enumerate()
            .zip(noisy.into_iter().zip(&force_slices))
        {
            match (noise, tau) {
                (None, _) => {}
                (Some(kept), Some(tau)) => refine_gpu.push((i, &mut **r, kept, *tau)),
                (Some(_), None) => {
                    precise[i] = false;
                    refine_cpu.push(&mut **r);
                }
            }
        }
        for (i, ok) in self.refine_gradients(st, topo, &mut refine_gpu, df64_limit)? {
            if !ok {
                precise[i] = false;
            }
        }
        for (i, r, _, _) in refine_gpu {
            if !precise[i] {
                refine_cpu.push(r);
            }
        }
        let refined = refine_cpu.len();
        super::evaluate_on_cpu(&mut refine_cpu);
        let t4 = Instant::now();
        let tm = &mut st.timings;
        tm.host += (t1 - t0) + (t4 - mapped) - forces_time;
        tm.dispatch += forces_time;
        tm.upload += t2 - t1;
        if profile {
            tm.dispatch += t3 - t2;
            tm.readback += mapped - t3;
        } else {
            tm.dispatch += mapped - t2;
        }
        tm.refined += refined as u64;
        tm.gpu_requests += (chunk.len() - refined) as u64;
        tm.cpu_requests += refined as u64;
        tm.knots += chunk
            .iter()
            .zip(&precise)
            .filter(|(_, &ok)| ok)
            .map(|(r, _)| r.layout.horizon as u64 - 1)
            .sum::<u64>();
        Ok(())
    }

    /// The df64 gradient ([`host::df64_gradient`]) of each request (index in its chunk, the
    /// request, its kept f32 gradient and magnitudes, its df64 tau) in batches that fit the
    /// binding limits; returns per index whether the gradient is now precise enough (its
    /// rounding share with [`host::DF64_GRADIENT_ROUNDING`] at most `limit`, normally
    /// [`DF64_NOISE_LIMIT`]).
    #[allow(clippy::type_complexity)]
    fn refine_gradients(
        &self,
        st: &mut State,
        topo: &Topology,
        reqs: &mut [(usize, &mut Request<'_>, (Vec<f32>, Vec<f32>), &[f64])],
        limit: f64,
    ) -> Result<Vec<(usize, bool)>, GpuError> {
        let nv = topo.nv;
        let adapter_max = self.ctx.max_binding() as usize / 4;
        let max = st
            .max_chunk_floats
            .map_or(adapter_max, |m| m.min(adapter_max));
        let per_item = kernels::wide_scratch_stride(nv, topo.nb)
            .max(kernels::wide_knot_stride(nv))
            .max(2 * nv);
        let mut results = Vec::with_capacity(reqs.len());
        let mut start = 0;
        while start < reqs.len() {
            let mut end = start;
            let mut items = 0;
            while end < reqs.len() {
                let more = (reqs[end].1.layout.horizon - 1) * 6 * nv;
                if (items + more) * per_item > max && end > start {
                    break;
                }
                items += more;
                end += 1;
            }
            if items * per_item > max {
                // One instance alone is too large: the CPU does it.
                results.extend(reqs[start..end].iter().map(|x| (x.0, false)));
                start = end;
                continue;
            }
            let batch = &mut reqs[start..end];
            let mut requests: Vec<&mut Request<'_>> = batch.iter_mut().map(|x| &mut *x.1).collect();
            let mut steps = Vec::new();
            let moved = self.chunk_forces(st, topo, &mut requests, Some(&mut steps))?;
            drop(requests);
            let (mut moved_at, mut steps_at) = (0, 0);
            let mut slot = None;
            for (i, r, (g32, magnitudes), tau) in batch.iter_mut() {
                let knots = r.layout.horizon - 1;
                let (m_len, s_len) = (knots * 6 * nv * nv, knots * 3 * nv);
                let sc = &mut scratch_for(&mut slot, r.problem).host;
                let bands = r.bands.as_deref_mut().expect("bands requests");
                host::df64_gradient(
                    r.problem,
                    r.layout,
                    r.multipliers,
                    tau,
                    &moved[moved_at..moved_at + m_len],
                    &steps[steps_at..steps_at + s_len],
                    g32,
                    bands,
                    sc,
                );
                moved_at += m_len;
                steps_at += s_len;
                let noise = host::gradient_noise(
                    r.layout,
                    &bands.gradient,
                    magnitudes,
                    host::DF64_GRADIENT_ROUNDING,
                );
                results.push((*i, noise <= limit));
            }
            start = end;
        }
        Ok(results)
    }
}
