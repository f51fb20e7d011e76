//! Finding an adapter and opening a device: a hardware GPU first, then the software fallback
//! (Mesa's lavapipe/llvmpipe through Vulkan), with the adapter's own limits.

use std::fmt;

/// Why the GPU path is unavailable or failed.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter at all (no Vulkan driver, not even the software one).
    #[error("no GPU adapter found (hardware or software fallback): {0}")]
    NoAdapter(String),
    /// The adapter was found but would not open a device.
    #[error("the adapter '{adapter}' refused a device: {message}")]
    Device {
        /// The adapter's name.
        adapter: String,
        /// What wgpu said.
        message: String,
    },
    /// The device reported a validation or out-of-memory error, or was lost.
    #[error("GPU error: {0}")]
    Runtime(String),
    /// The model cannot run on the kernels (too many dofs or bodies).
    #[error("model not supported by the GPU kernels: {0}")]
    Unsupported(String),
    /// An argument has the wrong length for the model.
    #[error("wrong input size: {0}")]
    Size(String),
}

/// How to choose the adapter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuOptions {
    /// Skip hardware adapters and take the software fallback (llvmpipe) directly.
    pub force_fallback: bool,
    /// Wait for the device after upload, dispatch and readback separately so that
    /// [`super::Timings`] splits them (costs two extra round trips per evaluation).
    pub profile: bool,
}

/// What adapter the context got.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AdapterSummary {
    /// The adapter's name, as the driver reports it.
    pub name: String,
    /// The graphics API (Vulkan).
    pub backend: String,
    /// "discrete GPU", "integrated GPU", "software (CPU)", ...
    pub device_type: String,
    /// The driver's name and version, when it gives them.
    pub driver: String,
    /// Whether this is a software adapter (llvmpipe, WARP, SwiftShader).
    pub software: bool,
}

impl fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} [{}, {}", self.name, self.backend, self.device_type)?;
        if !self.driver.is_empty() {
            write!(f, ", {}", self.driver)?;
        }
        write!(f, "]")
    }
}

/// An open device with its queue and limits.
pub(crate) struct GpuContext {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) adapter: AdapterSummary,
    pub(crate) limits: wgpu::Limits,
}

impl GpuContext {
    /// Opens a device: a hardware adapter unless `force_fallback`, else (or when there is none)
    /// the software fallback adapter.
    pub(crate) fn new(options: &GpuOptions) -> Result<GpuContext, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let request = |fallback: bool| {
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: fallback,
                compatible_surface: None,
                apply_limit_buckets: false,
            }))
        };
        let adapter = if options.force_fallback {
            request(true)
        } else {
            request(false).or_else(|_| request(true))
        }
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let software = info.device_type == wgpu::DeviceType::Cpu;
        let summary = AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: match info.device_type {
                wgpu::DeviceType::DiscreteGpu => "discrete GPU",
                wgpu::DeviceType::IntegratedGpu => "integrated GPU",
                wgpu::DeviceType::VirtualGpu => "virtual GPU",
                wgpu::DeviceType::Cpu => "software (CPU)",
                wgpu::DeviceType::Other => "other",
            }
            .to_string(),
            driver: [info.driver.as_str(), info.driver_info.as_str()]
                .iter()
                .filter(|s| !s.is_empty())
                .copied()
                .collect::<Vec<_>>()
                .join(" "),
            software,
        };
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("dircol"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::Device {
            adapter: summary.name.clone(),
            message: e.to_string(),
        })?;
        Ok(GpuContext {
            device,
            queue,
            adapter: summary,
            limits,
        })
    }

    /// The largest buffer the kernels may bind, in bytes (capped at 1 GiB to bound host memory
    /// per chunk).
    pub(crate) fn max_binding(&self) -> u64 {
        (self.limits.max_storage_buffer_binding_size)
            .min(self.limits.max_buffer_size)
            .min(1 << 30)
    }
}
