//! The wgpu device: created headless (any adapter wgpu finds — lavapipe on a machine without a
//! GPU) or wrapped around one that eframe already made.

use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error(
        "no GPU adapter found ({detail}); on a machine without a GPU install Mesa's Vulkan driver (apt-get install mesa-vulkan-drivers), or set WGPU_BACKEND=gl for llvmpipe"
    )]
    NoAdapter { detail: String },
    #[error("the GPU refused to create a device: {detail}")]
    Device { detail: String },
    #[error("GPU read-back failed: {detail}")]
    Readback { detail: String },
    #[error("texture to draw into: {detail}")]
    Destination { detail: String },
    #[error("{what}: {got} bytes, expected {expected} ({width}x{height} RGBA8)")]
    ImageSize {
        what: &'static str,
        got: usize,
        expected: usize,
        width: u32,
        height: u32,
    },
    #[error("frame size {width}x{height} is outside 1..={max} pixels per side on this GPU")]
    FrameSize { width: u32, height: u32, max: u32 },
    #[error("mesh index {index} is out of range ({vertices} vertices)")]
    BadIndex { index: u32, vertices: usize },
}

/// A device and its queue, shared by every renderer that uses them.
#[derive(Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    /// Adapter name and backend, for reports (e.g. "llvmpipe (LLVM 15.0.6, 256 bits) / Vulkan").
    pub adapter: Arc<str>,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter)
            .finish()
    }
}

impl GpuContext {
    /// A device of its own, without a window. Honours `WGPU_BACKEND` (vulkan, gl, …); without
    /// it every backend is asked and wgpu picks the best adapter among them (a hardware GPU
    /// on any backend before a CPU rasterizer such as lavapipe).
    pub fn headless() -> Result<Self, GpuError> {
        let adapter =
            request_adapter(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
                .map_err(|detail| GpuError::NoAdapter { detail })?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("retake headless"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device {
            detail: e.to_string(),
        })?;
        Ok(Self {
            device,
            queue,
            adapter: format!("{} / {:?}", info.name, info.backend).into(),
        })
    }

    /// Wrap a device made elsewhere (eframe's, so the editor's preview shares it).
    pub fn shared(device: wgpu::Device, queue: wgpu::Queue, adapter: &str) -> Self {
        Self {
            device,
            queue,
            adapter: adapter.into(),
        }
    }

    pub fn max_texture_side(&self) -> u32 {
        self.device.limits().max_texture_dimension_2d
    }
}

/// The high-performance adapter of an instance with `desc`, or why there is none.
fn request_adapter(desc: wgpu::InstanceDescriptor) -> Result<wgpu::Adapter, String> {
    let instance = wgpu::Instance::new(desc);
    pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        ..Default::default()
    }))
    .map_err(|e| e.to_string())
}
