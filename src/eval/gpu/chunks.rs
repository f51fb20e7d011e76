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

impl GpuEvaluator {
    /// Splits one topology group into chunks that fit the binding limits and runs them:
    /// requests with bands (`with_bands`) or merit-only requests (trial points).
    pub(super) fn evaluate_group(
        &self,
        st: &mut State,
        topo: &Topology,
        with_bands: bool,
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
                let (k, r, b) = match with_bands {
                    true => (
                        layout.horizon - 1,
                        layout.pairs * 2 * nv,
                        kernels::band_len(nv, layout.horizon),
                    ),
                    false => (layout.horizon - 1, 0, 0),
                };
                let (k2, r2, b2) = (knots + k, rows + r, band + b);
                let fits = k2 * kernels::block_stride(nv) <= max
                    && k2 * kernels::knot_stride(nv) <= max
                    && k2 * kernels::wide_knot_stride(nv) <= max
                    && k2 * kernels::wide_scratch_stride(nv, topo.nb) <= max
                    && 2 * (end - start + 1) * topo.model_stride() <= max
                    && b2 <= max
                    && k2 + r2 <= max
                    && (end - start + 1) * topo.model_stride() <= max;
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
            self.run_chunk(
                st,
                topo,
                with_bands,
                &mut reqs[start..end],
                knots,
                rows,
                band,
            )?;
            start = end;
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn run_chunk(
        &self,
        st: &mut State,
        topo: &Topology,
        with_bands: bool,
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
        if with_bands {
            for (i, r) in chunk.iter().enumerate() {
                owners.extend(std::iter::repeat_n(i as u32, r.layout.pairs * 2 * nv));
            }
        }
        // tau of every knot in df64 on the GPU, unless this topology failed its check.
        let t_forces = Instant::now();
        let use_kernel = !st.host_merits && !st.forces_on_host.contains(topo);
        let mut forces = match use_kernel {
            true => Some(self.chunk_forces(st, topo, chunk, &instances, &owners, knot_count)?),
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
        if !with_bands {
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
        // Host f64 half: merits (the CPU evaluator's own code) and the knot inputs.
        let stride = kernels::knot_stride(nv);
        let mut knots = vec![0f32; knot_count * stride];
        let mut slices = Vec::with_capacity(chunk.len());
        let mut rest = &mut knots[..];
        for r in chunk.iter() {
            let (head, tail) = rest.split_at_mut((r.layout.horizon - 1) * stride);
            slices.push(head);
            rest = tail;
        }
        chunk
            .par_iter_mut()
            .zip(slices.par_iter_mut())
            .zip(force_slices.par_iter())
            .for_each_init(
                || None,
                |slot, ((r, out), tau)| {
                    let sc = scratch_for(slot, r.problem);
                    let (p, l, q, m) = (r.problem, r.layout, r.q, r.multipliers);
                    match tau {
                        Some(tau) => {
                            cpu::evaluate_merit_from_forces(p, l, q, m, tau, r.out, &mut sc.cpu)
                        }
                        None => super::evaluate_request_on_cpu(r, false, &mut sc.cpu),
                    }
                    host::knot_inputs(p, l, q, m, *tau, &mut sc.host, out);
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
            knot_count,
            row_count,
            band_floats,
        )?;
        let bytes = (band_floats * 4) as u64;
        st.buffers.staging.ensure(&self.ctx, bytes);
        if profile {
            self.ctx.queue.submit([]);
            wait(&self.ctx)?;
        }
        let t2 = Instant::now();
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        self.encode_kernels(st, topo, &mut encoder, knot_count, row_count)?;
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
        self.ctx.queue.submit([encoder.finish()]);
        let mut mapped = t3;
        read_mapped(&self.ctx, st.buffers.staging.buffer(), bytes, |raw| {
            mapped = Instant::now();
            let mut parts = Vec::with_capacity(chunk.len());
            let mut rest = raw;
            for r in chunk.iter() {
                let (head, tail) = rest.split_at(kernels::band_len(nv, r.layout.horizon));
                parts.push(head);
                rest = tail;
            }
            chunk.par_iter_mut().zip(parts.par_iter()).for_each_init(
                || None,
                |slot, (r, raw)| {
                    let sc = scratch_for(slot, r.problem);
                    let bands = r.bands.as_deref_mut().expect("GPU requests have bands");
                    host::finish_bands(r.problem, r.layout, r.q, raw, bands, &mut sc.host);
                    // The host half above set `Device::Cpu`; the bands are the kernels'. A
                    // later chunk's failure re-evaluates the group on the CPU, which resets it.
                    r.out.device = Device::Gpu;
                },
            );
        })?;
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
        tm.knots += knot_count as u64;
        tm.gpu_requests += chunk.len() as u64;
        Ok(())
    }
}
