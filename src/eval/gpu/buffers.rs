//! Device buffers that persist across evaluations and grow on demand, the bind groups over them,
//! and the blocking readback.

use super::context::{GpuContext, GpuError};
use std::sync::mpsc;

/// A storage (or uniform) buffer that is reused while big enough and replaced by a larger one
/// (1.5× growth) when not.
pub(crate) struct GrowBuffer {
    label: &'static str,
    usage: wgpu::BufferUsages,
    buffer: Option<wgpu::Buffer>,
    capacity: u64,
}

impl GrowBuffer {
    pub(crate) fn new(label: &'static str, usage: wgpu::BufferUsages) -> Self {
        GrowBuffer {
            label,
            usage,
            buffer: None,
            capacity: 0,
        }
    }

    /// Makes room for `bytes` (at least 16, rounded up to 4); returns whether the buffer was
    /// replaced (bind groups over it must be rebuilt).
    pub(crate) fn ensure(&mut self, ctx: &GpuContext, bytes: u64) -> bool {
        let bytes = bytes.max(16).next_multiple_of(16);
        if self.buffer.is_some() && self.capacity >= bytes {
            return false;
        }
        // Storage buffers are bound whole, so growth stops at the binding limit (the chunking
        // keeps every request within it).
        let limit = ctx.max_binding();
        let capacity = (bytes + bytes / 2)
            .next_multiple_of(16)
            .min(limit)
            .max(bytes);
        self.buffer = Some(ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(self.label),
            size: capacity,
            usage: self.usage,
            mapped_at_creation: false,
        }));
        self.capacity = capacity;
        true
    }

    pub(crate) fn buffer(&self) -> &wgpu::Buffer {
        self.buffer.as_ref().expect("ensure() before use")
    }

    /// Uploads `data` at offset 0 (growing first).
    pub(crate) fn write<T: bytemuck::Pod>(&mut self, ctx: &GpuContext, data: &[T]) -> bool {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let grew = self.ensure(ctx, bytes.len() as u64);
        if !bytes.is_empty() {
            // write_buffer needs a multiple of 4 bytes; every element here is 4 bytes wide.
            ctx.queue.write_buffer(self.buffer(), 0, bytes);
        }
        grew
    }
}

/// The buffers of common.wgsl, in binding order, plus the readback staging buffer.
pub(crate) struct Buffers {
    pub(crate) params: GrowBuffer,
    pub(crate) topo: GrowBuffer,
    pub(crate) models: GrowBuffer,
    pub(crate) instances: GrowBuffer,
    pub(crate) owners: GrowBuffer,
    pub(crate) knots: GrowBuffer,
    pub(crate) blocks: GrowBuffer,
    pub(crate) bands: GrowBuffer,
    /// forces.wgsl: the df64 model records and knot inputs, and tau (hi, lo) per knot.
    pub(crate) wide_models: GrowBuffer,
    pub(crate) wide_knots: GrowBuffer,
    pub(crate) forces: GrowBuffer,
    pub(crate) wide_dims: GrowBuffer,
    pub(crate) wide_scratch: GrowBuffer,
    /// curvature.wgsl: the weighted Newton curvature columns per knot.
    pub(crate) curvature: GrowBuffer,
    pub(crate) staging: GrowBuffer,
}

impl Buffers {
    pub(crate) fn new() -> Self {
        use wgpu::BufferUsages as U;
        let storage = U::STORAGE | U::COPY_DST;
        Buffers {
            params: GrowBuffer::new("params", U::UNIFORM | U::COPY_DST),
            topo: GrowBuffer::new("topo", storage),
            models: GrowBuffer::new("models", storage),
            instances: GrowBuffer::new("instances", storage),
            owners: GrowBuffer::new("owners", storage),
            knots: GrowBuffer::new("knots", storage),
            blocks: GrowBuffer::new("blocks", storage | U::COPY_SRC),
            bands: GrowBuffer::new("bands", storage | U::COPY_SRC),
            wide_models: GrowBuffer::new("wide_models", storage),
            wide_knots: GrowBuffer::new("wide_knots", storage),
            forces: GrowBuffer::new("forces", storage | U::COPY_SRC),
            wide_dims: GrowBuffer::new("wide_dims", storage),
            wide_scratch: GrowBuffer::new("wide_scratch", U::STORAGE),
            curvature: GrowBuffer::new("curvature", storage | U::COPY_SRC),
            staging: GrowBuffer::new("staging", U::MAP_READ | U::COPY_DST),
        }
    }

    /// A bind group of every binding `layout` (a pipeline's auto layout) uses. Entries a
    /// pipeline does not use must be left out, so the caller names them.
    pub(crate) fn bind_group(
        &self,
        ctx: &GpuContext,
        layout: &wgpu::BindGroupLayout,
        bindings: &[u32],
    ) -> wgpu::BindGroup {
        let all = [
            &self.params,
            &self.topo,
            &self.models,
            &self.instances,
            &self.owners,
            &self.knots,
            &self.blocks,
            &self.bands,
            &self.wide_models,
            &self.wide_knots,
            &self.forces,
            &self.wide_dims,
            &self.wide_scratch,
            &self.curvature,
        ];
        let entries: Vec<wgpu::BindGroupEntry<'_>> = bindings
            .iter()
            .map(|&b| wgpu::BindGroupEntry {
                binding: b,
                resource: all[b as usize].buffer().as_entire_binding(),
            })
            .collect();
        ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dircol"),
            layout,
            entries: &entries,
        })
    }
}

impl Default for Buffers {
    fn default() -> Self {
        Self::new()
    }
}

/// Blocks until the device has finished all submitted work.
pub(crate) fn wait(ctx: &GpuContext) -> Result<(), GpuError> {
    ctx.device
        .poll(wgpu::PollType::wait_indefinitely())
        .map(|_| ())
        .map_err(|e| GpuError::Runtime(e.to_string()))
}

/// Maps the first `bytes` of `staging` (already filled by a submitted copy), hands the f32
/// contents to `read`, and unmaps.
pub(crate) fn read_mapped<R>(
    ctx: &GpuContext,
    staging: &wgpu::Buffer,
    bytes: u64,
    read: impl FnOnce(&[f32]) -> R,
) -> Result<R, GpuError> {
    if bytes == 0 {
        return Ok(read(&[]));
    }
    let slice = staging.slice(..bytes);
    let (sender, receiver) = mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |result| {
        let _ = sender.send(result);
    });
    wait(ctx)?;
    receiver
        .recv()
        .map_err(|e| GpuError::Runtime(e.to_string()))?
        .map_err(|e| GpuError::Runtime(e.to_string()))?;
    let out = {
        let view = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Runtime(e.to_string()))?;
        read(bytemuck::cast_slice(&view))
    };
    staging.unmap();
    Ok(out)
}
